"""bench/gpu_queue.py: the queue file parses, names its folders by task, envs and budget, finds the
next open entry from the finished runs, and packs and unpacks a seed group's folder and the records
(bench/records/, the one folder it reads and writes records in)."""

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("gpu_queue", ROOT / "bench" / "gpu_queue.py")
gpu_queue = importlib.util.module_from_spec(spec)
sys.modules["gpu_queue"] = gpu_queue
spec.loader.exec_module(gpu_queue)


def test_the_shipped_queue_parses_and_leads_with_the_papers_robots():
    bench, sim, *rest = gpu_queue.load_queue()
    sims = [e for e in rest if isinstance(e, gpu_queue.Sim)]
    entries = [e for e in rest if isinstance(e, gpu_queue.Entry)]
    series = [e for e in rest if isinstance(e, gpu_queue.Series)]
    assert isinstance(bench, gpu_queue.Bench) and bench.task == "humanoid-run"
    assert isinstance(sim, gpu_queue.Sim) and sim.tasks[0] == "humanoid-run" and sim.num_envs == 4096
    assert sim.commands() == {"bench/records/sim_gpu_paper-robots_4096.md": (
        "python bench/sim_throughput.py --tasks " + ",".join(sim.tasks)
        + " --num-envs 4096 --steps 32 --repeats 3 --out bench/records/sim_gpu_paper-robots_4096.md")}
    bidex = {t for s in sims for t in s.tasks if t.startswith("bidex-")}
    assert bidex == {"bidex-lift-underarm", "bidex-two-catch-underarm", "bidex-catch-underarm", "bidex-catch-abreast",
                     "bidex-door-open-inward", "bidex-block-stack", "bidex-grasp-and-place"}
    assert all(s.num_envs == 2048 for s in sims)
    # the explicit entries are humanoid-run's finished seed groups; every series comes after them
    assert {e.task for e in entries} == {"humanoid-run"} and max(e.index for e in entries) < series[0].index
    assert entries[0].folder == "results/humanoid-run-gpu4096-1000/seeds0-1"
    # the paper's Table 3 robots first, at the paper's budgets, 5 seeds of ppo, sym and marl
    assert [(s.task, s.iterations, s.seeds, s.methods) for s in series[:4]] == [
        ("cg-humanoid-run", 1000, 5, ("ppo", "sym", "marl")), ("op3-locomotion", 1500, 5, ("ppo", "sym", "marl")),
        ("a1-locomotion", 1000, 5, ("ppo", "sym", "marl")), ("humanoid-run", 1000, 5, ("ppo", "sym", "marl"))]
    # then aug and emlp on the three robots, then mirror; the dm_control stand-ins' entries are gone
    assert [(s.task, s.methods) for s in series[4:10]] == [
        (t, m) for m in (("aug", "emlp"), ("mirror",)) for t in ("cg-humanoid-run", "op3-locomotion", "a1-locomotion")]
    assert not {"quadruped-locomotion", "humanoid-backflip"} & {e.task for e in rest if hasattr(e, "task")}
    assert [(s.task, s.iterations) for s in series[10:13]] == [
        ("cg-humanoid-backflip", 3000), ("op3-pickup-box", 5000), ("a1-handstand", 1000)]
    assert all(s.task.startswith("bidex-") and s.iterations == 750 for s in series[13:15])


def test_every_record_the_queue_names_is_in_the_records_folder_and_the_run_ones_are_committed():
    entries = gpu_queue.load_queue()
    named = {f: c for e in entries if isinstance(e, (gpu_queue.Bench, gpu_queue.Sim)) for f, c in e.commands().items()}
    assert gpu_queue.RECORDS == "bench/records" and gpu_queue.RECORD.parent == ROOT / "bench" / "records"
    # each entry's record is where its command writes it: --out the record itself, under bench/records/
    assert all(f.startswith("bench/records/") and c.endswith(f" --out {f}") for f, c in named.items())
    assert {e.folder for e in entries if not isinstance(e, (gpu_queue.Entry, gpu_queue.Series))} == {"bench/records"}
    # the throughput and sim-only entries that ran (#1-#5) are done by the committed records
    bench, *sims = entries[:5]
    assert bench.done() and all(isinstance(s, gpu_queue.Sim) and s.done() for s in sims)


