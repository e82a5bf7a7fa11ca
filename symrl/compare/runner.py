"""`run_compare`: every method × N seeds on one task, then the paper's metrics, tables and plots.

Each method trains in its own run folder (``<out>/<method>/``, seeds vmapped in one process) with
the trainer's checkpoints, so a killed compare resumes where it stopped: finished methods are
skipped, an interrupted one continues from its last checkpoint.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from symrl.compare.metrics import Curves, Evaluation, GaitSummary, summary_table
from symrl.compare.report import method_hosts, run_details, sources_details, write_report
from symrl.files import write_json
from symrl.train.logging import EVAL_JSONL, metrics_file, pack_metrics, read_jsonl, read_metrics
from symrl.train.runfolder import run_lock

COMPARE_JSON = "compare.json"
GAIT_JSON = "gait.json"
"""In a method's run folder, on a walking task: its seeds' gait symmetry (`record_gait`)."""
GAIT_EPISODES = 4
"""Deterministic episodes per seed whose gait `run_compare` measures (0: none)."""
GAIT_SEED = 0
"""The resets of the gait episodes: ``PRNGKey(GAIT_SEED)``, the same for every method and seed."""
# what `summarise` and `pool` write beside their tables; a pooled one names the folders it pooled
REPORT_JSON = "summary.json"


class CompareFolderError(ValueError):
    """A folder that `rewrite_report` cannot read a comparison from, or whose runs are not the ones
    `run_compare` is asked for (one line naming the file)."""


def methods_for(spec, methods: Sequence[str]) -> list[str]:
    """The paper leaves `aug` out on asymmetric tasks (§3.3): its mirrored samples are not
    consistent with the true dynamics there."""
    return [m for m in methods if spec.symmetric or m != "aug"]


def load_curves(run_dir: str | Path, seeds: int) -> Curves:
    """Training episode return per seed and iteration from a run folder's metrics.csv (or .csv.gz)."""
    rows = read_metrics(metrics_file(run_dir))
    iters = sorted({r["iteration"] for r in rows})
    index = {it: i for i, it in enumerate(iters)}
    returns = np.full((seeds, len(iters)), np.nan)
    steps = np.zeros(len(iters))
    for r in rows:
        v = r.get("episode_return")
        j = index[r["iteration"]]
        steps[j] = r["env_steps"]
        if v is not None and r["seed"] < seeds:
            returns[r["seed"], j] = v
    return Curves(returns, env_steps=steps, iterations=np.asarray(iters))


def load_evaluation(run_dir: str | Path, seeds: int) -> Evaluation | None:
    """The last deterministic evaluation in a run folder's eval.jsonl (NaN for a seed it lacks, or
    whose return was not finite); None before the first."""
    records = read_jsonl(Path(run_dir) / EVAL_JSONL)
    if not records:
        return None
    last = max(r["iteration"] for r in records)
    returns, lengths = np.full(seeds, np.nan), np.full(seeds, np.nan)
    for r in records:
        if r["iteration"] == last and r["seed"] < seeds:
            for out, key in ((returns, "eval_return"), (lengths, "eval_length")):
                out[r["seed"]] = np.nan if r.get(key) is None else r[key]
    return Evaluation.of(last, returns, lengths)


