"""Shared networks: ELU MLPs (flax.linen), the Gaussian policy head, observation normalisation."""

from __future__ import annotations

import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics
from flax import struct

from symrl.methods.group import group_mean
from symrl.symmetry import Operators, mirror_obs, transform_obs

ACTIVATIONS = {"elu": nn.elu, "relu": nn.relu, "tanh": nn.tanh, "silu": nn.silu}
_LOG_2PI = math.log(2.0 * math.pi)


class MLP(nn.Module):
    """Hidden layers with `activation`, then a linear output layer.

    The output layer's initial scale is `out_scale` times the default (0.01 for a policy mean,
    so the initial policy is close to N(0, σ) whatever the observation).
    """

    hidden: Sequence[int]
    out_dim: int
    activation: str = "elu"
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x):  # [..., in] -> [..., out_dim]
        act = ACTIVATIONS[self.activation]
        for width in self.hidden:
            x = act(nn.Dense(width)(x))
        init = nn.initializers.variance_scaling(self.out_scale ** 2, "fan_avg", "uniform")
        return nn.Dense(self.out_dim, kernel_init=init)(x)


@struct.dataclass
class Gaussian:
    """Diagonal Gaussian over the method's sampled coordinates (dimension D)."""

    mean: jax.Array
    """[..., D]"""
    log_std: jax.Array
    """[..., D] or [D] (state independent)."""

    def sample(self, key):
        return self.mean + jnp.exp(self.log_std) * jax.random.normal(key, self.mean.shape, self.mean.dtype)

    def log_prob(self, x):
        """Per-coordinate log density. [..., D]."""
        z = (x - self.mean) * jnp.exp(-self.log_std)
        return -0.5 * jnp.square(z) - self.log_std - 0.5 * _LOG_2PI

    def entropy(self):
        """Per-coordinate entropy. [..., D]."""
        return jnp.broadcast_to(0.5 + 0.5 * _LOG_2PI + self.log_std, self.mean.shape)


# --- observation normalisation (brax's running statistics) --------------------------------------

def init_obs_stats(obs_dim: int) -> running_statistics.RunningStatisticsState:
    """Zero-count statistics (mean 0, std 1) with array leaves, so they batch under vmap."""
    stats = running_statistics.init_state(jnp.zeros((obs_dim,), jnp.float32))
    return stats.replace(std_eps=jnp.zeros((), jnp.float32))


def update_obs_stats(stats, obs, ops: Operators | None):
    """Welford update with a batch of observations `obs` [..., obs_dim].

    With `ops` (every symmetric method), the statistics are kept symmetric so that normalisation
    commutes with the signed permutation: ``normalize(M_s s) = M_s normalize(s)``. They are
    updated with both ``s`` and ``M_s s`` (the data the symmetric policies see), then projected
    exactly onto the symmetric subspace, mean ← (mean + M_s mean)/2, std ← (std + P std)/2, which
    only removes float rounding (the update already is symmetric up to summation order). Without
    the projection an entry that M_s maps to itself with a sign flip could keep a tiny non-zero mean.

    Over a group of several generators (|G| > 2), `update_obs_stats_over_group`: the same with all
    |G| images of s and the projection onto what every element leaves unchanged.
    """
    obs = obs.reshape(-1, obs.shape[-1])
    if ops is None:
        return running_statistics.update(stats, obs)
    if ops.group_size > 2:
        return update_obs_stats_over_group(stats, obs, ops)
    stats = running_statistics.update(stats, jnp.concatenate([obs, mirror_obs(obs, ops)]))
    return stats.replace(
        mean=0.5 * (stats.mean + mirror_obs(stats.mean, ops)),
        std=0.5 * (stats.std + stats.std[ops.obs_perm]),
        summed_variance=0.5 * (stats.summed_variance + stats.summed_variance[ops.obs_perm]),
    )


def update_obs_stats_over_group(stats, obs, ops: Operators):
    """`update_obs_stats` over the group G: the Welford update with the |G| images M_s(g_b) s of every
    observation (in element order, s first), then the Reynolds projection, mean ← (1/|G|) Σ_b M_s(g_b)
    mean, std ← (1/|G|) Σ_b std[P_b] (and the summed variance as std), summed pairwise (`group_sum`) so
    that the result is invariant under every element bit for bit: ``normalize(M_s(g) s) = M_s(g)
    normalize(s)`` for all g ∈ G. For one mirror, the same numbers as `update_obs_stats`.
    obs: [..., obs_dim]."""
    obs = obs.reshape(-1, obs.shape[-1])
    g = ops.group_size
    stats = running_statistics.update(stats, jnp.concatenate([obs] + [transform_obs(obs, ops, b) for b in range(1, g)]))

    def average(x, signed: bool):
        return group_mean([x] + [transform_obs(x, ops, b) if signed else x[ops.group_obs_perm[b]] for b in range(1, g)])

    return stats.replace(mean=average(stats.mean, True), std=average(stats.std, False),
                         summed_variance=average(stats.summed_variance, False))


def normalize_obs(stats, obs, clip: float):
    """(s - mean) / std, clipped to [-clip, clip] (element-wise, so it commutes with sign flips)."""
    return running_statistics.normalize(obs, stats, max_abs_value=clip)


def init_value_stats():
    """Running statistics of the returns (value normalisation, rl_games `normalize_value`)."""
    stats = running_statistics.init_state(jnp.zeros((1,), jnp.float32))
    return stats.replace(std_eps=jnp.zeros((), jnp.float32))


def update_value_stats(stats, returns):
    return running_statistics.update(stats, returns.reshape(-1, 1))


def normalize_value(stats, v):
    return (v - stats.mean[0]) / stats.std[0]


def denormalize_value(stats, v):
    return v * stats.std[0] + stats.mean[0]
