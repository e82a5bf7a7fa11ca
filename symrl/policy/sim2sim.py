"""Sim-to-sim: an exported policy (ONNX file and its sidecar) run with onnxruntime on the robot's full
MuJoCo model, stepped on the CPU with ``mujoco.mj_step`` (not MJX), as a robot's control loop runs it.

`Controller` is that loop's policy side, built from the sidecar alone: it computes the observation
block by block from a ``mujoco.MjData`` (the state estimate a robot has) and the sidecar's
``quantity`` of each block, keeps what the loop keeps (previous action, eq. 11's filter state, the
history slices), and turns each action into actuator ctrl through the sidecar's ``action`` and
``output.entries``. `Robot` is the simulated robot: the task env's `deploy_model` (every contact of
the model file, its solver), the sidecar's PD gains on its servos, and the delay, observation noise
and pushes of the sidecar's ``randomization`` (the task's randomisation table).

The reward, episode end and initial state are the task's own, from its MJX env: `episodes` resets
the env (`env.reset`: initial state, commands), and after each control step evaluates the env's
``_update_task`` and ``_reward`` (jitted, on the CPU) on an ``mjx.Data`` forwarded at the CPU
state, so that a return here is the quantity MJX training maximises (docs/deploy.md, "Sim-to-sim").
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from symrl.policy.export import FORMAT

QUANTITIES = ("base_linear_velocity", "base_angular_velocity", "gravity", "base_height", "base_orientation",
              "joint_position", "joint_velocity", "joint_torque", "previous_action", "previous_target", "command",
              "heading_direction", "base_yaw", "base_up_z", "base_forward_x", "sensor", "constant")
"""The block quantities `Controller` computes (docs/deploy.md, "The sidecar")."""


class Sim2SimError(ValueError):
    """An input sim2sim cannot run: one line naming the file and why."""


def read_sidecar(path) -> dict:
    """The sidecar at `path`, checked: JSON of `FORMAT`, a registered task, every block's quantity one
    of `QUANTITIES`.

    Raises:
        Sim2SimError: naming the file, for any of these.
    """
    from symrl.envs import registry

    path = Path(path)
    if not path.is_file():
        raise Sim2SimError(f"{path}: no sidecar (the .json `symrl export` writes beside the .onnx)")
    try:
        side = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise Sim2SimError(f"{path}: not JSON ({e})") from None
    if not isinstance(side, dict) or side.get("format") != FORMAT:
        got = side.get("format") if isinstance(side, dict) else None
        raise Sim2SimError(f"{path}: format {got!r}, not {FORMAT!r} (re-export the policy with this symrl)")
    task = side.get("task")
    if task not in registry.names():
        raise Sim2SimError(f"{path}: task {task!r} is not a registered task")
    for b in side["input"]["blocks"]:
        q = b.get("quantity")
        if q not in QUANTITIES:
            raise Sim2SimError(f"{path}: task {task}: block {b['name']!r} has no quantity sim2sim can compute "
                               f"(got {q!r}); sim2sim runs tasks whose env describes its observation")
    return side


def _quat_mat(q) -> np.ndarray:
    import mujoco

    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, np.float64))
    return m.reshape(3, 3)


def _rotation(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, np.float64) / max(np.linalg.norm(axis), 1e-12)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


@dataclasses.dataclass
class Noise:
    """One episode's draws of the sidecar's observation noise: joint encoder offsets [rad] (spec joint
    order; the servos drive the offset reading, so they act on target - offset) and the IMU's rotation."""

    joint_offset: np.ndarray
    imu: np.ndarray

    @classmethod
    def none(cls, n: int) -> Noise:
        return cls(np.zeros(n), np.eye(3))

    @classmethod
    def draw(cls, spec: dict | None, n: int, rng: np.random.Generator) -> Noise:
        if not spec:
            return cls.none(n)
        off = float(spec.get("joint_offset_rad", 0.0))
        imu = float(spec.get("imu_rotation_deg", 0.0))
        return cls(rng.uniform(-off, off, n),
                   _rotation(rng.normal(size=3), math.radians(rng.uniform(0.0, imu))) if imu else np.eye(3))


