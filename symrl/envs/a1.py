"""Unitree A1 tasks on MuJoCo Menagerie's ``unitree_a1`` (the paper's quadruped, §7.6, Tables 7
and 29-32).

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

Observation (Table 30, then Table 31 for locomotion, then the side one-hot):
``v`` base linear velocity in the base frame (3) | ``omega`` base angular velocity, base frame
(3) | ``g`` gravity direction in the base frame (3) | ``q`` joint positions relative to q_def
(12; q_def is mirror symmetric, so q - q_def mirrors as q does) | ``qdot`` joint velocities (12)
| ``a_prev`` the policy's previous action (12) | locomotion only: ``v_target`` (vx, vy) and
``omega_target`` (yaw rate).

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

Domain randomisation (Table 7; ``randomize = true``), every draw mirror symmetric: joint stiffness
kp ~ U[24, 36] and damping kd ~ U[0.6, 0.9] (the PD gains: actuator gain and bias), one draw per
mirror pair of actuators; friction ~ U[0.4, 2.0] (absolute, the tangential coefficient of every
floor pair), one draw; added link masses, one draw per mirror pair of bodies: base U[-1, 1] kg,
hip U[0, 0.2], thigh U[-0.1, 0.1], calf U[-0.03, 0.03] plus foot U[-0.01, 0.01] (the foot is a
geom of the calf body, so its mass goes to the calf), inertia scaled with the mass; link COM
offset U[-0.02, 0.02]^3 m for every link, partner links' offsets mirror images (y flipped), the
trunk's y offset 0; a push force U[0, 30] N in a uniformly random horizontal direction on the
trunk for ``push_steps`` control steps every U[5, 10] s (a law symmetric in y); a system delay
U[10, 40] ms between the action and its PD target taking effect, resolved per physics step (5 ms):
the env keeps the two previous actions in ``info`` (40 ms = 2 control steps) and hands the physics
loop a per-physics-step target schedule (`A1Env.step`; MJX has no actuator delay of its own). The
Menagerie leg links (hips, thighs, calves) mirror exactly in mass, COM and inertia, so with the
symmetric trunk and these draws every randomised model is mirror symmetric. Body restitution
[0, 0.4] is left out: MuJoCo (and so MJX) has no restitution coefficient (contact bounce comes
from solref's damping ratio, which is not a restitution).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from symrl.envs import assets
from symrl.envs.legged import (COMMAND_MIRROR, HandstandWeights, VelocityCommand, handstand_terms, sample_command,
                               tracking_terms)
from symrl.envs.mirror import S, partner_classes
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat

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
        FileNotFoundError: naming ``MENAGERIE_ROOT``, when the package can neither read the model
            there nor download it (it raises its own ``MenagerieError``).
    """
    from mujoco_menagerie import MenagerieError

    try:
        return assets.menagerie_spec("unitree_a1", "scene")
    except MenagerieError as e:
        raise FileNotFoundError(f"unitree_a1/scene.xml: not found ({e}); set MENAGERIE_ROOT to a MuJoCo "
                                "Menagerie folder (or let mujoco-menagerie download it)") from e


