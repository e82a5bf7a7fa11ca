"""The rollout audit on toy-reach: broken specs are caught, named and fixed."""

import re

import numpy as np
import pytest

pytest.importorskip("symrl._verify", reason="native module not built")

from symrl.audit.rollout import rollout_audit  # noqa: E402
from symrl.cli import main  # noqa: E402
from symrl.symmetry import load_spec, standalone_text  # noqa: E402
from planted import flip_elbows, swap_targets_and_tips  # noqa: E402

GOOD_SPEC = load_spec("toy-reach", warn=False)
GOOD = standalone_text(GOOD_SPEC.path)  # with its robot's rows, to plant errors in
N = 64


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


@pytest.mark.parametrize("edit,named", [(flip_elbows, ["left_elbow", "right_elbow"]),
                                        (swap_targets_and_tips, ["target_l", "target_r", "tip_l", "tip_r"])],
                         ids=["elbow", "swap"])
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
    p.write_text(flip_elbows(GOOD))
    assert main(["audit", str(p), "--samples", str(N), "--fix"]) == 1
    fixed = tmp_path / "broken.fixed.toml"
    assert fixed.exists() and p.read_text() == flip_elbows(GOOD)
    assert main(["audit", str(fixed), "--samples", str(N)]) == 0
    assert main(["audit", "toy-reach", "--samples", "2"]) == 2
    capsys.readouterr()


# --- MJX: the asymmetric bimanual task audited under the eq. 8 claim --------------------------
#
# bimanual-place's extrinsic blocks (block and cup poses) have no `to`, so its eq. 8 and eq. 9
# matrices are the same; what `mode = "symmetric"` adds is the claim that the task is symmetric,
# and the audit then judges every entry. Physically (symrl/envs/bimanual/) the arms, the mirror
# of each object and the dynamics are symmetric (mirrored model, elliptic cones), but
# * the reward rewards the RIGHT hand's reach to the block (`reach_right`): r(g·x) pays the left
#   hand's distance instead, which differs while the block sits near the right hand;
# * the initial distribution is one-sided (block at y = -0.16, cup at y = +0.06).
# So reward_symmetry and initial_symmetry fail, obs and dynamics pass. (bimanual-handover is
# weaker for this: its reward swaps `reach_left` for `reach_right` exactly while the cube is at
# y > 0.1, i.e. on every state a random policy reaches from its reset, so only its initial
# distribution fails.) bimanual-lift, the symmetric task, passes the same checks.

MJX_N = 16
PHYSICAL = ("obs_symmetry", "reward_symmetry", "dynamics_symmetry", "initial_symmetry")


def test_bimanual_eq8_claim_fails_on_the_asymmetric_task_and_lift_passes(tmp_path):
    src = standalone_text("bimanual-place")
    assert 'mode = "asymmetric"' in src
    p = tmp_path / "bimanual-place-eq8.toml"
    p.write_text(src.replace('mode = "asymmetric"', 'mode = "symmetric"'))
    forced = rollout_audit(str(p), MJX_N, qp=False)
    rows = {r.name: r for r in forced.rows}
    assert not forced.passed, forced.render()
    assert not rows["reward_symmetry"].passed and rows["reward_symmetry"].residual > 0.05, forced.render()
    assert not rows["initial_symmetry"].passed and rows["initial_symmetry"].p_value < 0.01
    worst = [n for n, _ in rows["initial_symmetry"].worst[:2]]
    assert set(worst) == {"block_pos[1]", "cup_pos[1]"}, worst
    for name in ("spec_vs_kinematics", "obs_symmetry", "dynamics_symmetry", "policy_invariance"):
        assert rows[name].passed, forced.render()

    # the shipped eq. 9 spec of the same task passes: extrinsic blocks are not judged, the reward
    # is informational (same program as above: the compilation cache serves it)
    real = rollout_audit("bimanual-place", MJX_N, qp=False)
    rows = {r.name: r for r in real.rows}
    assert real.passed, real.render()
    assert rows["reward_symmetry"].info and not rows["reward_symmetry"].passed

    # at test_audit_fix.py's 64 samples: its compiled sampling program of bimanual-lift serves this audit too
    # (tests/conftest.py runs the two files in one worker)
    lift = rollout_audit("bimanual-lift", N, qp=False)
    rows = {r.name: r for r in lift.rows}
    assert lift.passed, lift.render()
    assert all(rows[n].passed and not rows[n].info for n in PHYSICAL)