def _record(root: Path, rows) -> None:
    """bench/records/iteration_gpu.json under `root` with rows (method, seeds, s/iteration[, flags])."""
    (root / "bench" / "records").mkdir(parents=True, exist_ok=True)
    (root / "bench" / "records" / "iteration_gpu.json").write_text(json.dumps({"rows": [
        {"task": "op3-locomotion", "method": m, "seeds": n, "s_per_iteration": t, "first_iteration_s": 40.0,
         "flags": flags, "num_envs": 4096} for m, n, t, *f in rows for flags in [f[0] if f else "default"]]}))


def test_the_fit_and_the_group_size_are_the_measured_lines():
    pts = lambda rows: [{"method": m, "seeds": n, "s_per_iteration": t, "first_iteration_s": 40.0,  # noqa: E731
                         "flags": f[0] if f else "default"} for m, n, t, *f in rows]
    # two seed counts: the line through the slowest method at each (sym at 1, ppo at 3)
    f = gpu_queue.fit(pts([("ppo", 1, 0.20), ("sym", 1, 0.25), ("ppo", 3, 0.65), ("sym", 3, 0.61)]), ("ppo", "sym"))
    assert (f.intercept, f.slope, f.low) == pytest.approx((0.05, 0.20, 1))
    assert f.seconds(2, 1000) == pytest.approx(30 + 80 + 1000 * 0.45)
    assert f.seconds(1, 1000) == pytest.approx(360)
    assert gpu_queue.group_size(f, 1000, 5) == 1  # 560 s at 2 seeds is over 540
    assert gpu_queue.group_size(f, 500, 5) == 4 and gpu_queue.group_size(f, 500, 2) == 2  # 535 s at 4, 635 at 5
    # one count: proportional from it, and its value bounds fewer seeds
    f = gpu_queue.fit(pts([("ppo", 3, 0.6)]), ("ppo",))
    assert (f.intercept, f.slope, f.low) == pytest.approx((0.0, 0.2, 3))
    assert f.seconds(1, 100) == f.seconds(3, 100) == pytest.approx(30 + 80 + 60)
    assert f.seconds(5, 100) == pytest.approx(30 + 80 + 100)
    # deterministic rows do not size default runs; a method without a measurement leaves no fit
    assert gpu_queue.fit(pts([("ppo", 3, 0.6, "deterministic")]), ("ppo",)) is None
    assert gpu_queue.fit(pts([("ppo", 3, 0.6)]), ("ppo", "marl")) is None
    assert gpu_queue.group_size(None, 1000, 5) == 0


def test_a_series_measures_then_fills_its_groups_and_skips_what_cannot_fit(tmp_path):
    s = gpu_queue.Series(1, "op3-locomotion", 100, 5, ("ppo", "sym"), 4096)
    step = s.step(tmp_path)
    assert isinstance(step, gpu_queue.Measure) and step.methods == ("ppo", "sym")
    assert list(step.commands().values()) == [
        f"python bench/iteration_time.py --tasks op3-locomotion --methods ppo,sym --seeds {n} "
        "--out bench/records/iteration_gpu.json" for n in (1, 3)]
    # 100 iterations: t(n) = 0.5 + 0.5 n -> 110 + 100 (0.5 + 0.5 n) <= 540 for n <= 7, capped at 5 seeds
    _record(tmp_path, [("ppo", 1, 0.9), ("sym", 1, 1.0), ("ppo", 3, 2.0), ("sym", 3, 2.0)])
    assert step.done(tmp_path)
    step = s.step(tmp_path)
    assert isinstance(step, gpu_queue.Entry) and (step.seeds, step.methods) == ((0, 1, 2, 3, 4), ("ppo",))
    # a group that exists is finished as it is, method by method, then the next group opens after it
    _finish(tmp_path, f"{s.budget_folder}/seeds0-1", "ppo", 100)
    assert s.step(tmp_path) == gpu_queue.Entry(1, "op3-locomotion", 100, (0, 1), ("sym",), 4096)
    _finish(tmp_path, f"{s.budget_folder}/seeds0-1", "sym", 100)
    _finish(tmp_path, f"{s.budget_folder}/seeds4", "ppo", 100)
    assert s.step(tmp_path) == gpu_queue.Entry(1, "op3-locomotion", 100, (4,), ("sym",), 4096)
    _finish(tmp_path, f"{s.budget_folder}/seeds4", "sym", 100)
    assert s.step(tmp_path).seeds == (2, 3)  # up to the next seed a group holds
    for m in ("ppo", "sym"):
        _finish(tmp_path, f"{s.budget_folder}/seeds2-3", m, 100)
    assert s.step(tmp_path) is None and s.done(tmp_path)
    # a budget whose one seed is over one command is skipped; the queue goes on to the next entry
    long = gpu_queue.Series(2, "op3-locomotion", 5000, 5, ("ppo", "sym"), 4096)
    other = gpu_queue.Series(3, "op3-locomotion", 50, 5, ("ppo", "sym"), 4096)
    assert isinstance(long.step(tmp_path), gpu_queue.TooLong) and not long.done(tmp_path)
    assert "skipped: one seed needs ~5110 s" in long.describe(tmp_path)
    assert gpu_queue.next_entry([long, other], tmp_path) == gpu_queue.Entry(3, "op3-locomotion", 50, (0, 1, 2, 3, 4),
                                                                             ("ppo",), 4096)


