"""MJX humanoid and quadruped tasks: smoke, physical mirror vs the spec's operators, contact
pruning, and the spec's joint table against the model's kinematics.

XLA compile time dominates on CPU (about a minute per task on 2 cores), so each task compiles ONE
function: reset, then a T-step `lax.scan` that at every step mirrors the current state x and
steps the pair (x, g·x) with (a, M_a a) in one vmapped call. It runs twice, with zero and with
random actions (same shapes, so no recompile), and every assertion reads those two rollouts.

Tolerances (float32):
* obs(g·x) == swap_onehot(M_s(obs(x))): atol 1e-4 + rtol 1e-5 (seen: ~1e-7). The mirrored state
  is a physical state, so its side one-hot is (1, 0) like every observation; M_s swaps the
  one-hot, hence `swap_onehot` on the right-hand side.
* reward(g·x, M_a a) == reward(x, a) after one step: atol 1e-3 + rtol 1e-4 (seen: ~1e-5). The two
  steps are two runs of the contact solver (1-2 Newton iterations, not converged, with
  data-dependent line-search exits) on mirror-image problems; they agree to rounding, amplified
  a little by contact stiffness.

Both mirror checks follow the rollout audit's outlier rule (`assert_mirror_close`): every sample of
the two rollouts within its tolerance but at most `allowed_outliers(n)` of the n = 2T samples, the
audit's binomial allowance. Exact agreement cannot hold at a contact event: the mirrored state
differs from the exact mirror in its last bits, a contact's onset is a threshold, so one of the two
float32 simulations can open a foot contact a step before the other (reward mismatches up to 0.23
at lift-off and touch-down, seen on ANYmal C at a 2 ms step and 6 solver iterations).
"""

import functools
import importlib
import math
from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symrl.audit.rollout import allowed_outliers
from symrl.envs.base import reward_terms
from symrl.symmetry import load_spec, mirror_act, mirror_obs, swap_onehot

TASKS = {
    "humanoid-run": ("symrl.envs.humanoid.run", "HumanoidRun"),
    "humanoid-backflip": ("symrl.envs.humanoid.backflip", "HumanoidBackflip"),
    "cg-humanoid-run": ("symrl.envs.humanoid.cg_run", "CgHumanoidRun"),
    "quadruped-locomotion": ("symrl.envs.quadruped.locomotion", "QuadrupedLocomotion"),
    "quadruped-handstand": ("symrl.envs.quadruped.handstand", "QuadrupedHandstand"),
    "op3-locomotion": ("symrl.envs.op3.locomotion", "Op3Locomotion"),
    "op3-pickup-box": ("symrl.envs.op3.pickup", "Op3PickupBox"),
    "a1-locomotion": ("symrl.envs.a1.locomotion", "A1Locomotion"),
    "a1-handstand": ("symrl.envs.a1.handstand", "A1Handstand"),
    "bidex-lift-underarm": ("symrl.envs.bidex.lift_underarm", "LiftUnderarm"),
}
T = 100
# XLA options of these programs: the rollout audit's (`symrl.audit.rollout.MJX_COMPILER_OPTIONS`), no CPU fusion
# emitters. Measured on the 2-core CPU, empty cache, compile + one run (optimisation level 0 and no expensive LLVM
# passes, as before / these): bidex-lift-underarm 31 + 14.7 s / 33 + 0.8 s (the three runs took 44 s unoptimised),
# op3-pickup-box 20 + 1.3 s / 18 + 0.2 s, the other tasks 8-16 s either way and 0.1-0.6 s a run.
COMPILE_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def make_env(task, **kw):
    """The task's env; skipped where its model files are not at hand (the paper's robots come from
    $MENAGERIE_ROOT / $SYMRL_ISAACGYMENVS, which tests/conftest.py points at ../shared)."""
    module, cls = TASKS[task]
    try:
        return getattr(importlib.import_module(module), cls)(**kw)
    except FileNotFoundError as e:
        if not any(v in str(e) for v in ("SYMRL_ISAACGYMENVS", "MENAGERIE_ROOT", "menagerie")):
            raise
        pytest.skip(f"{task}: model files not found ({e})")