def record_gait(run_dir: str | Path, env, seeds: int, episodes: int = GAIT_EPISODES) -> dict | None:
    """The gait symmetry (`symrl.policy.gait.record`) of `episodes` deterministic episodes of each
    seed's policy in `run_dir`, from its best checkpoint (its last where there is none), written to
    the run's gait.json and returned; a gait.json of the same checkpoints and episodes is kept as it
    is. None, with a warning line on stderr, where the run has no checkpoint to load (a results
    folder committed without them)."""
    from symrl.policy import CHECKPOINTS, PolicyError, load
    from symrl.policy.gait import record

    run_dir = Path(run_dir)
    which = "best" if (run_dir / CHECKPOINTS["best"]).is_file() else "last"
    try:
        policies = [load(run_dir, seed=i, checkpoint=which, spec=env.spec) for i in range(seeds)]
    except PolicyError as e:
        print(f"symrl compare: warning: no gait for {run_dir.name}: {e}", file=sys.stderr)
        return None
    iterations = [int(p.iteration) for p in policies]
    path = run_dir / GAIT_JSON
    if path.exists():
        old = json.loads(path.read_text())
        if (old.get("checkpoint"), old.get("iterations"), old.get("episodes")) == (which, iterations, episodes):
            return old
    recorded = [r.summary() for r in record(policies, env, episodes, seed=GAIT_SEED)]
    out = {"checkpoint": which, "iterations": iterations, "episodes": episodes, "reset_seed": GAIT_SEED,
           "feet": recorded[0]["feet"], "pairs": recorded[0]["pairs"], "dt": recorded[0]["dt"],
           "seeds": [{"episodes": r["episodes"]} for r in recorded]}
    write_json(path, out)
    return out


def load_gait(run_dir: str | Path, seeds: int) -> GaitSummary | None:
    """The gait summary of a run folder's gait.json (None without one, or one of other seeds)."""
    path = Path(run_dir) / GAIT_JSON
    if not path.exists():
        return None
    record = json.loads(path.read_text())
    return GaitSummary.of(record) if len(record.get("seeds", [])) == seeds else None


def run_finished(run_dir: Path, iterations: int) -> bool:
    from symrl.train.loop import SUMMARY_JSON

    p = run_dir / SUMMARY_JSON
    return p.exists() and json.loads(p.read_text()).get("iterations") == iterations


def run_compare(task: str, methods: Sequence[str], *, seeds: int, out_dir: str | Path,
                overrides: Mapping | None = None, env: Mapping | None = None, seed: int = 0, progress: bool = True,
                command: str | None = None, time_limit: float | None = None,
                gait_episodes: int = GAIT_EPISODES) -> dict:
    """Train `methods` on `task` (or resume them) and write the comparison into `out_dir`.

    On a walking task (`symrl.policy.gait.has_gait`), each method that finished its budget then
    runs `gait_episodes` deterministic episodes per seed (`record_gait`; 0: none), whose gait
    symmetry the report shows (compare_gait.png and a table).

    `time_limit`: wall seconds for the whole call; when it passes, the running method checkpoints
    and stops, and the report is written from the curves so far (``meta["complete"]`` False,
    ``meta["done"]`` the iterations each method completed). Calling again resumes.

    `env`: overrides of the task's ``[env]`` parameters (e.g. a shorter ``episode_length``).

    The call holds `out_dir`'s writer lock (`symrl.train.runfolder.run_lock`) throughout, and each
    method's run holds its folder's. SIGTERM or Ctrl-C (`symrl.train.loop.stop_on_signals`), during a
    method's compile too, stops the running method with a checkpoint (or, between methods, starts no
    other), then the report is written; the result's ``stopped`` is then the signal's name,
    ``"SIGTERM"`` or ``"SIGINT"`` (else None). In a multi-process run (`symrl.train.distributed`)
    every process trains and only process 0 locks and writes `out_dir` (its result's ``files`` are
    the others' too, who get none).

    Raises:
        CompareFolderError: `out_dir` holds a method trained with other seeds or settings (only
            `iterations` and the logging settings may change: more iterations continue the runs),
            or one trained past `iterations`.
        FolderLocked: another process is writing `out_dir` or one of its run folders.

    Returns a dict with the table rows, the written files and the metadata (also written to
    compare.json): the command of this call and, per method, the one that trained it (``commands``:
    a method an earlier call added keeps its own), each method's throughput and card (``devices``; a
    method stopped half-way: the card of this call; ``device`` lists them all), the host CPU each
    method ran on (``cpus``, `symrl.train.loop.cpu_description`; a method stopped half-way: this
    call's host), the package versions. CPU runs repeat bit for bit only on the same instruction
    set, so on CPU a folder whose ``cpus`` name another host gets a one-line warning on stderr before
    anything trains.
    """
    import contextlib

    from symrl.train.loop import stop_on_signals
    from symrl.train.sharding import is_writer

    from symrl.envs import load
    from symrl.train.config import TrainConfig, resolve_group

    out = Path(out_dir)
    # bad input (env parameters, --set values) fails here, before the folder and its lock exist
    env_overrides = dict(env or {})
    env_obj = load(task, **env_overrides)
    methods = methods_for(env_obj.spec, methods)
    configs = {m: TrainConfig.from_spec(env_obj.spec, {**(overrides or {}), "method": m}) for m in methods}
    # --group: checked against the spec (a SpecError, one line) and recorded in the spec's order of generators
    configs = {m: c.replace(group=resolve_group(env_obj.spec, c.group)) for m, c in configs.items()}
    with run_lock(out) if is_writer() else contextlib.nullcontext(), stop_on_signals() as stop:
        return _run_compare(task, methods, configs, seeds=seeds, out=out, overrides=overrides, env=env_obj,
                            env_overrides=env_overrides, seed=seed, progress=progress, command=command,
                            time_limit=time_limit, stop=stop, gait_episodes=gait_episodes)


