"""ANYmal C, ``anymal-locomotion`` (symrl/envs/anymal/): a K4 task, its two mirrors checked against
independent references.

The references: Menagerie's anymal_c_mjx.xml read here with ``xml.etree`` and its joint axes reflected in
the base's own frame by numpy written in this file (not through MuJoCo or `symrl.envs.mirror`), the
observation layout written out by hand, and MuJoCo's forward kinematics for the randomisation's frames.
One compiled program (reset, then a scan that mirrors each state under both generators and steps the
three states), about a minute on 2 cores; the other tests compile nothing.
"""

import functools
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from test_mjx_envs import assert_mirror_close
from symrl.symmetry import load_spec, transform_act, transform_obs

LEGS = ("LF", "RF", "LH", "RH")
ACTUATORS = [f"{leg}_{j}" for leg in LEGS for j in ("HAA", "HFE", "KFE")]
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
T, B = 24, 2
"""Steps and envs of the compiled rollout."""


@functools.lru_cache(maxsize=None)
def _anymal():
    from symrl.envs import anymal

    try:
        anymal.make_model()
    except FileNotFoundError as e:
        pytest.skip(f"Menagerie's anybotics_anymal_c not found: set MENAGERIE_ROOT ({e})")
    return anymal


def _env(**kw):
    return _anymal().AnymalLocomotion(**kw)


def _xml():
    root = os.environ.get("MENAGERIE_ROOT")
    path = Path(root) / "anybotics_anymal_c" / "anymal_c_mjx.xml" if root else None
    if path is None or not path.is_file():
        pytest.skip("anymal_c_mjx.xml not readable under MENAGERIE_ROOT")
    return ET.parse(path).getroot()


# --- the joint tables, from the XML's axes ------------------------------------------------------------

def _quat_mat(q):
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _vec(el, key, default):
    return np.array([float(v) for v in el.get(key, default).split()])


def _joints_in_base_frame():
    """{joint: (anchor, unit axis)} in the base's own frame, composing the XML's body pos/quat (every
    joint sits at its body's origin: no joint pos in the file)."""
    out = {}

    def walk(body, rot, pos):
        for j in body.findall("joint"):
            assert j.get("pos") is None
            axis = rot @ _vec(j, "axis", "0 0 1")
            out[j.get("name")] = (pos, axis / np.linalg.norm(axis))
        for child in body.findall("body"):
            walk(child, rot @ _quat_mat(_vec(child, "quat", "1 0 0 0")), pos + rot @ _vec(child, "pos", "0 0 0"))

    base = _xml().find("worldbody").find("body")
    assert base.get("name") == "base" and base.get("quat") == "0 0 0 1"  # yawed by a half-turn in the file
    walk(base, np.eye(3), np.zeros(3))
    return out


def _table_by_hand(axis):
    """{joint: (partner, flip, side)} under the reflection D of the base frame's `axis`: the partner's
    anchor is D p, its axis ±(det D) D u = ∓D u (a hinge axis is a pseudovector), side by the sign of p[axis]."""
    d = np.ones(3)
    d[axis] = -1.0
    joints = _joints_in_base_frame()
    out = {}
    for name, (p, u) in joints.items():
        (partner, (_, v)), = [(n, pu) for n, pu in joints.items() if np.allclose(pu[0], d * p, atol=1e-6)]
        dot = float(v @ (-d * u))
        assert abs(abs(dot) - 1.0) < 1e-6
        out[name] = (partner, 1 if dot > 0 else -1, "L" if p[axis] > 1e-6 else ("R" if p[axis] < -1e-6 else "L+R"))
    return out


def _spec_rows(spec, generator):
    joints = spec.generators[generator].joints
    return {j.name: (joints[j.to].name, j.flip, j.side) for j in joints}