def _wide(tmp_path, name, pairs):
    rows = "".join(f'[[obs]]\nname = "{n}"\ndim = 40\nkind = "intrinsic"\nflip = [1]\nto = "{pairs[n]}"\n\n'
                   for n in ("a_l", "a_r", "b_l", "b_r"))
    head = re.sub(r"^total_obs = .*\n", "", GOOD.split("[[obs]]")[0], flags=re.M)
    p = tmp_path / f"{name}.toml"
    p.write_text(head + '[[obs]]\nname = "q"\ndim = 4\nkind = "intrinsic"\njoints = true\n\n' + rows)
    return load_spec(str(p), warn=False)


def test_wide_blocks_split_by_offset_and_a_wrong_to_is_still_found(tmp_path):
    """Four 40-entry plain blocks, a_l <-> a_r and b_l <-> b_r: each pair is an 80-entry group,
    above MAX_GROUP, which Rust splits by in-block offset; the equal-size blocks then merge offset
    by offset (4 entries per group), and the true pairing a_l <-> b_r, a_r <-> b_l is recovered as
    block `to` rows. No simulator: synthetic pairs y = M_true x."""
    import symrl._verify as v

    from symrl.audit.rollout import qp_groups, spec_changes

    spec = _wide(tmp_path, "wide", {"a_l": "a_r", "a_r": "a_l", "b_l": "b_r", "b_r": "b_l"})
    truth = _wide(tmp_path, "truth", {"a_l": "b_r", "b_r": "a_l", "a_r": "b_l", "b_l": "a_r"}).operators()
    ops = spec.operators()
    groups = qp_groups(spec, v)
    assert max(map(len, groups)) <= v.MAX_GROUP
    assert sorted(len(g) for g in groups) == [2] + [4] * 41  # one-hot; q; one per offset
    assert all(set(ops.obs_perm[g]) == set(g) for g in groups)  # closed under M_s
    x = np.random.default_rng(0).normal(size=(300, spec.obs_dim))
    y = x[:, truth.obs_perm] * truth.obs_sign
    res = v.nearest_operator(x, y, np.asarray(ops.obs_perm, np.int64), np.asarray(ops.obs_sign), groups)
    np.testing.assert_array_equal(res["perm"], truth.obs_perm)
    changes, notes = spec_changes(spec, res["perm"], res["sign"])
    assert not notes
    assert {(c["name"], c["field"], c["new"]) for c in changes} == {
        ("a_l", "to", "b_r"), ("b_r", "to", "a_l"), ("a_r", "to", "b_l"), ("b_l", "to", "a_r")}


def test_env_flag_samples_another_task_and_a_size_mismatch_is_one_failing_row(tmp_path, capsys):
    """`--env TASK`: a transcription (a spec whose name is no registered task) audited on a
    runnable task's env; a spec of another observation size gets one failing row, not a traceback."""
    p = tmp_path / "transcribed.toml"
    p.write_text(GOOD.replace('name = "toy-reach"', 'name = "toy-reach-as-printed"', 1))
    assert main(["audit", str(p), "--env", "toy-reach", "--samples", str(N)]) == 0
    assert "toy-reach-as-printed rollout audit (64 samples): PASS" in capsys.readouterr().out
    p.write_text(p.read_text().replace("total_obs = 16", "total_obs = 17", 1)
                 + '\n[[obs]]\nname = "extra"\ndim = 1\nkind = "intrinsic"\n')
    a = rollout_audit(str(p), N, env="toy-reach")
    assert [(r.name, r.passed) for r in a.rows] == [("spec_vs_env_size", False)]
    assert a.rows[0].detail == "the spec has 19 observation and 4 action entries, the env 18 and 4"
    assert main(["audit", str(p), "--env", "no-such-task"]) == 2
    assert "--env no-such-task: not a registered task; valid: " in capsys.readouterr().err