def test_finished_gpu_runs_are_measurements_too(tmp_path):
    d = tmp_path / "results" / "op3-locomotion-gpu4096-1500" / "seeds0" / "sym"
    d.mkdir(parents=True)
    d.joinpath("summary.json").write_text(json.dumps({
        "task": "op3-locomotion", "method": "sym", "seeds": 1, "first_iteration_s": 35.0, "device": "NVIDIA H200",
        "env_steps_per_s": 4096 * 32 / 0.25, "config": {"num_envs": 4096, "unroll_length": 32}}))
    cpu = tmp_path / "results" / "op3-locomotion-gpu4096-1500" / "seeds1" / "sym"
    cpu.mkdir(parents=True)
    cpu.joinpath("summary.json").write_text(d.joinpath("summary.json").read_text().replace("NVIDIA H200", "cpu"))
    _record(tmp_path, [("ppo", 1, 0.1)])  # a smoke test of bench/iteration_time.py on a CPU sizes nothing
    rows = json.loads((tmp_path / "bench" / "records" / "iteration_gpu.json").read_text())
    rows["rows"][0]["device"] = "cpu"
    (tmp_path / "bench" / "records" / "iteration_gpu.json").write_text(json.dumps(rows))
    (p,) = gpu_queue.measured_points("op3-locomotion", tmp_path)
    assert p == {"method": "sym", "seeds": 1, "s_per_iteration": pytest.approx(0.25), "first_iteration_s": 35.0,
                 "flags": "default", "source": "results/op3-locomotion-gpu4096-1500/seeds0/sym"}


def test_unpack_merges_the_measurements_into_the_record(tmp_path):
    src, dest = tmp_path / "out", tmp_path / "dest"
    _record(dest, [("ppo", 1, 0.9), ("ppo", 3, 2.0)])
    _record(src, [("ppo", 3, 1.5), ("sym", 3, 1.6)])
    assert gpu_queue.unpack(src, dest) == ["bench/records/iteration_gpu.json"]
    rows = json.loads((dest / "bench" / "records" / "iteration_gpu.json").read_text())["rows"]
    assert sorted((r["method"], r["seeds"], r["s_per_iteration"]) for r in rows) == [
        ("ppo", 1, 0.9), ("ppo", 3, 1.5), ("sym", 3, 1.6)]
    assert "| op3-locomotion | sym | 3 |" in (dest / "bench" / "records" / "iteration_gpu.md").read_text()
    # what a run from before bench/records/ left in DIR/bench/ is unpacked into bench/records/ all the same
    old = tmp_path / "old"
    (old / "bench").mkdir(parents=True)
    (src / "bench" / "records" / "iteration_gpu.json").rename(old / "bench" / "iteration_gpu.json")
    assert gpu_queue.unpack(old, dest) == ["bench/records/iteration_gpu.json"]


def _finish(root: Path, folder: str, method: str, iterations: int) -> None:
    d = root / folder / method
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps({"iterations": iterations}))
    (d / "checkpoint.msgpack").write_bytes(b"x" * 10)


