"""`BidexEnv`: the two Shadow Hands' control and intrinsic observation (Table 24), the base of
every Bi-DexHands task; its scene is `symrl.envs.bidex.model`'s.

Action order (Table 23): left hand joints (0-19), right hand joints (20-39), left base force x, y,
z and torque x, y, z (40-45), right base (46-51). Per hand, Table 23's "wrist joint0, 1" are
WRJ2, WRJ1; "first/middle/ring finger joint0-2" are *FJ4, *FJ3 and the coupled *FJ0; "little
finger joint0-3" LFJ5, LFJ4, LFJ3, LFJ0; "thumb joint0-4" THJ5 ... THJ1 (Menagerie's names; the
Shadow numbering is one above the OpenAI model's that Bi-DexHands uses).

Observation (Table 24 per hand, left then right, then the previous action, then the task's
extrinsic blocks, then the side one-hot): ``q`` the 24 hinge angles scaled to [-1, 1] over their
ranges (Bi-DexHands' ``unscale``) | ``qdot`` 0.2 x the 24 hinge velocities | ``tau`` 10 x the
actuator torque at each hinge (``qfrc_actuator``, N·m) | ``tips`` 5 fingertips (first, middle,
ring, little, thumb distal links) x (position, quaternion (w, x, y, z), linear velocity, angular
velocity; world frame) | ``tip_wrench`` 10 x the force and torque each distal link receives from
its parent (force and torque sensors at the link origin, in the link's mirrored frame) | ``base``
the 6 base joint positions | ``prev_action`` (52).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.bidex.model import BASE_DOFS, SIDES, TIPS, build
from symrl.envs.mirror import body_frame_turns
from symrl.envs.mjx_env import MjxParams, MjxSymEnv


@dataclasses.dataclass(frozen=True)
class BidexParams(MjxParams):
    """Parameters of the Bi-DexHands tasks (spec ``[env]``, then keyword overrides)."""

    episode_length: int = 500
    n_frames: int = 4
    timestep: float = 1.0 / 240.0
    """4 x 1/240 s: control at 60 Hz, Bi-DexHands' rate."""
    solver_iterations: int = 2
    reset_noise: float = 0.0
    base_force: float = 40.0
    """Force on a hand base at |a| = 1 [N] (eqs. 14, 16's f_max)."""
    base_torque: float = 4.0
    """Torque on a hand base at |a| = 1 [N·m] (eqs. 15, 17's tau_max)."""
    base_damping: float = 80.0
    """Damping of the base slides [N·s/m]: top speed base_force / base_damping = 0.5 m/s."""
    base_rot_damping: float = 4.0
    """Damping of the base hinges [N·m·s/rad]: top rate 1 rad/s."""
    base_range: float = 0.3
    """Travel of each base slide from the default pose, +- [m]."""
    layout: str = "facing"
    """Hand placement, `LAYOUTS`."""
    base_y: float = 0.52
    """|y| of the hand bases [m]: 0.52 puts the palms' grasp points 0.18 m from y = 0 ("facing")."""
    base_x: float = 0.45
    """x of the hand bases in the "abreast" layout [m]: the grasp points 0.11 m ahead of x = 0."""
    base_z: float = 0.45
    """Height of the hand bases [m] (Bi-DexHands: 0.45)."""