def _run_compare(task: str, methods: Sequence[str], configs: dict, *, seeds: int, out: Path, overrides, env,
                 env_overrides: dict, seed: int, progress: bool, command, time_limit, stop,
                 gait_episodes: int = 0) -> dict:
    import jax

    from symrl.policy.gait import has_gait

    from symrl.train.checkpoint import CHECKPOINT
    from symrl.train.loop import SUMMARY_JSON, Diverged, Stopped, cpu_description, run_training
    from symrl.train.sharding import any_process, is_writer

    stop_at = None if time_limit is None else time.monotonic() + time_limit
    # a method that finished on an earlier call, before summary.json named its card, ran on the
    # card that call's compare.json names
    before = json.loads((out / COMPARE_JSON).read_text()) if (out / COMPARE_JSON).exists() else {}
    throughput, cards, cpus, done, budget, diverged = {}, {}, {}, {}, None, {}
    here, host = str(jax.devices()[0].device_kind), cpu_description()
    kept = _kept_methods(out, before, methods, task=task, seeds=seeds, seed=seed,
                         iterations=next(iter(configs.values())).iterations)
    _check_folder(out, configs, env, task=task, seeds=seeds, seed=seed)
    devices_before = before.get("devices") or {}
    elsewhere = {m: c for m, c in (before.get("cpus") or {}).items()
                 if m in methods and c != host and devices_before.get(m, "cpu") == "cpu"}  # CPU runs only
    if elsewhere and jax.default_backend() == "cpu":
        print(f"symrl compare: warning: {out / COMPARE_JSON}: {', '.join(elsewhere)} ran on "
              f"{'; '.join(sorted(set(elsewhere.values())))}, this host is {host}: env-steps/s will not compare, and "
              "a CPU run repeats bit for bit only on the instruction set it ran on", file=sys.stderr)
    for m, config in configs.items():
        budget = config.iterations
        run_dir = out / m
        if any_process(stop.is_set()):  # between two methods: no process starts the next one
            break
        summary = None
        if not run_finished(run_dir, config.iterations):
            left = None if stop_at is None else max(0.0, stop_at - time.monotonic())
            try:
                summary = run_training(config, env, run_dir, seeds=seeds, seed=seed,
                                       resume=(run_dir / CHECKPOINT).exists(), progress=progress, task=task,
                                       time_limit=left).summary
            except Stopped as e:
                done[m], cards[m], cpus[m] = e.iteration or 0, here, host
                break
            except Diverged as e:  # reported as diverged, not ranked; the other methods still train
                done[m], cards[m], cpus[m] = e.iteration, here, host
                diverged[m] = {"iteration": e.iteration + 1, "quantity": e.quantity, "seed": e.seed}
                print(f"symrl compare: {m}: {e}", file=sys.stderr)
                continue
        if summary is None:  # trained by an earlier call
            summary = json.loads((run_dir / SUMMARY_JSON).read_text())
        throughput[m] = summary.get("env_steps_per_s")
        cards[m] = summary.get("device") or before.get("devices", {}).get(m) or before.get("device")
        if summary.get("cpu"):
            cpus[m] = summary["cpu"]
        done[m] = budget
        if gait_episodes > 0 and has_gait(env) and is_writer() and not stop.is_set():
            record_gait(run_dir, env, seeds, gait_episodes)
    commands = {m: command for m in methods}
    for m in kept:  # methods an earlier call trained into this folder, reported beside this call's
        for into, key in ((throughput, "env_steps_per_s"), (cards, "devices"), (cpus, "cpus"), (done, "done"),
                          (diverged, "diverged")):
            if m in (before.get(key) or {}):
                into[m] = before[key][m]
        commands[m] = (before.get("commands") or {}).get(m, before.get("command"))
    methods = kept + methods
    stopped = stop.reason if stop.is_set() else None
    meta = {
        "task": task, "methods": methods, "seeds": seeds, "seed": seed, "iterations": budget,
        "complete": all(done.get(m) == budget for m in methods), "done": done,
        "overrides": dict(overrides or {}), "env": env_overrides, "command": command,
        "commands": {m: commands[m] for m in methods},
        "env_steps_per_s": throughput, "device": ", ".join(sorted({c for c in cards.values() if c})),
        "devices": cards, "cpus": cpus, "diverged": diverged,
        "versions": _versions(), "python": platform.python_version(),
    }
    result = _report(out, meta) if is_writer() else {"rows": [], "files": {}, "meta": meta}
    # a stop signal while the report was written (or after the last method): the report is whole, the call stopped
    result["stopped"] = stop.reason if stop.is_set() else stopped
    return result


