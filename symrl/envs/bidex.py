"""Bi-DexHands tasks on a mirrored pair of Shadow Hands (the paper's §3.2, §7.5 and §7.7; Tables
23-28 and 33-38), on MuJoCo Menagerie's ``shadow_hand`` (E3M5): its ``right_hand.xml`` and its
``left_hand.xml``, a separate model, not a mirrored copy made here.

Scene. Bi-DexHands' bimanual scene turned by a half-turn about z and shifted so that its plane of
symmetry is y = 0 (symrl mirrors across y = 0, and calls +y "left"): the left hand's base at
(0, +base_y, base_z), the right hand's at (0, -base_y, base_z), forearms horizontal, fingers
pointing at each other, palms up (layout "facing": the "underarm" pose of the lift and catch
tasks), or side by side at (base_x, +-base_y, base_z), pointing along -x, palms down (layout
"abreast": the door and the blocks) or up ("abreast-up": catch abreast; `LAYOUTS`). The left hand's
placement is the mirror image of the right's (base frame S R S, S = diag(1, -1, 1)); that the two
models then mirror each other joint by joint is not assumed but derived: the joint table comes
from the hinge anchors and axes of the assembled scene (`symrl.envs.mirror.derive_actuator_table`)
and the env refuses a spec that disagrees. Menagerie's left hand mirrors the right hand's
geometry while its body frames keep right-handed axes chosen another way: the frames of 20 of its
26 bodies (the base built here included) are the mirrored frames turned by a half-turn about a body
axis, which the state mirror
accounts for (`symrl.envs.mirror.body_frame_turns`); observations use the mirrored frames.

Hand bases. Bi-DexHands' hands are free bodies without gravity, damped (linear and angular
damping 100), pushed by a force and a torque on the base (eqs. 14-17). Here each base has six
joints instead of a free joint: slides along world x, y, z and hinges about world x, y, z (in that
order, so the hinges are Euler angles), each driven by a motor of ctrlrange [-1, 1] and gear
``base_force`` [N] or ``base_torque`` [N·m], with joint damping ``base_damping`` [N·s/m] and
``base_rot_damping`` [N·m·s/rad]; every hand body has gravity compensation (MuJoCo's gravcomp).
The base joints' positions are the hand base pose of Table 24 (x, y, z, roll, pitch, yaw about the
default pose); the derived signs F = (+, -, +, -, +, -) are Table 23's F_base. Torques act about
the Euler axes, not world axes as in Bi-DexHands.

Hand joints. Menagerie's 24 hinges per hand, 20 position actuators (its kp and force ranges): the
distal joints J1 and J2 of the four fingers are coupled by a fixed tendon (J1 + J2) that one
actuator drives (``*_A_FFJ0`` etc.), as the model defines them. Action (eq. 13): the position
target is the middle of the actuator's ctrlrange plus a times half its width (a in [-1, 1]).
Control at 60 Hz (``n_frames`` = 4 physics steps of 1/240 s).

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

What was pruned for MJX speed (and why):
* Meshes (`assets.menagerie_spec`): the visual meshes, the forearm's collision mesh and the five
  distal links' collision meshes. The distal links get a capsule each instead (radius 8 mm, the
  mesh's half-width; 12 mm long), so that fingertips can touch objects; the forearm needs no
  collision (it never meets an object in these tasks).
* Contacts: every geom has contype = conaffinity = 0; only explicit pairs exist: each task's
  objects with the hand geoms that grasp or catch (palm boxes, finger phalanges and fingertip
  capsules: ``HAND_CONTACT_BODIES``), objects with the table, and nothing else (no finger-finger,
  hand-hand or hand-table contacts: none is needed to grasp, and every pair adds rows to each
  solve). Per task the docstring says which pairs.
* Newton solver with 2 iterations and 4 line-search iterations, an elliptic friction cone (MJX's
  pyramidal cone builds contact frames that do not mirror, see `symrl.envs.bimanual`).
"""

from __future__ import annotations

import dataclasses
import contextlib
import functools
import warnings

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.mirror import S, _quat_mul, body_frame_turns, derive_body_partners
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat

SIDES = ("lh", "rh")
"""Menagerie's name prefixes: left hand, right hand (the spec's order)."""
HAND_ACTUATORS = ("WRJ2", "WRJ1", "FFJ4", "FFJ3", "FFJ0", "MFJ4", "MFJ3", "MFJ0", "RFJ4", "RFJ3", "RFJ0",
                  "LFJ5", "LFJ4", "LFJ3", "LFJ0", "THJ5", "THJ4", "THJ3", "THJ2", "THJ1")
"""Per hand, Table 23's joint order in Menagerie's actuator names (``<side>_A_<name>``)."""
BASE_DOFS = ("x", "y", "z", "rx", "ry", "rz")
"""The base joints (slides along, then hinges about, world x, y, z): ``<side>_base_<dof>``."""
TIPS = ("ffdistal", "mfdistal", "rfdistal", "lfdistal", "thdistal")
"""Fingertip links, Bi-DexHands' order (first, middle, ring, little, thumb)."""
HAND_CONTACT_BODIES = ("palm", "ffproximal", "ffmiddle", "ffdistal", "mfproximal", "mfmiddle", "mfdistal",
                       "rfproximal", "rfmiddle", "rfdistal", "lfproximal", "lfmiddle", "lfdistal",
                       "thproximal", "thmiddle", "thdistal")
"""Links whose collision geoms may touch a task's objects."""
GRASP_REACH = 0.337
"""Distance along the fingers from a hand base (forearm origin) to its palm's grasp point [m]."""
TABLE_Z = 0.40
"""Height of the table top [m] (Bi-DexHands: a 0.3 x 0.3 x 0.4 m box)."""
TIP_RADIUS = 0.008
TIP_HALF = 0.006
"""Fingertip capsule: radius, half length [m]; along the distal link's z, centred 12 mm out."""


