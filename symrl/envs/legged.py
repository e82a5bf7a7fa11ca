"""What the quadruped tasks share whatever the robot (dm_control's quadruped, the Unitree A1; paper
§7.6): the locomotion task's velocity command and reward terms (legged_gym's), the handstand's
reward terms, and the two tasks themselves (`Locomotion`, `Handstand`: mixins put before the
robot's base env). Each robot's folder keeps its model, control, observation and episode end.

The parameter classes are dataclass mixins: a task's parameters inherit from its robot's and from
these (``class LocomotionParams(A1Params, VelocityCommand)``), so the spec's ``[env]`` sets them.

A robot's base env provides what the tasks read: ``_base(data)`` -> (rotation [3, 3], base-frame
linear velocity [3], base-frame angular velocity [3], gravity direction in the base frame [3]),
``_intrinsic(data, info)`` (Table 30's blocks), ``_fallen(data)`` (its episode end),
``_hind_clearance(data)`` ([2] the hind feet's height above the floor [m]) and
``_height_metric(data)`` ({name: the body's height}, a diagnostic).

`feet_on_floor` is the foot-contact flag of every legged robot, the bipeds' too: each robot's base
env names its feet (``foot_geoms``, ``gait_feet``: left-right mirror pairs) and flags them
(``foot_contact``) for the gait-symmetry metric (`symrl.gait`, recorded by `symrl.policy.gait`); a
task that walks says so with ``gait = True``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

COMMAND_MIRROR = (1.0, -1.0, -1.0)
"""The mirror of a (vx, vy, yaw rate) command: the lateral speed and the yaw rate flip."""


def command_mirror(reflection) -> tuple[float, float, float]:
    """The signs of a (vx, vy, yaw rate) command under a `symrl.envs.mirror.Reflection`: (vx, vy)
    a base-frame polar vector, the yaw rate a pseudovector's z. `COMMAND_MIRROR` for the left-right
    mirror; (-1, 1, -1) for the front-hind one (the forward speed and the yaw rate flip)."""
    if reflection.axis == 1:
        return COMMAND_MIRROR
    return (float(reflection.polar[0]), float(reflection.polar[1]), float(reflection.pseudo[2]))


FOOT_TOLERANCE = 0.005
"""A foot is on the floor when the lowest point of one of its geoms is at most this above it [m]."""


def feet_on_floor(mj: mujoco.MjModel, data, feet: Sequence[Sequence[str]], tolerance: float = FOOT_TOLERANCE):
    """[len(feet)] bool: each foot (a sequence of geom names) on the floor, i.e. the lowest point of
    one of its geoms (a sphere, capsule or box, from ``geom_xpos`` / ``geom_xmat``) within
    `tolerance` of the plane geom ``floor``'s height (penetration included: contacts are soft)."""
    floor = float(mj.geom_pos[mj.geom("floor").id, 2])
    sphere, capsule, box = (int(t) for t in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE,
                                             mujoco.mjtGeom.mjGEOM_BOX))
    ids, foot = [], []
    for f, geoms in enumerate(feet):
        for name in geoms:
            g = mj.geom(name).id
            if int(mj.geom_type[g]) not in (sphere, capsule, box):
                raise ValueError(f"feet_on_floor: foot geom {name!r} is not a sphere, capsule or box")
            ids.append(g)
            foot.append(f)
    ids = np.asarray(ids, np.int32)
    types, size = np.asarray(mj.geom_type[ids], np.int32), np.asarray(mj.geom_size[ids], np.float32)
    # half extent of each geom along world z: sphere r; capsule r + half length · |axis_z|; box Σ_k size_k |R_zk|
    rz = jnp.abs(data.geom_xmat[ids, 2, :])  # [G, 3] |world z row| of each geom frame
    extent = jnp.where(types[:, None] == box, rz * size, 0.0).sum(axis=1)
    extent = extent + jnp.where(types == capsule, size[:, 1] * rz[:, 2], 0.0)
    extent = extent + jnp.where(types == box, 0.0, size[:, 0])
    touching = data.geom_xpos[ids, 2] - extent - floor <= tolerance
    of_foot = np.arange(len(feet))[:, None] == np.asarray(foot)[None, :]  # [F, G] which foot each geom is of
    return jnp.any(of_foot & touching[None, :], axis=1)


