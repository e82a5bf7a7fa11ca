"""Seconds per training iteration of each task and method at a number of vmapped seeds: the record
bench/gpu_queue.py sizes a task's training entries from (how many seeds fit one command).

Each (task, method) pair compiles one jitted iteration (`Trainer.step_seeds`, bench/train_throughput.py's
`bench_ours`), runs it once, then times `--iterations` more. Rows are appended to `--out` (JSON) as they
finish, keyed by the XLA_FLAGS the process ran under, so one file holds both a default and a
`--xla_gpu_deterministic_ops=true` measurement (two processes: XLA reads its flags once) and the
Markdown beside it (same name, .md) shows them side by side.

Usage (repository root):
    python bench/iteration_time.py --tasks op3-locomotion,a1-locomotion --methods ppo,sym --seeds 3 \\
        --out bench/records/iteration_gpu.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from records_index import RECORDS, today  # noqa: E402

_GIVEN = os.environ.get("XLA_FLAGS", "")  # before `import symrl` adds its CPU flag

from symrl import XLA_CPU_SCHEDULER_FLAG  # noqa: E402

DETERMINISTIC = "--xla_gpu_deterministic_ops=true"
# as given, without symrl's CPU flag, which a parent that imported symrl (gpu_queue.py) passes on: it changes
# nothing on a GPU and is no part of the command a user types
FLAGS = " ".join(f for f in _GIVEN.split() if not f.startswith(XLA_CPU_SCHEDULER_FLAG))


def flags_key() -> str:
    """'deterministic' where XLA's deterministic GPU ops are on, else 'default'."""
    return "deterministic" if DETERMINISTIC in FLAGS else "default"


def load(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {"rows": []}


def markdown(record: dict) -> str:
    """The rows as one table a (task, method, seeds), both flag settings side by side."""
    by: dict[tuple, dict] = {}
    for r in record["rows"]:
        card = r.get("device", record.get("device", "?"))
        by.setdefault((r["task"], r["method"], r["seeds"], card), {})[r["flags"]] = r
    lines = [f"Commands: {'; '.join(f'`{c}`' for c in record.get('commands', []))}", "",
             *([f"Date: {record['date']} (the last run).", ""] if record.get("date") else []),
             f"Last run: {record.get('device', '?')}; jax {record.get('jax', '?')}. Each row names its card.", "",
             "| task | method | seeds | card | envs/seed | s / iteration (default) | s / iteration (deterministic) "
             "| deterministic cost | env-steps/s (deterministic) | first iteration [s] |",
             "|---|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for (task, method, seeds, card), f in sorted(by.items()):
        d, x = f.get("default"), f.get("deterministic")
        r = x or d
        cell = lambda row, fmt: fmt.format(row) if row else "-"  # noqa: E731
        cost = f"{x['s_per_iteration'] / d['s_per_iteration'] - 1:+.1%}" if d and x else "-"
        lines.append(f"| {task} | {method} | {seeds} | {card} | {r['num_envs']} | "
                     f"{cell(d and d['s_per_iteration'], '{:.3f}')} | {cell(x and x['s_per_iteration'], '{:.3f}')} | "
                     f"{cost} | {cell(x and x['env_steps_per_s'], '{:,.0f}')} | {r['first_iteration_s']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", required=True, help="comma-separated task names")
    ap.add_argument("--methods", default="ppo,sym", help="comma-separated")
    ap.add_argument("--seeds", type=int, default=3, help="vmapped seeds")
    ap.add_argument("--iterations", type=int, default=10, help="timed iterations after the compiling one")
    ap.add_argument("--out", required=True, help="the JSON record (rows are added; a .md table is written beside it)")
    args = ap.parse_args(argv)
    import jax

    from symrl.symmetry import load_spec
    from train_throughput import bench_ours

    out = Path(args.out)
    record = load(out)
    dev = jax.devices()[0]
    record.update(device=getattr(dev, "device_kind", dev.platform), jax=jax.__version__, host=platform.machine(),
                  date=today())
    given = [a if a != args.out else f"{RECORDS}/{out.name}" for a in (argv if argv is not None else sys.argv[1:])]
    command = (f"XLA_FLAGS={FLAGS} " if FLAGS else "") + " ".join(["python", "bench/" + Path(__file__).name, *given])
    record["commands"] = [c for c in record.get("commands", []) if c != command] + [command]
    for task in args.tasks.split(","):
        train = load_spec(task, warn=False).train
        num_envs, unroll = int(train.get("num_envs", 4096)), int(train.get("unroll_length", 16))
        for method in args.methods.split(","):
            try:
                r = bench_ours(task, method, num_envs, unroll, args.iterations, args.seeds)
            except Exception as e:  # one failure must not lose the other rows
                print(f"{task} {method} failed: {type(e).__name__}: {e}", flush=True)
                continue
            r.update(task=task, method=method, flags=flags_key(), device=record["device"])
            key = (task, method, args.seeds, r["flags"], r["device"])
            record["rows"] = [x for x in record["rows"] if (x["task"], x["method"], x["seeds"], x["flags"],
                                                            x.get("device")) != key] + [r]
            print(f"{task} {method} {args.seeds} seeds [{r['flags']}]: {r['s_per_iteration']:.3f} s/iteration, "
                  f"first {r['first_iteration_s']:.1f} s", flush=True)
            out.write_text(json.dumps(record, indent=2))
            out.with_suffix(".md").write_text(markdown(record))
    print(markdown(record))


if __name__ == "__main__":
    main()
