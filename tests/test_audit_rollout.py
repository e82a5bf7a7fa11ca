"""The rollout audit (issue #5) on toy-reach: broken specs are caught, named and fixed."""

import re

import numpy as np
import pytest

pytest.importorskip("symrl._verify", reason="native module not built")

from symrl.audit.rollout import rollout_audit  # noqa: E402
from symrl.cli import main  # noqa: E402
from symrl.symmetry import load_spec  # noqa: E402

GOOD_SPEC = load_spec("toy-reach", warn=False)
GOOD = open(GOOD_SPEC.path).read()
N = 64


def _elbows(s):
    s = s.replace('name = "left_elbow"\nside = "L"\nflip = -1', 'name = "left_elbow"\nside = "L"\nflip = 1')
    return s.replace('name = "right_elbow"\nside = "R"\nflip = -1', 'name = "right_elbow"\nside = "R"\nflip = 1')


def _swap(s):
    m = {"target_l": "tip_r", "target_r": "tip_l", "tip_l": "target_r", "tip_r": "target_l"}
    out = []
    for p in re.split(r"(?=^\[\[obs\]\])", s, flags=re.M):
        mm = re.search(r'^name = "(\w+)"', p, flags=re.M)
        if p.startswith("[[obs]]") and mm and mm.group(1) in m:
            p = re.sub(r'^to = "\w+"', f'to = "{m[mm.group(1)]}"', p, flags=re.M)
        out.append(p)
    return "".join(out)


@pytest.fixture(scope="module")
def good():
    return rollout_audit("toy-reach", N)


def test_toy_reach_passes(good):
    assert good.passed, good.render()
    assert not good.changed
    assert {r.name for r in good.rows} >= {"obs_symmetry", "reward_symmetry", "dynamics_symmetry", "initial_symmetry",
                                          "policy_invariance", "critic_invariance", "ratio_invariance"}
    ops = GOOD_SPEC.operators()
    assert good.qp["perm"] == [int(p) for p in ops.obs_perm]


@pytest.mark.parametrize("edit,named", [(_elbows, ["left_elbow", "right_elbow"]),
                                        (_swap, ["target_l", "target_r", "tip_l", "tip_r"])], ids=["elbow", "swap"])
def test_broken_spec_detected_named_recovered(edit, named, tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text(edit(GOOD))
    a = rollout_audit(str(p), N)
    assert not a.passed
    rows = {r.name: r for r in a.rows}
    assert not rows["obs_symmetry"].passed and not rows["dynamics_symmetry"].passed
    worst = " ".join(n for n, _ in rows["obs_symmetry"].worst)
    assert any(n in worst for n in named), worst
    assert {c["name"] for c in a.changed} == set(named)
    ops = GOOD_SPEC.operators()
    np.testing.assert_array_equal(a.qp["perm"], ops.obs_perm)
    np.testing.assert_array_equal(a.qp["sign"], ops.obs_sign)
    fixed = tmp_path / "fixed.toml"
    fixed.write_text(a.fixed_toml)
    f = load_spec(str(fixed), warn=False)
    assert f.joints == GOOD_SPEC.joints and [(b.to, b.flip) for b in f.obs] == [(b.to, b.flip) for b in GOOD_SPEC.obs]


def test_asym_eq8_probe():
    a = rollout_audit("toy-reach-asym", N)
    rows = {r.name: r for r in a.rows}
    # the arms and the reward are physically symmetric; only the initial distribution is not
    assert rows["reward_symmetry"].passed and rows["dynamics_symmetry"].passed
    assert rows["initial_symmetry_eq8"].p_value < 0.01
    assert a.passed and any("eq. 9" in n for n in a.notes)


def test_cli_exit_codes_and_fix(tmp_path, capsys):
    assert main(["audit", "toy-reach", "--samples", str(N)]) == 0
    p = tmp_path / "broken.toml"
    p.write_text(_elbows(GOOD))
    assert main(["audit", str(p), "--samples", str(N), "--fix"]) == 1
    fixed = tmp_path / "broken.fixed.toml"
    assert fixed.exists() and p.read_text() == _elbows(GOOD)
    assert main(["audit", str(fixed), "--samples", str(N)]) == 0
    assert main(["audit", "toy-reach", "--samples", "2"]) == 2
    capsys.readouterr()
