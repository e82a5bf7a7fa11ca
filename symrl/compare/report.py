"""Tables and plots of a comparison, in the forms of the paper's Table 3 and Figures 4–6.

Tables take the :class:`~symrl.compare.metrics.Row` lists of :func:`summary_table` (concatenate
the lists of several tasks for a multi-task table); the curve plot takes the curves themselves.
Plots use matplotlib's object API on a bare :class:`~matplotlib.figure.Figure` (rendered by Agg
when saved as PNG), so importing this module never changes the caller's pyplot backend. Each
plot function returns its figure (for notebooks) and writes it when given a path.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from symrl.compare.metrics import BASELINE, CurvesLike, Normaliser, Row, as_curves, method_order
from symrl.files import write_atomic
from symrl.stats import BOOTSTRAP_SEED, CI_LEVEL, N_RESAMPLES, bootstrap_mean_ci

METHOD_LABELS = {"ppo": "PPO", "aug": "Aug", "emlp": "EMLP", "marl": "MARL", "sym": "Sym", "mirror": "Mirror"}
"""Display names; ``sym`` is the paper's method (its "Ours")."""
METHOD_COLORS = {
    "ppo": "#7f7f7f", "aug": "#1f77b4", "emlp": "#2ca02c", "marl": "#ff7f0e", "sym": "#d62728", "mirror": "#9467bd",
}
"""One colour per method, the same in every figure."""
_SPARE_COLORS = ("#8c564b", "#e377c2", "#bcbd22", "#17becf", "#393b79", "#637939")

TABLE_HEADER_TEMPLATE = ("Task", "Method", "Highest Reward (↑)")
DIGITS = 3
"""Significant digits of table cells (the paper prints about three)."""


def method_label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def _row_label(r: Row) -> str:
    """The method's table label; a method a stopped compare left unfinished shows how far it got."""
    return method_label(r.method) + ("" if r.trained is None else f" ({r.trained}/{r.budget} it.)")


def method_colors(methods: Iterable[str]) -> dict[str, str]:
    """Colour of each method: :data:`METHOD_COLORS`, then spare colours for unknown names in order."""
    spare = itertools.cycle(_SPARE_COLORS)
    return {m: METHOD_COLORS[m] if m in METHOD_COLORS else next(spare) for m in method_order(methods)}


def _pct(f: float) -> str:
    return f"{f * 100:g}%"


def table_header(thresholds: Sequence[float]) -> list[str]:
    """``Task, Method, Highest Reward (↑), 50%, 75%, 90%, 100%`` for the given fractions."""
    return [*TABLE_HEADER_TEMPLATE, *(_pct(f) for f in thresholds)]


def _fmt(x: float, digits: int = DIGITS) -> str:
    """`digits` significant digits; a number of more integer digits than that as a whole number
    (2514, not 2.51e+03)."""
    if not np.isfinite(x):
        return "nan"
    return f"{x:.0f}" if abs(x) >= 10 ** digits else f"{x:.{digits}g}"


def _cell(mean: float, std: float, digits: int = DIGITS) -> str:
    return _fmt(mean, digits) if not np.isfinite(std) else f"{_fmt(mean, digits)} ± {_fmt(std, digits)}"


def _group_by_task(rows: Iterable[Row]) -> dict[str, list[Row]]:
    groups: dict[str, list[Row]] = {}
    for r in rows:
        groups.setdefault(r.task, []).append(r)
    return groups


def _thresholds(rows: Sequence[Row]) -> tuple[float, ...]:
    ths = {r.thresholds for r in rows}
    if len(ths) != 1:
        raise ValueError(f"rows mix threshold sets {sorted(ths)}; one table needs one set")
    return ths.pop()


def _ranks(means: Sequence[float], higher_is_better: bool, digits: int) -> list[int]:
    """0 = best, 1 = second best, 2 = other, compared at the printed precision (so printed ties
    get the same mark). No marks for a single method."""
    shown = [float(_fmt(m, digits)) if np.isfinite(m) else None for m in means]
    levels = sorted({v for v in shown if v is not None}, reverse=higher_is_better)
    if len(means) < 2:
        return [2] * len(means)
    return [2 if v is None else min(levels.index(v), 2) for v in shown]


def _marked_cells(group: Sequence[Row], digits: int) -> list[list[tuple[str, int]]]:
    """Per row, the (text, rank) of the highest-reward cell and each threshold cell."""
    cols = [[(r.highest.mean, r.highest.std) for r in group]]
    cols += [[(r.steps[j].mean, r.steps[j].std) for r in group] for j in range(len(group[0].thresholds))]
    ranked = []
    for k, col in enumerate(cols):
        ranks = _ranks([m for m, _ in col], higher_is_better=(k == 0), digits=digits)
        ranked.append([(_cell(m, s, digits), rk) for (m, s), rk in zip(col, ranks)])
    return [list(cells) for cells in zip(*ranked)]