def _program(env):
    ops = env.ops

    def run(key, actions, kick):
        state = env.reset(key)  # kick: added to the initial qvel (0 but in the divergence test)
        state = state.replace(pipeline_state=state.pipeline_state.replace(qvel=state.pipeline_state.qvel + kick))

        def one(x, a):
            gx = env.mirror_state(x)
            pair = jax.tree.map(lambda u, v: jnp.stack([u, v]), x, gx)
            nxt = jax.vmap(env.step)(pair, jnp.stack([a, mirror_act(a, ops)]))
            out = {"obs": x.obs, "mirror_obs": gx.obs, "reward": nxt.reward, "done": nxt.done,
                   "next_min_body_z": jnp.min(nxt.pipeline_state.xpos[0, 1:, 2]),
                   "speed": jnp.max(jnp.abs(nxt.pipeline_state.qvel[0])),
                   "term_sum": sum(reward_terms(nxt.metrics).values()),
                   "terms": jnp.int32(len(reward_terms(nxt.metrics)))}
            return jax.tree.map(lambda u: u[0], nxt), out

        return jax.lax.scan(one, state, actions)[1]

    return jax.jit(run, compiler_options=COMPILE_OPTIONS)


def assert_mirror_close(actual, desired, atol, rtol, labels=None, what="mirror check"):
    """`|actual - desired| <= atol + rtol * |desired|` (numpy's `assert_allclose` bound, the audit's
    `tol + rtol·|b|`) on every sample but the audit's outliers: at most `allowed_outliers(n)` of the
    n samples (axis 0) may have an entry over it (NaN counts as over).

    Args:
        actual, desired: `[n, ...]` paired samples (the mirrored run's and the original's).
        labels: n sample names for the message (default: the sample index).
    Returns:
        (samples over tolerance, allowed).
    Raises:
        AssertionError: naming every sample over tolerance (its worst entry and excess) and the allowance.
    """
    a, b = np.asarray(actual, np.float64), np.asarray(desired, np.float64)
    assert a.shape == b.shape, (a.shape, b.shape)
    n = len(a)
    excess = (np.abs(a - b) - (atol + rtol * np.abs(b))).reshape(n, -1)
    excess = np.where(np.isnan(excess), np.inf, excess)
    over = np.flatnonzero((excess > 0).any(axis=1))
    allowed = allowed_outliers(n)
    if len(over) > allowed:
        labels = [str(i) for i in range(n)] if labels is None else labels
        worst = excess.argmax(axis=1)
        named = ", ".join(f"{labels[i]} [{worst[i]}] +{excess[i, worst[i]]:.3g}" for i in over)
        raise AssertionError(
            f"{what}: {len(over)} of {n} samples over atol {atol:g} + rtol {rtol:g}·|desired|, allowed "
            f"{allowed} (the rollout audit's outlier rule, symrl.audit.rollout.allowed_outliers): {named}")
    return len(over), allowed


def _pooled(key, *outs):
    """`key` of the rollouts `outs` (name, rollout) stacked into one `[n, ...]` sample set, with labels."""
    values = np.concatenate([out[key] for _, out in outs])
    return values, [f"{name} step {t}" for name, out in outs for t in range(len(out[key]))]


@functools.lru_cache(maxsize=None)
def rollouts(task):
    """(env, zero-action rollout, random-action rollout, rollout from a state whose first joint
    spins at 10 x max_speed) as numpy, computed once per task."""
    env = make_env(task)
    run = _program(env)
    nv = env.mj_model.nv
    zero = run(jax.random.PRNGKey(0), jnp.zeros((T, env.action_size)), jnp.zeros(nv))
    rand = run(jax.random.PRNGKey(1), jax.random.uniform(jax.random.PRNGKey(2), (T, env.action_size),
                                                         minval=-1.0, maxval=1.0), jnp.zeros(nv))
    spun = run(jax.random.PRNGKey(0), jnp.zeros((T, env.action_size)),
               jnp.zeros(nv).at[nv - 1].set(10 * env.params.max_speed))
    return env, *(jax.tree.map(np.asarray, out) for out in (zero, rand, spun))