def _hand(side: str) -> mujoco.MjSpec:
    """Menagerie's ``<side>_hand.xml`` without meshes, its grasp site (the right hand has one)
    renamed ``<side>_grasp``."""
    from mujoco_menagerie import MenagerieError

    name = {"lh": "left_hand", "rh": "right_hand"}[side]
    try:
        spec = assets.menagerie_spec("shadow_hand", name)
    except MenagerieError as e:
        raise FileNotFoundError(f"shadow_hand/{name}.xml: not found ({e}); set MENAGERIE_ROOT to a MuJoCo "
                                "Menagerie folder (or let mujoco-menagerie download it)") from e
    for s in spec.sites:
        s.name = f"{side}_grasp"
    for m in list(spec.materials):  # the two files define the same material names
        for g in spec.geoms:
            if g.material == m.name:
                g.material = ""
        spec.delete(m)
    return spec


LAYOUTS = ("facing", "abreast", "abreast-up")
"""Hand placements: "facing" (bases at y = +-base_y, fingers pointing at each other, palms up: the
underarm tasks), "abreast" (bases at (base_x, +-base_y), fingers pointing along -x at what lies
ahead, palms down: the door and block tasks) or "abreast-up" (the same places, palms up: the
catch abreast task)."""


def _base_frame(side: str, p: "BidexParams") -> tuple[list, np.ndarray]:
    """(position, forearm quaternion) of a hand's base; the left one is the right one's mirror image
    (position S p, frame S R S). Menagerie's hand at the identity points its fingers along +x with
    the palm up."""
    sign = 1.0 if side == "lh" else -1.0
    if p.layout == "facing":  # the right hand's fingers along +y: a quarter turn about z
        yaw = -sign * np.pi / 2
        return [0.0, sign * p.base_y, p.base_z], np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    if p.layout == "abreast":  # fingers along -x, palm down: a half-turn about y (its own mirror image)
        return [p.base_x, sign * p.base_y, p.base_z], np.array([0.0, 0.0, 1.0, 0.0])
    if p.layout == "abreast-up":  # fingers along -x, palm up: a half-turn about z (its own mirror image)
        return [p.base_x, sign * p.base_y, p.base_z], np.array([0.0, 0.0, 0.0, 1.0])
    raise ValueError(f"bidex: layout must be one of {LAYOUTS}, got {p.layout!r}")


def _add_hand(scene: mujoco.MjSpec, side: str, p: "BidexParams") -> None:
    """The hand's base body (six joints and motors) at its side, the Menagerie hand attached under it."""
    pos, quat = _base_frame(side, p)
    base = scene.worldbody.add_body(name=f"{side}_base", pos=pos, mass=0.01, inertia=[1e-5, 1e-5, 1e-5])
    for k, dof in enumerate(BASE_DOFS):
        axis = np.eye(3)[k % 3]
        slide = k < 3
        base.add_joint(name=f"{side}_base_{dof}", axis=axis, type=mujoco.mjtJoint.mjJNT_SLIDE if slide
                       else mujoco.mjtJoint.mjJNT_HINGE, damping=p.base_damping if slide else p.base_rot_damping,
                       range=[-p.base_range, p.base_range] if slide else [-np.pi / 2, np.pi / 2], limited=True)
        scene.add_actuator(name=f"{side}_A_base_{dof}", target=f"{side}_base_{dof}",
                           trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-1.0, 1.0], ctrllimited=True,
                           gear=[p.base_force if slide else p.base_torque, 0, 0, 0, 0, 0])
    base.add_frame(quat=quat).attach_body(_hand(side).body(f"{side}_forearm"), "", "")


@contextlib.contextmanager
def _quiet_attach():
    """Silence MuJoCo's notes on attaching Menagerie's hands without a name prefix (their names
    already carry one, ``lh_`` / ``rh_``) and on the option values the scene sets itself."""
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: None if "ttach" in msg else warnings.warn(msg))
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Attach")
            yield
    finally:
        mujoco.set_mju_user_warning(old)


def hands_scene(p: "BidexParams") -> mujoco.MjSpec:
    """A fresh MjSpec of the two hands on their bases, without task objects (`make_model` adds them)."""
    scene = mujoco.MjSpec()
    scene.modelname = "bidex_hands"
    scene.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    scene.option.impratio = 1.0  # Menagerie: 10, which launches the pot off the fingers with 2 solver iterations
    with _quiet_attach():
        for side in SIDES:
            _add_hand(scene, side, p)
        for b in scene.bodies:
            if b.name != "world":
                b.gravcomp = 1.0
        # the right hand's fingertip capsules, then the left's as their mirror images (`_mirror_tips`)
        for t in TIPS:
            scene.body(f"rh_{t}").add_geom(name=f"rh_{t}_tip", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                           size=[TIP_RADIUS, TIP_HALF, 0], pos=[0, 0, 0.012])
        return _mirror_tips(scene)


def compile_scene(scene: mujoco.MjSpec) -> mujoco.MjModel:
    with _quiet_attach():
        return scene.compile()


def contact_geoms(scene: mujoco.MjSpec, side: str, bodies=HAND_CONTACT_BODIES) -> list[str]:
    """Names of the hand's geoms that may touch objects: the two large palm boxes and every geom of
    the finger links (`bodies` of `HAND_CONTACT_BODIES`), named ``<body>_c<k>`` where Menagerie
    leaves them unnamed."""
    out = []
    for b in bodies:
        body = scene.body(f"{side}_{b}")
        geoms = list(body.geoms)
        if b == "palm":
            geoms = sorted(geoms, key=lambda g: -float(np.prod(g.size)))[:2]
        for k, g in enumerate(geoms):
            g.name = g.name or f"{side}_{b}_c{k}"
            out.append(g.name)
    return out


def add_table(scene: mujoco.MjSpec, half: float) -> str:
    """The table top: the plane z = TABLE_Z (drawn `half` [m] wide each way); returns its geom's name."""
    return scene.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[half, half, 0.01],
                                    pos=[0, 0, TABLE_Z], rgba=[0.5, 0.45, 0.4, 1]).name