def test_next_entry_follows_the_finished_runs_and_pack_unpack_round_trip(tmp_path):
    bench, sim, *rest = gpu_queue.load_queue()
    sims = [e for e in rest if isinstance(e, gpu_queue.Sim)]
    entries = [e for e in rest if isinstance(e, gpu_queue.Entry)]
    assert gpu_queue.next_entry([bench, sim, *rest], tmp_path) is bench
    (tmp_path / "bench" / "records").mkdir(parents=True)
    for f, command in bench.commands().items():  # a table of another command leaves the entry open
        (tmp_path / f).write_text(f"Command: `{command.replace('ppo,sym', 'ppo')}`\n")
    assert not bench.done(tmp_path)
    for f, command in bench.commands().items():
        (tmp_path / f).write_text(f"Command: `{command}`\n\n| table |\n")
    assert bench.done(tmp_path)
    assert gpu_queue.next_entry([bench, sim, *rest], tmp_path) is sim
    for s in (sim, *(s for s in sims if s.index < entries[0].index)):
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
    two = gpu_queue.Entry(99, "humanoid-run", 10, (7,), ("ppo", "sym"), 4096)
    _finish(tmp_path, two.folder, two.methods[0], two.iterations)
    assert not two.done(tmp_path)

    out, dest = tmp_path / "out", tmp_path / "dest"
    (out / "bench" / "records").mkdir(parents=True)
    archive = gpu_queue.pack(entries[0], out, tmp_path)
    assert archive.name == "humanoid-run-gpu4096-1000.seeds0-1.tar.gz"
    for f in bench.commands():
        (out / f).write_text((tmp_path / f).read_text())
    (out / "bench" / "records" / "card.txt").write_text("NVIDIA H100 80GB HBM3\n")
    assert gpu_queue.unpack(out, dest) == ["bench/records/profile_gpu_humanoid-run.md",
                                           "bench/records/train_gpu_humanoid-run.md",
                                           "results/humanoid-run-gpu4096-1000"]
    assert entries[0].done(dest) and not (dest / entries[0].folder / "ppo" / "checkpoint.msgpack").exists()
    assert not (dest / entries[0].folder / "ppo" / "best.msgpack").exists()
    card = dest / "bench" / "records" / "train_gpu_humanoid-run_card.txt"
    assert bench.done(dest) and card.read_text().startswith("NVIDIA")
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
    # a series' step that exports ppo and sym brings their best checkpoints back, not marl's
    cg = next(e for e in gpu_queue.load_queue() if isinstance(e, gpu_queue.Series) and e.task == "cg-humanoid-run")
    assert cg.export == ("ppo", "sym")
    group = gpu_queue.Entry(cg.index, cg.task, cg.iterations, (2, 3), cg.methods, cg.num_envs, cg.keep_best, cg.export)
    for m in group.methods:
        _finish(tmp_path, group.folder, m, group.iterations)
        (tmp_path / group.folder / m / "best.msgpack").write_bytes(m.encode())
    for d in (out, dest):
        shutil.rmtree(d)
        d.mkdir()
    gpu_queue.pack(group, out, tmp_path)
    gpu_queue.unpack(out, dest)
    kept = {m: (dest / group.folder / m / "best.msgpack").exists() for m in group.methods}
    assert kept == {"ppo": True, "sym": True, "marl": False}


def test_a_malformed_entry_is_named(tmp_path):
    bad = tmp_path / "q.toml"
    bad.write_text('[[run]]\ntask = "humanoid-run"\niterations = 10\nseeds = [0, 2]\nmethods = ["ppo"]\n')
    with pytest.raises(ValueError, match=r"q.toml: run #1: seeds must be consecutive"):
        gpu_queue.load_queue(bad)
    bad.write_text('[[run]]\ntask = "humanoid-run"\niterations = 10\nseeds = 2\nmethods = ["ppo"]\nexport = ["sym"]\n')
    with pytest.raises(ValueError, match=r"q.toml: run #1: export: 'sym' is not one of its methods"):
        gpu_queue.load_queue(bad)
    bad.write_text('[[run]]\ntask = "humanoid-run"\niterations = 10\nseeds = [0]\nmethods = ["sym"]\n')
    with pytest.raises(ValueError, match=r"run #1: the first entry of results/humanoid-run-gpu4096-10/seeds0 must "
                                         "train ppo"):
        gpu_queue.load_queue(bad)


