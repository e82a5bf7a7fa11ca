"""A trained policy as an ONNX file a robot's control loop runs, with a JSON sidecar saying what goes
in and what comes out.

The ONNX graph is the whole `Policy.__call__`: raw observation [B, obs_dim] -> action [B, act_dim]
in [-1, 1], the observation normaliser (mean, std, clip) and the method's mirror structure traced
into it by jax2onnx (``pip install 'symrl[export]'``). The sidecar (``<file>.json``, format
``symrl-policy/2``) holds what a robot's control loop needs and nothing else: the observation blocks
with the quantity each measures (frame, unit, joints in order), the normaliser's numbers, what each
action entry becomes (PD target and gains, or torque), the control rate, the commands' ranges, the
delay, noise and pushes the policy trained with (the env's ``deploy_info``), where the policy came
from and the symrl version. `symrl.policy.sim2sim` runs a policy from the ONNX file and its sidecar alone.

`check` runs the exported file with onnxruntime: its actions against JAX's, and, for the methods
symmetric by construction (sym, marl, emlp), the equivariance π(M_s s) = M_a π(s).
"""

from __future__ import annotations

import contextlib
import json
import logging
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

EQUIVARIANT = ("sym", "marl", "emlp")
"""Methods whose policy is equivariant by construction; `check` holds their export to it."""
TOLERANCE = 1e-5
"""Largest |difference| allowed between ONNX and JAX actions, and in the equivariance check."""


class ExportError(ValueError):
    """The export cannot be made (a missing package, a part jax2onnx cannot trace): one line."""


QUIET_LOGGERS = ("jax2onnx", "onnx_ir")
"""Loggers that `export_onnx` holds at ERROR while it traces and serialises: jax2onnx imports all its
plugins on first use and logs a traceback for each one that does not import under this jax (plugins
for libraries symrl does not use); onnx_ir's serialiser warns, for every constant shape it meets, that
the shape's value type is unset and skips writing that type (the model is complete without it:
`check` runs it)."""


@contextlib.contextmanager
def _quiet_jax2onnx():
    """Only errors of `QUIET_LOGGERS` are shown inside the ``with`` block."""
    logs = [logging.getLogger(name) for name in QUIET_LOGGERS]
    levels = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        for log, level in zip(logs, levels):
            log.setLevel(level)


def export_onnx(policy, path, env=None) -> tuple[Path, Path]:
    """Write `policy` as ONNX to `path` (input ``obs`` [B, obs_dim] float32, output ``action``
    [B, act_dim]) and its sidecar beside it (`sidecar`, `path` with ``.json`` for ``.onnx``); returns
    both paths. Creates the missing folders of `path`. Third-party warnings of the trace and the
    serialisation are held back (`QUIET_LOGGERS`); their errors are shown.

    Raises:
        ExportError: `path` does not end in ``.onnx`` (its sidecar would replace it), jax2onnx is
            not installed, or could not trace the policy (its message names the JAX primitive it
            stopped at).
    """
    path = Path(path)
    if path.suffix != ".onnx":
        raise ExportError(f"{path}: the ONNX file must end in .onnx (its sidecar is the same name with .json)")
    try:
        from jax2onnx import to_onnx
    except ModuleNotFoundError:
        raise ExportError("ONNX export needs jax2onnx and onnxruntime: pip install 'symrl[export]'") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    obs_dim = policy.method.ops.obs_dim

    def fn(obs):
        return policy(obs)

    try:
        with _quiet_jax2onnx():
            model = to_onnx(fn, [("B", obs_dim)], model_name=f"symrl_{policy.task}_{policy.method_name}",
                            input_names=["obs"], output_names=["action"])
    except Exception as e:  # noqa: BLE001 - jax2onnx raises many kinds; the one line says which
        raise ExportError(f"{path}: jax2onnx could not trace the {policy.method_name} policy "
                          f"({type(e).__name__}: {' '.join(str(e).split())[:300]})") from None
    with _quiet_jax2onnx():
        data = model.SerializeToString()
    path.write_bytes(data)
    side = path.with_suffix(".json")
    side.write_text(json.dumps(sidecar(policy, env if env is not None else policy.make_env()), indent=2) + "\n")
    return path, side


