"""The bimanual robot's MJCF, generated from one arm description (`model_xml`, `make_model`).

Model. The MJCF is generated here (`model_xml`) from one arm description; the right arm is the
left one with every position reflected (y -> -y) and the *same* hinge axis vectors, as on real
robots, so yaw and roll joints mirror with F = -1 and pitch joints with F = +1 (the HIRO pattern
of Table 19), and joint ranges are reflected accordingly. Per arm (action order):
``shoulder_yaw`` (z), ``shoulder_pitch`` (y), ``elbow`` (y), ``wrist_pitch`` (y), ``wrist_roll``
(z), ``finger_a`` (y: the gripper; ``finger_b`` follows it through a joint equality and has no
actuator). Every body frame is world-aligned at q = 0. The spec's joint table is the one
`symrl.envs.mirror.derive_actuator_table` derives from the kinematics (reflect each hinge's anchor
and axis across y = 0 in the default pose: the partner is the hinge at the mirrored anchor, a
hinge axis u maps to -S u with S = diag(1, -1, 1), F = +1 if that is the partner's axis, -1 if
its negative); the env refuses a spec that disagrees.

What was pruned to keep MJX fast (and why):
* Collisions: every geom has contype = conaffinity = 0; only explicit <pair>s exist: finger pads
  with the task's objects, objects with the table, the place block with the cup's four walls,
  and (``contacts = "table"``, the default) finger pads with the table, which keeps hands from
  scooping objects from below. Arm links, palms and the cup pass through everything else
  (no arm-arm, arm-object or hand-cup contacts): each pair adds rows to every solve and none of
  them is needed for these tasks.
* Primitive geoms only (capsules, boxes, a plane): no meshes, no GJK convex-convex.
* Newton solver, 2 iterations (3 for the place task, whose 12 object-table contacts chatter with 2),
  4 line-search iterations; Euler with implicit joint damping; dt = 5 ms, 4 substeps per control
  step (50 Hz).
* Elliptic friction cones, not MJX's cheaper pyramidal default: MJX builds contact frames
  right-handed from the normal, so a pyramid's edges do not map onto its mirror image's and the
  dynamics would not be mirror-equivariant; an elliptic cone is isotropic. It costs speed: on
  the 2-core development CPU at 64 envs (`bench/sim_throughput.py --num-envs 64 --steps 100`)
  lift / handover / place ran 3.1k / 2.2k / 0.9k env-steps/s (compile 35 / 36 / 41 s), and with
  ``cone = "pyramidal"`` lift 4.7k, place 1.9k. No GPU numbers yet.
* One actuator per gripper (the second finger follows by a joint equality).
* The objects' rotational inertias are raised 10-20x above a solid body's (explicit
  <inertial>): a thin bar spinning about its own axis, or a 4-5 cm cube, is otherwise stiffer
  than 5 ms Euler steps with a 2-iteration solver can take when a finger rubs it.
"""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np

from symrl.envs.mirror import S  # the mirror across y = 0

TASKS = ("bimanual-lift", "bimanual-handover", "bimanual-place")
ARM_JOINTS = ("shoulder_yaw", "shoulder_pitch", "elbow", "wrist_pitch", "wrist_roll", "finger_a")
"""Actuated joints of one arm, in action order; MJCF names are ``left_<j>`` / ``right_<j>``."""
BASE_Y = 0.22
BASE_Z = 0.32
TABLE_X = 0.42
"""x of the workspace centre on the table."""
GRIP = (0.0, 0.0, -0.12)
"""Grip point in the hand frame: between the finger pads, near their tips."""
BAR_GRASP_Y = 0.18
"""The bar's grasp points are at y = +-BAR_GRASP_Y in the bar frame."""
CONTACTS = ("objects", "table")


# --------------------------------------------------------------------------------------------
# MJCF
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Body:
    name: str
    pos: tuple[float, float, float]
    joints: tuple[tuple[str, tuple[float, float, float], tuple[float, float]], ...]
    """(name, hinge axis, range) in the left arm, applied in order."""
    geoms: tuple[str, ...]
    """Geom XML; ``{side}`` becomes "left" / "right"."""
    children: tuple["_Body", ...] = ()


