"""`mirror`: PPO plus the mirror loss of rsl_rl's symmetry module (``use_mirror_loss``), a baseline
beyond the paper for the loss-based family its introduction names.

Sampling, networks, normaliser and the PPO objective are plain `ppo`'s (no augmented samples, so
the observation normaliser sees only the observed states). The loss gains

    mirror_coef · mean_{batch, coordinates} (μ(M_s s) − sg[M_a μ(s)])²,

the mean-squared error between the actor mean on the mirrored observation and the mirrored actor
mean on the original one, the target held fixed (``sg``: stop-gradient), as rsl_rl does. The
policy is pushed towards equivariance; it is not equivariant by construction.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symrl.methods.base import Batch
from symrl.methods.ppo import PPO
from symrl.symmetry import mirror_act


class Mirror(PPO):
    name = "mirror"
    symmetric_stats = False

    def __init__(self, ops, *, mirror_coef: float = 0.1, **net):
        super().__init__(ops, **net)
        self.mirror_coef = mirror_coef

    def mirror_loss(self, params, obs_stats, obs):
        """mean (μ(M_s s) − sg[M_a μ(s)])². obs: [B, obs_dim] -> scalar."""
        mean, mean_mirrored = self.on_both(lambda x: self.actor(params, x), obs_stats, obs)
        target = jax.lax.stop_gradient(mirror_act(mean, self.ops))
        return jnp.mean(jnp.square(mean_mirrored - target))

    def extra_loss(self, params, obs_stats, batch: Batch):
        return self.mirror_coef * self.mirror_loss(params, obs_stats, batch.obs)
