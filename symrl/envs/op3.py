"""ROBOTIS OP3 full-body humanoid tasks on MuJoCo Menagerie's ``robotis_op3`` (paper §7.3,
Tables 5 and 14-18): ``op3-locomotion`` (run toward a commanded heading) and ``op3-pickup-box``.

Model. Menagerie's ``robotis_op3/scene.xml`` through `assets.menagerie_spec` (meshes stripped),
edited in memory by `make_model`. Its 20 hinges are Table 14's joints, each driven by a
``<position>`` servo (kp = 21.1 N·m/rad, forcerange ±5 N·m, ctrlrange ±3.141592 rad; joint damping
1.084, armature 0.045, friction loss 0.03). The actuators are renamed to Table 14's names in
snake_case (`ACTUATORS` maps them to Menagerie's ``*_act`` names), the names the paper
transcriptions ``tasks/paper/op3-*.toml`` use, so the printed and the runnable specs name the same
actuators. The joint table of ``tasks/op3-*.toml`` is derived from the kinematics
(`symrl.envs.mirror.derive_actuator_table`) and equals Table 14 row for row: every right hinge
axis is the polar mirror S u of its left partner's (pitch (0, ±1, 0), roll and yaw axes equal),
while a hinge axis mirrors as the pseudovector -S u, so every left/right pair has F = -1; head pan
(axis z) F = -1 and head tilt (axis y) F = +1 map to themselves.

Control (§7.3.2). The action a ∈ [-1, 1]^20 (Table 14 order) is a normalised target: with
unnorm(a) = lo + (a + 1)/2 · (hi - lo) onto each joint's limits and q~ the target joint position,
eq. (11) q~ = 0.8 q~_prev + 0.2 unnorm(a) (`Op3Params.target_smoothing` = 0.8). op3.xml has no
joint ranges; the limits are its servos' ctrlrange [-3.141592, 3.141592], so unnorm(a) =
3.141592 a and a = 0 draws every target toward the straight-legged T pose at q = 0. q~ is the
servo's ctrl (a PD loop: τ = kp (q~ - q) - damping · q̇, clipped to ±5 N·m), held for one
control step of 5 physics steps of 5 ms: 40 Hz. q~_prev is kept in ``info["qtilde"]`` (Table 14
order) and mirrors through the joint table. An episode starts from `STANCE` (knees bent 0.8 rad,
arms lowered 1.2 rad), lowered onto the floor, with q~_prev = that stance; the servos hold it, and
with a = 0, while q~ relaxes to the T pose, the robot stays up (``tests/test_op3.py``: 1.5 s with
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

What was pruned or changed for MJX (and why):
* Meshes stripped (`assets.menagerie_spec`); every body has an explicit inertial, so masses are
  Menagerie's (3.147 kg in all). What remains are the four foot boxes (unnamed in op3.xml; named
  `FEET` here).
* Contacts: floor-foot pairs only (`assets.floor_pairs_only`; 16 contacts), no self-collisions.
  An episode ends when the torso origin drops below ``min_height``, the torso tilts past
  ``min_upright``, or any body but the feet (ankle links) has its origin within
  ``min_body_height`` of the floor, so no body that would need a pruned contact reaches it.
  Pickup adds two hand capsules (`HANDS`, our stand-in for the stripped forearm meshes: 1.5 cm
  radius, 6-13 cm from the elbow along the forearm, whose centre of mass is 7 cm out) with box and
  floor pairs, and the box with a floor pair; feet and the rest of the body pass through the box.
* The head tilt body sits 19 mm to the left of the symmetry plane in op3.xml, on its own hinge
  axis (0, -1, 0); its frame is moved onto the plane along that axis (the motion is unchanged),
  so that the head has a mirror image. The torso's and the head tilt link's inertials are
  CAD-asymmetric (centres of mass 0.13 mm and 0.37 mm off the plane, inertia tensors 0.3 % and
  1.6 % from their mirrors); they are replaced by their mirror-symmetric parts (COM y = 0,
  I -> (I + S I S)/2, same mass), so that the mirror is an exact symmetry of the model, as the
  paper's method presumes. Every left/right body pair mirrors exactly already.
* Solver: Newton, 1 iteration, 4 line-search iterations, timestep 5 ms (Menagerie: 2 ms),
  Euler without implicit damping (damping 1.084 over armature 0.045: explicit is stable at 5 ms);
  the 4 ms foot solref is raised to 2 dt by MuJoCo. Pyramidal friction cones for locomotion (the
  floor normal is fixed, so its pyramid mirrors onto itself); elliptic for pickup, whose
  hand-box normals are arbitrary (see `symrl.envs.bimanual`).
* No sensors (op3.xml has none; the IMU is read from qvel and the torso orientation).
On the 2-core development CPU at 64 envs (`bench/sim_throughput.py --num-envs 64 --steps 100`)
locomotion / pickup ran 1.2k / 0.9k env-steps/s (6.1k / 4.6k physics steps/s; compile 52 / 87 s),
under load from other jobs. No GPU numbers yet.

Domain randomisation (Table 5; ``randomize = true``), every draw mirror symmetric or from a
mirror-symmetric law whose draw `mirror_state` mirrors with the state:
* joint stiffness: each servo's kp ~ U[11, 21.5] N·m/rad (gain and bias), one draw per mirror pair;
* joint damping: a servo derivative gain kd ~ U[0.2, 0.5] N·m·s/rad (the actuator's velocity bias,
  clipped with kp by the force range), one draw per mirror pair: Table 5's stiffness and damping
  are the PD drive's gains (Isaac Gym's DOF stiffness/damping); Menagerie's servos have no kd, and
  its passive joint damping 1.084 (motor and gearbox) stays;
* body friction: the sliding friction of every floor pair ~ U[0.5, 1.0], one draw;
* system delay ~ U{1, ..., 4} control steps (25-100 ms at 40 Hz): the servos get the target of
  that many steps ago (``info["target_buf"]``);
* joint angle offset: δ ~ U[-2.9°, 2.9°] per joint, a right joint's δ = F × its left partner's
  (symmetric draw; head pan, F = -1 on itself, gets 0); the encoders read q + δ and the servos
  drive q + δ to q~, i.e. ctrl = q~ - δ;
* IMU rotational offset: a rotation by U[0°, 2°] about a uniformly random axis applied to the
  observed angular velocity and gravity (mirrored draw: R -> S R S);
* added weight U[0, 0.5] kg at the torso's centre of mass + U[-7.5, 7.5 cm]^3 (a jointless
  ``payload`` body of the torso; mirrored draw: y -> -y);
* push: a horizontal force U[2, 5] N in a uniformly random direction on the torso for
  ``push_duration`` every U{3 s, ..., 5 s} (mirrored: y -> -y). Table 5 gives no duration.
Body restitution [0, 0.3] is left out: MuJoCo (and MJX) has no restitution coefficient; contact
bounce follows solref's damping ratio, which is not one.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.base import REWARD_PREFIX
from symrl.envs.mirror import POLAR, PSEUDO, S, partner_classes
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat

HISTORY = 5
"""Time slices of the observation (§7.3.1: the previous five time steps)."""
ACTUATORS = {
    "head_pan": "head_pan_act", "head_tilt": "head_tilt_act",
    "left_hip_yaw": "l_hip_yaw_act", "left_hip_roll": "l_hip_roll_act", "left_hip_pitch": "l_hip_pitch_act",
    "left_knee": "l_knee_act", "left_ankle_pitch": "l_ank_pitch_act", "left_ankle_roll": "l_ank_roll_act",
    "left_shoulder_pitch": "l_sho_pitch_act", "left_shoulder_roll": "l_sho_roll_act", "left_elbow": "l_el_act",
    "right_hip_yaw": "r_hip_yaw_act", "right_hip_roll": "r_hip_roll_act", "right_hip_pitch": "r_hip_pitch_act",
    "right_knee": "r_knee_act", "right_ankle_pitch": "r_ank_pitch_act", "right_ankle_roll": "r_ank_roll_act",
    "right_shoulder_pitch": "r_sho_pitch_act", "right_shoulder_roll": "r_sho_roll_act", "right_elbow": "r_el_act",
}
"""Table 14's joints in its order (the spec's rows, the renamed actuators) -> Menagerie's actuator."""
FEET = ("l_foot_long", "l_foot_wide", "r_foot_long", "r_foot_wide")
"""The two sole boxes of each ankle roll link (half sizes 63.5 x 28 x 4 mm and 57 x 39 x 4 mm)."""
FOOT_BODIES = ("l_ank_pitch_link", "l_ank_roll_link", "r_ank_pitch_link", "r_ank_roll_link")
HANDS = ("l_hand", "r_hand")
HAND_FROM, HAND_TO, HAND_RADIUS = (-0.019, 0.06, 0.0), (-0.019, 0.13, 0.0), 0.015
"""Left hand capsule in the elbow link's frame [m] (the right one: y negated)."""
STANCE = {"left_hip_pitch": -0.4, "left_knee": 0.8, "left_ankle_pitch": 0.4, "left_shoulder_roll": 1.2}
"""Initial left joint angles [rad] (knee forward, foot flat, arm lowered); right = F x left, others 0."""
BOX_HALF = 0.075
"""Half the box's edge [m] (§7.3.3: a 0.15 m cube)."""


