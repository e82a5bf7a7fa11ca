"""Training throughput of every method on toy-reach on this machine's CPU.

    PYTHONPATH=. python bench/toy_cpu.py [--iterations 20] [--repeats 3] [--out bench/records/toy_cpu.md]

For each XLA flag set (XLA's defaults, and the faster-compiling ``--xla_cpu_use_fusion_emitters=false``
that tests/conftest.py uses) a fresh process builds every method's trainer with toy-reach's default
config (tasks/toy-reach.toml) and compiles one training iteration each (timed separately: wall and
CPU seconds). It then runs `--repeats` rounds; each round times `--iterations` iterations of every
method in turn (interleaved, so a fluctuating background load hits all methods alike) and the
fastest round is kept. The ceiling, sim-only env steps/s of the same vmapped env with the same
auto-reset and batch, is measured the same way ("sim"). Writes a Markdown report.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from records_index import RECORDS, today

METHODS = ("ppo", "aug", "emlp", "marl", "sym")
FLAG_SETS = {"default": "", "fast-compile": "--xla_cpu_use_fusion_emitters=false"}


NOTES = """## Reading the numbers

- The env is not the bottleneck: the sim-only ceiling is ~30-60x the training throughput, so on
  CPU the networks and the update dominate an iteration.
- `sym` and `marl` evaluate the base policy at s and M_s s and the critic V_sym at both as well
  (Figure 2 of the paper), so every forward and backward pass of the networks runs twice on half-
  size outputs: ~1.5-1.9x ppo's time per step here. `emlp` (Reynolds average, two passes) costs
  the same for the same reason; `aug` doubles the minibatch instead of the passes.
- Feeding s and M_s s as one doubled batch instead of two calls was measured slower on this CPU
  (129 vs 97 ms per sym iteration, interleaved A/B under the same load), so the methods make two calls.
- `--xla_cpu_use_fusion_emitters=false` compiles ~30% faster but runs ~1.5-2x slower on these
  programs; the tests keep XLA's defaults.
- With the machine shared, wall times vary by up to 2x between runs; compare rows of one table only.
"""


def _build(method: str):
    """(compiled step, initial state, compile wall s, compile CPU s, batch) for a method, or for
    "sim": the same vmapped env steps with the same auto-reset, no policy and no learning."""
    import jax
    import jax.numpy as jnp

    from symrl.envs import load
    from symrl.train.config import TrainConfig
    from symrl.train.rollout import env_step, reset_envs
    from symrl.train.trainer import make_train

    env = load("toy-reach")
    cfg = TrainConfig.from_spec(env.spec, {"method": "ppo" if method == "sim" else method})
    if method == "sim":
        state = (reset_envs(env, jax.random.PRNGKey(0), cfg.num_envs), jax.random.PRNGKey(1))
        action = jnp.zeros((cfg.num_envs, env.action_size))

        def fn(state):
            carry, key = state
            key, sub = jax.random.split(key)

            def body(c, k):
                return env_step(env, c, action, k, env.episode_length)[0], None

            return jax.lax.scan(body, carry, jax.random.split(sub, cfg.unroll_length))[0], key
    else:
        tr = make_train(cfg, env)
        state = tr.init(jax.random.PRNGKey(0))
        fn = lambda s: tr._step(s)[0]  # noqa: E731
    w0, c0 = time.perf_counter(), time.process_time()
    step = jax.jit(fn).lower(state).compile()
    return step, state, time.perf_counter() - w0, time.process_time() - c0, cfg


def _worker(iterations: int, repeats: int) -> list[dict]:
    """All methods in one process; timing rounds interleave the methods so that a fluctuating
    background load affects them alike. Keeps each method's fastest round (wall) and its CPU time."""
    import jax

    names = ("sim",) + METHODS
    built = {m: _build(m) for m in names}
    states = {m: jax.block_until_ready(built[m][0](built[m][1])) for m in names}  # warm up
    wall = {m: float("inf") for m in names}
    cpu = {m: float("inf") for m in names}
    for _ in range(repeats):
        for m in names:
            step, state = built[m][0], states[m]
            w0, c0 = time.perf_counter(), time.process_time()
            for _ in range(iterations):
                state = step(state)
            jax.block_until_ready(state)
            wall[m] = min(wall[m], time.perf_counter() - w0)
            cpu[m] = min(cpu[m], time.process_time() - c0)
            states[m] = state
    rows = []
    for m in names:
        cfg = built[m][4]
        rows.append({"method": m, "compile_wall_s": built[m][2], "compile_cpu_s": built[m][3],
                     "iteration_s": wall[m] / iterations, "iteration_cpu_s": cpu[m] / iterations,
                     "env_steps_per_s": cfg.batch_size * iterations / wall[m], "batch": cfg.batch_size,
                     "num_envs": cfg.num_envs, "unroll_length": cfg.unroll_length})
    return rows