def keyframe_on_floor(mj: mujoco.MjModel, key: str, feet: Sequence[str]) -> np.ndarray:
    """[nq] the keyframe `key`'s qpos with the root lowered (qpos[2]) until the lowest of the sphere
    geoms `feet` rests on the plane geom ``floor``: a legged robot's initial pose."""
    d = mujoco.MjData(mj)
    d.qpos[:] = mj.key_qpos[mj.key(key).id]
    mujoco.mj_forward(mj, d)
    lowest = min(d.geom_xpos[mj.geom(f).id, 2] - mj.geom_size[mj.geom(f).id, 0] for f in feet)
    q = d.qpos.copy()
    q[2] -= lowest - d.geom_xpos[mj.geom("floor").id, 2]
    return q


@dataclasses.dataclass(frozen=True)
class VelocityCommand:
    """Command ranges and reward weights of the locomotion task (legged_gym's defaults)."""

    vx_max: float = 1.0
    """Commanded forward speed ~ U[-vx_max, vx_max] [m/s]."""
    vy_max: float = 0.5
    """Commanded lateral speed ~ U[-vy_max, vy_max] [m/s] (symmetric: the mirror flips it)."""
    yaw_max: float = 1.0
    """Commanded yaw rate ~ U[-yaw_max, yaw_max] [rad/s] (symmetric: the mirror flips it)."""
    tracking_sigma: float = 0.25
    lin_vel_weight: float = 1.0
    ang_vel_weight: float = 0.5
    lin_vel_z_cost: float = 2.0
    ang_vel_xy_cost: float = 0.05
    orientation_cost: float = 1.0


def sample_command(p: VelocityCommand, rng) -> jax.Array:
    """[3] (vx, vy, yaw rate), uniform in the box of `p`'s ranges, one draw per episode."""
    lim = jnp.array([p.vx_max, p.vy_max, p.yaw_max])
    return jax.random.uniform(rng, (3,), minval=-lim, maxval=lim)


def tracking_terms(p, v, w, g, cmd, action, prev_action) -> dict:
    """Reward terms of velocity tracking (base-frame velocities `v`, `w`, gravity direction `g`):
    ``tracking_lin_vel`` = lin_vel_weight · exp(-|cmd_xy - v_xy|² / σ), ``tracking_ang_vel`` =
    ang_vel_weight · exp(-(cmd_yaw - w_z)² / σ), ``cost`` = -(lin_vel_z_cost · v_z² + ang_vel_xy_cost
    · |w_xy|² + orientation_cost · |g_xy|² + action_rate_cost · |a - a_prev|²). Each is invariant
    when state and command are mirrored: (v_y, cmd_y) and (w_z, cmd_yaw) flip together. The four
    costs stay one term: adding them one by one would change the float sum (and the curves)."""
    lin = p.lin_vel_weight * jnp.exp(-jnp.sum(jnp.square(cmd[:2] - v[:2])) / p.tracking_sigma)
    ang = p.ang_vel_weight * jnp.exp(-jnp.square(cmd[2] - w[2]) / p.tracking_sigma)
    cost = (p.lin_vel_z_cost * v[2] ** 2 + p.ang_vel_xy_cost * jnp.sum(jnp.square(w[:2]))
            + p.orientation_cost * jnp.sum(jnp.square(g[:2]))
            + p.action_rate_cost * jnp.sum(jnp.square(action - prev_action)))
    return {"tracking_lin_vel": lin, "tracking_ang_vel": ang, "cost": -cost}


@dataclasses.dataclass(frozen=True)
class HandstandWeights:
    """Reward weights of the handstand task."""

    pitch_weight: float = 1.0
    """Reward for the body's forward axis pointing down: pitch_weight · (1 - x_b,z) / 2 ∈ [0, 1]."""
    feet_weight: float = 1.0
    """Reward for the hind feet's clearance: feet_weight · mean(clip((z - r) / feet_height, 0, 1))."""
    feet_height: float = 0.3
    """Clearance [m] at which a hind foot earns the full feet reward."""
    sway_cost: float = 0.05
    """Weight of |w|² + |v_xy|² (base frame)."""
    alive_bonus: float = 0.2