def _kept_methods(out: Path, before: dict, methods: Sequence[str], *, task: str, seeds: int, seed: int,
                  iterations: int) -> list[str]:
    """The methods an earlier call trained into `out` that this call does not name: they stay in the
    report, so a comparison can be run one method per call (``--methods ppo``, then ``--methods sym``).
    They must be the same comparison: task, seeds and budget.

    Raises:
        CompareFolderError: the folder's compare.json differs in task, seeds or iterations from this
            call while keeping other methods, or neither it nor `methods` has ppo (the scale).
    """
    kept = [m for m in before.get("methods", []) if m not in methods]
    if kept:
        for key, want in (("task", task), ("seeds", seeds), ("seed", seed), ("iterations", iterations)):
            if before.get(key) != want:
                raise CompareFolderError(f"{out / COMPARE_JSON}: {key} {before.get(key)!r} (methods "
                                         f"{', '.join(kept)}), this call asks for {want!r}; another --out keeps both")
    if "ppo" not in methods and "ppo" not in kept:
        raise CompareFolderError("--methods must include ppo (the metrics are normalised by PPO), "
                                 f"unless {out} already holds it")
    return kept


def _check_folder(out: Path, configs: dict, env, *, task: str, seeds: int, seed: int) -> None:
    """Raise `CompareFolderError` unless every method `out` already holds is the run this call asks
    for, or its curves would stand in the table under this call's command. Checked before anything
    trains."""
    from symrl.train.checkpoint import CHECKPOINT, read_meta
    from symrl.train.loop import CONFIG_JSON, SUMMARY_JSON, ResumeError, check_same_run, run_meta

    for m, config in configs.items():
        meta = run_meta(config, env, task=task, seeds=seeds, seed=seed)
        for path, read in ((out / m / CONFIG_JSON, lambda p: json.loads(p.read_text())),
                           (out / m / CHECKPOINT, read_meta)):
            if path.exists():
                try:
                    check_same_run(read(path), meta, path, prefix="")
                except ResumeError as e:
                    raise CompareFolderError(f"{e}; another --out keeps both") from None
        # a run finished at another budget whose checkpoint is gone (a fresh clone) would start over
        done_before = out / m / SUMMARY_JSON
        if (done_before.exists() and not (out / m / CHECKPOINT).exists()
                and not run_finished(out / m, config.iterations)):
            n = json.loads(done_before.read_text()).get("iterations")
            raise CompareFolderError(f"{done_before}: {m} finished {n} iterations and has no {CHECKPOINT} to continue "
                                     f"from to {config.iterations}; another --out keeps both")