def _name_feet(spec: mujoco.MjSpec) -> None:
    """Name each calf's foot sphere ``<leg>_foot`` (a1.xml leaves them unnamed)."""
    for leg in LEGS:
        calf = spec.body(f"{leg}_calf")
        spheres = [g for g in calf.geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
        if len(spheres) != 1:
            raise ValueError(f"unitree_a1/a1.xml: body {leg}_calf has {len(spheres)} sphere geoms (need one foot)")
        spheres[0].name = f"{leg}_foot"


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


@functools.lru_cache(maxsize=8)
def make_model(contacts: str = "feet", solver_iterations: int = 2, ls_iterations: int = 4,
               timestep: float = 0.005, kp: float = 30.0, kd: float = 0.75, condim: int = 3,
               symmetric_trunk: bool = True, userdata: int = 0) -> mujoco.MjModel:
    """Menagerie's A1 scene without meshes, with floor pairs only, the paper's PD gains (`kp`,
    `kd`) on every position actuator, a pyramidal cone and `condim` at the floor pairs.

    `userdata`: size of ``mjData.userdata`` (the env's per-step buffer of delayed PD targets
    when randomising, see `A1Env.step`).
    """
    spec = load_spec()
    _name_feet(spec)
    if symmetric_trunk:
        _symmetrise_trunk(spec)
    assets.keep_sensors(spec, [])
    if contacts == "feet":
        geoms = list(FEET)
    elif contacts == "body":
        _drop_duplicate_geoms(spec)
        geoms = []
        for i, g in enumerate(spec.geoms):
            if g.name != "floor":
                g.name = g.name or f"{g.parent.name}_geom{i}"
                geoms.append(g.name)
    else:
        raise ValueError(f"a1: contacts must be 'feet' or 'body', got {contacts!r}")
    assets.floor_pairs_only(spec, "floor", geoms)
    by_name = {g.name: g for g in spec.geoms}
    floor = by_name["floor"]
    for pair in spec.pairs:
        g = by_name[pair.geomname2]
        # MuJoCo's mixing for unequal priorities: the higher priority geom's parameters (the feet)
        src = g if g.priority > floor.priority else floor
        fr = np.asarray(src.friction, np.float64)
        pair.friction = np.array([fr[0], fr[0], fr[1], fr[2], fr[2]])
        pair.solref, pair.solimp = np.asarray(src.solref), np.asarray(src.solimp)
        pair.condim = condim
    for a in spec.actuators:
        a.gainprm[0] = kp
        a.biasprm[1] = -kp
        a.biasprm[2] = -kd
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.nuserdata = userdata
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep, implicit_damping=False)
    return spec.compile()


@dataclasses.dataclass(frozen=True)
class A1Params(MjxParams):
    """A1 parameters (spec ``[env]`` and keyword overrides). Table 7's randomisation ranges
    replace the base's relative ones (``friction_range``, ``mass_range``, ``damping_range`` and
    ``push_speed`` are not used here)."""

    n_frames: int = 4
    """Physics steps per control step: 4 x 5 ms = 50 Hz, the paper's PD rate."""
    contacts: str = "feet"
    solver_iterations: int = 2
    condim: int = 3
    """Contact dimensionality of the floor pairs (Menagerie's feet: 6)."""
    symmetric_trunk: bool = True
    """Reduce the trunk's inertial to its mirror symmetric part (see the module docstring)."""
    action_scale: float = 0.25
    """α of eq. (18): PD target = q_def + α·a [rad] (legged_gym's A1 uses 0.25)."""
    kp: float = 30.0
    """Nominal PD stiffness [N·m/rad] (centre of Table 7's [24, 36])."""
    kd: float = 0.75
    """Nominal PD damping [N·m·s/rad] (centre of Table 7's [0.6, 0.9])."""
    min_height: float = 0.10
    """The episode ends when the trunk's origin drops below this [m] (trunk half height 0.057),
    or a corner of the trunk's collision box below the floor (`A1Env._fallen`)."""
    min_hip_height: float = 0.04
    """... or a hip or thigh origin (the hip joints) below this [m]: the hip cylinder's radius."""
    min_knee_height: float = 0.02
    """... or a calf origin (the knee) below this [m]: the thigh capsule's radius (0.015) + 5 mm."""
    action_rate_cost: float = 0.01
    """Weight of |a - a_prev|^2."""
    # --- domain randomisation (Table 7), with randomize = true ---
    kp_min: float = 24.0
    """PD stiffness ~ U[kp_min, kp_max] [N·m/rad], one draw per mirror pair of actuators."""
    kp_max: float = 36.0
    kd_min: float = 0.6
    """PD damping ~ U[kd_min, kd_max] [N·m·s/rad], one draw per mirror pair of actuators."""
    kd_max: float = 0.9
    friction_min: float = 0.4
    """Floor friction coefficient ~ U[friction_min, friction_max], one draw for every pair."""
    friction_max: float = 2.0
    base_mass_range: float = 1.0
    """Added trunk mass ~ U[-r, r] [kg]."""
    hip_mass_max: float = 0.2
    """Added hip mass ~ U[0, r] [kg], one draw per mirror pair (as every link below)."""
    thigh_mass_range: float = 0.1
    """Added thigh mass ~ U[-r, r] [kg]."""
    calf_mass_range: float = 0.03
    """Added calf mass ~ U[-r, r] [kg]."""
    foot_mass_range: float = 0.01
    """Added foot mass ~ U[-r, r] [kg], on the calf body (the foot is one of its geoms)."""
    com_offset: float = 0.02
    """Link COM offset ~ U[-r, r]^3 [m], mirrored between partner links (trunk: y = 0)."""
    push_force: float = 30.0
    """Push force magnitude ~ U[0, f] [N], horizontal, direction uniform, on the trunk."""
    push_steps: int = 5
    """Control steps a push lasts (0.1 s; Table 7 gives no duration)."""
    push_interval_min: int = 250
    """Control steps between pushes ~ U{min, ..., max}: [5 s, 10 s] at 50 Hz."""
    push_interval_max: int = 500
    delay_min: float = 0.010
    """System delay ~ U[delay_min, delay_max] [s] between an action and its PD target taking
    effect, per episode; at most 2 control steps (`A1Env` keeps two previous actions)."""
    delay_max: float = 0.040