def handstand_terms(p, rot, v, w, hind_clearance, action, prev_action) -> dict:
    """Reward terms of the handstand: ``pitch`` = pitch_weight · (1 - x_b,z) / 2 (x_b the body's
    forward axis, the first column of `rot`; 1 pointing straight down), ``feet`` = feet_weight ·
    mean of the two hind feet's clearance scores (`hind_clearance` [2] above the floor [m]; they
    swap under the mirror and enter through their mean), ``alive``, and ``cost`` = -(sway_cost ·
    (|w|² + |v_xy|²) + action_rate_cost · |a - a_prev|²)."""
    pitch = p.pitch_weight * (1.0 - rot[2, 0]) / 2.0
    feet = p.feet_weight * jnp.mean(jnp.clip(hind_clearance / p.feet_height, 0.0, 1.0))
    cost = (p.sway_cost * (jnp.sum(jnp.square(w)) + jnp.sum(jnp.square(v[:2])))
            + p.action_rate_cost * jnp.sum(jnp.square(action - prev_action)))
    return {"pitch": pitch, "feet": feet, "alive": jnp.float32(p.alive_bonus), "cost": -cost}


class Locomotion:
    """The locomotion task: track a commanded (vx, vy, yaw rate), sampled per episode
    (``class A1Locomotion(Locomotion, A1Env)``).

    Reward (`tracking_terms`): lin_vel_weight · exp(-|cmd_xy - v_xy|² / σ) + ang_vel_weight ·
    exp(-(cmd_yaw - w_z)² / σ) - lin_vel_z_cost · v_z² - ang_vel_xy_cost · |w_xy|² - orientation_cost
    · |g_xy|² - action_rate_cost · |a - a_prev|² (base-frame velocities). Each term is invariant when
    state and command are mirrored: (v_y, cmd_y) and (w_z, cmd_yaw) flip together.
    Ends when the robot has fallen (its base env's ``_fallen``) or its body is upside down.
    """

    gait = True
    """A walking task: `symrl compare` measures its gait symmetry (`symrl.gait`)."""

    def _reset_task(self, rng, data, info):
        return data, {**info, "command": sample_command(self.params, rng)}

    def _mirror_info(self, info, generator=0):
        # a one-mirror robot's base takes one argument (`MjxSymEnv._mirror_info`)
        base = super()._mirror_info(info) if generator == 0 else super()._mirror_info(info, generator)
        return {**base, "command": info["command"] * jnp.array(command_mirror(self.mirror_reflection(generator)))}

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info) + [info["command"][0:2], info["command"][2:3]]

    def deploy_info(self) -> dict:
        """The robot's blocks, then the command blocks: (vx, vy) and the yaw rate, base frame."""
        p = self.params
        info = super().deploy_info()
        info["blocks"] = {**info["blocks"],
                          "v_target": {"quantity": "command", "command": "velocity", "entries": ["vx", "vy"],
                                       "frame": "base", "unit": "m/s", "range": [[-p.vx_max, p.vx_max],
                                                                                [-p.vy_max, p.vy_max]]},
                          "omega_target": {"quantity": "command", "command": "yaw_rate", "entries": ["yaw_rate"],
                                           "frame": "base", "unit": "rad/s", "range": [[-p.yaw_max, p.yaw_max]]}}
        return info

    def deploy_commands(self, info):
        return {"velocity": info["command"][0:2], "yaw_rate": info["command"][2:3]}

    def _reward_terms(self, data0, data, info0, info, action):
        rot, v, w, g = self._base(data)
        terms = tracking_terms(self.params, v, w, g, info["command"], action, info0["prev_action"])
        done = self._fallen(data) | (rot[2, 2] < 0.0)
        metrics = {"vx": v[0], "vy": v[1], "yaw_rate": w[2]}
        return terms, done.astype(jnp.float32), metrics


class Handstand:
    """The handstand task: balance on the forelegs, body pitched head-down, hind feet off the
    ground, with little sway. No extrinsic state (§7.6.3). ``class A1Handstand(Handstand, A1Env)``.

    Reward (`handstand_terms`): pitch_weight · (1 - x_b,z) / 2 (x_b the body's forward axis; 1 when
    it points straight down) + feet_weight · mean hind-foot clearance score + alive_bonus
    - sway_cost · (|w|² + |v_xy|²) - action_rate_cost · |a - a_prev|². The two hind feet swap
    under the mirror and enter through their mean; every other term is invariant.
    Ends when the robot has fallen (its base env's ``_fallen``).
    """

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info)

    def _reward_terms(self, data0, data, info0, info, action):
        rot, v, w, _ = self._base(data)
        hind = self._hind_clearance(data)
        terms = handstand_terms(self.params, rot, v, w, hind, action, info0["prev_action"])
        done = self._fallen(data)
        metrics = {"hind_clearance": jnp.mean(hind), **self._height_metric(data)}
        return terms, done.astype(jnp.float32), metrics