def add_pairs(scene: mujoco.MjSpec, geoms1, geoms2, friction=(1.0, 1.0, 0.005, 0.0001, 0.0001)) -> None:
    """Explicit contact pairs between every geom of ``geoms1`` and of ``geoms2`` (condim 3)."""
    for a in geoms1:
        for b in geoms2:
            scene.add_pair(name=f"{a}__{b}", geomname1=a, geomname2=b, condim=3, friction=list(friction))


def _mirror_tips(scene: mujoco.MjSpec) -> mujoco.MjSpec:
    """Add to each left fingertip the mirror image of the right one's capsule, and to every
    fingertip a site at the link origin in its mirrored frame (for the force/torque sensors):
    in a left link whose frame is the mirrored frame turned by T (`body_frame_turns`), a local
    point g of the right link maps to T S g and the mirrored frame is T."""
    mj = scene.compile()  # inside `_quiet_attach`
    perm = derive_body_partners(mj)
    turn = body_frame_turns(mj, perm)
    for t in TIPS:
        r, left = mj.body(f"rh_{t}").id, scene.body(f"lh_{t}")
        T = turn[perm[r]]
        g = mj.geom(f"rh_{t}_tip")
        left.add_geom(name=f"lh_{t}_tip", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=list(g.size),
                      pos=T.T @ S @ g.pos, quat=_mat_quat(T.T @ S @ _quat_mat(g.quat) @ S))
        scene.body(f"rh_{t}").add_site(name=f"rh_{t}_site")
        left.add_site(name=f"lh_{t}_site", quat=_mat_quat(T.T))
    # Menagerie's left hand has no grasp site: the right one's mirror image
    T = turn[perm[mj.body("rh_palm").id]]
    scene.body("lh_palm").add_site(name="lh_grasp", pos=T.T @ S @ mj.site_pos[mj.site("rh_grasp").id])
    for side in SIDES:
        for t in TIPS:
            scene.add_sensor(name=f"{side}_{t}_force", type=mujoco.mjtSensor.mjSENS_FORCE,
                             objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{side}_{t}_site")
            scene.add_sensor(name=f"{side}_{t}_torque", type=mujoco.mjtSensor.mjSENS_TORQUE,
                             objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{side}_{t}_site")
    return scene


def _quat_mat(q) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, np.float64))
    return m.reshape(3, 3)


def _mat_quat(m) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(m, np.float64).reshape(-1))
    return q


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
        return _build(cls, params)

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


@functools.lru_cache(maxsize=16)
def _build(cls, params) -> mujoco.MjModel:
    """The hands, the task's objects and pairs (every other contact off), the solver settings."""
    scene = hands_scene(params)
    for g in scene.geoms:
        g.contype = 0
        g.conaffinity = 0
    cls._add_objects(scene, params)
    assets.set_solver(scene, params.solver_iterations, params.ls_iterations, params.timestep, implicit_damping=True)
    return compile_scene(scene)


# --------------------------------------------------------------------------------------------
# Lift Underarm (symmetric; Tables 24, 26)
# --------------------------------------------------------------------------------------------

POT_HALF = (0.10, 0.10, 0.05)
"""Half sizes of the pot's body (a box) [m]."""
POT_HANDLE_Y = 0.15
POT_HANDLE_Z = 0.06
"""Handles at (0, +-POT_HANDLE_Y, POT_HANDLE_Z) in the pot frame, as Bi-DexHands' handle points."""


@dataclasses.dataclass(frozen=True)
class LiftUnderarmParams(BidexParams):
    base_y: float = 0.57
    """Grasp points start 8.5 cm from the handles, just outside ``hold_dist``."""
    base_range: float = 0.5
    goal_height: float = 0.4
    """The goal is the pot's start raised by this [m] (Bi-DexHands' goal displacement)."""
    up_offset: float = 0.385
    """The lift term is 3 (up_offset - |goal - pot|) while both hands hold (Bi-DexHands' 0.385)."""
    hold_dist: float = 0.08
    """A hand holds its handle when its grasp point is within this [m]."""
    lost_dist: float = 0.2
    """The episode ends when a grasp point is this far [m] from its handle."""
    pot_mass: float = 0.5


class LiftUnderarm(BidexEnv):
    """``bidex-lift-underarm``: both hands lift a pot by its two handles to a goal 0.4 m above its
    start (symmetric, eq. 8).

    Objects: the pot, a free body at y = 0 on the table (a 0.2 x 0.2 x 0.1 m box of mass
    ``pot_mass`` with a capsule handle on each side, at y = +-0.15, 6 cm up); the table top is the
    plane z = TABLE_Z (Bi-DexHands: a 0.3 m square box; here the pot cannot fall off it). Pairs: the
    pot's box with the table; each handle with its own hand's contact geoms (`contact_geoms`): a
    hand reaching for the far handle ends the episode anyway (``lost_dist``).

    Extrinsic observation (Table 26): pot position, quaternion, linear velocity, 0.2 x angular
    velocity (world frame), left and right handle positions.

    Reward (Bi-DexHands' ``compute_hand_reward``): 0.2 - d_L - d_R + lift, d the distance of
    each hand's grasp point to its handle, lift = 3 (up_offset - |goal - pot|) when both d <
    hold_dist, else 0. Ends when a d exceeds lost_dist.
    """

    spec_name = "bidex-lift-underarm"
    params_cls = LiftUnderarmParams

    @classmethod
    def _add_objects(cls, scene, params):
        table = add_table(scene, 0.3)
        pot = scene.worldbody.add_body(name="pot", pos=[0, 0, TABLE_Z + POT_HALF[2]], mass=params.pot_mass,
                                       inertia=[0.004, 0.004, 0.006])
        pot.add_freejoint(name="pot")
        pot.add_geom(name="pot_body", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(POT_HALF), rgba=[0.6, 0.7, 0.9, 1])
        for side, y in (("l", POT_HANDLE_Y), ("r", -POT_HANDLE_Y)):
            pot.add_geom(name=f"pot_handle_{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.04, 0],
                         pos=[0, y, POT_HANDLE_Z], quat=[np.sqrt(0.5), 0, np.sqrt(0.5), 0], rgba=[0.3, 0.3, 0.8, 1])
        add_pairs(scene, [table], ["pot_body"])
        add_pairs(scene, ["pot_handle_l"], contact_geoms(scene, "lh"))
        add_pairs(scene, ["pot_handle_r"], contact_geoms(scene, "rh"))

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self._pot0 = jnp.asarray(self._qpos0[self.mj_model.joint("pot").qposadr[0]:][:3])
        self._handles = jnp.array([[0.0, POT_HANDLE_Y, POT_HANDLE_Z], [0.0, -POT_HANDLE_Y, POT_HANDLE_Z]])

    def _handle_points(self, pos, quat):
        return pos + self._handles @ quat_to_mat(quat).T

    def _extrinsic(self, data, info):
        pos, quat, v, w = self._free(data, "pot")
        h = self._handle_points(pos, quat)
        return [pos, quat, v, 0.2 * w, h[0], h[1]]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        pos, quat, _, _ = self._free(data, "pot")
        d = jnp.linalg.norm(self._handle_points(pos, quat) - self.grasp_points(data), axis=-1)
        goal = self._pot0 + jnp.array([0.0, 0.0, p.goal_height])
        goal_dist = jnp.linalg.norm(goal - pos)
        hold = jnp.all(d < p.hold_dist)
        terms = {"alive": jnp.float32(0.2), "reach": -(d[0] + d[1]),
                 "lift": jnp.where(hold, 3.0 * (p.up_offset - goal_dist), 0.0)}
        done = jnp.any(d >= p.lost_dist).astype(jnp.float32)
        return terms, done, {"goal_dist": goal_dist, "hold": hold.astype(jnp.float32), "pot_z": pos[2]}


