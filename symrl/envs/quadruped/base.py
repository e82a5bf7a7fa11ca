"""`QuadrupedEnv`: control, observation and episode end of the quadruped tasks.

Observation (Table 30, then Table 31 for locomotion, then the side one-hot):
``v`` base linear velocity in the base frame (3) | ``w`` base angular velocity, base frame (3) |
``g`` gravity direction in the base frame (3) | ``q`` actuator-space joint positions (12: the
yaw angle, the lift and extend tendon lengths, computed from qpos) | ``qdot`` their rates (12) |
``a_prev`` (12) | locomotion only: ``v_target`` (vx, vy) and ``w_target`` (yaw rate).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.legged import feet_on_floor
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat
from symrl.envs.quadruped.model import TOES, make_model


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
    foot_geoms = {t: (t,) for t in TOES}
    """Each foot's collision geoms (its toe sphere)."""
    gait_feet = (("toe_front_left", "toe_front_right"), ("toe_back_left", "toe_back_right"))
    """The feet in (left, right) mirror pairs: `foot_contact`'s order, pairs flattened."""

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
        self._toe_radius = float(mj.geom_size[mj.geom("toe_back_left").id, 0])

    def _base(self, data):
        rot = quat_to_mat(data.qpos[3:7])
        return rot, rot.T @ data.qvel[0:3], data.qvel[3:6], -rot[2, :]

    def _intrinsic(self, data, info):
        _, v, w, g = self._base(data)
        return [v, w, g, self._g_pos @ data.qpos, self._g_vel @ data.qvel, info["prev_action"]]

    def foot_contact(self, data):
        """[4] bool: the toes of `gait_feet` on the floor (`symrl.envs.legged.feet_on_floor`)."""
        return feet_on_floor(self.mj_model, data, [self.foot_geoms[f] for pair in self.gait_feet for f in pair])

    def _fallen(self, data):
        """The torso centre below ``min_height``."""
        return data.qpos[2] < self.params.min_height

    def _hind_clearance(self, data):
        """[2] the hind toes' height above the floor [m]."""
        return data.xpos[self._toes[2:], 2] - self._toe_radius

    def _height_metric(self, data):
        return {"torso_height": data.qpos[2]}
