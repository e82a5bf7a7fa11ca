"""Sim-only throughput of the MJX tasks: env-steps/s of a jitted, vmapped N-step scan of env.step.

This is the ceiling for training env-steps/s at the same batch (ARCHITECTURE.md, "Performance
method"). Actions are uniform in [-1, 1], drawn inside the scan; an env whose episode ends is put
back to its initial state (a `where`, as brax's AutoResetWrapper does), so long scans stay on
valid states. Compile time is measured separately (lower + compile), then the compiled scan runs
``--repeats`` times; the best run is reported.

Usage (from the repository root):
    python bench/sim_throughput.py --num-envs 64 --steps 100 --out bench/records/sim_cpu.md
    python bench/sim_throughput.py --num-envs 4096 --tasks humanoid-run,quadruped-locomotion
    python bench/sim_throughput.py --env contacts=body --tasks humanoid-run
"""

from __future__ import annotations

import argparse
import platform
import shlex
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from records_index import RECORDS, today  # noqa: E402

TASKS = ("humanoid-run", "humanoid-backflip", "quadruped-locomotion", "quadruped-handstand")


def _value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def bench_task(task: str, num_envs: int, steps: int, repeats: int, overrides: dict) -> dict:
    from symrl.envs import load

    env = load(task, **overrides)
    n_act = env.action_size

    def run(state, first, key):
        def one(carry, _):
            s, k = carry
            k, k_a = jax.random.split(k)
            a = jax.random.uniform(k_a, (num_envs, n_act), minval=-1.0, maxval=1.0)
            s = jax.vmap(env.step)(s, a)
            done = s.done > 0.5
            s = jax.tree.map(lambda f, x: jnp.where(done.reshape(done.shape + (1,) * (x.ndim - 1)), f, x), first, s)
            return (s, k), jnp.mean(done)
        (state, _), done_frac = jax.lax.scan(one, (state, key), None, length=steps)
        return state, jnp.mean(done_frac)

    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    first = jax.jit(jax.vmap(env.reset))(keys)
    jax.block_until_ready(first)
    t0 = time.perf_counter()
    compiled = jax.jit(run).lower(first, first, jax.random.PRNGKey(1)).compile()
    compile_s = time.perf_counter() - t0
    state, best, done_frac = first, float("inf"), 0.0
    for r in range(repeats):
        t0 = time.perf_counter()
        state, done_frac = compiled(state, first, jax.random.PRNGKey(2 + r))
        jax.block_until_ready(state)
        best = min(best, time.perf_counter() - t0)
    sps = num_envs * steps / best
    return {"task": task, "num_envs": num_envs, "steps": steps, "compile_s": compile_s, "run_s": best,
            "env_steps_per_s": sps, "physics_steps_per_s": sps * getattr(getattr(env, "params", None), "n_frames", 1),
            "n_frames": getattr(getattr(env, "params", None), "n_frames", 1), "done_frac": float(done_frac)}


def markdown(rows: list[dict], command: str) -> str:
    import mujoco

    dev = jax.devices()[0]
    lines = [
        f"Command: `{command}`",
        "",
        f"Date: {today()}.",
        "",
        f"Device: {dev.platform} ({getattr(dev, 'device_kind', '')}), {jax.device_count()} device(s); host "
        f"{platform.processor() or platform.machine()}, jax {jax.__version__}, mujoco {mujoco.__version__}.",
        "",
        "| task | envs | scan steps | compile [s] | run [s] | env-steps/s | physics steps/s | ended / step |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['task']} | {r['num_envs']} | {r['steps']} | {r['compile_s']:.1f} | {r['run_s']:.3f} | "
                     f"{r['env_steps_per_s']:,.0f} | {r['physics_steps_per_s']:,.0f} (×{r['n_frames']}) | "
                     f"{r['done_frac']:.3f} |")
    return "\n".join(lines) + "\n"


def bench_command(script: str, argv, out: str | None) -> str:
    """The command line that regenerates a report, with `out` shown as ``bench/records/<name>``: gpu_run.sh
    writes under the GPU machine's $OUT and `bench/gpu_queue.py unpack` puts the file in bench/records/."""
    given = list(argv if argv is not None else sys.argv[1:])
    if out and out in given:
        given[given.index(out)] = f"{RECORDS}/{Path(out).name}"
    return f"python bench/{script} " + shlex.join(given)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100, help="env steps per scan")
    ap.add_argument("--tasks", default=",".join(TASKS), help="comma-separated registry names")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of the compiled scan (best is kept)")
    ap.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="env parameter override")
    ap.add_argument("--out", help="also write the Markdown table to this file")
    args = ap.parse_args(argv)
    overrides = dict(kv.split("=", 1) for kv in args.env)
    overrides = {k: _value(v) for k, v in overrides.items()}
    rows = []
    for task in [t for t in args.tasks.split(",") if t]:
        row = bench_task(task, args.num_envs, args.steps, args.repeats, overrides)
        print(f"{task}: {row['env_steps_per_s']:,.0f} env-steps/s, compile {row['compile_s']:.1f} s", flush=True)
        rows.append(row)
    text = markdown(rows, bench_command("sim_throughput.py", argv, args.out))
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
