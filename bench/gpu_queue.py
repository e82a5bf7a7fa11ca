"""The GPU queue (bench/gpu_queue.toml): which runs are done, which is next, run it, unpack it.

    python bench/gpu_queue.py list                 # every entry and its state
    python bench/gpu_queue.py sizes                # each series' seconds-per-iteration fit and seed groups
    python bench/gpu_queue.py next                 # the next open entry (exit 1: none left)
    python bench/gpu_queue.py run --out DIR        # run the next open entry, write what it made into DIR
    python bench/gpu_queue.py unpack DIR           # what came back: into results/ and bench/records/, pool, pages
    python bench/gpu_queue.py deploy               # symrl sim2sim of the exported policies (CPU), into the pages

`run` is what `bash bench/gpu_run.sh next` calls on the GPU machine. A training entry trains each of
its methods with `symrl compare` (one call a method, seeds vmapped) and after each finished method
writes ``<task>-gpu<envs>-<iterations>.seeds<a>-<b>.tar.gz`` (the seed group's folder without
checkpoints or TensorBoard logs; with each method's best.msgpack where the entry says
keep_best or names the method in export) into DIR, so whatever finished comes back even if the command is
cut short. `unpack` then exports the best seed's policy of each method an entry names in export (ONNX
and its sidecar, `export_policies`) into the budget folder's policies/, a few hundred kB that are committed.
A bench entry writes DIR/bench/records/: bench/profile_iteration.py's and
bench/train_throughput.py's tables, and the card they ran on; a sim entry bench/sim_throughput.py's.
A training entry is done when its folder holds every method finished at the entry's iterations, a
bench or sim entry when its tables are in bench/records/ with the entry's commands; committing what
`unpack` wrote marks it so. The records' folder is `RECORDS` (bench/records_index.py, which writes
its index); this script reads no other path in it but `RECORD`'s.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tarfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the scripts beside this one

from records_index import RECORDS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
QUEUE = ROOT / "bench" / "gpu_queue.toml"


@dataclass(frozen=True)
class Bench:
    """A throughput entry: a profile of one iteration of each of `profile`, then the training
    throughput of `methods` (one seed each), brax's PPO, five vmapped seeds of ppo and the sim-only
    ceiling, on `task` at its own batch."""

    index: int
    task: str
    methods: tuple[str, ...]
    profile: tuple[str, ...]

    def commands(self) -> dict[str, str]:
        """Record (bench/records/ file) -> the command that writes it (as the file records it)."""
        t = self.task
        profile, train = f"{RECORDS}/profile_gpu_{t}.md", f"{RECORDS}/train_gpu_{t}.md"
        return {profile: f"python bench/profile_iteration.py --task {t} --methods {','.join(self.profile)} "
                         f"--out {profile}",
                train: f"python bench/train_throughput.py --task {t} --iterations 5 --methods "
                       f"{','.join(self.methods)} --seeds 5 --out {train}"}

    def done(self, root: Path = ROOT) -> bool:
        return all((root / f).exists() and c in (root / f).read_text() for f, c in self.commands().items())

    def describe(self) -> str:
        return (f"#{self.index} {self.task} throughput: profile {', '.join(self.profile)}; "
                f"train {', '.join(self.methods)}, brax ppo, 5 seeds, sim-only")

    @property
    def folder(self) -> str:
        return RECORDS


@dataclass(frozen=True)
class Sim:
    """A sim-only entry: env-steps/s of `tasks` at `num_envs` under random actions
    (bench/sim_throughput.py), the ceiling each task's training throughput is measured against."""

    index: int
    tasks: tuple[str, ...]
    num_envs: int
    name: str

    def commands(self) -> dict[str, str]:
        f = f"{RECORDS}/sim_gpu_{self.name}_{self.num_envs}.md"
        return {f: f"python bench/sim_throughput.py --tasks {','.join(self.tasks)} --num-envs {self.num_envs} "
                   f"--steps 32 --repeats 3 --out {f}"}

    done = Bench.done

    def describe(self) -> str:
        return f"#{self.index} sim-only at {self.num_envs} envs: {', '.join(self.tasks)}"

    @property
    def folder(self) -> str:
        return RECORDS