class Controller:
    """The robot's control loop around the policy, built from the sidecar alone (module docstring):
    `reset` at an episode's start, then per control step `observe` (the policy's input) and `act`
    (the action's actuator targets, in ``output.entries`` order); `ctrl` writes targets as ctrl."""

    def __init__(self, side: dict, model):
        import mujoco

        self.side, self.model = side, model
        entries = side["output"]["entries"]
        self.n = len(entries)
        jid = [model.joint(e["mjcf_joint"]).id for e in entries]
        by_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)
                    if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
        self.actuator = np.array([by_joint[j] for j in jid], np.int32)
        """Each entry's actuator in `model`: the one driving the entry's joint."""
        self.ctrlrange = np.array([e["ctrlrange"] for e in entries], np.float64)
        self.default = np.array([e.get("default", 0.0) for e in entries], np.float64)
        self.action = side.get("action", {"mapping": "ctrl"})
        self.mapping = self.action["mapping"]
        if self.mapping not in ("ctrl", "torque", "pd_target", "filtered_pd_target"):
            raise Sim2SimError(f"sidecar of {side['task']}: unknown action mapping {self.mapping!r}")
        base = side.get("base_body")
        if base is not None:
            j = int(model.body(base).jntadr[0])
            self._qa, self._va = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
        self.blocks = []
        for b in side["input"]["blocks"]:
            b = dict(b)
            if "joints" in b:
                js = [model.joint(n) for n in b["joints"]]
                b["_qadr"] = np.array([int(j.qposadr[0]) for j in js])
                b["_vadr"] = np.array([int(j.dofadr[0]) for j in js])
            if b["quantity"] == "sensor":  # MuJoCo sensors of the model file, concatenated
                b["_sadr"] = np.concatenate([np.arange(int(model.sensor(n).adr[0]),
                                                       int(model.sensor(n).adr[0]) + int(model.sensor(n).dim[0]))
                                             for n in b["sensors"]])
            self.blocks.append(b)
        self.dim = int(side["input"]["shape"][1])

    def reset(self, commands: dict, noise: Noise | None = None) -> None:
        """An episode's start: previous action 0, the filter at ``action.initial_target``, no history,
        the task's `commands` ({command name: value}) and this episode's `noise` draws."""
        self.commands = {k: np.asarray(v, np.float64) for k, v in commands.items()}
        self.noise = noise or Noise.none(self.n)
        self.prev_action = np.zeros(self.n)
        self.target = np.array(self.action.get("initial_target", self.default), np.float64)
        self.history: dict[str, list] = {}

    def _quantity(self, b: dict, d) -> np.ndarray:
        q = b["quantity"]
        if q == "constant":
            return np.asarray(b["value"], np.float64)
        if q == "previous_action":
            return self.prev_action
        if q == "previous_target":
            return self.target
        if q == "command":
            return self.commands[b["command"]]
        if q in ("joint_position", "joint_velocity", "joint_torque"):
            if q == "joint_position":
                x = d.qpos[b["_qadr"]] + self.noise.joint_offset
                return x - self.default if b.get("relative_to") == "default" else x
            return (d.qvel if q == "joint_velocity" else d.qfrc_actuator)[b["_vadr"]]
        if q == "sensor":
            return d.sensordata[b["_sadr"]]
        rot = _quat_mat(d.qpos[self._qa + 3:self._qa + 7])
        if q == "base_height":
            return d.qpos[self._qa + 2:self._qa + 3]
        if q == "base_orientation":
            return d.qpos[self._qa + 3:self._qa + 7]
        if q == "base_linear_velocity":
            return rot.T @ d.qvel[self._va:self._va + 3]
        if q == "base_angular_velocity":  # MuJoCo's free joint: angular velocity in the body frame
            return self.noise.imu.T @ d.qvel[self._va + 3:self._va + 6]
        if q == "gravity":
            return self.noise.imu.T @ -rot[2, :]
        if q == "base_yaw":  # of the base's forward axis, from +x
            return np.array([math.atan2(rot[1, 0], rot[0, 0])])
        if q == "base_up_z":
            return rot[2, 2:3]
        if q == "base_forward_x":
            return rot[0, 0:1]
        if q == "heading_direction":
            return rot.T @ self.commands[b["command"]]
        raise Sim2SimError(f"sidecar of {self.side['task']}: block {b['name']!r}: unknown quantity {q!r}")

    def observe(self, d) -> np.ndarray:
        """The policy's input [obs_dim] float32 from the state `d`: each block's quantity; a block
        with ``history`` k > 0 is its ``slice_of`` block k control steps ago (the first slice until
        then, as at the start of an episode)."""
        out = np.zeros(self.dim, np.float64)
        now = {}
        for b in self.blocks:
            if b.get("history", 0) == 0:
                now[b["name"]] = x = self._quantity(b, d)
                out[b["start"]:b["start"] + b["dim"]] = x
        for name, x in now.items():
            self.history.setdefault(name, []).insert(0, np.array(x))
        for b in self.blocks:
            k = b.get("history", 0)
            if k:
                h = self.history[b["slice_of"]]
                out[b["start"]:b["start"] + b["dim"]] = h[min(k, len(h) - 1)]
        depth = max([b.get("history", 0) for b in self.blocks] + [0]) + 1
        for h in self.history.values():
            del h[depth:]
        return out.astype(np.float32)

    def act(self, a) -> np.ndarray:
        """The action `a` [act_dim] (clipped to [-1, 1]) -> each entry's target (``action.mapping``):
        ``pd_target`` default + scale · a, ``filtered_pd_target`` eq. (11), ``torque`` / ``ctrl``
        the action itself; remembered as the previous action (and filter state)."""
        a = np.clip(np.asarray(a, np.float64), -1.0, 1.0)
        m = self.action
        if self.mapping == "pd_target":
            target = self.default + float(m["scale"]) * a
        elif self.mapping == "filtered_pd_target":
            lo, hi = np.asarray(m["target_low"]), np.asarray(m["target_high"])
            s = float(m["smoothing"])
            target = s * self.target + (1.0 - s) * (lo + (a + 1.0) * 0.5 * (hi - lo))
        else:
            target = a
        self.prev_action, self.target = a, target
        return target

    def ctrl(self, target, out=None) -> np.ndarray:
        """Targets (entry order) -> ``model``'s ctrl vector, each clipped to its entry's ctrlrange; the
        servos of position entries are offset by the encoder noise (they drive the offset reading)."""
        out = np.zeros(self.model.nu) if out is None else out
        pos = self.mapping in ("pd_target", "filtered_pd_target")
        t = np.asarray(target) - (self.noise.joint_offset if pos else 0.0)
        out[self.actuator] = np.clip(t, self.ctrlrange[:, 0], self.ctrlrange[:, 1])
        return out


