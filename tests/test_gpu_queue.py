"""bench/gpu_queue.py: the queue file parses, names its folders by task, envs and budget, finds the
next open entry from the finished runs, and packs and unpacks a seed group's folder."""

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("gpu_queue", ROOT / "bench" / "gpu_queue.py")
gpu_queue = importlib.util.module_from_spec(spec)
sys.modules["gpu_queue"] = gpu_queue
spec.loader.exec_module(gpu_queue)


def test_the_shipped_queue_parses_and_each_group_trains_ppo_first():
    bench, sim, *rest = gpu_queue.load_queue()
    sims = [e for e in rest if isinstance(e, gpu_queue.Sim)]
    entries = [e for e in rest if not isinstance(e, gpu_queue.Sim)]
    assert isinstance(bench, gpu_queue.Bench) and bench.task == "humanoid-run"
    assert isinstance(sim, gpu_queue.Sim) and sim.tasks[0] == "humanoid-run" and sim.num_envs == 4096
    assert sim.commands() == {"bench/sim_gpu_paper-robots_4096.md": (
        "python bench/sim_throughput.py --tasks " + ",".join(sim.tasks)
        + " --num-envs 4096 --steps 32 --repeats 3 --out bench/sim_gpu_paper-robots_4096.md")}
    # a robot's training entries come after the sim entry that measures it
    assert all(e.index > sim.index for e in entries if e.task.split("-")[0] in ("cg", "op3", "a1"))
    bidex = {t for s in sims for t in s.tasks if t.startswith("bidex-")}
    assert bidex == {"bidex-lift-underarm", "bidex-two-catch-underarm", "bidex-catch-underarm", "bidex-catch-abreast",
                     "bidex-door-open-inward", "bidex-block-stack", "bidex-grasp-and-place"}
    assert all(s.num_envs == 2048 for s in sims)
    assert all(e.index > max(s.index for s in sims) for e in entries if e.task.startswith("bidex-"))
    assert entries[0].task == "humanoid-run" and entries[0].methods == ("ppo",)
    assert entries[0].folder == "results/humanoid-run-gpu4096-1000/seeds0-1"
    # every task and budget covers seeds 0-4 for each of its methods, each seed once
    cover = {}
    for e in entries:
        for m in e.methods:
            cover.setdefault((e.task, e.iterations, m), []).extend(e.seeds)
    assert all(sorted(s) == [0, 1, 2, 3, 4] for s in cover.values()), cover
    assert {t for t, _, _ in cover} == {"humanoid-run", "quadruped-locomotion", "humanoid-backflip",
                                         "cg-humanoid-run", "a1-locomotion", "op3-locomotion",
                                         "bidex-lift-underarm", "bidex-catch-underarm"}
    assert {(t, it, m) for t, it, m in cover if t.startswith("bidex-")} == {
        (t, 750, m) for t in ("bidex-lift-underarm", "bidex-catch-underarm") for m in ("ppo", "sym")}
    paper = {(t, it, m) for t, it, m in cover if t.split("-")[0] in ("cg", "op3", "a1")}
    assert paper == {(t, it, m) for t, it in (("cg-humanoid-run", 1000), ("a1-locomotion", 1000),
                                              ("op3-locomotion", 1500)) for m in ("ppo", "sym", "marl")}


def _finish(root: Path, folder: str, method: str, iterations: int) -> None:
    d = root / folder / method
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps({"iterations": iterations}))
    (d / "checkpoint.msgpack").write_bytes(b"x" * 10)


