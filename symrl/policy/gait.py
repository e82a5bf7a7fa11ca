"""The gait of a trained policy: deterministic MJX episodes with their foot-contact timeline and joint
trajectories recorded, and the gait-symmetry metric of each (`symrl.gait`).

`record` runs N episodes from fresh resets in one jitted, vmapped scan (the trainer's evaluation,
`symrl.train.rollout.eval_episodes`, with its own recorder): per step each foot's contact flag
(the env's ``foot_contact``, its feet in the mirror pairs of ``gait_feet``) and the joint positions
in the spec's action order (an actuated joint's qpos; for tendon actuators, as the quadruped's, the
actuator lengths). Several policies of one method (the seeds of a run) share one compiled program:
their parameters are arguments of it, not constants.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import numpy as np

from symrl.gait import Gait, gait_metric


class GaitError(ValueError):
    """A task whose env has no feet to record (one line naming it)."""


@dataclasses.dataclass(frozen=True)
class GaitEpisodes:
    """What `record` returns for one policy: per episode its timelines (cut at its end) and metric."""

    feet: tuple[str, ...]
    """The feet, the columns of each contact timeline: `gait_feet`'s pairs flattened (left, right, ...)."""
    pairs: tuple[tuple[int, int], ...]
    """(left, right) column of each mirror pair."""
    contacts: list[np.ndarray]
    """Per episode [T, F] bool: the reset state and the state after each step up to its end."""
    joints: list[np.ndarray]
    """Per episode [T, J] joint positions (spec action order)."""
    lengths: np.ndarray
    """[episodes] control steps of each episode."""
    metrics: list[Gait]
    dt: float
    """Control step [s]."""

    def offsets(self) -> np.ndarray:
        """[episodes, pairs] phase offsets."""
        return np.stack([g.offsets for g in self.metrics])

    def summary(self) -> dict:
        """JSON-ready: the feet, pairs, control step, and per episode its length and `Gait.summary`."""
        return {"feet": list(self.feet), "pairs": [list(p) for p in self.pairs], "dt": self.dt,
                "episodes": [{"length": int(n), **g.summary()} for n, g in zip(self.lengths, self.metrics)]}


def has_gait(env) -> bool:
    """Whether `env` is a walking task with feet to record (``gait`` and ``foot_contact``)."""
    return bool(getattr(env, "gait", False)) and hasattr(env, "foot_contact") and hasattr(env, "gait_feet")


def joint_positions(env):
    """data -> [J] joint positions in the spec's action order: the actuated joints' qpos, or for
    actuators that drive tendons the actuator lengths (G_pos @ qpos, `actuator_length_jacobian`)."""
    import jax.numpy as jnp

    try:
        adr = env.actuator_qpos_adr
        return lambda data: data.qpos[adr]
    except ValueError:  # a tendon transmission
        g_pos = jnp.asarray(env.actuator_length_jacobian[0], jnp.float32)
        return lambda data: g_pos @ data.qpos


def feet_and_pairs(env) -> tuple[tuple[str, ...], tuple[tuple[int, int], ...]]:
    """(the feet, `gait_feet`'s mirror pairs flattened: left, right, ...; the (left, right) column of each pair)."""
    feet = tuple(f for pair in env.gait_feet for f in pair)
    return feet, tuple((2 * i, 2 * i + 1) for i in range(len(env.gait_feet)))


def record(policies: Sequence, env, n: int, seed: int = 0, length: int | None = None) -> list[GaitEpisodes]:
    """`n` deterministic episodes of each of `policies` (`symrl.policy.Policy`, one method: a run's
    seeds) on `env`, at most `length` steps each (default the env's episode length), from the resets
    of ``PRNGKey(seed)``: the same initial states and commands for every policy.

    Raises:
        GaitError: `env` has no feet (`has_gait`), or the policies are of several methods.
    """
    from symrl.train.rollout import eval_episodes

    if not getattr(env, "foot_contact", None) or not getattr(env, "gait_feet", None):
        raise GaitError(f"{getattr(env, 'spec_name', type(env).__name__)}: the env names no feet (gait_feet, "
                        "foot_contact): no gait to record")
    policies = list(policies)
    if len({p.method_name for p in policies}) > 1:
        raise GaitError(f"gait: one method's policies at a time, got {sorted({p.method_name for p in policies})}")
    feet, pairs = feet_and_pairs(env)
    q_of = joint_positions(env)
    steps = int(length or env.episode_length)
    template = policies[0]

    def recorder(state):
        data = state.pipeline_state
        return {"contact": jax.vmap(env.foot_contact)(data), "q": jax.vmap(q_of)(data)}

    @jax.jit
    def run(params, obs_stats, key):
        policy = dataclasses.replace(template, params=params, obs_stats=obs_stats)
        _, n_steps, frames = eval_episodes(env, policy, key, n, steps, recorder)
        return n_steps, frames

    ops = env.spec.operators()
    out = []
    for p in policies:
        n_steps, frames = jax.device_get(run(p.params, p.obs_stats, jax.random.PRNGKey(seed)))
        lengths = np.asarray(n_steps).astype(np.int64)
        contacts = [np.asarray(frames["contact"])[:k + 1, b] for b, k in enumerate(lengths)]
        joints = [np.asarray(frames["q"], np.float64)[:k + 1, b] for b, k in enumerate(lengths)]
        metrics = [gait_metric(c, pairs, q, ops.act_perm, ops.act_sign, feet=feet) for c, q in zip(contacts, joints)]
        out.append(GaitEpisodes(feet, pairs, contacts, joints, lengths, metrics, float(env.dt)))
    return out
