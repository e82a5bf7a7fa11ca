"""The gait-symmetry metric (`symrl.gait`) on synthetic timelines whose answer is known by
construction: square-wave contacts of period 40 steps (20 on, 20 off) with the right foot 0, 10 or
20 steps after the left, and sinusoidal joints whose partner is the half-period-shifted mirror,
exactly or with a phase error φ (then E = 2 sin(φ/2) / sqrt(1.125), worked out in
`test_joint_error_of_a_phase_error_is_the_hand_computed_value`)."""

import math

import numpy as np
import pytest

from symrl.gait import gait_metric, mirrored_joint_error, phase_offset, stride_period, touchdowns

PERIOD = 40
T = 220  # the steady part after one stride and the half-stride shift, steps 40..199: four whole periods


def square(shift: int, n: int = T, period: int = PERIOD) -> np.ndarray:
    """Contact on for the first half of each period, the period starting at step `shift`."""
    return ((np.arange(n) - shift) % period) < period // 2


def test_touchdowns_are_landings_after_a_swing_and_chatter_is_not_one():
    c = square(0)
    np.testing.assert_array_equal(touchdowns(c), [40, 80, 120, 160, 200])
    chatter = c.copy()
    chatter[50] = False  # one step off in the middle of a stance: no new touchdown
    np.testing.assert_array_equal(touchdowns(chatter), [40, 80, 120, 160, 200])
    np.testing.assert_array_equal(touchdowns(square(10)), [10, 50, 90, 130, 170, 210])


@pytest.mark.parametrize("shift, offset", [(20, 0.5), (10, 0.25), (0, 0.0), (30, 0.75)])
def test_phase_offset_of_a_square_wave_pair_is_exact(shift, offset):
    contacts = np.stack([square(0), square(shift)], axis=1)
    g = gait_metric(contacts, [(0, 1)], feet=["L", "R"])
    assert g.stride == PERIOD and g.reasons == ()
    assert g.offsets.tolist() == [offset]
    assert g.offset_error.tolist() == [abs(offset - 0.5)]


def test_a_trot_and_a_bound_on_four_feet():
    # FL, FR, RL, RR: the trot's diagonals in phase (FL with RR), each side pair half a stride apart;
    # the bound's front pair in phase, hind pair in phase, half a stride after the front
    trot = np.stack([square(0), square(20), square(20), square(0)], axis=1)
    bound = np.stack([square(0), square(0), square(20), square(20)], axis=1)
    pairs = [(0, 1), (2, 3)]
    assert gait_metric(trot, pairs).offsets.tolist() == [0.5, 0.5]
    assert gait_metric(bound, pairs).offsets.tolist() == [0.0, 0.0]


def test_offset_near_zero_is_averaged_on_the_circle():
    # the right foot lands one step before the left (offset 39/40) and one after (1/40) in turn:
    # the circular mean is 0, where an arithmetic mean would say 0.5 (and the next touchdown after
    # the left's, instead of the nearest, 1/40 every time)
    right = np.zeros(440, bool)
    for k, land in enumerate(range(40, 440, 40)):  # ten of each
        right[land + (1 if k % 2 else -1):land + 20] = True
    off = phase_offset(square(0, 440), right, 40.0, start=40)
    assert min(off, 1 - off) == pytest.approx(0.0, abs=1e-9)


def _sines(phase_error: float, n: int = T, period: int = PERIOD):
    """Joints (left, right, centre): the right is the left half a period later (+ `phase_error`
    [rad]); the centre joint (flips, maps to itself) is 0.5 sin, whose value half a period later is
    its negative."""
    x = 2 * np.pi * np.arange(n) / period
    return np.stack([np.sin(x), np.sin(x + np.pi + phase_error), 0.5 * np.sin(x)], axis=1)


PERM, SIGN = np.array([1, 0, 2]), np.array([1.0, 1.0, -1.0])


def test_joint_error_of_a_half_period_mirrored_gait_is_zero():
    err, why = mirrored_joint_error(_sines(0.0), PERM, SIGN, float(PERIOD), start=PERIOD)
    assert why == "" and err == pytest.approx(0.0, abs=1e-12)


def test_joint_error_of_a_phase_error_is_the_hand_computed_value():
    # m_L(t) = q_R(t + P/2) = sin(x + φ), so q_L - m_L = sin x - sin(x + φ) = -2 sin(φ/2) cos(x + φ/2):
    # mean square 2 sin²(φ/2) over whole periods; the same for the right joint; 0 for the centre.
    # Spread: mean squares 1/2, 1/2, 1/8 about zero means. E² = (4 sin²(φ/2) / 3) / (1.125 / 3).
    phi = np.pi / 3
    want = 2 * math.sin(phi / 2) / math.sqrt(1.125)  # 0.9428...
    err, why = mirrored_joint_error(_sines(phi), PERM, SIGN, float(PERIOD), start=PERIOD)
    assert why == "" and err == pytest.approx(want, rel=1e-9)
    assert want == pytest.approx(0.9428090416, rel=1e-9)
    # the same through gait_metric, with a trot's contacts
    contacts = np.stack([square(0), square(20)], axis=1)
    g = gait_metric(contacts, [(0, 1)], _sines(phi), PERM, SIGN)
    assert g.joint_error == pytest.approx(want, rel=1e-9) and g.offsets.tolist() == [0.5]