def test_joint_tables_by_hand_from_the_xml_axes():
    """Left-right (axis y): LF_HAA <-> RF_HAA with F = -1 (abduction axes along x), LF_HFE <-> RF_HFE and
    LF_KFE <-> RF_KFE with F = +1; front-hind (axis x): LF_HAA <-> LH_HAA with F = +1, LF_HFE <-> LH_HFE
    and LF_KFE <-> LH_KFE with F = -1. Every one of the 24 rows equals the spec's."""
    lr, fh = _table_by_hand(1), _table_by_hand(0)
    assert lr["LF_HAA"] == ("RF_HAA", -1, "L") and lr["RH_HFE"] == ("LH_HFE", 1, "R")
    assert lr["LF_KFE"] == ("RF_KFE", 1, "L")
    assert fh["LF_HAA"] == ("LH_HAA", 1, "L") and fh["LF_HFE"] == ("LH_HFE", -1, "L")
    assert fh["RH_KFE"] == ("RF_KFE", -1, "R") and fh["RF_HAA"] == ("RH_HAA", 1, "L")
    spec = load_spec("anymal-locomotion", warn=False)
    assert [j.name for j in spec.joints] == ACTUATORS
    assert [g.name for g in spec.generators] == ["left-right", "front-hind"]
    assert _spec_rows(spec, 0) == lr and _spec_rows(spec, 1) == fh
    # the base policy's joints (L under both): the left front leg
    assert [n for n in ACTUATORS if lr[n][2] == fh[n][2] == "L"] == ["LF_HAA", "LF_HFE", "LF_KFE"]


@pytest.mark.parametrize("generator, axis", [(0, 1), (1, 0)])
def test_derived_tables_equal_the_spec_rows(generator, axis):
    """`derive_actuator_table` of the env's model with each generator's axis gives the spec's rows, and
    `joint_table_disagreements` (the env's refusal) finds none."""
    from symrl.envs.mirror import derive_actuator_table, joint_table_disagreements

    env = _env()
    spec = env.spec
    derived = derive_actuator_table(env.mj_model, axis=axis)
    assert {n: (r.partner, r.flip, r.side) for n, r in derived.items()} == _spec_rows(spec, generator)
    assert joint_table_disagreements(spec, env.mj_model, axis=axis, joints=spec.generators[generator].joints) == []
    assert env.mirror_axis(generator) == axis and env.generator_mirrors[generator].axis == axis


def test_env_refuses_a_wrong_front_hind_row(tmp_path):
    """A spec whose front-hind row LF_HFE says F = +1 (the kinematics: -1) is refused when the env is built,
    naming the generator's field and the row."""
    from symrl.envs.mirror import JointTableError

    text = (Path(load_spec("anymal-locomotion", warn=False).path)).read_text()
    good = '{ name = "LF_HFE", side = "L", flip = -1, to = "LH_HFE" }'
    assert text.count(good) == 1
    bad_spec = tmp_path / "anymal-locomotion.toml"
    # LF_HFE and its partner LH_HFE together, so the spec stays valid (an involution)
    other = '{ name = "LH_HFE", side = "R", flip = -1, to = "LF_HFE" }'
    bad_spec.write_text(text.replace(good, good.replace("-1", "1")).replace(other, other.replace("-1", "1")))

    class Bad(_anymal().AnymalLocomotion):
        spec_path = str(bad_spec)

    with pytest.raises(JointTableError) as e:
        Bad()
    msg = str(e.value)
    assert "generators[0].joints" in msg and "2 rows disagree" in msg
    assert "LF_HFE: spec flip=+1, kinematics flip=-1" in msg


# --- the model and the control -------------------------------------------------------------------------