@pytest.mark.parametrize("task", TASKS)
def test_smoke_dims_and_finite(task):
    env, zero, rand, _ = rollouts(task)
    spec = load_spec(task, warn=False)
    assert env.observation_size == spec.obs_dim == zero["obs"].shape[-1]
    assert env.action_size == spec.act_dim
    assert env.backend == "mjx"
    for out in (zero, rand):
        assert all(np.isfinite(v).all() for v in out.values())


@pytest.mark.parametrize("task", TASKS)
def test_mirror_state_obs_matches_spec_operator(task):
    env, zero, rand, _ = rollouts(task)
    got, labels = _pooled("mirror_obs", ("zero", zero), ("rand", rand))
    obs, _ = _pooled("obs", ("zero", zero), ("rand", rand))
    want = np.asarray(swap_onehot(jnp.asarray(mirror_obs(obs, env.ops)), env.ops))
    assert_mirror_close(got, want, atol=1e-4, rtol=1e-5, labels=labels, what=f"{task} obs(g·x) vs M_s obs(x)")
    # the rollout left the initial pose: the check ran on states that are not mirror-symmetric
    assert np.abs(rand["obs"][-1] - np.asarray(mirror_obs(rand["obs"][-1], env.ops))).max() > 1e-2


@pytest.mark.parametrize("task", TASKS)
def test_reward_invariant_under_mirror(task):
    _, zero, rand, _ = rollouts(task)
    r, labels = _pooled("reward", ("zero", zero), ("rand", rand))
    assert_mirror_close(r[:, 1], r[:, 0], atol=1e-3, rtol=1e-4, labels=labels,
                        what=f"{task} reward(g·x, M_a a) vs reward(x, a)")
    for out in (zero, rand):
        np.testing.assert_array_equal(out["done"][:, 1], out["done"][:, 0])


def _binomial_allowance(n, rate=Fraction(1, 100), alpha=Fraction(1, 100)):
    """Reference for `allowed_outliers`, exact: the smallest m with P(X > m) <= alpha, X ~ Binomial(n, rate)."""
    tail = Fraction(1)
    for m in range(n + 1):
        tail -= math.comb(n, m) * rate**m * (1 - rate) ** (n - m)
        if tail <= alpha:
            return m
    return n


@pytest.mark.parametrize("n", [2 * T, 256, 2000])
def test_mirror_check_allows_the_audits_outliers_at_contact_events(n):
    """A foot contact that opens in one of the two mirrored simulations a step before the other: k
    rewards off by 0.23 (lift-off and touch-down, as on ANYmal C) among n within tolerance. The mirror
    checks' helper passes k <= allowed(n) and fails at allowed(n) + 1 naming the samples and the
    allowance; allowed(n) is the audit's, pinned against the binomial formula computed here."""
    from symrl.audit.rollout import ALPHA, OUTLIER_RATE

    assert OUTLIER_RATE == ALPHA == 0.01
    allowed = _binomial_allowance(n)
    assert allowed_outliers(n) == allowed == {2 * T: 6, 256: 7, 2000: 31}[n]
    rng = np.random.default_rng(n)
    r = rng.uniform(-2.0, 2.0, n).astype(np.float32)
    mirrored = r + rng.uniform(-1e-4, 1e-4, n).astype(np.float32)  # rounding, within atol 1e-3
    assert assert_mirror_close(mirrored, r, atol=1e-3, rtol=1e-4) == (0, allowed)
    events = rng.choice(n, allowed + 1, replace=False)
    for k, i in enumerate(events[:allowed]):
        mirrored[i] += 0.23 if k % 2 else -0.23
        assert assert_mirror_close(mirrored, r, atol=1e-3, rtol=1e-4) == (k + 1, allowed)
    mirrored[events[allowed]] += 0.23
    labels = [f"step {t}" for t in range(n)]
    with pytest.raises(AssertionError) as e:
        assert_mirror_close(mirrored, r, atol=1e-3, rtol=1e-4, labels=labels, what="reward")
    msg = str(e.value)
    assert msg.startswith(f"reward: {allowed + 1} of {n} samples over atol 0.001 + rtol 0.0001·|desired|, "
                          f"allowed {allowed} ")
    assert all(f"step {i} [0] +0.229" in msg for i in events)
    # the per-sample tolerance is unchanged: just over it counts as over, as a 0.23 excess does
    mirrored[events[allowed]] = r[events[allowed]] + np.float32(1e-3 + 1e-4 * abs(r[events[allowed]]) + 1e-5)
    with pytest.raises(AssertionError, match=f"{allowed + 1} of {n} samples"):
        assert_mirror_close(mirrored, r, atol=1e-3, rtol=1e-4)
    mirrored[events[allowed]] = np.nan
    with pytest.raises(AssertionError, match=f"{allowed + 1} of {n} samples"):
        assert_mirror_close(mirrored, r, atol=1e-3, rtol=1e-4)