def footnote(rows: Sequence[Row], not_started: Sequence[str] = (),
             diverged: Mapping[str, Mapping] | None = None) -> str:
    """The table's footnote: how every number was computed (see :mod:`symrl.compare.metrics`);
    `not_started`: methods of the comparison that have no logged iteration yet, so no row;
    `diverged`: {method: {"iteration", "quantity", "seed"}} of the methods whose run diverged (no row,
    not ranked)."""
    rows = list(rows)
    seeds = sorted({r.n_seeds for r in rows})
    level = rows[0].level if rows else CI_LEVEL
    n_res = rows[0].n_resamples if rows else N_RESAMPLES
    lines = [
        f"Mean ± sample standard deviation (ddof=1) over seeds (n = {', '.join(map(str, seeds))} per method). "
        "Highest reward: the maximum logged episode return during training, normalised as "
        "(R − R_ref) / (H_PPO − R_ref), where H_PPO is PPO's mean highest reward over its seeds and "
        "R_ref = min(0, PPO's median first logged return over its seeds); with non-negative returns "
        "R_ref = 0 and this is the paper's ratio R / H_PPO. "
        "Steps-to-threshold: the first training iteration whose logged return reaches 50/75/90/100% of H_PPO "
        "on this scale, divided by the task's iteration budget; 1 = never reached. "
        "**Bold**: best, *italic*: second best (compared at the printed precision). "
        f"{level:.0%} confidence intervals (percentile bootstrap of the mean over seeds, {n_res} resamples, "
        "fixed RNG seed) are in the CSV.",
    ]
    for task, group in _group_by_task(rows).items():
        n = group[0].normaliser
        lines.append(
            f"{task or '(task)'}: R_ref = {n.ref:.6g}, H_PPO = {n.baseline_highest:.6g}, "
            f"budget = {group[0].budget} iterations."
        )
        partial = [f"{method_label(r.method)} {r.trained}" for r in group if r.trained is not None]
        if partial:
            lines.append(
                f"{task or '(task)'}: partial — stopped before the budget ({', '.join(partial)} of {group[0].budget} "
                "iterations); those rows cover the iterations trained so far only. The same command resumes."
            )
    if not_started:
        lines.append(f"Not started (no row yet): {', '.join(method_label(m) for m in not_started)}; "
                     "the same command trains them.")
    if diverged:
        what = "; ".join(f"{method_label(m)} at iteration {d['iteration']} (non-finite {d['quantity']}, "
                         f"seed {d['seed']})" for m, d in diverged.items())
        lines.append(f"Diverged (no row, not ranked): {what}; each run folder keeps its last finite checkpoint.")
    return "\n".join(lines)


def markdown_table(rows: Iterable[Row], digits: int = DIGITS, with_footnote: bool = True,
                   not_started: Sequence[str] = (), diverged: Mapping[str, Mapping] | None = None) -> str:
    """Table 3 as Markdown: one line per (task, method), task name on the first line of its group;
    `not_started` and `diverged` as in :func:`footnote`."""
    rows = list(rows)
    if not rows:
        raise ValueError("markdown_table: no rows")
    header = table_header(_thresholds(rows))
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|"]
    for task, group in _group_by_task(rows).items():
        for i, (r, cells) in enumerate(zip(group, _marked_cells(group, digits))):
            text = [f"**{t}**" if rk == 0 else f"*{t}*" if rk == 1 else t for t, rk in cells]
            out.append("| " + " | ".join([task if i == 0 else "", _row_label(r), *text]) + " |")
    if with_footnote:
        out += ["", footnote(rows, not_started, diverged)]
    if any(r.evaluation is not None for r in rows):
        out += ["", evaluation_table(rows, digits)]
    if any(r.gait is not None for r in rows):
        out += ["", gait_table(rows, digits)]
    return "\n".join(out) + "\n"


EVALUATION_HEADER = ("Task", "Method", "Iteration", "Eval return", "Episode length", "Return / step")
EVALUATION_STATS = ("eval_return", "eval_length", "eval_return_per_step")
"""The CSV's names of :class:`~symrl.compare.metrics.Evaluation`'s three statistics, in its field order."""


