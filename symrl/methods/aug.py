"""`aug`: symmetric data augmentation (Mittal et al. 2024, rsl_rl's symmetry module).

Networks, sampling and objective are plain PPO's. Every minibatch is concatenated with its mirror
image (M_s s, M_a a), which keeps the advantage, the return targets, the old value and the old
log-prob of the original sample, as rsl_rl does (the old policy is not symmetric, so its true
log-density at the mirrored sample differs; rsl_rl reuses the original one and so do we). The
mirrored old mean/std are only used for diagnostics; the KL that drives the adaptive learning rate
is taken on the original half, as in rsl_rl. The observation normaliser is updated with both s and
M_s s.

Over a group G of several generators, the minibatch B becomes |G| copies, in element order (B first):
(M_s(g_b) s, M_a(g_b) a) for every b, each keeping B's advantage, returns, old value and old log-prob
(`transform_batch`); the KL is still taken on B, and the normaliser sees all |G| images.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symrl.methods.base import Batch
from symrl.methods.ppo import PPO
from symrl.symmetry import mirror_act, mirror_obs, transform_act, transform_obs


def mirror_batch(batch: Batch, ops) -> Batch:
    """The mirrored copy of a minibatch: (M_s s, M_a a), everything else as the original."""
    return batch.replace(
        obs=mirror_obs(batch.obs, ops),
        sample=mirror_act(batch.sample, ops),
        old_mean=mirror_act(batch.old_mean, ops),
        old_log_std=batch.old_log_std[..., ops.act_perm],
    )


def transform_batch(batch: Batch, ops, e: int) -> Batch:
    """The copy of a minibatch under group element `e`: (M_s(g_e) s, M_a(g_e) a), the old mean M_a(g_e)
    μ_old and the old log-std permuted by P_e, everything else as the original (e = 1: `mirror_batch`)."""
    return batch.replace(
        obs=transform_obs(batch.obs, ops, e),
        sample=transform_act(batch.sample, ops, e),
        old_mean=transform_act(batch.old_mean, ops, e),
        old_log_std=batch.old_log_std[..., ops.group_act_perm[e]],
    )


class Aug(PPO):
    name = "aug"
    symmetric_stats = True

    def augment(self, batch: Batch) -> Batch:
        """[B] -> [2B]: the minibatch, then its mirrored copy; over a group [|G| B], its copy under every
        element in element order (`transform_batch`)."""
        if self.group_path:
            copies = [batch] + [transform_batch(batch, self.ops, e) for e in range(1, self.group_size)]
            return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs), *copies)
        mirrored = mirror_batch(batch, self.ops)
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), batch, mirrored)
