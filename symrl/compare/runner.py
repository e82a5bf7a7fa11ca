"""`run_compare`: every method × N seeds on one task, then the paper's metrics, tables and plots.

Each method trains in its own run folder (``<out>/<method>/``, seeds vmapped in one process) with
the trainer's checkpoints, so a killed compare resumes where it stopped: finished methods are
skipped, an interrupted one continues from its last checkpoint.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from symrl.compare.metrics import Curves, summary_table
from symrl.compare.report import write_report

COMPARE_JSON = "compare.json"


def methods_for(spec, methods: Sequence[str]) -> list[str]:
    """The paper leaves `aug` out on asymmetric tasks (§3.3): its mirrored samples are not
    consistent with the true dynamics there."""
    return [m for m in methods if spec.symmetric or m != "aug"]


def load_curves(run_dir: str | Path, seeds: int) -> Curves:
    """Training episode return per seed and iteration from a run folder's metrics.jsonl."""
    from symrl.train.logging import METRICS_JSONL, read_jsonl

    rows = read_jsonl(Path(run_dir) / METRICS_JSONL)
    iters = sorted({r["iteration"] for r in rows})
    index = {it: i for i, it in enumerate(iters)}
    returns = np.full((seeds, len(iters)), np.nan)
    steps = np.zeros(len(iters))
    for r in rows:
        v = r.get("episode_return")
        j = index[r["iteration"]]
        steps[j] = r["env_steps"]
        if v is not None and r["seed"] < seeds:
            returns[r["seed"], j] = v
    return Curves(returns, env_steps=steps, iterations=np.asarray(iters))


def _finished(run_dir: Path, iterations: int) -> bool:
    from symrl.train.loop import SUMMARY_JSON

    p = run_dir / SUMMARY_JSON
    return p.exists() and json.loads(p.read_text()).get("iterations") == iterations


def run_compare(task: str, methods: Sequence[str], *, seeds: int, out_dir: str | Path,
                overrides: Mapping | None = None, seed: int = 0, progress: bool = True,
                command: str | None = None) -> dict:
    """Train `methods` on `task` (or resume them) and write the comparison into `out_dir`.

    Returns a dict with the table rows, the written files and each method's throughput.
    """
    import jax

    from symrl.envs import load
    from symrl.train.checkpoint import CHECKPOINT
    from symrl.train.config import TrainConfig
    from symrl.train.loop import SUMMARY_JSON, run_training

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = load(task)
    methods = methods_for(env.spec, methods)
    curves, throughput, budget = {}, {}, None
    for m in methods:
        config = TrainConfig.from_spec(env.spec, {**(overrides or {}), "method": m})
        budget = config.iterations
        run_dir = out / m
        if not _finished(run_dir, config.iterations):
            run_training(config, env, run_dir, seeds=seeds, seed=seed, resume=(run_dir / CHECKPOINT).exists(),
                         progress=progress, task=task)
        summary = json.loads((run_dir / SUMMARY_JSON).read_text())
        throughput[m] = summary.get("env_steps_per_s")
        curves[m] = load_curves(run_dir, seeds)
    rows = summary_table(curves, budget, task=task)
    files = write_report(rows, {task: curves}, out)
    meta = {
        "task": task, "methods": methods, "seeds": seeds, "seed": seed, "iterations": budget,
        "overrides": dict(overrides or {}), "command": command,
        "env_steps_per_s": throughput, "device": str(jax.devices()[0].device_kind),
        "versions": _versions(), "python": platform.python_version(),
        "files": {k: str(Path(v).name) for k, v in files.items()},
    }
    (out / COMPARE_JSON).write_text(json.dumps(meta, indent=2) + "\n")
    return {"rows": rows, "files": files, "meta": meta}


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for pkg in ("jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "brax", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out
