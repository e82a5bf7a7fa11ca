"""Quadruped tasks on dm_control's ``suite/quadruped.xml``, the analogue of the paper's A1 (§7.6,
Tables 29-32).

The model has 12 actuators, 3 per leg: ``yaw_<leg>`` on the hip yaw joint, ``lift_<leg>`` and
``extend_<leg>`` on fixed tendons over the leg's pitch, knee and ankle joints (a fourth tendon
couples those three through an equality constraint). They are position servos (kp = 1000 with a
0.1 s first-order filter), so the action is a target, as the A1's PD targets of eq. (18): ctrl =
a (clipped to the actuator's ctrlrange; 0 is the model's default stance), at 50 Hz. Legs in
Table 29's order: front left, front right, back left, back right; per leg yaw, lift, extend
(the A1's hip, thigh, calf). The spec's joint table names these actuators; it is derived from
the kinematics (through the tendons' coefficients) and equals Table 29's pattern: yaw F = -1,
lift and extend F = +1.

Observation (Table 30, then Table 31 for locomotion, then the side one-hot):
``v`` base linear velocity in the base frame (3) | ``w`` base angular velocity, base frame (3) |
``g`` gravity direction in the base frame (3) | ``q`` actuator-space joint positions (12: the
yaw angle, the lift and extend tendon lengths, computed from qpos) | ``qdot`` their rates (12) |
``a_prev`` (12) | locomotion only: ``v_target`` (vx, vy) and ``w_target`` (yaw rate).

What was pruned for MJX speed (and why):
* The ball, the height-field terrain and its asset, the four walls: not used by these tasks.
* Every sensor (rangefinders cast 20 rays per step; IMU and force sensors are replaced by qvel).
* Contacts: every geom has contype = conaffinity = 0; only explicit floor pairs exist: the four
  toe spheres with ``contacts = "toes"`` (default, 4 contacts), every body geom with ``"body"``.
  No self-collisions. An episode ends when the torso drops below ``min_height`` or turns over
  (locomotion), so a body that would need a pruned contact ends the episode instead.
* Solver: Newton, 2 iterations, 4 line-search iterations; implicit joint damping kept (joint
  damping is 30). On an H100 at 4096 envs (bench/sim_gpu_h100.md): 0.62M env-steps/s (2.5M
  physics steps/s) with the toe pairs, 0.40M with ``"body"``.
"""

from __future__ import annotations

import dataclasses
import functools

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.legged import (COMMAND_MIRROR, HandstandWeights, VelocityCommand, handstand_terms, sample_command,
                               tracking_terms)
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat

LEGS = ("front_left", "front_right", "back_left", "back_right")
TOES = tuple(f"toe_{leg}" for leg in LEGS)


@functools.lru_cache(maxsize=8)
def make_model(contacts: str = "toes", solver_iterations: int = 2, ls_iterations: int = 4,
               timestep: float = 0.005) -> mujoco.MjModel:
    """dm_control's quadruped without ball, terrain, walls and sensors; floor pairs only."""
    spec = assets.suite_spec("quadruped")
    assets.delete_named(spec, "body", ["ball"])
    assets.delete_named(spec, "geom", ["terrain", "wall_px", "wall_py", "wall_nx", "wall_ny"])
    assets.delete_named(spec, "hfield", ["terrain"])
    assets.keep_sensors(spec, [])
    if contacts == "toes":
        geoms = TOES
    elif contacts == "body":
        geoms = [g.name for g in spec.geoms if g.name != "floor"]
    else:
        raise ValueError(f"quadruped: contacts must be 'toes' or 'body', got {contacts!r}")
    assets.floor_pairs_only(spec, "floor", geoms)
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep, implicit_damping=True)
    return spec.compile()


@dataclasses.dataclass(frozen=True)
class QuadrupedParams(MjxParams):
    """Quadruped parameters (spec ``[env]`` and keyword overrides)."""

    n_frames: int = 4
    contacts: str = "toes"
    solver_iterations: int = 2
    min_height: float = 0.25
    """The episode ends when the torso centre drops below this [m]."""
    action_rate_cost: float = 0.01
    """Weight of |a - a_prev|^2."""