@dataclass(frozen=True)
class Entry:
    index: int
    task: str
    iterations: int
    seeds: tuple[int, ...]
    methods: tuple[str, ...]
    num_envs: int
    keep_best: bool = False
    """Whether the archive keeps each method's best.msgpack (git-ignored; e.g. for `symrl eval --video`)."""
    export: tuple[str, ...] = ()
    """Methods whose best.msgpack comes back for `export_policies` (the best seed's policy as ONNX)."""
    group: tuple[str, ...] = ()
    """The generators a run keeps (`symrl compare --group`), () for the spec's whole group."""

    @property
    def budget_folder(self) -> str:
        """The folder of all seed groups of this task, group and budget, relative to the repository root."""
        group = "".join(f"-{g}" for g in self.group)
        return f"results/{self.task}{group}-gpu{self.num_envs}-{self.iterations}"

    @property
    def folder(self) -> str:
        return f"{self.budget_folder}/{group_name(self.seeds)}"

    def done(self, root: Path = ROOT) -> bool:
        from symrl.compare.runner import run_finished

        return all(run_finished(root / self.folder / m, self.iterations) for m in self.methods)

    def describe(self) -> str:
        group = f" (group {','.join(self.group)})" if self.group else ""
        return (f"#{self.index} {self.task}{group} {self.iterations} it., seeds {_span(self.seeds)}: "
                f"{', '.join(self.methods)}")


def group_name(seeds) -> str:
    return f"seeds{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"seeds{seeds[0]}"


def _span(seeds) -> str:
    return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


RECORD = ROOT / RECORDS / "iteration_gpu.json"
"""Seconds per iteration measured on a GPU (bench/iteration_time.py), the sizes of `Series` groups."""

BUDGET_S = 540
"""One command's wall-clock budget: 9 minutes, inside the GPU machine's 10-minute limit."""

SETUP_S = 30
"""A command's fixed cost beside its compiles: installing the wheels, the report and its plots (measured:
op3-locomotion sym, 1 seed x 1500 iterations on an H200, 520 s in all, 427 s of them iterations, 35 s the
first iteration's compile)."""


def measured_points(task: str, root: Path = ROOT, record: Path | None = None) -> list[dict]:
    """Every GPU measurement of `task`'s iteration time: the record's rows (bench/iteration_time.py) and
    each finished GPU run folder's summary.json (results/<task>-gpu*/...); each a dict of method, seeds,
    s_per_iteration, first_iteration_s, flags ("default" or "deterministic") and source."""
    import json

    record = record or root / RECORDS / RECORD.name
    points = []
    if record.exists():
        data = json.loads(record.read_text())
        for r in data["rows"]:  # a row measured on a CPU (a smoke test of the script) sizes nothing
            if r["task"] == task and str(r.get("device", data.get("device", ""))).lower() != "cpu":
                points.append({k: r[k] for k in ("method", "seeds", "s_per_iteration", "first_iteration_s", "flags")}
                              | {"source": record.name})
    for summary in sorted((root / "results").glob(f"{task}-gpu*/seeds*/*/summary.json")):
        d = json.loads(summary.read_text())
        if d.get("task") != task or not d.get("env_steps_per_s") or str(d.get("device", "cpu")).lower() == "cpu":
            continue
        cfg = d["config"]
        points.append({"method": d["method"], "seeds": d["seeds"], "first_iteration_s": d["first_iteration_s"],
                       "s_per_iteration": cfg["num_envs"] * cfg["unroll_length"] * d["seeds"] / d["env_steps_per_s"],
                       "flags": "deterministic" if cfg.get("deterministic") else "default",
                       "source": str(summary.parent.relative_to(root))})
    return points


