"""Run-folder outputs: per-iteration metrics (CSV, TensorBoard), eval returns (JSONL) and the reward-curve plot."""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from symrl.files import write_atomic

METRICS_CSV = "metrics.csv"
# a finished comparison's curves, packed (`pack_metrics`): 2.8x smaller in git and in what travels to the GPU machine
METRICS_GZ = METRICS_CSV + ".gz"
EVAL_JSONL = "eval.jsonl"
PLOT = "reward.png"
TB_DIR = "tb"


def _clean(v):
    v = float(v)
    return None if math.isnan(v) or math.isinf(v) else v


class RunLogger:
    """Appends one row per (iteration, seed) to metrics.csv (an empty cell where a value is NaN:
    e.g. no episode ended yet; a float as the shortest text that reads back as the same float32, the
    precision the trainer computes in, which keeps a comparison's committed curves 40% smaller than
    float64's 17 digits) and writes the same scalars to TensorBoard (``tb/``) under
    ``seed<i>/<metric>``. Appending makes `--resume` continue the same files.

    One metrics file, not a JSONL copy beside it: a comparison's committed curves are these files,
    and the copy doubled them."""

    def __init__(self, out_dir: str | Path, tensorboard: bool = True, resume_from: int | None = None,
                 progress_fn=None, evals_through: int | None = None):
        """`resume_from`: the checkpoint's iteration; rows logged after it (by a run killed between
        its last checkpoint and its death) are dropped, so the resumed run's rows replace them;
        evaluations after `evals_through` (default `resume_from`) too: a run stopped after its last
        checkpoint but before finishing repeats its final evaluation on resume.
        None: a new run, which replaces the metrics (and TensorBoard logs) of any earlier one in
        `out_dir` (e.g. a compare's method restarted without its checkpoint) rather than appending.

        `progress_fn(env_steps, metrics)`: called after every logged iteration with each scalar's
        mean over the seeds (NaN ones left out; also ``iteration``), and after every evaluation with
        ``eval/return`` and ``eval/length`` (brax's ``progress_fn`` convention: steps per seed)."""
        self.progress_fn = progress_fn
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        if resume_from is None:
            for name in (METRICS_CSV, METRICS_GZ, EVAL_JSONL):
                (self.out / name).unlink(missing_ok=True)
            shutil.rmtree(self.out / TB_DIR, ignore_errors=True)
        else:
            _unpack_metrics(self.out)
            _truncate(self.out, resume_from, resume_from if evals_through is None else evals_through)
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
                self._tb = SummaryWriter(str(self.out / TB_DIR))

    def log(self, iteration: int, env_steps: int, rows: list[dict[str, Any]]) -> None:
        """`rows[i]` holds seed i's scalars for this iteration."""
        for seed, row in enumerate(rows):
            rec = {"iteration": iteration, "env_steps": env_steps, "seed": seed,
                   **{k: _clean(v) for k, v in row.items()}}
            if self._csv_header is None:
                self._csv_header = list(rec)
                csv.writer(self._csv).writerow(self._csv_header)
            csv.writer(self._csv).writerow([_cell(k, rec.get(k)) for k in self._csv_header])
            if self._tb is not None:
                for k, v in rec.items():
                    if k not in _INT_COLUMNS and v is not None:
                        self._tb.add_scalar(f"seed{seed}/{k}", v, env_steps)
        self._csv.flush()
        self._progress(env_steps, iteration, rows)

    def _progress(self, env_steps: int, iteration: int, rows: list[dict[str, Any]]) -> None:
        if self.progress_fn is None:
            return
        out = {"iteration": iteration}
        for k in rows[0]:
            v = [float(r[k]) for r in rows if r.get(k) is not None and math.isfinite(float(r[k]))]
            if v:
                out[k] = float(np.mean(v))
        self.progress_fn(env_steps, out)

    def log_eval(self, iteration: int, env_steps: int, returns: list[float], lengths: list[float]) -> None:
        self._progress(env_steps, iteration, [{"eval/return": r, "eval/length": n} for r, n in zip(returns, lengths)])
        for seed, (r, n) in enumerate(zip(returns, lengths)):
            rec = {"iteration": iteration, "env_steps": env_steps, "seed": seed, "eval_return": _clean(r),
                   "eval_length": _clean(n)}
            self._eval.write(json.dumps(rec) + "\n")
            if self._tb is not None and rec["eval_return"] is not None:
                self._tb.add_scalar(f"seed{seed}/eval_return", rec["eval_return"], env_steps)
        self._eval.flush()

    def close(self) -> None:
        """Close the files (again: a no-op)."""
        for f in (self._eval, self._csv):
            f.close()
        if self._tb is not None:
            self._tb.close()
            self._tb = None