def _symmetrise_inertial(body) -> None:
    """Replace a body's inertial by its mirror-symmetric part (COM y = 0, I -> (I + S I S)/2),
    for a body whose frame lies on the symmetry plane, world-aligned in the default pose."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(body.iquat, np.float64))
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(body.inertia) @ rot.T
    vals, vecs = np.linalg.eigh((inertia + S @ inertia @ S) / 2)
    if np.linalg.det(vecs) < 0:
        vecs[:, 0] *= -1
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, vecs.ravel())
    body.ipos = np.array([body.ipos[0], 0.0, body.ipos[2]])
    body.iquat, body.inertia = quat, vals


@functools.lru_cache(maxsize=8)
def make_model(task: str = "locomotion", contacts: str = "feet", solver_iterations: int = 1, ls_iterations: int = 4,
               timestep: float = 0.005, cone: str = "pyramidal", box_mass: float = 0.1) -> mujoco.MjModel:
    """Menagerie's OP3, edited for MJX (see the module docstring); ``task`` "pickup" adds the hands
    and the box (a free 0.15 m cube of ``box_mass`` [kg], 0.75 m ahead until `Op3PickupBox` places it).

    Raises:
        ValueError: an unknown task, contact set or cone.
        FileNotFoundError: naming MENAGERIE_ROOT, where Menagerie's files can be neither read nor fetched.
    """
    import mujoco_menagerie

    if task not in ("locomotion", "pickup"):
        raise ValueError(f"op3: task must be 'locomotion' or 'pickup', got {task!r}")
    if contacts != "feet":
        raise ValueError(f"op3: contacts must be 'feet' (the stripped model keeps only its foot boxes), "
                         f"got {contacts!r}")
    if cone not in ("pyramidal", "elliptic"):
        raise ValueError(f"op3: cone must be 'pyramidal' or 'elliptic', got {cone!r}")
    try:
        spec = assets.menagerie_spec("robotis_op3", "scene")
    except mujoco_menagerie.MenagerieError as e:
        raise FileNotFoundError(f"robotis_op3: MuJoCo Menagerie's model is not at hand ({e}); set MENAGERIE_ROOT "
                                "to a Menagerie folder holding robotis_op3/ (its text files suffice)") from e
    tilt = spec.body("head_tilt_link")
    shift = np.array([0.0, tilt.pos[1], 0.0])  # along its hinge axis (0, -1, 0), onto y = 0
    tilt.pos = tilt.pos - shift
    tilt.ipos = tilt.ipos + shift
    for cam in tilt.cameras:
        cam.pos = cam.pos + shift
    for name in ("body_link", "head_pan_link", "head_tilt_link"):
        _symmetrise_inertial(spec.body(name))
    for side in "lr":
        soles = spec.body(f"{side}_ank_roll_link").geoms
        soles[0].name, soles[1].name = f"{side}_foot_long", f"{side}_foot_wide"
    for new, old in ACTUATORS.items():
        spec.actuator(old).name = new
    torso = spec.body("body_link")
    # the added weight of the randomisation: massless until `Op3Env._model` gives it a draw
    torso.add_body(name="payload", pos=[torso.ipos[0], 0.0, torso.ipos[2]], mass=0.0, inertia=[0.0, 0.0, 0.0])
    pairs = list(FEET)
    if task == "pickup":
        for side, y in (("l", 1.0), ("r", -1.0)):
            a, b = np.multiply(HAND_FROM, (1, y, 1)), np.multiply(HAND_TO, (1, y, 1))
            spec.body(f"{side}_el_link").add_geom(name=f"{side}_hand", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                                  fromto=np.r_[a, b], size=[HAND_RADIUS, 0, 0], mass=0.0)
        box = spec.worldbody.add_body(name="box", pos=[0.75, 0.0, BOX_HALF])
        box.add_freejoint(name="box")
        box.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[BOX_HALF] * 3, mass=box_mass,
                     rgba=[0.8, 0.6, 0.3, 1.0])
        pairs += [*HANDS, "box"]
    assets.keep_sensors(spec, [])
    assets.floor_pairs_only(spec, "floor", pairs)
    if task == "pickup":
        for hand in HANDS:
            spec.add_pair(name=f"box_{hand}", geomname1="box", geomname2=hand, condim=3,
                          friction=[1.5, 1.5, 0.005, 1e-4, 1e-4])
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    return spec.compile()


@dataclasses.dataclass(frozen=True)
class Op3Params(MjxParams):
    """OP3 parameters (spec ``[env]``, then keyword overrides). The base's friction_range,
    mass_range, damping_range and push_speed are not used: OP3 randomises as Table 5 lists."""

    episode_length: int = 1000
    n_frames: int = 5
    """5 physics steps of 5 ms: 40 Hz control (§7.3.2)."""
    solver_iterations: int = 1
    cone: str = "pyramidal"
    """Friction cone: "pyramidal" or "elliptic" (see the module docstring)."""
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


class Op3Env(MjxSymEnv):
    """Model, eq. (11) control, randomisation and the stacked intrinsic observation of the OP3
    tasks. A task defines `_reset_command`, `_extrinsic` (3-vectors, polar in the torso frame),
    `_reward_terms` and, for commands in ``info``, `_mirror_command`."""

    params_cls = Op3Params
    task = "locomotion"
    history = HISTORY
    """Time slices in the observation (a subclass with 1 observes one step, as the printed tables)."""
    intrinsic_dim = 3 + 3 + 20 + 20
    extrinsic_dim = 3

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
        mj, p = self.mj_model, self.params
        lo, hi = mj.actuator_ctrlrange[self._aid].T
        self._lo, self._hi = jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32)
        self._torso = mj.body("body_link").id
        self._payload = mj.body("payload").id
        self._payload_pos0 = jnp.asarray(mj.body_pos[self._payload], jnp.float32)
        robot = [b for b in range(1, mj.nbody) if mj.body_rootid[b] == self._torso and b != self._payload]
        feet = {mj.body(n).id for n in FOOT_BODIES}
        self._upper = np.array([b for b in robot if b not in feet], np.int32)
        self._floor_pairs = jnp.asarray(mj.pair_geom1 == mj.geom("floor").id)
        self._act_class = partner_classes(self.mirror_tables.ctrl_perm)
        # joint offsets: joint i takes joint rep[i]'s draw times sgn[i] (a right joint F x its left
        # partner's; a joint on the plane with F = -1 gets 0), so that δ = F · δ[P]
        perm, flip = np.asarray(self.ops.act_perm), np.asarray(self.ops.act_sign)
        idx = np.arange(len(perm))
        self._offset_rep = np.minimum(idx, perm).astype(np.int32)
        self._offset_sign = jnp.asarray(np.where(idx <= perm, 1.0, flip) * np.where(perm == idx, (flip + 1) / 2, 1.0),
                                        jnp.float32)
        ctrl_dt = p.timestep * p.n_frames
        self._delay_steps = (round(p.delay_min / ctrl_dt), round(p.delay_max / ctrl_dt))
        self._push_steps = max(1, round(p.push_duration / ctrl_dt))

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
        if "target_buf" in info:
            info["target_buf"] = self._mirror_joints(info["target_buf"])
        if "dr" in info:  # the draws of a symmetric law that are not symmetric themselves
            smat = jnp.asarray(np.outer(POLAR, POLAR), jnp.float32)
            info["dr"] = {**info["dr"], "imu": info["dr"]["imu"] * smat,
                          "payload_pos": info["dr"]["payload_pos"] * POLAR}
            info["push_force"] = info["push_force"] * POLAR
        return self._mirror_command(info)

    # --- domain randomisation -------------------------------------------------------------------

    def _sample_randomization(self, rng) -> dict:
        p = self.params
        ks = jax.random.split(rng, 10)
        nu, n = self.mj_model.nu, self.action_size
        u = lambda k, shape, lo, hi: jax.random.uniform(k, shape, minval=lo, maxval=hi)  # noqa: E731
        axis = jax.random.normal(ks[5], (3,))
        axis = axis / jnp.maximum(jnp.linalg.norm(axis), 1e-9)
        angle = u(ks[6], (), 0.0, math.radians(p.imu_offset))
        k = jnp.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        imu = jnp.eye(3) + jnp.sin(angle) * k + (1.0 - jnp.cos(angle)) * (k @ k)  # Rodrigues
        offset = math.radians(p.joint_offset)
        dr = {
            "kp": u(ks[0], (nu,), p.kp_min, p.kp_max)[self._act_class],
            "kd": u(ks[1], (nu,), p.kd_min, p.kd_max)[self._act_class],
            "friction": u(ks[2], (), p.floor_friction_min, p.floor_friction_max),
            "delay": jax.random.randint(ks[3], (), self._delay_steps[0], self._delay_steps[1] + 1),
            "offset": u(ks[4], (n,), -offset, offset)[self._offset_rep] * self._offset_sign,
            "imu": imu,
            "payload_mass": u(ks[7], (), 0.0, p.payload_max),
            "payload_pos": self._payload_pos0 + u(ks[8], (3,), -p.payload_offset, p.payload_offset),
        }
        return {"dr": dr, "push_countdown": jax.random.randint(ks[9], (), p.push_interval_min, p.push_interval_max + 1),
                "push_left": jnp.zeros((), jnp.int32), "push_force": jnp.zeros(3)}

    def _model(self, info):
        if not self.params.randomize:
            return self.sys
        dr, m = info["dr"], self.sys
        return m.replace(
            actuator_gainprm=m.actuator_gainprm.at[:, 0].set(dr["kp"]),
            actuator_biasprm=m.actuator_biasprm.at[:, 1].set(-dr["kp"]).at[:, 2].set(-dr["kd"]),
            pair_friction=m.pair_friction.at[:, 0:2].set(
                jnp.where(self._floor_pairs[:, None], dr["friction"], m.pair_friction[:, 0:2])),
            body_mass=m.body_mass.at[self._payload].set(dr["payload_mass"]),
            body_pos=m.body_pos.at[self._payload].set(dr["payload_pos"]))

    def _advance_push(self, info):
        """Count the current push down; start the next one when its interval has passed."""
        p = self.params
        rng, k_f, k_a, k_t = jax.random.split(info["rng"], 4)
        countdown = info["push_countdown"] - 1
        fire = countdown <= 0
        mag = jax.random.uniform(k_f, (), minval=p.push_force_min, maxval=p.push_force_max)
        ang = jax.random.uniform(k_a, (), minval=-math.pi, maxval=math.pi)
        force = mag * jnp.array([jnp.cos(ang), jnp.sin(ang), 0.0])
        nxt = jax.random.randint(k_t, (), p.push_interval_min, p.push_interval_max + 1)
        return {**info, "rng": rng, "push_countdown": jnp.where(fire, nxt, countdown),
                "push_left": jnp.where(fire, self._push_steps, jnp.maximum(info["push_left"] - 1, 0)),
                "push_force": jnp.where(fire, force, info["push_force"])}


@dataclasses.dataclass(frozen=True)
class LocomotionParams(Op3Params):
    """Locomotion parameters: the heading command and reward weights."""

    heading_range: float = 0.7854
    """Initial heading ~ U[-heading_range, heading_range] [rad] from +x (the robot faces +x)."""
    heading_turn: float = 0.7854
    """A resampled heading is the torso's yaw + U[-heading_turn, heading_turn] [rad] ..."""
    heading_interval_min: int = 120
    """... every U{min, ..., max} control steps (3-10 s at 40 Hz)."""
    heading_interval_max: int = 400
    target_speed: float = 0.5
    """Speed along the heading beyond which there is no more reward [m/s]."""
    velocity_weight: float = 2.0
    """Reward per m/s of torso velocity along the heading (up to target_speed)."""
    facing_weight: float = 0.5
    """Reward per unit of (torso forward axis, horizontal) · heading."""


