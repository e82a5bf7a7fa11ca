"""The Unitree A1 tasks (symrl/envs/a1/): values pinned against independent references.

tests/envs/test_mjx_envs.py runs its generic checks on both tasks (its ``TASKS``: dims, mirror obs vs
the spec's operator, reward invariance, named terms, divergence, pruned contacts, joint table vs
kinematics); this file reuses its cached rollouts and adds what is A1-specific. The references
are Menagerie's a1.xml, read here with ``xml.etree`` (not through MuJoCo), hand-worked geometry,
and the paper's tables. One extra compiled program: a randomised, mirrored rollout (pushes,
system delay), about 20 s on 2 cores.
"""

import functools
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mirror_rollout import mirror_pair_rollout
from symrl.symmetry import load_spec, mirror_obs, swap_onehot

ROOT = Path(__file__).resolve().parents[2]
ACTUATORS = [f"{leg}_{link}" for leg in ("FL", "FR", "RL", "RR") for link in ("hip", "thigh", "calf")]
PARTNER_LEG = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


@functools.lru_cache(maxsize=None)
def _a1():
    """The a1 module and a1.xml's text, or a skip naming MENAGERIE_ROOT."""
    from symrl.envs import a1

    try:
        a1.make_model()
    except FileNotFoundError as e:
        pytest.skip(f"Menagerie's unitree_a1 not found: set MENAGERIE_ROOT ({e})")
    root = os.environ.get("MENAGERIE_ROOT")
    xml = Path(root) / "unitree_a1" / "a1.xml" if root else None
    return a1, (xml.read_text() if xml and xml.is_file() else None)


def _xml():
    a1, text = _a1()
    if text is None:
        pytest.skip("a1.xml not readable under MENAGERIE_ROOT (the model came from the package's cache)")
    return ET.fromstring(text)


def _class(root, name):
    return next(d for d in root.iter("default") if d.get("class") == name)


def _env(task="a1-locomotion", **kw):
    a1, _ = _a1()
    return {"a1-locomotion": a1.A1Locomotion, "a1-handstand": a1.A1Handstand}[task](**kw)


# --- the PD targets and the gains -------------------------------------------------------------------

def test_pd_target_is_q_def_plus_scale_times_action_from_a1_xml():
    """ctrl = clip(q_def + α·a, ctrlrange), q_def a1.xml's ``home`` keyframe, in actuator order."""
    root = _xml()
    key = next(k for k in root.iter("key") if k.get("name") == "home")
    acts = root.find("actuator").findall("position")
    home = dict(zip([a.get("name") for a in acts], map(float, key.get("ctrl").split())))
    rng = {a.get("name"): [float(x) for x in _class(root, a.get("class")).find("position").get("ctrlrange").split()]
           for a in acts}
    assert [home[n] for n in ACTUATORS] == [0.0, 0.9, -1.8] * 4
    a = np.linspace(-1.0, 1.0, 12).astype(np.float32)
    for scale in (0.25, 1.0):  # 1.0 drives the calves past their ctrlrange [-2.69653, -0.916298]: clipped
        env = _env(action_scale=scale)
        ctrl = np.asarray(env._ctrl(jnp.asarray(a)))
        names = [env.mj_model.actuator(i).name for i in range(env.mj_model.nu)]
        want = {n: min(max(home[n] + scale * a[ACTUATORS.index(n)], rng[n][0]), rng[n][1]) for n in ACTUATORS}
        np.testing.assert_allclose(ctrl, [want[n] for n in names], atol=1e-6)
    assert want["RR_calf"] == pytest.approx(-0.916298)  # the clipped case happened
    np.testing.assert_allclose(_env().q_def, [0.0, 0.9, -1.8] * 4)


def test_pd_torque_is_kp_error_minus_kd_rate():
    """Actuator force = kp (q~ - q) - kd q̇ with the paper's gains (kp 30, kd 0.75: Table 7's
    range centres), clipped to a1.xml's forcerange ±33.5 N·m."""
    import mujoco

    env = _env()
    mj = env.mj_model
    d = mujoco.MjData(mj)
    d.qpos[:] = env._init_qpos(mj)
    hinge = mj.jnt_qposadr[mj.actuator_trnid[:, 0]]
    d.qpos[hinge] += np.linspace(-0.2, 0.2, mj.nu)
    d.qvel[mj.jnt_dofadr[mj.actuator_trnid[:, 0]]] = np.linspace(3.0, -3.0, mj.nu)
    d.ctrl[:] = np.asarray(env._ctrl(jnp.zeros(12)))
    mujoco.mj_forward(mj, d)
    q, qd = d.qpos[hinge], d.qvel[mj.jnt_dofadr[mj.actuator_trnid[:, 0]]]
    want = np.clip(30.0 * (d.ctrl - q) - 0.75 * qd, -33.5, 33.5)
    np.testing.assert_allclose(d.actuator_force, want, rtol=1e-9, atol=1e-9)