class Robot:
    """The simulated robot: the full model with the sidecar's servo gains, stepped by ``mj_step`` at
    the sidecar's control rate, with the randomisation's delay and pushes (`randomize`)."""

    def __init__(self, side: dict, model):
        import mujoco

        self.side, self.model = side, model
        self.controller = Controller(side, model)
        for e, a in zip(side["output"]["entries"], self.controller.actuator):
            if e.get("kind") == "position":  # the task's PD servo: tau = kp (ctrl - q) - kd qdot
                model.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
                model.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
                model.actuator_gainprm[a, :3] = (e["kp"], 0.0, 0.0)
                model.actuator_biasprm[a, :3] = (0.0, -e["kp"], -e["kd"])
            if e.get("forcerange") is not None:
                model.actuator_forcelimited[a] = 1
                model.actuator_forcerange[a] = e["forcerange"]
        dt = float(side["control"]["dt_s"])
        self.substeps = max(1, round(dt / float(model.opt.timestep)))
        self.dt = dt
        self.data = mujoco.MjData(model)
        r = side.get("randomization") or {}
        self.rand = r
        self.base = model.body(side["base_body"]).id if side.get("base_body") else None

    def reset(self, qpos, qvel, commands: dict, rng: np.random.Generator, randomize: bool) -> np.ndarray:
        """Set the state, draw the episode's delay, noise and push schedule; the observation."""
        import mujoco

        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.model, d)
        r = self.rand if randomize else {}
        c = self.controller
        c.reset(commands, Noise.draw(r.get("observation_noise"), c.n, rng))
        self.rng = rng
        delay = r.get("delay_s")
        if delay:
            if r.get("delay_resolution") == "control_step":
                lo, hi = round(delay[0] / self.dt), round(delay[1] / self.dt)
                self.delay = rng.integers(lo, hi + 1) * self.dt
            else:
                self.delay = rng.uniform(*delay)
        else:
            self.delay = 0.0
        depth = int(math.ceil(self.delay / self.dt + 1e-6)) + 1
        self.targets = [c.target.copy() if c.mapping == "filtered_pd_target" else c.act(np.zeros(c.n))] * depth
        c.prev_action = np.zeros(c.n)  # act() above only computed the target of a = 0
        self.push = r.get("push") if self.base is not None else None
        self.push_left, self.push_force = 0, np.zeros(3)
        self.push_countdown = self._push_interval()
        return c.observe(d)

    def _push_interval(self) -> int:
        if not self.push:
            return -1
        lo, hi = (round(s / self.dt) for s in self.push["interval_s"])
        return int(self.rng.integers(lo, hi + 1))

    def _advance_push(self) -> None:
        p, d = self.push, self.data
        if not p:
            return
        self.push_countdown -= 1
        fire = self.push_countdown <= 0
        if fire:
            self.push_countdown = self._push_interval()
        if p["kind"] == "root_velocity":
            if fire:
                v = self.rng.uniform(*p["speed_mps"], size=2)
                d.qvel[self.controller._va:self.controller._va + 2] += v
            return
        if fire:
            mag, ang = self.rng.uniform(*p["force_n"]), self.rng.uniform(-math.pi, math.pi)
            self.push_force = np.array([mag * math.cos(ang), mag * math.sin(ang), 0.0])
            self.push_left = max(1, round(p["duration_s"] / self.dt))
        d.xfrc_applied[self.base, 0:3] = self.push_force if self.push_left > 0 else 0.0
        self.push_left = max(self.push_left - 1, 0)

    def step(self, action) -> np.ndarray:
        """One control step: the action's targets (delayed: at each physics step the newest target
        issued at least the delay ago), ``substeps`` mj_steps, the pushes; the next observation."""
        import mujoco

        c, d = self.controller, self.data
        self.targets = [c.act(action)] + self.targets[:-1]
        h = float(self.model.opt.timestep)
        for k in range(self.substeps):
            j = min(max(0, math.ceil((self.delay - k * h) / self.dt - 1e-6)), len(self.targets) - 1)
            c.ctrl(self.targets[j], d.ctrl)
            mujoco.mj_step(self.model, d)
        self._advance_push()
        return c.observe(d)


