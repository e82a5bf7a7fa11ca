"""`mirror`: PPO plus the mirror loss of rsl_rl's symmetry module (``use_mirror_loss``), a baseline
beyond the paper for the loss-based family its introduction names.

Sampling, networks, normaliser and the PPO objective are plain `ppo`'s (no augmented samples, so
the observation normaliser sees only the observed states). The loss gains

    mirror_coef · mean_{batch, coordinates} (μ(M_s s) − sg[M_a μ(s)])²,

the mean-squared error between the actor mean on the mirrored observation and the mirrored actor
mean on the original one, the target held fixed (``sg``: stop-gradient), as rsl_rl does. The
policy is pushed towards equivariance; it is not equivariant by construction.

Over a group G of several generators the loss averages over the non-identity elements:
mirror_coef · (1/(|G| − 1)) Σ_{b≠0} mean (μ(M_s(g_b) s) − sg[M_a(g_b) μ(s)])² (`Mirror.group_mirror_loss`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symrl.methods.base import Batch
from symrl.methods.ppo import PPO
from symrl.symmetry import mirror_act, transform_act


class Mirror(PPO):
    name = "mirror"
    symmetric_stats = False

    def __init__(self, ops, *, mirror_coef: float = 0.1, **net):
        super().__init__(ops, **net)
        self.mirror_coef = mirror_coef

    def mirror_loss(self, params, obs_stats, obs):
        """mean (μ(M_s s) − sg[M_a μ(s)])². obs: [B, obs_dim] -> scalar. Over a group, `group_mirror_loss`."""
        if self.group_path:
            return self.group_mirror_loss(params, obs_stats, obs)
        mean, mean_mirrored = self.on_both(lambda x: self.actor(params, x), obs_stats, obs)
        target = jax.lax.stop_gradient(mirror_act(mean, self.ops))
        return jnp.mean(jnp.square(mean_mirrored - target))

    def group_mirror_loss(self, params, obs_stats, obs):
        """(1/(|G| − 1)) Σ_{b≠0} mean (μ(M_s(g_b) s) − sg[M_a(g_b) μ(s)])². obs: [B, obs_dim] -> scalar."""
        means = self.on_group(lambda x: self.actor(params, x), obs_stats, obs)
        losses = [jnp.mean(jnp.square(means[b] - jax.lax.stop_gradient(transform_act(means[0], self.ops, b))))
                  for b in range(1, self.group_size)]
        return sum(losses[1:], losses[0]) / (self.group_size - 1)

    def extra_loss(self, params, obs_stats, batch: Batch):
        return self.mirror_coef * self.mirror_loss(params, obs_stats, batch.obs)
