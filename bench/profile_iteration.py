"""Where one training iteration's device time goes: a `jax.profiler` trace of a few iterations of
`Trainer.step_seeds`, summarised as a table of the trainer's named scopes.

The trainer marks its parts with `jax.named_scope` (rollout: policy, env_step, reset, bookkeeping;
gae; update; obs_stats). Each XLA op that the trace records is assigned the first of those scopes
in its HLO instruction's ``op_name`` (read from the compiled module's text), and its durations are
summed. Wall time per iteration is timed without the profiler, over iterations dispatched back to
back (as `bench/train_throughput.py` times them); "not on the device" is the wall time minus the
traced device time: launches, host work and idle gaps.

Usage (repository root; on a GPU machine the device plane's "XLA Ops" line is read, on CPU the host
threads' ops, which may overlap):
    python bench/profile_iteration.py --task humanoid-run --methods ppo,sym \\
        --out bench/records/profile_gpu_humanoid-run.md
On a GPU, XLA groups ops into command buffers, which the trace does not break down: the table then says so,
and `XLA_FLAGS=--xla_gpu_enable_command_buffer=` gives every op its part.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import jax  # noqa: E402
from records_index import today  # noqa: E402

# the trainer's scopes, most specific first (an op inside rollout/reset counts as reset)
SCOPES = ("policy", "env_step", "reset", "rollout", "gae", "update", "obs_stats")
# how a GPU trace names the ops XLA grouped into a CUDA command buffer, and the flag that turns them off
COMMAND_BUFFER = "command_buffer_"
NO_COMMAND_BUFFERS = "--xla_gpu_enable_command_buffer="


def scope_of(op_name: str) -> str:
    """The scope of an HLO op_name such as ``jit(_step)/vmap(rollout)/while/body/policy/MLP/dot_general``
    (a transform wraps a scope's name: ``vmap(rollout)``, ``transpose(jvp(update))``)."""
    parts = {re.sub(r"^(?:\w+\()+|\)+$", "", p) for p in op_name.split("/")}
    for s in SCOPES:
        if s in parts:
            return "rollout/" + s if s in ("policy", "env_step", "reset") else s
    return "other"


def instruction_scopes(hlo_text: str) -> dict[str, str]:
    """HLO instruction name -> scope, from the ``metadata={op_name="..."}`` of each instruction of a
    compiled module's text; a fusion takes the scope of the ops fused into it (the most common)."""
    scopes: dict[str, str] = {}
    fused: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    comp = None
    for line in hlo_text.splitlines():
        head = re.match(r"^\s*(?:ENTRY\s+)?%?([\w.\-]+)\s.*\{\s*$", line)
        if head and "=" not in line.split("{")[0]:
            comp = head.group(1)
            continue
        m = re.match(r"^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=", line)
        if not m:
            continue
        name = m.group(1)
        op = re.search(r'op_name="([^"]*)"', line)
        s = scope_of(op.group(1)) if op else "other"
        scopes[name] = s
        if comp is not None:
            fused[comp][s] += 1
        call = re.search(r"calls=%?([\w.\-]+)", line)
        if call and s == "other" and fused.get(call.group(1)):
            counts = fused[call.group(1)]
            scopes[name] = max(counts, key=counts.get)
    return scopes


def device_op_events(xplane: str):
    """(op name, duration in s) of every XLA op the trace at `xplane` recorded on the device
    (`op_events` of its planes)."""
    from jax.profiler import ProfileData

    return op_events(ProfileData.from_file(xplane).planes)


def op_events(planes) -> list[tuple[str, float]]:
    """(op name, duration in s) of the XLA ops in a trace's planes. GPU: a device plane's "XLA Ops"
    line where the profiler derived one; else (newer profilers leave the derived lines to the viewer)
    the kernels of its stream lines that name their HLO op (stat ``hlo_op``), a fusion's kernels
    summed under its name. CPU: the host threads' events that name an HLO op."""
    planes = list(planes)
    gpu = [p for p in planes if p.name.startswith("/device:")]
    out = []
    for plane in gpu or [p for p in planes if p.name == "/host:CPU"]:
        lines = list(plane.lines)
        derived = [ln for ln in lines if ln.name == "XLA Ops"]
        for line in derived or lines:
            for ev in line.events:
                stats = dict(ev.stats)
                if derived or "hlo_op" in stats:
                    out.append((str(stats.get("hlo_op", ev.name)), ev.duration_ns / 1e9))
    return out


def describe_planes(planes) -> str:
    """The trace's planes and their lines, for a trace in which `op_events` found nothing."""
    return "; ".join(f"{p.name}: {', '.join(sorted({ln.name for ln in p.lines})) or 'no lines'}" for p in planes)


def profile(task: str, method: str, iterations: int, num_envs: int | None) -> dict:
    from symrl.envs import load
    from symrl.train.config import TrainConfig
    from symrl.train.loop import seed_keys
    from symrl.train.trainer import make_train

    env = load(task)
    over = {"method": method, **({"num_envs": num_envs} if num_envs else {})}
    cfg = TrainConfig.from_spec(env.spec, over)
    trainer = make_train(cfg, env)
    state = trainer.init_seeds(seed_keys(0, 1))
    compiled = trainer.step_seeds.lower(state).compile()
    scopes = instruction_scopes(compiled.as_text())
    for _ in range(2):  # compile and warm
        state, m = trainer.step_seeds(state)
    jax.block_until_ready(m)
    t0 = time.perf_counter()
    for _ in range(iterations):
        state, m = trainer.step_seeds(state)
    jax.block_until_ready(m)
    wall = (time.perf_counter() - t0) / iterations
    trace_dir = tempfile.mkdtemp(prefix="symrl-trace-")
    with jax.profiler.trace(trace_dir):
        for _ in range(iterations):
            state, m = trainer.step_seeds(state)
        jax.block_until_ready(m)
    xplane = sorted(glob.glob(f"{trace_dir}/**/*.xplane.pb", recursive=True))[-1]
    events = device_op_events(xplane)
    if not events:
        from jax.profiler import ProfileData

        raise SystemExit(f"profile_iteration: {method}: the trace {xplane} holds no XLA op this reader knows "
                         f"(planes and lines: {describe_planes(ProfileData.from_file(xplane).planes)[:2000]})")
    by_scope, by_op = defaultdict(float), defaultdict(float)
    for op, dt in events:
        by_scope[scopes.get(op, "other")] += dt / iterations
        by_op[op] += dt / iterations
    top = sorted(by_op.items(), key=lambda kv: -kv[1])[:8]
    return {"method": method, "num_envs": cfg.num_envs, "unroll": cfg.unroll_length, "wall_s": wall,
            "scopes": dict(by_scope), "top": [(op, scopes.get(op, "other"), t) for op, t in top]}


def markdown(task: str, rows: list[dict], command: str) -> str:
    dev = jax.devices()[0]
    order = ["rollout/env_step", "rollout/reset", "rollout/policy", "rollout", "gae", "update", "obs_stats", "other"]
    lines = [f"Command: `{command}`", "", f"Date: {today()}.", "",
             f"Device: {getattr(dev, 'device_kind', dev.platform)}; jax {jax.__version__}. Task {task}, one seed, "
             f"{rows[0]['num_envs']} envs x {rows[0]['unroll']} steps an iteration. Milliseconds per iteration "
             "(share of the wall time).", "",
             "| part | " + " | ".join(r["method"] for r in rows) + " |",
             "|---|" + "---:|" * len(rows)]
    label = {"rollout": "rollout, the rest (carry, transitions)", "other": "other (outside the scopes)"}
    for s in order:
        cells = [f"{1e3 * r['scopes'].get(s, 0.0):.1f} ({r['scopes'].get(s, 0.0) / r['wall_s']:.0%})" for r in rows]
        lines.append(f"| {label.get(s, s)} | " + " | ".join(cells) + " |")
    dev_t = [sum(r["scopes"].values()) for r in rows]
    lines.append("| **on the device** | " + " | ".join(f"**{1e3 * d:.1f}** ({d / r['wall_s']:.0%})"
                                                      for d, r in zip(dev_t, rows)) + " |")
    lines.append("| not on the device (launches, host, gaps) | " + " | ".join(
        f"{1e3 * max(r['wall_s'] - d, 0.0):.1f} ({max(r['wall_s'] - d, 0.0) / r['wall_s']:.0%})"
        for d, r in zip(dev_t, rows)) + " |")
    lines.append("| **wall** | " + " | ".join(f"**{1e3 * r['wall_s']:.1f}**" for r in rows) + " |")
    for r in rows:
        lines += ["", f"Largest ops of `{r['method']}` (ms per iteration):", "", "| op | part | ms |", "|---|---|---:|"]
        lines += [f"| `{op}` | {s} | {1e3 * t:.2f} |" for op, s, t in r["top"]]
    if any(op.startswith(COMMAND_BUFFER) for r in rows for op, _, _ in r["top"]):
        lines += ["", "XLA ran parts of the iteration as CUDA command buffers: the trace names such a part only "
                  f"`{COMMAND_BUFFER}N`, so its ops count as \"other\". `XLA_FLAGS={NO_COMMAND_BUFFERS}` names every "
                  "op (each is then launched alone, which adds to the wall time, not to the device time)."]
    return "\n".join(lines) + "\n"


def with_xla_flags(command: str) -> str:
    """`command` as run: prefixed with the XLA_FLAGS it ran under, where there were any."""
    flags = os.environ.get("XLA_FLAGS", "").strip()
    return f"XLA_FLAGS={flags} {command}" if flags else command


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="humanoid-run")
    ap.add_argument("--methods", default="ppo,sym")
    ap.add_argument("--iterations", type=int, default=3, help="iterations timed and traced (after two warm ones)")
    ap.add_argument("--num-envs", type=int, help="default: the task's [train] num_envs")
    ap.add_argument("--out", help="write the Markdown table here")
    args = ap.parse_args(argv)
    from sim_throughput import bench_command

    rows = []
    for m in args.methods.split(","):
        rows.append(profile(args.task, m, args.iterations, args.num_envs))
        print(rows[-1], flush=True)
        text = markdown(args.task, rows, with_xla_flags(bench_command("profile_iteration.py", argv, args.out).strip()))
        if args.out:
            Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
