"""Issue #47: one `symrl audit --fix` repairs planted errors in the robot tasks' specs; failing
rows name every failing entry; the verdict does not turn with the sample count; `--json` prints
only JSON on stdout.

Cost: the planted specs of one task share one compiled sampling program (M_a is an argument of
it) and one env (`symrl.audit.rollout._registered_env`); only the `sym` network's small program
compiles per spec.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("symrl._verify", reason="native module not built")

from planted import ERROR_CLASSES, one_fix, plant  # noqa: E402
from symrl.audit.rollout import OUTLIER_RATE, fixed_toml, rollout_audit, spec_changes  # noqa: E402
from symrl.envs.registry import REGISTRY  # noqa: E402
from symrl.symmetry import load_spec, standalone_text  # noqa: E402

# one task per robot model (env folder); a robot added later must add its task here
ROBOT_TASKS = {"symrl.envs.humanoid": "humanoid-run", "symrl.envs.quadruped": "quadruped-locomotion",
               "symrl.envs.bimanual": "bimanual-lift", "symrl.envs.a1": "a1-locomotion",
               "symrl.envs.op3": "op3-locomotion", "symrl.envs.bidex": "bidex-lift-underarm"}
# robots whose planted errors are tested elsewhere: ANYmal C's spec has two generators, and `--fix` writes the
# joint table's own rows only (a wrong sign in either generator: tests/envs/test_anymal_train.py)
ELSEWHERE = {"symrl.envs.anymal": "tests/envs/test_anymal_train.py"}
N = 64
# audit seed 1: at seed 0 the shipped quadruped-locomotion spec fails initial_symmetry at 64 samples
# (p = 1/201, the smallest p of 200 permutations; it passes at seeds 1-3 and at 256 samples): the
# permutation test's 1% false alarm
AUDIT_SEED = 1


def test_every_robot_has_a_task_in_the_property_test():
    # the robot folder (symrl.envs.<robot>) of each lazily registered task module
    modules = {".".join(f.__qualname__[5:].split(".")[:3]) for f in REGISTRY.values()
               if f.__qualname__.startswith("lazy(")}
    assert modules - {"symrl.envs.toy"} - set(ELSEWHERE) == set(ROBOT_TASKS), "add the new robot's task to ROBOT_TASKS"


def _ops_equal(a, b):
    a, b = a.operators(), b.operators()
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("obs_perm", "obs_sign", "act_perm", "act_sign"))


_KNOWN = {}  # task -> pytest mark, for a robot whose one fix is known not to repair a case


@pytest.mark.parametrize("t,task", [pytest.param(t, task, id=task, marks=_KNOWN.get(task, ()))
                                    for t, task in enumerate(ROBOT_TASKS.values())])
def test_one_fix_repairs_planted_errors(t, task, tmp_path):
    """One case per error class (planted.ERROR_CLASSES): class c gets k = 1 + (t + c) % 3 errors
    from plant seed 10 t + c (t: the task's place in ROBOT_TASKS), so each task sees k = 1, 2, 3 and
    each class all three k over the three tasks; audit seed `AUDIT_SEED`. The audit fails, its one fix equals
    the shipped spec (operators and tables); the fixed spec's audit passes (run for the first
    case; the others' fixed specs have the same operators, hence the same audit)."""
    good = load_spec(task, warn=False)
    for c, kind in enumerate(ERROR_CLASSES):
        k, seed = 1 + (t + c) % 3, 10 * t + c
        changes, broken, fixed, same = one_fix(task, kind, k, seed, N, tmp_path, AUDIT_SEED, check_fixed=c == 0)
        assert changes and not broken.passed, broken.render()
        assert not broken.notes, broken.notes
        assert same, (kind, k, seed, changes, broken.changed)
        fixed_spec = load_spec(str(tmp_path / f"{task}-{kind}{k}-s{seed}.fixed.toml"), warn=False)
        assert _ops_equal(fixed_spec, good)
        if c == 0:
            assert fixed.passed, fixed.render()


def test_a_block_that_cannot_tell_joint_rows_apart_does_not_break_the_joint_table(tmp_path):
    """op3-locomotion, three swapped pairs (plant seed 41): ``qtilde_prev_t4`` holds the reset's
    stance on every fitted state, so its QP rounds a swapped pair to rows the other nine blocks
    contradict; each joint's row was then changed on its own where the blocks agreed and noted
    where they did not, and the fixed spec targeted right_hip_pitch twice. Synthetic, no simulator:
    toy-reach with its two joint pairs swapped (planted "swap"), pairs y = M_true x whose qdot
    block is one mirror-symmetric stance on every sample, and a fitted operator whose qdot reading
    is the truth for the shoulders and maps each elbow to itself with F = +1 (which fits that
    stance as well as the truth does). With the pairs the truth is recovered; without them the
    blocks disagree on the elbows, which the notes say, and no joint row is changed."""
    import symrl._verify as v

    from symrl.audit.rollout import qp_groups

    good = load_spec("toy-reach", warn=False)
    path = tmp_path / "toy-reach-swap.toml"
    path.write_text(fixed_toml(standalone_text(good.path), plant(good, "swap", 1, 0)))
    spec, truth = load_spec(str(path), warn=False), good.operators()
    assert spec.joints[0].to == 3  # left_shoulder <-> right_elbow
    q = spec.block_slice("qdot").start
    x = np.random.default_rng(0).normal(size=(200, spec.obs_dim))
    x[:, q:q + 4] = [0.3, 0.5, -0.3, -0.5]  # the stance, its own mirror
    y = x[:, truth.obs_perm] * truth.obs_sign
    perm, sign = truth.obs_perm.copy(), truth.obs_sign.copy()
    perm[[q + 1, q + 3]], sign[[q + 1, q + 3]] = [q + 1, q + 3], 1.0

    def fixed(changes):
        out = tmp_path / "fixed.toml"
        out.write_text(fixed_toml(path.read_text(), changes))
        return load_spec(str(out), warn=False)  # raises SpecError on a row targeted twice

    changes, notes = spec_changes(spec, perm, sign, x, y)
    assert not notes and fixed(changes).joints == good.joints, (changes, notes)
    changes, notes = spec_changes(spec, perm, sign)
    assert not [c for c in changes if c["kind"] == "joint"] and fixed(changes).joints == spec.joints
    assert [n.split(":")[0] for n in notes] == ["joint left_elbow", "joint right_elbow", "joint table"], notes
    assert "'right_shoulder' would be the target of both left_shoulder and left_elbow" in notes[-1]
    # the QP's own rounding of the constant block, whatever it is, gives the truth too
    res = v.nearest_operator(x, y, np.asarray(spec.operators().obs_perm, np.int64),
                             np.asarray(spec.operators().obs_sign, np.float64), qp_groups(spec, v))
    changes, notes = spec_changes(spec, res["perm"], res["sign"], x, y)
    assert not notes and fixed(changes).joints == good.joints, (changes, notes)


def test_failing_row_names_a_small_angular_velocity_error(tmp_path):
    """humanoid-run with the right/left shoulder2 F sign flipped and w_loc[1] (the pitch rate,
    which does not flip under the mirror) flipped: obs_symmetry fails on exactly these entries, as
    planted (a wrong sign shows wherever the entry is not zero); w_loc's excess is smaller than the
    torques', and the row still names it, in the text and in JSON."""
    good = load_spec("humanoid-run", warn=False)
    i = [j.name for j in good.joints].index
    changes = [dict(kind="joint", name=n, field="flip", old=-1, new=1) for n in ("right_shoulder2", "left_shoulder2")]
    changes.append(dict(kind="obs", name="w_loc", field="flip", old=[0, 2], new=[0, 1, 2]))
    path = tmp_path / "humanoid-run.toml"
    path.write_text(fixed_toml(standalone_text(good.path), changes))
    a = rollout_audit(str(path), N)
    row = {r.name: r for r in a.rows}["obs_symmetry"]
    shoulders = (i("right_shoulder2"), i("left_shoulder2"))
    expected = {("w_loc", (1,))} | {(b, shoulders) for b in ("q", "qdot", "tau", "a_prev")}
    assert not row.passed and {(b, ks) for b, ks, _ in row.failing_blocks} == expected, row.failing_blocks
    excess = {n: e for n, e, _ in row.failing}
    assert excess["w_loc[1]"] < max(e for n, e in excess.items() if n.startswith("tau"))
    assert "w_loc[1]" in a.render() and "tau[16,19] (2 of 21)" in a.render()
    js = {c["name"]: c for c in a.to_dict()["checks"]}["obs_symmetry"]
    assert {"block": "w_loc", "entries": [1], "dim": 3} in js["failing_blocks"]
    assert "w_loc[1]" in js["failing_summary"] and any(f["entry"] == "w_loc[1]" for f in js["failing"])
    # the QP's proposal repairs both, in spec terms
    assert {(c["name"], c["field"], str(c["new"])) for c in a.changed} == {
        ("right_shoulder2", "flip", "-1"), ("left_shoulder2", "flip", "-1"), ("w_loc", "flip", "[0, 2]")}


def test_verdict_does_not_turn_with_the_sample_count(tmp_path):
    """humanoid-run's shipped spec passes at 64 and at 2000 samples (at 2000 a contact event can put
    a sample over the dynamics tolerance: an outlier, tolerated up to 31 of 2000 samples, the
    binomial quantile of docs/spec.md); a planted F sign error fails at both."""
    good = load_spec("humanoid-run", warn=False)
    broken = tmp_path / "humanoid-run.toml"
    broken.write_text(fixed_toml(standalone_text(good.path), plant(good, "sign", 1, 0)))
    for n, allowed in ((N, 3), (2000, 31)):
        a = rollout_audit("humanoid-run", n, qp=False)
        assert a.passed, a.render()
        dyn = {r.name: r for r in a.rows}["dynamics_symmetry"]
        assert dyn.allowed == allowed and dyn.over <= allowed
        assert all(0 <= s < n and e > dyn.tolerance for s, _, e in dyn.outliers)
        b = rollout_audit(str(broken), n, qp=False)
        rows = {r.name: r for r in b.rows}
        assert not b.passed and not rows["obs_symmetry"].passed and not rows["dynamics_symmetry"].passed
        assert rows["obs_symmetry"].over == n  # the planted sign shows on every sample
    assert OUTLIER_RATE == 0.01


def test_json_stdout_is_only_json(tmp_path):
    """`--json` in a fresh process: stdout parses as JSON, anything else printed meanwhile goes to
    stderr. Every command with `--json` is run here, but sim2sim (tests/policy/test_sim2sim.py, on its A1 run)."""
    from symrl.cli import build_parser, main

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    with_json = {name for name, p in sub.choices.items() if any("--json" in a.option_strings for a in p._actions)}
    cases = {"audit", "eval", "sim2sim"}
    assert with_json == cases, f"add a case for {with_json - cases} here"

    def run(*argv):
        r = subprocess.run([sys.executable, "-m", "symrl.cli", *argv, "--json"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout), r.stderr

    report, _ = run("audit", "toy-reach", "--samples", "8")
    assert report[0]["static"]["task"] == "toy-reach" and report[0]["rollout"]["samples"] == 8
    assert main(["train", "toy-reach", "--method", "ppo", "--iterations", "1", "--num-envs", "16", "--no-progress",
                 "--no-audit", "--out", str(tmp_path / "run")]) == 0
    result, _ = run("eval", str(tmp_path / "run"), "--episodes", "2")
    assert result["task"] == "toy-reach" and result["episodes"] == 2 and len(result["returns"]) == 2
    report, _ = run("audit", "toy-reach", "--static")
    assert report[0]["task"] == "toy-reach" and report[0]["passed"]
