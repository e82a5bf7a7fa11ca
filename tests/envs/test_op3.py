"""ROBOTIS OP3 tasks (symrl/envs/op3/): values pinned against references computed here, by hand,
from Menagerie's op3.xml (read as XML text, not through the env) and the paper's printed tables.

tests/envs/test_mjx_envs.py runs its shared checks on both tasks (dims, mirror vs the spec's operator,
reward invariance, named terms, divergence, pruned contacts, joint table vs kinematics) with the
randomisation off. This file compiles ONE physics program (~1 min on 2 cores): op3-locomotion with
Table 5's randomisation on and pushes made frequent, T steps from reset mirroring the state at
every step and stepping (x, a) and (g·x, M_a a) together, run with zero and with random actions.
The other tests only build models or jit `reset` (no physics step).
"""

import functools
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mirror_rollout import mirror_pair_rollout
from symrl.symmetry import load_spec, mirror_obs, standalone_text, swap_onehot

ROOT = Path(__file__).resolve().parents[2]
T = 60
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
# hand-written from Table 14 (printed names) and op3.xml (Menagerie's names)
MENAGERIE = {"head_pan": "head_pan", "head_tilt": "head_tilt", "hip_yaw": "hip_yaw", "hip_roll": "hip_roll",
             "hip_pitch": "hip_pitch", "knee": "knee", "ankle_pitch": "ank_pitch", "ankle_roll": "ank_roll",
             "shoulder_pitch": "sho_pitch", "shoulder_roll": "sho_roll", "elbow": "el"}
PI = 3.141592  # op3.xml: <position ... ctrlrange="-3.141592 3.141592">


def _model_or_skip(task="locomotion"):
    from symrl.envs import op3

    try:
        return op3.make_model(task)
    except FileNotFoundError as e:
        pytest.skip(f"OP3 model not found: set MENAGERIE_ROOT to a MuJoCo Menagerie copy ({e})")


def _env(cls_name, **kw):
    from symrl.envs import op3

    _model_or_skip(getattr(op3, cls_name).task)
    return getattr(op3, cls_name)(**kw)


def _menagerie_joint(name: str) -> str:
    if name.startswith("head"):
        return name
    side, rest = name.split("_", 1)
    return f"{side[0]}_{MENAGERIE[rest]}"


@functools.lru_cache(maxsize=None)
def _op3_xml():
    import mujoco_menagerie

    _model_or_skip()
    return ET.parse(mujoco_menagerie.get("robotis_op3").xml("op3")).getroot()


def _hand_stance(spec):
    """The initial stance by hand: knees forward and feet flat, arms lowered; right = -left."""
    left = {"left_hip_pitch": -0.4, "left_knee": 0.8, "left_ankle_pitch": 0.4, "left_shoulder_roll": 1.2}
    return np.array([left.get(j.name, -left.get(j.name.replace("right", "left"), 0.0)) for j in spec.joints])


# --- the joint table -------------------------------------------------------------------------------

def test_printed_table14_is_the_kinematics_row_for_row():
    """The derived table differs from the printed Table 14 in exactly no row (the set of differing
    rows is empty); the runnable specs are the printed rows. By hand from op3.xml's axes: every
    right axis is S times its left partner's, so -S u_L = -u_R: F = -1 for each pair."""
    from symrl.envs.mirror import derive_actuator_table

    derived = derive_actuator_table(_model_or_skip())
    for task in ("op3-locomotion", "op3-pickup-box"):
        printed = load_spec(ROOT / "tasks" / "paper" / f"{task}.toml", warn=False)
        differ = {j.name for j in printed.joints
                  if (derived[j.name].partner, derived[j.name].flip, derived[j.name].side)
                  != (printed.joints[j.to].name, j.flip, j.side)}
        assert differ == set()
        runnable = load_spec(task, warn=False)
        assert [(j.name, j.flip, j.to, j.side) for j in runnable.joints] == [
            (j.name, j.flip, j.to, j.side) for j in printed.joints]
    axes = {j.get("name"): np.array(j.get("axis").split(), float) for j in _op3_xml().iter("joint") if j.get("name")}
    s = np.diag([1.0, -1.0, 1.0])
    for j in printed.joints:
        u, v = axes[_menagerie_joint(j.name)], axes[_menagerie_joint(printed.joints[j.to].name)]
        assert np.allclose(-s @ u, j.flip * v), j.name
    assert sum(j.flip == -1 for j in printed.joints) == 19  # all but head tilt