def test_model_edits_gains_and_default_pose_from_the_xml():
    """Four floor-foot pairs with the XML's foot class, condim 3; the ``affine`` class's kp 100 and the chosen
    kd 2 on every servo; q_def the ``standing`` keyframe (action order = the file's joint order), symmetric
    under both mirrors; every inertial symmetric under both (base COM on both planes)."""
    root = _xml()
    foot = next(d for d in root.iter("default") if d.get("class") == "foot").find("geom")
    affine = next(d for d in root.iter("default") if d.get("class") == "affine").find("position")
    assert float(affine.get("kp")) == 100.0
    key = next(k for k in root.iter("key") if k.get("name") == "standing")
    standing = np.array(key.get("qpos").split(), float)[7:]
    env = _env()
    m = env.mj_model
    mu = [float(x) for x in foot.get("friction").split()]
    assert m.npair == 4 and sorted(m.geom(g).name for g in m.pair_geom2) == [f"{leg}_foot" for leg in sorted(LEGS)]
    np.testing.assert_allclose(m.pair_friction, [[mu[0], mu[0], mu[1], mu[2], mu[2]]] * 4)
    np.testing.assert_allclose(m.pair_solimp[:, :3], [[float(x) for x in foot.get("solimp").split()]] * 4)
    assert (m.pair_dim == 3).all() and (m.geom_contype == 0).all()
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 100.0)
    np.testing.assert_allclose(m.actuator_biasprm[:, :3], [[0.0, -100.0, -2.0]] * 12)
    np.testing.assert_allclose(env.q_def, standing, atol=1e-7)
    lr, fh = _table_by_hand(1), _table_by_hand(0)
    for table in (lr, fh):
        q = dict(zip(ACTUATORS, standing))
        assert all(q[n] == pytest.approx(f * q[p]) for n, (p, f, _) in table.items())
    a = np.linspace(-1.0, 1.0, 12).astype(np.float32)
    names = [m.actuator(i).name for i in range(m.nu)]
    np.testing.assert_allclose(np.asarray(env._ctrl(jnp.asarray(a))), [standing[ACTUATORS.index(n)]
                               + 0.5 * a[ACTUATORS.index(n)] for n in names], atol=1e-6)
    base = next(b for b in root.iter("body") if b.get("name") == "base").find("inertial")
    assert float(base.get("pos").split()[0]) == 0.0025  # Menagerie's base COM, 2.5 mm ahead
    np.testing.assert_allclose(m.body_ipos[m.body("base").id], [0.0, 0.0, float(base.get("pos").split()[2])])


def test_randomisation_draws_are_symmetric_under_both_mirrors():
    """One draw per orbit of the group: gains per joint type, masses per link type over the four legs, COM
    offsets whose world images at qpos0 are the reflections of the left front leg's (y for RF, x for LH,
    both for RH), the base's only along z; ranges as documented."""
    import mujoco

    env = _env(randomize=True)
    m = env.mj_model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    dr = jax.tree.map(np.asarray, env._sample_randomization(jax.random.PRNGKey(3))["dr"])
    act = {m.actuator(i).name: i for i in range(m.nu)}
    body = {m.body(i).name: i for i in range(m.nbody)}
    reflect = {"LF": (1, 1, 1), "RF": (1, -1, 1), "LH": (-1, 1, 1), "RH": (-1, -1, 1)}  # world frame
    for j in ("HAA", "HFE", "KFE"):
        assert len({float(dr[k][act[f"{leg}_{j}"]]) for leg in LEGS for k in ("kp",)}) == 1
        assert len({float(dr["kd"][act[f"{leg}_{j}"]]) for leg in LEGS}) == 1
    for link in ("HIP", "THIGH", "SHANK"):
        assert len({float(dr["mass"][body[f"{leg}_{link}"]]) for leg in LEGS}) == 1
        first = body[f"LF_{link}"]
        world = d.xmat[first].reshape(3, 3) @ dr["com"][first]
        assert np.abs(world).max() > 1e-4  # a draw that can tell the legs apart
        for leg in LEGS:
            b = body[f"{leg}_{link}"]
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3) @ dr["com"][b], np.array(reflect[leg]) * world,
                                       atol=1e-6)
    assert (dr["com"][body["base"], :2] == 0.0).all() and abs(dr["mass"][body["base"]]) <= 5.0
    assert (80 <= dr["kp"]).all() and (dr["kp"] <= 120).all() and (1.6 <= dr["kd"]).all() and (dr["kd"] <= 2.4).all()


