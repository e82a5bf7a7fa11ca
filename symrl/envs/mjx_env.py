"""The MJX env base: `MjxSymEnv`, a symmetric task on a MuJoCo model stepped with raw MJX.

As MuJoCo Playground's ``mjx_env.py`` is to its robots, this is to the robot folders
``symrl/envs/<robot>/``: a robot's base env builds its model (`MjxSymEnv.build_model`, from its
model module), its base env and tasks say what it observes (`_obs_parts`) and how it is rewarded
(`_reward_terms`: named, weighted terms, which the base adds up and reports as
``metrics["reward/<term>"]``); the base does the rest: parameters from the spec's ``[env]``
(`MjxParams`), the model upload, the initial pose on the floor, reset noise, action -> ctrl, the
divergence guard, symmetric domain randomisation and pushes, and the state mirror
(`symrl.envs.mirror.DataMirror`, derived from the model's kinematics). Each new robot family gets
its own folder beside the others: ``model.py`` (constants and model loading), ``base.py`` (the env
its tasks share), one module per task, ``randomize.py`` where it randomises its own way.

A spec with several generators (docs/spec.md, "Several generators") binds each to a reflection of
the robot's frame by name (`MjxSpecEnv.mirror_axes`: e.g. ``{"left-right": 1, "front-hind": 0}``);
each generator's joint rows are checked against that reflection's derived table, and
`MjxSymEnv.mirror_state` takes the generator's index.

Actions follow the spec's joint table order; each row names an actuator. `actuator_qpos_adr` and
`actuator_dof_adr` hold where each action's joint lives in ``qpos`` / ``qvel`` (joint-driven
actuators); `actuator_length_jacobian` is the general (fixed-tendon) version.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import ClassVar

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import PipelineEnv, State
from mujoco import mjx

from symrl.envs.base import REWARD_PREFIX, SymEnv, params_from_dict, sum_reward_terms
from symrl.envs.mirror import DataMirror, JointTableError, joint_table_disagreements, partner_classes, reflection


FLOOR_STEP = 10.0
"""[m] A floor (a plane of the world body, infinite or at least this wide each way) moves under a
rendered robot in steps of this, a whole number of periods of every shipped floor's texture (1 m,
0.2 m)."""


def quat_to_mat(q):
    """Unit quaternion (w, x, y, z) [4] -> rotation matrix [3, 3]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def transmission_terms(model: mujoco.MjModel, actuator: int) -> dict[int, float]:
    """{joint id: coefficient} of an actuator's length ``sum_j c_j q_j``: one joint with c = 1 for
    a joint transmission, the joint terms of a fixed tendon.

    Raises:
        ValueError: naming the actuator, for any other transmission (site, body, spatial tendon).
    """
    typ, obj = int(model.actuator_trntype[actuator]), int(model.actuator_trnid[actuator, 0])
    if typ == mujoco.mjtTrn.mjTRN_JOINT:
        return {obj: 1.0}
    adr, n = (model.tendon_adr[obj], model.tendon_num[obj]) if typ == mujoco.mjtTrn.mjTRN_TENDON else (0, -1)
    if n < 0 or any(model.wrap_type[adr + i] != mujoco.mjtWrap.mjWRAP_JOINT for i in range(n)):
        raise ValueError(f"actuator {model.actuator(actuator).name!r}: only joint and fixed-tendon "
                         f"transmissions are supported")
    return {int(model.wrap_objid[adr + i]): float(model.wrap_prm[adr + i]) for i in range(n)}


def full_model(spec: mujoco.MjSpec, control_dt: float) -> mujoco.MjModel:
    """Compile a robot's unpruned model (`MjxSymEnv.deploy_model`): the model file's contacts and
    solver settings as they are, the timestep lowered, if needed, to the largest divisor of the
    control step not above the file's (MuJoCo's 2 ms default where the file sets none)."""
    dt = spec.option.timestep
    spec.option.timestep = control_dt / int(np.ceil(control_dt / dt - 1e-9))
    return spec.compile()