def _left_arm() -> _Body:
    """The left arm. Two hinges share a body at the shoulder (yaw, then pitch) and at the wrist
    (pitch, then roll): MJX groups bodies by tree depth, and fewer levels compile faster."""
    pad = 'type="capsule" fromto="0 0 0 0 0 -0.06" size="0.01" mass="0.03" rgba="0.2 0.2 0.2 1"'
    fingers = (  # both close for positive angles: a's tip swings to -x, b's (axis -y) to +x
        _Body("finger_a", (0.045, 0.0, -0.08), (("finger_a", (0.0, 1.0, 0.0), (-0.5, 0.7)),),
              (f'<geom name="{{side}}_pad_a" {pad}/>',)),
        _Body("finger_b", (-0.045, 0.0, -0.08), (("finger_b", (0.0, -1.0, 0.0), (-0.5, 0.7)),),
              (f'<geom name="{{side}}_pad_b" {pad}/>',)),
    )
    hand = _Body(
        "hand", (0.25, 0.0, 0.0),
        (("wrist_pitch", (0.0, 1.0, 0.0), (-2.2, 0.8)), ("wrist_roll", (0.0, 0.0, 1.0), (-1.6, 1.6))),
        ('<geom type="capsule" fromto="0 0 0 0 0 -0.06" size="0.02" mass="0.2"/>',
         '<geom type="box" pos="0 0 -0.07" size="0.055 0.02 0.01" mass="0.15" rgba="0.5 0.5 0.55 1"/>'),
        fingers,
    )
    forearm = _Body("forearm", (0.28, 0.0, 0.0), (("elbow", (0.0, 1.0, 0.0), (0.0, 2.0)),),
                    ('<geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.025" mass="0.4"/>',), (hand,))
    return _Body(
        "shoulder", (0.0, BASE_Y, BASE_Z),
        (("shoulder_yaw", (0.0, 0.0, 1.0), (-0.8, 0.8)), ("shoulder_pitch", (0.0, 1.0, 0.0), (-1.2, 0.6))),
        ('<geom type="sphere" size="0.04" mass="0.3"/>',
         '<geom type="capsule" fromto="0 0 0 0.28 0 0" size="0.03" mass="0.6"/>'),
        (forearm,),
    )


def _right_range(axis, rng):
    """Range of the right copy of a left hinge with the same axis vector: -S u = u keeps it (F = +1),
    -S u = -u reflects it (F = -1)."""
    u = np.asarray(axis, float)
    if np.allclose(-S @ u, u):
        return rng
    assert np.allclose(-S @ u, -u), f"axis {axis} is neither in nor normal to the mirror plane"
    return (-rng[1], -rng[0])


def _arm_xml(b: _Body, side: str, indent: str = "    ") -> str:
    x, y, z = b.pos
    sy = y if side == "left" else -y
    lines = [f'{indent}<body name="{side}_{b.name}" pos="{x:g} {sy:g} {z:g}" gravcomp="1">']
    for name, axis, rng in b.joints:
        r = rng if side == "left" else _right_range(axis, rng)
        cls = "finger" if name.startswith("finger") else "arm"
        lines.append(f'{indent}  <joint name="{side}_{name}" class="{cls}" axis="{axis[0]:g} {axis[1]:g} {axis[2]:g}" '
                     f'range="{r[0]:g} {r[1]:g}"/>')
    lines += [indent + "  " + g.format(side=side) for g in b.geoms]
    lines += [_arm_xml(c, side, indent + "  ") for c in b.children]
    lines.append(f"{indent}</body>")
    return "\n".join(lines)


_GRIP_FRICTION = 'condim="3" friction="1.5 1.5 0.005 0.0001 0.0001"'
_TABLE_FRICTION = 'condim="3" friction="1 1 0.005 0.0001 0.0001"'
CUP_HALF = 0.045
"""Inner half-width of the cup [m]: a bottomless square of four capsules standing on the table."""
CUP_RIM = 0.02
"""Radius of its wall capsules [m]: the rim is 4 cm high."""