def test_each_runnable_slice_is_the_printed_block():
    """Five slices t0..t4 of every printed block, each with the print's kind, joint indexing and
    flips; q and qtilde_prev at the used 20 entries (the print's 18 is a known inconsistency)."""
    for task in ("op3-locomotion", "op3-pickup-box"):
        printed = load_spec(ROOT / "tasks" / "paper" / f"{task}.toml", warn=False)
        runnable = load_spec(task, warn=False)
        by_name = {b.name: b for b in runnable.obs}
        want = [f"{b.name}_t{k}" for kind in ("intrinsic", "extrinsic") for k in range(5)
                for b in printed.obs if b.kind == kind]
        assert [b.name for b in runnable.obs] == want
        for b in printed.obs:
            for k in range(5):
                r = by_name[f"{b.name}_t{k}"]
                assert (r.dim, r.kind, r.joints, r.flip) == (b.dim, b.kind, b.joints, b.flip)
                assert r.to == runnable.obs.index(r)
        assert {b.name: b.printed_dim for b in printed.obs if b.joints} == {"q": 18, "qtilde_prev": 18}
        assert runnable.obs_dim == 5 * printed.obs_dim - 4 * 2  # one one-hot, not five
        assert load_spec(task, warn=False).train["num_envs"] == 4096


def test_model_is_exactly_mirror_symmetric_and_keeps_menageries_masses():
    """Partner bodies mirror in mass, centre of mass and world inertia; the head tilt frame and the
    symmetrised inertials lie on the plane; the total mass is op3.xml's sum of <inertial> masses."""
    import mujoco

    from symrl.envs.mirror import derive_body_partners

    s = np.diag([1.0, -1.0, 1.0])
    total = sum(float(i.get("mass")) for i in _op3_xml().iter("inertial"))
    for task in ("locomotion", "pickup"):
        mj = _model_or_skip(task)
        d = mujoco.MjData(mj)
        mujoco.mj_forward(mj, d)
        perm = derive_body_partners(mj)
        def inertia(i):
            r = d.ximat[i].reshape(3, 3)
            return r @ np.diag(mj.body_inertia[i]) @ r.T

        for b in range(1, mj.nbody):
            c = perm[b]
            assert mj.body_mass[b] == mj.body_mass[c]
            np.testing.assert_allclose(s @ d.xipos[b], d.xipos[c], atol=1e-12)
            np.testing.assert_allclose(s @ inertia(b) @ s, inertia(c), atol=1e-12)
        robot = sum(mj.body_mass[b] for b in range(mj.nbody) if mj.body_rootid[b] == mj.body("body_link").id)
        assert robot == pytest.approx(total, abs=1e-9) and total == pytest.approx(3.14747)
        assert d.xpos[mj.body("head_tilt_link").id, 1] == 0.0
        assert mj.npair == (4 if task == "locomotion" else 4 + 2 + 1 + 2)


def test_a_spec_with_another_history_is_refused_naming_the_file(tmp_path):
    from symrl.envs import op3

    _model_or_skip()
    paragraphs = standalone_text("op3-locomotion").split("\n\n")  # the robot's rows written in
    text = "\n\n".join(c for c in paragraphs if not (c.startswith("[[obs]]") and re.search(r'_t4"', c)))
    text = re.sub(r"^total_obs = .*$", "", text, flags=re.M)
    path = tmp_path / "op3-four-slices.toml"
    path.write_text(text)

    class FourSlices(op3.Op3Locomotion):
        spec_path = str(path)

    with pytest.raises(ValueError, match=r"op3-four-slices\.toml: obs has 198 entries.*= 247"):
        FourSlices()


# --- control by hand -------------------------------------------------------------------------------

def test_unnorm_maps_onto_op3_xml_ctrlrange():
    env = _env("Op3Locomotion")
    lo, hi = (float(x) for x in _op3_xml().find("default/position").get("ctrlrange").split())
    assert (lo, hi) == (-PI, PI)
    a = jnp.array(np.linspace(-1.0, 1.0, 20), jnp.float32)
    np.testing.assert_allclose(np.asarray(env.unnorm(a)), lo + (np.asarray(a) + 1) / 2 * (hi - lo), atol=1e-6)
    np.testing.assert_allclose(np.asarray(env.unnorm(jnp.ones(20))), PI, rtol=1e-7)