@dataclasses.dataclass(frozen=True)
class MjxParams:
    """Parameters shared by the MJX tasks; each task's spec ``[env]`` overrides the defaults and
    keyword arguments of the env override those (``HumanoidRun(randomize=True)``)."""

    episode_length: int = 1000
    """Steps before the trainer truncates an episode."""
    n_frames: int = 3
    """Physics steps per control step (action repeat inside the env)."""
    timestep: float = 0.005
    """Physics time step [s]."""
    contacts: str = "feet"
    """Which floor contacts exist: "feet" (feet/toes only, the fast default) or "body" (every body geom)."""
    solver_iterations: int = 1
    """Newton iterations of the constraint solver."""
    ls_iterations: int = 4
    """Line-search iterations of the constraint solver."""
    reset_noise: float = 0.01
    """Half-width of the uniform noise on initial hinge angles [rad] and all velocities."""
    randomize: bool = False
    """Domain randomisation (friction, masses, damping, pushes); every draw is mirror symmetric."""
    friction_range: float = 0.3
    """Contact friction scale ~ U[1 - r, 1 + r], one draw per episode for every contact pair."""
    mass_range: float = 0.1
    """Body mass and inertia scale ~ U[1 - r, 1 + r], one draw per mirror pair of bodies."""
    damping_range: float = 0.2
    """Joint damping scale ~ U[1 - r, 1 + r], one draw per mirror pair of joints."""
    push_speed: float = 0.5
    """Random push: the root's horizontal velocity is kicked by U([-v, v]^2) [m/s] (symmetric in y)."""
    push_interval_min: int = 200
    """Steps between pushes ~ U{min, ..., max}."""
    push_interval_max: int = 400
    max_speed: float = 1000.0
    """The episode ends, with reward 0 on that step, when any entry of qvel exceeds this [rad/s, m/s]
    (or the observation is not finite): the solver has diverged. Random actions reach ~55 rad/s on
    the humanoid; a diverging quadruped reached returns of -1.6e14 (velocity-squared costs) and a
    critic loss of 6e17. Mirror invariant (max |qvel|)."""


_FLAX_REGISTERED: set = set()


def register_flax_serialization(tree) -> None:
    """Let ``flax.serialization`` (the trainer's checkpoints) handle the MJX dataclasses in ``tree``.

    ``mjx.Data`` and its implementation parts are mujoco's own dataclasses, unknown to flax; each
    one found in ``tree`` is registered as a dict of its fields (public flax API, idempotent).
    """
    from flax import serialization

    def visit(x):
        cls = type(x)
        if not dataclasses.is_dataclass(x) or isinstance(x, type):
            return
        if cls not in _FLAX_REGISTERED:
            _FLAX_REGISTERED.add(cls)
            names = [f.name for f in dataclasses.fields(cls)]
            serialization.register_serialization_state(
                cls,
                lambda v, names=names: {k: serialization.to_state_dict(getattr(v, k)) for k in names},
                lambda v, sd, names=names: v.replace(**{k: serialization.from_state_dict(getattr(v, k), sd[k])
                                                       for k in names}),
                override=True)
        for f in dataclasses.fields(cls):
            visit(getattr(x, f.name))

    visit(tree)