# --------------------------------------------------------------------------------------------
# Catch Underarm (asymmetric; Table 37) and Two Catch Underarm (symmetric; Table 27)
# --------------------------------------------------------------------------------------------

BALL_RADIUS = 0.03


@dataclasses.dataclass(frozen=True)
class CatchParams(BidexParams):
    episode_length: int = 75
    """Bi-DexHands' episodeLength for the catch tasks: 1.25 s at 60 Hz."""
    base_y: float = 0.60
    """The palms' grasp points 0.53 m apart (Bi-DexHands: the balls start 0.39 m apart)."""
    base_force: float = 10.0
    """Bi-DexHands' catch tasks move the bases 5x less than the lift (transition_scale 0.05 vs 0.25)."""
    base_torque: float = 2.0
    reset_noise: float = 0.05
    """Hinge angles at reset ~ U[-r, r] [rad] (Bi-DexHands: 0.2 of each joint's range)."""
    ball_noise: float = 0.01
    """Ball start position noise ~ U[-r, r]^3 [m] (Bi-DexHands' resetPositionNoise)."""
    ball_mass: float = 0.057
    """A 3 cm ball of density 500 kg/m^3 (Bi-DexHands' object density)."""
    dist_scale: float = 50.0
    """Reward per ball exp(-0.2 (dist_scale d + rotation distance)) (Bi-DexHands' distRewardScale)."""
    fall_z: float = 0.15
    """The episode ends when a ball drops this far [m] below the hand bases (Bi-DexHands: 0.3 below the
    hands' start)."""


def _rot_dist(q, g):
    """Rotation angle between unit quaternions q and g (Bi-DexHands' 2 asin |vec(q conj(g))|)."""
    d = _quat_mul(q, g * jnp.array([1.0, -1.0, -1.0, -1.0]))
    return 2.0 * jnp.arcsin(jnp.minimum(jnp.linalg.norm(d[1:]), 1.0))


def _random_rotation(key):
    """Bi-DexHands' ``randomize_rotation``: R_x(pi u0) R_y(pi u1), u ~ U[-1, 1]^2. Its mirror image
    R_x(-pi u0) R_y(pi u1) has the same law."""
    u = jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0) * jnp.pi / 2
    qx = jnp.array([jnp.cos(u[0]), jnp.sin(u[0]), 0.0, 0.0])
    qy = jnp.array([jnp.cos(u[1]), 0.0, jnp.sin(u[1]), 0.0])
    return _quat_mul(qx, qy)


