"""Bimanual MuJoCo-MJX tasks: two mirrored arms over a table, symrl's stand-in for the paper's
upper-body humanoid HIRO (KAWADA Robotics, two 1-DoF grippers; §3.2, Tables 19-22), which has no
public model. The paper's five-fingered bimanual tasks run on its own robots in
`symrl.envs.bidex` (Bi-DexHands on MuJoCo Menagerie's Shadow Hands).

The robot is a pair of 5-hinge arms with a 1-DoF two-finger gripper each, mounted mirror-image
about the y = 0 plane (shoulders at (0, +-0.22, 0.32); upper arm 0.28 m, forearm 0.25 m, hand
0.12 m to the grip point), in front of a table whose top is the plane z = 0; the workspace
centre is x = 0.42. Three tasks share the arms and differ in their objects (free bodies):

* ``bimanual-lift`` (symmetric, eq. 8): a bar lies across the workspace centre; grasp it at both
  grasp points and lift it level (the Grasp Rod / Lift Underarm analogue, Tables 21 and 26).
* ``bimanual-handover`` (asymmetric, eq. 9): a cube starts near the left hand; the goal is on the
  right, out of the left arm's reach, so the left hand has to pass it to the right.
* ``bimanual-place`` (asymmetric, eq. 9): put a block (near the right hand) into a cup that stands
  nearer the left hand (Table 34's Grasp and Place).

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
its negative); the env refuses a spec that disagrees, and `joint_table_toml` prints the rows.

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

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.mirror import derive_actuator_table
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat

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
S = np.diag([1.0, -1.0, 1.0])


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


def joint_table_toml(task: str) -> str:
    """The spec's ``[[joints]]`` rows, derived from the model's kinematics, in action order."""
    table = derive_actuator_table(make_model(task))
    rows = []
    for s in ("left", "right"):
        for j in ARM_JOINTS:
            r = table[f"{s}_{j}"]
            rows.append(f'[[joints]]\nname = "{r.name}"\nside = "{r.side}"\nflip = {r.flip}\nto = "{r.partner}"\n')
    return "\n".join(rows)


# --------------------------------------------------------------------------------------------
# The environments
# --------------------------------------------------------------------------------------------

def _kernel(d, scale: float = 10.0):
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


@dataclasses.dataclass(frozen=True)
class LiftParams(BimanualParams):
    episode_length: int = 200
    lift_height: float = 0.12
    """Height gain of the bar [m] that counts as lifted."""


class BimanualLift(BimanualEnv):
    """``bimanual-lift``: grasp the bar at both grasp points and lift it level (symmetric, eq. 8).

    The bar (a 0.6 m capsule along y) starts at the workspace centre, x, y within +-object_noise,
    yaw within +-10 object_noise. Extrinsic obs (Table 26's layout): bar pos (3), quat (4),
    linear and angular velocity (3 + 3, world), grasp points left / right (3 + 3) -> 63 in all.

    Reward, each term summed over both hands, hence mirror-invariant:
    ``reach + grasp + 5 lift * hold + 2 success - tilt - 0.01 |a|^2`` with, per hand, k = 1 -
    tanh(10 d) of the grip point's distance d to its grasp point, reach = mean k, grasp = mean
    closure * k, hold = k_left * k_right, lift = bar height gain / lift_height in [0, 1], success
    = gain > 0.8 lift_height, tilt = (bar axis z)^2. Ends if the bar leaves the table (z < -5 cm).
    """

    spec_name = "bimanual-lift"
    params_cls = LiftParams

    def _reset_task(self, rng, data, info):
        k1, k2 = jax.random.split(rng)
        n = self.params.object_noise
        xy = jax.random.uniform(k1, (2,), minval=-n, maxval=n)
        yaw = jax.random.uniform(k2, (), minval=-10 * n, maxval=10 * n)
        return self._place(data, "bar", jnp.array([TABLE_X + xy[0], xy[1], self._rest_z("bar")]), yaw), info

    def _grasp_points(self, pos, quat):
        axis = quat_to_mat(quat)[:, 1]
        return pos + BAR_GRASP_Y * axis, pos - BAR_GRASP_Y * axis

    def _extrinsic(self, data, info):
        pos, quat, v, w = self._free(data, "bar")
        return [pos, quat, v, w, *self._grasp_points(pos, quat)]

    def _reward_terms(self, data0, data, info0, info, action):
        gl, gr = self._grips(data)
        pos, quat, _, _ = self._free(data, "bar")
        pl, pr = self._grasp_points(pos, quat)
        kl, kr = _kernel(jnp.linalg.norm(gl - pl)), _kernel(jnp.linalg.norm(gr - pr))
        cl, cr = self._closure(data)
        gain = pos[2] - self._rest_z("bar")
        h = self.params.lift_height
        axis_z = quat_to_mat(quat)[2, 1]
        m = {
            "reach": 0.5 * (kl + kr),
            "grasp": 0.5 * (cl * kl + cr * kr),
            "lift": 5.0 * jnp.clip(gain / h, 0.0, 1.0) * kl * kr,
            "success": 2.0 * (gain > 0.8 * h).astype(jnp.float32),
            "tilt": -(axis_z ** 2),
            "action": -0.01 * jnp.sum(action ** 2),
        }
        return m, (pos[2] < -0.05).astype(jnp.float32), {}


@dataclasses.dataclass(frozen=True)
class HandoverParams(BimanualParams):
    goal_noise: float = 0.03
    """Half-width of the uniform noise on each goal coordinate [m]."""
    success_radius: float = 0.04


class BimanualHandover(BimanualEnv):
    """``bimanual-handover``: the left hand passes a cube to the right (asymmetric, eq. 9).

    The cube (5 cm) starts near the left hand, y in 0.18 +- object_noise; the goal is a point
    0.12 +- goal_noise above the table at y = -0.26 +- goal_noise, out of the left arm's reach (its
    yaw range stops it near y = -0.13; the right one's near y = +0.13, short of the cube). Extrinsic obs (Table 37's
    layout): cube pos (3), quat (4), linear and angular velocity (3 + 3), goal position (3) -> 60.

    Reward: ``0.5 reach_left + lifted + 0.5 reach_right * [cube y < 0.1] + 3 transfer + 5 success
    - 0.01 |a|^2``, reach = 1 - tanh(10 d(grip, cube)), lifted = height gain / 5 cm in [0, 1],
    transfer = 1 - tanh(5 d(cube, goal)), success = d(cube, goal) < success_radius. The
    hand-specific terms and the one-sided initial state make the task asymmetric by design.
    """

    spec_name = "bimanual-handover"
    params_cls = HandoverParams

    def _reset_task(self, rng, data, info):
        k1, k2, k3 = jax.random.split(rng, 3)
        n, g = self.params.object_noise, self.params.goal_noise
        xy = jax.random.uniform(k1, (2,), minval=-n, maxval=n)
        yaw = jax.random.uniform(k2, (), minval=-10 * n, maxval=10 * n)
        data = self._place(data, "object", jnp.array([TABLE_X + xy[0], 0.18 + xy[1], self._rest_z("object")]), yaw)
        goal = jnp.array([TABLE_X, -0.26, 0.12]) + jax.random.uniform(k3, (3,), minval=-g, maxval=g)
        return data, {**info, "goal": goal}

    def _mirror_info(self, info):
        return {**info, "goal": info["goal"] * jnp.array([1.0, -1.0, 1.0])}

    def _extrinsic(self, data, info):
        return [*self._free(data, "object"), info["goal"]]

    def _reward_terms(self, data0, data, info0, info, action):
        gl, gr = self._grips(data)
        pos = self._free(data, "object")[0]
        d_goal = jnp.linalg.norm(pos - info["goal"])
        m = {
            "reach_left": 0.5 * _kernel(jnp.linalg.norm(gl - pos)),
            "reach_right": 0.5 * _kernel(jnp.linalg.norm(gr - pos)) * (pos[1] < 0.1),
            "lifted": jnp.clip((pos[2] - self._rest_z("object")) / 0.05, 0.0, 1.0),
            "transfer": 3.0 * _kernel(d_goal, 5.0),
            "success": 5.0 * (d_goal < self.params.success_radius).astype(jnp.float32),
            "action": -0.01 * jnp.sum(action ** 2),
        }
        return m, (pos[2] < -0.05).astype(jnp.float32), {}


@dataclasses.dataclass(frozen=True)
class PlaceParams(BimanualParams):
    solver_iterations: int = 3
    """With 2, the 12 table contacts of block and cup chatter after small disturbances (objects
    hop by centimetres); 3 settles them."""


class BimanualPlace(BimanualEnv):
    """``bimanual-place``: put the block into the cup (asymmetric, eq. 9; Table 34).

    The block (4 cm) starts near the right hand, y in -0.16 +- object_noise; the cup (9 cm inside,
    4 cm high) nearer the left hand, y in 0.06 +- object_noise / 2 (both arms reach it). The cup
    is bottomless (four wall capsules standing on the table; the block rests on the table inside
    it): capsule walls reuse the pad-box collision function and need no box-box test, which
    roughly halves this task's CPU compile time.
    Extrinsic obs (Table 34): block pos, quat, linear and angular velocity (13), the same for the
    cup (13) -> 70 in all.

    Reward: ``0.5 reach_right + lifted + 3 over_cup * max(lifted, [d_xy < 6 cm]) + 5 inside
    - 2 cup_tilt - 0.01 |a|^2`` with reach_right = 1 - tanh(10 d(right grip, block)), lifted =
    block height gain / 5 cm in [0, 1], over_cup = 1 - tanh(5 d_xy(block, cup)), inside = block
    centre within 3 cm of the cup's axis and below its rim (+1 cm), cup_tilt = 1 - (cup up axis)_z. Ends
    when the cup tips over (up axis z < 0.5) or the block leaves the table.
    """

    spec_name = "bimanual-place"
    params_cls = PlaceParams

    def _reset_task(self, rng, data, info):
        k1, k2, k3, k4 = jax.random.split(rng, 4)
        n = self.params.object_noise
        ub = jax.random.uniform(k1, (2,), minval=-n, maxval=n)
        uc = jax.random.uniform(k2, (2,), minval=-n, maxval=n) * jnp.array([1.0, 0.5])
        data = self._place(data, "block", jnp.array([TABLE_X + ub[0], -0.16 + ub[1], self._rest_z("block")]),
                           jax.random.uniform(k3, (), minval=-10 * n, maxval=10 * n))
        data = self._place(data, "cup", jnp.array([TABLE_X + uc[0], 0.06 + uc[1], self._rest_z("cup")]),
                           jax.random.uniform(k4, (), minval=-10 * n, maxval=10 * n))
        return data, info

    def _extrinsic(self, data, info):
        return [*self._free(data, "block"), *self._free(data, "cup")]

    def _reward_terms(self, data0, data, info0, info, action):
        _, gr = self._grips(data)
        bpos = self._free(data, "block")[0]
        cpos, cquat, _, _ = self._free(data, "cup")
        up = quat_to_mat(cquat)[2, 2]
        dxy = jnp.linalg.norm(bpos[:2] - cpos[:2])
        lifted = jnp.clip((bpos[2] - self._rest_z("block")) / 0.05, 0.0, 1.0)
        rel_z = bpos[2] - cpos[2]
        inside = (dxy < 0.03) & (rel_z > 0.0) & (rel_z < 2 * CUP_RIM + 0.01)
        m = {
            "reach_right": 0.5 * _kernel(jnp.linalg.norm(gr - bpos)),
            "lifted": lifted,
            "over_cup": 3.0 * _kernel(dxy, 5.0) * jnp.maximum(lifted, (dxy < 0.06).astype(jnp.float32)),
            "inside": 5.0 * inside.astype(jnp.float32),
            "cup_tilt": -2.0 * (1.0 - up),
            "action": -0.01 * jnp.sum(action ** 2),
        }
        done = ((bpos[2] < -0.05) | (up < 0.5)).astype(jnp.float32)
        return m, done, {}


ENVS = {"bimanual-lift": BimanualLift, "bimanual-handover": BimanualHandover, "bimanual-place": BimanualPlace}


def make(task: str, **overrides) -> BimanualEnv:
    """Build a bimanual env by task name (the registry's ``load`` does the same)."""
    if task not in ENVS:
        raise KeyError(f"unknown bimanual task {task!r}; valid: {', '.join(ENVS)}")
    return ENVS[task](**overrides)