class MjxSpecEnv(SymEnv):
    """What every MJX task shares, here and in `symrl.interop.playground`: a MuJoCo model bound to
    the task's spec (`_bind_model`) and brax's size properties read from the spec."""

    mirror_axes: ClassVar[dict[str, int]] = {}
    """The reflection of each of the spec's generators, by name: the axis of the robot's frame it
    flips (`symrl.envs.mirror.reflection`: 1 left-right, 0 front-hind). A spec's generator 0 not
    named here is the left-right mirror (axis 1); a further generator must be named."""

    def mirror_axis(self, generator: int) -> int:
        """The reflected axis of the spec's generator `generator` (an index, `mirror_axes`).

        Raises:
            ValueError: a further generator the env has no reflection for.
        """
        name = self.spec.generators[generator].name
        if name in self.mirror_axes:
            return self.mirror_axes[name]
        if generator == 0:
            return 1
        raise ValueError(f"{self.spec_name}: the env has no reflection for the spec's generator {name!r} "
                         f"(it knows {', '.join(self.mirror_axes) or 'the left-right mirror only'})")

    def _bind_model(self, mj: mujoco.MjModel) -> None:
        """Check the spec's joint table (and each further generator's joint rows) against ``mj``'s
        kinematics and set ``mj_model``, ``ops`` (the spec's operators), ``mirror_tables``
        (`DataMirror` of generator 0), ``generator_mirrors`` (one per generator) and ``_aid`` (the
        actuator id of each joint-table row).

        Raises:
            JointTableError: a `SpecError` naming the spec file, the field and its first rows, for
                joint rows the kinematics contradict (`joint_table_disagreements`).
        """
        gens = self.spec.generators
        axes = [self.mirror_axis(i) for i in range(len(gens))]
        for i, gen in enumerate(gens):
            if i == 0:
                bad = joint_table_disagreements(self.spec, mj, axis=axes[0])
            else:
                bad = joint_table_disagreements(self.spec, mj, axis=axes[i], joints=gen.joints)
            if bad:
                raise JointTableError(self.spec, mj, bad, "joints" if i == 0 else f"generators[{i - 1}].joints")
        self.mj_model = mj
        self.ops = self.spec.operators()
        self.mirror_tables = DataMirror.build(mj, axis=axes[0])
        self.generator_mirrors = (self.mirror_tables, *(DataMirror.build(mj, axis=a) for a in axes[1:]))
        """[one per generator] the `DataMirror` of each of the spec's generators (0: ``mirror_tables``)."""
        self._aid = np.array([mj.actuator(j.name).id for j in self.spec.joints], np.int32)

    def scene_option(self) -> mujoco.MjvOption:
        """The render option `render_frames` uses: MuJoCo's default (geom groups 0-2 shown) plus every
        geom group that holds a geom of a body other than the world. The robots' in-memory models
        keep only their collision geoms (meshes stripped), which Menagerie's models put in group 3,
        hidden by MuJoCo's default: without this, an A1 or a Shadow Hand renders as the bare floor.
        The world's own geoms in hidden groups (none in the shipped tasks) stay hidden."""
        mj = self.mj_model
        opt = mujoco.MjvOption()
        for g in np.unique(mj.geom_group[mj.geom_bodyid != 0]):
            if 0 <= g < mujoco.mjNGROUP:
                opt.geomgroup[int(g)] = 1
        return opt

    def render_frames(self, frames: dict, width: int = 480, height: int = 360,
                      scene_option: mujoco.MjvOption | None = None) -> list:
        """RGB images [height, width, 3] uint8 of recorded states (``frames``: ``qpos`` [T, nq] and
        ``mocap_pos`` / ``mocap_quat``, `symrl.policy.evaluate`), with MuJoCo's renderer and a
        camera tracking the root body from the side; `scene_option`: the geom groups shown and the
        like (default `scene_option`: every group the robot's geoms are in). The floor follows the
        root in steps of ``FLOOR_STEP`` m, which keeps its texture in place: a runner leaves a 100 m
        floor within an episode, and MuJoCo draws an infinite one only so far. Headless machines need
        an OpenGL backend: ``MUJOCO_GL=egl`` (NVIDIA / Mesa EGL) or ``osmesa``, set before mujoco is
        imported."""
        mj = self.mj_model
        opt = self.scene_option() if scene_option is None else scene_option
        planes = ((mj.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) & (mj.geom_bodyid == 0)  # floors, not tables
                  & ((mj.geom_size[:, 0] == 0) | (mj.geom_size[:, 0] >= FLOOR_STEP)))
        floor_xy = mj.geom_pos[planes, :2]  # the world body's frame is the world's
        d = mujoco.MjData(mj)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = 1 if mj.nbody > 1 else 0
        cam.distance, cam.azimuth, cam.elevation = 3.0 * max(float(mj.stat.extent), 0.3), 90.0, -15.0
        out = []
        with mujoco.Renderer(mj, height, width) as r:
            for t in range(len(frames["qpos"])):
                d.qpos[:] = frames["qpos"][t]
                d.mocap_pos[:], d.mocap_quat[:] = frames["mocap_pos"][t], frames["mocap_quat"][t]
                mujoco.mj_forward(mj, d)
                d.geom_xpos[planes, :2] = floor_xy + FLOOR_STEP * np.round(d.xpos[cam.trackbodyid, :2] / FLOOR_STEP)
                r.update_scene(d, camera=cam, scene_option=opt)
                out.append(r.render().copy())
        return out

    @property
    def observation_size(self) -> int:
        return self.spec.obs_dim

    @property
    def action_size(self) -> int:
        return self.spec.act_dim

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def episode_length(self) -> int:
        return self.params.episode_length


