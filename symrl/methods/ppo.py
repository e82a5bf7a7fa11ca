"""`ppo`: the baseline, rl_games-style PPO with a Gaussian MLP policy and an MLP critic.

Nothing here knows about symmetry: the observation normaliser sees only the observed states and
the actor objective is J_PPO (§2.1) on the full action.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symrl.methods.base import Method
from symrl.methods.losses import j_ppo
from symrl.methods.networks import MLP, Gaussian


class PPO(Method):
    name = "ppo"
    symmetric_stats = False

    @property
    def sample_dim(self) -> int:
        return self.act_dim

    @property
    def actor_net(self) -> MLP:
        return MLP(self.actor_hidden, self.actor_out_dim, self.activation, out_scale=0.01)

    @property
    def actor_out_dim(self) -> int:
        return self.act_dim

    @property
    def critic_net(self) -> MLP:
        return MLP(self.critic_hidden, 1, self.activation)

    def init(self, key):
        k_a, k_c = jax.random.split(key)
        x = jnp.zeros((self.ops.obs_dim,), jnp.float32)
        return {
            "actor": self.actor_net.init(k_a, x)["params"],
            "log_std": jnp.full((self.actor_out_dim,), self.init_log_std, jnp.float32),
            "critic": self.critic_net.init(k_c, x)["params"],
        }

    def actor(self, params, x):
        """Actor MLP on normalised observations. [..., obs_dim] -> [..., actor_out_dim]."""
        return self.actor_net.apply({"params": params["actor"]}, x)

    def critic(self, params, x):
        """Critic MLP on normalised observations. [..., obs_dim] -> [...]."""
        return self.critic_net.apply({"params": params["critic"]}, x)[..., 0]

    def policy(self, params, obs_stats, obs) -> Gaussian:
        return Gaussian(self.actor(params, self.normalize(obs_stats, obs)), params["log_std"])

    def value(self, params, obs_stats, obs):
        return self.critic(params, self.normalize(obs_stats, obs))

    def objective(self, logp, old_logp, advantage, clip: float):
        return j_ppo(logp[..., 0], old_logp[..., 0], advantage, clip)
