"""MuJoCo Menagerie's ``unitree_a1``, edited for MJX (`make_model`).

The model has 12 hinges, 3 per leg: ``<leg>_hip_joint`` (abduction, axis x), ``<leg>_thigh_joint``
and ``<leg>_calf_joint`` (pitch, axis y), each driven by a position actuator named after its link
(``FR_hip``, ``FR_thigh``, ``FR_calf``, ...). The action is the PD target of eq. (18):
ctrl = q_def + action_scale · a (clipped to the actuator's ctrlrange), q_def the ``home`` keyframe
(hip 0, thigh 0.9, calf -1.8 rad), at 50 Hz (``n_frames`` = 4 physics steps of 5 ms). The PD
gains are the paper's, not Menagerie's: kp = 30 N·m/rad and kd = 0.75 N·m·s/rad, the centres of
Table 7's ranges [24, 36] and [0.6, 0.9] (absolute gains, as legged_gym's ``stiffness`` and
``damping``); Menagerie's servos have kp = 100 and no kd. Menagerie's passive joint damping (1 or
2), armature (0.01) and friction loss (0.2) stay: they model the motor and gearbox, not the PD
loop. Legs in Table 29's order: FL, FR, RL, RR; per leg hip, thigh, calf. The spec's joint table
names the actuators; it is derived from the kinematics and equals Table 29's pattern: hip F = -1
(axis x mirrors to -x as a pseudovector), thigh and calf F = +1 (axis y mirrors to itself).

What was pruned or changed for MJX speed (and why):
* Meshes, mesh geoms and the trunk texture (`assets.menagerie_spec`): visual only; every body has
  an explicit inertial, so masses are Menagerie's.
* Contacts: every geom has contype = conaffinity = 0; only explicit floor pairs exist: the four
  foot spheres (2 cm, at the calf ends; unnamed in a1.xml, named ``<leg>_foot`` here) with
  ``contacts = "feet"`` (default, 4 contacts), every collision geom with ``"body"`` (FL_hip's
  hip cylinder, given twice in a1.xml, once). No self-collisions. A pair takes the foot's contact
  parameters (the foot has priority 1 in a1.xml, so MuJoCo's own mixing uses its friction, solref
  and solimp), with condim 3: Menagerie's feet have condim 6 (torsional and rolling friction of a
  2 cm sphere, negligible for these tasks), in an elliptic cone; here the cone is pyramidal
  (Menagerie's impratio 100 kept), which MJX's 2-iteration Newton solver handles with fewer rows.
  An episode ends when the trunk's origin drops below ``min_height`` or a corner of its collision
  box below the floor, when a hip joint comes within ``min_hip_height`` (the hip cylinder's
  radius) or a knee within ``min_knee_height`` of the floor, or (locomotion) when the trunk turns
  over, so a body that would need a pruned contact ends the episode instead.
* Solver: Newton, 2 iterations, 4 line-search iterations, timestep 5 ms (Menagerie: 2 ms, 100
  iterations); Euler's implicit joint damping off (joint damping 1-2, stable explicitly at 5 ms).
* No sensors (a1.xml has none; the observation reads qpos and qvel).

Menagerie's A1 is not exactly mirror symmetric: the trunk's centre of mass sits 4.1 mm to the left
(``pos="0 0.0041 -0.0005"``) and its inertia has products Ixy, Iyz; the hips' and thighs'
inertials mirror onto each other. ``symmetric_trunk = true`` (default) keeps the trunk's mirror
symmetric part (COM y = 0, Ixy = Iyz = 0) so that the task is symmetric as the paper's method
presumes; ``false`` keeps Menagerie's trunk (the rollout audit then measures the asymmetry).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from symrl.envs import assets

LEGS = ("FL", "FR", "RL", "RR")
"""Table 29's leg order."""
LINKS = ("hip", "thigh", "calf")
ACTUATORS = tuple(f"{leg}_{link}" for leg in LEGS for link in LINKS)
"""The spec's action order (Table 29): FL hip, thigh, calf, FR ..., RL ..., RR ...."""
FEET = tuple(f"{leg}_foot" for leg in LEGS)
HOME = "home"
"""Menagerie's keyframe with the default stance q_def (hip 0, thigh 0.9, calf -1.8 rad)."""


def load_spec() -> mujoco.MjSpec:
    """Menagerie's ``unitree_a1/scene.xml`` without meshes (`assets.menagerie_spec`).

    Raises:
        FileNotFoundError: naming ``MENAGERIE_ROOT`` (`assets.menagerie_spec`).
    """
    return assets.menagerie_spec("unitree_a1", "scene")