def test_odd_stride_interpolates_half_a_stride():
    # period 41: half a stride is 20.5 steps, between two recorded steps; a sine is close to its
    # linear interpolation (error of order (2π/41)² / 8 of the amplitude), far below a real mismatch
    period = 41
    x = 2 * np.pi * np.arange(300) / period
    q = np.stack([np.sin(x), np.sin(x + np.pi)], axis=1)
    err, why = mirrored_joint_error(q, np.array([1, 0]), np.ones(2), float(period), start=period)
    assert why == "" and err < 0.01
    stride, _ = stride_period(np.stack([square(0, 300, period), square(20, 300, period)], axis=1))
    assert stride == period


def test_degenerate_timelines_are_nan_with_a_reason():
    always = np.ones(T, bool)
    g = gait_metric(np.stack([always, always], axis=1), [(0, 1)], feet=["FL", "FR"])
    assert math.isnan(g.stride) and math.isnan(g.offsets[0])
    assert g.reasons == ("stride: fewer than 2 strides of any foot in 220 steps (FL never lifts; FR never lifts)",)
    # one foot walks, its partner never lifts: a stride, no offset
    g = gait_metric(np.stack([square(0), always], axis=1), [(0, 1)], feet=["FL", "FR"])
    assert g.stride == PERIOD and math.isnan(g.offsets[0])
    assert g.reasons == ("offset FL/FR: fewer than 2 touchdowns of FL after step 40, or none of FR",)
    # two landings only (one interval): fewer than 2 strides
    short = np.stack([square(0, 90), square(20, 90)], axis=1)
    assert math.isnan(gait_metric(short, [(0, 1)]).stride)
    # joints that do not move, and a steady part too short for the joint error
    contacts = np.stack([square(0), square(20)], axis=1)
    g = gait_metric(contacts, [(0, 1)], np.zeros((T, 2)), np.array([1, 0]), np.ones(2))
    assert math.isnan(g.joint_error) and g.reasons == ("joint error: the joints do not move in the steady part",)
    err, why = mirrored_joint_error(_sines(0.0, 90), PERM, SIGN, 40.0, start=40)
    assert math.isnan(err) and "shorter than a stride" in why
    s = gait_metric(np.stack([always, always], axis=1), [(0, 1)]).summary()
    assert s["stride"] is None and s["offsets"] == [None] and s["joint_error"] is None


def test_bad_input_is_one_clear_line():
    with pytest.raises(ValueError, match=r"contacts must be \[T, feet\]"):
        gait_metric(np.ones(10, bool), [(0, 1)])
    with pytest.raises(ValueError, match="pairs .* must name columns of the 2 feet"):
        gait_metric(np.ones((10, 2), bool), [(0, 2)])
    with pytest.raises(ValueError, match="q must be"):
        mirrored_joint_error(np.zeros((10, 3)), np.array([1, 0]), np.ones(2), 4.0)


@pytest.mark.parametrize("task", ["a1-locomotion", "quadruped-locomotion", "op3-locomotion", "humanoid-run"])
def test_foot_contact_agrees_with_mujocos_own_contacts(task):
    """`feet_on_floor` at zero tolerance against MuJoCo's collision detection (CPU, no MJX compile): a
    foot touches when one of its geoms has a contact with dist < 0, over random poses around the
    initial one (raised or sunk by up to 2 cm, tilted, joints moved)."""
    import types

    import mujoco

    import symrl.envs as envs
    from symrl.envs.legged import feet_on_floor

    try:
        env = envs.load(task)
    except envs.registry.ModelFilesError as e:
        pytest.skip(f"{task}: model files not found ({e})")
    mj = env.mj_model
    d = mujoco.MjData(mj)
    feet = [env.foot_geoms[f] for pair in env.gait_feet for f in pair]
    assert env.gait and len(feet) == 2 * len(env.gait_feet)
    rng = np.random.default_rng(0)
    q0 = env._init_qpos(mj)
    seen = set()
    for _ in range(40):
        d.qpos[:] = q0
        d.qpos[2] += rng.uniform(-0.02, 0.02)
        d.qpos[3:7] = q0[3:7] + rng.normal(0, 0.05, 4)
        d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
        d.qpos[7:] += rng.normal(0, 0.1, mj.nq - 7)  # every joint after the free joint
        mujoco.mj_forward(mj, d)
        data = types.SimpleNamespace(geom_xpos=d.geom_xpos, geom_xmat=d.geom_xmat.reshape(-1, 3, 3))
        ours = np.asarray(feet_on_floor(mj, data, feet, tolerance=0.0))
        con = d.contact[:d.ncon]
        hit = {int(g) for c in range(d.ncon) if con.dist[c] < 0 for g in (con.geom1[c], con.geom2[c])}
        theirs = np.array([any(mj.geom(n).id in hit for n in foot) for foot in feet])
        np.testing.assert_array_equal(ours, theirs)
        seen.update(ours.tolist())
        assert np.asarray(env.foot_contact(data)).shape == (len(feet),)
    assert seen == {True, False}  # both cases met


