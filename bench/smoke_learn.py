"""Smoke learning check: a short ppo run per task on this machine, and whether its return rises.

    python bench/smoke_learn.py --tasks cg-humanoid-run,a1-locomotion --iterations 30 --out bench/learn_cpu.md

Each task trains `--iterations` iterations of ppo at `--num-envs` envs x its spec's unroll length
(one seed, the task's other [train] defaults) and the table reports the mean episode return of the
first three and of the last three iterations, the deterministic evaluation at the end, and the
time. A smoke check says the task, its reward and the trainer fit together, not how well a method
learns: the paper-scale runs are bench/gpu_queue.toml's.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def smoke(task: str, iterations: int, num_envs: int, out: Path) -> dict:
    import symrl.envs as envs
    from symrl.train.config import TrainConfig
    from symrl.train.logging import read_metrics
    from symrl.train.loop import run_training

    env = envs.load(task)
    cfg = TrainConfig.from_spec(env.spec, {"method": "ppo", "num_envs": num_envs, "iterations": iterations})
    t0 = time.perf_counter()
    res = run_training(cfg, env, out, progress=False)
    seconds = time.perf_counter() - t0
    ret = [r["episode_return"] for r in read_metrics(out / "metrics.csv")]
    ended = [r for r in ret if r is not None]
    first, last = float(np.mean(ended[:3])), float(np.mean(ended[-3:]))
    return {"task": task, "iterations": iterations, "num_envs": num_envs, "unroll": cfg.unroll_length,
            "first": first, "last": last, "eval": float(res.eval_return[0]), "seconds": seconds,
            "rises": last > first, "curve": ended}


def markdown(rows: list[dict], command: str) -> str:
    import jax

    lines = [f"Command: `{command}`", "",
             f"Device: {jax.devices()[0].platform}, host {platform.processor() or platform.machine()}, "
             f"jax {jax.__version__}. ppo, one seed. An iteration's return is the mean return of the episodes "
             "that ended in it (the last one while none ends: an A1 that stays up runs 1000-step episodes); the "
             "eval return is the deterministic evaluation after the last iteration.", "",
             "| task | envs x steps | iterations | return, iterations 1-3 | return, last 3 | eval return | rises | "
             "time [s] |", "|---|---:|---:|---:|---:|---:|---|---:|"]
    for r in rows:
        lines.append(f"| {r['task']} | {r['num_envs']} x {r['unroll']} | {r['iterations']} | {r['first']:.1f} | "
                     f"{r['last']:.1f} | {r['eval']:.1f} | {'yes' if r['rises'] else 'no'} | {r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", required=True, help="comma-separated registry names")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--out", help="also write the Markdown table to this file")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from sim_throughput import bench_command

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for t in args.tasks.split(","):
            rows.append(smoke(t, args.iterations, args.num_envs, Path(tmp) / t))
            print(f"{t}: {rows[-1]['first']:.1f} -> {rows[-1]['last']:.1f}; per iteration "
                  f"{[round(r) for r in rows[-1]['curve']]}", flush=True)
    text = markdown(rows, bench_command("smoke_learn.py", argv, args.out).strip())
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