class A1Env(MjxSymEnv):
    """Shared model, PD control, randomisation and intrinsic observation of the A1 tasks."""

    params_cls = A1Params

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        if params.randomize and params.delay_max > 2 * params.n_frames * params.timestep + 1e-9:
            raise ValueError(f"a1: delay_max = {params.delay_max} s exceeds 2 control steps "
                             f"({2 * params.n_frames * params.timestep} s), the previous actions kept")
        return make_model(params.contacts, params.solver_iterations, params.ls_iterations, params.timestep,
                          params.kp, params.kd, params.condim, params.symmetric_trunk,
                          params.n_frames * len(ACTUATORS) if params.randomize else 0)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        key = mj.key(HOME).id
        # q_def in actuator order, then in the spec's action order
        act_q = mj.jnt_qposadr[mj.actuator_trnid[:, 0]]
        self._ctrl_def = jnp.asarray(mj.key_qpos[key, act_q], jnp.float32)
        self.q_def = np.asarray(mj.key_qpos[key, self.actuator_qpos_adr], np.float32)
        """[12] the default stance (spec action order) [rad]."""
        self._q_def = jnp.asarray(self.q_def)
        self._trunk = mj.body("trunk").id
        self._hips = np.array([mj.body(f"{leg}_{link}").id for leg in LEGS for link in ("hip", "thigh")], np.int32)
        self._trunk_corners = jnp.asarray(self._box_corners(self._trunk), jnp.float32)
        self._calves = np.array([mj.body(f"{leg}_calf").id for leg in LEGS], np.int32)
        foot = mj.geom(FEET[0]).id
        self._foot_offset = jnp.asarray(mj.geom_pos[foot], jnp.float32)  # in the calf frame
        self._foot_radius = float(mj.geom_size[foot, 0])
        self._act_class = partner_classes(self.mirror_tables.ctrl_perm)
        self._mass_ranges = self._link_mass_ranges()
        self._com_maps = jnp.asarray(self._com_offset_maps(), jnp.float32)
        # subtree mass = descendants' masses (the randomised model's body_subtreemass)
        sub = np.eye(mj.nbody)
        for b in range(mj.nbody - 1, 0, -1):
            sub[mj.body_parentid[b]] += sub[b]
        self._subtree = jnp.asarray(sub, jnp.float32)

    @staticmethod
    def _init_qpos(mj: mujoco.MjModel) -> np.ndarray:
        """The ``home`` keyframe, lowered until the lowest foot sphere rests on the floor."""
        d = mujoco.MjData(mj)
        d.qpos[:] = mj.key_qpos[mj.key(HOME).id]
        mujoco.mj_forward(mj, d)
        lowest = min(d.geom_xpos[mj.geom(f).id, 2] - mj.geom_size[mj.geom(f).id, 0] for f in FEET)
        q = d.qpos.copy()
        q[2] -= lowest - d.geom_xpos[mj.geom("floor").id, 2]
        return q

    # --- control ----------------------------------------------------------------------------------

    def _ctrl(self, a):
        """Action (spec joint order, in [-1, 1]) -> PD targets q_def + α·a (actuator order)."""
        lo, hi = self.mj_model.actuator_ctrlrange.T
        ctrl = self._ctrl_def.at[self._aid].add(self.params.action_scale * a)
        return jnp.clip(ctrl, lo, hi)

    def _delay_index(self, delay):
        """[n_frames] int: how many control steps old the target in effect at each physics step
        is, for a delay [s]: physics step k starts k·dt after the action, so the newest action
        that has arrived is m_k = max(0, ceil((delay - k·dt) / T)) steps old (T the control step)."""
        p = self.params
        k = jnp.arange(p.n_frames)
        return jnp.clip(jnp.ceil((delay - k * p.timestep) / (p.n_frames * p.timestep) - 1e-6), 0, 2).astype(jnp.int32)

    def step(self, state, action):
        """`MjxSymEnv.step`; when randomising, with the system delay: the PD target in effect at
        each physics step is that of the action 0, 1 or 2 control steps old (`_delay_index`),
        written into ``userdata`` for `pipeline_step`. ``userdata`` is scratch: it is rewritten
        before every step, so the mirror (which leaves it alone) needs no rule for it."""
        if not self.params.randomize:
            return super().step(state, action)
        info = state.info
        a = jnp.clip(action, -1.0, 1.0)
        targets = jnp.stack([self._ctrl(a), self._ctrl(info["prev_action"]), self._ctrl(info["prev_action2"])])
        sched = targets[self._delay_index(info["dr"]["delay"])]
        data = state.pipeline_state.replace(userdata=sched.reshape(-1))
        nxt = super().step(state.replace(pipeline_state=data), action)
        return nxt.replace(info={**nxt.info, "prev_action2": info["prev_action"]})

    def pipeline_step(self, data, ctrl, model=None):
        if not self.params.randomize:
            return super().pipeline_step(data, ctrl, model)
        model = self.sys if model is None else model
        sched = data.userdata.reshape(self.params.n_frames, self.mj_model.nu)
        return jax.lax.scan(lambda d, c: (mjx.step(model, d.replace(ctrl=c)), None), data, sched)[0]

    # --- observation ------------------------------------------------------------------------------

    def _base(self, data):
        rot = quat_to_mat(data.qpos[3:7])
        return rot, rot.T @ data.qvel[0:3], data.qvel[3:6], -rot[2, :]

    def _intrinsic(self, data, info):
        _, v, w, g = self._base(data)
        q = data.qpos[self.actuator_qpos_adr] - self._q_def
        return [v, w, g, q, data.qvel[self.actuator_dof_adr], info["prev_action"]]

    def _feet(self, data):
        """[4, 3] world positions of the foot centres (Table 29's leg order), from the calf poses."""
        return data.xpos[self._calves] + data.xmat[self._calves] @ self._foot_offset

    def _box_corners(self, body: int) -> np.ndarray:
        """[8, 3] corners (body frame) of the box around every geom of `body` (each geom's own
        bounding box, ``geom_aabb``, carried into the body frame)."""
        mj = self.mj_model
        pts = []
        for g in np.nonzero(mj.geom_bodyid == body)[0]:
            c, h = mj.geom_aabb[g, :3], mj.geom_aabb[g, 3:]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, mj.geom_quat[g])
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            pts.append(mj.geom_pos[g] + (c + signs * h) @ rot.reshape(3, 3).T)
        pts = np.concatenate(pts)
        lo, hi = pts.min(0), pts.max(0)
        signs = np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T
        return lo + signs * (hi - lo)

    def _fallen(self, data):
        """The trunk's origin below ``min_height`` or a corner of its box (`_box_corners`) below
        the floor, a hip joint below ``min_hip_height``, or a knee below ``min_knee_height``:
        states that would need a pruned contact (trunk, hip, thigh) end the episode."""
        p = self.params
        trunk = data.xpos[self._trunk] + self._trunk_corners @ data.xmat[self._trunk].T
        return ((data.xpos[self._trunk, 2] < p.min_height) | (jnp.min(trunk[:, 2]) < 0.0)
                | (jnp.min(data.xpos[self._hips, 2]) < p.min_hip_height)
                | (jnp.min(data.xpos[self._calves, 2]) < p.min_knee_height))

    # --- domain randomisation ---------------------------------------------------------------------

    def _link_mass_ranges(self) -> np.ndarray:
        """[nbody, 2, 2]: per body (lo, hi) of the link draw and of the foot draw [kg]."""
        p, mj = self.params, self.mj_model
        out = np.zeros((mj.nbody, 2, 2))
        for b in range(1, mj.nbody):
            name = mj.body(b).name
            link = "base" if name == "trunk" else name.split("_", 1)[1]
            out[b, 0] = {"base": (-p.base_mass_range, p.base_mass_range), "hip": (0.0, p.hip_mass_max),
                         "thigh": (-p.thigh_mass_range, p.thigh_mass_range),
                         "calf": (-p.calf_mass_range, p.calf_mass_range)}[link]
            if link == "calf":
                out[b, 1] = (-p.foot_mass_range, p.foot_mass_range)
        return out

    def _com_offset_maps(self) -> np.ndarray:
        """[nbody, 3, 3]: body b's COM offset (its frame) = maps[b] @ d[class(b)], d one draw per
        mirror class: identity for the class's first body, R_b^T S R_first for its partner (the
        mirrored offset, in the partner's frame), (I + R^T S R) / 2 for a body that is its own
        image (the trunk: no y offset); zero for the world."""
        mj = self.mj_model
        d = mujoco.MjData(mj)
        mujoco.mj_kinematics(mj, d)
        rot = d.xmat.reshape(-1, 3, 3)
        perm = self.mirror_tables.body_perm
        out = np.zeros((mj.nbody, 3, 3))
        for b in range(1, mj.nbody):
            first = min(b, int(perm[b]))
            if perm[b] == b:
                out[b] = (np.eye(3) + rot[b].T @ S @ rot[b]) / 2
            elif b == first:
                out[b] = np.eye(3)
            else:
                out[b] = rot[b].T @ S @ rot[first]
        return out

    def _sample_randomization(self, rng) -> dict:
        p, mj = self.params, self.mj_model
        k = jax.random.split(rng, 8)
        u = jax.random.uniform
        ranges = jnp.asarray(self._mass_ranges, jnp.float32)
        link_u, foot_u = u(k[2], (mj.nbody,))[self._body_class], u(k[3], (mj.nbody,))[self._body_class]
        mass = (ranges[:, 0, 0] + (ranges[:, 0, 1] - ranges[:, 0, 0]) * link_u
                + ranges[:, 1, 0] + (ranges[:, 1, 1] - ranges[:, 1, 0]) * foot_u)
        com = u(k[4], (mj.nbody, 3), minval=-p.com_offset, maxval=p.com_offset)[self._body_class]
        return {"dr": {
            "kp": u(k[0], (mj.nu,), minval=p.kp_min, maxval=p.kp_max)[self._act_class],
            "kd": u(k[1], (mj.nu,), minval=p.kd_min, maxval=p.kd_max)[self._act_class],
            "mass": mass,
            "com": jnp.einsum("bij,bj->bi", self._com_maps, com),
            "friction": u(k[5], (), minval=p.friction_min, maxval=p.friction_max),
            "delay": u(k[6], (), minval=p.delay_min, maxval=p.delay_max),
        }, "push_countdown": jax.random.randint(k[7], (), p.push_interval_min, p.push_interval_max + 1),
            "push_left": jnp.int32(0), "push_force": jnp.zeros(3), "prev_action2": jnp.zeros(self.action_size)}

    def _model(self, info):
        """The env's randomised MJX model: PD gains, link masses (inertia scaled alike, subtree
        masses recomputed), COM offsets and floor friction from ``info["dr"]``."""
        if not self.params.randomize:
            return self.sys
        dr, m = info["dr"], self.sys
        mass = m.body_mass + dr["mass"]
        scale = jnp.where(m.body_mass > 0, mass / jnp.where(m.body_mass > 0, m.body_mass, 1.0), 1.0)
        return m.replace(
            actuator_gainprm=m.actuator_gainprm.at[:, 0].set(dr["kp"]),
            actuator_biasprm=m.actuator_biasprm.at[:, 1].set(-dr["kp"]).at[:, 2].set(-dr["kd"]),
            body_mass=mass, body_inertia=m.body_inertia * scale[:, None], body_subtreemass=self._subtree @ mass,
            body_ipos=m.body_ipos + dr["com"], pair_friction=m.pair_friction.at[:, 0:2].set(dr["friction"]))

    def _push(self, data, info):
        """Every U{push_interval_min..max} control steps, a horizontal force of U[0, push_force] N
        in a uniform direction on the trunk, for ``push_steps`` steps (``xfrc_applied``, which
        the mirror reflects)."""
        p = self.params
        rng, k_f, k_a, k_t = jax.random.split(info["rng"], 4)
        countdown = info["push_countdown"] - 1
        fire = countdown <= 0
        mag = jax.random.uniform(k_f, (), minval=0.0, maxval=p.push_force)
        ang = jax.random.uniform(k_a, (), minval=0.0, maxval=2 * jnp.pi)
        force = jnp.where(fire, jnp.array([mag * jnp.cos(ang), mag * jnp.sin(ang), 0.0]), info["push_force"])
        left = jnp.where(fire, p.push_steps, jnp.maximum(info["push_left"] - 1, 0))
        applied = jnp.where(left > 0, force, 0.0)
        data = data.replace(xfrc_applied=data.xfrc_applied.at[self._trunk, 0:3].set(applied))
        nxt = jax.random.randint(k_t, (), p.push_interval_min, p.push_interval_max + 1)
        return data, {**info, "rng": rng, "push_countdown": jnp.where(fire, nxt, countdown), "push_left": left,
                      "push_force": force}

    def _mirror_info(self, info):
        if not self.params.randomize:
            return info
        ops = self.ops
        return {**info, "push_force": info["push_force"] * jnp.array([1.0, -1.0, 1.0]),
                "prev_action2": info["prev_action2"][..., ops.act_perm] * ops.act_sign}