def _objects_xml(task: str) -> tuple[str, list[str], list[str]]:
    """(worldbody XML, contact pairs, names of the geoms the pads touch) of a task's objects. Every
    free body starts at y = 0 (its own mirror image); `reset` places it."""
    if task == "bimanual-lift":
        xml = f"""
    <body name="bar" pos="{TABLE_X} 0 0.02">
      <freejoint name="bar"/>
      <inertial pos="0 0 0" mass="0.3" diaginertia="0.01 0.001 0.01"/>
      <geom name="bar" type="capsule" fromto="0 -0.3 0 0 0.3 0" size="0.02" rgba="0.8 0.6 0.2 1"/>
    </body>"""
        return xml, [f'<pair geom1="bar" geom2="table" {_TABLE_FRICTION}/>'], ["bar"]
    if task == "bimanual-handover":
        xml = f"""
    <body name="object" pos="{TABLE_X} 0 0.025">
      <freejoint name="object"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="4e-4 4e-4 4e-4"/>
      <geom name="object" type="box" size="0.025 0.025 0.025" rgba="0.2 0.5 0.9 1"/>
    </body>"""
        return xml, [f'<pair geom1="object" geom2="table" {_TABLE_FRICTION}/>'], ["object"]
    if task == "bimanual-place":
        c, r = CUP_HALF + CUP_RIM, CUP_RIM
        ends = [(-c, -c, c, -c), (-c, c, c, c), (-c, -c, -c, c), (c, -c, c, c)]
        walls = "\n".join(
            f'      <geom name="cup_wall{i}" type="capsule" fromto="{x0:g} {y0:g} {r:g} {x1:g} {y1:g} {r:g}" '
            f'size="{r:g}" mass="0.08" rgba="0.9 0.3 0.3 1"/>' for i, (x0, y0, x1, y1) in enumerate(ends))
        xml = f"""
    <body name="block" pos="{TABLE_X} 0 0.02">
      <freejoint name="block"/>
      <inertial pos="0 0 0" mass="0.08" diaginertia="3e-4 3e-4 3e-4"/>
      <geom name="block" type="box" size="0.02 0.02 0.02" rgba="0.2 0.5 0.9 1"/>
    </body>
    <body name="cup" pos="{TABLE_X} 0 0">
      <freejoint name="cup"/>
{walls}
    </body>"""
        pairs = [f'<pair geom1="block" geom2="table" {_TABLE_FRICTION}/>']
        pairs += [f'<pair geom1="cup_wall{i}" geom2="table" {_TABLE_FRICTION}/>' for i in range(4)]
        pairs += [f'<pair geom1="cup_wall{i}" geom2="block" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>'
                  for i in range(4)]
        return xml, pairs, ["block"]
    raise ValueError(f"unknown bimanual task {task!r}; valid: {', '.join(TASKS)}")


@functools.lru_cache(maxsize=None)
def model_xml(task: str, contacts: str = "table", solver_iterations: int = 2, ls_iterations: int = 4,
              timestep: float = 0.005, cone: str = "elliptic") -> str:
    """The MJCF of a task: both arms, the table and the task's objects (see the module docstring)."""
    if contacts not in CONTACTS:
        raise ValueError(f"bimanual: contacts must be one of {', '.join(CONTACTS)}, got {contacts!r}")
    objects, pairs, touched = _objects_xml(task)
    pads = [f"{s}_pad_{f}" for s in ("left", "right") for f in ("a", "b")]
    pairs = [f'<pair geom1="{p}" geom2="{g}" {_GRIP_FRICTION}/>' for g in touched for p in pads] + pairs
    if contacts == "table":
        pairs += [f'<pair geom1="{p}" geom2="table" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>'
                  for p in pads]
    acts = [f'<position name="{s}_{j}" joint="{s}_{j}" class="{"finger" if j == "finger_a" else "arm"}"/>'
            for s in ("left", "right") for j in ARM_JOINTS]
    eqs = [f'<joint joint1="{s}_finger_b" joint2="{s}_finger_a" polycoef="0 1 0 0 0"/>' for s in ("left", "right")]
    nl = "\n    "
    return f"""<mujoco model="symrl-{task}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:g}" iterations="{solver_iterations}" ls_iterations="{ls_iterations}" solver="Newton"
          cone="{cone}" integrator="Euler"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>
    <default class="arm">
      <joint type="hinge" damping="5" armature="0.05"/>
      <position kp="60" forcerange="-40 40" inheritrange="1"/>
    </default>
    <default class="finger">
      <joint type="hinge" damping="0.05" armature="0.002"/>
      <position kp="1" forcerange="-0.3 0.3" inheritrange="1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0.3 0 1.5" dir="0 0 -1"/>
    <geom name="table" type="plane" pos="{TABLE_X} 0 0" size="0.5 0.6 0.02" rgba="0.85 0.8 0.7 1"/>
    <geom type="cylinder" fromto="0 {BASE_Y:g} 0 0 {BASE_Y:g} {BASE_Z - 0.04:g}" size="0.04"/>
    <geom type="cylinder" fromto="0 {-BASE_Y:g} 0 0 {-BASE_Y:g} {BASE_Z - 0.04:g}" size="0.04"/>
{_arm_xml(_left_arm(), "left")}
{_arm_xml(_left_arm(), "right")}{objects}
  </worldbody>
  <contact>
    {nl.join(pairs)}
  </contact>
  <equality>
    {nl.join(eqs)}
  </equality>
  <actuator>
    {nl.join(acts)}
  </actuator>
</mujoco>
"""


@functools.lru_cache(maxsize=None)
def make_model(task: str, contacts: str = "table", solver_iterations: int = 2, ls_iterations: int = 4,
               timestep: float = 0.005, cone: str = "elliptic") -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(model_xml(task, contacts, solver_iterations, ls_iterations, timestep, cone))
