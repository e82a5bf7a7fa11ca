"""`HumanoidEnv`: control and intrinsic observation of the humanoid tasks on either model
(`symrl.envs.humanoid.model`).

Observation (Tables 10-12 adapted; the spec's blocks in this order):
``h`` torso height (1) | ``v_loc`` torso linear velocity in the torso frame (3) | ``w_loc`` torso
angular velocity in the torso frame (3) | ``quat`` torso orientation (w, x, y, z) (4) | ``q``,
``qdot`` actuated joint angles and speeds (21 + 21) | ``tau`` joint torques = qfrc_actuator at
the joints (21) | ``f_L``, ``f_R`` foot force/torque (6 + 6) | ``a_prev`` (21) | task extrinsic
| side one-hot (2).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.humanoid.model import FT_SENSORS, MODELS, make_model
from symrl.envs.legged import feet_on_floor
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat


@dataclasses.dataclass(frozen=True)
class HumanoidParams(MjxParams):
    """Humanoid parameters (spec ``[env]`` and keyword overrides)."""

    n_frames: int = 3
    model: str = "dm_control"
    """Which humanoid (a key of `MODELS`): "dm_control" (suite/humanoid.xml) or "isaacgymenvs"
    (nv_humanoid.xml, the paper's CG humanoid: the cg-humanoid-* specs)."""
    forward_weight: float = 1.25
    """Reward per m/s of centre-of-mass velocity along +x (run)."""
    alive_bonus: float = 5.0
    """Reward per step while the episode goes on."""
    ctrl_cost: float = 0.1
    """Weight of |a|^2."""
    min_height: float = 0.9
    """The episode ends when the torso height leaves [min_height, max_height] [m] ..."""
    max_height: float = 2.0
    min_body_height: float = 0.15
    """... or when any body but the feet has its origin this close to the floor [m]: those bodies
    have no floor contacts by default, so touching the floor ends the episode instead."""


class HumanoidEnv(MjxSymEnv):
    """Shared model, control and intrinsic observation of the humanoid tasks."""

    params_cls = HumanoidParams
    foot_geoms = {"left": ("left_left_foot", "right_left_foot"), "right": ("left_right_foot", "right_right_foot")}
    """Each foot's collision geoms (its two capsules)."""
    gait_feet = (("left", "right"),)
    """The feet as a (left, right) mirror pair: `foot_contact`'s order."""

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        if params.model not in MODELS:
            raise ValueError(f"humanoid: env.model must be one of {sorted(MODELS)}, got {params.model!r}")
        return make_model(params.contacts, params.solver_iterations, params.ls_iterations, params.timestep,
                          params.model)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        adr = {n: int(mj.sensor(n).adr[0]) for n in FT_SENSORS}
        self._ft_l = np.r_[adr["left_ankle_force"]:adr["left_ankle_force"] + 3,
                           adr["left_ankle_torque"]:adr["left_ankle_torque"] + 3].astype(np.int32)
        self._ft_r = np.r_[adr["right_ankle_force"]:adr["right_ankle_force"] + 3,
                           adr["right_ankle_torque"]:adr["right_ankle_torque"] + 3].astype(np.int32)
        self._torso = mj.body("torso").id
        feet = {mj.body("left_foot").id, mj.body("right_foot").id}
        self._upper = np.array([b for b in range(1, mj.nbody) if b not in feet], np.int32)

    def _intrinsic(self, data, info):
        qpos, qvel = data.qpos, data.qvel
        rot = quat_to_mat(qpos[3:7])
        q, v = self.actuator_qpos_adr, self.actuator_dof_adr
        return [qpos[2:3], rot.T @ qvel[0:3], qvel[3:6], qpos[3:7], qpos[q], qvel[v], data.qfrc_actuator[v],
                data.sensordata[self._ft_l], data.sensordata[self._ft_r], info["prev_action"]]

    def foot_contact(self, data):
        """[2] bool: the left and right foot on the floor (`symrl.envs.legged.feet_on_floor`)."""
        return feet_on_floor(self.mj_model, data, [self.foot_geoms[f] for pair in self.gait_feet for f in pair])

    def deploy_info(self) -> dict:
        """The intrinsic blocks as a controller measures them (the module docstring) and the
        action as a normalised torque, torque = gear · a (eq. 10)."""
        info = super().deploy_info()
        info["base_body"] = "torso"
        info["blocks"] = {
            "h": {"quantity": "base_height", "unit": "m", "note": "the torso origin's height above the floor"},
            "v_loc": {"quantity": "base_linear_velocity", "frame": "base", "unit": "m/s"},
            "w_loc": {"quantity": "base_angular_velocity", "frame": "base", "unit": "rad/s"},
            "quat": {"quantity": "base_orientation", "frame": "world", "unit": "1", "note": "(w, x, y, z)"},
            "q": {"quantity": "joint_position", "unit": "rad"},
            "qdot": {"quantity": "joint_velocity", "unit": "rad/s"},
            "tau": {"quantity": "joint_torque", "unit": "N·m", "note": "the actuators' torques at the joints"},
            "f_L": {"quantity": "sensor", "sensors": list(FT_SENSORS[:2]), "frame": "left foot", "unit": "N, N·m"},
            "f_R": {"quantity": "sensor", "sensors": list(FT_SENSORS[2:]), "frame": "right foot", "unit": "N, N·m"},
            "a_prev": {"quantity": "previous_action", "unit": "1"}}
        info["action"] = {"mapping": "torque", "formula": "ctrl = clip(a, ctrlrange); torque = gear * ctrl"}
        return info

    def deploy_model(self) -> mujoco.MjModel:
        from symrl.envs.mjx_env import full_model

        return full_model(MODELS[self.params.model](), self.control_dt)

    def _healthy(self, data):
        p, z = self.params, data.qpos[2]
        return (z > p.min_height) & (z < p.max_height) & (jnp.min(data.xpos[self._upper, 2]) > p.min_body_height)