def test_initial_pose_is_home_lowered_onto_the_feet():
    """Home keyframe joints; trunk height 0.4 cos(0.9) + 0.02 (two 0.2 m links at thigh 0.9 and
    calf -1.8 rad, plus the foot radius): the feet just touch the floor."""
    env = _env()
    q0 = np.asarray(env._qpos0)
    np.testing.assert_allclose(q0[7:], [0.0, 0.9, -1.8] * 4, atol=1e-7)
    assert q0[2] == pytest.approx(0.4 * math.cos(0.9) + 0.02, abs=1e-6)
    np.testing.assert_allclose(q0[3:7], [1.0, 0.0, 0.0, 0.0])


# --- the model edits --------------------------------------------------------------------------------

def test_floor_pairs_take_the_foot_contact_parameters():
    """Four foot pairs with a1.xml's foot class (priority 1: MuJoCo uses its parameters), condim 3;
    ``contacts = "body"``: every collision geom once (36: 8 trunk + 4 x 7 leg geoms)."""
    foot = _class(_xml(), "foot").find("geom")
    mu = [float(x) for x in foot.get("friction").split()]
    imp = [float(x) for x in foot.get("solimp").split()]
    a1, _ = _a1()
    m = a1.make_model()
    assert m.npair == 4 and sorted(m.geom(g).name for g in m.pair_geom2) == sorted(a1.FEET)
    np.testing.assert_allclose(m.pair_friction, [[mu[0], mu[0], mu[1], mu[2], mu[2]]] * 4)
    np.testing.assert_allclose(m.pair_solimp[:, :3], [imp] * 4)
    assert (m.pair_dim == 3).all() and (m.geom_contype == 0).all() and (m.geom_conaffinity == 0).all()
    assert a1.make_model(contacts="body").npair == 36


def test_symmetric_trunk_drops_the_asymmetric_part_of_menageries_trunk():
    """a1.xml's trunk COM is at y = 0.0041 m with products of inertia; symmetric_trunk zeroes those."""
    import mujoco

    root = _xml()
    trunk = next(b for b in root.iter("body") if b.get("name") == "trunk").find("inertial")
    ipos = [float(x) for x in trunk.get("pos").split()]
    a1, _ = _a1()
    raw, sym = a1.make_model(symmetric_trunk=False), a1.make_model()

    def world_inertia(m):
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, m.body_iquat[1])
        r = r.reshape(3, 3)
        return r @ np.diag(m.body_inertia[1]) @ r.T

    np.testing.assert_allclose(raw.body_ipos[1], ipos)
    np.testing.assert_allclose(sym.body_ipos[1], [ipos[0], 0.0, ipos[2]])
    full = [float(x) for x in trunk.get("fullinertia").split()]  # Ixx Iyy Izz Ixy Ixz Iyz
    np.testing.assert_allclose(world_inertia(raw)[[0, 0, 1], [1, 2, 2]], [full[3], full[4], full[5]], atol=1e-9)
    np.testing.assert_allclose(world_inertia(sym)[[0, 1], [1, 2]], 0.0, atol=1e-9)
    np.testing.assert_allclose(world_inertia(sym)[0, 2], full[4], atol=1e-9)


# --- the joint table ---------------------------------------------------------------------------------