@dataclass(frozen=True)
class Fit:
    """Seconds per iteration at n vmapped seeds, t(n) = intercept + slope * n, from the slowest measured
    method at each measured seed count (default XLA flags only), from `low` seeds up; with a single
    measured count k, t(n) = t(k) n / k (the batch already fills the card). Below `low`, t(low) bounds it
    (fewer seeds are never slower)."""

    intercept: float
    slope: float
    low: int
    first_iteration_s: float

    def seconds(self, seeds: int, iterations: int) -> float:
        """The whole command: two compiles (training and evaluation programs), the iterations, setup."""
        return SETUP_S + 2 * self.first_iteration_s + iterations * (self.intercept + self.slope * max(seeds, self.low))


def fit(points: list[dict], methods: tuple[str, ...]) -> Fit | None:
    """`Fit` of the points of `methods` (None where some method has no default-flag measurement)."""
    pts = [p for p in points if p["flags"] == "default" and p["method"] in methods]
    if not pts or {p["method"] for p in pts} != set(methods):
        return None
    slowest = {}
    for p in pts:
        slowest[p["seeds"]] = max(slowest.get(p["seeds"], 0.0), p["s_per_iteration"])
    first = max(p["first_iteration_s"] for p in pts)
    counts = sorted(slowest)
    if len(counts) == 1:
        k = counts[0]
        return Fit(0.0, slowest[k] / k, k, first)
    n = len(counts)
    mx, my = sum(counts) / n, sum(slowest.values()) / n
    slope = sum((c - mx) * (slowest[c] - my) for c in counts) / sum((c - mx) ** 2 for c in counts)
    intercept = my - slope * mx
    if intercept < 0:  # never below proportional
        intercept, slope = 0.0, max(slowest[c] / c for c in counts)
    return Fit(intercept, slope, counts[0], first)


def group_size(f: Fit | None, iterations: int, most: int) -> int:
    """The most seeds (at most `most`) whose command fits `BUDGET_S` by `f`; 0 if none does or `f` is
    None (the task must be measured first)."""
    if f is None:
        return 0
    return max((n for n in range(1, most + 1) if f.seconds(n, iterations) <= BUDGET_S), default=0)


@dataclass(frozen=True)
class Measure:
    """The seconds per iteration of `methods` on `task` at 1 and 3 vmapped seeds, default XLA flags
    (bench/iteration_time.py into bench/records/iteration_gpu.json): what a `Series` is sized from."""

    index: int
    task: str
    methods: tuple[str, ...]

    def commands(self) -> dict[str, str]:
        return {RECORD.name + f" ({s} seed{'s' * (s > 1)})": f"python bench/iteration_time.py --tasks {self.task} "
                f"--methods {','.join(self.methods)} --seeds {s} --out {RECORDS}/{RECORD.name}" for s in (1, 3)}

    def done(self, root: Path = ROOT) -> bool:
        got = {(p["method"], p["seeds"]) for p in measured_points(self.task, root) if p["flags"] == "default"}
        return {(m, s) for m in self.methods for s in (1, 3)} <= got

    def describe(self) -> str:
        return f"#{self.index} {self.task}: measure seconds per iteration of {', '.join(self.methods)} at 1 and 3 seeds"

    folder = RECORDS


@dataclass(frozen=True)
class TooLong:
    """A `Series` step that cannot run: one seed of its budget takes `seconds` by the measurements, more
    than one command's `BUDGET_S` (the queue goes on past it)."""

    series: "Series"
    seconds: float