@pytest.mark.parametrize("task", TASKS)
def test_reward_is_the_sum_of_its_named_terms(task):
    """metrics["reward/<term>"] add up to the reward (in another order: to rounding), diverged steps included."""
    _, zero, rand, spun = rollouts(task)
    for out in (zero, rand, spun):
        assert (out["terms"] >= 3).all()
        np.testing.assert_allclose(out["term_sum"], out["reward"], atol=1e-5, rtol=1e-6)


@pytest.mark.parametrize("task", TASKS)
def test_a_diverged_step_ends_the_episode_with_reward_zero(task):
    """A joint far past max_speed (a diverged solver) ends the episode at once with reward 0,
    while the zero- and random-action rollouts stay well below max_speed and keep their rewards."""
    env, zero, rand, spun = rollouts(task)
    assert (spun["done"][0] == 1).all() and (spun["reward"][0] == 0).all()
    for out in (zero, rand):
        assert out["speed"].max() < env.params.max_speed / 4
        assert (out["reward"][0] != 0).all()


@pytest.mark.parametrize("task", TASKS)
def test_pruned_contacts_hold_the_body_above_the_floor(task):
    """No body origin below z = -0.05 in any state the episode reaches, up to and including the
    terminal one: a body that would need a pruned contact ends the episode before it can sink.
    (The humanoid, unpowered, squats down and ends at about step 60 of 100; stepped on past its
    end, its hands and then the rest pass through the floor, which no training episode sees.)"""
    _, zero, rand, _ = rollouts(task)
    for out in (zero, rand):
        done = out["done"][:, 0] > 0.5
        end = int(np.argmax(done)) if done.any() else T - 1
        assert out["next_min_body_z"][:end + 1].min() > -0.05
    if task.startswith("quadruped"):  # it stands on its toes with a zero action: all 100 steps
        assert not (zero["done"][:, 0] > 0.5).any()


@pytest.mark.parametrize("task", TASKS)
def test_spec_joint_table_is_the_kinematics_derived_one(task):
    from symrl.envs.mirror import joint_table_disagreements

    env = make_env(task)
    assert joint_table_disagreements(load_spec(task, warn=False), env.mj_model) == []


def test_derived_humanoid_table_differs_from_printed_table9_only_in_the_shoulders():
    from pathlib import Path

    from symrl.envs.humanoid.model import make_model
    from symrl.envs.mirror import derive_actuator_table

    printed = Path(__file__).resolve().parents[2] / "tasks" / "paper" / "cg-humanoid-locomotion.toml"
    if not printed.exists():
        pytest.skip("paper transcription not present")
    paper = load_spec(printed, warn=False)
    derived = derive_actuator_table(make_model())
    differ = {j.name for j in paper.joints
              if (derived[j.name].flip, derived[j.name].partner) != (j.flip, paper.joints[j.to].name)}
    assert differ == {"left_shoulder1", "left_shoulder2", "right_shoulder1", "right_shoulder2"}
    assert all(derived[n].flip == -1 for n in differ)