@pytest.mark.parametrize("task", ["a1-locomotion", "a1-handstand"])
def test_printed_table29_agrees_with_the_kinematics_but_for_the_names(task):
    """The print's rows (fl_hip_joint, ...) name no actuator of the model: every row disagrees
    by name (the audit's spec_vs_kinematics). Mapped onto the actuators (fl_hip_joint -> FL_hip),
    every side, flip and partner equals the derived table, and so does the runnable spec."""
    from symrl.audit.rollout import kinematics_check
    from symrl.envs.mirror import derive_actuator_table, joint_table_disagreements

    a1, _ = _a1()
    model = a1.make_model()
    derived = derive_actuator_table(model)
    printed = load_spec(ROOT / "tasks" / "paper" / f"{task}.toml", warn=False)
    row = kinematics_check(printed, model)
    assert not row.passed and {w for w, _ in row.worst} == {
        f"{j.name}: not an actuator of the model" for j in printed.joints} | {
        "actuators of the model that no joint row names: " + ", ".join(model.actuator(a).name for a in range(model.nu))}
    rows = joint_table_disagreements(printed, model)  # rows and actuators unpaired by name, no row that differs
    assert rows and not any(r.fields for r in rows) and all(r.spec is None or r.model is None for r in rows)

    def actuator(name):  # fl_hip_joint -> FL_hip
        leg, link, _ = name.split("_")
        return f"{leg.upper()}_{link}"

    mapped = [(actuator(j.name), j.side, j.flip, actuator(printed.joints[j.to].name)) for j in printed.joints]
    assert [m[0] for m in mapped] == ACTUATORS
    assert {m[0] for m in mapped if m[1:] != (derived[m[0]].side, derived[m[0]].flip, derived[m[0]].partner)} == set()
    runnable = load_spec(task, warn=False)
    assert [(j.name, j.side, j.flip, runnable.joints[j.to].name) for j in runnable.joints] == mapped
    for name, r in derived.items():  # Table 29's pattern, from the axes: abduction x -> F = -1
        leg, link = name.split("_")
        assert (r.partner, r.flip, r.side) == (f"{PARTNER_LEG[leg]}_{link}", -1 if link == "hip" else 1, leg[1])


# --- rollouts ----------------------------------------------------------------------------------------

def _rollouts(task):
    from test_mjx_envs import rollouts  # the generic checks' cached rollouts: no second compile

    _a1()
    return rollouts(task)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["a1-locomotion", "a1-handstand"])
def test_zero_action_stands_for_the_whole_rollout(task):
    """With a = 0 (PD targets at q_def) the A1 stands on its feet for all 100 steps (kp 30 lets the
    trunk sag from 0.269 m to about 0.22 m; nothing but the feet comes near the floor)."""
    _, zero, _, _ = _rollouts(task)
    assert not (zero["done"][:, 0] > 0.5).any()
    assert zero["next_min_body_z"].min() > 0.05  # the knees stay above the floor


@pytest.mark.slow
def test_handstand_reward_at_rest_is_level_pitch_plus_alive():
    """Standing level: pitch term (1 - x_b,z) / 2 = 0.5, hind feet on the floor (feet term 0),
    alive 0.2, costs small: the reward is 0.7 within 0.01 over the first 10 steps (later the
    sagging trunk tilts nose-up by ~2 degrees, and the pitch term drops to ~0.48)."""
    _, zero, _, _ = _rollouts("a1-handstand")
    np.testing.assert_allclose(zero["reward"][:10, 0], 0.7, atol=0.01)


@functools.lru_cache(maxsize=None)
def _randomised():
    """A randomised locomotion rollout of T = 40 steps with a fixed 40 ms delay and pushes every
    5-10 steps: at each step the state x and its mirror g·x are stepped with (a, M_a a)."""
    env = _env(randomize=True, delay_min=0.04, delay_max=0.04, push_interval_min=5, push_interval_max=10)

    def record(x, gx, nxt, _):
        return {"obs": x.obs, "mirror_obs": gx.obs, "reward": nxt.reward, "done": nxt.done,
                "ctrl": nxt.pipeline_state.ctrl[0], "push": nxt.pipeline_state.xfrc_applied[0, env._trunk, :3]}

    def run(key, actions):
        state, out = mirror_pair_rollout(env, key, actions, record)
        return state.info, out

    actions = jax.random.uniform(jax.random.PRNGKey(5), (40, env.action_size), minval=-1.0, maxval=1.0)
    info, out = jax.jit(run, compiler_options=FAST_COMPILE)(jax.random.PRNGKey(4), actions)
    return env, jax.tree.map(np.asarray, info), jax.tree.map(np.asarray, out), np.asarray(actions)