class MjxSymEnv(MjxSpecEnv, PipelineEnv):
    """A symmetric task on an edited dm_control model, stepped with raw MJX.

    ``pipeline_state`` is an ``mjx.Data`` (no brax ``System``: brax's MJX pipeline would add
    body transforms and contact reformatting to every step). Actions follow the spec's joint
    table order; each row names an actuator. Subclasses define `build_model`, `_obs_parts`,
    `_reward_terms` (or `_reward`), and optionally `_reset_task` and `_mirror_info`.
    """

    params_cls: type = MjxParams

    def __init__(self, params: MjxParams | None = None, **overrides):
        if params is None:
            table = dict(self.spec.env)
            table.update(overrides)
            params = params_from_dict(self.params_cls, table, self.spec_name)
        self.params = params
        mj = self.build_model(params)
        PipelineEnv.__init__(self, mjx.put_model(mj, impl="jax"), backend="mjx", n_frames=params.n_frames)
        self._bind_model(mj)
        # the initial pose: qpos0 with the robot lowered onto the floor (see `_init_qpos`)
        qpos0 = self._init_qpos(mj)
        d = mujoco.MjData(mj)
        d.qpos[:] = qpos0
        mujoco.mj_forward(mj, d)
        self._data0 = mjx.put_data(mj, d, impl="jax")
        register_flax_serialization(self._data0)
        self._qpos0 = jnp.asarray(qpos0, jnp.float32)
        hinge_q = np.zeros(mj.nq, bool)
        for j in range(mj.njnt):
            if mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                hinge_q[mj.jnt_qposadr[j]] = True
        self._hinge_q = jnp.asarray(hinge_q, jnp.float32)
        # one draw per orbit of the spec's group (a partner pair for one generator)
        self._body_class = partner_classes(*(m.body_perm for m in self.generator_mirrors))
        self._dof_class = partner_classes(*(m.dof_perm for m in self.generator_mirrors))

    # --- where the actions act ---------------------------------------------------------------------

    @functools.cached_property
    def actuator_length_jacobian(self) -> tuple[np.ndarray, np.ndarray]:
        """(G_pos [act_dim, nq], G_vel [act_dim, nv]): row k = d(length of action k's actuator) /
        d(qpos) resp. d(qvel), a constant for joint and fixed-tendon transmissions (hinge qpos0 = 0,
        so the lengths are G_pos @ qpos)."""
        mj = self.mj_model
        g_pos, g_vel = np.zeros((self.action_size, mj.nq)), np.zeros((self.action_size, mj.nv))
        for k, a in enumerate(self._aid):
            for j, c in transmission_terms(mj, int(a)).items():
                g_pos[k, mj.jnt_qposadr[j]] = c
                g_vel[k, mj.jnt_dofadr[j]] = c
        return g_pos, g_vel

    def _joint_adr(self, table: np.ndarray) -> np.ndarray:
        mj = self.mj_model
        bad = [mj.actuator(a).name for a in self._aid if mj.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT]
        if bad:
            raise ValueError(f"{self.spec_name}: actuators {bad} do not drive a joint; use actuator_length_jacobian")
        return np.asarray(table[mj.actuator_trnid[self._aid, 0]], np.int32)

    @functools.cached_property
    def actuator_qpos_adr(self) -> np.ndarray:
        """[act_dim] int32: the ``qpos`` address of each action's joint (spec joint order)."""
        return self._joint_adr(self.mj_model.jnt_qposadr)

    @functools.cached_property
    def actuator_dof_adr(self) -> np.ndarray:
        """[act_dim] int32: the ``qvel`` (dof) address of each action's joint (spec joint order)."""
        return self._joint_adr(self.mj_model.jnt_dofadr)

    def _free(self, data, name: str):
        """(pos [3], quat [4], world linear velocity [3], world angular velocity [3]) of the free
        joint ``name``'s body (MuJoCo's free-joint qvel holds the angular velocity in the body frame)."""
        j = self.mj_model.joint(name)
        a, b = int(j.qposadr[0]), int(j.dofadr[0])
        pos, quat = data.qpos[a:a + 3], data.qpos[a + 3:a + 7]
        return pos, quat, data.qvel[b:b + 3], quat_to_mat(quat) @ data.qvel[b + 3:b + 6]

    # --- to define per task -----------------------------------------------------------------------

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        raise NotImplementedError

    def _obs_parts(self, data, info) -> list:
        raise NotImplementedError

    def _reward_terms(self, data0, data, info0, info, action) -> tuple[dict, jax.Array, dict]:
        """(terms, done, metrics) of the transition (data0, info0) -> (data, info) under ``action``:
        ``terms`` {name: weighted term} in the order they are added (see `sum_reward_terms`),
        ``metrics`` any other diagnostics."""
        raise NotImplementedError

    def _reward(self, data0, data, info0, info, action) -> tuple[jax.Array, jax.Array, dict]:
        """(reward, done, metrics): the sum of `_reward_terms`, each term also in ``metrics`` as
        ``reward/<term>``. A task may override this instead, with a reward of no named terms."""
        terms, done, metrics = self._reward_terms(data0, data, info0, info, action)
        reward, term_metrics = sum_reward_terms(terms)
        return reward, done, {**metrics, **term_metrics}

    def _reset_task(self, rng, data, info):
        return data, info

    def _update_task(self, data, info) -> dict:
        """Task information after a step (e.g. the backflip's pitch progress); before the reward."""
        return info

    def _mirror_info(self, info: dict, generator: int = 0) -> dict:
        """``info`` (a fresh dict, ``prev_action`` already mirrored) under the spec's generator
        `generator`. `mirror_state` calls it with one argument for generator 0, so a one-mirror
        task overrides ``_mirror_info(self, info)``; a task of several generators takes the index."""
        return info

    @staticmethod
    def _init_qpos(mj: mujoco.MjModel) -> np.ndarray:
        """qpos0 with the root lowered until the lowest geom that can touch the floor rests on it
        (qpos0 itself for a model without contact pairs, e.g. a fixed base)."""
        if mj.npair == 0:
            return mj.qpos0.copy()
        d = mujoco.MjData(mj)
        d.qpos[:] = mj.qpos0
        mujoco.mj_forward(mj, d)
        floor = mj.pair_geom1[0]
        lowest = min(d.geom_xpos[g, 2] - mj.geom_size[g, 0] for g in set(mj.pair_geom2.tolist()))
        q = mj.qpos0.copy()
        q[2] -= lowest - d.geom_xpos[floor, 2]
        return q

    # --- brax Env ---------------------------------------------------------------------------------

    def pipeline_init(self, q, qd, act=None, ctrl=None):
        d = self._data0.replace(qpos=q, qvel=qd)
        return d if ctrl is None else d.replace(ctrl=ctrl)

    def pipeline_step(self, data, ctrl, model=None):
        model = self.sys if model is None else model
        data = data.replace(ctrl=ctrl)
        return jax.lax.scan(lambda d, _: (mjx.step(model, d), None), data, (), self._n_frames)[0]

    def reset(self, rng: jax.Array) -> State:
        p = self.params
        rng, k_q, k_v, k_dr, k_task = jax.random.split(rng, 5)
        nq, nv = self.mj_model.nq, self.mj_model.nv
        qpos = self._qpos0 + self._hinge_q * jax.random.uniform(k_q, (nq,), minval=-p.reset_noise, maxval=p.reset_noise)
        qvel = jax.random.uniform(k_v, (nv,), minval=-p.reset_noise, maxval=p.reset_noise)
        # No forward pass: the derived fields are the nominal pose's (within reset_noise of the
        # truth) until the first step recomputes them; the trainer resets every env every step.
        data = self.pipeline_init(qpos, qvel)
        info = {"prev_action": jnp.zeros(self.action_size), "rng": rng}
        if p.randomize:
            info.update(self._sample_randomization(k_dr))
        data, info = self._reset_task(k_task, data, info)
        _, _, metrics = self._reward(data, data, info, info, jnp.zeros(self.action_size))
        zero = jnp.zeros(())
        return State(data, self._obs(data, info), zero, zero, {k: zero for k in metrics}, info)

    def step(self, state: State, action: jax.Array) -> State:
        a = jnp.clip(action, -1.0, 1.0)
        data0 = state.pipeline_state
        info0 = state.info
        info = dict(info0)
        data = self.pipeline_step(data0, self._ctrl(a), self._model(info))
        if self.params.randomize:
            data, info = self._push(data, info)
        info["prev_action"] = a
        info = self._update_task(data, info)
        reward, done, metrics = self._reward(data0, data, info0, info, a)
        obs = self._obs(data, info)
        diverged = ~(jnp.all(jnp.isfinite(obs)) & (jnp.max(jnp.abs(data.qvel)) <= self.params.max_speed))
        done = jnp.maximum(done, diverged.astype(jnp.float32))
        reward = jnp.where(diverged, 0.0, reward)
        metrics = {k: jnp.where(diverged, 0.0, v) if k.startswith(REWARD_PREFIX) else v for k, v in metrics.items()}
        # keep metric keys added by wrappers (brax's training wrappers put 'reward' there): a scan carry
        metrics = {**state.metrics, **metrics}
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)

    def _ctrl(self, a):
        """Action (spec joint order, in [-1, 1]) -> ctrl (actuator order), clipped to ctrlrange."""
        lo, hi = self.mj_model.actuator_ctrlrange.T
        ctrl = jnp.zeros(self.mj_model.nu).at[self._aid].set(a)
        return jnp.clip(ctrl, lo, hi)

    def _obs(self, data, info):
        parts = self._obs_parts(data, info)
        if self.spec.side_onehot:  # e_0 of the group's |G| = 2^k entries: (1, 0) for one mirror
            parts.append(jnp.array([1.0] + [0.0] * (2 ** len(self.spec.generators) - 1)))
        return jnp.concatenate(parts)

    # --- deployment: what a robot's controller needs (symrl.policy.export's sidecar, sim2sim) -------

    @property
    def control_dt(self) -> float:
        """The control step [s], n_frames x timestep, rounded to 1e-9 s (`env.dt` is a float32)."""
        return round(self.params.n_frames * self.params.timestep, 9)

    def deploy_info(self) -> dict:
        """What the task's observation and action mean physically, for the policy's sidecar:
        ``base_body`` (the free body the base quantities are of), ``blocks`` {block name: its
        ``quantity`` with frame and unit, see docs/deploy.md}, ``action`` (how an action becomes
        ctrl), ``randomization`` (the delay, observation noise and pushes of the task's
        randomisation). This generic default describes no block, the action as ctrl = a (clipped
        to ctrlrange) and the base's pushes (root velocity kicks); a task that a robot runs
        overrides it next to the code that defines its observation."""
        p = self.params
        mj = self.mj_model
        root = int(mj.jnt_bodyid[0]) if mj.njnt and mj.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE else None
        return {"base_body": None if root is None else mj.body(root).name, "blocks": {},
                "action": {"mapping": "ctrl", "formula": "ctrl = clip(a, ctrlrange)"},
                "randomization": {
                    "trained_with": bool(p.randomize), "delay_s": None, "observation_noise": None,
                    "push": {"kind": "root_velocity", "speed_mps": [-p.push_speed, p.push_speed],
                             "interval_s": [round(p.push_interval_min * self.control_dt, 6),
                                            round(p.push_interval_max * self.control_dt, 6)],
                             "note": "the root's horizontal velocity is kicked by U([-v, v]^2)"}}}

    def deploy_commands(self, info: dict) -> dict:
        """{command name: value} of the task's commands in ``info`` (those the sidecar's command
        blocks name): what an operator gives the robot. None by default."""
        return {}

    def deploy_model(self) -> mujoco.MjModel | None:
        """The robot's full MuJoCo model, as a robot-side simulation runs it (all of the model file's
        contacts, its own solver settings, the timestep a divisor of the control step): what
        `symrl.policy.sim2sim` steps. None for a task that describes none."""
        return None

    # --- symmetry ---------------------------------------------------------------------------------

    def mirror_state(self, state: State, generator: int = 0) -> State:
        """g·x: the MJX state reflected by `DataMirror` (body poses, sensors and actuator forces
        included, in the same after-step convention as the original) across y = 0, or across the
        plane of the spec's generator `generator` (`mirror_axes`), task information (previous
        action, commands) mirrored by that generator's rows, observation recomputed. Reward, done
        and metrics belong to the transition into ``state`` and are invariant; the randomisation
        draws (``info["dr"]``) are symmetric by construction and stay; ``info["rng"]`` stays, so
        a mirrored env draws the same (not mirrored) future pushes, from a symmetric law.

        Raises:
            ValueError: an index the spec has no generator for (`check_generator`).
        """
        g = self.check_generator(generator)
        info = dict(state.info)
        if g == 0:
            data = self.mirror_tables(state.pipeline_state)
            info["prev_action"] = info["prev_action"][..., self.ops.act_perm] * self.ops.act_sign
            info = self._mirror_info(info)
        else:
            data = self.generator_mirrors[g](state.pipeline_state)
            perm, sign = self.generator_act(g)
            info["prev_action"] = info["prev_action"][..., perm] * sign
            info = self._mirror_info(info, g)
        return state.replace(pipeline_state=data, obs=self._obs(data, info), info=info)

    def generator_act(self, generator: int) -> tuple[np.ndarray, np.ndarray]:
        """(perm [act_dim] int32, sign [act_dim] float32) of M_a under the spec's generator
        `generator`, from its joint rows: ``a'[i] = sign[i] · a[perm[i]]``."""
        joints = self.spec.generators[self.check_generator(generator)].joints
        return (np.array([j.to for j in joints], np.int32), np.array([j.flip for j in joints], np.float32))

    def mirror_reflection(self, generator: int = 0):
        """The `symrl.envs.mirror.Reflection` of the spec's generator `generator` (its sign patterns
        of polar vectors, pseudovectors and quaternions, for mirroring task information)."""
        return reflection(self.mirror_axis(self.check_generator(generator)))

    # --- domain randomisation ---------------------------------------------------------------------

    def _sample_randomization(self, rng) -> dict:
        p = self.params
        k_f, k_m, k_d, k_p = jax.random.split(rng, 4)
        mj = self.mj_model
        u = lambda k, n, r: jax.random.uniform(k, (n,), minval=1.0 - r, maxval=1.0 + r)  # noqa: E731
        return {"dr": {
            "friction": u(k_f, 1, p.friction_range)[0],
            "mass": u(k_m, mj.nbody, p.mass_range)[self._body_class],
            "damping": u(k_d, mj.nv, p.damping_range)[self._dof_class],
        }, "push_countdown": jax.random.randint(k_p, (), p.push_interval_min, p.push_interval_max + 1)}

    def _model(self, info):
        if not self.params.randomize:
            return self.sys
        dr, m = info["dr"], self.sys
        return m.replace(pair_friction=m.pair_friction * dr["friction"], body_mass=m.body_mass * dr["mass"],
                         body_inertia=m.body_inertia * dr["mass"][:, None], dof_damping=m.dof_damping * dr["damping"])

    def _push(self, data, info):
        p = self.params
        rng, k_v, k_t = jax.random.split(info["rng"], 3)
        countdown = info["push_countdown"] - 1
        fire = countdown <= 0
        kick = jax.random.uniform(k_v, (2,), minval=-p.push_speed, maxval=p.push_speed)
        data = data.replace(qvel=data.qvel.at[0:2].add(jnp.where(fire, kick, 0.0)))
        nxt = jax.random.randint(k_t, (), p.push_interval_min, p.push_interval_max + 1)
        return data, {**info, "rng": rng, "push_countdown": jnp.where(fire, nxt, countdown)}