def _truncate(out: Path, iteration: int, evals_through: int) -> None:
    """Keep the metrics rows up to `iteration` and the evaluations up to `evals_through`; each file
    is replaced whole (`write_atomic`), so a kill here loses nothing. A row cut short by a kill
    mid-write (fewer cells than the header, or no iteration) goes too."""
    path = out / EVAL_JSONL
    lines = path.read_text().splitlines() if path.exists() else []
    rows = [r for r in map(_json_or_none, lines) if isinstance(r, dict) and r.get("iteration", 1e18) <= evals_through]
    write_atomic(path, "".join(json.dumps(r) + "\n" for r in rows))
    csv_path = out / METRICS_CSV
    if csv_path.exists():
        with open(csv_path, newline="") as f:
            lines = list(csv.reader(f))
        keep = lines[:1] + [r for r in lines[1:] if len(r) == len(lines[0]) and r[0].isdigit()
                            and int(r[0]) <= iteration]
        text = io.StringIO(newline="")
        csv.writer(text).writerows(keep)
        write_atomic(csv_path, text.getvalue())


def _json_or_none(line: str):
    try:
        return json.loads(line)
    except ValueError:
        return None


def metrics_file(run_dir: str | Path) -> Path:
    """A run folder's metrics: metrics.csv, or metrics.csv.gz once `pack_metrics` has packed it."""
    run_dir = Path(run_dir)
    csv_path = run_dir / METRICS_CSV
    return run_dir / METRICS_GZ if not csv_path.exists() and (run_dir / METRICS_GZ).exists() else csv_path


def pack_metrics(run_dir: str | Path) -> None:
    """Replace a finished run's metrics.csv by metrics.csv.gz (no name or time in its header, so the
    same curves pack to the same bytes). A resumed run unpacks it again (`RunLogger`)."""
    csv_path = Path(run_dir) / METRICS_CSV
    if csv_path.exists():
        write_atomic(csv_path.parent / METRICS_GZ, gzip.compress(csv_path.read_bytes(), 9, mtime=0))
        csv_path.unlink()


def _unpack_metrics(run_dir: Path) -> None:
    gz = run_dir / METRICS_GZ
    if gz.exists():
        if not (run_dir / METRICS_CSV).exists():  # else a pack stopped before its unlink: the csv holds the same
            write_atomic(run_dir / METRICS_CSV, gzip.decompress(gz.read_bytes()))
        gz.unlink()


def read_jsonl(path: str | Path) -> list[dict]:
    path = Path(path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


_INT_COLUMNS = ("iteration", "env_steps", "seed")


def _cell(column: str, v) -> str | int:
    if v is None:
        return ""
    return v if column in _INT_COLUMNS else str(np.float32(v))


def read_metrics(path: str | Path) -> list[dict]:
    """metrics.csv's rows (or a packed metrics.csv.gz's) as dicts: iteration, env_steps and seed as ints,
    the rest float32 values as floats (None where the cell is empty; a file written with float64's 17
    digits reads the same). A missing file reads as no rows."""
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    text = (gzip.decompress(data) if path.suffix == ".gz" else data).decode()
    return [{k: None if v == "" else int(v) if k in _INT_COLUMNS else float(np.float32(v)) for k, v in row.items()}
            for row in csv.DictReader(io.StringIO(text, newline=""))]


def plot_rewards(out_dir: str | Path, title: str = "") -> Path:
    """reward.png: training episode return (and deterministic eval points) vs env steps, per seed.

    Drawn on a bare `Figure` (no pyplot), so the caller's matplotlib backend is left alone."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import EngFormatter

    out = Path(out_dir)
    rows, evals = read_metrics(metrics_file(out)), read_jsonl(out / EVAL_JSONL)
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