def _learn_worker(task: str) -> list[dict]:
    """Every method trained with the task's default config from seed 0: wall time including
    compilation, and the final deterministic evaluation return."""
    import jax

    from symrl.envs import load
    from symrl.train.config import TrainConfig
    from symrl.train.trainer import make_train

    rows = []
    for method in METHODS:
        env = load(task)
        t0 = time.perf_counter()
        tr = make_train(TrainConfig.from_spec(env.spec, {"method": method}), env)
        state = tr.init(jax.random.PRNGKey(0))
        for _ in range(tr.config.iterations):
            state, metrics = tr.step(state)
        ret, _ = tr.evaluate(state, jax.random.PRNGKey(123))
        rows.append({"task": task, "method": method, "wall_s": time.perf_counter() - t0,
                     "iterations": tr.config.iterations, "env_steps": tr.config.iterations * tr.config.batch_size,
                     "eval_return": float(ret)})
    return rows


def _machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import jax

    return (f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, jax {jax.__version__}")


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=f"{RECORDS}/toy_cpu.md")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--learn-worker", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.learn_worker:
        print(json.dumps(_learn_worker(args.learn_worker)))
        return 0
    if args.worker:
        print(json.dumps(_worker(args.iterations, args.repeats)))
        return 0

    results: dict[str, dict[str, dict]] = {}
    load_before = os.getloadavg()
    for flags_name, flags in FLAG_SETS.items():
        results[flags_name] = {}
        env = {**os.environ, "XLA_FLAGS": flags}
        out = subprocess.run([sys.executable, __file__, "--worker", "--iterations", str(args.iterations),
                              "--repeats", str(args.repeats)], env=env, capture_output=True, text=True, check=True)
        for row in json.loads(out.stdout.strip().splitlines()[-1]):
            results[flags_name][row["method"]] = row
            print(flags_name, json.dumps(row), flush=True)
    learning = []
    for task in ("toy-reach", "toy-reach-asym"):
        out = subprocess.run([sys.executable, __file__, "--learn-worker", task], env={**os.environ, "XLA_FLAGS": ""},
                             capture_output=True, text=True, check=True)
        learning += json.loads(out.stdout.strip().splitlines()[-1])
        print(json.dumps(learning[-5:]), flush=True)
    load_after = os.getloadavg()

    first = results["default"]["ppo"]
    lines = [
        "# toy-reach training throughput on CPU",
        "",
        "Command (from the repository root):",
        "",
        "```bash",
        f"PYTHONPATH=. python bench/toy_cpu.py --iterations {args.iterations} --repeats {args.repeats}",
        "```",
        "",
        f"Date: {today()}.",
        "",
        f"Machine: {_machine()}. Load average before/after: {load_before[0]:.1f} / {load_after[0]:.1f} "
        "(the machine was shared with other jobs; throughput is the fastest of the repeats).",
        "",
        f"Config: tasks/toy-reach.toml defaults: {first['num_envs']} envs × {first['unroll_length']} steps = "
        f"{first['batch']} env steps per iteration, 5 epochs × 4 minibatches, actor/critic [64, 64] ELU. "
        "One iteration = rollout + GAE + update, one jitted call. `sim` is the ceiling: the same vmapped "
        "env steps with the same auto-reset and no policy or learning.",
        "",
    ]
    for flags_name, flags in FLAG_SETS.items():
        res = results[flags_name]
        ppo_t = res["ppo"]["iteration_s"]
        lines += [f"## XLA flags: {flags_name} (`{flags or 'none'}`)", "",
                  "| method | compile wall (s) | compile CPU (s) | ms / iteration (wall) | ms / iteration (CPU) "
                  "| env-steps/s | time per step vs ppo |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for method in ("sim",) + METHODS:
            r = res[method]
            rel = "-" if method == "sim" else f"{r['iteration_s'] / ppo_t:.2f}×"
            lines.append(f"| {method} | {r['compile_wall_s']:.1f} | {r['compile_cpu_s']:.1f} | "
                         f"{1e3 * r['iteration_s']:.1f} | {1e3 * r['iteration_cpu_s']:.1f} | "
                         f"{r['env_steps_per_s']:,.0f} | {rel} |")
        lines.append("")
    lines += ["## Learning: every method with the default config, seed 0, XLA defaults", "",
              "Wall time from `make_train` to the last iteration, compilation included, and the final "
              "deterministic evaluation return (16 episodes). Reference returns on toy-reach: uniform random "
              "actions about -78, the scripted IK reacher about +27.", "",
              "| task | method | iterations | env steps | wall (s) | eval return |", "|---|---|---:|---:|---:|---:|"]
    for r in learning:
        lines.append(f"| {r['task']} | {r['method']} | {r['iterations']} | {r['env_steps']:,} | {r['wall_s']:.0f} | "
                     f"{r['eval_return']:.1f} |")
    lines.append("")
    lines.append(NOTES)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
