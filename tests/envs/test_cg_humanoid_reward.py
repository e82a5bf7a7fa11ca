"""cg-humanoid-run's reward is IsaacGymEnvs' Humanoid task's (isaacgymenvs/tasks/humanoid.py
``compute_humanoid_reward``, cfg/task/Humanoid.yaml): every named term against a plain numpy
reference written from those formulas and constants, on hand-made states that switch each branch
(upright or tilted, heading above and below 0.8, joints inside and past 98% of their range, fallen
by torso height and by a low body), and the same terms on the mirrored transitions.

Cheap on CPU: no physics step is compiled. The states come from MuJoCo's C ``mj_forward``; only
the env's reward and its `DataMirror` are jitted, vmapped over the states (a few seconds).
"""

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import symrl.envs as envs
from symrl.symmetry import mirror_act

# IsaacGymEnvs' Humanoid: Humanoid.yaml's env keys and the constants its reward code writes.
TARGET = np.array([1000.0, 0.0])  # targets (1000, 0, 0), torso starting at the env origin
ALIVE, UP_WEIGHT, UP_MIN = 2.0, 0.1, 0.93
HEADING_WEIGHT, HEADING_MIN = 0.5, 0.8
ACTIONS_COST, ENERGY_COST, DOF_VEL_SCALE = 0.01, 0.05, 0.1
LIMIT_COST, LIMIT_AT = 0.25, 0.98
DEATH_COST, TERMINATION_HEIGHT = -1.0, 0.8
MAX_EFFORT = 135.0  # the largest motor gear of nv_humanoid.xml (hip_y)
LOW_BODY = 0.15  # ours, not IsaacGym's: a body but the feet this close to the floor ends the episode
TERMS = ("progress", "alive", "up", "heading", "actions", "energy", "joints_at_limit", "death")


@functools.lru_cache(maxsize=None)
def _env():
    try:
        return envs.load("cg-humanoid-run")
    except envs.registry.ModelFilesError as e:
        pytest.skip(f"cg-humanoid-run: model files not found ({e})")


def _quat(yaw_deg, pitch_deg):
    """World orientation: yaw about z after pitch about the torso's y axis, (w, x, y, z)."""
    qz, qy, out = np.zeros(4), np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(qz, np.array([0.0, 0.0, 1.0]), np.deg2rad(yaw_deg))
    mujoco.mju_axisAngle2Quat(qy, np.array([0.0, 1.0, 0.0]), np.deg2rad(pitch_deg))
    mujoco.mju_mulQuat(out, qz, qy)
    return out


def _data(mj, xy, z, yaw=0.0, pitch=0.0, joints=None, seed=0):
    """MjData after mj_forward: the torso at (xy, z) with the given yaw / pitch [deg], the named
    hinges at the given angles [rad] (the others at 0), random joint speeds."""
    d = mujoco.MjData(mj)
    d.qpos[0:2], d.qpos[2], d.qpos[3:7] = xy, z, _quat(yaw, pitch)
    for name, q in (joints or {}).items():
        d.qpos[mj.joint(name).qposadr[0]] = q
    d.qvel[:] = np.random.default_rng(seed).uniform(-4.0, 4.0, mj.nv)
    mujoco.mj_forward(mj, d)
    return d


def _transitions(mj):
    """(name, data before, data after, action [21]) of each case."""
    rng = np.random.default_rng(7)
    act = lambda: rng.uniform(-1.0, 1.0, 21)  # noqa: E731
    past_limits = {"right_knee": 0.08, "left_hip_y": -2.2, "abdomen_z": 0.80, "left_ankle_x": -0.88}
    sitting = {"right_hip_y": -1.57, "left_hip_y": -1.57, "right_knee": -1.57, "left_knee": -1.57}
    return [
        # upright, facing 20 deg off +x (heading proj 0.94 > 0.8), every joint inside 98% of its range
        ("run", _data(mj, (0.30, 0.10), 1.28, seed=1), _data(mj, (0.36, 0.13), 1.27, yaw=20.0, seed=2), act()),
        # yawed 60 deg and pitched 25 deg: heading proj 0.45 (scaled), up proj 0.91 (< 0.93: no up
        # reward); four joints past their limits
        ("tilted", _data(mj, (2.0, -0.5), 1.25, seed=3),
         _data(mj, (2.03, -0.46), 1.24, yaw=60.0, pitch=25.0, joints=past_limits, seed=4), act()),
        # facing -x (heading proj -1: heading -0.625), moving away from the target
        ("backwards", _data(mj, (1.0, -0.4), 1.28, yaw=180.0, seed=5),
         _data(mj, (0.97, -0.41), 1.28, yaw=180.0, seed=6), act()),
        # the torso below terminationHeight (0.75 m, sitting: every body but the feet 0.27 m up or
        # more): death cost
        ("fallen", _data(mj, (0.5, 0.2), 0.85, seed=8), _data(mj, (0.52, 0.2), 0.75, joints=sitting, seed=9), act()),
        # the torso at 0.95 m, legs straight: the knees 0.08 m above the floor (their contacts are
        # pruned): death cost
        ("low body", _data(mj, (0.5, 0.2), 1.0, seed=10), _data(mj, (0.52, 0.21), 0.95, seed=11), act()),
    ]