@functools.lru_cache(maxsize=None)
def _dr_rollouts():
    """(env, zero-action rollout, random-action rollout) of op3-locomotion with randomisation on,
    pushes every 8-12 steps; random actions U[-0.3, 0.3]. One compiled program."""
    env = _env("Op3Locomotion", randomize=True, push_interval_min=8, push_interval_max=12)

    def record(x, gx, nxt, n0):
        return {"obs": x.obs, "mirror_obs": gx.obs, "reward": nxt.reward, "done": nxt.done,
                "qtilde": n0.info["qtilde"], "ctrl": n0.pipeline_state.ctrl,
                "push": x.info["push_left"] > 0, "xfrc": n0.pipeline_state.xfrc_applied[env._torso],
                "z": n0.pipeline_state.qpos[2], "up": n0.pipeline_state.xmat[env._torso, 2, 2]}

    def run(key, actions):
        return mirror_pair_rollout(env, key, actions, record)

    prog = jax.jit(run, compiler_options=FAST_COMPILE)
    zero = prog(jax.random.PRNGKey(4), jnp.zeros((T, 20)))
    rand = prog(jax.random.PRNGKey(5), jax.random.uniform(jax.random.PRNGKey(6), (T, 20), minval=-0.3, maxval=0.3))
    return env, *(jax.tree.map(np.asarray, r) for r in (zero, rand))


def _hand_filter(stance, actions):
    """Eq. (11) by hand: q~_t = 0.8 q~_(t-1) + 0.2 * 3.141592 a_t, q~_0 = the stance."""
    out, q = [], stance.copy()
    for a in actions:
        q = 0.8 * q + 0.2 * PI * a
        out.append(q)
    return np.array(out)


def test_eq11_filter_delay_and_offset_by_hand():
    """info["qtilde"] follows eq. (11) from the stance; the servos get the target of `delay` steps
    ago minus the encoder offset (clipped to ±3.141592), in actuator order."""
    env, zero, rand = _dr_rollouts()
    actions = np.asarray(jax.random.uniform(jax.random.PRNGKey(6), (T, 20), minval=-0.3, maxval=0.3))
    stance = _hand_stance(env.spec)
    for (state, out), acts in ((zero, np.zeros((T, 20))), (rand, actions)):
        want = _hand_filter(stance, acts)
        np.testing.assert_allclose(out["qtilde"], want, atol=2e-5)
        np.testing.assert_allclose(state.info["qtilde"], stance, atol=1e-7)
        dr = state.info["dr"]
        delay = int(dr["delay"])
        assert 1 <= delay <= 4
        past = np.concatenate([np.tile(stance, (delay, 1)), want])[:T]  # the target `delay` steps before
        np.testing.assert_allclose(out["ctrl"][:, env._aid], np.clip(past - dr["offset"], -PI, PI), atol=2e-5)


def test_history_holds_the_previous_slices():
    """Slice k of the observation at step t is slice 0 at step t - k; at reset all five are equal."""
    env, (_, zero), (_, rand) = _dr_rollouts()
    for out in (zero, rand):
        obs = out["obs"]
        intr = obs[:, :5 * 46].reshape(T, 5, 46)
        extr = obs[:, 5 * 46:5 * 49].reshape(T, 5, 3)
        for k in range(1, 5):
            np.testing.assert_array_equal(intr[k:, k], intr[:-k, 0])
            np.testing.assert_array_equal(extr[k:, k], extr[:-k, 0])
            np.testing.assert_array_equal(intr[0, k], intr[0, 0])
        assert np.abs(intr[-1, 4] - intr[-1, 0]).max() > 1e-3  # the slices do differ later on