def test_next_entry_follows_the_finished_runs_and_pack_unpack_round_trip(tmp_path):
    bench, sim, *rest = gpu_queue.load_queue()
    sims = [e for e in rest if isinstance(e, gpu_queue.Sim)]
    entries = [e for e in rest if not isinstance(e, gpu_queue.Sim)]
    assert gpu_queue.next_entry([bench, sim, *rest], tmp_path) is bench
    (tmp_path / "bench").mkdir()
    for f, command in bench.commands().items():  # a table of another command leaves the entry open
        (tmp_path / f).write_text(f"Command: `{command.replace('ppo,sym', 'ppo')}`\n")
    assert not bench.done(tmp_path)
    for f, command in bench.commands().items():
        (tmp_path / f).write_text(f"Command: `{command}`\n\n| table |\n")
    assert bench.done(tmp_path)
    assert gpu_queue.next_entry([bench, sim, *rest], tmp_path) is sim
    for s in (sim, *sims):
        assert gpu_queue.next_entry([bench, sim, *rest], tmp_path) is s
        for f, command in s.commands().items():
            (tmp_path / f).write_text(f"Command: `{command}`\n")
    assert gpu_queue.next_entry([bench, sim, *rest], tmp_path) is entries[0]
    _finish(tmp_path, entries[0].folder, "ppo", 999)  # another budget: not this entry's run
    assert gpu_queue.next_entry(entries, tmp_path) is entries[0]
    (tmp_path / entries[0].folder / "ppo").rename(tmp_path / "old")
    _finish(tmp_path, entries[0].folder, "ppo", 1000)
    assert gpu_queue.next_entry(entries, tmp_path) is entries[1]
    # a two-method entry is done only with both
    two = next(e for e in entries if len(e.methods) == 2)
    _finish(tmp_path, two.folder, two.methods[0], two.iterations)
    assert not two.done(tmp_path)

    out, dest = tmp_path / "out", tmp_path / "dest"
    (out / "bench").mkdir(parents=True)
    (dest / "bench").mkdir(parents=True)
    archive = gpu_queue.pack(entries[0], out, tmp_path)
    assert archive.name == "humanoid-run-gpu4096-1000.seeds0-1.tar.gz"
    for f in bench.commands():
        (out / f).write_text((tmp_path / f).read_text())
    (out / "bench" / "card.txt").write_text("NVIDIA H100 80GB HBM3\n")
    assert gpu_queue.unpack(out, dest) == ["bench/profile_gpu_humanoid-run.md", "bench/train_gpu_humanoid-run.md",
                                           "results/humanoid-run-gpu4096-1000"]
    assert entries[0].done(dest) and not (dest / entries[0].folder / "ppo" / "checkpoint.msgpack").exists()
    assert not (dest / entries[0].folder / "ppo" / "best.msgpack").exists()
    assert bench.done(dest) and (dest / "bench" / "train_gpu_humanoid-run_card.txt").read_text().startswith("NVIDIA")
    # an entry with keep_best brings its best checkpoint back, never the last one
    keep = next(e for e in entries if e.keep_best)
    _finish(tmp_path, keep.folder, keep.methods[0], keep.iterations)
    (tmp_path / keep.folder / keep.methods[0] / "best.msgpack").write_bytes(b"best")
    for d in (out, dest):
        shutil.rmtree(d)
        d.mkdir()
    gpu_queue.pack(keep, out, tmp_path)
    gpu_queue.unpack(out, dest)
    assert (dest / keep.folder / keep.methods[0] / "best.msgpack").read_bytes() == b"best"
    assert not (dest / keep.folder / keep.methods[0] / "checkpoint.msgpack").exists()


def test_a_malformed_entry_is_named(tmp_path):
    bad = tmp_path / "q.toml"
    bad.write_text('[[run]]\ntask = "humanoid-run"\niterations = 10\nseeds = [0, 2]\nmethods = ["ppo"]\n')
    with pytest.raises(ValueError, match=r"q.toml: run #1: seeds must be consecutive"):
        gpu_queue.load_queue(bad)
    bad.write_text('[[run]]\ntask = "humanoid-run"\niterations = 10\nseeds = [0]\nmethods = ["sym"]\n')
    with pytest.raises(ValueError, match=r"run #1: the first entry of results/humanoid-run-gpu4096-10/seeds0 must "
                                         "train ppo"):
        gpu_queue.load_queue(bad)