def test_cg_humanoid_kinematics_give_printed_table9_row_for_row():
    """nv_humanoid.xml's mirrored left axes make the derived table Table 9 exactly (dm_control's
    humanoid differs in the shoulders, above); the runnable spec is that table."""
    from pathlib import Path

    from symrl.envs.mirror import derive_actuator_table

    printed = load_spec(Path(__file__).resolve().parents[2] / "tasks" / "paper" / "cg-humanoid-locomotion.toml",
                        warn=False)
    derived = derive_actuator_table(make_env("cg-humanoid-run").mj_model)
    assert len(derived) == len(printed.joints) == 21
    for j in printed.joints:
        assert (derived[j.name].flip, derived[j.name].partner, derived[j.name].side) == (
            j.flip, printed.joints[j.to].name, j.side), j.name
    runnable = load_spec("cg-humanoid-run", warn=False)
    assert [(j.name, j.flip, j.to, j.side) for j in runnable.joints] == [
        (j.name, j.flip, j.to, j.side) for j in printed.joints]


def test_derived_quadruped_table_has_table29_pattern():
    from symrl.envs.mirror import derive_actuator_table
    from symrl.envs.quadruped.model import make_model

    derived = derive_actuator_table(make_model())
    for name, row in derived.items():
        kind, leg = name.split("_", 1)
        assert row.flip == (-1 if kind == "yaw" else 1)
        assert row.partner == f"{kind}_{leg.replace('left', 'X').replace('right', 'left').replace('X', 'right')}"
        assert row.side == ("L" if leg.endswith("left") else "R")


# --- sides in the robot's own frame; the one comparison of a spec's joint table -------------------

LEG = """<body name="{s}_leg" pos="0 {y} 0"><joint name="{s}_hip" axis="1 0 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.1"/>
      <body name="{s}_shin" pos="0 0 -0.2"><joint name="{s}_knee" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.1"/></body></body>"""
ROBOTS = {  # (robot MJCF, expected side of the left leg's rows)
    # one root on the plane, its frame upright, yawed by a half-turn (as ANYmal C's base faces -x) or
    # upside down: its legs at +y in its own frame are its left ones, wherever they are in the world
    **{turn: (f"""<body name="base" pos="0 0 0.5" quat="{quat}"><freejoint/>
      <geom type="box" size="0.2 0.1 0.05" mass="1"/>{LEG.format(s="left", y=0.1)}{LEG.format(s="right", y=-0.1)}
      </body>""", "L") for turn, quat in (("upright", "1 0 0 0"), ("yawed", "0 0 0 1"), ("upside-down", "0 1 0 0"))},
    # two roots off the plane, both yawed by a half-turn (two arms on mirrored bases): the world's frame
    "two-yawed-bases": ("".join(f"""<body name="{s}_base" pos="0 {y} 0.5" quat="0 0 0 1">
      <geom type="box" size="0.05 0.05 0.05" mass="1"/>{LEG.format(s=s, y=0)}</body>"""
                                for s, y in (("left", 0.3), ("right", -0.3))), "L"),
}


def _robot(body: str):
    import mujoco

    motors = "".join(f'<motor name="{s}_{j}" joint="{s}_{j}"/>' for s in ("left", "right") for j in ("hip", "knee"))
    xml = f"<mujoco><worldbody>{body}</worldbody><actuator>{motors}</actuator></mujoco>"
    return mujoco.MjModel.from_xml_string(xml)


@pytest.mark.parametrize("robot", ROBOTS)
def test_sides_are_read_in_the_root_frame_at_qpos0(robot):
    """A root yawed by 180 degrees (or turned upside down) keeps its left legs left: sides come
    from the anchors' y in the root body's frame, not the world's (which called them "R"); roots off
    the plane (two mirrored bases) read the world's. Partners and flips do not depend on the frame."""
    from symrl.envs.mirror import MirrorRow, derive_actuator_table

    body, left = ROBOTS[robot]
    right = {"L": "R", "R": "L"}[left]
    want = {f"{s}_{j}": MirrorRow(f"{s}_{j}", f"{o}_{j}", -1 if j == "hip" else 1, side)
            for s, o, side in (("left", "right", left), ("right", "left", right)) for j in ("hip", "knee")}
    assert derive_actuator_table(_robot(body)) == want


