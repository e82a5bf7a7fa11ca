"""MuJoCo Menagerie's ``anybotics_anymal_c`` (MJX variant, ``scene_mjx.xml``), edited for MJX (`make_model`).

The model has 12 hinges, 3 per leg: ``<leg>_HAA`` (hip abduction/adduction, its axis along the base's
x), ``<leg>_HFE`` (hip flexion/extension) and ``<leg>_KFE`` (knee flexion/extension, both along the
base's y), each driven by a position actuator of the same name. Legs in the order LF, RF, LH, RH (left
front, right front, left hind, right hind; Table 29's order, front pair first), per leg HAA, HFE, KFE.
The base sits yawed by a half-turn in the file (``quat="0 0 0 1"``: its own +x, the front, is the
world's -x at ``qpos0``); the ``standing`` keyframe turns it back (identity quaternion).

The action is the PD target ctrl = q_def + action_scale · a (clipped to the actuator's ctrlrange),
q_def the ``standing`` keyframe (HAA 0, HFE ±0.524, KFE ∓0.785 rad: front legs +/-, hind legs -/+),
at 50 Hz (``n_frames`` = 4 physics steps of 5 ms). PD gains: kp = 100 N·m/rad, the stiffness of the
file's ``affine`` actuator class (its position servos: kp 100, ctrlrange ±6.28 rad, forcerange ±80
N·m), kept; kd = 2 N·m·s/rad, which the file does not set (its servos have no velocity term, only
the joints' passive damping of 1): legged_gym's ANYmal C PD damping (its stiffness there is 80, the
same order as the file's 100). At kp 100 that is about a fifth of critical damping (2 √(kp I)) at
HAA and HFE (joint inertia I ≈ 0.29 kg·m² in the standing pose) and four fifths at KFE (I ≈ 0.016),
and stable at the explicit 5 ms step ((kd + 1) dt / I ≈ 0.9 < 2 at KFE, the passive damping
included). The joints' passive damping (1) stays: it models the drive.

Both of the robot's mirrors are derived from these kinematics (`symrl.envs.mirror`): left-right
(y -> -y, axis 1; LF <-> RF, LH <-> RH; HAA F = -1, HFE and KFE F = +1) and front-hind (x -> -x,
axis 0; LF <-> LH, RF <-> RH; HAA F = +1, HFE and KFE F = -1). The spec's joint table and its
``front-hind`` generator's rows must equal them (checked when the env is built).

What was pruned or changed for MJX speed (and why):
* Meshes, mesh geoms, file textures and the materials using them (`assets.menagerie_spec`): visual
  only; every body has an explicit inertial (total mass 44.965 kg).
* Contacts: the file's only collision geoms are the four foot spheres (3 cm, on the shanks; unnamed
  in the file, named ``<leg>_foot`` here); every contact is off and only the four explicit
  floor-foot pairs exist, each with the foot's parameters (the feet have priority 1, so MuJoCo's
  own mixing takes them: friction 0.8, solref 0.02 1, solimp 0.015 1 0.031) and condim 3, as in the
  file; pyramidal cone, impratio 100 (the file's). No self-collisions. An episode ends when the base,
  a hip or a knee comes too low (`symrl.envs.anymal.base.AnymalEnv._fallen`): bodies without
  collision geoms would pass through the floor.
* Solver: Newton, 2 iterations, 4 line-search iterations, timestep 5 ms (the file: 1 iteration,
  MuJoCo's 2 ms); Euler's implicit joint damping off (the file's ``eulerdamp="disable"``).
* No sensors (the file has none; the observation reads qpos and qvel).

Menagerie's ANYmal C is not exactly symmetric under either mirror alone: the base's centre of mass
sits 2.5 mm ahead of its origin, and the left and right hip inertials (and the thighs') differ by a
few per cent, laid out point-symmetrically (LF like RH, RF like LH: symmetric under the half-turn
about z that is the product of the two mirrors, docs/audits/model-symmetry.md). ``symmetric = true``
(default) moves the base's centre of mass onto both planes and averages each left-right pair
(`symrl.envs.symmetrize.symmetrize`); with the half-turn symmetry that makes the model symmetric under
both mirrors, as the group's methods presume; ``false`` keeps Menagerie's inertials.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.a1.model import compile_pd_model, name_feet

MENAGERIE = "anybotics_anymal_c"
ENTRY = "scene_mjx"
LEGS = ("LF", "RF", "LH", "RH")
"""Table 29's leg order (front pair, then hind pair; left first)."""
JOINTS = ("HAA", "HFE", "KFE")
ACTUATORS = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS)
"""The spec's action order: LF HAA, HFE, KFE, RF ..., LH ..., RH ... (also the file's actuator order)."""
FEET = tuple(f"{leg}_foot" for leg in LEGS)
HOME = "standing"
"""The file's keyframe with the default stance q_def."""
BASE = "base"


def load_spec() -> mujoco.MjSpec:
    """Menagerie's ``anybotics_anymal_c/scene_mjx.xml`` without meshes (`assets.menagerie_spec`).

    Raises:
        FileNotFoundError: naming ``MENAGERIE_ROOT`` (`assets.menagerie_spec`).
    """
    return assets.menagerie_spec(MENAGERIE, ENTRY)


def _named_spec() -> mujoco.MjSpec:
    """`load_spec` with each shank's foot sphere named ``<leg>_foot`` (the file leaves them unnamed)."""
    spec = load_spec()
    name_feet(spec, LEGS, "SHANK", MENAGERIE)
    return spec


def make_full_model(control_dt: float) -> mujoco.MjModel:
    """Menagerie's ANYmal C (MJX variant) without meshes and otherwise unedited (its contacts, solver
    and servos), the feet named: the robot-side model of `symrl.policy.sim2sim`."""
    from symrl.envs.mjx_env import full_model

    return full_model(_named_spec(), control_dt)


@functools.lru_cache(maxsize=8)
def make_model(contacts: str = "feet", solver_iterations: int = 2, ls_iterations: int = 4,
               timestep: float = 0.005, kp: float = 100.0, kd: float = 2.0, condim: int = 3,
               symmetric: bool = True, userdata: int = 0) -> mujoco.MjModel:
    """Menagerie's ANYmal C without meshes, with the four floor-foot pairs only, PD gains `kp`, `kd`
    on every position actuator and `condim` at the pairs; ``symmetric``: the inertials made symmetric
    under both mirrors (module docstring).

    `userdata`: size of ``mjData.userdata`` (the per-step buffer of delayed PD targets when
    randomising, `symrl.envs.a1.randomize.A1Randomization.step`).
    """
    if contacts != "feet":
        raise ValueError(f"anymal: contacts must be 'feet' (the model's only collision geoms), got {contacts!r}")
    spec = _named_spec()
    if symmetric:
        base = spec.body(BASE)
        base.ipos = np.asarray(base.ipos) * np.array([0.0, 0.0, 1.0])  # on both planes
    assets.keep_sensors(spec, [])
    model = compile_pd_model(spec, FEET, condim, kp, kd, userdata, solver_iterations, ls_iterations, timestep)
    if symmetric:
        from symrl.envs.symmetrize import symmetrize

        symmetrize(model)  # left-right pairs averaged, in place
    return model