def rewrite_report(out_dir: str | Path, task: str | None = None) -> dict:
    """The tables and figures of a compare folder again, from its stored curves and compare.json,
    without training (after copying a GPU run's folder back, or when the metrics have changed).
    The metadata (command, device, versions, throughput) is kept as the training run wrote it.

    Raises:
        CompareFolderError: `out_dir` holds no compare.json, or one of another task than `task`.
    """
    out = Path(out_dir)
    _read_meta(out)  # no comparison there: say so before the lock creates the folder
    with run_lock(out):
        meta = _read_meta(out)
        if task is not None and meta.get("task") != task:
            raise CompareFolderError(f"{out / COMPARE_JSON} holds task {meta.get('task')!r}, not {task!r}")
        return _report(out, meta)


def summarise(folders: Sequence[str | Path], out_dir: str | Path) -> dict:
    """One Table 3 over several compare folders (``summary.md``/``.csv``, ``summary_highest.png``,
    ``summary_steps.png``, and ``summary.json`` naming each folder's command and card), from their
    stored curves. Each folder is a group of rows labelled by its name, so two budgets of one task
    (``humanoid-run-cpu64``, ``humanoid-run-cpu64-200``) stand side by side; each is normalised by
    its own PPO. A folder's partial methods are marked as in its own table, and their bars hatched.
    A folder that ``symrl summary --pool`` wrote stands for its pooled comparison: its rows are pooled
    again from the folders its summary.json names, so a summary can gather ten-seed results.
    `out_dir` itself is left out of `folders`, so a glob that matches it (``results/*-pooled --out
    results/summary-cpu-pooled``) can be run again.

    Raises:
        CompareFolderError: a folder without compare.json (or a pooled summary.json), without a
            finished PPO episode, or two folders of the same name.
    """
    rows, sources = [], []
    out = Path(out_dir)
    for folder in _inputs(folders, out):
        label = folder.resolve().name
        if any(s["label"] == label for s in sources):
            raise CompareFolderError(f"{folder}: a second folder named {label!r}; "
                                     "the summary labels rows by folder name")
        parts = _pooled_parts(folder)
        if parts is not None:
            pooled = _pool_rows(parts, label=label)
            rows += pooled["rows"]
            sources.append({"label": label, "folder": str(folder), "task": pooled["task"], "pooled": pooled["folders"],
                            "complete": True, "not_started": []})
            continue
        meta = _read_meta(folder)
        curves, not_started = _started_curves(folder, meta)
        if "ppo" not in curves:
            raise CompareFolderError(f"{folder}: no ppo episode has ended yet, so there is nothing to normalise by")
        rows += summary_table(curves, meta["iterations"], task=label,
                              evaluations=_evaluations(folder, meta, curves))
        sources.append({"label": label, "folder": str(folder), "task": meta["task"], "command": meta.get("command"),
                        "device": meta.get("device"), "hosts": sorted(set(method_hosts(meta).values())),
                        "complete": meta.get("complete"), "not_started": not_started})
    if not rows:
        raise CompareFolderError("no compare folders given")
    files = _write_summary(out, rows, None, {"folders": sources})
    return {"rows": rows, "files": files, "folders": sources}


def pool(folders: Sequence[str | Path], out_dir: str | Path) -> dict:
    """One comparison from several compare folders that ran the same methods and settings on
    disjoint seeds (``--seed 0`` and ``--seed 5``, say): their seeds pooled into one Table 3, its
    evaluation table and Figures 4–6 (``summary.*`` in `out_dir`, with ``summary.json`` naming each
    folder's command and seeds), normalised by the pooled PPO. Only the methods every folder has
    are pooled; ``summary.json`` names the others. `out_dir` itself is left out of `folders`, as in
    `summarise`.

    Raises:
        CompareFolderError: fewer than two folders, a folder that is not a finished comparison, or
            folders that differ in task, budget, settings or log points, or share a seed.
    """
    out = Path(out_dir)
    pooled = _pool_rows(_inputs(folders, out))
    task = pooled["task"]
    files = _write_summary(out, pooled["rows"], {task: pooled["curves"]},
                           {"pooled": True, "task": task, "methods": pooled["methods"], "folders": pooled["folders"]})
    return {"rows": pooled["rows"], "files": files, "folders": pooled["folders"]}