@dataclasses.dataclass(frozen=True)
class Result:
    """`episodes`' result: per episode its return, length (control steps) and whether the task's
    termination ended it (a fall) before the episode length; ``rewards`` per step of each episode."""

    returns: np.ndarray
    lengths: np.ndarray
    fell: np.ndarray
    rewards: list
    dt: float
    frames_state: dict
    gaits: list | None = None
    """On a walking task (`symrl.policy.gait.has_gait`), each episode's `symrl.gait.Gait`: the feet's
    contacts and the joints, from the MJX data the reward is evaluated on (the CPU state)."""

    def summary(self) -> dict:
        out = {"episodes": int(self.returns.size), "return_mean": float(np.mean(self.returns)),
               "return_std": float(np.std(self.returns)), "length_mean": float(np.mean(self.lengths)),
               "fall_rate": float(np.mean(self.fell)), "returns": [float(r) for r in self.returns],
               "lengths": [int(n) for n in self.lengths]}
        if self.gaits is not None:
            out["gait"] = [g.summary() for g in self.gaits]
        return out


def task_step(env):
    """The task's own per-step bookkeeping, jitted: (mjx data before, CPU qpos, qvel, info before,
    action) -> (mjx data at the CPU state (``mjx.forward`` of the env's model), info after
    (``_update_task``), reward, done), as `MjxSymEnv.step` computes them (the divergence guard
    is `episodes`')."""
    import jax
    from mujoco import mjx

    def fn(data0, qpos, qvel, info0, a):
        data = mjx.forward(env.sys, data0.replace(qpos=qpos, qvel=qvel))
        info = env._update_task(data, {**info0, "prev_action": a})
        reward, done, _ = env._reward(data0, data, info0, info, a)
        return data, info, reward, done

    return jax.jit(fn)


def task_reset(env):
    """Jitted: key -> (mjx data forwarded at the reset state, info, commands of `deploy_commands`)."""
    import jax
    from mujoco import mjx

    def fn(key):
        s = env.reset(key)
        return mjx.forward(env.sys, s.pipeline_state), s.info, env.deploy_commands(s.info)

    return jax.jit(fn)