class BidexEnv(MjxSymEnv):
    """The two Shadow Hands: model assembly, control and the intrinsic observation (Table 24).

    A task adds its objects and contact pairs (`_add_objects`), its extrinsic blocks
    (`_extrinsic`), reward and resets (`_reward_terms`).
    """

    params_cls = BidexParams

    @classmethod
    def _add_objects(cls, scene: mujoco.MjSpec, params) -> None:
        raise NotImplementedError

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        return build(cls, params)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        lo, hi = mj.actuator_ctrlrange[self._aid].T
        self._mid, self._half = jnp.asarray((lo + hi) / 2), jnp.asarray((hi - lo) / 2)
        hinge = {s: [j for j in range(mj.njnt) if mj.joint(j).name.startswith(f"{s}_")
                     and not mj.joint(j).name.startswith(f"{s}_base")] for s in SIDES}
        self._hand_q = np.array([mj.jnt_qposadr[hinge[s]] for s in SIDES], np.int32)  # [2, 24]
        self._hand_v = np.array([mj.jnt_dofadr[hinge[s]] for s in SIDES], np.int32)
        rng = np.array([mj.jnt_range[hinge[s]] for s in SIDES])  # [2, 24, 2]
        self._q_lo, self._q_hi = jnp.asarray(rng[..., 0]), jnp.asarray(rng[..., 1])
        self._base_q = np.array([[mj.joint(f"{s}_base_{d}").qposadr[0] for d in BASE_DOFS] for s in SIDES], np.int32)
        self._tips = np.array([[mj.body(f"{s}_{t}").id for t in TIPS] for s in SIDES], np.int32)
        turn = body_frame_turns(mj, self.mirror_tables.body_perm)
        # observed fingertip frames: the right hand's own, the left hand's turned onto the mirrored ones
        fix = np.stack([turn[self._tips[0]].transpose(0, 2, 1), np.broadcast_to(np.eye(3), (len(TIPS), 3, 3))])
        self._tip_fix = jnp.asarray(fix, jnp.float32)
        self._root = np.asarray(mj.body_rootid, np.int32)
        self._palms = np.array([mj.body(f"{s}_palm").id for s in SIDES], np.int32)
        grasp = np.array([mj.site_pos[mj.site(f"{s}_grasp").id] for s in SIDES])
        self._grasp = jnp.asarray(grasp, jnp.float32)  # in the palm frame
        self._force_adr = np.array([[mj.sensor_adr[mj.sensor(f"{s}_{t}_{k}").id] + np.arange(3)
                                     for t in TIPS for k in ("force", "torque")] for s in SIDES]).reshape(2, -1)

    @staticmethod
    def _init_qpos(mj: mujoco.MjModel) -> np.ndarray:
        """The model's qpos0: hands in their default pose, objects where the model puts them
        (`MjxSymEnv._init_qpos` would lower qpos[2], here the left hand's z slide, and put the
        hands off each other's mirror image)."""
        return mj.qpos0.copy()

    def _ctrl(self, a):
        """Normalised action (spec joint order) -> targets and motor commands (actuator order):
        the middle of each ctrlrange plus a times half its width (eq. 13; the base motors' range
        is [-1, 1], so their command is a)."""
        return jnp.zeros(self.mj_model.nu).at[self._aid].set(self._mid + self._half * a)

    def _push(self, data, info):
        """No pushes: the hands hang in the air."""
        return data, info

    # --- observation pieces -----------------------------------------------------------------

    def grasp_points(self, data):
        """[2, 3] world positions of the palms' grasp sites (left, right; Menagerie's ``grasp_site``)."""
        pos, mat = data.xpos[self._palms], data.xmat[self._palms]
        return pos + jnp.einsum("hij,hj->hi", mat, self._grasp)

    def _point_velocity(self, data, bodies, points):
        """World linear velocity of points rigidly attached to ``bodies`` (from ``cvel``)."""
        cvel = data.cvel[bodies]
        com = data.subtree_com[self._root[bodies]]
        return cvel[..., 3:] + jnp.cross(cvel[..., :3], points - com)

    def _hand_obs(self, data, h: int) -> list:
        """Table 24's blocks of hand ``h`` (0 left, 1 right)."""
        q = data.qpos[self._hand_q[h]]
        q_n = 2.0 * (q - self._q_lo[h]) / (self._q_hi[h] - self._q_lo[h]) - 1.0
        tips = self._tips[h]
        pos = data.xpos[tips]
        mat = data.xmat[tips] @ self._tip_fix[h]
        quat = jax.vmap(_mat_to_quat)(mat)
        tip_state = jnp.concatenate([pos, quat, self._point_velocity(data, tips, pos), data.cvel[tips, :3]], axis=1)
        return [q_n, 0.2 * data.qvel[self._hand_v[h]], 10.0 * data.qfrc_actuator[self._hand_v[h]],
                tip_state.reshape(-1), 10.0 * data.sensordata[self._force_adr[h]], data.qpos[self._base_q[h]]]

    def _obs_parts(self, data, info):
        return self._hand_obs(data, 0) + self._hand_obs(data, 1) + [info["prev_action"]] + self._extrinsic(data, info)

    def _extrinsic(self, data, info) -> list:
        raise NotImplementedError


    def _finger_dist(self, data, h: int, point):
        """Sum over hand h's five fingertips of their distance to ``point`` (Bi-DexHands' finger_dist)."""
        return jnp.sum(jnp.linalg.norm(data.xpos[self._tips[h]] - point, axis=-1))

    def _place(self, data, starts: dict):
        """`data` with each free joint of `starts` ({name: position}) moved to its position."""
        qpos = data.qpos
        for name, at in starts.items():
            a = int(self.mj_model.joint(name).qposadr[0])
            qpos = qpos.at[a:a + 3].set(at)
        return data.replace(qpos=qpos)


def _mat_to_quat(m):
    """Rotation matrix [3, 3] -> unit quaternion (w, x, y, z) with w >= 0 (jit-able; Shepperd's
    method without branches: the largest of the four candidates' squares picks the formula)."""
    t = jnp.stack([1 + m[0, 0] + m[1, 1] + m[2, 2], 1 + m[0, 0] - m[1, 1] - m[2, 2],
                   1 - m[0, 0] + m[1, 1] - m[2, 2], 1 - m[0, 0] - m[1, 1] + m[2, 2]])
    k = jnp.argmax(t)
    r = 0.5 * jnp.sqrt(jnp.maximum(t[k], 1e-12))
    c = jnp.stack([
        jnp.array([r, (m[2, 1] - m[1, 2]) / (4 * r), (m[0, 2] - m[2, 0]) / (4 * r), (m[1, 0] - m[0, 1]) / (4 * r)]),
        jnp.array([(m[2, 1] - m[1, 2]) / (4 * r), r, (m[0, 1] + m[1, 0]) / (4 * r), (m[0, 2] + m[2, 0]) / (4 * r)]),
        jnp.array([(m[0, 2] - m[2, 0]) / (4 * r), (m[0, 1] + m[1, 0]) / (4 * r), r, (m[1, 2] + m[2, 1]) / (4 * r)]),
        jnp.array([(m[1, 0] - m[0, 1]) / (4 * r), (m[0, 2] + m[2, 0]) / (4 * r), (m[1, 2] + m[2, 1]) / (4 * r), r]),
    ])[k]
    return c * jnp.where(c[0] < 0, -1.0, 1.0)


@dataclasses.dataclass(frozen=True)
class TableAbreastParams(BidexParams):
    """The hands abreast, palms down, their grasp points 10 cm above the table."""

    layout: str = "abreast"
    base_y: float = 0.12
    base_z: float = 0.56