def evaluation_table(rows: Iterable[Row], digits: int = DIGITS) -> str:
    """The rows' last deterministic evaluations as Markdown (mean ± std over seeds; "—" for a method
    not yet evaluated), with a line saying what the columns are."""
    out = ["| " + " | ".join(EVALUATION_HEADER) + " |", "|---|---|" + "---:|" * (len(EVALUATION_HEADER) - 2)]
    for task, group in _group_by_task(rows).items():
        for i, r in enumerate(group):
            e = r.evaluation
            cells = ["—"] * 4 if e is None else [
                str(e.iteration), *(_cell(s.mean, s.std, digits) for s in (e.returns, e.lengths, e.per_step))]
            out.append("| " + " | ".join([task if i == 0 else "", _row_label(r), *cells]) + " |")
    out += ["", "Deterministic evaluation (the policy's mean action) after the iteration shown, the last in each "
                "method's eval.jsonl: per seed the mean return and length of its evaluation episodes (`eval_envs` "
                "of the run's config), then mean ± std over seeds. Return / step is return ÷ length: where a task "
                "pays an alive bonus, a longer episode at the same return per step means the policy survives "
                "longer rather than moving better."]
    return "\n".join(out)


GAIT_HEADER = ("Task", "Method", "Checkpoint", "Stride [s]", "Phase offset", "|offset − 0.5| (↓)",
               "Mirrored-joint error (↓)")
GAIT_STATS = ("gait_offset_error", "gait_joint_error", "gait_stride_s")
"""The CSV's names of :class:`~symrl.compare.metrics.GaitSummary`'s three statistics, in its field order."""


def _offsets_cell(g) -> str:
    """Each foot pair's phase offset, the circular mean over seeds: ``FL/FR 0.5, RL/RR 0.49``."""
    from symrl.gait import circular_mean

    return ", ".join(f"{pair} {_fmt(circular_mean(g.offsets[:, k]))}" for k, pair in enumerate(g.pairs))


def _checkpoint_cell(g) -> str:
    its = sorted(set(g.iterations))
    return f"{g.checkpoint} (it. {', '.join(map(str, its))})"


def gait_table(rows: Iterable[Row], digits: int = DIGITS) -> str:
    """The rows' gait symmetry (`symrl.gait`) as Markdown (mean ± std over seeds; "—" for a method
    without), with a line saying what the columns are."""
    out = ["| " + " | ".join(GAIT_HEADER) + " |", "|---|---|---|" + "---:|" * (len(GAIT_HEADER) - 3)]
    episodes = sorted({r.gait.episodes for r in rows if r.gait is not None})
    for task, group in _group_by_task(rows).items():
        for i, r in enumerate(group):
            g = r.gait
            cells = ["—"] * 5 if g is None else [
                _checkpoint_cell(g), _cell(g.stride.mean, g.stride.std, digits), _offsets_cell(g),
                *(_cell(s.mean, s.std, digits) for s in (g.offset_error, g.joint_error))]
            out.append("| " + " | ".join([task if i == 0 else "", _row_label(r), *cells]) + " |")
    out += ["", f"Gait symmetry of {' or '.join(map(str, episodes))} deterministic episodes per seed from the "
                "checkpoint shown (docs/methods.md, \"Gait symmetry\"): the stride is the median interval between "
                "a foot's touchdowns; a foot pair's phase offset is when the right foot lands after the left, as a "
                "fraction of the stride (0.5 for a symmetric walk or trot, 0 for feet in phase), averaged on the "
                "circle over episodes and seeds; |offset − 0.5| and the mirrored-joint error (the joints against "
                "their mirror half a stride later, over the joints' spread: 0 symmetric) are per seed, then "
                "mean ± std over seeds. nan: no seed's episodes had it (fewer than two strides in the steady part, a "
                "foot that never lifts: the run's gait.json says why, episode by episode)."]
    return "\n".join(out)


MIXED_HOSTS = ("**Mixed hosts**: {what} ran on different devices or host CPUs, so {speeds}a CPU run repeats bit for "
               "bit only on the instruction set of the host CPU it ran on.")


UNRECORDED_CPU = "cpu (host CPU not recorded)"
"""Where :func:`method_hosts` says a CPU run from before host CPUs were recorded ran."""


def _method_devices(meta: Mapping) -> dict[str, str]:
    """Each method's device in a comparison's metadata; a folder written before per-method devices
    names one device for all."""
    if meta.get("devices"):
        return dict(meta["devices"])
    one = meta.get("device")
    return dict.fromkeys(meta.get("methods", ()), one) if one and "," not in one else {}


def method_hosts(meta: Mapping) -> dict[str, str]:
    """Where each method of a comparison's metadata (``compare.json``) ran: its device and, on CPU,
    the host CPU where recorded, e.g. ``"cpu (AMD EPYC, 2 cores, AVX2)"``."""
    cpus = meta.get("cpus") or {}
    return {m: (f"cpu ({cpus[m]})" if cpus.get(m) else UNRECORDED_CPU) if d == "cpu" else d
            for m, d in _method_devices(meta).items() if d}