def test_anymal_c_facing_minus_x_has_its_left_legs_left():
    """MuJoCo Menagerie's ANYmal C (the mesh-free copy in ../shared: its README's loading, meshes
    stripped) has its base at quat 0 0 0 1: read in the world's frame its LF/LH legs were "R"."""
    import os
    from pathlib import Path

    from symrl.envs import assets
    from symrl.envs.mirror import derive_actuator_table

    path = Path(os.environ.get("MENAGERIE_ROOT", "")) / "anybotics_anymal_c" / "scene_mjx.xml"
    if not path.is_file():
        pytest.skip("no anybotics_anymal_c under $MENAGERIE_ROOT")
    spec = assets.mjcf_spec(path)
    assets.strip_meshes(spec)
    table = derive_actuator_table(spec.compile())
    assert len(table) == 12
    for name, row in table.items():  # LF_HAA <-> RF_HAA, ...; abduction (HAA) axes along x: F = -1
        other = {"L": "R", "R": "L"}[name[0]]
        assert (row.side, row.partner, row.flip) == (name[0], other + name[1:], -1 if name.endswith("HAA") else 1)


# the planted joint table of a1-locomotion: FL/FR hip flips, a swap of the rear thigh/calf partners
# (each flip +1) and the sides of the front legs; the rows the comparison must name, with their columns
A1_PLANTED = ([dict(kind="joint", name=n, field="flip", old=-1, new=1) for n in ("FL_hip", "FR_hip")]
              + [dict(kind="joint", name=a, field="to", old="", new=b) for a, b in (
                  ("RL_thigh", "RR_calf"), ("RR_calf", "RL_thigh"), ("RL_calf", "RR_thigh"), ("RR_thigh", "RL_calf"))]
              + [dict(kind="joint", name=f"{leg}_{link}", field="side", old="", new=side)
                 for leg, side in (("FL", "R"), ("FR", "L")) for link in ("hip", "thigh", "calf")])
A1_DISAGREE = [("FL_hip", ("flip", "side")), ("FL_thigh", ("side",)), ("FL_calf", ("side",)),
               ("FR_hip", ("flip", "side")), ("FR_thigh", ("side",)), ("FR_calf", ("side",)),
               ("RL_thigh", ("to",)), ("RL_calf", ("to",)), ("RR_thigh", ("to",)), ("RR_calf", ("to",))]


def test_env_refusal_and_audit_row_read_one_comparison_of_every_column(tmp_path, monkeypatch):
    """A joint table wrong in each column (to, flip, side), planted in a1-locomotion's spec: the
    comparison names exactly those rows and columns; the env refuses the spec with a `SpecError`
    of one line naming the file, the first rows and `symrl audit a1-locomotion --fix`; the rollout
    audit's spec_vs_kinematics row names the same rows; and the derived rows, written back into
    the text, restore the shipped table. No rollouts: the model and the derived table only."""
    from symrl.audit.rollout import fixed_toml, kinematics_changes, kinematics_check
    from symrl.envs.mirror import JointTableError, joint_table_disagreements
    from symrl.symmetry import SpecError, standalone_text

    good = load_spec("a1-locomotion", warn=False)
    text = standalone_text(good.path)  # the robot's joint rows written in, to plant errors in
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    planted = tasks / "a1-locomotion.toml"
    planted.write_text(fixed_toml(text, A1_PLANTED))
    monkeypatch.setenv("SYMRL_TASKS", str(tasks))
    spec = load_spec("a1-locomotion", warn=False)
    assert spec.path == str(planted)
    with pytest.raises(JointTableError) as e:
        make_env("a1-locomotion")
    assert isinstance(e.value, SpecError)
    model = e.value.model
    rows = joint_table_disagreements(spec, model)
    assert [(r.name, r.fields) for r in rows] == [(r.name, r.fields) for r in e.value.rows] == A1_DISAGREE
    assert str(rows[0]) == "FL_hip: spec flip=+1 side=R, kinematics flip=-1 side=L"
    assert str(rows[6]) == "RL_thigh: spec to=RR_calf, kinematics to=RR_thigh"
    msg = str(e.value)
    assert "\n" not in msg and msg == (
        f"{planted}: joints: 10 rows disagree with the model's kinematics ({rows[0]}; {rows[1]}; {rows[2]}; and 7 "
        f"more); `symrl audit a1-locomotion --fix` writes the derived table")
    row = kinematics_check(spec, model)
    assert not row.passed and row.residual == 10 and [w for w, _ in row.worst] == [str(r) for r in rows]
    fixed = tmp_path / "fixed.toml"
    fixed.write_text(fixed_toml(planted.read_text(), kinematics_changes(spec, rows)))
    assert load_spec(str(fixed), warn=False).joints == good.joints
    assert joint_table_disagreements(good, model) == [] and kinematics_check(good, model).passed