@dataclass(frozen=True)
class Series:
    """`methods` on seeds 0..seeds-1 of `task` at `iterations`, in seed groups of as many vmapped seeds as
    one command fits (`group_size`, from the measured seconds per iteration), one command a method and
    group. A group folder that exists (from an earlier entry or size) is finished as it is; the next
    group starts at the first seed no group folder holds. Its step is a `Measure` while the task's
    methods lack a measurement, else an `Entry`."""

    index: int
    task: str
    iterations: int
    seeds: int
    methods: tuple[str, ...]
    num_envs: int
    keep_best: bool = False
    export: tuple[str, ...] = ()
    group: tuple[str, ...] = ()

    budget_folder = Entry.budget_folder
    folder = Entry.budget_folder

    def groups(self, root: Path = ROOT) -> list[tuple[int, ...]]:
        """The seed groups that have a folder, in seed order."""
        found = []
        for d in (root / self.budget_folder).glob("seeds*"):
            a, _, b = d.name.removeprefix("seeds").partition("-")
            if a.isdigit() and (not b or b.isdigit()):
                found.append(tuple(range(int(a), int(b or a) + 1)))
        return sorted(found)

    def step(self, root: Path = ROOT) -> Entry | Measure | None:
        """What runs next: a missing method of an existing group, the next group's first method, the
        measurement it needs, or None when every seed has every method."""
        from symrl.compare.runner import run_finished

        groups = self.groups(root)
        for g in groups:
            if g[0] >= self.seeds:
                continue
            for m in self.methods:
                e = Entry(self.index, self.task, self.iterations, g, (m,), self.num_envs, self.keep_best,
                          self.export, self.group)
                if not run_finished(root / e.folder / m, self.iterations):
                    return e
        held = {s for g in groups for s in g}
        free = [s for s in range(self.seeds) if s not in held]
        if not free:
            return None
        start = free[0]
        most = next((s for s in range(start, self.seeds) if s in held), self.seeds) - start
        f = fit(measured_points(self.task, root), self.methods)
        n = group_size(f, self.iterations, most)
        if n == 0:
            return TooLong(self, f.seconds(1, self.iterations)) if f and f.low == 1 else \
                Measure(self.index, self.task, self.methods)
        return Entry(self.index, self.task, self.iterations, tuple(range(start, start + n)), (self.methods[0],),
                     self.num_envs, self.keep_best, self.export, self.group)

    def done(self, root: Path = ROOT) -> bool:
        return self.step(root) is None

    def describe(self, root: Path = ROOT) -> str:
        group = f" (group {','.join(self.group)})" if self.group else ""
        head = (f"#{self.index} {self.task}{group} {self.iterations} it., seeds 0-{self.seeds - 1}: "
                f"{', '.join(self.methods)}")
        step = self.step(root)
        if step is None:
            return head
        if isinstance(step, TooLong):
            return f"{head}; skipped: one seed needs ~{step.seconds:.0f} s, over one command's {BUDGET_S} s"
        if isinstance(step, Measure):
            return f"{head}; next: measure seconds per iteration"
        return f"{head}; next: {step.methods[0]} on seeds {_span(step.seeds)}"


