"""`BimanualEnv`: control and intrinsic observation of the bimanual tasks (`symrl.envs.bimanual.model`).

Control. Position servos; the action a in [-1, 1] is the normalised target (Bi-DexHands' eq. 13):
target = mid + a * half of each joint's range, so a = 0 holds the home pose (the middle of every
range: hands 12 cm above the table, pointing down, grippers slightly open). Ranges mirror
(range_R = F * range_L), so the map commutes with M_a. Arm bodies use MuJoCo's gravity
compensation.

Mirror. `mirror_state` is `symrl.envs.mirror.DataMirror` (qpos/qvel/ctrl through the derived
table, free bodies pos y -> -y, quat (w, x, y, z) -> (w, -x, y, -z), linear velocity y -> -y,
angular velocity x, z -> -x, -z, body poses by their partners) plus the task's targets (the
handover goal, y -> -y). Observations read qpos/qvel and body poses only (no sites, which
DataMirror does not reflect), so obs(mirror_state(x)) == M_s(obs(x)) holds exactly for the lift.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.bimanual.model import GRIP, make_model
from symrl.envs.mjx_env import MjxParams, MjxSymEnv


def kernel(d, scale: float = 10.0):
    """A dense distance reward in (0, 1]: 1 - tanh(scale * d)."""
    return 1.0 - jnp.tanh(scale * d)


def _yaw_quat(yaw):
    return jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)])


@dataclasses.dataclass(frozen=True)
class BimanualParams(MjxParams):
    """Parameters of the bimanual tasks (spec ``[env]``, then keyword overrides)."""

    episode_length: int = 250
    n_frames: int = 4
    contacts: str = "table"
    """"table": pads also collide with the table (default); "objects": pads touch objects only."""
    solver_iterations: int = 2
    cone: str = "elliptic"
    """Friction cone: "elliptic" (mirror-equivariant, default) or "pyramidal" (see the module docstring)."""
    reset_noise: float = 0.02
    object_noise: float = 0.03
    """Half-width of the uniform noise on the objects' initial x, y [m] (and on yaw: 10x, in rad)."""


class BimanualEnv(MjxSymEnv):
    """Model, control and intrinsic observation shared by the bimanual tasks.

    Observation: ``q`` (12), ``qdot`` (12), ``grip_left`` / ``grip_right`` world grip-point
    positions (3 + 3), ``prev_action`` (12), the task's extrinsic blocks, the side one-hot (2).
    Joint-indexed blocks follow the spec's joint order (left arm, then right).
    """

    params_cls = BimanualParams
    task = ""

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        return make_model(cls.spec_name, params.contacts, params.solver_iterations, params.ls_iterations,
                          params.timestep, params.cone)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        lo, hi = mj.actuator_ctrlrange[self._aid].T
        self._mid, self._half = jnp.asarray((lo + hi) / 2), jnp.asarray((hi - lo) / 2)
        self._hands = np.array([mj.body(f"{s}_hand").id for s in ("left", "right")], np.int32)
        self._fingers = np.array([self.spec.joint_index(f"{s}_finger_a") for s in ("left", "right")])
        self._lo_f, self._hi_f = lo[self._fingers], hi[self._fingers]

    @staticmethod
    def _init_qpos(mj: mujoco.MjModel) -> np.ndarray:
        """The home pose: every arm hinge at the middle of its range (a = 0), objects at qpos0."""
        q = mj.qpos0.copy()
        for j in range(mj.njnt):
            if mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                q[mj.jnt_qposadr[j]] = mj.jnt_range[j].mean()
        return q

    def _ctrl(self, a):
        """Normalised action (spec joint order) -> position targets (actuator order)."""
        return jnp.zeros(self.mj_model.nu).at[self._aid].set(self._mid + self._half * a)

    def _push(self, data, info):
        """No pushes on a table-top task (the base's push kicks a floating root)."""
        return data, info

    # --- observation pieces -----------------------------------------------------------------

    def _grips(self, data):
        """World grip points of (left, right) hands [3], from the hand poses."""
        g = jnp.asarray(GRIP, jnp.float32)
        pos, mat = data.xpos[self._hands], data.xmat[self._hands]
        return pos[0] + mat[0] @ g, pos[1] + mat[1] @ g

    def _intrinsic(self, data, info):
        gl, gr = self._grips(data)
        return [data.qpos[self.actuator_qpos_adr], data.qvel[self.actuator_dof_adr], gl, gr, info["prev_action"]]

    def _closure(self, data):
        """(left, right) gripper closure in [0, 1] (0 = fully open)."""
        q = data.qpos[self.actuator_qpos_adr[self._fingers]]
        c = (q - self._lo_f) / (self._hi_f - self._lo_f)
        return c[0], c[1]

    def _place(self, data, name: str, pos, yaw):
        a = int(self.mj_model.joint(name).qposadr[0])
        return data.replace(qpos=data.qpos.at[a:a + 3].set(pos).at[a + 3:a + 7].set(_yaw_quat(yaw)))

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info) + self._extrinsic(data, info)

    def _extrinsic(self, data, info) -> list:
        raise NotImplementedError

    def _rest_z(self, name: str) -> float:
        return float(self.mj_model.qpos0[self.mj_model.joint(name).qposadr[0] + 2])
