"""Run-folder outputs: per-iteration metrics (JSONL, CSV, TensorBoard) and the reward-curve plot."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

METRICS_JSONL = "metrics.jsonl"
METRICS_CSV = "metrics.csv"
EVAL_JSONL = "eval.jsonl"
PLOT = "reward.png"


def _clean(v):
    v = float(v)
    return None if math.isnan(v) or math.isinf(v) else v


class RunLogger:
    """Appends one row per (iteration, seed) to metrics.jsonl and metrics.csv, and writes the same
    scalars to TensorBoard (``tb/``) under ``seed<i>/<metric>``. Appending makes `--resume` continue
    the same files."""

    def __init__(self, out_dir: str | Path, tensorboard: bool = True, resume_from: int | None = None):
        """`resume_from`: the checkpoint's iteration; rows logged after it (by a run killed between
        its last checkpoint and its death) are dropped, so the resumed run's rows replace them."""
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        if resume_from is not None:
            _truncate(self.out, resume_from)
        self._jsonl = open(self.out / METRICS_JSONL, "a")
        self._eval = open(self.out / EVAL_JSONL, "a")
        csv_path = self.out / METRICS_CSV
        self._csv_header = None
        if csv_path.exists() and csv_path.stat().st_size:
            with open(csv_path) as f:
                self._csv_header = next(csv.reader(f), None)
        self._csv = open(csv_path, "a", newline="")
        self._tb = None
        if tensorboard:
            try:
                from tensorboardX import SummaryWriter
            except ImportError:  # e.g. the GPU machine, which has no tensorboardX: JSONL/CSV still hold everything
                import warnings

                warnings.warn("tensorboardX is not installed; TensorBoard logging is off", stacklevel=2)
            else:
                self._tb = SummaryWriter(str(self.out / "tb"))

    def log(self, iteration: int, env_steps: int, rows: list[dict[str, Any]]) -> None:
        """`rows[i]` holds seed i's scalars for this iteration."""
        for seed, row in enumerate(rows):
            rec = {"iteration": iteration, "env_steps": env_steps, "seed": seed, **{k: _clean(v) for k, v in row.items()}}
            self._jsonl.write(json.dumps(rec) + "\n")
            if self._csv_header is None:
                self._csv_header = list(rec)
                csv.writer(self._csv).writerow(self._csv_header)
            csv.writer(self._csv).writerow(["" if rec.get(k) is None else rec.get(k) for k in self._csv_header])
            if self._tb is not None:
                for k, v in rec.items():
                    if k not in ("iteration", "env_steps", "seed") and v is not None:
                        self._tb.add_scalar(f"seed{seed}/{k}", v, env_steps)
        self._jsonl.flush()
        self._csv.flush()

    def log_eval(self, iteration: int, env_steps: int, returns: list[float], lengths: list[float]) -> None:
        for seed, (r, n) in enumerate(zip(returns, lengths)):
            rec = {"iteration": iteration, "env_steps": env_steps, "seed": seed, "eval_return": _clean(r),
                   "eval_length": _clean(n)}
            self._eval.write(json.dumps(rec) + "\n")
            if self._tb is not None and rec["eval_return"] is not None:
                self._tb.add_scalar(f"seed{seed}/eval_return", rec["eval_return"], env_steps)
        self._eval.flush()

    def close(self) -> None:
        for f in (self._jsonl, self._eval, self._csv):
            f.close()
        if self._tb is not None:
            self._tb.close()


def _truncate(out: Path, iteration: int) -> None:
    for name in (METRICS_JSONL, EVAL_JSONL):
        rows = [r for r in read_jsonl(out / name) if r["iteration"] <= iteration]
        (out / name).write_text("".join(json.dumps(r) + "\n" for r in rows))
    csv_path = out / METRICS_CSV
    if csv_path.exists():
        with open(csv_path, newline="") as f:
            lines = list(csv.reader(f))
        keep = lines[:1] + [r for r in lines[1:] if r and int(r[0]) <= iteration]
        with open(csv_path, "w", newline="") as f:
            csv.writer(f).writerows(keep)


def read_jsonl(path: str | Path) -> list[dict]:
    path = Path(path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_rewards(out_dir: str | Path, title: str = "") -> Path:
    """reward.png: training episode return (and deterministic eval points) vs env steps, per seed.

    Drawn on a bare `Figure` (no pyplot), so the caller's matplotlib backend is left alone."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import EngFormatter

    out = Path(out_dir)
    rows, evals = read_jsonl(out / METRICS_JSONL), read_jsonl(out / EVAL_JSONL)
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for seed in sorted({r["seed"] for r in rows}):
        pts = sorted((r["env_steps"], r["episode_return"]) for r in rows
                     if r["seed"] == seed and r.get("episode_return") is not None)
        if pts:
            line, = ax.plot(*zip(*pts), label=f"seed {seed}", lw=1.2)
            ev = sorted((r["env_steps"], r["eval_return"]) for r in evals
                        if r["seed"] == seed and r.get("eval_return") is not None)
            if ev:
                ax.plot(*zip(*ev), "o", color=line.get_color(), ms=4)
    ax.set_xlabel("env steps")
    ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 20k, 1.5M rather than overlapping six digits
    ax.set_ylabel("episode return (line: training, dots: deterministic eval)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / PLOT
    fig.savefig(path, dpi=100)
    return path