class Op3Locomotion(Op3Env):
    """``op3-locomotion``: run toward a target heading direction (Table 16), resampled at random
    intervals.

    Command: a unit direction d = (cos ψ, sin ψ, 0) in the world's horizontal plane
    (``info["heading"]``), ψ ~ U[-heading_range, heading_range] at reset and, every U{...}
    steps, the torso's yaw + U[-heading_turn, heading_turn]: laws symmetric under ψ -> -ψ.
    Observed as d_loc = R^T d in the torso frame (polar: y flips); the mirror flips d's y.

    Reward: velocity_weight · min(v · d, target_speed) (v the torso's world velocity) +
    facing_weight · (x_torso · d) + upright_weight · z_torso,z + alive_bonus
    - action_rate_cost · |a - a_prev|^2; each is invariant when state and d are mirrored.
    """

    spec_name = "op3-locomotion"
    params_cls = LocomotionParams
    extrinsic_dim = 3

    def _heading(self, psi):
        return jnp.array([jnp.cos(psi), jnp.sin(psi), 0.0])

    def _reset_command(self, rng, data, info):
        p = self.params
        k_h, k_t = jax.random.split(rng)
        psi = jax.random.uniform(k_h, (), minval=-p.heading_range, maxval=p.heading_range)
        countdown = jax.random.randint(k_t, (), p.heading_interval_min, p.heading_interval_max + 1)
        return data, {**info, "heading": self._heading(psi), "heading_countdown": countdown}

    def _update_task(self, data, info):
        p = self.params
        rng, k_h, k_t = jax.random.split(info["rng"], 3)
        rot = self._rot(data)
        yaw = jnp.arctan2(rot[1, 0], rot[0, 0])
        countdown = info["heading_countdown"] - 1
        fire = countdown <= 0
        new = self._heading(yaw + jax.random.uniform(k_h, (), minval=-p.heading_turn, maxval=p.heading_turn))
        nxt = jax.random.randint(k_t, (), p.heading_interval_min, p.heading_interval_max + 1)
        return {**info, "rng": rng, "heading": jnp.where(fire, new, info["heading"]),
                "heading_countdown": jnp.where(fire, nxt, countdown)}

    def _mirror_command(self, info):
        return {**info, "heading": info["heading"] * POLAR}

    def _extrinsic(self, data, info):
        return self._rot(data).T @ info["heading"]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        rot = self._rot(data)
        d = info0["heading"]  # the command the action was chosen for
        v = data.qvel[0:3] @ d
        terms = {
            "heading_velocity": p.velocity_weight * jnp.minimum(v, p.target_speed),
            "facing": p.facing_weight * (rot[0:2, 0] @ d[0:2]),
            "upright": p.upright_weight * rot[2, 2],
            "alive": jnp.float32(p.alive_bonus),
            "action_rate": -(p.action_rate_cost * jnp.sum(jnp.square(action - info0["prev_action"]))),
        }
        done = ~self._healthy(data, p.min_height, p.min_upright)
        return terms, done.astype(jnp.float32), {"heading_speed": v, "torso_height": data.qpos[2]}


