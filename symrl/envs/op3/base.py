"""`Op3Env`: eq. (11) control, the stacked observation and the mirror of the OP3 tasks; its
randomisation is `symrl.envs.op3.randomize`'s.

Control (§7.3.2). The action a ∈ [-1, 1]^20 (Table 14 order) is a normalised target: with
unnorm(a) = lo + (a + 1)/2 · (hi - lo) onto each joint's limits and q~ the target joint position,
eq. (11) q~ = 0.8 q~_prev + 0.2 unnorm(a) (`Op3Params.target_smoothing` = 0.8). op3.xml has no
joint ranges; the limits are its servos' ctrlrange [-3.141592, 3.141592], so unnorm(a) =
3.141592 a and a = 0 draws every target toward the straight-legged T pose at q = 0. q~ is the
servo's ctrl (a PD loop: τ = kp (q~ - q) - damping · q̇, clipped to ±5 N·m), held for one
control step of 5 physics steps of 5 ms: 40 Hz. q~_prev is kept in ``info["qtilde"]`` (Table 14
order) and mirrors through the joint table. An episode starts from `STANCE` (knees bent 0.8 rad,
arms lowered 1.2 rad), lowered onto the floor, with q~_prev = that stance; the servos hold it, and
with a = 0, while q~ relaxes to the T pose, the robot stays up (``tests/envs/test_op3.py``: 1.5 s with
the randomisation on; 2 s seen without).

Observation: five time slices, newest first (§7.3.1/7.3.3: "the intrinsic states (and the
extrinsic states) from the previous five time steps are stacked"): the intrinsic slices
``omega_loc_t<k>`` torso angular velocity in the torso (IMU) frame (3) | ``g_loc_t<k>`` gravity
direction in that frame (3) | ``q_t<k>`` joint positions (20) | ``qtilde_prev_t<k>`` the target
q~ the next action filters (20), for k = 0..4, then the extrinsic slices (locomotion:
``d_loc_t<k>`` the target heading direction in the torso frame (3); pickup:
``p_box_t<k>``, ``u_box_t<k>``, ``f_box_t<k>`` the box's position, up (+z) and forward (+x) axes in
the torso frame (3 + 3 + 3)), then the side one-hot. Slice 0 is computed from the current state;
slices 1-4 are the previous steps' slice 0 (``info["hist_intr"]``, ``info["hist_extr"]``, filled
with the initial slice at reset), mirrored in `mirror_state` by the physical rules (angular
velocity a pseudovector in the torso frame, gravity and box/heading vectors polar, joint blocks
by the joint table), so each slice mirrors as one time step of Table 15-17 does. The slice count
is `Op3Env.history` (5); a subclass with ``history = 1`` observes one step, as the printed tables
do (docs/audits/op3.md audits the transcriptions on such an env).

q and q~_prev have 20 entries, not Table 15's printed 18. 18 = 20 minus the two head joints, and
the printed total 42 = 3 + 3 + 18 + 18 agrees, so the paper's implementation most likely left the
head out of the state. Here the head stays in: it is actuated (a ∈ R^20, eq. 11 filters all 20
targets), it carries 0.148 kg (4.7 % of the robot) at its top, so its pose moves the centre of
mass the balance depends on, and without q~_prev of the head its target, a function of all past
actions through eq. 11, would be hidden state. The head joints map to themselves, so keeping
them changes no other entry of the operators.

"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.base import REWARD_PREFIX
from symrl.envs.legged import feet_on_floor
from symrl.envs.mirror import POLAR, PSEUDO
from symrl.envs.mjx_env import MjxParams, quat_to_mat
from symrl.envs.op3.model import FEET, FOOT_BODIES, STANCE, make_full_model, make_model
from symrl.envs.op3.randomize import Op3Randomization

HISTORY = 5
"""Time slices of the observation (§7.3.1: the previous five time steps)."""


@dataclasses.dataclass(frozen=True)
class Op3Params(MjxParams):
    """OP3 parameters (spec ``[env]``, then keyword overrides). The base's friction_range,
    mass_range, damping_range and push_speed are not used: OP3 randomises as Table 5 lists."""

    episode_length: int = 1000
    n_frames: int = 5
    """5 physics steps of 5 ms: 40 Hz control (§7.3.2)."""
    solver_iterations: int = 1
    cone: str = "pyramidal"
    """Friction cone: "pyramidal" or "elliptic" (see `symrl.envs.op3.model`)."""
    target_smoothing: float = 0.8
    """Eq. (11): q~ = target_smoothing · q~_prev + (1 - target_smoothing) · unnorm(a)."""
    min_height: float = 0.16
    """The episode ends when the torso origin is below this [m] (0.26 in the stance) ..."""
    min_upright: float = 0.5
    """... or the torso's up axis has a z component below this ..."""
    min_body_height: float = 0.04
    """... or any body origin but the feet' is this close to the floor [m] (only the feet touch it)."""
    action_rate_cost: float = 0.005
    """Weight of |a - a_prev|^2."""
    alive_bonus: float = 1.0
    """Reward per step while the episode goes on."""
    upright_weight: float = 0.5
    """Reward per unit of the torso up axis' z component."""
    # Table 5
    kp_min: float = 11.0
    """Servo stiffness kp ~ U[kp_min, kp_max] [N·m/rad] (Menagerie: 21.1)."""
    kp_max: float = 21.5
    kd_min: float = 0.2
    """Servo derivative gain kd ~ U[kd_min, kd_max] [N·m·s/rad] (Menagerie: 0; passive damping 1.084 stays)."""
    kd_max: float = 0.5
    floor_friction_min: float = 0.5
    """Sliding friction of the floor pairs ~ U[min, max] (Menagerie: 1)."""
    floor_friction_max: float = 1.0
    delay_min: float = 0.025
    """System delay ~ U[delay_min, delay_max] [s], in whole control steps (25 ms)."""
    delay_max: float = 0.1
    joint_offset: float = 2.9
    """Encoder offset δ ~ U[-joint_offset, joint_offset] [deg] per joint (mirror-symmetric draw)."""
    imu_offset: float = 2.0
    """IMU rotation by U[0, imu_offset] [deg] about a random axis."""
    payload_max: float = 0.5
    """Added weight ~ U[0, payload_max] [kg] ..."""
    payload_offset: float = 0.075
    """... at the torso's centre of mass + U[-payload_offset, payload_offset]^3 [m]."""
    push_force_min: float = 2.0
    """Push force magnitude ~ U[min, max] [N], horizontal, uniformly random direction."""
    push_force_max: float = 5.0
    push_duration: float = 0.1
    """How long a push lasts [s] (not in Table 5)."""
    push_interval_min: int = 120
    """Control steps between pushes ~ U{min, ..., max}: 3-5 s at 40 Hz."""
    push_interval_max: int = 200


