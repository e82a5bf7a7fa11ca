"""`aug`: symmetric data augmentation (Mittal et al. 2024, rsl_rl's symmetry module).

Networks, sampling and objective are plain PPO's. Every minibatch is concatenated with its mirror
image (M_s s, M_a a), which keeps the advantage, the return targets, the old value and the old
log-prob of the original sample, as rsl_rl does (the old policy is not symmetric, so its true
log-density at the mirrored sample differs; rsl_rl reuses the original one and so do we). The
mirrored old mean/std are only used for diagnostics; the KL that drives the adaptive learning rate
is taken on the original half, as in rsl_rl. The observation normaliser is updated with both s and
M_s s.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symrl.methods.base import Batch
from symrl.methods.ppo import PPO
from symrl.symmetry import mirror_act, mirror_obs


def mirror_batch(batch: Batch, ops) -> Batch:
    """The mirrored copy of a minibatch: (M_s s, M_a a), everything else as the original."""
    return batch.replace(
        obs=mirror_obs(batch.obs, ops),
        sample=mirror_act(batch.sample, ops),
        old_mean=mirror_act(batch.old_mean, ops),
        old_log_std=batch.old_log_std[..., ops.act_perm],
    )


class Aug(PPO):
    name = "aug"
    symmetric_stats = True

    def augment(self, batch: Batch) -> Batch:
        """[B] -> [2B]: the minibatch, then its mirrored copy."""
        mirrored = mirror_batch(batch, self.ops)
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), batch, mirrored)