def load_queue(path: Path = QUEUE) -> list[Entry | Bench | Sim]:
    """The entries of `path`; one line naming the entry and field on a malformed one (ValueError)."""
    from symrl.methods import METHOD_NAMES
    from symrl.symmetry import SpecError, load_spec

    data = tomllib.loads(path.read_text())
    entries = []
    for i, raw in enumerate(data.get("run", []), start=1):
        where = f"{path.name}: run #{i}"
        kind = raw.get("kind", "train")
        fields = {"train": {"task", "iterations", "seeds", "methods", "keep_best", "export", "group"},
                  "bench": {"task", "methods", "profile"},
                  "sim": {"tasks", "num_envs", "name"}}
        if kind not in fields:
            raise ValueError(f"{where}: kind must be 'train', 'bench' or 'sim', got {kind!r}")
        unknown = set(raw) - fields[kind] - {"kind"}
        if unknown:
            raise ValueError(f"{where}: unknown field {sorted(unknown)[0]!r}")
        if kind == "sim":
            tasks = tuple(raw.get("tasks", ()))
            if not tasks or "name" not in raw:
                raise ValueError(f"{where}: a sim entry needs tasks and a name")
            for t in tasks:
                load_spec(t, warn=False)
            entries.append(Sim(i, tasks, int(raw.get("num_envs", 4096)), str(raw["name"])))
            continue
        if kind == "bench":
            named = list(raw.get("methods", ())) + list(raw.get("profile", ()))
            bad = [m for m in named if m.split(":")[0] not in METHOD_NAMES]
            if bad or not named:
                raise ValueError(f"{where}: unknown method {bad[0] if bad else ''!r}")
            load_spec(raw["task"], warn=False)
            entries.append(Bench(i, raw["task"], tuple(raw.get("methods", ())), tuple(raw.get("profile", ()))))
            continue
        methods = tuple(raw.get("methods", ()))
        bad = [m for m in methods if m not in METHOD_NAMES]
        if bad or not methods:
            raise ValueError(f"{where}: methods: unknown method {bad[0] if bad else ''!r}")
        spec = load_spec(raw["task"], warn=False)
        if not isinstance(raw.get("keep_best", False), bool):
            raise ValueError(f"{where}: keep_best must be true or false, got {raw['keep_best']!r}")
        export = tuple(raw.get("export", ()))
        if not set(export) <= set(methods):
            raise ValueError(f"{where}: export: {sorted(set(export) - set(methods))[0]!r} is not one of its "
                             "methods")
        group = tuple(raw.get("group", ()))
        if group:
            try:
                spec.subgroup(group)
            except SpecError as e:
                raise ValueError(f"{where}: group: {e.problem}") from None
        seeds = raw.get("seeds", ())
        if isinstance(seeds, int) and not isinstance(seeds, bool):
            if seeds < 1:
                raise ValueError(f"{where}: seeds must be a positive count or a list, got {seeds}")
            entries.append(Series(i, raw["task"], int(raw["iterations"]), seeds, methods,
                                  int(spec.train["num_envs"]), raw.get("keep_best", False), export, group))
            continue
        seeds = tuple(seeds)
        if not seeds or list(seeds) != list(range(seeds[0], seeds[0] + len(seeds))):
            raise ValueError(f"{where}: seeds must be consecutive integers, got {list(seeds)}")
        entries.append(Entry(i, raw["task"], int(raw["iterations"]), seeds, methods, int(spec.train["num_envs"]),
                             raw.get("keep_best", False), export, group))
    for e in (e for e in entries if isinstance(e, Entry)):  # a group folder: ppo must be trained there first
        first = next(f for f in entries if f.folder == e.folder)
        if "ppo" not in first.methods:
            raise ValueError(f"{path.name}: run #{first.index}: the first entry of {first.folder} must train ppo")
    for e in (e for e in entries if isinstance(e, Series)):  # a series that opens groups trains ppo in them first
        first = next(f for f in entries if isinstance(f, Series) and f.budget_folder == e.budget_folder)
        if first.methods[0] != "ppo" or e.seeds > first.seeds and e.methods[0] != "ppo":
            raise ValueError(f"{path.name}: run #{e.index}: a series opening seed groups of {e.budget_folder} must "
                             "train ppo first")
    return entries


def next_entry(entries: list, root: Path = ROOT):
    """The first open entry, a `Series` as its next step (an `Entry` or a `Measure`)."""
    for e in entries:
        step = e.step(root) if isinstance(e, Series) else (None if e.done(root) else e)
        if step is not None and not isinstance(step, TooLong):
            return step
    return None


def archive_name(entry: Entry) -> str:
    return f"{Path(entry.budget_folder).name}.{group_name(entry.seeds)}.tar.gz"


def pack(entry: Entry, out: Path, root: Path = ROOT) -> Path:
    """The entry's seed-group folder, without checkpoints (the last; the best unless `keep_best` or
    the method is in `export`) and TensorBoard logs, as one archive in `out`."""
    path = out / archive_name(entry)
    skip = {"checkpoint.msgpack", "tb"}

    def keep(info):
        name = Path(info.name)
        if name.name in skip or name.name == "best.msgpack" and not (
                entry.keep_best or name.parent.name in entry.export):
            return None
        return info

    with tarfile.open(path, "w:gz") as tar:
        tar.add(root / entry.folder, arcname=entry.folder, filter=keep)
    return path