class _Catch(BidexEnv):
    """Balls start above palms and must reach goals above the other palms (`BALLS`: which ball
    starts at which hand, ``+1`` left, ``-1`` right); the goal of a ball starting at one hand is
    where a ball starts at the other, with a random orientation (one draw for all balls), as
    Bi-DexHands' catch tasks. Pairs: each ball with both hands' contact geoms (`contact_geoms`);
    no table (a dropped ball ends the episode).

    Reward: sum over balls of exp(-0.2 (dist_scale |goal - ball| + rotation distance)); ends when a
    ball falls ``fall_z`` below the hand bases.
    """

    params_cls = CatchParams
    BALLS: tuple = ()

    @classmethod
    def _ball_start(cls, params, side: float) -> np.ndarray:
        """Above the palm's grasp point of the hand on `side` (+1 left, -1 right; 0: on y = 0)."""
        z = params.base_z + 0.045 + 0.01 + BALL_RADIUS
        if params.layout == "abreast-up":
            return np.array([params.base_x - GRASP_REACH, side * params.base_y, z])
        return np.array([0.0, side * (params.base_y - GRASP_REACH), z])

    @classmethod
    def _add_objects(cls, scene, params):
        hands = contact_geoms(scene, "lh") + contact_geoms(scene, "rh")
        for k, side in enumerate(cls.BALLS):
            # in the model, a lone ball sits at y = 0 so that it is its own mirror image; resets place it
            at = cls._ball_start(params, side if len(cls.BALLS) > 1 else 0.0)
            ball = scene.worldbody.add_body(name=f"ball{k}", pos=at, mass=params.ball_mass,
                                            inertia=[0.4 * params.ball_mass * BALL_RADIUS ** 2] * 3)
            ball.add_freejoint(name=f"ball{k}")
            ball.add_geom(name=f"ball{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS, 0, 0],
                          rgba=[0.9, 0.5, 0.4, 1] if k == 0 else [0.4, 0.6, 0.9, 1])
            add_pairs(scene, [f"ball{k}"], hands)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self._starts = jnp.asarray(np.stack([self._ball_start(self.params, s) for s in self.BALLS]), jnp.float32)
        self._goals = jnp.asarray(np.stack([self._ball_start(self.params, -s) for s in self.BALLS]), jnp.float32)

    def _reset_task(self, rng, data, info):
        n = self.params.ball_noise
        k_p, k_r, k_g = jax.random.split(rng, 3)
        pos = self._starts + jax.random.uniform(k_p, (3,), minval=-n, maxval=n)  # one draw for all balls
        quat = _random_rotation(k_r)
        qpos = data.qpos
        for k in range(len(self.BALLS)):
            a = int(self.mj_model.joint(f"ball{k}").qposadr[0])
            qpos = qpos.at[a:a + 3].set(pos[k]).at[a + 3:a + 7].set(quat)
        return data.replace(qpos=qpos), {**info, "goal_quat": _random_rotation(k_g)}

    def _mirror_info(self, info):
        return {**info, "goal_quat": info["goal_quat"] * jnp.array([1.0, -1.0, 1.0, -1.0])}

    def _ball_obs(self, data, info, k: int) -> list:
        pos, quat, v, w = self._free(data, f"ball{k}")
        g = info["goal_quat"]
        return [pos, quat, v, 0.2 * w, self._goals[k], g, _quat_mul(quat, g * jnp.array([1.0, -1.0, -1.0, -1.0]))]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        terms, dists, fell = {}, [], []
        for k in range(len(self.BALLS)):
            pos, quat, _, _ = self._free(data, f"ball{k}")
            d = jnp.linalg.norm(self._goals[k] - pos)
            terms[f"ball{k}"] = jnp.exp(-0.2 * (p.dist_scale * d + _rot_dist(quat, info["goal_quat"])))
            dists.append(d)
            fell.append(pos[2] < p.base_z - p.fall_z)
        done = jnp.any(jnp.stack(fell)).astype(jnp.float32)
        return terms, done, {f"goal_dist{k}": d for k, d in enumerate(dists)}


class CatchUnderarm(_Catch):
    """``bidex-catch-underarm`` (asymmetric, eq. 9): the left hand throws a ball to the right hand.

    Extrinsic observation (Table 37): ball position, quaternion, linear velocity, 0.2 x angular
    velocity, goal position, goal quaternion, goal quaternion relative to the ball's
    (q_ball conj(q_goal)). The mirror image (the ball in the right hand, the goal at the left)
    is a different task: only eq. 9's flips apply.
    """

    spec_name = "bidex-catch-underarm"
    BALLS = (1.0,)

    def _extrinsic(self, data, info):
        return self._ball_obs(data, info, 0)


class TwoCatchUnderarm(_Catch):
    """``bidex-two-catch-underarm`` (symmetric, eq. 8): each hand holds a ball; they swap them.

    Extrinsic observation (Table 27): per ball, left (ball0) then right (ball1), the blocks of
    `CatchUnderarm` (7 blocks, 24 entries).
    """

    spec_name = "bidex-two-catch-underarm"
    BALLS = (1.0, -1.0)

    def _extrinsic(self, data, info):
        return self._ball_obs(data, info, 0) + self._ball_obs(data, info, 1)


@dataclasses.dataclass(frozen=True)
class CatchAbreastParams(CatchParams):
    layout: str = "abreast-up"
    base_y: float = 0.25
    """The palms' grasp points 0.5 m apart, side by side (Bi-DexHands places the hands about as far)."""


class CatchAbreast(CatchUnderarm):
    """``bidex-catch-abreast`` (asymmetric, eq. 9): as `CatchUnderarm`, with the hands side by side,
    palms up, fingers pointing along -x (layout "abreast-up"): the left hand throws the ball sideways
    to the right hand. Extrinsic observation: Table 37, as for Catch Underarm.
    """

    spec_name = "bidex-catch-abreast"
    params_cls = CatchAbreastParams


# --------------------------------------------------------------------------------------------
# Door Open Inward (symmetric; Table 25) and Block Stack (asymmetric; Table 33): hands abreast
# --------------------------------------------------------------------------------------------

def _finger_dist(env, data, h: int, point):
    """Sum over hand h's five fingertips of their distance to ``point`` (Bi-DexHands' finger_dist)."""
    return jnp.sum(jnp.linalg.norm(data.xpos[env._tips[h]] - point, axis=-1))


DOOR_HALF = (0.01, 0.19, 0.25)
"""Half sizes of a door leaf [m] (x thickness, y width, z height)."""
DOOR_HINGE_Y = 0.4
DOOR_Z = 0.45
HANDLE_LOCAL = (0.04, -0.36, 0.0)
"""The left leaf's handle in its frame (hinge at the origin): 4 cm proud of the leaf, by its inner edge."""


@dataclasses.dataclass(frozen=True)
class DoorParams(BidexParams):
    layout: str = "abreast"
    base_y: float = 0.12
    base_z: float = 0.495
    """The grasp points at the handles' height."""
    episode_length: int = 250
    near: float = 0.5
    """The opening term counts once both hands' summed fingertip distances are below this [m]."""
    door_damping: float = 0.5
    """Damping of the door hinges [N·m·s/rad]."""


