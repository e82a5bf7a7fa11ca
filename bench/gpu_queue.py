"""The GPU queue (bench/gpu_queue.toml): which runs are done, which is next, run it, unpack it.

    python bench/gpu_queue.py list                 # every entry and its state
    python bench/gpu_queue.py next                 # the next open entry (exit 1: none left)
    python bench/gpu_queue.py run --out DIR        # run the next open entry, write what it made into DIR
    python bench/gpu_queue.py unpack DIR           # what came back: into results/ and bench/, pool, pages

`run` is what `bash bench/gpu_run.sh next` calls on the GPU machine. A training entry trains each of
its methods with `symrl compare` (one call a method, seeds vmapped) and after each finished method
writes ``<task>-gpu<envs>-<iterations>.seeds<a>-<b>.tar.gz`` (the seed group's folder without
checkpoints or TensorBoard logs; with each method's best.msgpack where the entry says
keep_best) into DIR, so whatever finished comes back even if the command is
cut short. A bench entry writes DIR/bench/: bench/profile_iteration.py's and
bench/train_throughput.py's tables, and the card they ran on; a sim entry bench/sim_throughput.py's.
A training entry is done when its folder holds every method finished at the entry's iterations, a
bench or sim entry when its tables are in bench/ with the entry's commands; committing what `unpack`
wrote marks it so.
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
        """bench/ file -> the command that writes it (as the file records it)."""
        t = self.task
        return {f"bench/profile_gpu_{t}.md": f"python bench/profile_iteration.py --task {t} --methods "
                                              f"{','.join(self.profile)} --out bench/profile_gpu_{t}.md",
                f"bench/train_gpu_{t}.md": f"python bench/train_throughput.py --task {t} --iterations 5 --methods "
                                           f"{','.join(self.methods)} --seeds 5 --out bench/train_gpu_{t}.md"}

    def done(self, root: Path = ROOT) -> bool:
        return all((root / f).exists() and c in (root / f).read_text() for f, c in self.commands().items())

    def describe(self) -> str:
        return (f"#{self.index} {self.task} throughput: profile {', '.join(self.profile)}; "
                f"train {', '.join(self.methods)}, brax ppo, 5 seeds, sim-only")

    @property
    def folder(self) -> str:
        return "bench"


@dataclass(frozen=True)
class Sim:
    """A sim-only entry: env-steps/s of `tasks` at `num_envs` under random actions
    (bench/sim_throughput.py), the ceiling each task's training throughput is measured against."""

    index: int
    tasks: tuple[str, ...]
    num_envs: int
    name: str

    def commands(self) -> dict[str, str]:
        f = f"bench/sim_gpu_{self.name}_{self.num_envs}.md"
        return {f: f"python bench/sim_throughput.py --tasks {','.join(self.tasks)} --num-envs {self.num_envs} "
                   f"--steps 32 --repeats 3 --out {f}"}

    done = Bench.done

    def describe(self) -> str:
        return f"#{self.index} sim-only at {self.num_envs} envs: {', '.join(self.tasks)}"

    @property
    def folder(self) -> str:
        return "bench"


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

    @property
    def budget_folder(self) -> str:
        """The folder of all seed groups of this task and budget, relative to the repository root."""
        return f"results/{self.task}-gpu{self.num_envs}-{self.iterations}"

    @property
    def folder(self) -> str:
        return f"{self.budget_folder}/{group_name(self.seeds)}"

    def done(self, root: Path = ROOT) -> bool:
        from symrl.compare.runner import run_finished

        return all(run_finished(root / self.folder / m, self.iterations) for m in self.methods)

    def describe(self) -> str:
        return f"#{self.index} {self.task} {self.iterations} it., seeds {_span(self.seeds)}: {', '.join(self.methods)}"


def group_name(seeds) -> str:
    return f"seeds{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"seeds{seeds[0]}"


def _span(seeds) -> str:
    return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