def test_export_policies_exports_the_best_seed_of_the_groups_once(tmp_path, capsys):
    """Two seed groups of toy-reach sym with best.msgpack files (initial networks, one per seed, with
    made-up best returns 1, 5 and 7, 3): the policy exported is seed 2's (group seeds2-3, index 0),
    its ONNX file computes that seed's actions, and a second call with nothing better writes nothing."""
    pytest.importorskip("jax2onnx")
    pytest.importorskip("onnxruntime")
    import types

    import jax

    from symrl import envs
    from symrl.methods import make_method
    from symrl.methods.networks import init_obs_stats
    from symrl.policy import load
    from symrl.policy.export import check
    from symrl.train.checkpoint import save_best
    from symrl.train.config import TrainConfig
    from symrl.train.loop import run_meta

    env = envs.load("toy-reach")
    cfg = TrainConfig.from_spec(env.spec, {"method": "sym", "iterations": 1})
    method = make_method("sym", env.spec.operators())
    budget = "results/toy-reach-gpu256-1"
    for first, returns in ((0, [1.0, 5.0]), (2, [7.0, 3.0])):
        params = jax.vmap(method.init)(jax.random.split(jax.random.PRNGKey(first), 2))
        stats = jax.vmap(lambda _: init_obs_stats(env.spec.obs_dim))(jax.numpy.arange(2))
        meta = run_meta(cfg, env, task="toy-reach", seeds=2, seed=first)
        folder = tmp_path / budget / f"seeds{first}-{first + 1}" / "sym"
        folder.mkdir(parents=True)
        save_best(folder / "best.msgpack", types.SimpleNamespace(params=params, obs_stats=stats), returns, 1, meta)
    written = gpu_queue.export_policies(budget, ("sym", "ppo"), tmp_path)  # ppo: no best.msgpack, skipped
    policies = tmp_path / budget / "policies"
    assert sorted(written) == [f"{budget}/policies/{f}" for f in ("index.json", "sym.json", "sym.onnx")]
    index = json.loads((policies / "index.json").read_text())
    assert index["sym"] | {"onnx_bytes": 0} == {"group": "seeds2-3", "seed": 2, "iteration": 1, "best_return": 7.0,
                                                 "onnx_bytes": 0}
    side = json.loads((policies / "sym.json").read_text())
    assert side["checkpoint"] == f"{budget}/seeds2-3/sym/best.msgpack" and side["seed_index"] == 0
    pi = load(tmp_path / budget / "seeds2-3" / "sym", seed=0, checkpoint="best")
    assert check(policies / "sym.onnx", pi, n=64)["passed"]
    other = load(tmp_path / budget / "seeds0-1" / "sym", seed=1, checkpoint="best")
    assert not check(policies / "sym.onnx", other, n=64)["passed"]  # another seed's network
    assert gpu_queue.export_policies(budget, ("sym",), tmp_path) == []
    # deploy: a sim2sim record of this iteration and episode count stands; toy-reach's sidecar describes no
    # physical quantities, which `symrl sim2sim` says in one line, and nothing is written
    record = {"iteration": 1, "sim2sim": {"episodes": 8}}
    (policies / "sym.sim2sim.json").write_text(json.dumps(record))
    assert gpu_queue.deploy_policies(budget, 8, tmp_path) == []
    assert capsys.readouterr().err == ""
    assert gpu_queue.deploy_policies(budget, 4, tmp_path) == []
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exited 2" in err[0] and "has no quantity sim2sim can compute" in err[0], err
    assert json.loads((policies / "sym.sim2sim.json").read_text()) == record


def test_a_series_of_a_subgroup_has_its_own_folder_and_passes_the_group_on(tmp_path, monkeypatch):
    q = tmp_path / "q.toml"
    q.write_text('[[run]]\ntask = "anymal-locomotion"\ngroup = ["left-right"]\niterations = 10\nseeds = [0]\n'
                 'methods = ["ppo"]\n')
    (e,) = gpu_queue.load_queue(q)
    assert e.group == ("left-right",) and e.folder == "results/anymal-locomotion-left-right-gpu4096-10/seeds0"
    assert e.describe() == "#1 anymal-locomotion (group left-right) 10 it., seeds 0: ppo"
    calls = []
    monkeypatch.setattr(gpu_queue.subprocess, "call", lambda cmd, cwd: calls.append(cmd) or 1)
    assert gpu_queue.run(e, tmp_path / "out") == 1
    assert calls[0][calls[0].index("--group") + 1] == "left-right"
    q.write_text(q.read_text().replace('["left-right"]', '["up-down"]'))
    with pytest.raises(ValueError, match=r"q.toml: run #1: group: no generator 'up-down'; the spec's: left-right, "
                                         "front-hind"):
        gpu_queue.load_queue(q)
