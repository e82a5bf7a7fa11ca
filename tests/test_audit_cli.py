"""`symrl audit --static` through the CLI: reports, exit codes, and one-line errors on bad input."""

import json
import re
import subprocess
import sys

import pytest

from symrl.cli import main

pytest.importorskip("symrl._verify", reason="native module not built")

GOOD = open(__import__("symrl.symmetry", fromlist=["x"]).load_spec("toy-reach", warn=False).path).read()

# (description, edit of the good spec, field the message must name, words it must contain)
BAD = [
    ("malformed toml", lambda s: s.replace("[[obs]]", "[[obs]", 1), "toml", ""),
    ("unknown joint", lambda s: s.replace('to = "right_shoulder"', 'to = "right_shouldr"'), "joints[0].to", "unknown joint"),
    ("unknown block", lambda s: s.replace('to = "target_r"', 'to = "target_x"'), "obs[2].to", "unknown block"),
    ("duplicated P", lambda s: s.replace('to = "right_elbow"', 'to = "right_shoulder"'), "joints[1].to", "already the target"),
    ("flip index out of range", lambda s: s.replace("flip = [1]", "flip = [2]", 1), "obs[2].flip", "out of range"),
    ("sign not ±1", lambda s: s.replace("flip = -1", "flip = 2", 1), "joints[0].flip", "must be 1 or -1"),
    ("to of another size", lambda s: s.replace('name = "target_r"\ndim = 2', 'name = "target_r"\ndim = 3'), "obs[2].to", "dim"),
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
    p.write_text(GOOD.replace('name = "left_elbow"\nside = "L"\nflip = -1', 'name = "left_elbow"\nside = "L"\nflip = 1'))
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