class Op3Env(Op3Randomization):
    """Model, eq. (11) control and the stacked intrinsic observation of the OP3 tasks (randomisation:
    `Op3Randomization`). A task defines `_reset_command`, `_extrinsic` (3-vectors, polar in the torso
    frame), `_reward_terms` and, for commands in ``info``, `_mirror_command`."""

    params_cls = Op3Params
    task = "locomotion"
    history = HISTORY
    """Time slices in the observation (a subclass with 1 observes one step, as the printed tables)."""
    intrinsic_dim = 3 + 3 + 20 + 20
    extrinsic_dim = 3
    foot_geoms = {"left": FEET[:2], "right": FEET[2:]}
    """Each foot's collision geoms (the ankle roll link's two sole boxes)."""
    gait_feet = (("left", "right"),)
    """The feet as a (left, right) mirror pair: `foot_contact`'s order."""

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        return make_model(cls.task, params.contacts, params.solver_iterations, params.ls_iterations,
                          params.timestep, params.cone, getattr(params, "box_mass", 0.1))

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        want = self.history * (self.intrinsic_dim + self.extrinsic_dim) + (2 if self.spec.side_onehot else 0)
        if self.spec.obs_dim != want:
            raise ValueError(f"{self.spec.path}: obs has {self.spec.obs_dim} entries; {type(self).__name__} emits "
                             f"{self.history} slices of {self.intrinsic_dim} intrinsic + {self.history} of "
                             f"{self.extrinsic_dim} extrinsic entries (+ one-hot) = {want}")
        mj = self.mj_model
        lo, hi = mj.actuator_ctrlrange[self._aid].T
        self._lo, self._hi = jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32)
        self._torso = mj.body("body_link").id
        robot = [b for b in range(1, mj.nbody) if mj.body_rootid[b] == self._torso and b != self._payload]
        feet = {mj.body(n).id for n in FOOT_BODIES}
        self._upper = np.array([b for b in robot if b not in feet], np.int32)

    # --- the initial pose -----------------------------------------------------------------------

    def stance(self) -> np.ndarray:
        """[20] initial joint angles in the spec's joint order [rad]: `STANCE` on the left, F x that
        on the right (the partner by the joint table), 0 elsewhere: a mirror-symmetric pose."""
        out = np.zeros(len(self.spec.joints))
        for i, j in enumerate(self.spec.joints):
            if j.name in STANCE:
                out[i] = STANCE[j.name]
                out[j.to] = j.flip * STANCE[j.name]
        return out

    def _init_qpos(self, mj: mujoco.MjModel) -> np.ndarray:
        """`stance` with the torso lowered until the lowest sole corner rests on the floor (z = 0)."""
        q = mj.qpos0.copy()
        jnt = mj.actuator_trnid[self._aid, 0]
        q[mj.jnt_qposadr[jnt]] = self.stance()
        d = mujoco.MjData(mj)
        d.qpos[:] = q
        mujoco.mj_kinematics(mj, d)
        soles = [mj.geom(n).id for n in FEET]
        lowest = min(d.geom_xpos[g, 2] - np.abs(d.geom_xmat[g].reshape(3, 3)[2]) @ mj.geom_size[g] for g in soles)
        q[2] -= lowest
        return q

    def foot_contact(self, data):
        """[2] bool: the left and right foot on the floor (`symrl.envs.legged.feet_on_floor`)."""
        return feet_on_floor(self.mj_model, data, [self.foot_geoms[f] for pair in self.gait_feet for f in pair])

    # --- control --------------------------------------------------------------------------------

    def unnorm(self, a):
        """Normalised action [-1, 1] -> joint target [rad] on the joint limits (spec joint order)."""
        return self._lo + (a + 1.0) * 0.5 * (self._hi - self._lo)

    def filter_target(self, qtilde_prev, a):
        """Eq. (11): the new target q~ from the previous one and the action (spec joint order)."""
        k = self.params.target_smoothing
        return k * qtilde_prev + (1.0 - k) * self.unnorm(a)

    def _ctrl(self, target):
        """Joint targets [rad] (spec joint order) -> ctrl (actuator order), clipped to ctrlrange."""
        lo, hi = self.mj_model.actuator_ctrlrange.T
        return jnp.clip(jnp.zeros(self.mj_model.nu).at[self._aid].set(target), lo, hi)

    def step(self, state, action):
        """One control step: eq. (11) target, (randomised: delayed, offset, pushed) servo targets
        held for n_frames physics steps, the history shifted, reward and divergence guard as
        `MjxSymEnv.step`."""
        p = self.params
        a = jnp.clip(action, -1.0, 1.0)
        data0, info0 = state.pipeline_state, state.info
        info = dict(info0)
        target = self.filter_target(info0["qtilde"], a)
        info["qtilde"] = applied = target
        if p.randomize:
            info["target_buf"] = buf = jnp.concatenate([target[None], info0["target_buf"][:-1]])
            applied = buf[info0["dr"]["delay"]] - info0["dr"]["offset"]
            force = jnp.where(info0["push_left"] > 0, info0["push_force"], 0.0)
            data0 = data0.replace(xfrc_applied=data0.xfrc_applied.at[self._torso, 0:3].set(force))
        data = self.pipeline_step(data0, self._ctrl(applied), self._model(info0))
        if p.randomize:
            info = self._advance_push(info)
        info["prev_action"] = a
        h = self.history - 1
        info["hist_intr"] = jnp.concatenate([self._intrinsic(data0, info0)[None], info0["hist_intr"]])[:h]
        info["hist_extr"] = jnp.concatenate([self._extrinsic(data0, info0)[None], info0["hist_extr"]])[:h]
        info = self._update_task(data, info)
        reward, done, metrics = self._reward(data0, data, info0, info, a)
        obs = self._obs(data, info)
        diverged = ~(jnp.all(jnp.isfinite(obs)) & (jnp.max(jnp.abs(data.qvel)) <= p.max_speed))
        done = jnp.maximum(done, diverged.astype(jnp.float32))
        reward = jnp.where(diverged, 0.0, reward)
        metrics = {k: jnp.where(diverged, 0.0, v) if k.startswith(REWARD_PREFIX) else v for k, v in metrics.items()}
        metrics = {**state.metrics, **metrics}
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)

    # --- deployment -----------------------------------------------------------------------------

    def deploy_info(self) -> dict:
        """The intrinsic slices as a controller measures them (the module docstring; slice k is slice
        0 of k control steps ago), eq. (11)'s filter and Table 5's delay, encoder and IMU offsets and
        pushes (`symrl.envs.op3.randomize`)."""
        p = self.params
        info = super().deploy_info()
        info["base_body"] = "body_link"
        blocks = {}
        for k in range(self.history):
            h = {"history": k} if k else {}
            blocks.update({
                f"omega_loc_t{k}": {"quantity": "base_angular_velocity", "frame": "base", "unit": "rad/s", **h},
                f"g_loc_t{k}": {"quantity": "gravity", "frame": "base", "unit": "1", "formula": "-R^T e_z", **h},
                f"q_t{k}": {"quantity": "joint_position", "unit": "rad", **h},
                f"qtilde_prev_t{k}": {"quantity": "previous_target", "unit": "rad",
                                      "note": "the target of eq. (11) the next action filters", **h}})
            if k:
                for name in ("omega_loc", "g_loc", "q", "qtilde_prev"):
                    blocks[f"{name}_t{k}"]["slice_of"] = f"{name}_t0"
        info["blocks"] = blocks
        lo, hi = self.mj_model.actuator_ctrlrange[self._aid].T
        info["action"] = {"mapping": "filtered_pd_target", "smoothing": p.target_smoothing,
                          "formula": "target = smoothing * target_prev + (1 - smoothing) * (target_low + (a + 1) / 2 "
                                     "* (target_high - target_low)); ctrl = clip(target, ctrlrange); the first "
                                     "target_prev is the default (the stance)",
                          "target_low": [float(x) for x in lo], "target_high": [float(x) for x in hi],
                          "default": [round(float(x), 6) for x in self.stance()]}
        T = self.control_dt
        info["randomization"] = {
            "trained_with": bool(p.randomize), "delay_s": [round(s * T, 6) for s in self._delay_steps],
            "delay_resolution": "control_step",
            "observation_noise": {"joint_offset_rad": round(np.radians(p.joint_offset), 9),
                                  "imu_rotation_deg": p.imu_offset,
                                  "note": "per episode: encoders read q + offset (the servos drive that reading), "
                                          "the IMU's angular velocity and gravity are rotated by up to this angle"},
            "push": {"kind": "force", "body": "body_link", "force_n": [p.push_force_min, p.push_force_max],
                     "direction": "horizontal", "duration_s": round(self._push_steps * T, 6),
                     "interval_s": [round(p.push_interval_min * T, 6), round(p.push_interval_max * T, 6)]}}
        return info

    def deploy_model(self) -> mujoco.MjModel:
        return make_full_model(self.control_dt)

    # --- observation ----------------------------------------------------------------------------

    def _rot(self, data):
        return quat_to_mat(data.qpos[3:7])

    def _intrinsic(self, data, info):
        """[46] one intrinsic time slice: ω and gravity in the IMU frame, q (+ encoder offset), q~_prev."""
        rot = self._rot(data)
        w, g = data.qvel[3:6], -rot[2, :]
        q = data.qpos[self.actuator_qpos_adr]
        if self.params.randomize:
            imu = info["dr"]["imu"]
            w, g, q = imu.T @ w, imu.T @ g, q + info["dr"]["offset"]
        return jnp.concatenate([w, g, q, info["qtilde"]])

    def _extrinsic(self, data, info):
        """[extrinsic_dim] one extrinsic time slice (3-vectors in the torso frame)."""
        raise NotImplementedError

    def _obs_parts(self, data, info):
        intr = jnp.concatenate([self._intrinsic(data, info)[None], info["hist_intr"]])
        extr = jnp.concatenate([self._extrinsic(data, info)[None], info["hist_extr"]])
        return [intr.reshape(-1), extr.reshape(-1)]

    # --- reset and task -------------------------------------------------------------------------

    def _reset_command(self, rng, data, info):
        return data, info

    def _reset_task(self, rng, data, info):
        data, info = self._reset_command(rng, data, info)
        stance = jnp.asarray(self.stance(), jnp.float32)
        info = {**info, "qtilde": stance}
        if self.params.randomize:
            info["target_buf"] = jnp.tile(stance, (self._delay_steps[1] + 1, 1))
        info["hist_intr"] = jnp.tile(self._intrinsic(data, info), (self.history - 1, 1))
        info["hist_extr"] = jnp.tile(self._extrinsic(data, info), (self.history - 1, 1))
        return data, info

    def _healthy(self, data, min_height, min_upright):
        p = self.params
        return ((data.qpos[2] > min_height) & (self._rot(data)[2, 2] > min_upright)
                & (jnp.min(data.xpos[self._upper, 2]) > p.min_body_height))

    # --- symmetry -------------------------------------------------------------------------------

    def _mirror_joints(self, x):
        return x[..., self.ops.act_perm] * self.ops.act_sign

    def _mirror_intr(self, x):
        """Mirror intrinsic slices [..., 46]: ω a pseudovector, gravity polar, q and q~ by the joint table."""
        return jnp.concatenate([x[..., 0:3] * PSEUDO, x[..., 3:6] * POLAR, self._mirror_joints(x[..., 6:26]),
                                self._mirror_joints(x[..., 26:46])], axis=-1)

    def _mirror_extr(self, x):
        """Mirror extrinsic slices [..., 3k]: polar 3-vectors in the torso frame (y flips)."""
        return x * jnp.tile(jnp.asarray(POLAR, jnp.float32), self.extrinsic_dim // 3)

    def _mirror_command(self, info):
        return info

    def _mirror_info(self, info):
        info = {**info, "qtilde": self._mirror_joints(info["qtilde"]),
                "hist_intr": self._mirror_intr(info["hist_intr"]), "hist_extr": self._mirror_extr(info["hist_extr"])}
        return self._mirror_command(self._mirror_draws(info))