def _reference(mj, names, d0, d1, a):
    """IsaacGym's terms (numpy, float64) of the step d0 -> d1 under action a (spec joint order)."""
    dt = mj.opt.timestep * 3  # our control step: 3 physics steps (IsaacGym divides by its own dt)
    potential = lambda d: -np.linalg.norm(TARGET - d.qpos[0:2]) / dt  # noqa: E731
    rot = d1.xmat[mj.body("torso").id].reshape(3, 3)  # columns: torso axes in the world
    to_target = np.r_[TARGET - d1.qpos[0:2], 0.0]
    up_proj = rot[2, 2]
    heading_proj = rot[:, 0] @ (to_target / np.linalg.norm(to_target))
    joint = [mj.actuator(n).trnid[0] for n in names]
    ratio = np.array([mj.actuator(n).gear[0] for n in names]) / MAX_EFFORT
    lo, hi = mj.jnt_range[joint].T
    scaled = (2.0 * d1.qpos[mj.jnt_qposadr[joint]] - hi - lo) / (hi - lo)
    dof_vel = d1.qvel[mj.jnt_dofadr[joint]] * DOF_VEL_SCALE
    at_limit = np.abs(scaled) > LIMIT_AT
    terms = {
        "progress": potential(d1) - potential(d0),
        "alive": ALIVE,
        "up": UP_WEIGHT if up_proj > UP_MIN else 0.0,
        "heading": HEADING_WEIGHT if heading_proj > HEADING_MIN else HEADING_WEIGHT * heading_proj / HEADING_MIN,
        "actions": -ACTIONS_COST * np.sum(a ** 2),
        "energy": -ENERGY_COST * np.sum(np.abs(a * dof_vel) * ratio),
        "joints_at_limit": -np.sum(at_limit * LIMIT_COST * (np.abs(scaled) - LIMIT_AT) / 0.02 * ratio),
        "death": 0.0,
    }
    bodies = [b for b in range(1, mj.nbody) if mj.body(b).name not in ("left_foot", "right_foot")]
    fallen = d1.qpos[2] < TERMINATION_HEIGHT or d1.xpos[bodies, 2].min() <= LOW_BODY
    if fallen:
        terms = {k: 0.0 for k in terms} | {"death": DEATH_COST}
    return terms, fallen, {"heading_proj": heading_proj, "up_proj": up_proj, "scaled": scaled}


@functools.lru_cache(maxsize=None)
def _results():
    """(cases, numpy references, env terms, env done, mirrored env terms, mirrored done)."""
    env = _env()
    mj = env.mj_model
    names = [j.name for j in env.spec.joints]
    cases = _transitions(mj)
    refs = [_reference(mj, names, d0, d1, a) for _, d0, d1, a in cases]
    stack = lambda xs: jax.tree.map(lambda *v: jnp.stack(v), *xs)  # noqa: E731
    put = lambda d: mjx.put_data(mj, d, impl="jax")  # noqa: E731
    data0, data1 = stack([put(c[1]) for c in cases]), stack([put(c[2]) for c in cases])
    act = jnp.asarray(np.stack([c[3] for c in cases]), jnp.float32)
    info = {"prev_action": jnp.zeros((len(cases), env.action_size))}

    def reward(d0, d1, a, inf):
        r, done, metrics = env._reward(d0, d1, inf, inf, a)
        return r, done, {k[len("reward/"):]: v for k, v in metrics.items() if k.startswith("reward/")}

    run = jax.jit(jax.vmap(reward))
    mirror = jax.jit(jax.vmap(env.mirror_tables))
    r, done, terms = jax.tree.map(np.asarray, run(data0, data1, act, info))
    mr, mdone, mterms = jax.tree.map(np.asarray, run(mirror(data0), mirror(data1), mirror_act(act, env.ops), info))
    return cases, refs, (r, done, terms), (mr, mdone, mterms)