def run_bench(entry: Bench | Sim, out: Path) -> int:
    """Each of the entry's commands, writing under ``out/bench/records/`` (a failure does not stop the next)."""
    (out / RECORDS).mkdir(parents=True, exist_ok=True)
    rc = 0
    for f, command in entry.commands().items():
        args = command.split()[1:]  # "python" -> this interpreter
        args[args.index("--out") + 1] = str(out / f)
        rc = subprocess.call([sys.executable, *args], cwd=ROOT) or rc
    return rc


def run_measure(entry: Measure, out: Path) -> int:
    """Both of the entry's measurements into the repository's record, then the record into
    ``out/bench/records/``."""
    (out / RECORDS).mkdir(parents=True, exist_ok=True)
    rc = 0
    for command in entry.commands().values():
        rc = subprocess.call([sys.executable, *command.split()[1:]], cwd=ROOT) or rc
    for f in (RECORD, RECORD.with_suffix(".md")):
        if f.exists():
            shutil.copyfile(f, out / RECORDS / f.name)
    return rc


def run(entry, out: Path) -> int:
    """Run `entry`: a bench entry's commands, a measurement, or a training entry (one `symrl compare`
    call a method), packing the folder after each method."""
    out.mkdir(parents=True, exist_ok=True)
    print(f"gpu queue: running {entry.describe()}", flush=True)
    if isinstance(entry, Measure):
        return run_measure(entry, out)
    if isinstance(entry, (Bench, Sim)):
        return run_bench(entry, out)
    from symrl.compare.runner import run_finished

    for m in entry.methods:
        if run_finished(ROOT / entry.folder / m, entry.iterations):
            continue
        cmd = [sys.executable, "-m", "symrl.cli", "compare", entry.task, "--methods", m,
               "--seeds", str(len(entry.seeds)), "--seed", str(entry.seeds[0]),
               "--iterations", str(entry.iterations), "--out", entry.folder, "--no-progress"]
        cmd += ["--group", ",".join(entry.group)] if entry.group else []
        # first the training alone, packed at once; then the same command again, which trains nothing
        # and records the gait of a walking task (seconds to a minute): a command cut short there
        # still brings the trained method back
        rc = subprocess.call(cmd + ["--gait-episodes", "0"], cwd=ROOT)
        if rc != 0:
            print(f"gpu queue: {m} exited {rc}", file=sys.stderr)
            return rc
        pack(entry, out)
        rc = subprocess.call(cmd, cwd=ROOT)
        if rc != 0:
            print(f"gpu queue: {m}'s gait exited {rc}", file=sys.stderr)
            return rc
        pack(entry, out)
    return 0