FORMAT = "symrl-policy/2"
"""The sidecar's ``format`` (docs/deploy.md, "The sidecar")."""


def sidecar(policy, env) -> dict:
    """What the ONNX file's input and output mean, for a robot's control loop (docs/deploy.md):
    the observation blocks with what each is physically (the env's `deploy_info`), the normaliser,
    each action entry's actuator and what the action becomes, the control rate, the randomisation
    the policy trained with, the mirror operators and where the policy came from."""
    from symrl import __version__

    spec = policy.spec
    deploy = env.deploy_info() if hasattr(env, "deploy_info") else {}
    described = deploy.get("blocks", {})
    mj = getattr(env, "mj_model", None)
    joints = [mj.joint(int(mj.actuator_trnid[mj.actuator(j.name).id, 0])).name for j in spec.joints] \
        if mj is not None else [j.name for j in spec.joints]
    blocks, start = [], 0
    for i, b in enumerate(spec.obs):
        blocks.append({"name": b.name, "start": start, "dim": b.dim, "kind": b.kind,
                       **described.get(b.name, {}),
                       **({"joints": joints} if b.joints else {}),
                       **({"flip": list(b.flip)} if b.flip else {}),
                       **({"flip_period": b.flip_period} if b.flip_period else {}),
                       **({"mirror_of": spec.obs[b.to].name} if b.to != i else {})})
        start += b.dim
    if spec.side_onehot:
        value = [1.0] + [0.0] * (spec.onehot_dim - 1)
        blocks.append({"name": "side_onehot", "start": start, "dim": spec.onehot_dim, "kind": "constant",
                       "quantity": "constant", "value": value,
                       "note": f"always ({', '.join(f'{x:g}' for x in value)}) on the robot (paper §2.5)"})
    stats = policy.obs_stats
    config = policy.run["config"]
    out = {
        "format": FORMAT,
        "symrl_version": __version__,
        "task": policy.task,
        "method": policy.method_name,
        "seed_index": policy.seed_index,
        "iteration": policy.iteration,
        "checkpoint": str(Path(policy.checkpoint).resolve()),
        "env": dict(policy.run.get("env") or {}),
        "input": {"name": "obs", "shape": ["B", int(start + spec.onehot_dim)], "dtype": "float32",
                  "blocks": blocks},
        "normalizer": {"applied": "inside the model: clip((obs - mean) / std, -clip, clip)",
                       "mean": np.asarray(stats.mean).tolist(), "std": np.asarray(stats.std).tolist(),
                       "clip": float(config.get("obs_clip", 5.0))},
        "output": {"name": "action", "shape": ["B", spec.act_dim], "dtype": "float32", "range": [-1.0, 1.0],
                   "entries": action_entries(policy, env)},
    }
    if "action" in deploy:
        out["action"] = {k: v for k, v in deploy["action"].items() if k != "default"}  # default: per entry
    p = getattr(env, "params", None)
    if p is not None and hasattr(p, "n_frames"):
        dt = env.control_dt
        out["control"] = {"dt_s": dt, "rate_hz": round(1.0 / dt, 6), "physics_dt_s": float(p.timestep),
                          "physics_steps": int(p.n_frames)}
    else:
        dt = round(float(env.dt), 9)
        out["control"] = {"dt_s": dt, "rate_hz": round(1.0 / dt, 6)}
    if deploy.get("base_body"):
        out["base_body"] = deploy["base_body"]
    if "randomization" in deploy:
        out["randomization"] = deploy["randomization"]
    out["mirror"] = {**{k: np.asarray(getattr(policy.method.ops, k)).tolist()
                        for k in ("obs_perm", "obs_sign", "act_perm", "act_sign")},
                     "equivariant": policy.method_name in EQUIVARIANT}
    return out