@pytest.mark.parametrize("task", ["humanoid-run", "quadruped-locomotion"])
def test_randomisation_is_mirror_symmetric(task):
    env = make_env(task, randomize=True)
    info = jax.jit(env.reset)(jax.random.PRNGKey(3)).info
    dr = jax.tree.map(np.asarray, info["dr"])
    t = env.mirror_tables
    np.testing.assert_array_equal(dr["mass"], dr["mass"][t.body_perm])
    np.testing.assert_array_equal(dr["damping"], dr["damping"][t.dof_perm])
    assert np.ptp(dr["mass"][1:]) > 0 and dr["friction"].shape == ()
    # the randomised model is built per env from these draws
    m = env._model(info)
    np.testing.assert_allclose(np.asarray(m.body_mass), env.mj_model.body_mass * dr["mass"], rtol=1e-6)


def test_env_state_round_trips_through_flax_serialization():
    """The trainer checkpoints envs mid-episode with flax.serialization (msgpack)."""
    from flax import serialization

    env = make_env("quadruped-locomotion")
    state = jax.device_get(jax.jit(env.reset)(jax.random.PRNGKey(0)))
    raw = serialization.msgpack_serialize(serialization.to_state_dict(state))
    back = serialization.from_state_dict(state, serialization.msgpack_restore(raw))
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(back), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


RENDER_FLOOR = """
import numpy as np
from symrl.envs import load
env = load("humanoid-run")
mj = env.mj_model
q = np.tile(mj.qpos0, (3, 1))
q[1, 0], q[2, 0] = 150.0, 104.0  # 50 m past the 100 m floor's edge; 4 m past it, between two floor steps
n = len(q)
frames = env.render_frames({"qpos": q, "mocap_pos": np.zeros((n, 0, 3)), "mocap_quat": np.zeros((n, 0, 4))},
                           width=64, height=48)
np.save(__import__("sys").argv[1], np.stack(frames))
"""


def test_the_rendered_floor_follows_a_runner_past_its_edge(tmp_path):
    """A runner 150 m down the track, in the tracking camera, sees the same floor as at the start: the
    floor moved by whole texture periods (15 steps of 10 m); 104 m, off the grid of steps, too."""
    import os
    import subprocess
    import sys

    out = tmp_path / "frames.npy"
    subprocess.run([sys.executable, "-c", RENDER_FLOOR, str(out)], check=True, env={**os.environ, "MUJOCO_GL": "egl"})
    frames = np.load(out)
    assert frames.shape == (3, 48, 64, 3)
    np.testing.assert_array_equal(frames[1], frames[0])
    lower = frames[:, 30:].astype(float).mean(axis=(1, 2, 3))  # below the horizon: floor, not sky
    assert abs(lower[2] - lower[0]) < 3.0, lower