@dataclasses.dataclass(frozen=True)
class LocomotionParams(A1Params, VelocityCommand):
    """Locomotion parameters: command ranges and reward weights (`symrl.envs.legged.VelocityCommand`)."""

    episode_length: int = 1000


class A1Locomotion(A1Env):
    """``a1-locomotion``: track a commanded (vx, vy, yaw rate), sampled per episode.

    Reward: lin_vel_weight · exp(-|cmd_xy - v_xy|² / σ) + ang_vel_weight · exp(-(cmd_yaw - w_z)² / σ)
    - lin_vel_z_cost · v_z² - ang_vel_xy_cost · |w_xy|² - orientation_cost · |g_xy|²
    - action_rate_cost · |a - a_prev|² (base-frame velocities). Each term is invariant when
    state and command are mirrored: (v_y, cmd_y) and (w_z, cmd_yaw) flip together.
    Ends when the trunk or a leg link is too low (`A1Env._fallen`) or the trunk is upside down.
    """

    spec_name = "a1-locomotion"
    params_cls = LocomotionParams

    def _reset_task(self, rng, data, info):
        return data, {**info, "command": sample_command(self.params, rng)}

    def _mirror_info(self, info):
        return {**super()._mirror_info(info), "command": info["command"] * jnp.array(COMMAND_MIRROR)}

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info) + [info["command"][0:2], info["command"][2:3]]

    def _reward_terms(self, data0, data, info0, info, action):
        rot, v, w, g = self._base(data)
        terms = tracking_terms(self.params, v, w, g, info["command"], action, info0["prev_action"])
        done = self._fallen(data) | (rot[2, 2] < 0.0)
        metrics = {"vx": v[0], "vy": v[1], "yaw_rate": w[2], "trunk_height": data.xpos[self._trunk, 2]}
        return terms, done.astype(jnp.float32), metrics