@dataclasses.dataclass(frozen=True)
class PickupParams(Op3Params):
    """Pickup parameters: the box's placement and reward weights."""

    episode_length: int = 500
    cone: str = "elliptic"
    min_height: float = 0.12
    """A squat to a box on the floor takes the torso below the locomotion threshold."""
    min_upright: float = 0.2
    """Reaching down tilts the torso forward."""
    box_mass: float = 0.1
    """[kg]"""
    box_distance_min: float = 0.5
    """The box's centre is U[min, max] [m] ahead of the torso (§7.3.3: 0.5-1.0 m) ..."""
    box_distance_max: float = 1.0
    box_lateral: float = 0.2
    """... U[-box_lateral, box_lateral] [m] to the side ..."""
    box_yaw: float = 0.5236
    """... and turned by U[-box_yaw, box_yaw] [rad] about z."""
    standoff: float = 0.2
    """Torso-box horizontal distance [m] at which the approach reward is full."""
    approach_weight: float = 1.0
    """approach = approach_weight · (1 - tanh(2 · max(d_xy - standoff, 0)))."""
    reach_weight: float = 1.0
    """reach = reach_weight · mean over hands of k = 1 - tanh(10 · distance(hand tip, box))."""
    grasp_weight: float = 1.0
    """grasp = grasp_weight · k_left · k_right (both hands at the box)."""
    lift_weight: float = 5.0
    """lift = lift_weight · clip(box height gain / lift_height, 0, 1)."""
    lift_height: float = 0.1
    """[m]"""