def name_feet(spec: mujoco.MjSpec, legs, link: str, source: str) -> None:
    """Name the foot sphere of each leg's body ``<leg>_<link>`` ``<leg>_foot`` (`source`, the robot's
    file, leaves them unnamed): the A1's calves, ANYmal C's shanks.

    Raises:
        ValueError: naming `source` and the body, for a body without exactly one sphere geom.
    """
    for leg in legs:
        body = spec.body(f"{leg}_{link}")
        spheres = [g for g in body.geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
        if len(spheres) != 1:
            raise ValueError(f"{source}: body {leg}_{link} has {len(spheres)} sphere geoms (need one foot)")
        spheres[0].name = f"{leg}_foot"


def _named_spec() -> mujoco.MjSpec:
    """`load_spec` with each calf's foot sphere named ``<leg>_foot`` (a1.xml leaves them unnamed)."""
    spec = load_spec()
    name_feet(spec, LEGS, "calf", "unitree_a1/a1.xml")
    return spec


def _drop_duplicate_geoms(spec: mujoco.MjSpec) -> None:
    """Delete a geom that repeats another of its body (same type, size, pos, quat, fromto): a1.xml
    gives FL_hip its hip cylinder twice (``hip_left`` and an explicit copy), FR_hip once, which would
    double the left hip's floor contact with ``contacts = "body"``."""
    seen = set()
    for g in list(spec.geoms):
        shape = np.nan_to_num(np.concatenate([g.size, g.pos, g.quat, g.fromto]))  # fromto is nan when unset
        key = (g.parent.name, int(g.type), *np.round(shape, 9))
        if key in seen:
            spec.delete(g)
        seen.add(key)


def _symmetrise_trunk(spec: mujoco.MjSpec) -> None:
    """The trunk's inertial reduced to its mirror symmetric part: COM y = 0, Ixy = Iyz = 0."""
    trunk = spec.body("trunk")
    trunk.ipos = np.asarray(trunk.ipos) * np.array([1.0, 0.0, 1.0])
    full = np.asarray(trunk.fullinertia, np.float64)  # (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
    trunk.fullinertia = full * np.array([1.0, 1.0, 1.0, 0.0, 1.0, 0.0])


def make_full_model(control_dt: float) -> mujoco.MjModel:
    """Menagerie's A1 scene without meshes and otherwise unedited (every collision geom, self-collisions
    as a1.xml's defaults allow, condim 6 feet, elliptic cone, impratio 100, MuJoCo's default solver, 2 ms,
    Menagerie's trunk and servos), the feet named: the robot-side model of `symrl.policy.sim2sim`, whose
    controller sets the PD gains from the policy's sidecar."""
    from symrl.envs.mjx_env import full_model

    return full_model(_named_spec(), control_dt)


@functools.lru_cache(maxsize=8)
def make_model(contacts: str = "feet", solver_iterations: int = 2, ls_iterations: int = 4,
               timestep: float = 0.005, kp: float = 30.0, kd: float = 0.75, condim: int = 3,
               symmetric_trunk: bool = True, userdata: int = 0) -> mujoco.MjModel:
    """Menagerie's A1 scene without meshes, with floor pairs only, the paper's PD gains (`kp`,
    `kd`) on every position actuator, a pyramidal cone and `condim` at the floor pairs.

    `userdata`: size of ``mjData.userdata`` (the env's per-step buffer of delayed PD targets
    when randomising, see `A1Randomization.step`).
    """
    spec = _named_spec()
    if symmetric_trunk:
        _symmetrise_trunk(spec)
    assets.keep_sensors(spec, [])
    if contacts == "body":
        _drop_duplicate_geoms(spec)
        for i, g in enumerate(spec.geoms):
            if g.name != "floor":
                g.name = g.name or f"{g.parent.name}_geom{i}"
    geoms = assets.floor_contact_geoms(spec, contacts, FEET, "a1")
    return compile_pd_model(spec, geoms, condim, kp, kd, userdata, solver_iterations, ls_iterations, timestep)


def compile_pd_model(spec: mujoco.MjSpec, geoms, condim: int, kp: float, kd: float, userdata: int,
                     solver_iterations: int, ls_iterations: int, timestep: float) -> mujoco.MjModel:
    """Compile a Menagerie quadruped's edited `spec` as `make_model` does the A1's (ANYmal C's too):
    floor pairs for `geoms` only, each with the parameters of its geom of higher priority and
    `condim`; the PD gains `kp`, `kd` on every position actuator; a pyramidal cone; `userdata`
    entries of ``mjData.userdata``; the Newton solver without Euler's implicit damping."""
    assets.floor_pairs_only(spec, "floor", geoms)
    assets.pairs_by_priority(spec, "floor", condim)
    for a in spec.actuators:
        a.gainprm[0] = kp
        a.biasprm[1] = -kp
        a.biasprm[2] = -kd
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.nuserdata = userdata
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep, implicit_damping=False)
    return spec.compile()