class DoorOpenInward(BidexEnv):
    """``bidex-door-open-inward`` (symmetric, eq. 8): a double door, each leaf hinged at its outer
    edge (y = +-0.4, axes mirror images: +z on the left, -z on the right, so both open with a
    positive angle), which opens only toward the hands (hinge range [0, pi/2]); the hands, abreast
    in front of it, pull it open by its handles (vertical capsules by the inner edges).

    Pairs: each handle with its own hand's contact geoms (the hands pass through the leaves: pulling
    needs the handles only). Extrinsic observation (Table 25): the two handle positions.

    Reward (Bi-DexHands'): 2 - D_L - D_R + open, D a hand's summed fingertip distance to its handle,
    open = 2 |y_L - y_R| of the handles once both D < ``near``. Ends at the time limit only.
    """

    spec_name = "bidex-door-open-inward"
    params_cls = DoorParams

    @classmethod
    def _add_objects(cls, scene, params):
        for side, sign in (("l", 1.0), ("r", -1.0)):
            leaf = scene.worldbody.add_body(name=f"door_{side}", pos=[0.0, sign * DOOR_HINGE_Y, DOOR_Z])
            leaf.add_joint(name=f"door_{side}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, sign],
                           range=[0.0, np.pi / 2], limited=True, damping=params.door_damping)
            leaf.add_geom(name=f"door_{side}_leaf", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(DOOR_HALF),
                          pos=[0.0, -sign * (DOOR_HALF[1] + 0.01), 0.0], mass=2.0, rgba=[0.6, 0.5, 0.4, 1])
            hx, hy, hz = HANDLE_LOCAL
            leaf.add_geom(name=f"door_{side}_handle", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.05, 0],
                          pos=[hx, sign * hy, hz], mass=0.1, rgba=[0.3, 0.3, 0.3, 1])
        add_pairs(scene, ["door_l_handle"], contact_geoms(scene, "lh"))
        add_pairs(scene, ["door_r_handle"], contact_geoms(scene, "rh"))

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        self._leaves = np.array([mj.body("door_l").id, mj.body("door_r").id], np.int32)
        self._handle_local = jnp.array([HANDLE_LOCAL, (HANDLE_LOCAL[0], -HANDLE_LOCAL[1], HANDLE_LOCAL[2])])

    def _handles(self, data):
        """[2, 3] world positions of the (left, right) handles."""
        return data.xpos[self._leaves] + jnp.einsum("hij,hj->hi", data.xmat[self._leaves], self._handle_local)

    def _extrinsic(self, data, info):
        h = self._handles(data)
        return [h[0], h[1]]

    def _reward_terms(self, data0, data, info0, info, action):
        h = self._handles(data)
        d = jnp.stack([_finger_dist(self, data, k, h[k]) for k in range(2)])
        opening = jnp.abs(h[0, 1] - h[1, 1])
        terms = {"alive": jnp.float32(2.0), "reach": -(d[0] + d[1]),
                 "open": jnp.where(jnp.all(d < self.params.near), 2.0 * opening, 0.0)}
        return terms, jnp.float32(0.0), {"handle_gap": opening}


BLOCK_HALF = 0.025
BLOCK_X = 0.11
"""x of the blocks' start (under the grasp points) [m]."""
BLOCK_Y = 0.12
"""|y| of the objects' start on the table (under the grasp points) [m]."""


def _add_block(scene: mujoco.MjSpec, name: str, x: float, mass: float, rgba) -> None:
    """A 5 cm box, a free body resting on the table at (x, 0) (its own mirror image)."""
    inertia = mass * (2 * BLOCK_HALF) ** 2 / 6
    b = scene.worldbody.add_body(name=name, pos=[x, 0.0, TABLE_Z + BLOCK_HALF], mass=mass, inertia=[inertia] * 3)
    b.add_freejoint(name=name)
    b.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[BLOCK_HALF] * 3, rgba=rgba)


def _place(env, data, starts: dict):
    """`data` with each free joint of `starts` ({name: position}) moved to its position."""
    qpos = data.qpos
    for name, at in starts.items():
        a = int(env.mj_model.joint(name).qposadr[0])
        qpos = qpos.at[a:a + 3].set(at)
    return data.replace(qpos=qpos)


@dataclasses.dataclass(frozen=True)
class TableAbreastParams(BidexParams):
    """The hands abreast, palms down, their grasp points 10 cm above the table."""

    layout: str = "abreast"
    base_y: float = 0.12
    base_z: float = 0.56


@dataclasses.dataclass(frozen=True)
class BlockStackParams(TableAbreastParams):
    episode_length: int = 250
    block_mass: float = 0.1
    near: float = 0.5
    """The stacking terms count once both hands' summed fingertip distances are below this [m]."""


class BlockStack(BidexEnv):
    """``bidex-block-stack`` (asymmetric, eq. 9): two 5 cm blocks on a table, one under each hand;
    the left block goes on top of the right one, where the right one starts (the stacking order is
    in the reward, so the task's mirror image, right on left, is another task).

    In the model both blocks sit at y = 0 (x = BLOCK_X and BLOCK_X + 0.1), each its own mirror image,
    and a reset puts them at y = +-BLOCK_Y. Pairs: each block with the table, the other block, and
    both hands' contact geoms. Extrinsic observation (Table 33): per block (left, right) position,
    quaternion, linear velocity, 0.2 x angular velocity.

    Reward (Bi-DexHands'): 1.5 - D_L - D_R + 2 (0.24 - g_top - g_bottom) once both D < ``near`` +
    50 (0.05 - |z_top - z_goal_top|) once both g < 0.07; D a hand's summed fingertip distance to its
    block, g a block's distance to its goal (bottom: the right block's start; top: 5 cm above it).
    Ends at the time limit or when a block leaves the table (z below it).
    """

    spec_name = "bidex-block-stack"
    params_cls = BlockStackParams

    @classmethod
    def _add_objects(cls, scene, params):
        table = add_table(scene, 0.4)
        hands = contact_geoms(scene, "lh") + contact_geoms(scene, "rh")
        for k, x in enumerate((BLOCK_X, BLOCK_X + 0.1)):
            _add_block(scene, f"block{k}", x, params.block_mass, [0.9, 0.5, 0.4, 1] if k == 0 else [0.4, 0.6, 0.9, 1])
            add_pairs(scene, [table], [f"block{k}"])
            add_pairs(scene, [f"block{k}"], hands)
        add_pairs(scene, ["block0"], ["block1"])

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        z = TABLE_Z + BLOCK_HALF
        self._starts = jnp.array([[BLOCK_X, BLOCK_Y, z], [BLOCK_X, -BLOCK_Y, z]])
        self._goals = jnp.array([[BLOCK_X, -BLOCK_Y, z + 2 * BLOCK_HALF], [BLOCK_X, -BLOCK_Y, z]])

    def _reset_task(self, rng, data, info):
        return _place(self, data, {f"block{k}": self._starts[k] for k in range(2)}), info

    def _extrinsic(self, data, info):
        out = []
        for k in range(2):
            pos, quat, v, w = self._free(data, f"block{k}")
            out += [pos, quat, v, 0.2 * w]
        return out

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        pos = jnp.stack([self._free(data, f"block{k}")[0] for k in range(2)])
        d = jnp.stack([_finger_dist(self, data, k, pos[k]) for k in range(2)])
        g = jnp.linalg.norm(self._goals - pos, axis=-1)
        near = jnp.all(d < p.near)
        terms = {"alive": jnp.float32(1.5), "reach": -(d[0] + d[1]),
                 "place": jnp.where(near, 2.0 * (0.24 - g[0] - g[1]), 0.0),
                 "stack": jnp.where(jnp.all(g < 0.07), 50.0 * (0.05 - jnp.abs(self._goals[0, 2] - pos[0, 2])), 0.0)}
        done = jnp.any(pos[:, 2] < TABLE_Z).astype(jnp.float32)
        return terms, done, {"goal_dist_top": g[0], "goal_dist_bottom": g[1]}


