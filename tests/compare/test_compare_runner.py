"""`symrl compare` end to end on toy-reach (CPU): tables, figures, and resume of a killed compare."""

import csv
import json
import os

import numpy as np
import pytest

from symrl.cli import main
from symrl.compare.runner import load_curves, load_evaluation, methods_for, run_compare
from symrl.train.loop import cpu_description

import toy_small  # noqa: E402 - tests/helpers/, on sys.path by conftest.py

# 4 iterations x 16 steps: every env finishes one 50-step episode
SMALL = {"iterations": 4, **toy_small.SMALL, "checkpoint_every": 1}


def test_cpu_description_names_the_instruction_set_and_an_xla_cap(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    plain = cpu_description()
    assert f"{os.cpu_count()} cores" in plain and "capped" not in plain
    if os.path.exists("/proc/cpuinfo"):
        flags = open("/proc/cpuinfo").read()
        assert ("AVX2" in plain) == (" avx2" in flags and " avx512f" not in flags)
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2 --xla_cpu_max_isa=SSE4_2")
    assert cpu_description() == plain + " (XLA capped at SSE4_2)"


def test_compare_toy_two_methods_two_seeds(tmp_path):
    out = tmp_path / "cmp"
    res = run_compare("toy-reach", ["ppo", "sym"], seeds=2, out_dir=out, overrides=SMALL, env={"episode_length": 32},
                      progress=False)
    md = (out / "compare.md").read_text()
    assert "| toy-reach" in md or "toy-reach" in md
    tables, run = md.split("## Run")
    table3, evaluation = tables.split("| Eval return |")
    for part in (table3, evaluation):
        assert sum(line.startswith("|") and (" ppo " in line.lower() or " sym " in line.lower())
                   for line in part.splitlines()) == 2
    csv_rows = (out / "compare.csv").read_text().strip().splitlines()
    assert len(csv_rows) == 1 + 2
    for name in ("compare_highest.png", "compare_steps.png", "compare_curves.png", "compare_evaluation.png"):
        assert (out / name).stat().st_size > 1000
    meta = json.loads((out / "compare.json").read_text())
    assert meta["methods"] == ["ppo", "sym"] and meta["iterations"] == 4 and meta["seeds"] == 2
    assert meta["env"] == {"episode_length": 32}
    assert json.loads((out / "sym" / "config.json").read_text())["env"]["episode_length"] == 32
    # the finished runs' curves are packed, and read back from the packed files
    assert all((out / m / "metrics.csv.gz").exists() and not (out / m / "metrics.csv").exists() for m in ("ppo", "sym"))
    c = load_curves(out / "sym", 2)
    assert c.returns.shape == (2, 4)
    # each method's final evaluation (at the budget) is in the table, as the run's summary.json has it
    ev = load_evaluation(out / "sym", 2)
    assert ev.iteration == 4 and ev.lengths.n == 2
    np.testing.assert_allclose(ev.returns.values, json.loads((out / "sym" / "summary.json").read_text())["eval_return"])
    assert sum(line.startswith("|  | Sym | 4 |") for line in md.splitlines()) == 1
    assert [r.method for r in res["rows"]] == ["ppo", "sym"]
    # how it ran, below the tables: each method on this host, no mixed-hosts warning
    assert f"| Sym | cpu | {cpu_description()} |" in run and "Mixed hosts" not in run
    # --report-only writes the same tables again from the stored curves, training nothing and
    # keeping the training run's metadata
    meta["device"] = "the card it trained on"
    (out / "compare.json").write_text(json.dumps(meta))
    csv_text = (out / "compare.csv").read_text()
    for name in ("compare.md", "compare.csv", "compare_curves.png"):
        (out / name).unlink()
    ckpt = (out / "sym" / "checkpoint.msgpack").stat().st_mtime_ns
    assert main(["compare", "toy-reach", "--out", str(out), "--report-only"]) == 0
    assert (out / "compare.md").read_text() == md and (out / "compare.csv").read_text() == csv_text
    assert (out / "compare_curves.png").stat().st_size > 1000
    assert json.loads((out / "compare.json").read_text())["device"] == "the card it trained on"
    assert (out / "sym" / "checkpoint.msgpack").stat().st_mtime_ns == ckpt


def test_load_evaluation_takes_the_last_one_and_marks_missing_seeds(tmp_path):
    assert load_evaluation(tmp_path, 3) is None
    recs = [(4, 0, 10.0, 5.0), (4, 1, 20.0, 5.0), (4, 2, 30.0, 5.0), (8, 0, 40.0, 10.0), (8, 2, None, 10.0)]
    (tmp_path / "eval.jsonl").write_text("".join(
        json.dumps({"iteration": it, "env_steps": 16 * it, "seed": s, "eval_return": r, "eval_length": n}) + "\n"
        for it, s, r, n in recs))
    ev = load_evaluation(tmp_path, 3)
    assert ev.iteration == 8
    np.testing.assert_array_equal(ev.returns.values, [40.0, np.nan, np.nan])
    np.testing.assert_array_equal(ev.lengths.values, [10.0, np.nan, 10.0])
    np.testing.assert_array_equal(ev.per_step.values, [4.0, np.nan, np.nan])


def test_report_only_bad_input(tmp_path, capsys):
    assert main(["compare", "toy-reach", "--out", str(tmp_path), "--report-only"]) == 2
    assert "compare.json: no such file" in capsys.readouterr().err
    (tmp_path / "compare.json").write_text(json.dumps({"task": "humanoid-run"}))
    assert main(["compare", "toy-reach", "--out", str(tmp_path), "--report-only"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds task 'humanoid-run', not 'toy-reach'" in err[0]


def _fake_compare(folder, task, returns_by_method, command):
    """A compare folder as `symrl compare` leaves it, from given returns ``[seeds, T]`` per method."""
    folder.mkdir(parents=True)
    seeds, t = next(iter(returns_by_method.values())).shape
    for m, r in returns_by_method.items():
        (folder / m).mkdir()
        lines = ["iteration,env_steps,seed,episode_return"] + [f"{i + 1},{100 * (i + 1)},{s},{float(r[s, i])!r}"
                                                              for i in range(t) for s in range(seeds)]
        (folder / m / "metrics.csv").write_text("\n".join(lines) + "\n")
    meta = {"task": task, "methods": list(returns_by_method), "seeds": seeds, "iterations": t, "command": command,
            "device": "cpu", "complete": True}
    (folder / "compare.json").write_text(json.dumps(meta))


def test_summary_gathers_folders_each_normalised_by_its_own_ppo(tmp_path, capsys):
    ramp = np.linspace(0.0, 1.0, 10)
    # A: PPO's best 10, sym's 12 -> 1.2; B (same task, another budget): PPO's best 100, sym's 50 -> 0.5
    _fake_compare(tmp_path / "run-a", "toy-reach", {"ppo": np.stack([10 * ramp] * 2), "sym": np.stack([12 * ramp] * 2)},
                  "symrl compare toy-reach A")
    _fake_compare(tmp_path / "run-b", "toy-reach", {"ppo": np.stack([100 * ramp] * 2),
                                                    "sym": np.stack([50 * ramp] * 2)}, "symrl compare toy-reach B")
    out = tmp_path / "summary"
    assert main(["summary", str(tmp_path / "run-a"), str(tmp_path / "run-b"), "--out", str(out)]) == 0
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    got = {(r["Task"], r["Method"]): float(r["highest_mean"]) for r in rows}
    assert got == pytest.approx({("run-a", "PPO"): 1.0, ("run-a", "Sym"): 1.2, ("run-b", "PPO"): 1.0,
                                 ("run-b", "Sym"): 0.5})
    md = (out / "summary.md").read_text()
    assert "| run-a | PPO" in md and "| run-b | PPO" in md
    assert "run-a: R_ref = 0, H_PPO = 10" in md and "run-b: R_ref = 0, H_PPO = 100" in md
    for name in ("summary_highest.png", "summary_steps.png"):
        assert (out / name).stat().st_size > 1000
    meta = json.loads((out / "summary.json").read_text())
    assert [(f["label"], f["command"]) for f in meta["folders"]] == [("run-a", "symrl compare toy-reach A"),
                                                                      ("run-b", "symrl compare toy-reach B")]
    assert "summary.md" in capsys.readouterr().out
    # below the tables, each folder linked, with where it ran and its command
    assert ("- [run-a](../run-a/compare.md); toy-reach; cpu (host CPU not recorded): `symrl compare toy-reach A`"
            in md.split("## Sources")[1])
    # a glob that matches the summary's own folder too: run again, the same two groups
    first = (out / "summary.md").read_text()
    assert main(["summary", str(tmp_path / "run-a"), str(tmp_path / "run-b"), str(out), "--out", str(out)]) == 0
    assert (out / "summary.md").read_text() == first


def test_summary_bad_folders(tmp_path, capsys):
    ramp = np.stack([np.linspace(0.0, 1.0, 4)] * 2)
    _fake_compare(tmp_path / "a" / "run", "toy-reach", {"ppo": ramp}, "c")
    _fake_compare(tmp_path / "b" / "run", "toy-reach", {"ppo": ramp}, "c")
    _fake_compare(tmp_path / "noppo", "toy-reach", {"ppo": np.full((2, 4), np.nan)}, "c")
    (tmp_path / "empty").mkdir()
    cases = [
        ([tmp_path / "empty"], "empty/compare.json: no such file"),
        ([tmp_path / "a" / "run", tmp_path / "b" / "run"], "a second folder named 'run'"),
        ([tmp_path / "noppo"], "noppo: no ppo episode has ended yet"),
    ]
    for folders, words in cases:
        assert main(["summary", *map(str, folders), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "out").exists()


def test_pool_stacks_the_seeds_of_two_compares_and_rejects_other_runs(tmp_path, capsys):
    import shutil

    from symrl.compare.metrics import highest_reward

    a, b = tmp_path / "a", tmp_path / "b"
    run_compare("toy-reach", ["ppo", "sym"], seeds=2, seed=0, out_dir=a, overrides=SMALL, progress=False)
    run_compare("toy-reach", ["ppo"], seeds=2, seed=2, out_dir=b, overrides=SMALL, progress=False)
    out = tmp_path / "pooled"
    assert main(["summary", "--pool", str(a), str(b), "--out", str(out)]) == 0
    with open(out / "summary.csv") as f:
        rows = {r["Method"]: r for r in csv.DictReader(f)}
    assert list(rows) == ["PPO"]  # sym is in one folder only
    raw = np.concatenate([highest_reward(load_curves(d / "ppo", 2)) for d in (a, b)])
    assert rows["PPO"]["n_seeds"] == "4"
    assert float(rows["PPO"]["raw_highest_mean"]) == pytest.approx(raw.mean())
    # normalised by the pooled PPO: its 4 seeds' mean highest reward is 1
    assert float(rows["PPO"]["ppo_highest"]) == pytest.approx(raw.mean())
    scale = raw.mean() - float(rows["PPO"]["r_ref"])
    assert float(rows["PPO"]["highest_std"]) == pytest.approx(raw.std(ddof=1) / scale)
    evals = [json.loads((d / "ppo" / "summary.json").read_text())["eval_return"] for d in (a, b)]
    assert float(rows["PPO"]["eval_return_mean"]) == pytest.approx(np.mean(evals))
    meta = json.loads((out / "summary.json").read_text())
    assert meta["pooled"] and [f["seeds"] for f in meta["folders"]] == [[0, 1], [2, 3]]
    assert meta["folders"][0]["left_out"] == ["sym"]
    sources = (out / "summary.md").read_text().split("## Sources")[1]
    assert f"- [a](../a/compare.md); seeds 0–1; cpu ({cpu_description()}); left out: Sym" in sources
    assert "seeds 2–3" in sources and "Mixed hosts" not in sources
    assert all((out / f"summary_{name}.png").stat().st_size > 1000 for name in ("curves", "evaluation"))
    # a glob that matches the pooled folder too: run again, the same table
    first = (out / "summary.md").read_text()
    assert main(["summary", "--pool", str(a), str(b), str(out), "--out", str(out)]) == 0
    assert (out / "summary.md").read_text() == first
    # a folder of the same seeds, or of another learning rate, is another run: refused, naming the file
    shutil.copytree(b, tmp_path / "b2")
    shutil.copytree(b, tmp_path / "c")
    shutil.rmtree(tmp_path / "c" / "ppo")
    run_compare("toy-reach", ["ppo"], seeds=2, seed=4, out_dir=tmp_path / "c",
                overrides={**SMALL, "learning_rate": 1e-3}, progress=False)
    capsys.readouterr()
    for folders, words in (([a], "at least two"), ([a, b, tmp_path / "b2"], "b2/compare.json: its seeds start at 2"),
                           ([a, tmp_path / "c"], "c/ppo/config.json was trained with learning_rate=0.001")):
        assert main(["summary", "--pool", *map(str, folders), "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    # a summary takes the pooled folder as one group of rows, pooled again from the folders it names,
    # which are found beside it once the three have moved together
    moved = tmp_path / "moved"
    moved.mkdir()
    for d in (a, b, out):
        d.rename(moved / d.name)
    assert main(["summary", str(moved / "pooled"), str(moved / "a"), "--out", str(tmp_path / "s")]) == 0
    with open(tmp_path / "s" / "summary.csv") as f:
        got = {(r["Task"], r["Method"]): r for r in csv.DictReader(f)}
    assert list(got) == [("pooled", "PPO"), ("a", "PPO"), ("a", "Sym")]
    assert got["pooled", "PPO"]["n_seeds"] == "4" and got["a", "PPO"]["n_seeds"] == "2"
    assert float(got["pooled", "PPO"]["raw_highest_mean"]) == pytest.approx(raw.mean())
    assert float(got["pooled", "PPO"]["eval_return_mean"]) == pytest.approx(np.mean(evals))
    meta = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert [f["folder"] for f in meta["folders"][0]["pooled"]] == [str(moved / "a"), str(moved / "b")]
    shutil.rmtree(moved / "b")
    capsys.readouterr()
    assert main(["summary", str(moved / "pooled"), "--out", str(tmp_path / "s2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pooled/summary.json: pooled folder" in err[0] and str(b) in err[0], err


def test_killed_compare_resumes(tmp_path, capsys):
    from symrl.envs import load
    from symrl.train.config import TrainConfig
    from symrl.train.loop import run_training

    out = tmp_path / "cmp"
    env = load("toy-reach")
    # ppo finished; sym was killed after 2 of 4 iterations (its last checkpoint is at 2)
    run_compare("toy-reach", ["ppo"], seeds=2, out_dir=out, overrides=SMALL, progress=False)
    ppo_ckpt = (out / "ppo" / "checkpoint.msgpack").stat().st_mtime_ns
    run_training(TrainConfig.from_spec(env.spec, {**SMALL, "iterations": 2, "method": "sym"}), env, out / "sym",
                 seeds=2, progress=False, task="toy-reach")
    # ppo trained on another card, before summary.json named the card: compare.json's card is its card
    summary = json.loads((out / "ppo" / "summary.json").read_text())
    assert summary.pop("device") == "cpu"
    assert summary["cpu"] == cpu_description() and f"{os.cpu_count()} cores" in summary["cpu"]
    # ... and on another host CPU, which the resume warns of before it trains, and the report names
    other = "Other CPU, 2 cores, SSE4.2"
    (out / "ppo" / "summary.json").write_text(json.dumps({**summary, "cpu": other}))
    meta = json.loads((out / "compare.json").read_text())
    (out / "compare.json").write_text(json.dumps({**meta, "device": "card A", "devices": {}, "cpus": {"ppo": other}}))
    capsys.readouterr()
    meta = run_compare("toy-reach", ["ppo", "sym"], seeds=2, out_dir=out, overrides=SMALL, progress=False)["meta"]
    err = capsys.readouterr().err
    assert f"compare.json: ppo ran on {other}, this host is {cpu_description()}" in err
    assert meta["devices"] == {"ppo": "card A", "sym": "cpu"} and meta["device"] == "card A, cpu"
    assert meta["cpus"] == {"ppo": other, "sym": cpu_description()}
    assert "**Mixed hosts**" in (out / "compare.md").read_text()
    assert (out / "ppo" / "checkpoint.msgpack").stat().st_mtime_ns == ppo_ckpt  # not retrained
    c = load_curves(out / "sym", 2)
    np.testing.assert_array_equal(c.iterations, [1, 2, 3, 4])  # continued from 2, no duplicated rows
    assert np.isfinite(c.env_steps).all()


def test_compare_stops_at_its_time_limit_and_resumes(tmp_path, capsys):
    """--time-limit: ppo finishes, sym stops at once; exit 3, a partial report, then resume."""
    out = tmp_path / "cmp"
    run_compare("toy-reach", ["ppo"], seeds=2, out_dir=out, overrides=SMALL, progress=False)
    res = run_compare("toy-reach", ["ppo", "sym"], seeds=2, out_dir=out, overrides=SMALL, progress=False,
                      time_limit=0.0)
    meta = res["meta"]
    assert not meta["complete"] and meta["done"] == {"ppo": 4, "sym": 0}
    assert meta["devices"] == {"ppo": "cpu", "sym": "cpu"} and meta["device"] == "cpu"  # sym stopped here
    assert meta["cpus"] == {"ppo": cpu_description(), "sym": cpu_description()}
    assert [r.method for r in res["rows"]] == ["ppo"]  # sym has no curve yet: no row, but the footnote names it
    assert "Not started (no row yet): Sym;" in (out / "compare.md").read_text()
    args = ["compare", "toy-reach", "--methods", "ppo,sym", "--seeds", "2", "--out", str(out), "--no-progress",
            *[a for k, v in SMALL.items() for a in ("--set", f"{k}={v}")]]
    assert main(args + ["--time-limit", "0"]) == 3
    assert "sym 0/4" in capsys.readouterr().err
    assert main(args) == 0
    assert json.loads((out / "compare.json").read_text())["complete"]
    assert "Not started" not in (out / "compare.md").read_text()
    np.testing.assert_array_equal(load_curves(out / "sym", 2).iterations, [1, 2, 3, 4])
    # the same folder with other seeds or settings is refused before anything trains, naming the field
    report = (out / "compare.md").read_text()
    for extra, words in [(["--seeds", "3"], "ppo/config.json is from seeds 2, this run has 3"),
                         (["--set", "learning_rate=1e-3"], "ppo/config.json was trained with learning_rate=0.0003, "
                                                           "this run has 0.001"),
                         (["--env", "episode_length=32"], "ppo/config.json was trained with env parameter "
                                                          "episode_length=50, this run has 32"),
                         (["--set", "iterations=3"], "ppo/checkpoint.msgpack is at iteration 4, past this run's "
                                                      "iterations=3")]:
        assert main(args + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0] and "another --out" in err[0], err
    # more iterations continue from the checkpoints; a finished run without one (a fresh clone) is not started over
    (out / "ppo" / "checkpoint.msgpack").unlink()
    assert main(args + ["--set", "iterations=5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ppo/summary.json: ppo finished 4 iterations and has no checkpoint.msgpack" in err[0], err
    assert (out / "compare.md").read_text() == report


def test_compare_without_a_finished_episode_says_so(tmp_path, capsys):
    """1 iteration x 16 steps of a 50-step episode: no return to normalise by, so no table and exit 1."""
    args = ["compare", "toy-reach", "--methods", "ppo", "--seeds", "1", "--out", str(tmp_path), "--no-progress",
            *[a for k, v in {**SMALL, "iterations": 1}.items() for a in ("--set", f"{k}={v}")]]
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert "no ppo episode has ended" in err[-1] and not (tmp_path / "compare.md").exists()


def test_asymmetric_task_leaves_out_aug():
    from symrl.symmetry import load_spec

    assert methods_for(load_spec("toy-reach-asym", warn=False), ["ppo", "aug", "sym"]) == ["ppo", "sym"]
    assert methods_for(load_spec("toy-reach", warn=False), ["ppo", "aug", "sym"]) == ["ppo", "aug", "sym"]


@pytest.mark.parametrize("argv,words", [
    (["compare", "nope"], "unknown task 'nope'"),
    (["compare", "toy-reach", "--methods", "ppo,foo"], "unknown method 'foo'"),
    (["compare", "toy-reach", "--set", "bogus=1"], "bogus"),
    (["compare", "toy-reach", "--env", "bogus=1"], "unknown env parameter 'bogus'"),
])
def test_compare_bad_input(argv, words, capsys, tmp_path, monkeypatch):
    """One line, exit 2, and no output folder (the default results/<task>) left behind."""
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert not (tmp_path / "results").exists()


def test_compare_adds_methods_one_call_at_a_time(tmp_path, capsys):
    """`--methods sym` into a folder that holds ppo adds sym to its report; into an empty folder, or a
    folder of other seeds, it is refused in one line."""
    sets = [a for k, v in SMALL.items() for a in ("--set", f"{k}={v}")]
    args = ["compare", "toy-reach", "--seeds", "2", "--out", str(tmp_path), "--no-progress", *sets]
    assert main([*args[:2], "--methods", "sym", *args[2:]]) == 2
    assert "must include ppo" in capsys.readouterr().err
    assert main([*args[:2], "--methods", "ppo", *args[2:]]) == 0
    assert main([*args[:2], "--methods", "sym", *args[2:]]) == 0
    meta = json.loads((tmp_path / "compare.json").read_text())
    assert meta["methods"] == ["ppo", "sym"] and meta["complete"] and set(meta["done"]) == {"ppo", "sym"}
    assert set(meta["env_steps_per_s"]) == {"ppo", "sym"}
    assert [c.split("--methods ")[1].split()[0] for c in meta["commands"].values()] == ["ppo", "sym"]
    assert "--no-progress" not in meta["command"] and meta["command"].endswith(f"--out {tmp_path}")
    assert (tmp_path / "compare.md").read_text().count("`symrl compare toy-reach --methods") == 2
    table = (tmp_path / "compare.md").read_text()
    assert "| PPO |" in table and "| Sym |" in table
    capsys.readouterr()
    assert main([*args[:2], "--methods", "marl", "--seed", "3", *args[2:]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seed 0" in err[0] and "ppo, sym" in err[0]