def unpack(src: Path, root: Path = ROOT) -> list[str]:
    """Copy the bench tables in ``src/bench/records/`` into ``root/bench/records/`` (with ``card.txt``
    beside the training-throughput table as ``<name>_card.txt``), extract every archive `run` wrote in
    `src` into `root`, then pool each budget folder's finished seed groups into its summary
    (``symrl summary --pool``); returns the files and folders written."""
    from symrl.compare.runner import CompareFolderError, pool

    written = []
    got = src / RECORDS if (src / RECORDS).is_dir() else src / "bench"  # src/bench/: a run from before the move
    if got.is_dir():
        (root / RECORDS).mkdir(parents=True, exist_ok=True)
    if (got / RECORD.name).exists():  # the measurements: rows merged into the record here
        import json

        mine = root / RECORDS / RECORD.name
        theirs = json.loads((got / RECORD.name).read_text())
        if mine.exists():
            key = lambda r: (r["task"], r["method"], r["seeds"], r["flags"], r.get("device"))  # noqa: E731
            new = {key(r) for r in theirs["rows"]}
            ours = json.loads(mine.read_text())
            theirs["rows"] = [r for r in ours["rows"] if key(r) not in new] + theirs["rows"]
            theirs["commands"] = list(dict.fromkeys(ours.get("commands", []) + theirs.get("commands", [])))
        mine.write_text(json.dumps(theirs, indent=2))
        from iteration_time import markdown

        mine.with_suffix(".md").write_text(markdown(theirs))
        written.append(f"{RECORDS}/{RECORD.name}")
    for table in sorted(got.glob("*_gpu_*.md")) + sorted(got.glob("*_gpu_*.json")):
        shutil.copyfile(table, root / RECORDS / table.name)
        written.append(f"{RECORDS}/{table.name}")
        if table.name.startswith("train_gpu_") and table.suffix == ".md" and (got / "card.txt").exists():
            shutil.copyfile(got / "card.txt", root / RECORDS / f"{table.stem}_card.txt")
    for archive in sorted(src.glob("*.tar.gz")):
        with tarfile.open(archive) as tar:
            names = tar.getnames()
            if not names or any(not n.startswith("results/") or ".." in Path(n).parts for n in names):
                raise ValueError(f"{archive}: not an archive of results/ folders")
            tar.extractall(root, filter="data")
        written.append(names[0].split("/")[0] + "/" + names[0].split("/")[1])
    for budget in sorted({w for w in written if w.startswith("results/")}):
        groups = sorted(p for p in (root / budget).glob("seeds*") if (p / "compare.json").exists())
        if len(groups) > 1:
            try:
                pool([p.relative_to(root) for p in groups], Path(budget))
            except CompareFolderError as e:
                print(f"gpu queue: {budget}: not pooled yet: {e}")
    return written


def export_policies(budget: str, methods, root: Path = ROOT) -> list[str]:
    """Per method of `methods`: the seed with the highest best-evaluation return among the seed
    groups of `budget` (a folder relative to `root`) that hold its best.msgpack, exported with
    `symrl.policy.export.export_onnx` into ``<budget>/policies/`` (`symrl.compare.pages.POLICIES`), unless
    the policy there came from a return as high or higher; returns the files written."""
    import json
    import math

    from symrl.compare.pages import POLICIES
    from symrl.policy import load
    from symrl.policy.export import export_onnx
    from symrl.train.checkpoint import read_meta

    out = root / budget / POLICIES
    index_path = out / "index.json"
    index = json.loads(index_path.read_text()) if index_path.exists() else {}
    written = []
    for m in methods:
        best = None  # (return, group folder, seed index, the run's first seed)
        for group in sorted((root / budget).glob("seeds*")):
            if (group / m / "best.msgpack").is_file():
                meta = read_meta(group / m / "best.msgpack")
                for i, r in enumerate(meta["best_returns"]):
                    if math.isfinite(r) and (best is None or r > best[0]):
                        best = (float(r), group, i, int(meta.get("seed", 0)))
        if best is None or m in index and index[m]["best_return"] >= best[0]:
            continue
        ret, group, i, first = best
        pi = load(group / m, seed=i, checkpoint="best")
        onnx, side = export_onnx(pi, out / f"{m}.onnx")
        sidecar = json.loads(side.read_text())  # the checkpoint as the repository names it, not this machine
        sidecar["checkpoint"] = str(Path(pi.checkpoint).resolve().relative_to(root.resolve()))
        side.write_text(json.dumps(sidecar, indent=2) + "\n")
        index[m] = {"group": group.name, "seed": first + i, "iteration": pi.iteration, "best_return": ret,
                    "onnx_bytes": onnx.stat().st_size}
        written += [str(onnx.relative_to(root)), str(side.relative_to(root))]
    if written:
        index_path.write_text(json.dumps(dict(sorted(index.items())), indent=2) + "\n")
        written.append(str(index_path.relative_to(root)))
    return written