def action_entries(policy, env) -> list[dict]:
    """Per action entry: the joint-table row and, for an MJX task, its actuator: ``kind`` ``motor``
    (torque = gear · ctrl) or ``position`` (a PD servo on ctrl, with the task's ``kp`` and ``kd``),
    the joint it drives, ``ctrlrange``, ``gear``, ``forcerange`` (null when unlimited) and, where
    the task's action has one, the joint's ``default`` position [rad]."""
    import mujoco

    rows = []
    mj = getattr(env, "mj_model", None)
    action = env.deploy_info().get("action", {}) if hasattr(env, "deploy_info") else {}
    for k, j in enumerate(policy.spec.joints):
        row = {"index": k, "joint": j.name, "side": j.side}
        if mj is not None:
            a = mj.actuator(j.name)
            position = int(mj.actuator_biastype[a.id]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
            limited = bool(mj.actuator_forcelimited[a.id])
            row.update({"actuator": a.name, "kind": "position" if position else "motor",
                        "mjcf_joint": mj.joint(int(mj.actuator_trnid[a.id, 0])).name,
                        "ctrlrange": [float(x) for x in mj.actuator_ctrlrange[a.id]],
                        "gear": float(mj.actuator_gear[a.id, 0]),
                        "forcerange": [float(x) for x in mj.actuator_forcerange[a.id]] if limited else None})
            if position:
                row.update({"kp": float(mj.actuator_gainprm[a.id, 0]),
                            "kd": float(-mj.actuator_biasprm[a.id, 2]) + 0.0})  # + 0.0: no -0.0
            if "default" in action:
                row["default"] = float(action["default"][k])
        rows.append(row)
    return rows


def check(path, policy, n: int = 1000, seed: int = 0, equivariant: bool | None = None) -> dict:
    """Run the ONNX file at `path` with onnxruntime on `n` observations drawn around the policy's
    normaliser (mean + std · N(0, 1)): ``onnx_vs_jax`` the largest |action difference| from JAX;
    ``equivariance`` the largest |π(M_s s) − M_a π(s)| of the exported model (checked when
    `equivariant`, by default for the methods symmetric by construction; else None); ``passed``
    both within `TOLERANCE`.

    Raises:
        ExportError: onnxruntime is not installed.
    """
    try:
        import onnxruntime as ort
    except ModuleNotFoundError:
        raise ExportError("the export check needs onnxruntime: pip install 'symrl[export]'") from None
    from symrl.symmetry import transform_act, transform_obs

    ops = policy.method.ops
    stats = policy.obs_stats
    z = jax.random.normal(jax.random.PRNGKey(seed), (n, ops.obs_dim))
    obs = np.array(stats.mean + jnp.maximum(stats.std, 1e-3) * z, np.float32)
    if policy.spec.side_onehot:
        obs[:, list(ops.onehot)] = np.eye(len(ops.onehot), dtype=np.float32)[0]
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])

    def run(x):
        return session.run(["action"], {"obs": np.asarray(x, np.float32)})[0]

    got = run(obs)
    want = np.asarray(jax.jit(policy.__call__)(obs))
    out = {"observations": n, "onnx_vs_jax": float(np.abs(got - want).max()), "equivariance": None}
    if policy.method_name in EQUIVARIANT if equivariant is None else equivariant:  # under every element of G
        out["equivariance"] = max(
            float(np.abs(run(np.asarray(transform_obs(jnp.asarray(obs), ops, e)))
                         - np.asarray(transform_act(jnp.asarray(got), ops, e))).max())
            for e in range(1, ops.group_size))
    out["passed"] = out["onnx_vs_jax"] <= TOLERANCE and (out["equivariance"] is None
                                                        or out["equivariance"] <= TOLERANCE)
    return out