@pytest.mark.slow
def test_randomisation_draws_are_mirror_symmetric_and_in_table7_ranges():
    env, info, _, _ = _randomised()
    mj, dr = env.mj_model, info["dr"]
    body = {mj.body(i).name: i for i in range(mj.nbody)}
    act = {mj.actuator(i).name: i for i in range(mj.nu)}
    for leg in ("FL", "RL"):
        other = PARTNER_LEG[leg]
        for link in ("hip", "thigh", "calf"):
            a, b = body[f"{leg}_{link}"], body[f"{other}_{link}"]
            assert dr["mass"][a] == dr["mass"][b]
            np.testing.assert_allclose(dr["com"][b], dr["com"][a] * [1.0, -1.0, 1.0], atol=1e-7)
            assert dr["kp"][act[f"{leg}_{link}"]] == dr["kp"][act[f"{other}_{link}"]]
            assert dr["kd"][act[f"{leg}_{link}"]] == dr["kd"][act[f"{other}_{link}"]]
    assert dr["com"][body["trunk"], 1] == 0.0 and (np.abs(dr["com"]) <= 0.02).all()
    assert (24 <= dr["kp"]).all() and (dr["kp"] <= 36).all() and (0.6 <= dr["kd"]).all() and (dr["kd"] <= 0.9).all()
    assert 0.4 <= dr["friction"] <= 2.0 and -1 <= dr["mass"][body["trunk"]] <= 1
    for leg in ("FL", "FR", "RL", "RR"):
        assert 0 <= dr["mass"][body[f"{leg}_hip"]] <= 0.2 and abs(dr["mass"][body[f"{leg}_thigh"]]) <= 0.1
        assert abs(dr["mass"][body[f"{leg}_calf"]]) <= 0.04  # calf ±0.03 plus foot ±0.01
    # the env's model is built from these draws
    m = env._model(jax.tree.map(jnp.asarray, info))
    np.testing.assert_allclose(np.asarray(m.body_mass), mj.body_mass + dr["mass"], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(m.body_ipos), mj.body_ipos + dr["com"], atol=1e-7)
    np.testing.assert_allclose(np.asarray(m.actuator_gainprm)[:, 0], dr["kp"], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(m.actuator_biasprm)[:, 1:3], -np.stack([dr["kp"], dr["kd"]], 1), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(m.pair_friction)[:, :2], dr["friction"], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(m.body_subtreemass)[0], (mj.body_mass + dr["mass"]).sum(), rtol=1e-5)


@pytest.mark.slow
def test_system_delay_of_two_control_steps_applies_the_action_two_steps_old():
    """With a 40 ms delay at 50 Hz the PD target in effect after step t is q_def + α·a_{t-2}
    (q_def for t < 2); the physics step index rule, by hand: 10 ms -> [1, 1, 0, 0], 20 ms ->
    [1, 1, 1, 1], 25 ms -> [2, 1, 1, 1], 40 ms -> [2, 2, 2, 2]."""
    env, _, out, actions = _randomised()
    for delay, want in ((0.010, [1, 1, 0, 0]), (0.020, [1, 1, 1, 1]), (0.025, [2, 1, 1, 1]), (0.040, [2, 2, 2, 2])):
        assert np.asarray(env._delay_index(jnp.float32(delay))).tolist() == want
    mj = env.mj_model
    names = [mj.actuator(i).name for i in range(mj.nu)]
    order = [ACTUATORS.index(n) for n in names]
    lo, hi = mj.actuator_ctrlrange.T
    q_def = np.array([0.0, 0.9, -1.8] * 4)[order]
    for t in range(len(actions)):
        old = actions[t - 2][order] if t >= 2 else np.zeros(12)
        np.testing.assert_allclose(out["ctrl"][t], np.clip(q_def + 0.25 * old, lo, hi), atol=1e-6)


@pytest.mark.slow
def test_pushes_fire_within_table7_force_and_mirror_with_the_state():
    env, _, out, _ = _randomised()
    force = np.linalg.norm(out["push"], axis=-1)
    assert (force > 0).sum() >= 5 and force.max() <= 30.0 and (out["push"][:, 2] == 0).all()
    # obs(g·x) = M_s obs(x) and reward invariance through pushes, delays and randomised physics
    want = np.asarray(swap_onehot(jnp.asarray(mirror_obs(out["obs"], env.ops)), env.ops))
    np.testing.assert_allclose(out["mirror_obs"], want, atol=1e-4, rtol=1e-5)
    np.testing.assert_allclose(out["reward"][:, 1], out["reward"][:, 0], atol=1e-3, rtol=1e-4)
    np.testing.assert_array_equal(out["done"][:, 1], out["done"][:, 0])