def _inputs(folders: Sequence[str | Path], out: Path) -> list[Path]:
    """`folders` without `out`, which a glob over the results may match."""
    return [f for f in map(Path, folders) if f.resolve() != out.resolve()]


def _write_summary(out: Path, rows, curves, meta: dict) -> dict[str, Path]:
    """`summarise`'s and `pool`'s outputs: the report (``summary.*``) and `meta` with the files' names
    in ``summary.json``."""
    with run_lock(out):
        files = write_report(rows, curves, out, stem="summary",
                             appendix=sources_details(meta["folders"], out, pooled=meta.get("pooled", False)))
        write_json(out / REPORT_JSON, {**meta, "files": {k: Path(v).name for k, v in files.items()}})
    return files


def _pooled_parts(folder: Path) -> list[Path] | None:
    """The compare folders a ``summary --pool`` folder pooled, or None for any other folder. Each is
    looked up as recorded (relative to the working directory then), else inside `folder` (a budget
    folder's seed groups), else beside it."""
    path = folder / REPORT_JSON
    if (folder / COMPARE_JSON).exists() or not path.exists():
        return None
    meta = json.loads(path.read_text())
    if not meta.get("pooled"):
        return None
    parts = []
    for f in meta["folders"]:
        recorded = Path(f["folder"])
        found = next((c for c in (recorded, folder / recorded.name, folder.parent / recorded.name)
                      if (c / COMPARE_JSON).exists()), None)
        if found is None:
            raise CompareFolderError(f"{path}: pooled folder {recorded} not found (nor beside {folder})")
        parts.append(found)
    return parts


def _pool_rows(folders: list[Path], *, label: str | None = None) -> dict:
    """`pool`'s rows (task label `label`, else the task's name), curves, methods and sources."""
    from symrl.train.loop import CONFIG_JSON, ResumeError, check_same_run

    if len(folders) < 2:
        raise CompareFolderError("--pool needs at least two compare folders")
    metas = [_read_meta(f) for f in folders]
    first, base = metas[0], folders[0]
    for f, meta in zip(folders, metas):
        if not meta.get("complete"):
            raise CompareFolderError(f"{f / COMPARE_JSON}: the comparison has not finished; finish it before pooling")
        for key in ("task", "iterations"):
            if meta.get(key) != first.get(key):
                raise CompareFolderError(f"{f / COMPARE_JSON}: {key} {meta.get(key)!r}, but {base / COMPARE_JSON} "
                                         f"has {first.get(key)!r}")
    spans = sorted((m["seed"], m["seed"] + m["seeds"], f) for f, m in zip(folders, metas))
    for (_, end, f), (start, _, g) in zip(spans, spans[1:]):
        if start < end:
            raise CompareFolderError(f"{g / COMPARE_JSON}: its seeds start at {start}, inside those of {f}; "
                                     "pooled seeds must differ")
    methods = [m for m in first["methods"] if all(m in meta["methods"] for meta in metas)]
    if "ppo" not in methods:
        raise CompareFolderError("ppo is not in every folder, so there is nothing to normalise by")
    curves, evaluations = {}, {}
    for m in methods:
        # the same run up to its seeds, as a resume would accept it
        ref = json.loads((base / m / CONFIG_JSON).read_text())
        for f in folders[1:]:
            saved = json.loads((f / m / CONFIG_JSON).read_text())
            try:
                check_same_run(saved, {**ref, "seed": saved["seed"], "seeds": saved["seeds"]}, f / m / CONFIG_JSON,
                               prefix="")
            except ResumeError as e:
                raise CompareFolderError(f"{e} (in {base / m / CONFIG_JSON}); pooled runs differ in their seeds only") \
                    from None
        parts = [load_curves(f / m, meta["seeds"]) for f, meta in zip(folders, metas)]
        for f, c in zip(folders[1:], parts[1:]):
            if not np.array_equal(c.iterations, parts[0].iterations):
                raise CompareFolderError(f"{metrics_file(f / m)}: logged at other iterations than "
                                         f"{metrics_file(base / m)}")
        curves[m] = Curves(np.concatenate([c.returns for c in parts]), parts[0].env_steps, parts[0].iterations)
        evals = [load_evaluation(f / m, meta["seeds"]) for f, meta in zip(folders, metas)]
        if all(e is not None and e.iteration == evals[0].iteration for e in evals):
            evaluations[m] = Evaluation.of(evals[0].iteration, np.concatenate([e.returns.values for e in evals]),
                                           np.concatenate([e.lengths.values for e in evals]))
    rows = summary_table(curves, first["iterations"], task=label or first["task"], evaluations=evaluations)
    sources = [{"folder": str(f), "command": meta.get("command"), "device": meta.get("device"),
                "hosts": sorted({h for m, h in method_hosts(meta).items() if m in methods}),
                "seeds": list(range(meta["seed"], meta["seed"] + meta["seeds"])),
                "left_out": [m for m in meta["methods"] if m not in methods]} for f, meta in zip(folders, metas)]
    return {"rows": rows, "curves": curves, "methods": methods, "task": first["task"], "folders": sources}