def load_queue(path: Path = QUEUE) -> list[Entry | Bench | Sim]:
    """The entries of `path`; one line naming the entry and field on a malformed one (ValueError)."""
    from symrl.symmetry import load_spec
    from symrl.train.command import METHOD_NAMES

    data = tomllib.loads(path.read_text())
    entries = []
    for i, raw in enumerate(data.get("run", []), start=1):
        where = f"{path.name}: run #{i}"
        kind = raw.get("kind", "train")
        fields = {"train": {"task", "iterations", "seeds", "methods", "keep_best"},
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
        seeds = tuple(raw.get("seeds", ()))
        if not seeds or list(seeds) != list(range(seeds[0], seeds[0] + len(seeds))):
            raise ValueError(f"{where}: seeds must be consecutive integers, got {list(seeds)}")
        methods = tuple(raw.get("methods", ()))
        bad = [m for m in methods if m not in METHOD_NAMES]
        if bad or not methods:
            raise ValueError(f"{where}: methods: unknown method {bad[0] if bad else ''!r}")
        spec = load_spec(raw["task"], warn=False)
        if not isinstance(raw.get("keep_best", False), bool):
            raise ValueError(f"{where}: keep_best must be true or false, got {raw['keep_best']!r}")
        entries.append(Entry(i, raw["task"], int(raw["iterations"]), seeds, methods, int(spec.train["num_envs"]),
                             raw.get("keep_best", False)))
    for e in (e for e in entries if isinstance(e, Entry)):  # a group folder: ppo must be trained there first
        first = next(f for f in entries if f.folder == e.folder)
        if "ppo" not in first.methods:
            raise ValueError(f"{path.name}: run #{first.index}: the first entry of {first.folder} must train ppo")
    return entries


def next_entry(entries: list, root: Path = ROOT):
    return next((e for e in entries if not e.done(root)), None)


def archive_name(entry: Entry) -> str:
    return f"{Path(entry.budget_folder).name}.{group_name(entry.seeds)}.tar.gz"


def pack(entry: Entry, out: Path, root: Path = ROOT) -> Path:
    """The entry's seed-group folder, without checkpoints (the last; the best unless `keep_best`) and
    TensorBoard logs, as one archive in `out`."""
    path = out / archive_name(entry)
    skip = {"checkpoint.msgpack", "tb"} | (set() if entry.keep_best else {"best.msgpack"})
    with tarfile.open(path, "w:gz") as tar:
        tar.add(root / entry.folder, arcname=entry.folder,
                filter=lambda info: None if Path(info.name).name in skip else info)
    return path


def run_bench(entry: Bench | Sim, out: Path) -> int:
    """Each of the entry's commands, writing under ``out/bench/`` (a failure does not stop the next)."""
    (out / "bench").mkdir(parents=True, exist_ok=True)
    rc = 0
    for f, command in entry.commands().items():
        args = command.split()[1:]  # "python" -> this interpreter
        args[args.index("--out") + 1] = str(out / f)
        rc = subprocess.call([sys.executable, *args], cwd=ROOT) or rc
    return rc


def run(entry, out: Path) -> int:
    """Run `entry`: a bench entry's commands, or a training entry (one `symrl compare` call a method),
    packing the folder after each method."""
    out.mkdir(parents=True, exist_ok=True)
    print(f"gpu queue: running {entry.describe()}", flush=True)
    if isinstance(entry, (Bench, Sim)):
        return run_bench(entry, out)
    from symrl.compare.runner import run_finished

    for m in entry.methods:
        if run_finished(ROOT / entry.folder / m, entry.iterations):
            continue
        cmd = [sys.executable, "-m", "symrl.cli", "compare", entry.task, "--methods", m,
               "--seeds", str(len(entry.seeds)), "--seed", str(entry.seeds[0]),
               "--iterations", str(entry.iterations), "--out", entry.folder, "--no-progress"]
        rc = subprocess.call(cmd, cwd=ROOT)
        if rc != 0:
            print(f"gpu queue: {m} exited {rc}", file=sys.stderr)
            return rc
        pack(entry, out)
    return 0


def unpack(src: Path, root: Path = ROOT) -> list[str]:
    """Copy the bench tables in ``src/bench/`` into ``root/bench/`` (with ``card.txt`` beside the
    training-throughput table as ``<name>_card.txt``), extract every archive `run` wrote in `src`
    into `root`, then pool each budget folder's finished seed groups into its summary
    (``symrl summary --pool``); returns the files and folders written."""
    from symrl.compare.runner import CompareFolderError, pool

    written = []
    for table in sorted((src / "bench").glob("*_gpu_*.md")) + sorted((src / "bench").glob("*_gpu_*.json")):
        shutil.copyfile(table, root / "bench" / table.name)
        written.append(f"bench/{table.name}")
        if table.name.startswith("train_gpu_") and table.suffix == ".md" and (src / "bench" / "card.txt").exists():
            shutil.copyfile(src / "bench" / "card.txt", root / "bench" / f"{table.stem}_card.txt")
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


def refresh_pages() -> int:
    """docs/results.md, results/README.md and the README's results block, from the folders."""
    from symrl.compare import pages

    return pages.main([])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list")
    sub.add_parser("next")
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
    if args.cmd == "unpack":
        for w in unpack(args.src):
            print(f"unpacked into {w}")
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
