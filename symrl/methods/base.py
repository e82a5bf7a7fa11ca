"""The interface every method implements, and the minibatch it learns from.

A method owns its networks, how it samples an action, how the sample becomes the env's action,
its critic and its actor objective. The trainer (symrl.train) owns everything else (rollout, GAE,
normalisers, optimiser), so the five methods differ only where the paper says they differ.

Terms used throughout:
- *sample*: the vector the policy actually draws, and the one stored in the rollout and scored
  by the PPO ratio. For `ppo`, `aug`, `emlp` it is the action a [n]; for `sym` and `marl` it is
  the pair of virtual left-half actions (a_l, a'_r) [2h] of eqs. 5-6, and over a group G of several
  generators the |G| virtual samples, one per element, [|G| h].
- *log-prob parts*: log-density of the sample split the way the objective needs it: [K], K =
  `Method.num_parts`: [1] (one ratio) or, for `sym` and `marl`, [|G|] (one per element: [2] left and
  right for one mirror).

Over a group (docs/methods.md, "Groups of several generators"): with one mirror (|G| = 2, every spec
without ``[[generators]]``) every method runs the code of one mirror, unchanged; with |G| > 2 it takes
the group path (`Method.group_path`), whose formulas are the same ones over every element of G and give
the same numbers, bit for bit, when run on a group of two (tests/methods/test_group_methods.py).
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from symrl.methods.networks import Gaussian, normalize_obs
from symrl.symmetry import Operators, mirror_act, mirror_obs, transform_act, transform_obs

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
        fuse_mirror: how `on_both` (`on_group`) evaluates a network on s and M_s s (on the |G|
            images M_s(g_b) s): ``"on"`` one call on them stacked, ``"off"`` one call each, ``"auto"``
            on except on CPU (where two calls measured faster, bench/records/toy_cpu.md).
    """

    name: ClassVar[str]
    symmetric_stats: ClassVar[bool] = True
    """The observation normaliser is updated with every image M_s(g) s of s (s and M_s s for one mirror)
    and kept invariant under every element."""
    group_path: bool = False
    """Whether the group path runs: set from the operators, for |G| > 2. With one mirror the code of one
    mirror runs; setting this True there runs the group path instead, which gives the same numbers (the
    tests' check)."""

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
        self.group_path = ops.group_size > 2

    @property
    def act_dim(self) -> int:
        """n: the env's action size."""
        return self.ops.act_dim

    @property
    def group_size(self) -> int:
        """|G|: the order of the group of the operators (2 for one mirror)."""
        return self.ops.group_size

    @property
    def num_parts(self) -> int:
        """K: log-prob parts per sample (1: one ratio; |G| for `sym` and `marl`: one per element)."""
        return 1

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
        """mean over `obs` of ‖μ(M_s s) − M_a μ(s)‖₂, how far the policy mean is from equivariance;
        over a group, the mean of that over the non-identity elements g (M_s(g), M_a(g)).

        Logged for every method, as rsl_rl logs its mirror loss when it does not train on it: zero
        up to float rounding for `sym`, `marl` and `emlp` (equivariant by construction), whatever
        `ppo`, `aug` and `mirror` learnt. [..., obs_dim] -> scalar."""
        if self.group_path:
            return self.group_symmetry_error(params, obs_stats, obs)
        err = (self.action_mean(params, obs_stats, mirror_obs(obs, self.ops))
               - mirror_act(self.action_mean(params, obs_stats, obs), self.ops))
        return jnp.mean(jnp.linalg.norm(err, axis=-1))

    def group_symmetry_error(self, params: Params, obs_stats, obs):
        """(1/(|G| − 1)) Σ_{b≠0} mean over `obs` of ‖μ(M_s(g_b) s) − M_a(g_b) μ(s)‖₂ (`symmetry_error`
        over G). [..., obs_dim] -> scalar."""
        mu = self.action_mean(params, obs_stats, obs)
        errs = [jnp.mean(jnp.linalg.norm(self.action_mean(params, obs_stats, transform_obs(obs, self.ops, b))
                                         - transform_act(mu, self.ops, b), axis=-1))
                for b in range(1, self.group_size)]
        return sum(errs[1:], errs[0]) / (self.group_size - 1)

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

    def group_images(self, obs) -> list:
        """[M_s(g_b) s for b < |G|]: s itself first (b = 0), then M_s s (b = 1), ... [..., obs_dim] each."""
        return [obs] + [transform_obs(obs, self.ops, b) for b in range(1, self.group_size)]

    def on_group(self, fn, obs_stats, obs) -> tuple:
        """(fn(n(M_s(g_b) s)) for b < |G|), n the observation normaliser: `on_both` over the group (for one
        mirror, the same two values). obs: [..., obs_dim].

        One call on the |G| images stacked [|G|, ..., obs_dim] or |G| calls (`fuse_mirror`)."""
        images = self.group_images(obs)
        if self.fuse_mirror:
            out = fn(self.normalize(obs_stats, jnp.stack(images)))
            return tuple(out[b] for b in range(len(images)))
        return tuple(fn(self.normalize(obs_stats, x)) for x in images)
