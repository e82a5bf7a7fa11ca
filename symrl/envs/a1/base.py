"""`A1Env`: PD control, intrinsic observation and episode end of the A1 tasks; its randomisation
is `symrl.envs.a1.randomize`'s.

Observation (Table 30, then Table 31 for locomotion, then the side one-hot):
``v`` base linear velocity in the base frame (3) | ``omega`` base angular velocity, base frame
(3) | ``g`` gravity direction in the base frame (3) | ``q`` joint positions relative to q_def
(12; q_def is mirror symmetric, so q - q_def mirrors as q does) | ``qdot`` joint velocities (12)
| ``a_prev`` the policy's previous action (12) | locomotion only: ``v_target`` (vx, vy) and
``omega_target`` (yaw rate).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.a1.model import ACTUATORS, FEET, HOME, LEGS, make_full_model, make_model
from symrl.envs.a1.randomize import A1Randomization
from symrl.envs.legged import feet_on_floor, keyframe_on_floor
from symrl.envs.mjx_env import MjxParams, quat_to_mat


@dataclasses.dataclass(frozen=True)
class A1Params(MjxParams):
    """A1 parameters (spec ``[env]`` and keyword overrides). Table 7's randomisation ranges
    replace the base's relative ones (``friction_range``, ``mass_range``, ``damping_range`` and
    ``push_speed`` are not used here)."""

    n_frames: int = 4
    """Physics steps per control step: 4 x 5 ms = 50 Hz, the paper's PD rate."""
    contacts: str = "feet"
    solver_iterations: int = 2
    condim: int = 3
    """Contact dimensionality of the floor pairs (Menagerie's feet: 6)."""
    symmetric_trunk: bool = True
    """Reduce the trunk's inertial to its mirror symmetric part (see `symrl.envs.a1.model`)."""
    action_scale: float = 0.25
    """α of eq. (18): PD target = q_def + α·a [rad] (legged_gym's A1 uses 0.25)."""
    kp: float = 30.0
    """Nominal PD stiffness [N·m/rad] (centre of Table 7's [24, 36])."""
    kd: float = 0.75
    """Nominal PD damping [N·m·s/rad] (centre of Table 7's [0.6, 0.9])."""
    min_height: float = 0.10
    """The episode ends when the trunk's origin drops below this [m] (trunk half height 0.057),
    or a corner of the trunk's collision box below the floor (`A1Env._fallen`)."""
    min_hip_height: float = 0.04
    """... or a hip or thigh origin (the hip joints) below this [m]: the hip cylinder's radius."""
    min_knee_height: float = 0.02
    """... or a calf origin (the knee) below this [m]: the thigh capsule's radius (0.015) + 5 mm."""
    action_rate_cost: float = 0.01
    """Weight of |a - a_prev|^2."""
    # --- domain randomisation (Table 7), with randomize = true ---
    kp_min: float = 24.0
    """PD stiffness ~ U[kp_min, kp_max] [N·m/rad], one draw per mirror pair of actuators."""
    kp_max: float = 36.0
    kd_min: float = 0.6
    """PD damping ~ U[kd_min, kd_max] [N·m·s/rad], one draw per mirror pair of actuators."""
    kd_max: float = 0.9
    friction_min: float = 0.4
    """Floor friction coefficient ~ U[friction_min, friction_max], one draw for every pair."""
    friction_max: float = 2.0
    base_mass_range: float = 1.0
    """Added trunk mass ~ U[-r, r] [kg]."""
    hip_mass_max: float = 0.2
    """Added hip mass ~ U[0, r] [kg], one draw per mirror pair (as every link below)."""
    thigh_mass_range: float = 0.1
    """Added thigh mass ~ U[-r, r] [kg]."""
    calf_mass_range: float = 0.03
    """Added calf mass ~ U[-r, r] [kg]."""
    foot_mass_range: float = 0.01
    """Added foot mass ~ U[-r, r] [kg], on the calf body (the foot is one of its geoms)."""
    com_offset: float = 0.02
    """Link COM offset ~ U[-r, r]^3 [m], mirrored between partner links (trunk: y = 0)."""
    push_force: float = 30.0
    """Push force magnitude ~ U[0, f] [N], horizontal, direction uniform, on the trunk."""
    push_steps: int = 5
    """Control steps a push lasts (0.1 s; Table 7 gives no duration)."""
    push_interval_min: int = 250
    """Control steps between pushes ~ U{min, ..., max}: [5 s, 10 s] at 50 Hz."""
    push_interval_max: int = 500
    delay_min: float = 0.010
    """System delay ~ U[delay_min, delay_max] [s] between an action and its PD target taking
    effect, per episode; at most 2 control steps (`A1Env` keeps two previous actions)."""
    delay_max: float = 0.040


