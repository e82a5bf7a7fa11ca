"""A trained policy as an ONNX file a robot's control loop runs, with a JSON sidecar saying what goes
in and what comes out.

The ONNX graph is the whole `Policy.__call__`: raw observation [B, obs_dim] -> action [B, act_dim]
in [-1, 1], the observation normaliser (mean, std, clip) and the method's mirror structure traced
into it by jax2onnx (``pip install 'symrl[export]'``). The sidecar (``<file>.json``) holds the
observation layout by block (from the spec), the normaliser's numbers, what each action entry drives
(actuator, joint, kind, range, gear), the control rate, the method, the run and the symrl version.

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


@contextlib.contextmanager
def _quiet_jax2onnx():
    """jax2onnx imports all its plugins on first use and logs a traceback for each one that does not
    import under this jax (plugins for libraries symrl does not use); only errors are shown."""
    log = logging.getLogger("jax2onnx")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def export_onnx(policy, path, env=None) -> tuple[Path, Path]:
    """Write `policy` as ONNX to `path` (input ``obs`` [B, obs_dim] float32, output ``action``
    [B, act_dim]) and its sidecar beside it (`sidecar`); returns both paths.

    Raises:
        ExportError: jax2onnx is not installed, or could not trace the policy (its message names
            the JAX primitive it stopped at).
    """
    try:
        from jax2onnx import to_onnx
    except ModuleNotFoundError:
        raise ExportError("ONNX export needs jax2onnx and onnxruntime: pip install 'symrl[export]'") from None
    path = Path(path)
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
    path.write_bytes(model.SerializeToString())
    side = path.with_suffix(".json")
    side.write_text(json.dumps(sidecar(policy, env if env is not None else policy.make_env()), indent=2) + "\n")
    return path, side


def sidecar(policy, env) -> dict:
    """What the ONNX file's input and output mean (see the module docstring; docs/deploy.md)."""
    from symrl import __version__

    spec = policy.spec
    blocks, start = [], 0
    for i, b in enumerate(spec.obs):
        blocks.append({"name": b.name, "start": start, "dim": b.dim, "kind": b.kind,
                       **({"flip": list(b.flip)} if b.flip else {}),
                       **({"flip_period": b.flip_period} if b.flip_period else {}),
                       **({"mirror_of": spec.obs[b.to].name} if b.to != i else {}),
                       **({"joints": True} if b.joints else {})})
        start += b.dim
    if spec.side_onehot:
        blocks.append({"name": "side_onehot", "start": start, "dim": 2, "kind": "constant",
                       "value": [1.0, 0.0], "note": "always (1, 0) on the robot (paper §2.5)"})
    stats = policy.obs_stats
    config = policy.run["config"]
    return {
        "format": "symrl-policy/1",
        "symrl_version": __version__,
        "task": policy.task,
        "method": policy.method_name,
        "seed_index": policy.seed_index,
        "iteration": policy.iteration,
        "checkpoint": str(policy.checkpoint),
        "input": {"name": "obs", "shape": ["B", int(start + (2 if spec.side_onehot else 0))], "dtype": "float32",
                  "blocks": blocks},
        "normalizer": {"applied": "inside the model: clip((obs - mean) / std, -clip, clip)",
                       "mean": np.asarray(stats.mean).tolist(), "std": np.asarray(stats.std).tolist(),
                       "clip": float(config.get("obs_clip", 5.0))},
        "output": {"name": "action", "shape": ["B", spec.act_dim], "dtype": "float32", "range": [-1.0, 1.0],
                   "entries": action_entries(policy, env)},
        "control": {"dt_s": float(env.dt), "rate_hz": 1.0 / float(env.dt)},
        "mirror": {**{k: np.asarray(getattr(policy.method.ops, k)).tolist()
                      for k in ("obs_perm", "obs_sign", "act_perm", "act_sign")},
                   "equivariant": policy.method_name in EQUIVARIANT},
    }


def action_entries(policy, env) -> list[dict]:
    """Per action entry: the joint-table row and, for an MJX task, what its actuator does with it:
    ``motor`` (torque = gear · a), ``position`` (a PD target; the env maps a to it, see its
    docstring), with the actuator's ctrlrange, gear and force range."""
    import mujoco

    rows = []
    mj = getattr(env, "mj_model", None)
    for k, j in enumerate(policy.spec.joints):
        row = {"index": k, "joint": j.name, "side": j.side}
        if mj is not None:
            a = mj.actuator(j.name)
            position = int(mj.actuator_biastype[a.id]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
            row.update({"actuator": a.name, "kind": "position" if position else "motor",
                        "ctrlrange": [float(x) for x in mj.actuator_ctrlrange[a.id]],
                        "gear": float(mj.actuator_gear[a.id, 0]),
                        "forcerange": [float(x) for x in mj.actuator_forcerange[a.id]]})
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
    from symrl.symmetry import mirror_act, mirror_obs

    ops = policy.method.ops
    stats = policy.obs_stats
    z = jax.random.normal(jax.random.PRNGKey(seed), (n, ops.obs_dim))
    obs = np.array(stats.mean + jnp.maximum(stats.std, 1e-3) * z, np.float32)
    if policy.spec.side_onehot:
        i, j = ops.onehot
        obs[:, i], obs[:, j] = 1.0, 0.0
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])

    def run(x):
        return session.run(["action"], {"obs": np.asarray(x, np.float32)})[0]

    got = run(obs)
    want = np.asarray(jax.jit(policy.__call__)(obs))
    out = {"observations": n, "onnx_vs_jax": float(np.abs(got - want).max()), "equivariance": None}
    if policy.method_name in EQUIVARIANT if equivariant is None else equivariant:
        mirrored = run(np.asarray(mirror_obs(jnp.asarray(obs), ops)))
        out["equivariance"] = float(np.abs(mirrored - np.asarray(mirror_act(jnp.asarray(got), ops))).max())
    out["passed"] = out["onnx_vs_jax"] <= TOLERANCE and (out["equivariance"] is None
                                                        or out["equivariance"] <= TOLERANCE)
    return out