def _mixed(hosts: Iterable[str]) -> bool:
    """Whether `hosts` (as :func:`method_hosts` names them) differ; :data:`UNRECORDED_CPU` counts as
    any recorded CPU."""
    hosts = set(hosts)
    if any(h.startswith("cpu (") for h in hosts - {UNRECORDED_CPU}):
        hosts.discard(UNRECORDED_CPU)
    return len(hosts) > 1


def meta_commands(meta: Mapping) -> list[str]:
    """The commands that trained a comparison's methods, in order, each once: one where a single
    `symrl compare` trained them all, one a method where they were added one call at a time."""
    per_method = [c for c in (meta.get("commands") or {}).values() if c]
    return list(dict.fromkeys(per_method)) or ([meta["command"]] if meta.get("command") else [])


def run_details(meta: Mapping) -> str:
    """How a comparison ran, from its ``compare.json`` metadata: the command, per method the device,
    the host CPU (where recorded) and the training env-steps/s ("—" until it finishes), the package
    versions, and :data:`MIXED_HOSTS` where the methods ran on different devices, or on CPU on
    different host CPUs."""
    devices, cpus, speed = _method_devices(meta), meta.get("cpus") or {}, meta.get("env_steps_per_s") or {}
    methods = list(meta.get("methods", ()))
    out = ["## Run", ""]
    for c in meta_commands(meta):
        out += [f"`{c}`", ""]
    if methods:
        header = ["Method", "Device", *(["Host CPU"] if cpus else []), "Env-steps/s"]
        out += ["| " + " | ".join(header) + " |", "|" + "---|" * (len(header) - 1) + "---:|"]
        for m in methods:
            cells = [method_label(m), devices.get(m) or "—", *([cpus.get(m, "—")] if cpus else []),
                     f"{speed[m]:,.0f}" if speed.get(m) else "—"]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    versions = ", ".join(f"{k} {v}" for k, v in (meta.get("versions") or {}).items())
    if meta.get("python"):
        versions += f"{', ' if versions else ''}Python {meta['python']}"
    if versions:
        out += [versions + ".", ""]
    if _mixed(method_hosts(meta).values()):
        speeds = "their env-steps/s do not compare with each other, and "
        out += [MIXED_HOSTS.format(what="these methods", speeds=speeds), ""]
    return "\n".join(out)


def sources_details(sources: Sequence[Mapping], out_dir: str | Path, *, pooled: bool = False) -> str:
    """The folders a summary was made from, as `summarise` and `pool` record them: per folder a link
    to its report (whose "Run" section tells more), its seeds where pooled, where its methods ran
    (``hosts``; a pooled folder's are those of the folders it pooled), its left-out methods and its
    command. For a `pooled` summary, :data:`MIXED_HOSTS` where its folders ran on different hosts."""
    out, every = ["## Sources", ""], set()
    for s in sources:
        folder = Path(s["folder"])
        report = folder / ("summary.md" if "pooled" in s else "compare.md")
        hosts = sorted({h for part in (s.get("pooled") or [s]) for h in part.get("hosts", ())})
        every.update(hosts)
        seeds = s.get("seeds")
        facts = [f"seeds {seeds[0]}–{seeds[-1]}" if seeds else s.get("task"), ", ".join(hosts) or None,
                 f"left out: {', '.join(method_label(m) for m in s['left_out'])}" if s.get("left_out") else None]
        line = f"- [{s.get('label', folder.name)}]({os.path.relpath(report, out_dir)})"
        line += "".join(f"; {f}" for f in facts if f)
        out.append(line + (f": `{s['command']}`" if s.get("command") else ""))
    if pooled and _mixed(every):
        out += ["", MIXED_HOSTS.format(what="the pooled folders", speeds="")]
    return "\n".join(out) + "\n"


def write_markdown(rows: Iterable[Row], path: str | Path, digits: int = DIGITS,
                   not_started: Sequence[str] = (), appendix: str = "",
                   diverged: Mapping[str, Mapping] | None = None) -> Path:
    """Write :func:`markdown_table` (with footnote) to ``path``, then `appendix` (a section such as
    :func:`run_details`) after a blank line where given."""
    path = Path(path)
    text = markdown_table(rows, digits, not_started=not_started, diverged=diverged)
    return write_atomic(path, text + ("\n" + appendix if appendix else ""))