def test_randomised_dynamics_mirror_with_pushes_on():
    """Under randomisation (mirrored IMU, payload and push draws), obs(g·x) = M_s obs(x) and the
    reward is invariant, over steps with pushes acting on the torso."""
    env, (_, zero), (_, rand) = _dr_rollouts()
    for out in (zero, rand):
        want = np.asarray(swap_onehot(jnp.asarray(mirror_obs(out["obs"], env.ops)), env.ops))
        np.testing.assert_allclose(out["mirror_obs"], want, atol=1e-4, rtol=1e-5)
        np.testing.assert_allclose(out["reward"][:, 1], out["reward"][:, 0], atol=1e-3, rtol=1e-4)
        np.testing.assert_array_equal(out["done"][:, 1], out["done"][:, 0])
        assert out["push"].sum() >= 8  # pushes ran (push_duration 0.1 s = 4 steps each)
        mag = np.linalg.norm(out["xfrc"][:, :3], axis=1)
        assert ((mag == 0) | ((mag >= 2.0 - 1e-5) & (mag <= 5.0 + 1e-5))).all() and mag.max() > 0
        np.testing.assert_array_equal(out["xfrc"][:, 2:], 0.0)


def test_stands_with_zero_action_under_randomisation():
    """a = 0 relaxes every target toward the T pose; with randomised gains, delay, weight and pushes
    the robot stays up for all T steps (1.5 s)."""
    _, (_, zero), _ = _dr_rollouts()
    assert not (zero["done"][:, 0] > 0).any()
    assert zero["z"].min() > 0.24 and zero["up"].min() > 0.98


# --- randomisation draws ---------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _dr_resets(n=256):
    env = _env("Op3Locomotion", randomize=True)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(7), n))
    mirrored = jax.jit(jax.vmap(env.mirror_state))(states)
    return env, jax.tree.map(np.asarray, states.info), jax.tree.map(np.asarray, mirrored.info)