class Op3PickupBox(Op3Env):
    """``op3-pickup-box``: walk to a 0.15 m cube on the floor and lift it (Table 17).

    The box (a free body, ``box_mass``) is placed at reset U[box_distance_min, box_distance_max]
    ahead, U[-box_lateral, box_lateral] to the side, yawed U[-box_yaw, box_yaw]: symmetric laws.
    Observed: its position, up (+z) and forward (+x) axes in the torso frame (polar: y flips);
    `DataMirror` mirrors its free joint and pose with the robot's (y -> -y, quaternion
    (w, -x, y, -z)).

    Reward: approach + reach + grasp + lift + alive_bonus - action_rate_cost · |a - a_prev|^2 (see
    `PickupParams`; the hand distance is from the tip of each hand capsule to the box's surface);
    the hands swap under the mirror and enter through their mean and product, so every term is
    invariant. Ends as locomotion does, with the lower ``min_height`` / ``min_upright``.
    """

    spec_name = "op3-pickup-box"
    task = "pickup"
    params_cls = PickupParams
    extrinsic_dim = 9

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        j = mj.joint("box")
        self._box_q, self._box = int(j.qposadr[0]), mj.body("box").id
        self._elbows = np.array([mj.body(f"{s}_el_link").id for s in "lr"], np.int32)
        self._tips = jnp.asarray([HAND_TO, np.multiply(HAND_TO, (1, -1, 1))], jnp.float32)

    def _reset_command(self, rng, data, info):
        p = self.params
        k_x, k_y, k_yaw = jax.random.split(rng, 3)
        x = data.qpos[0] + jax.random.uniform(k_x, (), minval=p.box_distance_min, maxval=p.box_distance_max)
        y = jax.random.uniform(k_y, (), minval=-p.box_lateral, maxval=p.box_lateral)
        yaw = jax.random.uniform(k_yaw, (), minval=-p.box_yaw, maxval=p.box_yaw)
        a = self._box_q
        qpos = data.qpos.at[a:a + 3].set(jnp.array([x, y, BOX_HALF]))
        qpos = qpos.at[a + 3:a + 7].set(jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
        return data.replace(qpos=qpos), info

    def _box_pose(self, data):
        a = self._box_q
        return data.qpos[a:a + 3], quat_to_mat(data.qpos[a + 3:a + 7])

    def _extrinsic(self, data, info):
        rot = self._rot(data)
        pos, box = self._box_pose(data)
        return jnp.concatenate([rot.T @ (pos - data.qpos[0:3]), rot.T @ box[:, 2], rot.T @ box[:, 0]])

    def hand_gaps(self, data):
        """[2] distance of the (left, right) hand tips to the box's surface [m] (0 inside)."""
        pos, box = self._box_pose(data)
        tips = data.xpos[self._elbows] + jnp.einsum("hij,hj->hi", data.xmat[self._elbows], self._tips)
        local = (tips - pos) @ box  # box-frame coordinates
        return jnp.linalg.norm(jnp.maximum(jnp.abs(local) - BOX_HALF, 0.0), axis=-1)

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        pos, _ = self._box_pose(data)
        d_xy = jnp.linalg.norm(pos[0:2] - data.qpos[0:2])
        k = 1.0 - jnp.tanh(10.0 * self.hand_gaps(data))
        gain = pos[2] - BOX_HALF
        terms = {
            "approach": p.approach_weight * (1.0 - jnp.tanh(2.0 * jnp.maximum(d_xy - p.standoff, 0.0))),
            "reach": p.reach_weight * jnp.mean(k),
            "grasp": p.grasp_weight * k[0] * k[1],
            "lift": p.lift_weight * jnp.clip(gain / p.lift_height, 0.0, 1.0),
            "alive": jnp.float32(p.alive_bonus),
            "action_rate": -(p.action_rate_cost * jnp.sum(jnp.square(action - info0["prev_action"]))),
        }
        done = ~self._healthy(data, p.min_height, p.min_upright)
        return terms, done.astype(jnp.float32), {"box_distance": d_xy, "box_height": pos[2]}
