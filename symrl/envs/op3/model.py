"""MuJoCo Menagerie's ``robotis_op3``, edited for MJX (`make_model`).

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
  hand-box normals are arbitrary (see `symrl.envs.bimanual.model`).
* No sensors (op3.xml has none; the IMU is read from qvel and the torso orientation).
On the 2-core development CPU at 64 envs (`bench/sim_throughput.py --num-envs 64 --steps 100`)
locomotion / pickup ran 1.2k / 0.9k env-steps/s (6.1k / 4.6k physics steps/s; compile 52 / 87 s),
under load from other jobs. No GPU numbers yet.

"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.mirror import S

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
def make_full_model(control_dt: float) -> mujoco.MjModel:
    """Menagerie's OP3 scene without meshes and otherwise unedited (no head-tilt or inertial repair,
    Menagerie's servos; every remaining geom collides as op3.xml's defaults say, MuJoCo's default
    solver, 2 ms): the robot-side model of `symrl.policy.sim2sim`. The collision meshes are stripped
    with the visual ones, so its contacts are the four sole boxes', self-collisions between the feet
    included."""
    from symrl.envs.mjx_env import full_model

    return full_model(assets.menagerie_spec("robotis_op3", "scene"), control_dt)


def make_model(task: str = "locomotion", contacts: str = "feet", solver_iterations: int = 1, ls_iterations: int = 4,
               timestep: float = 0.005, cone: str = "pyramidal", box_mass: float = 0.1) -> mujoco.MjModel:
    """Menagerie's OP3, edited for MJX (see the module docstring); ``task`` "pickup" adds the hands
    and the box (a free 0.15 m cube of ``box_mass`` [kg], 0.75 m ahead until `Op3PickupBox` places it).

    Raises:
        ValueError: an unknown task, contact set or cone.
        FileNotFoundError: naming MENAGERIE_ROOT, where Menagerie's files can be neither read nor fetched.
    """
    if task not in ("locomotion", "pickup"):
        raise ValueError(f"op3: task must be 'locomotion' or 'pickup', got {task!r}")
    if contacts != "feet":
        raise ValueError(f"op3: contacts must be 'feet' (the stripped model keeps only its foot boxes), "
                         f"got {contacts!r}")
    if cone not in ("pyramidal", "elliptic"):
        raise ValueError(f"op3: cone must be 'pyramidal' or 'elliptic', got {cone!r}")
    spec = assets.menagerie_spec("robotis_op3", "scene")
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