def csv_header(thresholds: Sequence[float]) -> list[str]:
    """Table 3's columns (as "mean ± std" text), then the numbers behind them, CIs included."""
    cols = table_header(thresholds) + ["n_seeds"]
    names = ["highest"] + [f"steps_{f * 100:g}" for f in thresholds]
    for n in names:
        cols += [f"{n}_mean", f"{n}_std", f"{n}_ci_low", f"{n}_ci_high"]
    cols += ["raw_highest_mean", "raw_highest_std", "r_ref", "ppo_highest", "budget", "iterations_trained",
             "eval_iteration"]
    for n in EVALUATION_STATS:
        cols += [f"{n}_mean", f"{n}_std", f"{n}_ci_low", f"{n}_ci_high"]
    return cols


def gait_csv_header() -> list[str]:
    """The gait columns a CSV has where a row has a gait (:func:`write_csv`)."""
    cols = ["gait_checkpoint", "gait_iterations", "gait_episodes", "gait_offsets"]
    for n in GAIT_STATS:
        cols += [f"{n}_mean", f"{n}_std", f"{n}_ci_low", f"{n}_ci_high"]
    return cols


def write_csv(rows: Iterable[Row], path: str | Path, digits: int = DIGITS) -> Path:
    """Write Table 3 as CSV: one line per (task, method); the task is repeated on every line.

    Text cells carry no best/second-best marks (CSV has no styling); the numeric columns are
    written at full precision. The last evaluation's columns are empty for a row without one. Where
    any row has a gait (:func:`gait_csv_header`) its columns follow, empty for a row without one; a
    comparison without gaits has none of them.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("write_csv: no rows")
    path = Path(path)
    num = lambda x: repr(float(x))  # noqa: E731 - round-trips exactly; 'nan' for NaN
    w = csv.writer(text := io.StringIO(newline=""))
    gaits = any(r.gait is not None for r in rows)
    w.writerow(csv_header(_thresholds(rows)) + (gait_csv_header() if gaits else []))
    for r in rows:
        stats = [r.highest, *r.steps]
        line = [r.task, method_label(r.method), *(_cell(s.mean, s.std, digits) for s in stats), r.n_seeds]
        for s in stats:
            line += [num(s.mean), num(s.std), num(s.ci_low), num(s.ci_high)]
        n = r.normaliser
        line += [num(r.raw_highest.mean), num(r.raw_highest.std), num(n.ref), num(n.baseline_highest), r.budget,
                 r.budget if r.trained is None else r.trained]
        e = r.evaluation
        if e is None:
            line += [""] * (1 + 4 * len(EVALUATION_STATS))
        else:
            line.append(e.iteration)
            for s in (e.returns, e.lengths, e.per_step):
                line += [num(s.mean), num(s.std), num(s.ci_low), num(s.ci_high)]
        g = r.gait
        if gaits and g is None:
            line += [""] * len(gait_csv_header())
        elif gaits:
            line += [g.checkpoint, " ".join(map(str, g.iterations)), g.episodes, _offsets_cell(g)]
            for s in (g.offset_error, g.joint_error, g.stride):
                line += [num(s.mean), num(s.std), num(s.ci_low), num(s.ci_high)]
        w.writerow(line)
    return write_atomic(path, text.getvalue())


# ---------------------------------------------------------------------------------------------
# plots


def _figure(n_panels: int, ncols: int | None, panel_size=(4.2, 3.2)):
    from matplotlib.figure import Figure

    ncols = ncols or min(n_panels, 3)
    nrows = -(-n_panels // ncols)
    fig = Figure(figsize=(panel_size[0] * ncols, panel_size[1] * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _save(fig, path: str | Path | None, dpi: int):
    if path is not None:
        fig.savefig(path, dpi=dpi, format="png")
    return fig


PARTIAL_HATCH = "///"
PARTIAL_LABEL = "hatched: stopped before the budget"


def _legend(ax, partial: bool = False, **kw) -> None:
    """The axis's legend, with an entry for the hatching of partial bars where any bar has it."""
    handles, labels = ax.get_legend_handles_labels()
    if partial:
        from matplotlib.patches import Patch

        handles.append(Patch(facecolor="white", edgecolor="0.35", hatch=PARTIAL_HATCH))
        labels.append(PARTIAL_LABEL)
    ax.legend(handles, labels, fontsize="small", **kw)


def _legend_on_fullest(axes, methods_per_panel: Sequence[set], partial: bool = False) -> None:
    """The legend on the first panel that shows the most methods (an asymmetric task's has no `aug`)."""
    _legend(axes[max(range(len(axes)), key=lambda k: (len(methods_per_panel[k]), -k))], partial)