def episodes(onnx_path, side: dict, env, n: int, seed: int = 0, randomize: bool = True,
             length: int | None = None) -> Result:
    """`n` episodes of the ONNX policy on the robot's full model (module docstring), episode i from
    ``env.reset(split(PRNGKey(seed), n)[i])`` (the reset of MJX evaluation's episode i) and at most
    `length` control steps (default the env's episode length); the randomisation of the sidecar
    when `randomize` (draws from ``default_rng(seed)``).

    Raises:
        Sim2SimError: the env describes no full model, or onnxruntime is missing.
    """
    import jax
    import jax.numpy as jnp

    from symrl.gait import gait_metric
    from symrl.policy.gait import feet_and_pairs, has_gait, joint_positions

    try:
        import onnxruntime as ort
    except ModuleNotFoundError:
        raise Sim2SimError("sim2sim needs onnxruntime: pip install 'symrl[export]'") from None
    model = env.deploy_model()
    if model is None:
        raise Sim2SimError(f"{side['task']}: its env describes no full robot model (deploy_model)")
    robot = Robot(side, model)
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    reset, step = task_reset(env), task_step(env)
    if has_gait(env):
        feet, pairs = feet_and_pairs(env)
        q_of = joint_positions(env)
        walk = jax.jit(lambda data: (env.foot_contact(data), q_of(data)))
        ops = env.spec.operators()
    gaits = [] if has_gait(env) else None
    length = int(length or env.episode_length)
    max_speed = float(env.params.max_speed)
    rng = np.random.default_rng(seed)
    returns, lengths, fell, rewards, frames = [], [], [], [], None
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    for i in range(n):
        data, info, commands = jax.device_get(reset(keys[i]))
        obs = robot.reset(np.asarray(data.qpos), np.asarray(data.qvel), commands, rng, randomize)
        data, info = jax.device_put(data), jax.device_put(info)
        rs, done, qpos = [], False, [robot.data.qpos.copy()]
        steps = [] if gaits is None else [walk(data)]  # the reset state, then the state after each step
        for t in range(length):
            a = np.clip(session.run(["action"], {"obs": obs[None]})[0][0], -1.0, 1.0)
            obs = robot.step(a)
            d = robot.data
            data, info, r, term = step(data, jnp.asarray(d.qpos, jnp.float32), jnp.asarray(d.qvel, jnp.float32),
                                       info, jnp.asarray(a))
            cmd = env.deploy_commands(info)
            robot.controller.commands.update({k: np.asarray(v, np.float64) for k, v in cmd.items()})
            diverged = not (np.all(np.isfinite(obs)) and np.max(np.abs(d.qvel)) <= max_speed)
            rs.append(0.0 if diverged else float(r))
            if gaits is not None:
                steps.append(walk(data))
            if i == 0:
                qpos.append(d.qpos.copy())
            if diverged or float(term) > 0:
                done = True
                break
        returns.append(sum(rs))
        lengths.append(len(rs))
        fell.append(done)
        rewards.append(rs)
        if gaits is not None:
            contacts, q = (np.stack([np.asarray(x[k]) for x in steps]) for k in (0, 1))
            gaits.append(gait_metric(contacts, pairs, q.astype(np.float64), ops.act_perm, ops.act_sign, feet=feet))
        if i == 0:
            frames = {"qpos": np.stack(qpos), "mocap_pos": np.zeros((len(qpos), model.nmocap, 3)),
                      "mocap_quat": np.tile([1.0, 0, 0, 0], (len(qpos), model.nmocap, 1))}
    return Result(np.asarray(returns), np.asarray(lengths, np.int64), np.asarray(fell), rewards, robot.dt, frames,
                  gaits)


def plot(path, result: Result, mjx_returns=None, title: str = "") -> Path:
    """A PNG: per-episode returns, sim2sim beside MJX's deterministic evaluation (when given), and
    each sim2sim episode's return over time."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(10, 3.8))
    ax, bx = fig.subplots(1, 2)
    ax.plot(np.arange(len(result.returns)), result.returns, "o", label="sim2sim (MuJoCo, full model)")
    if mjx_returns is not None:
        ax.plot(np.arange(len(mjx_returns)), mjx_returns, "s", label="MJX (deterministic evaluation)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("episode")
    ax.set_ylabel("return")
    ax.legend(fontsize=8)
    for rs in result.rewards:
        bx.plot(np.arange(1, len(rs) + 1) * result.dt, np.cumsum(rs), lw=1)
    bx.set_xlabel("time [s]")
    bx.set_ylabel("return so far (sim2sim)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