def _read_meta(folder: Path) -> dict:
    path = folder / COMPARE_JSON
    if not path.exists():
        raise CompareFolderError(f"{path}: no such file (run the comparison into this folder first)")
    return json.loads(path.read_text())


def _started_curves(out: Path, meta: dict) -> tuple[dict[str, Curves], list[str]]:
    """The curves of `meta`'s methods that have logged iterations (PPO's only once one of its
    episodes has ended: it is the scale), and the methods without."""
    seeds = meta["seeds"]
    curves = {m: c for m in meta["methods"] if (c := load_curves(out / m, seeds)).iterations.size}
    if "ppo" in curves and np.all(np.isnan(curves["ppo"].returns)):
        del curves["ppo"]
    return curves, [m for m in meta["methods"] if m not in curves]


def _evaluations(out: Path, meta: dict, methods) -> dict[str, Evaluation]:
    return {m: e for m in methods if (e := load_evaluation(out / m, meta["seeds"])) is not None}


def _gaits(out: Path, meta: dict, methods) -> dict[str, GaitSummary]:
    return {m: g for m in methods if (g := load_gait(out / m, meta["seeds"])) is not None}


def _report(out: Path, meta: dict) -> dict:
    """Write the report of the methods in `meta` that have logged iterations, and compare.json. The
    curves of the methods that finished `meta`'s budget are packed (`pack_metrics`) after reading."""
    curves, not_started = _started_curves(out, meta)
    diverged = meta.get("diverged") or {}
    curves = {m: c for m, c in curves.items() if m not in diverged}  # marked, not ranked
    not_started = [m for m in not_started if m not in diverged]
    for m in meta["methods"]:
        if run_finished(out / m, meta["iterations"]):
            pack_metrics(out / m)
    rows, files = [], {}
    if "ppo" in curves:
        rows = summary_table(curves, meta["iterations"], task=meta["task"],
                             evaluations=_evaluations(out, meta, curves), gaits=_gaits(out, meta, curves))
        files = write_report(rows, {meta["task"]: curves}, out, not_started=not_started,
                             appendix=run_details(meta), diverged=diverged)
    meta["files"] = {k: str(Path(v).name) for k, v in files.items()}
    write_json(out / COMPARE_JSON, meta)
    return {"rows": rows, "files": files, "meta": meta}


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for pkg in ("jax", "jaxlib", "flax", "optax", "mujoco", "mujoco-mjx", "brax", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out