class QuadrupedEnv(MjxSymEnv):
    """Shared model, control and intrinsic observation of the quadruped tasks."""

    params_cls = QuadrupedParams

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        return make_model(params.contacts, params.solver_iterations, params.ls_iterations, params.timestep)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        g_pos, g_vel = self.actuator_length_jacobian
        self._g_pos = jnp.asarray(g_pos, jnp.float32)
        self._g_vel = jnp.asarray(g_vel, jnp.float32)
        self._toes = np.array([mj.body(t).id for t in TOES], np.int32)

    def _base(self, data):
        rot = quat_to_mat(data.qpos[3:7])
        return rot, rot.T @ data.qvel[0:3], data.qvel[3:6], -rot[2, :]

    def _intrinsic(self, data, info):
        _, v, w, g = self._base(data)
        return [v, w, g, self._g_pos @ data.qpos, self._g_vel @ data.qvel, info["prev_action"]]


@dataclasses.dataclass(frozen=True)
class LocomotionParams(QuadrupedParams, VelocityCommand):
    """Locomotion parameters: command ranges and reward weights (`symrl.envs.legged.VelocityCommand`)."""

    episode_length: int = 1000


class QuadrupedLocomotion(QuadrupedEnv):
    """``quadruped-locomotion``: track a commanded (vx, vy, yaw rate), sampled per episode.

    Reward: lin_vel_weight · exp(-|cmd_xy - v_xy|² / σ) + ang_vel_weight · exp(-(cmd_yaw - w_z)² / σ)
    - lin_vel_z_cost · v_z² - ang_vel_xy_cost · |w_xy|² - orientation_cost · |g_xy|²
    - action_rate_cost · |a - a_prev|² (base-frame velocities). Each term is invariant when
    state and command are mirrored: (v_y, cmd_y) and (w_z, cmd_yaw) flip together.
    Ends when the torso is below ``min_height`` or upside down.
    """

    spec_name = "quadruped-locomotion"
    params_cls = LocomotionParams

    def _reset_task(self, rng, data, info):
        return data, {**info, "command": sample_command(self.params, rng)}

    def _mirror_info(self, info):
        return {**info, "command": info["command"] * jnp.array(COMMAND_MIRROR)}

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info) + [info["command"][0:2], info["command"][2:3]]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        rot, v, w, g = self._base(data)
        terms = tracking_terms(p, v, w, g, info["command"], action, info0["prev_action"])
        done = (data.qpos[2] < p.min_height) | (rot[2, 2] < 0.0)
        metrics = {"vx": v[0], "vy": v[1], "yaw_rate": w[2]}
        return terms, done.astype(jnp.float32), metrics


@dataclasses.dataclass(frozen=True)
class HandstandParams(QuadrupedParams, HandstandWeights):
    """Handstand parameters: reward weights (`symrl.envs.legged.HandstandWeights`)."""

    episode_length: int = 500


class QuadrupedHandstand(QuadrupedEnv):
    """``quadruped-handstand``: balance on the forelegs, body pitched head-down, hind toes off the
    ground, with little sway. No extrinsic state (§7.6.3).

    Reward: pitch_weight · (1 - x_b,z) / 2 (x_b the body's forward axis; 1 when it points
    straight down) + feet_weight · mean hind-toe clearance score + alive_bonus
    - sway_cost · (|w|² + |v_xy|²) - action_rate_cost · |a - a_prev|². The two hind toes swap
    under the mirror and enter through their mean; every other term is invariant.
    Ends when the torso is below ``min_height``.
    """

    spec_name = "quadruped-handstand"
    params_cls = HandstandParams

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info)

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        rot, v, w, _ = self._base(data)
        radius = float(self.mj_model.geom_size[self.mj_model.geom("toe_back_left").id, 0])
        hind = data.xpos[self._toes[2:], 2] - radius
        terms = handstand_terms(p, rot, v, w, hind, action, info0["prev_action"])
        done = data.qpos[2] < p.min_height
        metrics = {"hind_clearance": jnp.mean(hind), "torso_height": data.qpos[2]}
        return terms, done.astype(jnp.float32), metrics