def test_params_are_isaacgymenvs_humanoid_constants():
    p = _env().params
    assert (p.target_distance, p.alive_bonus, p.up_weight, p.up_threshold, p.heading_weight, p.heading_threshold,
            p.actions_cost, p.energy_cost, p.dof_velocity_scale, p.joints_at_limit_cost, p.joint_limit_margin,
            p.death_cost, p.termination_height) == (TARGET[0], ALIVE, UP_WEIGHT, UP_MIN, HEADING_WEIGHT, HEADING_MIN,
                                                    ACTIONS_COST, ENERGY_COST, DOF_VEL_SCALE, LIMIT_COST, LIMIT_AT,
                                                    DEATH_COST, TERMINATION_HEIGHT)
    assert (p.n_frames, p.episode_length) == (3, 1000)
    assert _env().mj_model.actuator_gear[:, 0].max() == MAX_EFFORT


def test_each_term_matches_the_numpy_reference():
    cases, refs, (r, done, terms), _ = _results()
    assert set(terms) == set(TERMS)
    for i, ((name, *_), (want, fallen, _)) in enumerate(zip(cases, refs)):
        for k in TERMS:
            np.testing.assert_allclose(terms[k][i], want[k], atol=2e-4, rtol=1e-4, err_msg=f"{name}: {k}")
        assert done[i] == float(fallen), name
        np.testing.assert_allclose(r[i], sum(want.values()), atol=5e-4, rtol=1e-4, err_msg=name)


def test_the_cases_switch_every_branch():
    """The hand-made states reach what they are meant to: the reference's projections and scaled
    joint angles, and the env's terms in those branches."""
    cases, refs, (r, done, terms), _ = _results()
    by = {c[0]: i for i, c in enumerate(cases)}
    info = {c[0]: ref[2] for c, ref in zip(cases, refs)}
    run, tilted, back = by["run"], by["tilted"], by["backwards"]
    assert info["run"]["heading_proj"] > 0.9 and info["run"]["up_proj"] > 0.99
    assert np.abs(info["run"]["scaled"]).max() < 0.98
    assert terms["up"][run] == pytest.approx(0.1) and terms["heading"][run] == pytest.approx(0.5)
    assert terms["joints_at_limit"][run] == 0 and terms["progress"][run] > 1.0  # 3.6 m/s toward the target
    # heading below 0.8: scaled by proj / 0.8; tilted past 0.93: no up reward; 4 joints past 98%
    assert 0.3 < info["tilted"]["heading_proj"] < 0.6 and 0.85 < info["tilted"]["up_proj"] < 0.93
    assert terms["heading"][tilted] == pytest.approx(0.5 * info["tilted"]["heading_proj"] / 0.8, abs=1e-4)
    assert terms["up"][tilted] == 0 and (np.abs(info["tilted"]["scaled"]) > 0.98).sum() == 4
    assert terms["joints_at_limit"][tilted] < -0.5
    assert terms["heading"][back] == pytest.approx(-0.625, abs=1e-4) and terms["progress"][back] < 0
    for name in ("fallen", "low body"):
        i = by[name]
        assert done[i] == 1 and r[i] == DEATH_COST and terms["death"][i] == DEATH_COST
        assert all(terms[k][i] == 0 for k in TERMS if k != "death")
    # each ended by one condition only: the torso height, resp. a low body
    mj = _env().mj_model
    feet = {mj.body("left_foot").id, mj.body("right_foot").id}
    low = lambda d: min(d.xpos[b, 2] for b in range(1, mj.nbody) if b not in feet)  # noqa: E731
    fallen, low_body = cases[by["fallen"]][2], cases[by["low body"]][2]
    assert fallen.qpos[2] < TERMINATION_HEIGHT and low(fallen) > LOW_BODY + 0.1
    assert low_body.qpos[2] > TERMINATION_HEIGHT + 0.1 and 0 < low(low_body) < LOW_BODY
    assert (done[[run, tilted, back]] == 0).all() and (terms["death"][[run, tilted, back]] == 0).all()


def test_reward_terms_are_mirror_invariant():
    """reward(g·s, g·s', M_a a) == reward(s, s', a), term by term, on states off the mirror plane
    (y != 0, yawed): the target lies on the plane; the heading and up projections are invariant."""
    cases, _, (r, done, terms), (mr, mdone, mterms) = _results()
    assert all(abs(c[2].qpos[1]) > 0.1 for c in cases)
    for k in TERMS:
        np.testing.assert_allclose(mterms[k], terms[k], atol=1e-5, rtol=1e-5, err_msg=k)
    np.testing.assert_allclose(mr, r, atol=1e-5, rtol=1e-5)
    np.testing.assert_array_equal(mdone, done)
