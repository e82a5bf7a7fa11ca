"""Training throughput: env-steps/s of each method, of brax's PPO on the same env, and the sim-only
ceiling at the same batch, in one process on one card (ARCHITECTURE.md, "Performance method").

- ours: `Trainer.step_seeds` (one jitted iteration: rollout + GAE + epochs x minibatches), timed
  over `--iterations` iterations after a first (compiling) one.
- seeds: the same at `--seeds` vmapped seeds, aggregate env-steps/s (target: >= 3.5x one seed at 5),
  beside the sim-only ceiling at the seeds' total batch (seeds x num_envs): where one seed's batch
  already fills the card, that ceiling, not vmapping, bounds the aggregate.
- scaling (`--scaling-envs N`): ppo at 1 and at `--seeds` seeds of N envs each, with the sim-only
  ceiling at both batches: the vmapped seeds' speed-up where one seed does not fill the card.
- brax: `brax.training.agents.ppo.train` through `symrl.interop.brax.train_ppo` (the same batch,
  num_envs x unroll, minibatches, epochs, network sizes and activation); its own `training/sps` of
  the last of BRAX_EPOCHS training epochs (its first two compile).
- sim-only: bench/sim_throughput.py's scan of env.step with random actions, `unroll` steps.

Usage (repository root):
    python bench/train_throughput.py --task humanoid-run --num-envs 4096 --unroll 32 --out bench/records/train_gpu.md
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402
from records_index import today  # noqa: E402


def bench_ours(task: str, method: str, num_envs: int, unroll: int, iterations: int, seeds: int) -> dict:
    """`method` may carry config overrides: ``sym:fuse_mirror=off`` (comma-free, ``:``-separated)."""
    from symrl.envs import load
    from symrl.train.config import TrainConfig
    from symrl.train.loop import seed_keys
    from symrl.train.trainer import make_train

    from symrl.train.config import parse_set

    name, *sets = method.split(":")
    env = load(task)
    cfg = TrainConfig.from_spec(env.spec, {"method": name, "num_envs": num_envs, "unroll_length": unroll,
                                           **dict(parse_set(x) for x in sets)})
    trainer = make_train(cfg, env)
    state = trainer.init_seeds(seed_keys(0, seeds))
    jax.block_until_ready(state)
    t0 = time.perf_counter()
    state, m = trainer.step_seeds(state)
    jax.block_until_ready(m)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iterations):
        state, m = trainer.step_seeds(state)
    jax.block_until_ready(m)
    dt = time.perf_counter() - t0
    return {"what": f"symrl {method}", "seeds": seeds, "num_envs": num_envs, "unroll": unroll,
            "first_iteration_s": first, "env_steps_per_s": cfg.batch_size * seeds * iterations / dt,
            "s_per_iteration": dt / iterations, "minibatches": cfg.num_minibatches, "epochs": cfg.num_epochs}


# brax's training epochs between evaluations: its first two each compile (measured on CPU with jax
# 0.10: the second recompiles the pmapped epoch under the same signature), so time the later ones.
BRAX_EPOCHS = 4


def bench_brax(task: str, num_envs: int, unroll: int, iterations: int) -> dict:
    import numpy as np

    from symrl.interop.brax import train_ppo

    overrides = {"num_envs": num_envs, "unroll_length": unroll}
    per_update = num_envs * unroll
    sps, cfg = [], None
    t0 = time.perf_counter()
    train_ppo(task, overrides=overrides, num_timesteps=per_update * iterations * BRAX_EPOCHS,
              num_evals=BRAX_EPOCHS + 1, num_eval_envs=128,
              progress_fn=lambda step, m: sps.append(float(m["training/sps"])) if "training/sps" in m else None)
    wall = time.perf_counter() - t0
    from symrl.envs import load
    from symrl.train.config import TrainConfig

    cfg = TrainConfig.from_spec(load(task).spec, overrides)
    return {"what": "brax ppo", "seeds": 1, "num_envs": num_envs, "unroll": unroll, "first_iteration_s": None,
            "env_steps_per_s": sps[-1] if sps else float("nan"),
            "s_per_iteration": per_update / sps[-1] if sps else None,
            "wall_s": wall, "sps_per_epoch": sps, "minibatches": cfg.num_minibatches, "epochs": cfg.num_epochs,
            "note": f"{np.round(sps).tolist()}"}


def markdown(task, rows, ceilings, num_envs, command) -> str:
    """`ceilings`: sim-only results by batch (num_envs -> bench_task's dict); `num_envs`: one seed's
    batch of the headline rows."""
    dev = jax.devices()[0]
    sim = ceilings[num_envs]
    lines = [
        f"Command: `{command}`", "", f"Date: {today()}.", "",
        f"Device: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}; host {platform.machine()}.", "",
        f"Task {task}. Sim-only ceiling at the same batch: **{sim['env_steps_per_s']:,.0f}** env-steps/s "
        f"({sim['num_envs']} envs, {sim['steps']}-step scan, compile {sim['compile_s']:.1f} s).", "",
        "| run | seeds | envs/seed | unroll | env-steps/s | s / iteration | first iteration [s] "
        "| vs sim-only (one seed's batch) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        first = f"{r['first_iteration_s']:.1f}" if r.get("first_iteration_s") else "-"
        spi = f"{r['s_per_iteration']:.3f}" if r.get("s_per_iteration") else "-"
        roof = ceilings.get(r["num_envs"])
        vs = f"{r['env_steps_per_s'] / roof['env_steps_per_s']:.0%}" if roof else "-"
        lines.append(f"| {r['what']} | {r['seeds']} | {r['num_envs']} | {r['unroll']} | {r['env_steps_per_s']:,.0f} | "
                     f"{spi} | {first} | {vs} |")
    by = {(r["what"], r["seeds"], r["num_envs"]): r["env_steps_per_s"] for r in rows}
    ppo = by.get(("symrl ppo", 1, num_envs))
    lines.append("")
    if ppo and ("symrl sym", 1, num_envs) in by:
        lines.append(f"- `sym` time per env-step relative to `ppo`: {ppo / by[('symrl sym', 1, num_envs)]:.2f}x "
                     "(target <= 1.25x)")
    if ppo and ("brax ppo", 1, num_envs) in by:
        lines.append(f"- `ppo` vs brax PPO env-steps/s: {ppo / by[('brax ppo', 1, num_envs)]:.2f}x (target >= 1)")
    if ppo:
        lines.append(f"- `ppo` training / sim-only ceiling: {ppo / sim['env_steps_per_s']:.0%} (target >= 50%)")
    # the vmapped seeds' speed-up at each batch a seed, beside the sim-only ceilings of one seed's and their total batch
    for r in rows:
        one = by.get(("symrl ppo", 1, r["num_envs"]))
        if r["what"] != "symrl ppo" or r["seeds"] == 1 or not one:
            continue
        n, total = r["num_envs"], r["num_envs"] * r["seeds"]
        lines.append(f"- {r['seeds']} vmapped seeds of {n} envs, aggregate: {r['env_steps_per_s'] / one:.2f}x one seed "
                     "(target >= 3.5x at 5)")
        if n in ceilings and total in ceilings:
            top = ceilings[total]["env_steps_per_s"]
            lines.append(f"- sim-only at the {r['seeds']} seeds' total batch ({total} envs): {top:,.0f} env-steps/s, "
                         f"{top / ceilings[n]['env_steps_per_s']:.2f}x one seed's; the vmapped seeds train at "
                         f"{r['env_steps_per_s'] / top:.0%} of it")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="humanoid-run")
    ap.add_argument("--num-envs", type=int, help="envs per seed (default: the task's [train] num_envs)")
    ap.add_argument("--unroll", type=int, help="steps per env per iteration (default: the task's [train])")
    ap.add_argument("--iterations", type=int, default=5, help="timed iterations after the compiling one")
    ap.add_argument("--methods", default="ppo,sym", help="comma-separated; a method may carry overrides, "
                    "e.g. sym:fuse_mirror=off")
    ap.add_argument("--seeds", type=int, default=5, help="also time ppo with this many vmapped seeds (0: skip)")
    ap.add_argument("--no-brax", action="store_true")
    ap.add_argument("--scaling-envs", type=int, metavar="N",
                    help="also time ppo at 1 and --seeds seeds of N envs each, with the sim-only ceiling at both")
    ap.add_argument("--out", help="write the Markdown table here (and the raw rows as .json beside it)")
    args = ap.parse_args(argv)
    from symrl.symmetry import load_spec

    train = load_spec(args.task, warn=False).train
    args.num_envs = args.num_envs or int(train.get("num_envs", 4096))
    args.unroll = args.unroll or int(train.get("unroll_length", 16))
    from sim_throughput import bench_command, bench_task

    ceilings = {args.num_envs: bench_task(args.task, args.num_envs, args.unroll, 3, {})}
    print(f"sim-only: {ceilings[args.num_envs]['env_steps_per_s']:,.0f} env-steps/s", flush=True)
    command = bench_command("train_throughput.py", argv, args.out)

    def save():  # after every row: what finished survives a failure or a kill of what follows
        if args.out:
            Path(args.out).write_text(markdown(args.task, rows, ceilings, args.num_envs, command.strip()))
            dev = jax.devices()[0]
            Path(args.out).with_suffix(".json").write_text(json.dumps(
                {"command": command.strip(), "device": getattr(dev, "device_kind", dev.platform), "date": today(),
                 "sim": ceilings[args.num_envs], "ceilings": ceilings, "rows": rows}, indent=2, default=str))

    # one seed of each method, brax, then the vmapped seeds (and those of --scaling-envs): a kill loses the last
    per_seed = [args.num_envs] + ([args.scaling_envs] if args.scaling_envs else [])
    runs = [(m, 1, args.num_envs) for m in args.methods.split(",") if m] \
        + ([("brax", 1, args.num_envs)] if not args.no_brax else []) \
        + ([("ppo", args.seeds, args.num_envs)] if args.seeds > 1 else []) \
        + ([("ppo", 1, args.scaling_envs), ("ppo", args.seeds, args.scaling_envs)]
           if args.scaling_envs and args.seeds > 1 else [])
    rows = []
    for m, seeds, num_envs in runs:
        try:
            rows.append(bench_brax(args.task, num_envs, args.unroll, args.iterations) if m == "brax" else
                        bench_ours(args.task, m, num_envs, args.unroll, args.iterations, seeds))
            print(rows[-1], flush=True)
        except Exception as e:  # one run's failure (ours or the peer's) must not lose the others' rows
            print(f"{m} ({seeds} seeds of {num_envs} envs) failed: {type(e).__name__}: {e}", flush=True)
        save()
    # last: the sim-only ceilings of the vmapped seeds' rows (their total batch, and one seed's where not yet timed)
    if args.seeds > 1:
        for n in sorted({b for n in per_seed for b in (n, n * args.seeds)} - set(ceilings)):
            try:
                ceilings[n] = bench_task(args.task, n, args.unroll, 3, {})
                print(f"sim-only at {n} envs: {ceilings[n]['env_steps_per_s']:,.0f} env-steps/s", flush=True)
            except Exception as e:  # e.g. out of memory at the larger batch
                print(f"sim-only at {n} envs failed: {type(e).__name__}: {e}", flush=True)
            save()
    print(markdown(args.task, rows, ceilings, args.num_envs, command.strip()))


if __name__ == "__main__":
    main()
