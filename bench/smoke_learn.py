"""Smoke learning check: a short ppo run per task on this machine, and whether its return rises.

    python bench/smoke_learn.py --tasks cg-humanoid-run,a1-locomotion --iterations 30 --out bench/records/learn_cpu.md

Each task trains `--iterations` iterations of ppo at `--num-envs` envs x its spec's unroll length
(one seed, the task's other [train] defaults). The table reports the mean per-step reward of the
rollouts (every env step counts, whether or not an episode ended in it) over the first and the last
`WINDOW` iterations, and says the reward rises where the difference exceeds twice its standard
error (the iterations' spread within each window). Beside it: the mean return of the episodes that
ended in the first and the last three iterations that had any, the deterministic evaluation at the
end, and the time. A smoke check says the task, its reward and the trainer fit together, not how
well a method learns: the paper-scale runs are bench/gpu_queue.toml's.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from records_index import today

WINDOW = 5
"""Iterations averaged at the start and at the end of a run."""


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
    rows = read_metrics(out / "metrics.csv")
    ended = [r["episode_return"] for r in rows if r["episode_return"] is not None]
    step = np.array([r["reward"] for r in rows], dtype=np.float64)
    a, b = step[:WINDOW], step[-WINDOW:]
    se = float(np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)))
    return {"task": task, "iterations": iterations, "num_envs": num_envs, "unroll": cfg.unroll_length,
            "step_first": float(a.mean()), "step_last": float(b.mean()), "se": se,
            "rises": float(b.mean() - a.mean()) > 2 * se,
            "first": float(np.mean(ended[:3])) if ended else float("nan"),
            "last": float(np.mean(ended[-3:])) if ended else float("nan"), "ended": len(ended),
            "eval": float(res.eval_return[0]), "seconds": seconds, "curve": step.tolist()}


def markdown(rows: list[dict], command: str) -> str:
    import jax

    lines = [f"Command: `{command}`", "", f"Date: {today()}.", "",
             f"Device: {jax.devices()[0].platform}, host {platform.processor() or platform.machine()}, "
             f"jax {jax.__version__}. ppo, one seed. Reward per step: the mean over every env step of an "
             f"iteration's rollout, averaged over the first and the last {WINDOW} iterations; it rises where the "
             "difference exceeds twice its standard error (± shown). Episode return: the mean return of the episodes "
             "that ended in the first and the last three iterations with any (n/a: none ended); eval: the "
             "deterministic evaluation after the last iteration.", "",
             f"| task | envs x steps | iterations | reward/step, first {WINDOW} | reward/step, last {WINDOW} | rises | "
             "iterations with an ended episode | episode return, first 3 | last 3 | eval return | time [s] |",
             "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|"]

    def num(x):
        return "n/a" if np.isnan(x) else f"{x:.1f}"

    for r in rows:
        lines.append(f"| {r['task']} | {r['num_envs']} x {r['unroll']} | {r['iterations']} | {r['step_first']:.4f} | "
                     f"{r['step_last']:.4f} ± {r['se']:.4f} | {'yes' if r['rises'] else 'no'} | {r['ended']} | "
                     f"{num(r['first'])} | {num(r['last'])} | {r['eval']:.1f} | {r['seconds']:.0f} |")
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
            r = rows[-1]
            print(f"{t}: reward/step {r['step_first']:.4f} -> {r['step_last']:.4f} (± {r['se']:.4f}); per "
                  f"iteration {[round(x, 4) for x in r['curve']]}", flush=True)
    text = markdown(rows, bench_command("smoke_learn.py", argv, args.out).strip())
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
