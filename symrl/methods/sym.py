"""`sym`: the paper's method (§2.2-2.4): a mirrored base policy, a symmetric critic and the
coupled ratio ρ_sym = ρ_l ρ_r with one clip (eq. 7).

Policy (eqs. 4-6). The base policy π̂ acts on the left half A_l (h = ops.half_dim outputs,
state-independent log-std). For a state s:

    a_l ~ π̂(·|s),    a'_r ~ π̂(·|M_s s),    a_r = M̂_a(a'_r),    a = M_split⁻¹(a_l, a_r).

The rollout stores the *virtual* actions actually sampled, (a_l, a'_r) [2h], and the PPO ratio is
computed on them: log π(a|s) = log π̂(a_l|s) + log π̂(a'_r|M_s s), with a'_r = M̂_a⁻¹(a_r).

Joints on the symmetry plane (L+R) have a copy in each half. `merge_action`
(symrl.symmetry.operators) turns the two copies into one physical command: their mean, after
M̂_a has applied F to the right copy, a[j] = (a_l[k] + F_j a'_r[k]) / 2. The mean keeps the full
physical policy equivariant (mirroring swaps the copies and applies F to both) while the ratio
stays on the two virtual samples the policy drew.

Critic (§2.3). V_sym(s) = (V(s) + V(M_s s)) / 2, used both for GAE and the value loss.

`marl` (symrl.methods.marl) shares all of this and changes only the objective.
"""

from __future__ import annotations

import jax.numpy as jnp

from symrl.methods.losses import j_sym
from symrl.methods.networks import Gaussian
from symrl.methods.ppo import PPO
from symrl.symmetry import left_to_right, merge_action, right_to_left


class Sym(PPO):
    name = "sym"
    num_parts = 2
    symmetric_stats = True

    @property
    def half_dim(self) -> int:
        return self.ops.half_dim

    @property
    def actor_out_dim(self) -> int:
        return self.half_dim

    @property
    def sample_dim(self) -> int:
        return 2 * self.half_dim

    def base_policy(self, params, x) -> Gaussian:
        """π̂ on A_l from a normalised observation. [..., obs_dim] -> Gaussian [..., h]."""
        return Gaussian(self.actor(params, x), params["log_std"])

    def policy(self, params, obs_stats, obs) -> Gaussian:
        """The joint distribution of the virtual sample (a_l, a'_r): [..., 2h]."""
        mu_l, mu_r_virtual = self.on_both(lambda x: self.actor(params, x), obs_stats, obs)
        ls = params["log_std"]
        return Gaussian(jnp.concatenate([mu_l, mu_r_virtual], axis=-1), jnp.concatenate([ls, ls]))

    def split_sample(self, sample):
        """(a_l, a'_r), each [..., h]."""
        return sample[..., : self.half_dim], sample[..., self.half_dim:]

    def log_prob(self, dist: Gaussian, sample):
        """[log π̂(a_l|s), log π̂(a'_r|M_s s)]. [..., 2h] -> [..., 2]."""
        lp = dist.log_prob(sample)
        return jnp.stack([jnp.sum(lp[..., : self.half_dim], -1), jnp.sum(lp[..., self.half_dim:], -1)], -1)

    def env_action(self, sample):
        """a = M_split⁻¹(a_l, M̂_a(a'_r)); L+R joints take the mean of their two copies. [..., n]."""
        a_l, a_r_virtual = self.split_sample(sample)
        return merge_action(a_l, left_to_right(a_r_virtual, self.ops), self.ops)

    def value(self, params, obs_stats, obs):
        """V_sym(s) = (V(s) + V(M_s s)) / 2."""
        v, v_mirror = self.on_both(lambda x: self.critic(params, x), obs_stats, obs)
        return 0.5 * (v + v_mirror)

    def objective(self, logp, old_logp, advantage, clip: float):
        return j_sym(logp[..., 0], logp[..., 1], old_logp[..., 0], old_logp[..., 1], advantage, clip)

    def log_prob_halves(self, params, obs_stats, obs, a_l, a_r):
        """log π(a|s) = log π̂(a_l|s) + log π̂(M̂_a⁻¹ a_r | M_s s) for the halves (a_l, a_r) of a
        full action in physical coordinates (§2.2). [...]."""
        sample = jnp.concatenate([a_l, right_to_left(a_r, self.ops)], axis=-1)
        return jnp.sum(self.log_prob(self.policy(params, obs_stats, obs), sample), axis=-1)