def test_randomisation_draws_are_mirror_symmetric_and_in_table5_ranges():
    env, info, minfo = _dr_resets()
    dr = info["dr"]
    perm, sign = np.asarray(env.ops.act_perm), np.asarray(env.ops.act_sign)
    ctrl_perm = env.mirror_tables.ctrl_perm
    # symmetric draws: a servo's gains are its partner's; a joint's offset is F times its partner's
    np.testing.assert_array_equal(dr["kp"], dr["kp"][:, ctrl_perm])
    np.testing.assert_array_equal(dr["kd"], dr["kd"][:, ctrl_perm])
    np.testing.assert_array_equal(dr["offset"], dr["offset"][:, perm] * sign)
    head_pan = env.spec.joint_index("head_pan")
    assert (dr["offset"][:, head_pan] == 0).all() and np.ptp(dr["offset"][:, env.spec.joint_index("head_tilt")]) > 0
    for key, lo, hi in (("kp", 11.0, 21.5), ("kd", 0.2, 0.5), ("friction", 0.5, 1.0), ("payload_mass", 0.0, 0.5)):
        assert dr[key].min() >= lo and dr[key].max() <= hi and np.ptp(dr[key]) > 0.5 * (hi - lo), key
    assert np.abs(dr["offset"]).max() <= math.radians(2.9) + 1e-7
    assert set(dr["delay"].tolist()) == {1, 2, 3, 4}  # 25-100 ms in 25 ms control steps
    angle = np.degrees(np.arccos(np.clip((np.trace(dr["imu"], axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert angle.max() <= 2.0 + 1e-3 and angle.max() > 1.5
    np.testing.assert_allclose(dr["imu"] @ dr["imu"].transpose(0, 2, 1), np.broadcast_to(np.eye(3), (256, 3, 3)),
                               atol=1e-6)
    com = env.mj_model.body_ipos[env.mj_model.body("body_link").id]
    assert com[1] == 0.0
    np.testing.assert_array_less(np.abs(dr["payload_pos"] - com), 0.075 + 1e-6)
    # the draws of symmetric laws that are not symmetric themselves mirror with the state
    s = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(minfo["dr"]["imu"], s @ dr["imu"] @ s, atol=1e-7)
    np.testing.assert_allclose(minfo["dr"]["payload_pos"], dr["payload_pos"] * [1, -1, 1], atol=1e-7)
    for key in ("kp", "kd", "friction", "delay", "offset", "payload_mass"):
        np.testing.assert_array_equal(minfo["dr"][key], dr[key])
    assert 120 <= info["push_countdown"].min() and info["push_countdown"].max() <= 200  # 3-5 s


def test_randomised_model_carries_the_draws():
    env, info, _ = _dr_resets()
    one = jax.tree.map(lambda x: jnp.asarray(x[0]), info)
    m, mj = env._model(one), env.mj_model
    aid = mj.actuator("left_knee").id
    assert float(m.actuator_gainprm[aid, 0]) == pytest.approx(float(one["dr"]["kp"][aid]))
    assert float(m.actuator_biasprm[aid, 1]) == pytest.approx(-float(one["dr"]["kp"][aid]))
    assert float(m.actuator_biasprm[aid, 2]) == pytest.approx(-float(one["dr"]["kd"][aid]))
    np.testing.assert_allclose(np.asarray(m.pair_friction[:, 0:2]), float(one["dr"]["friction"]), rtol=1e-6)
    pay = mj.body("payload").id
    assert float(m.body_mass[pay]) == pytest.approx(float(one["dr"]["payload_mass"]))
    assert mj.body_mass[pay] == 0.0  # massless unless randomised


# --- the pickup box --------------------------------------------------------------------------------

def test_box_is_placed_ahead_by_a_symmetric_law_and_mirrors():
    env = _env("Op3PickupBox")
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(8), 256))
    mirrored = jax.jit(jax.vmap(env.mirror_state))(states)
    q, mq = np.asarray(states.pipeline_state.qpos), np.asarray(mirrored.pipeline_state.qpos)
    a = env.mj_model.joint("box").qposadr[0]
    box = q[:, a:a + 7]
    assert (box[:, 0] >= 0.5).all() and (box[:, 0] <= 1.0).all() and np.ptp(box[:, 0]) > 0.4
    assert np.abs(box[:, 1]).max() <= 0.2 and box[:, 1].min() < -0.15 < 0.15 < box[:, 1].max()
    np.testing.assert_allclose(box[:, 2], 0.075)
    yaw = 2 * np.arctan2(box[:, 6], box[:, 3])
    assert np.abs(yaw).max() <= 0.5236 + 1e-6 and np.abs(box[:, 4:6]).max() == 0.0
    np.testing.assert_allclose(mq[:, a:a + 7], box * [1, -1, 1, 1, -1, 1, -1], atol=1e-7)
    # the extrinsic slice of the mirrored state: box position and axes with y flipped
    ext = np.asarray(states.obs)[:, 230:275].reshape(256, 5, 9)
    mext = np.asarray(mirrored.obs)[:, 230:275].reshape(256, 5, 9)
    np.testing.assert_allclose(mext, ext * np.tile([1, -1, 1], 3), atol=1e-6)


def test_hand_gaps_by_hand_and_under_the_mirror():
    """The hand-to-box distances: tip = elbow origin + R (-0.019, +-0.13, 0), distance to the box as
    the norm of the box-frame coordinates' excess over the half edge 0.075; the mirror swaps them."""
    import mujoco

    env = _env("Op3PickupBox")
    mj = env.mj_model
    state = jax.jit(env.reset)(jax.random.PRNGKey(9))
    d = mujoco.MjData(mj)
    d.qpos[:] = np.asarray(state.pipeline_state.qpos)
    d.qpos[mj.joint("box").qposadr[0]:][:3] = [0.3, 0.05, 0.2]  # near the hands, off the plane
    mujoco.mj_kinematics(mj, d)
    data = state.pipeline_state.replace(qpos=jnp.asarray(d.qpos, jnp.float32), xpos=jnp.asarray(d.xpos, jnp.float32),
                                        xmat=jnp.asarray(d.xmat.reshape(-1, 3, 3), jnp.float32))
    a = mj.joint("box").qposadr[0]
    rb = np.zeros(9)
    mujoco.mju_quat2Mat(rb, d.qpos[a + 3:a + 7])
    want = []
    for side, y in (("l", 0.13), ("r", -0.13)):
        b = mj.body(f"{side}_el_link").id
        tip = d.xpos[b] + d.xmat[b].reshape(3, 3) @ [-0.019, y, 0.0]
        local = rb.reshape(3, 3).T @ (tip - d.qpos[a:a + 3])
        want.append(np.linalg.norm(np.maximum(np.abs(local) - 0.075, 0.0)))
    got = np.asarray(env.hand_gaps(data))
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert abs(want[0] - want[1]) > 1e-3
    np.testing.assert_allclose(np.asarray(env.hand_gaps(env.mirror_tables(data))), got[::-1], atol=1e-5)
