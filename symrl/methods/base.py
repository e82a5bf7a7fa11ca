"""The interface every method implements, and the minibatch it learns from.

A method owns its networks, how it samples an action, how the sample becomes the env's action,
its critic and its actor objective. The trainer (symrl.train) owns everything else (rollout, GAE,
normalisers, optimiser), so the five methods differ only where the paper says they differ.

Terms used throughout:
- *sample*: the vector the policy actually draws, and the one stored in the rollout and scored
  by the PPO ratio. For `ppo`, `aug`, `emlp` it is the action a [n]; for `sym` and `marl` it is
  the pair of virtual left-half actions (a_l, a'_r) [2h] of eqs. 5-6.
- *log-prob parts*: log-density of the sample split the way the objective needs it: [1] (one
  ratio) or [2] (left, right).
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from symrl.methods.networks import Gaussian, normalize_obs
from symrl.symmetry import Operators, mirror_act, mirror_obs

Params = Any


@struct.dataclass
class Batch:
    """A flat batch of transitions as the actor-critic loss sees it. B = batch size."""

    obs: jax.Array
    """[B, obs_dim] raw observations."""
    sample: jax.Array
    """[B, D] what the policy sampled (see module docstring)."""
    old_logp: jax.Array
    """[B, K] log-prob parts under the rollout policy."""
    old_mean: jax.Array
    """[B, D] mean of the rollout policy (for the KL of the adaptive learning rate)."""
    old_log_std: jax.Array
    """[B, D] log-std of the rollout policy."""
    advantage: jax.Array
    """[B] GAE advantage (normalised over the iteration's batch)."""
    returns: jax.Array
    """[B] GAE return targets (unnormalised)."""
    old_value: jax.Array
    """[B] critic value at collection (unnormalised)."""


class Method(abc.ABC):
    """Networks, sampling, critic and actor objective of one method.

    Args:
        ops: the task's symmetry operators.
        actor_hidden, critic_hidden: hidden-layer widths.
        activation: hidden activation (``"elu"``).
        init_log_std: initial value of the state-independent log-std parameter.
        obs_clip: normalised observations are clipped to ±obs_clip.
        fuse_mirror: how `on_both` evaluates a network on s and M_s s: ``"on"`` one call on the
            two stacked, ``"off"`` two calls, ``"auto"`` on except on CPU (where two calls
            measured faster, bench/records/toy_cpu.md).
    """

    name: ClassVar[str]
    num_parts: ClassVar[int] = 1
    """K: log-prob parts per sample (1: one ratio; 2: left and right)."""
    symmetric_stats: ClassVar[bool] = True
    """The observation normaliser is updated with s and M_s s and kept symmetric."""

    def __init__(self, ops: Operators, actor_hidden: Sequence[int] = (64, 64), critic_hidden: Sequence[int] = (64, 64),
                 activation: str = "elu", init_log_std: float = 0.0, obs_clip: float = 5.0,
                 fuse_mirror: str = "auto"):
        if fuse_mirror not in ("auto", "on", "off"):
            raise ValueError(f"fuse_mirror: expected auto, on or off, got {fuse_mirror!r}")
        self.ops = ops
        self.fuse_mirror = jax.default_backend() != "cpu" if fuse_mirror == "auto" else fuse_mirror == "on"
        self.actor_hidden = tuple(actor_hidden)
        self.critic_hidden = tuple(critic_hidden)
        self.activation = activation
        self.init_log_std = init_log_std
        self.obs_clip = obs_clip

    @property
    def act_dim(self) -> int:
        """n: the env's action size."""
        return self.ops.act_dim

    @property
    @abc.abstractmethod
    def sample_dim(self) -> int:
        """D: size of the sampled vector."""

    @abc.abstractmethod
    def init(self, key) -> Params:
        """Random parameters (a pytree of arrays)."""

    @abc.abstractmethod
    def policy(self, params: Params, obs_stats, obs) -> Gaussian:
        """The distribution of the sample given raw observations [..., obs_dim]."""

    @abc.abstractmethod
    def value(self, params: Params, obs_stats, obs):
        """Critic in normalised-value units. [..., obs_dim] -> [...]."""

    @abc.abstractmethod
    def objective(self, logp, old_logp, advantage, clip: float):
        """Per-sample actor objective J (to maximise). logp, old_logp: [B, K]; advantage [B] -> [B]."""

    def env_action(self, sample):
        """The physical action sent to the env (before clipping to [-1, 1]). [..., D] -> [..., n]."""
        return sample

    def log_prob(self, dist: Gaussian, sample):
        """Log-prob parts of `sample`. [..., D] -> [..., K]."""
        return jnp.sum(dist.log_prob(sample), axis=-1, keepdims=True)

    def augment(self, batch: Batch) -> Batch:
        """The minibatch the loss is computed on (only `aug` changes it)."""
        return batch

    def extra_loss(self, params: Params, obs_stats, batch: Batch):
        """A term added to the loss of every minibatch (only `mirror` has one). -> scalar."""
        return jnp.zeros((), jnp.float32)

    def action_mean(self, params: Params, obs_stats, obs):
        """μ(s): the policy's mean physical action, `env_action` of the sample's mean (before the
        clip to [-1, 1]). [..., obs_dim] -> [..., n]."""
        return self.env_action(self.policy(params, obs_stats, obs).mean)

    def symmetry_error(self, params: Params, obs_stats, obs):
        """mean over `obs` of ‖μ(M_s s) − M_a μ(s)‖₂, how far the policy mean is from equivariance.

        Logged for every method, as rsl_rl logs its mirror loss when it does not train on it: zero
        up to float rounding for `sym`, `marl` and `emlp` (equivariant by construction), whatever
        `ppo`, `aug` and `mirror` learnt. [..., obs_dim] -> scalar."""
        err = (self.action_mean(params, obs_stats, mirror_obs(obs, self.ops))
               - mirror_act(self.action_mean(params, obs_stats, obs), self.ops))
        return jnp.mean(jnp.linalg.norm(err, axis=-1))

    # --- helpers ---------------------------------------------------------------------------------

    def normalize(self, obs_stats, obs):
        return normalize_obs(obs_stats, obs, self.obs_clip)

    def on_both(self, fn, obs_stats, obs):
        """(fn(n(s)), fn(n(M_s s))), n the observation normaliser. obs: [..., obs_dim].

        One call on the stacked pair [2, ..., obs_dim] or two calls (`fuse_mirror`)."""
        if self.fuse_mirror:
            both = fn(self.normalize(obs_stats, jnp.stack([obs, mirror_obs(obs, self.ops)])))
            return both[0], both[1]
        return fn(self.normalize(obs_stats, obs)), fn(self.normalize(obs_stats, mirror_obs(obs, self.ops)))