class A1Env(A1Randomization):
    """Shared model, PD control and intrinsic observation of the A1 tasks (randomisation:
    `A1Randomization`)."""

    params_cls = A1Params
    robot = "a1"
    """The robot's name, in messages."""
    make_model = staticmethod(make_model)
    """The robot's MJX model (`build_model`'s, from the parameters)."""
    make_full_model = staticmethod(make_full_model)
    """The robot's unpruned model (`deploy_model`)."""
    actuators = ACTUATORS
    """The actuators, in the spec's action order."""
    home = HOME
    """The keyframe of the default stance q_def, from which the episode starts (`_init_qpos`)."""
    base_body = "trunk"
    """The free base body: the episode end's, the pushes' and the deployment's."""
    foot_geoms = {leg: (f"{leg}_foot",) for leg in LEGS}
    """Each foot's collision geoms (the calf's foot sphere)."""
    gait_feet = (("FL", "FR"), ("RL", "RR"))
    """The feet in (left, right) mirror pairs: `foot_contact`'s order, pairs flattened."""

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        if params.randomize and params.delay_max > 2 * params.n_frames * params.timestep + 1e-9:
            raise ValueError(f"{cls.robot}: delay_max = {params.delay_max} s exceeds 2 control steps "
                             f"({2 * params.n_frames * params.timestep} s), the previous actions kept")
        return cls.make_model(params.contacts, params.solver_iterations, params.ls_iterations, params.timestep,
                              params.kp, params.kd, params.condim, params.symmetric_trunk,
                              params.n_frames * len(cls.actuators) if params.randomize else 0)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        key = mj.key(self.home).id
        # q_def in actuator order, then in the spec's action order
        act_q = mj.jnt_qposadr[mj.actuator_trnid[:, 0]]
        self._ctrl_def = jnp.asarray(mj.key_qpos[key, act_q], jnp.float32)
        self.q_def = np.asarray(mj.key_qpos[key, self.actuator_qpos_adr], np.float32)
        """[12] the default stance (spec action order) [rad]."""
        self._q_def = jnp.asarray(self.q_def)
        self._trunk = mj.body(self.base_body).id
        self._bind_bodies(mj)

    def _bind_bodies(self, mj: mujoco.MjModel) -> None:
        """The robot's own bodies and geoms that `_fallen`, `_feet` and `_hind_clearance` read: the hip
        joints (``_hips``), the knees (``_calves``), the feet's offsets and radius, the trunk's box."""
        self._hips = np.array([mj.body(f"{leg}_{link}").id for leg in LEGS for link in ("hip", "thigh")], np.int32)
        self._trunk_corners = jnp.asarray(self._box_corners(self._trunk), jnp.float32)
        self._calves = np.array([mj.body(f"{leg}_calf").id for leg in LEGS], np.int32)
        foot = mj.geom(FEET[0]).id
        self._foot_offset = jnp.asarray(mj.geom_pos[foot], jnp.float32)  # in the calf frame
        self._foot_radius = float(mj.geom_size[foot, 0])

    def _init_qpos(self, mj: mujoco.MjModel) -> np.ndarray:
        """The `home` keyframe, lowered until the lowest foot sphere rests on the floor."""
        return keyframe_on_floor(mj, self.home, [g for geoms in self.foot_geoms.values() for g in geoms])

    # --- control ----------------------------------------------------------------------------------

    def _ctrl(self, a):
        """Action (spec joint order, in [-1, 1]) -> PD targets q_def + α·a (actuator order)."""
        lo, hi = self.mj_model.actuator_ctrlrange.T
        ctrl = self._ctrl_def.at[self._aid].add(self.params.action_scale * a)
        return jnp.clip(ctrl, lo, hi)

    # --- deployment -------------------------------------------------------------------------------

    def deploy_info(self) -> dict:
        """Table 30's blocks as a controller measures them (the module docstring), the PD target of
        eq. (18) and Table 7's delay and pushes (`symrl.envs.a1.randomize`; Table
        7 has no observation noise)."""
        p = self.params
        info = super().deploy_info()
        info["base_body"] = self.base_body
        info["blocks"] = {
            "v": {"quantity": "base_linear_velocity", "frame": "base", "unit": "m/s"},
            "omega": {"quantity": "base_angular_velocity", "frame": "base", "unit": "rad/s"},
            "g": {"quantity": "gravity", "frame": "base", "unit": "1", "formula": "-R^T e_z"},
            "q": {"quantity": "joint_position", "relative_to": "default", "unit": "rad"},
            "qdot": {"quantity": "joint_velocity", "unit": "rad/s"},
            "a_prev": {"quantity": "previous_action", "unit": "1",
                       "note": "the previous control step's action, clipped to [-1, 1]; 0 at the start"},
        }
        info["action"] = {"mapping": "pd_target", "scale": p.action_scale,
                          "formula": "target = default + scale * a; ctrl = clip(target, ctrlrange); "
                                     "torque = clip(kp (ctrl - q) - kd qdot, forcerange)",
                          "default": [round(float(x), 6) for x in self.q_def]}
        T = self.control_dt
        info["randomization"] = {
            "trained_with": bool(p.randomize), "delay_s": [p.delay_min, p.delay_max],
            "delay_resolution": "physics_step",
            "observation_noise": None,
            "push": {"kind": "force", "body": self.base_body, "force_n": [0.0, p.push_force], "direction": "horizontal",
                     "duration_s": round(p.push_steps * T, 6),
                     "interval_s": [round(p.push_interval_min * T, 6), round(p.push_interval_max * T, 6)]}}
        return info

    def deploy_model(self) -> mujoco.MjModel:
        return self.make_full_model(self.control_dt)

    # --- observation ------------------------------------------------------------------------------

    def _base(self, data):
        rot = quat_to_mat(data.qpos[3:7])
        return rot, rot.T @ data.qvel[0:3], data.qvel[3:6], -rot[2, :]

    def _intrinsic(self, data, info):
        _, v, w, g = self._base(data)
        q = data.qpos[self.actuator_qpos_adr] - self._q_def
        return [v, w, g, q, data.qvel[self.actuator_dof_adr], info["prev_action"]]

    def _feet(self, data):
        """[4, 3] world positions of the foot centres (Table 29's leg order), from the calf poses."""
        return data.xpos[self._calves] + data.xmat[self._calves] @ self._foot_offset

    def foot_contact(self, data):
        """[4] bool: FL, FR, RL, RR on the floor (`symrl.envs.legged.feet_on_floor`)."""
        return feet_on_floor(self.mj_model, data, [self.foot_geoms[f] for pair in self.gait_feet for f in pair])

    def _box_corners(self, body: int) -> np.ndarray:
        """[8, 3] corners (body frame) of the box around every geom of `body` (each geom's own
        bounding box, ``geom_aabb``, carried into the body frame)."""
        mj = self.mj_model
        pts = []
        for g in np.nonzero(mj.geom_bodyid == body)[0]:
            c, h = mj.geom_aabb[g, :3], mj.geom_aabb[g, 3:]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, mj.geom_quat[g])
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            pts.append(mj.geom_pos[g] + (c + signs * h) @ rot.reshape(3, 3).T)
        pts = np.concatenate(pts)
        lo, hi = pts.min(0), pts.max(0)
        signs = np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T
        return lo + signs * (hi - lo)

    def _fallen(self, data):
        """The trunk's origin below ``min_height`` or a corner of its box (`_box_corners`) below
        the floor, a hip joint below ``min_hip_height``, or a knee below ``min_knee_height``:
        states that would need a pruned contact (trunk, hip, thigh) end the episode."""
        p = self.params
        trunk = data.xpos[self._trunk] + self._trunk_corners @ data.xmat[self._trunk].T
        return ((data.xpos[self._trunk, 2] < p.min_height) | (jnp.min(trunk[:, 2]) < 0.0)
                | (jnp.min(data.xpos[self._hips, 2]) < p.min_hip_height)
                | (jnp.min(data.xpos[self._calves, 2]) < p.min_knee_height))

    def _hind_clearance(self, data):
        """[2] the hind feet's lowest points above the floor [m]."""
        return self._feet(data)[2:, 2] - self._foot_radius

    def _height_metric(self, data):
        return {"trunk_height": data.xpos[self._trunk, 2]}
