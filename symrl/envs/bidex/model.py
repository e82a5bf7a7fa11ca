"""The Bi-DexHands scene on MuJoCo Menagerie's Shadow Hands: the two hands on their bases
(`hands_scene`), the parts the tasks build their objects from (`add_table`, `add_block`,
`add_pairs`, `contact_geoms`) and the model build (`build`).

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
  pyramidal cone builds contact frames that do not mirror, see `symrl.envs.bimanual.model`).
"""

from __future__ import annotations

import contextlib
import functools
import warnings
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.mirror import S, body_frame_turns, derive_body_partners

if TYPE_CHECKING:
    from symrl.envs.bidex.base import BidexParams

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
BLOCK_HALF = 0.025
BLOCK_X = 0.11
"""x of the blocks' start (under the grasp points) [m]."""
BLOCK_Y = 0.12
"""|y| of the objects' start on the table (under the grasp points) [m]."""


def action_names() -> list[str]:
    """The 52 actuator names in the spec's (Table 23's) action order."""
    return ([f"{s}_A_{j}" for s in SIDES for j in HAND_ACTUATORS]
            + [f"{s}_A_base_{d}" for s in SIDES for d in BASE_DOFS])


def _hand(side: str) -> mujoco.MjSpec:
    """Menagerie's ``<side>_hand.xml`` without meshes, its grasp site (the right hand has one)
    renamed ``<side>_grasp``."""
    name = {"lh": "left_hand", "rh": "right_hand"}[side]
    spec = assets.menagerie_spec("shadow_hand", name)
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


def add_block(scene: mujoco.MjSpec, name: str, x: float, mass: float, rgba) -> None:
    """A 5 cm box, a free body resting on the table at (x, 0) (its own mirror image)."""
    inertia = mass * (2 * BLOCK_HALF) ** 2 / 6
    b = scene.worldbody.add_body(name=name, pos=[x, 0.0, TABLE_Z + BLOCK_HALF], mass=mass, inertia=[inertia] * 3)
    b.add_freejoint(name=name)
    b.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[BLOCK_HALF] * 3, rgba=rgba)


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


@functools.lru_cache(maxsize=16)
def build(cls, params) -> mujoco.MjModel:
    """The hands, the task's objects and pairs (every other contact off), the solver settings."""
    scene = hands_scene(params)
    for g in scene.geoms:
        g.contype = 0
        g.conaffinity = 0
    cls._add_objects(scene, params)
    assets.set_solver(scene, params.solver_iterations, params.ls_iterations, params.timestep, implicit_damping=True)
    return compile_scene(scene)
