"""`symrl audit` through the CLI: reports, exit codes, and one-line errors on bad input; the rollout
audit of a trained checkpoint (`--policy`) and `symrl train --audit`."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from planted import swap_targets_and_tips
from symrl.cli import main

pytest.importorskip("symrl._verify", reason="native module not built")

GOOD = __import__("symrl.symmetry", fromlist=["x"]).standalone_text("toy-reach")  # with its robot's rows

# (description, edit of the good spec, field the message must name, words it must contain)
BAD = [
    ("malformed toml", lambda s: s.replace("[[obs]]", "[[obs]", 1), "toml", ""),
    ("unknown joint", lambda s: s.replace('to = "right_shoulder"', 'to = "right_shouldr"'), "joints[0].to",
     "unknown joint"),
    ("unknown block", lambda s: s.replace('to = "target_r"', 'to = "target_x"'), "obs[2].to", "unknown block"),
    ("duplicated P", lambda s: s.replace('to = "right_elbow"', 'to = "right_shoulder"'), "joints[1].to",
     "already the target"),
    ("flip index out of range", lambda s: s.replace("flip = [1]", "flip = [2]", 1), "obs[2].flip", "out of range"),
    ("sign not ±1", lambda s: s.replace("flip = -1", "flip = 2", 1), "joints[0].flip", "must be 1 or -1"),
    ("to of another size", lambda s: s.replace('name = "target_r"\ndim = 2', 'name = "target_r"\ndim = 3'), "obs[2].to",
     "dim"),
    ("dims do not match", lambda s: s.replace("total_obs = 16", "total_obs = 15"), "task.total_obs", "sum"),
    ("joint block dim", lambda s: s.replace('name = "q"\ndim = 4', 'name = "q"\ndim = 5'), "obs[0].dim", "joint list"),
    ("bad side", lambda s: s.replace('side = "L"', 'side = "left"', 1), "joints[0].side", "L, R, L+R"),
]


@pytest.mark.parametrize("desc,edit,field,words", BAD, ids=[b[0] for b in BAD])
def test_bad_spec_one_line_exit_2(desc, edit, field, words, tmp_path, capsys):
    bad = edit(GOOD)
    assert bad != GOOD, "the edit must change the spec"
    p = tmp_path / "bad.toml"
    p.write_text(bad)
    before = sorted(tmp_path.iterdir())
    assert main(["audit", str(p), "--static"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert f"{p}: {field}:" in lines[0] and words in lines[0], lines[0]
    assert sorted(tmp_path.iterdir()) == before  # nothing written


def test_bad_spec_rejected_by_rust_reader_too(tmp_path):
    import symrl._verify as v

    for desc, edit, field, words in BAD:
        p = tmp_path / "bad.toml"
        p.write_text(edit(GOOD))
        with pytest.raises(v.SpecError, match=re.escape(f"{p}: {field}:")):
            v.static_audit(str(p))


def test_all_shipped_specs_pass(capsys):
    assert main(["audit", "--all", "--static"]) == 0
    out = capsys.readouterr().out
    assert "toy-reach" in out and "specs pass" in out and "FAIL" not in out


def test_failing_check_exits_1(tmp_path, capsys):
    # a valid file whose operator is not an involution: the left elbow's sign differs from its partner's
    p = tmp_path / "asym_sign.toml"
    p.write_text(GOOD.replace('name = "left_elbow"\nside = "L"\nflip = -1',
                              'name = "left_elbow"\nside = "L"\nflip = 1'))
    assert main(["audit", str(p), "--static", "--json"]) == 1
    report = json.loads(capsys.readouterr().out)[0]
    failed = {c["name"] for c in report["checks"] if not c["passed"]}
    assert "act_involution" in failed and "obs_involution" in failed


def test_entry_point_no_traceback(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace("flip = -1", "flip = 3", 1))
    r = subprocess.run([sys.executable, "-m", "symrl.cli", "audit", str(p), "--static"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


# --- the rollout audit end to end: a trained checkpoint, `symrl train --audit` ------------------

TRAIN = ["train", "toy-reach", "--method", "sym", "--iterations", "1", "--no-progress"]


@pytest.fixture(scope="module")
def sym_run(tmp_path_factory):
    """A tiny `sym` run on toy-reach, trained with `--audit` (the shipped spec passes it)."""
    out = tmp_path_factory.mktemp("sym") / "run"
    assert main([*TRAIN, "--audit", "--out", str(out)]) == 0
    assert (out / "checkpoint.msgpack").exists()
    return out


def test_audit_policy_of_a_trained_checkpoint(sym_run, capsys):
    from symrl.audit.rollout import load_policy, policy_terms
    from symrl.symmetry import load_spec

    capsys.readouterr()
    ckpt = sym_run / "checkpoint.msgpack"
    assert main(["audit", "toy-reach", "--samples", "32", "--policy", str(ckpt), "--json"]) == 0
    rollout = json.loads(capsys.readouterr().out)[0]["rollout"]
    checks = {c["name"]: c for c in rollout["checks"]}
    assert rollout["passed"] and rollout["samples"] == 32
    for name in ("policy_invariance", "critic_invariance", "ratio_invariance"):
        assert checks[name]["passed"] and not checks[name]["info"], checks[name]
    # the audit evaluated the trained policy, not random parameters
    spec = load_spec("toy-reach", warn=False)
    params, stats, net = load_policy(ckpt, spec)
    assert np.abs(stats.mean).max() > 0 and net["actor_hidden"] == tuple(spec.train["actor_hidden"])
    obs = np.random.default_rng(0).normal(size=(8, spec.obs_dim))
    act = np.random.default_rng(1).uniform(-1, 1, size=(8, spec.act_dim))
    trained, fresh = policy_terms(spec.operators(), obs, act, params, stats, net=net), \
        policy_terms(spec.operators(), obs, act, net=net)
    assert np.abs(trained["v"] - fresh["v"]).max() > 1e-3


@pytest.mark.parametrize("task,content,words", [
    ("toy-reach-asym", None, "a checkpoint of task 'toy-reach', not 'toy-reach-asym'"),
    ("toy-reach", b"not msgpack", "not a symrl checkpoint"),
])
def test_audit_policy_bad_checkpoint_is_one_line_exit_2(sym_run, tmp_path, capsys, task, content, words):
    ckpt = sym_run / "checkpoint.msgpack"
    if content is not None:
        ckpt = tmp_path / "bad.msgpack"
        ckpt.write_bytes(content)
    capsys.readouterr()
    assert main(["audit", task, "--samples", "16", "--policy", str(ckpt)]) == 2
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and words in err, err


def test_train_audit_refuses_a_spec_failing_the_rollout_audit(sym_run, tmp_path, monkeypatch, capsys):
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    (tasks / "toy-reach.toml").write_text(swap_targets_and_tips(GOOD))
    monkeypatch.setenv("SYMRL_TASKS", str(tasks))  # `symrl train` takes a task name: plant the spec
    out = tmp_path / "run"
    capsys.readouterr()
    assert main([*TRAIN, "--audit", "--out", str(out)]) == 1
    stdout, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1, err
    assert "rollout symmetry audit failed" in err and "obs_symmetry" in err and "--no-audit" in err
    assert "FAIL" in stdout and "tip_l" in stdout  # the report names the wrong entries
    assert not (out / "checkpoint.msgpack").exists()
    # told otherwise, it trains (on the planted spec)
    assert main([*TRAIN, "--audit", "--no-audit", "--out", str(out)]) == 0
    assert (out / "checkpoint.msgpack").exists()


# --- a joint table the kinematics contradict (issue 64) ----------------------------------------------

def _swap_sides(text: str) -> str:
    swap = {"L": "R", "R": "L"}
    return re.sub(r'^side = "([LR])"$', lambda m: f'side = "{swap[m.group(1)]}"', text, flags=re.M)


def test_audit_fails_where_the_env_refuses_and_fix_restores_the_derived_table(tmp_path, monkeypatch, capsys):
    """a1-locomotion with every side swapped (partners and flips right; the static audit passes):
    the env refuses to build, so nothing is sampled, and the audit FAILS (exit 1), naming each row
    in spec_vs_kinematics; `--fix` writes the derived rows, which are the shipped file's, and says
    which rows it changed. No rollouts: the env's refusal comes before any compile."""
    from pathlib import Path

    from symrl.symmetry import load_spec, standalone_text

    shipped = Path(load_spec("a1-locomotion", warn=False).path)
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    (tasks / "a1-locomotion.toml").write_text(_swap_sides(standalone_text(shipped)))
    monkeypatch.setenv("SYMRL_TASKS", str(tasks))  # the env reads its task's spec: plant it there
    legs = {"FL": "L", "FR": "R", "RL": "L", "RR": "R"}
    rows = [f"{leg}_{link}" for leg in legs for link in ("hip", "thigh", "calf")]
    assert main(["audit", "a1-locomotion", "--samples", "16", "--fix"]) == 1
    out = capsys.readouterr().out
    table = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("  ") and len(ln.split()) > 1}
    assert "FAIL" in table["spec_vs_kinematics"] and "FAIL" in table["env_builds"]
    opposite = {"L": "R", "R": "L"}
    for name in rows:
        side = legs[name[:2]]
        assert f"{name}: spec side={opposite[side]}, kinematics side={side}" in table["spec_vs_kinematics"]
        assert f"    joint {name}: side {opposite[side]!r} -> {side!r}" in out.splitlines()
    assert "no rollouts: the env refuses this spec (joint table: 12 rows disagree" in table["env_builds"]
    assert "obs_symmetry" not in table and out.rstrip().endswith("0/1 specs pass; failing: a1-locomotion")
    fixed = tasks / "a1-locomotion.fixed.toml"
    assert f"wrote {fixed} (12 rows changed: {', '.join('joint ' + r for r in rows)})" in out
    assert load_spec(str(fixed), warn=False).joints == load_spec(str(shipped), warn=False).joints
    assert fixed.read_text() == standalone_text(shipped)  # the shipped spec, its robot's rows written in