def test_command_law_is_symmetric_about_zero():
    """vx, vy and the yaw rate uniform on [-max, max]: the law is invariant under both mirrors' signs."""
    from symrl.envs.legged import sample_command

    p = _env().params
    c = np.asarray(jax.vmap(lambda k: sample_command(p, k))(jax.random.split(jax.random.PRNGKey(0), 4000)))
    for i, hi in enumerate((p.vx_max, p.vy_max, p.yaw_max)):
        assert hi > 0 and c[:, i].min() == pytest.approx(-hi, abs=0.01 * hi) and c[:, i].max() == pytest.approx(
            hi, abs=0.01 * hi)
        assert abs(c[:, i].mean()) < 0.05 * hi and abs(np.median(c[:, i])) < 0.05 * hi


def test_mirror_state_rejects_a_generator_the_spec_does_not_have():
    """One ValueError naming the spec's generators, before the state is read (none is passed here)."""
    env = _env()
    for bad in (2, -1, True):
        with pytest.raises(ValueError, match=r"no mirror generator .*0 \(left-right\), 1 \(front-hind\)"):
            env.mirror_state(None, bad)


# --- the compiled rollout: obs and reward under both mirrors ------------------------------------------

# front-hind's M_s by hand: base frame x -> -x; v, g polar (x flips), omega pseudo (y, z flip), commanded vx
# and yaw rate flip; joint blocks follow LF <-> LH, RF <-> RH with HAA +1, HFE and KFE -1
_FH_JOINT_PERM = [6, 7, 8, 9, 10, 11, 0, 1, 2, 3, 4, 5]
_FH_JOINT_SIGN = [1, -1, -1] * 4
_LR_JOINT_PERM = [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]
_LR_JOINT_SIGN = [-1, 1, 1] * 4


def _by_hand(obs, generator):
    """M_s(g) obs [..., 52] without the one-hot ([..., 48]), from the layout v, omega, g, q, qdot, a_prev,
    v_target, omega_target."""
    vec = {0: ([1, -1, 1], [-1, 1, -1], [1, -1, 1], [1, -1], [-1]),
           1: ([-1, 1, 1], [1, -1, -1], [-1, 1, 1], [-1, 1], [-1])}[generator]
    perm, sign = (_LR_JOINT_PERM, _LR_JOINT_SIGN) if generator == 0 else (_FH_JOINT_PERM, _FH_JOINT_SIGN)
    parts = [obs[..., 0:3] * vec[0], obs[..., 3:6] * vec[1], obs[..., 6:9] * vec[2]]
    for off in (9, 21, 33):
        parts.append(obs[..., off:off + 12][..., perm] * np.array(sign))
    parts += [obs[..., 45:47] * vec[3], obs[..., 47:48] * vec[4]]
    return np.concatenate(parts, axis=-1)


@functools.lru_cache(maxsize=None)
def _rollout():
    """B randomised envs (fixed 40 ms delay, pushes every 5-10 steps) for T random-action steps. At each step
    x -> x' under a: g_i·x and g_i·x' for both generators; the rewards of the mirrored transitions
    (g_i·x, M_a(g_i) a, g_i·x'); and g_i·x stepped with M_a(g_i) a."""
    env = _env(randomize=True, delay_min=0.04, delay_max=0.04, push_interval_min=5, push_interval_max=10)
    ops = env.ops

    def reward(x, a, nxt):
        r, done, _ = env._reward(x.pipeline_state, nxt.pipeline_state, x.info, nxt.info, a)
        return r, done

    def one(x, a):
        mirrored = [env.mirror_state(x, 0), env.mirror_state(x, 1)]
        acts = [a, transform_act(a, ops, 1), transform_act(a, ops, 2)]
        trio = jax.tree.map(lambda *u: jnp.stack(u), x, *mirrored)
        nxt = jax.vmap(env.step)(trio, jnp.stack(acts))
        x1 = jax.tree.map(lambda u: u[0], nxt)
        trans = [reward(x, a, x1)] + [reward(g, m, env.mirror_state(x1, i)) for i, (g, m) in
                                      enumerate(zip(mirrored, acts[1:]))]
        out = {"obs": x.obs, "mirror_obs": jnp.stack([g.obs for g in mirrored]), "step_reward": nxt.reward,
               "reward": jnp.stack([r for r, _ in trans]), "done": jnp.stack([d for _, d in trans]),
               "base_z": x1.pipeline_state.qpos[2]}
        return x1, out

    def run(keys, actions):
        return jax.vmap(lambda k, acts: jax.lax.scan(one, env.reset(k), acts)[1])(keys, actions)

    actions = jax.random.uniform(jax.random.PRNGKey(2), (B, T, env.action_size), minval=-1.0, maxval=1.0)
    out = jax.jit(run, compiler_options=FAST_COMPILE)(jax.random.split(jax.random.PRNGKey(1), B), actions)
    return env, jax.tree.map(lambda u: np.asarray(u).reshape(B * T, *u.shape[2:]), out)