def curve_band(curves: CurvesLike, level: float = CI_LEVEL, n_resamples: int = N_RESAMPLES,
               seed: int = BOOTSTRAP_SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over seeds and its bootstrap CI per log point: ``(mean, low, high)``, each ``[T]``
    (NaN where no seed has a finite return yet)."""
    r = as_curves(curves).returns
    finite = np.isfinite(r)
    cnt = finite.sum(axis=0)
    with np.errstate(invalid="ignore"):
        mean = np.where(finite, r, 0.0).sum(axis=0) / np.where(cnt > 0, cnt, np.nan)
    low, high = bootstrap_mean_ci(r, level, n_resamples, seed)
    return mean, low, high


def plot_reward_curves(
    curves_by_task: Mapping[str, Mapping[str, CurvesLike]],
    path: str | Path | None = None,
    *,
    level: float = CI_LEVEL,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    ncols: int | None = None,
    dpi: int = 120,
    stopped: Mapping[str, Mapping[str, str]] | None = None,
):
    """Figure 4: mean return over seeds vs env steps, with a bootstrap CI band, one panel per task.

    Args:
        curves_by_task: task -> method -> curves (:class:`Curves` for an env-step x axis; a bare
            array is plotted against the iteration).
        path: PNG to write, or None.
        stopped: task -> method -> e.g. ``"22/150"`` for the runs a stopped compare left unfinished:
            their curve ends in a cross and their legend entry (that panel's) says so.

    Returns:
        The matplotlib Figure.
    """
    from matplotlib.ticker import EngFormatter

    if not curves_by_task:
        raise ValueError("plot_reward_curves: no tasks")
    fig, axes = _figure(len(curves_by_task), ncols)
    colors = method_colors({m for res in curves_by_task.values() for m in res})
    for ax, (task, results) in zip(axes, curves_by_task.items()):
        lowest, highest = np.inf, -np.inf
        for m in method_order(results):
            c = as_curves(results[m])
            mean, low, high = curve_band(c, level, n_resamples, seed)
            label = method_label(m)
            done = (stopped or {}).get(task, {}).get(m)
            line, = ax.plot(c.env_steps, mean, color=colors[m], lw=1.5,
                            label=label if done is None else f"{label} (stopped at {done} it)")
            if done is not None:
                line.set_marker("x")
                line.set_markevery([len(mean) - 1])
            ax.fill_between(c.env_steps, low, high, color=colors[m], alpha=0.2, lw=0)
            lowest, highest = np.nanmin([lowest, *low, *mean]), np.nanmax([highest, *high, *mean])
        _cut_axis(ax, results, lowest, highest)
        ax.set_title(task)
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 20k, 1.5M: six-digit ticks overlap
        ax.set_ylabel("episode return")
        ax.grid(alpha=0.3)
    if stopped:  # each panel's legend then names its own unfinished runs
        for ax in axes:
            _legend(ax)
    else:
        _legend_on_fullest(axes, [set(res) for res in curves_by_task.values()])
    return _save(fig, path, dpi)


def _cut_axis(ax, results: Mapping[str, CurvesLike], lowest: float, highest: float) -> None:
    """Keep the y axis on the scale of learning: where some curve (typically a diverged early
    episode) falls more than half the normalisation scale below ``R_ref``, the axis starts there
    instead and says so."""
    if BASELINE not in results or not (np.isfinite(lowest) and np.isfinite(highest)):
        return
    try:
        norm = Normaliser.from_curves(results[BASELINE])
    except ValueError:
        return
    floor = norm.ref - 0.5 * norm.scale
    if lowest < floor:
        ax.set_ylim(floor, highest + 0.05 * (highest - floor))
        ax.text(0.01, 0.01, f"axis cut at {floor:.4g} (lowest {lowest:.3g})", transform=ax.transAxes,
                fontsize="x-small", color="0.4", va="bottom")


def _bars(ax, groups: Sequence[str], series: Mapping[str, list], colors: Mapping[str, str]) -> bool:
    """Grouped bars: ``series[method] = [(mean, low, high, partial) per group]``; error bars from the
    CI; the bar of a run that a stopped compare left unfinished is hatched. Returns whether any is."""
    n = max(len(series), 1)
    width = 0.8 / n
    x = np.arange(len(groups))
    any_partial = False
    for k, (m, vals) in enumerate(series.items()):
        mean = np.array([v[0] for v in vals])
        err = np.array([[v[0] - v[1], v[2] - v[0]] for v in vals]).T
        err = np.where(np.isfinite(err), np.maximum(err, 0.0), 0.0)
        bars = ax.bar(x + (k - (n - 1) / 2) * width, mean, width, yerr=err, capsize=2, color=colors[m],
                      label=method_label(m), error_kw={"lw": 0.8})
        for bar, v in zip(bars, vals):
            if v[3]:
                bar.set_hatch(PARTIAL_HATCH)
                bar.set_edgecolor("white")
                any_partial = True
    ax.set_xticks(x, groups)
    ax.grid(axis="y", alpha=0.3)
    return any_partial


def plot_highest_reward(rows: Iterable[Row], path: str | Path | None = None, *, dpi: int = 120):
    """Figure 5: normalised highest reward per task and method, bars with CI error bars."""
    rows = list(rows)
    if not rows:
        raise ValueError("plot_highest_reward: no rows")
    groups = _group_by_task(rows)
    methods = method_order(dict.fromkeys(r.method for r in rows))
    from matplotlib.figure import Figure

    width = min(max(4.0, 1.1 * len(groups) * max(len(methods), 2) / 2.5), 15.0)
    fig = Figure(figsize=(width, 3.4), layout="constrained")
    ax = fig.subplots()
    missing = (np.nan, np.nan, np.nan, False)
    series = {
        m: [next(((r.highest.mean, r.highest.ci_low, r.highest.ci_high, r.trained is not None)
                  for r in g if r.method == m), missing)
            for g in groups.values()]
        for m in methods
    }
    partial = _bars(ax, [t or "(task)" for t in groups], series, method_colors(methods))
    if len(groups) > 3:  # a summary over many folders: long group names side by side would overlap
        ax.tick_params(axis="x", labelrotation=20)
        for label in ax.get_xticklabels():
            label.set_horizontalalignment("right")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_ylabel("highest reward (PPO = 1)")
    # above the bars, in as many rows as the figure's width needs (~1.3 in a label)
    _legend(ax, partial, ncols=max(1, min(len(methods) + partial, int(width / 1.3))), loc="lower center",
            bbox_to_anchor=(0.5, 1.0), frameon=False)
    return _save(fig, path, dpi)


def _task_panels(rows: Sequence[Row], ncols: int | None):
    """A figure of one panel a task: the figure, ``(axis, task, {method: row})`` per panel, and the
    methods in table order with their colours."""
    groups = _group_by_task(rows)
    methods = method_order(dict.fromkeys(r.method for r in rows))
    fig, axes = _figure(len(groups), ncols)
    panels = [(ax, task, {r.method: r for r in group}) for ax, (task, group) in zip(axes, groups.items())]
    return fig, panels, methods, method_colors(methods)


def _finish_panels(fig, panels, partial: bool, path: str | Path | None, dpi: int):
    """The legend of a :func:`_task_panels` figure, on its fullest panel; saved when given a path."""
    _legend_on_fullest([ax for ax, _, _ in panels], [set(by_m) for _, _, by_m in panels], partial)
    return _save(fig, path, dpi)


def plot_steps_to_threshold(rows: Iterable[Row], path: str | Path | None = None, *, ncols: int | None = None,
                            dpi: int = 120):
    """Figure 6: steps-to-threshold at each fraction, grouped bars per method, one panel per task."""
    rows = list(rows)
    if not rows:
        raise ValueError("plot_steps_to_threshold: no rows")
    ths = _thresholds(rows)
    fig, panels, methods, colors = _task_panels(rows, ncols)
    partial = False
    for ax, task, by_m in panels:
        series = {m: [(s.mean, s.ci_low, s.ci_high, by_m[m].trained is not None) for s in by_m[m].steps]
                  for m in methods if m in by_m}
        partial |= _bars(ax, [_pct(f) for f in ths], series, colors)
        ax.set_ylim(0, 1.08)
        ax.set_title(task or "(task)")
        ax.set_xlabel("threshold (fraction of PPO's highest reward)")
        ax.set_ylabel("iterations / budget")
    return _finish_panels(fig, panels, partial, path, dpi)


def plot_evaluation(rows: Iterable[Row], path: str | Path | None = None, *, ncols: int | None = None,
                    dpi: int = 120):
    """The last deterministic evaluation: per task a panel of each evaluated method's eval return (bars
    with CI error bars, on the task's own scale), each bar's mean episode length under it, which says
    how much of the return is survival. A method without an evaluation has no bar."""
    from matplotlib.container import BarContainer

    rows = [r for r in rows if r.evaluation is not None]
    if not rows:
        raise ValueError("plot_evaluation: no row has an evaluation")
    fig, panels, methods, colors = _task_panels(rows, ncols)
    partial = False
    for ax, task, by_m in panels:
        present = [m for m in methods if m in by_m]
        series = {m: [(by_m[m].evaluation.returns.mean, by_m[m].evaluation.returns.ci_low,
                       by_m[m].evaluation.returns.ci_high, by_m[m].trained is not None)] for m in present}
        partial |= _bars(ax, [""], series, colors)
        # under each bar, its mean episode length and that mean's CI
        bars = [c[0] for c in ax.containers if isinstance(c, BarContainer)]
        ax.set_xticks([b.get_x() + b.get_width() / 2 for b in bars],
                      [_length_label(by_m[m].evaluation.lengths) for m in present], fontsize="x-small")
        iterations = sorted({by_m[m].evaluation.iteration for m in present})
        ax.set_title(task or "(task)")
        ax.set_xlabel(f"mean episode length, {by_m[present[0]].level:.0%} CI (after iteration "
                      + ", ".join(map(str, iterations)) + ")", fontsize="small")
        ax.set_ylabel("eval return (deterministic)")
    return _finish_panels(fig, panels, partial, path, dpi)


GAIT_MARKERS = ("o", "s", "^", "D")
"""One marker per foot pair in the gait figure."""


def plot_gait(rows: Iterable[Row], path: str | Path | None = None, *, ncols: int | None = None, dpi: int = 120):
    """Gait symmetry: per task a panel of each method's phase offsets, one point per seed and foot
    pair (a marker per pair; dashed at 0.5, a symmetric walk or trot), the method's mean
    |offset − 0.5| over seeds under its name. A method without a gait has no points."""
    rows = [r for r in rows if r.gait is not None]
    if not rows:
        raise ValueError("plot_gait: no row has a gait")
    fig, panels, methods, colors = _task_panels(rows, ncols)
    for ax, task, by_m in panels:
        present = [m for m in methods if m in by_m]
        for x, m in enumerate(present):
            g = by_m[m].gait
            seeds, n_pairs = g.offsets.shape
            for k in range(n_pairs):
                jitter = (np.arange(seeds) - (seeds - 1) / 2) * 0.06 + (k - (n_pairs - 1) / 2) * 0.2
                ax.scatter(x + jitter, g.offsets[:, k], color=colors[m], marker=GAIT_MARKERS[k % len(GAIT_MARKERS)],
                           s=18, label=g.pairs[k] if x == 0 else None, zorder=3)
        ax.axhline(0.5, color="k", lw=0.8, ls="--")
        ax.set_xticks(range(len(present)), [f"{method_label(m)}\n{_fmt(by_m[m].gait.offset_error.mean)}"
                                            for m in present], fontsize="x-small")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(task or "(task)")
        ax.set_xlabel("method, mean |offset − 0.5| over seeds", fontsize="small")
        ax.set_ylabel("phase offset (fraction of stride)")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize="x-small", title="pair (per seed)", title_fontsize="x-small")
    return _save(fig, path, dpi)


def _length_label(lengths) -> str:
    """A bar's tick in the evaluation figure: the mean episode length over its CI (no CI line where
    the CI is undefined or a single point, e.g. one seed)."""
    if np.isfinite(lengths.ci_low) and lengths.ci_high > lengths.ci_low:
        return f"{_fmt(lengths.mean)}\n{_fmt(lengths.ci_low)}–{_fmt(lengths.ci_high)}"
    return _fmt(lengths.mean)


def write_report(rows: Iterable[Row], curves_by_task: Mapping[str, Mapping[str, CurvesLike]] | None,
                 out_dir: str | Path, *, stem: str = "compare", not_started: Sequence[str] = (),
                 appendix: str = "", diverged: Mapping[str, Mapping] | None = None) -> dict[str, Path]:
    """All outputs into ``out_dir``: ``{stem}.md``, ``{stem}.csv``, ``{stem}_highest.png``,
    ``{stem}_steps.png``, where any row has an evaluation ``{stem}_evaluation.png``, where any has a
    gait ``{stem}_gait.png`` and, given the curves, ``{stem}_curves.png``. Returns name -> path.
    `not_started`: methods of the comparison without a row yet, named in the Markdown footnote;
    `appendix`: a section to end the Markdown with (as :func:`write_markdown`); `diverged`: the
    methods whose run diverged, marked in the footnote (:func:`footnote`)."""
    rows = list(rows)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "markdown": write_markdown(rows, out / f"{stem}.md", not_started=not_started, appendix=appendix,
                                   diverged=diverged),
        "csv": write_csv(rows, out / f"{stem}.csv"),
    }
    plot_highest_reward(rows, paths.setdefault("highest", out / f"{stem}_highest.png"))
    plot_steps_to_threshold(rows, paths.setdefault("steps", out / f"{stem}_steps.png"))
    if any(r.evaluation is not None for r in rows):
        plot_evaluation(rows, paths.setdefault("evaluation", out / f"{stem}_evaluation.png"))
    if any(r.gait is not None for r in rows):
        plot_gait(rows, paths.setdefault("gait", out / f"{stem}_gait.png"))
    if curves_by_task:
        stopped = {}
        for r in rows:
            if r.trained is not None:
                stopped.setdefault(r.task, {})[r.method] = f"{r.trained}/{r.budget}"
        plot_reward_curves(curves_by_task, paths.setdefault("curves", out / f"{stem}_curves.png"), stopped=stopped)
    return paths