@dataclasses.dataclass(frozen=True)
class HandstandParams(A1Params, HandstandWeights):
    """Handstand parameters: reward weights (`symrl.envs.legged.HandstandWeights`)."""

    episode_length: int = 500


class A1Handstand(A1Env):
    """``a1-handstand``: balance on the forelegs, trunk pitched head-down, hind feet off the
    ground, with little sway. No extrinsic state (§7.6.3).

    Reward: pitch_weight · (1 - x_b,z) / 2 (x_b the trunk's forward axis; 1 when it points
    straight down) + feet_weight · mean hind-foot clearance score + alive_bonus
    - sway_cost · (|w|² + |v_xy|²) - action_rate_cost · |a - a_prev|². The two hind feet swap
    under the mirror and enter through their mean; every other term is invariant.
    Ends when the trunk or a leg link is too low (`A1Env._fallen`).
    """

    spec_name = "a1-handstand"
    params_cls = HandstandParams

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info)

    def _reward_terms(self, data0, data, info0, info, action):
        rot, v, w, _ = self._base(data)
        hind = self._feet(data)[2:, 2] - self._foot_radius
        terms = handstand_terms(self.params, rot, v, w, hind, action, info0["prev_action"])
        done = self._fallen(data)
        metrics = {"hind_clearance": jnp.mean(hind), "trunk_height": data.xpos[self._trunk, 2]}
        return terms, done.astype(jnp.float32), metrics