CUP_HALF = 0.05
"""Outer half width of the cup [m] (a square, open box of 1 cm walls)."""
CUP_WALL = 0.01
CUP_DEPTH = 0.07


@dataclasses.dataclass(frozen=True)
class GraspAndPlaceParams(TableAbreastParams):
    episode_length: int = 500
    solver_iterations: int = 4
    """Two more than the other tasks: at 2, fingertips pressed into the cup's walls resolved
    differently from their mirror image (the rollout audit's dynamics_symmetry, 15 of 256)."""
    max_contacts: int = 64
    """Contacts MJX keeps per physics step: the deepest of the 286 its pairs can make (its
    ``max_contact_points`` numeric; MuJoCo's own engine ignores it). MJX's Newton solver with an
    elliptic cone builds a dense [nefc, nefc] matrix for every Hessian, so a step costs about
    nefc^2 (and worse past the caches): the 302 contacts grasp-and-place once had (nefc 1014) ran
    30x slower than catch abreast's 36 (nefc 216) on CPU, 40x on an H200. With 64 (nefc 300)
    nothing is dropped while at most 64 touch; without the cap, MJX rollouts touched 12 at most
    under random actions and 36 with both hands closing on their objects (and native MuJoCo lifts
    the cube within 40: `tests/test_bidex.py`). The pick is by depth, not by the contacts' order,
    so a state and its mirror image keep mirror-image contacts."""
    cube_mass: float = 0.1
    cup_mass: float = 0.2
    lost_dist: float = 1.5
    """The episode ends when a hand's summed fingertip distance to its object reaches this [m]."""


class GraspAndPlace(BidexEnv):
    """``bidex-grasp-and-place`` (asymmetric, eq. 9): a 5 cm cube on the table under the right hand
    and an open cup (10 cm square, 7 cm deep, 1 cm walls) under the left one; the cube goes into the cup. The
    roles are in the reward (the right hand's object is the cube), so the mirror image is another
    task.

    In the model the cube and the cup sit at y = 0 (x = BLOCK_X and BLOCK_X + 0.15), each its own
    mirror image, and a reset puts the cup at y = +BLOCK_Y, the cube at -BLOCK_Y. Pairs: the cube with
    the table, the cup's five walls and both hands' contact geoms (`contact_geoms`); the cup's base
    with the table; the cup's walls with each hand's two palm boxes and five fingertip capsules (a
    cup is pushed and held, not grasped between finger links): 113 pairs, up to 286 contacts in
    MJX (box-box 4 each, capsule-box 2, box-plane 4), of which MJX keeps the ``max_contacts``
    deepest. The objects' geoms collide through these pairs only (contype = conaffinity = 0): with
    MuJoCo's default 1 the cup's four walls also met the table, 16 contacts more, redundant with
    the base's 4 at the same corners. Extrinsic observation
    (Table 34): cube position, quaternion, linear velocity, 0.2 x angular velocity, the same of the
    cup (its origin: the centre of its base's underside).

    Reward (Bi-DexHands' ``compute_hand_reward`` of this task): exp(-10 D_R) + exp(-10 D_L) +
    2 exp(-10 |cube - target|), D_R the right hand's summed fingertip distance to the cube, D_L the
    left hand's to the target, the target the cube's centre resting in the cup. Ends when a D
    reaches ``lost_dist``, or at the time limit.
    """

    spec_name = "bidex-grasp-and-place"
    params_cls = GraspAndPlaceParams

    @classmethod
    def _add_objects(cls, scene, params):
        table = add_table(scene, 0.4)
        hands = contact_geoms(scene, "lh") + contact_geoms(scene, "rh")
        _add_block(scene, "cube", BLOCK_X, params.cube_mass, [0.9, 0.5, 0.4, 1])
        h, w, d = CUP_HALF, CUP_WALL, CUP_DEPTH
        i_cup = params.cup_mass * (2 * h) ** 2 / 6
        cup = scene.worldbody.add_body(name="cup", pos=[BLOCK_X + 0.15, 0.0, TABLE_Z], mass=params.cup_mass,
                                       inertia=[i_cup, i_cup, i_cup], ipos=[0, 0, d / 3])
        cup.add_freejoint(name="cup")
        walls = {"cup_base": ([h, h, w / 2], [0, 0, w / 2]),
                 "cup_px": ([w / 2, h, d / 2], [h - w / 2, 0, d / 2]),
                 "cup_nx": ([w / 2, h, d / 2], [w / 2 - h, 0, d / 2]),
                 "cup_py": ([h - w, w / 2, d / 2], [0, h - w / 2, d / 2]),
                 "cup_ny": ([h - w, w / 2, d / 2], [0, w / 2 - h, d / 2])}
        for name, (size, pos) in walls.items():
            cup.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, rgba=[0.4, 0.6, 0.9, 1])
        add_pairs(scene, [table], ["cube", "cup_base"])
        add_pairs(scene, ["cube"], list(walls) + hands)
        tips = ("palm", "ffdistal", "mfdistal", "rfdistal", "lfdistal", "thdistal")
        add_pairs(scene, list(walls), [g for side in SIDES for g in contact_geoms(scene, side, tips)])
        for g in (table, "cube", *walls):  # the explicit pairs only (`_build` turned the hands' geoms off)
            scene.geom(g).contype = scene.geom(g).conaffinity = 0
        scene.add_numeric(name="max_contact_points", data=[params.max_contacts])

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self._starts = {"cube": jnp.array([BLOCK_X, -BLOCK_Y, TABLE_Z + BLOCK_HALF]),
                        "cup": jnp.array([BLOCK_X, BLOCK_Y, TABLE_Z])}
        self._in_cup = jnp.array([0.0, 0.0, CUP_WALL + BLOCK_HALF])

    def _reset_task(self, rng, data, info):
        return _place(self, data, self._starts), info

    def _extrinsic(self, data, info):
        out = []
        for name in ("cube", "cup"):
            pos, quat, v, w = self._free(data, name)
            out += [pos, quat, v, 0.2 * w]
        return out

    def _reward_terms(self, data0, data, info0, info, action):
        cube, _, _, _ = self._free(data, "cube")
        cup, cup_quat, _, _ = self._free(data, "cup")
        target = cup + quat_to_mat(cup_quat) @ self._in_cup
        d_r, d_l = _finger_dist(self, data, 1, cube), _finger_dist(self, data, 0, target)
        place = jnp.linalg.norm(cube - target)
        terms = {"right_reach": jnp.exp(-10.0 * d_r), "left_reach": jnp.exp(-10.0 * d_l),
                 "place": 2.0 * jnp.exp(-10.0 * place)}
        done = ((d_r >= self.params.lost_dist) | (d_l >= self.params.lost_dist)).astype(jnp.float32)
        return terms, done, {"place_dist": place}