@pytest.mark.parametrize("generator", [0, 1])
def test_mirror_state_obs_matches_both_operators(generator):
    """obs(g_i·x) equals M_s(g_i) obs(x), both as written by hand here and as the spec's operator of element
    2^i, on every state of the rollout (states that are not themselves symmetric); the mirrored state's
    one-hot is e_0 = (1, 0, 0, 0), which M_s(g_i) moves to entry 2^i."""
    env, out = _rollout()
    obs, got = out["obs"], out["mirror_obs"][:, generator]
    assert obs.shape == (B * T, 52)
    np.testing.assert_array_equal(obs[:, 48:], [[1.0, 0.0, 0.0, 0.0]] * (B * T))
    np.testing.assert_array_equal(got[:, 48:], obs[:, 48:])
    spec_op = np.asarray(transform_obs(jnp.asarray(obs), env.ops, 1 << generator))
    np.testing.assert_array_equal(spec_op[:, 48:], np.eye(4)[[1 << generator] * (B * T)])
    want = _by_hand(obs, generator)
    np.testing.assert_allclose(spec_op[:, :48], want, atol=0, rtol=0)
    assert_mirror_close(got[:, :48], want, atol=1e-5, rtol=1e-5, what=f"obs(g_{generator}·x) vs M_s obs(x)")
    assert np.abs(obs[-1, :48] - want[-1]).max() > 1e-2  # not a symmetric state
    assert (out["base_z"] > 0.3).mean() > 0.5  # mostly standing: contacts in play


@pytest.mark.parametrize("generator", [0, 1])
def test_reward_invariant_under_both_mirrors(generator):
    """The reward of the mirrored transition (g_i·x, M_a(g_i) a, g_i·x') equals that of (x, a, x'), and the
    episode ends in both or neither, on every step (float32 rounding only: the transition is mirrored, not
    simulated twice)."""
    _, out = _rollout()
    r = out["reward"]
    np.testing.assert_allclose(r[:, 0], out["step_reward"][:, 0], rtol=1e-6, atol=1e-6)  # the env's own reward
    np.testing.assert_allclose(r[:, 1 + generator], r[:, 0], atol=1e-5, rtol=1e-5)
    np.testing.assert_array_equal(out["done"][:, 1 + generator], out["done"][:, 0])
    assert np.ptp(r[:, 0]) > 1e-2  # rewards that vary


@pytest.mark.parametrize("generator", [0, 1])
def test_mirrored_state_steps_to_the_mirrored_next_state(generator):
    """Dynamics: g_i·x stepped with M_a(g_i) a earns the reward of x stepped with a, to 1e-4, on most steps.
    Not on all: at a foot's touch-down or lift-off the contact solver (2 Newton iterations) turns rounding into
    reward differences up to ~0.1, as large as those from perturbing the joint angles of x by 1e-6 of
    themselves (seen on 2 to 4 of these 48 steps); a wrong mirror would miss on almost every step."""
    _, out = _rollout()
    r = out["step_reward"]
    close = np.abs(r[:, 1 + generator] - r[:, 0]) <= 1e-4 + 1e-4 * np.abs(r[:, 0])
    assert close.mean() >= 0.75, f"{(~close).sum()} of {len(close)} steps differ"