# a gait.json as `symrl.compare.runner.record_gait` writes it: seed 0 walks (two episodes), seed 1 fell at once
GAIT_RECORD = {
    "checkpoint": "best", "iterations": [7, 9], "episodes": 2, "reset_seed": 0, "dt": 0.02,
    "feet": ["FL", "FR", "RL", "RR"], "pairs": [[0, 1], [2, 3]],
    "seeds": [
        {"episodes": [
            {"length": 200, "steps": 201, "stride": 25.0, "offsets": [0.5, 0.5], "offset_error": [0.0, 0.0],
             "joint_error": 0.2, "reasons": []},
            {"length": 200, "steps": 201, "stride": 27.0, "offsets": [0.5, 0.4], "offset_error": [0.0, 0.1],
             "joint_error": None, "reasons": ["joint error: the joints do not move in the steady part"]}]},
        {"episodes": [
            {"length": 3, "steps": 4, "stride": None, "offsets": [None, None], "offset_error": [None, None],
             "joint_error": None, "reasons": ["stride: fewer than 2 strides of any foot in 4 steps"]}] * 2},
    ],
}


def test_gait_summary_table_csv_and_figure_of_a_gait_record(tmp_path):
    """What compare shows of a gait.json, against values worked out by hand from `GAIT_RECORD`: seed 0's
    offsets are (0.5, 0.5) and the circular mean of 0.5 and 0.4 = 0.45; its |offset - 0.5| is the mean of
    0, 0, 0, 0.1 = 0.025, its joint error 0.2 (the other episode's is NaN), its stride (25 + 27) / 2 steps
    x 0.02 s = 0.52 s; seed 1 has none of them."""
    import csv

    from symrl.compare.metrics import GaitSummary, summary_table
    from symrl.compare.report import markdown_table, write_report

    g = GaitSummary.of(GAIT_RECORD)
    assert g.pairs == ("FL/FR", "RL/RR") and g.iterations == (7, 9) and g.checkpoint == "best"
    np.testing.assert_allclose(g.offsets[0], [0.5, 0.45], atol=1e-12)
    assert np.isnan(g.offsets[1]).all()
    assert g.offset_error.mean == pytest.approx(0.025) and g.offset_error.n == 1
    assert g.joint_error.mean == pytest.approx(0.2) and g.stride.mean == pytest.approx(0.52)
    ramp = np.linspace(1, 10, 5)
    rows = summary_table({"ppo": np.stack([ramp, ramp]), "sym": np.stack([ramp, 2 * ramp])}, 5, task="a1-locomotion",
                         gaits={"sym": g})
    md = markdown_table(rows)
    assert "| Task | Method | Checkpoint | Stride [s] | Phase offset | |offset − 0.5| (↓) |" in md
    assert "|  | Sym | best (it. 7, 9) | 0.52 | FL/FR 0.5, RL/RR 0.45 | 0.025 | 0.2 |" in md
    assert "| a1-locomotion | PPO | — | — | — | — | — |" in md
    files = write_report(rows, None, tmp_path)
    assert files["gait"] == tmp_path / "compare_gait.png" and files["gait"].stat().st_size > 0
    with open(files["csv"], newline="") as fh:
        by_method = {r["Method"]: r for r in csv.DictReader(fh)}
    assert float(by_method["Sym"]["gait_offset_error_mean"]) == pytest.approx(0.025)
    assert float(by_method["Sym"]["gait_stride_s_mean"]) == pytest.approx(0.52)
    assert by_method["Sym"]["gait_offsets"] == "FL/FR 0.5, RL/RR 0.45" and by_method["PPO"]["gait_offsets"] == ""
    # a comparison without gaits (every committed results folder) has neither the table nor the columns
    rows = summary_table({"ppo": np.stack([ramp, ramp])}, 5, task="a1-locomotion")
    files = write_report(rows, None, tmp_path / "old")
    assert "Phase offset" not in files["markdown"].read_text() and "gait" not in files
    assert "gait" not in files["csv"].read_text()