# --------------------------------------------------------------------------------------------
# The specs' shared parts (tasks/bidex-*.toml carry their output; tests compare)
# --------------------------------------------------------------------------------------------

TABLE23 = (["wrist joint0", "wrist joint1"] + [f"{f} finger joint{k}" for f in ("first", "middle", "ring")
                                                for k in range(3)]
           + [f"little finger joint{k}" for k in range(4)] + [f"thumb joint{k}" for k in range(5)])
"""Table 23's names of one hand's joints, in the order of `HAND_ACTUATORS`."""


def action_names() -> list[str]:
    """The 52 actuator names in the spec's (Table 23's) action order."""
    return ([f"{s}_A_{j}" for s in SIDES for j in HAND_ACTUATORS]
            + [f"{s}_A_base_{d}" for s in SIDES for d in BASE_DOFS])


def joint_table_toml(model: mujoco.MjModel) -> str:
    """The spec's ``[[joints]]`` rows, derived from ``model``'s kinematics, in action order."""
    from symrl.envs.mirror import derive_actuator_table

    table = derive_actuator_table(model)
    base = [f"base {'force' if k < 3 else 'torque'} {'xyz'[k % 3].upper()}" for k in range(6)]
    printed = ([f"{s} {n}" for s in ("Left", "Right") for n in TABLE23]
               + [f"{s} {n}" for s in ("Left", "Right") for n in base])
    rows = []
    for i, name in enumerate(action_names()):
        r = table[name]
        rows.append(f'[[joints]]                          # ID {i}: Table 23 "{printed[i].title()}"\n'
                    f'name = "{r.name}"\nside = "{r.side}"\nflip = {r.flip}\nto = "{r.partner}"\n')
    return "\n".join(rows)


def hand_blocks_toml(model: mujoco.MjModel) -> str:
    """Table 24's blocks of both hands (left first), as the env lays them out (`BidexEnv._hand_obs`);
    the hinge blocks' signs are derived (`symrl.envs.mirror.derive_hinge_table`), and each hinge's
    partner must sit at the same place in the other hand's list."""
    from symrl.envs.mirror import derive_hinge_table

    hinge = derive_hinge_table(model)
    names = {s: [model.joint(j).name for j in range(model.njnt) if model.joint(j).name.startswith(f"{s}_")
                 and not model.joint(j).name.startswith(f"{s}_base")] for s in SIDES}
    flips = []
    for k, (a, b) in enumerate(zip(names["lh"], names["rh"])):
        if hinge[a].partner != b:
            raise ValueError(f"hinge {a!r} mirrors onto {hinge[a].partner!r}, not {b!r}")
        if hinge[a].flip < 0:
            flips.append(k)
    hflip = f"flip = {flips}\n" if flips else ""
    pad = " " * 29
    blocks = (("q", 24, hflip, "the 24 hinge angles, scaled to [-1, 1] over their ranges"),
              ("qdot", 24, hflip, "0.2 x the 24 hinge velocities"),
              ("tau", 24, hflip, "10 x the actuator torque at each hinge"),
              ("f", 65, "flip = [1, 4, 6, 8, 10, 12]\nflip_period = 13\n",
               "5 fingertips x (pos, quat wxyz, linvel, angvel), world frame"),
              ("s", 30, "flip = [1, 3, 5]\nflip_period = 6\n", "10 x 5 fingertips x (force, torque) from the parent"),
              ("p", 6, "flip = [1, 3, 5]\n", "base joints: x, y, z, roll, pitch, yaw"))
    return "\n".join(f'[[obs]]{pad}# {note}\nname = "{name}_{s}"\ndim = {dim}\nkind = "intrinsic"\n'
                     f'{flip}to = "{name}_{o}"\n'
                     for s, o in (("L", "R"), ("R", "L")) for name, dim, flip, note in blocks)