def deploy_policies(budget: str, episodes: int = 8, root: Path = ROOT) -> list[str]:
    """`symrl sim2sim` of each exported policy of `budget` (``<budget>/policies/<method>.onnx``) over
    `episodes` episodes, beside the MJX evaluation of its checkpoint where best.msgpack is at hand,
    into ``<method>.sim2sim.json`` (the results page's policy table); a policy whose file already
    holds this seed, iteration and episode count is left as it is. Returns the files written."""
    import json

    from symrl.compare.pages import POLICIES

    folder = root / budget / POLICIES
    index = json.loads((folder / "index.json").read_text()) if (folder / "index.json").exists() else {}
    written = []
    for m, e in sorted(index.items()):
        out = folder / f"{m}.sim2sim.json"
        if out.exists():
            old = json.loads(out.read_text())
            if (old.get("iteration"), old["sim2sim"]["episodes"]) == (e["iteration"], episodes):
                continue
        side = json.loads((folder / f"{m}.json").read_text())
        cmd = [sys.executable, "-m", "symrl.cli", "sim2sim", str(folder / f"{m}.onnx"), "--episodes", str(episodes),
               "--json", "--out", str(folder / f"{m}-sim2sim")]
        if (root / side["checkpoint"]).is_file():
            cmd += ["--run", str((root / side["checkpoint"]).parent), "--checkpoint", "best",
                    "--policy-seed", str(side["seed_index"])]
        done = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
        if done.returncode != 0:
            print(f"gpu queue: sim2sim of {folder / m}.onnx exited {done.returncode}: {done.stderr.strip()}",
                  file=sys.stderr)
            continue
        out.write_text(done.stdout)
        written.append(str(out.relative_to(root)))
    return written


def refresh_pages() -> int:
    """docs/results.md, results/README.md and the README's results block, from the folders; the index of
    bench/records/."""
    import records_index
    from symrl.compare import pages

    rc = pages.main([])
    return records_index.main([]) or rc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list")
    sub.add_parser("sizes")
    sub.add_parser("next")
    sub.add_parser("deploy", help="symrl sim2sim of every exported policy not run yet (CPU, minutes a policy)")
    r = sub.add_parser("run")
    r.add_argument("--out", type=Path, required=True)
    u = sub.add_parser("unpack")
    u.add_argument("src", type=Path)
    args = ap.parse_args(argv)
    import os

    os.chdir(ROOT)  # the queue's folders and the pooled summaries name paths from the repository root
    sys.path.insert(0, str(ROOT))
    entries = load_queue()
    if args.cmd == "list":
        for e in entries:
            print(f"{'done' if e.done() else 'open'}  {e.describe()}  -> {e.folder}")
        return 0
    if args.cmd == "sizes":  # what each series' groups are sized from
        for e in (e for e in entries if isinstance(e, Series)):
            f = fit(measured_points(e.task), e.methods)
            n = group_size(f, e.iterations, e.seeds)
            print(f"#{e.index} {e.task} {e.iterations} it. ({', '.join(e.methods)}): " + (
                f"t(n) = {f.intercept:.3f} + {f.slope:.3f} n s/iteration from {f.low} seeds up; {n} seed(s) a "
                f"command, ~{f.seconds(n, e.iterations):.0f} s" if f and n else "not measured enough: measure first"))
        return 0
    if args.cmd == "unpack":
        written = unpack(args.src)
        for w in written:
            print(f"unpacked into {w}")
        for e in (e for e in entries if isinstance(e, (Entry, Series)) and e.export):
            if e.budget_folder in written:
                for w in export_policies(e.budget_folder, e.export):
                    print(f"exported {w}")
        return refresh_pages()
    if args.cmd == "deploy":
        for e in (e for e in entries if isinstance(e, (Entry, Series)) and e.export):
            for w in deploy_policies(e.budget_folder):
                print(f"wrote {w}")
        return refresh_pages()
    entry = next_entry(entries)
    if entry is None:
        print("gpu queue: every entry is done")
        return 1
    if args.cmd == "next":
        print(entry.describe())
        return 0
    return run(entry, args.out)


if __name__ == "__main__":
    sys.exit(main())
