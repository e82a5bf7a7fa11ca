"""Bi-DexHands on MuJoCo Menagerie's Shadow Hands: the joint table derived from the two separate
hand models against Table 23 as printed, the specs against the derivation, the half-turned body
frames of the left hand, the quaternion and rotation-distance helpers against references, and the
scene's physics at rest. (Mirror equivariance of observations and rewards: tests/envs/test_mjx_envs.py.)

CPU MuJoCo only (no MJX compile), so this file is fast."""

import mujoco
import numpy as np
import pytest

from symrl.symmetry import load_spec

TASKS = {"bidex-lift-underarm": "LiftUnderarm", "bidex-two-catch-underarm": "TwoCatchUnderarm",
         "bidex-catch-underarm": "CatchUnderarm", "bidex-catch-abreast": "CatchAbreast",
         "bidex-door-open-inward": "DoorOpenInward", "bidex-block-stack": "BlockStack",
         "bidex-grasp-and-place": "GraspAndPlace"}


@pytest.fixture(scope="module")
def bidex():
    from symrl.envs import bidex

    try:
        bidex.hands_scene(bidex.BidexParams())
    except FileNotFoundError as e:
        pytest.skip(f"Shadow Hand model files not found ({e})")
    return bidex


def model(bidex, task):
    cls = getattr(bidex, TASKS[task])
    return cls.build_model(cls.params_cls())


@pytest.mark.parametrize("task", TASKS)
def test_derived_joint_table_agrees_with_table_23_as_printed(bidex, task):
    """Row by row (the print's order and the spec's are Table 23's), the derived partner, sign and
    side equal the print's: every hand joint F = +1 with its namesake on the other hand, the base
    F = (+, -, +, -, +, -)."""
    from symrl.envs.mirror import derive_actuator_table

    table = derive_actuator_table(model(bidex, task))
    printed = load_spec(f"tasks/paper/{task}.toml", warn=False).joints
    names = bidex.action_names()
    assert len(printed) == len(names) == 52
    index = {n: i for i, n in enumerate(names)}
    for i, (name, row) in enumerate(zip(names, printed)):
        r = table[name]
        assert (index[r.partner], r.flip, r.side) == (row.to, row.flip, row.side), (i, name, row.name)
    # the literal pattern, independently of the print
    flips = [table[n].flip for n in names]
    assert flips[:40] == [1] * 40 and flips[40:] == [1, -1, 1, -1, 1, -1] * 2


def test_left_hand_frames_are_half_turned_mirror_frames(bidex):
    """Menagerie's left hand mirrors the right one's geometry (every body at the mirrored position),
    but its body frames are the mirrored frames turned by a half-turn for 20 of its 26 bodies; the
    bases, built here as exact mirror images, are not turned."""
    from symrl.envs.mirror import S, body_frame_turns, derive_body_partners

    m = model(bidex, "bidex-lift-underarm")
    perm = derive_body_partners(m)
    turn = body_frame_turns(m, perm)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    left = [b for b in range(m.nbody) if m.body(b).name.startswith("lh_")]
    assert len(left) == 26
    for b in left:
        p = perm[b]
        assert m.body(p).name == "rh_" + m.body(b).name[3:]
        np.testing.assert_allclose(d.xpos[b], S @ d.xpos[p], atol=1e-9)
        np.testing.assert_allclose(d.xmat[b].reshape(3, 3), S @ d.xmat[p].reshape(3, 3) @ S @ turn[b], atol=1e-9)
    turned = [m.body(b).name for b in left if not np.allclose(turn[b], np.eye(3))]
    assert len(turned) == 20 and "lh_base" not in turned and "lh_forearm" not in turned


def test_mat_to_quat_matches_mujoco(bidex):
    from symrl.envs.bidex.base import _mat_to_quat

    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        want = q * np.sign(q[0])
        np.testing.assert_allclose(np.asarray(_mat_to_quat(m.reshape(3, 3))), want, atol=2e-6)


def test_rotation_distance_and_random_rotation(bidex):
    """2 asin |vec(q conj g)| is the angle between the rotations (here: q a rotation by 0.7 rad
    about a unit axis, g the identity); the random rotation is R_x(pi u0) R_y(pi u1) with
    |angles| <= pi."""
    import jax

    from symrl.envs.bidex.catch import _random_rotation, _rot_dist

    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    q = np.concatenate([[np.cos(0.35)], np.sin(0.35) * axis])
    assert abs(float(_rot_dist(q, np.array([1.0, 0, 0, 0]))) - 0.7) < 1e-5
    r = np.asarray(_random_rotation(jax.random.PRNGKey(3)))
    assert abs(np.linalg.norm(r) - 1) < 1e-6 and r[3] != 0  # x then y: a z component appears


def test_scene_at_rest_holds_the_pot_and_the_hands(bidex):
    """Zero action for one second: the pot stays on the table, the hands (gravity compensated,
    their bases damped) stay within 2 cm of their default pose."""
    from symrl.envs.bidex.lift_underarm import POT_HALF
    from symrl.envs.bidex.model import TABLE_Z

    m = model(bidex, "bidex-lift-underarm")
    d = mujoco.MjData(m)
    lo, hi = m.actuator_ctrlrange.T
    base = [m.joint(f"{s}_base_{k}").qposadr[0] for s in ("lh", "rh") for k in ("x", "y", "z")]
    pot = m.joint("pot").qposadr[0]
    for _ in range(60 * 4):
        d.ctrl[:] = (lo + hi) / 2
        mujoco.mj_step(m, d)
    assert abs(d.qpos[pot + 2] - (TABLE_Z + POT_HALF[2])) < 0.01
    assert np.abs(d.qpos[base]).max() < 0.02


def test_lift_reset_is_its_own_mirror_image(bidex):
    """Bi-DexHands' lift resets deterministically, to a mirror-symmetric scene: obs = M_s obs (with
    the one-hot swapped back). The base env's "lower the root onto the floor" once raised the left
    hand (qpos[2] is its z slide) by 5 cm; the rollout audit's initial_symmetry found it."""
    import jax
    import jax.numpy as jnp

    from symrl.symmetry import mirror_obs, swap_onehot

    env = bidex.LiftUnderarm()
    obs = jax.jit(env.reset)(jax.random.PRNGKey(0)).obs
    np.testing.assert_allclose(np.asarray(swap_onehot(mirror_obs(obs, env.ops), env.ops)), np.asarray(obs),
                               atol=1e-6)
    assert float(jnp.abs(obs).max()) > 0.1


def test_two_catch_mirror_swaps_the_balls_and_is_a_physical_mirror(bidex):
    """The state mirror of two-catch (CPU MuJoCo, no MJX): the two balls' free joints swap, and a
    random state's mirrored qpos, run through MuJoCo's own kinematics, puts every body at the mirror
    image of its partner (positions S x, frames S R S T with the derived half-turns T)."""
    from symrl.envs.mirror import S, DataMirror

    m = model(bidex, "bidex-two-catch-underarm")
    dm = DataMirror.build(m)
    a, b = (int(m.joint(f"ball{k}").qposadr[0]) for k in range(2))
    assert list(dm.qpos_perm[a:a + 7]) == list(range(b, b + 7)) and list(dm.qpos_perm[b:b + 7]) == list(range(a, a + 7))
    rng = np.random.default_rng(0)
    d, g = mujoco.MjData(m), mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    hinge = [m.jnt_qposadr[j] for j in range(m.njnt) if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
    d.qpos[hinge] += rng.uniform(-0.2, 0.2, len(hinge))
    for adr in (a, b):
        d.qpos[adr:adr + 3] += rng.uniform(-0.05, 0.05, 3)
        q = rng.normal(size=4)
        d.qpos[adr + 3:adr + 7] = q / np.linalg.norm(q)
    g.qpos[:] = d.qpos[dm.qpos_perm] * dm.qpos_sign
    mujoco.mj_kinematics(m, d)
    mujoco.mj_kinematics(m, g)
    turn = dm.body_turn if dm.body_turn is not None else np.broadcast_to(np.eye(3), (m.nbody, 3, 3))
    for body in range(1, m.nbody):
        p = dm.body_perm[body]
        np.testing.assert_allclose(g.xpos[body], S @ d.xpos[p], atol=1e-9)
        np.testing.assert_allclose(g.xmat[body].reshape(3, 3), S @ d.xmat[p].reshape(3, 3) @ S @ turn[body], atol=1e-6)


@pytest.mark.parametrize("task, reach", [
    ("bidex-catch-underarm", {"lh": [0.0, -0.337, 0.045], "rh": [0.0, 0.337, 0.045]}),
    ("bidex-catch-abreast", {"lh": [-0.337, 0.0, 0.045], "rh": [-0.337, 0.0, 0.045]})])
def test_catch_balls_start_and_end_above_the_palms(bidex, task, reach):
    """The ball starts 4 cm above the left palm's grasp site and its goal is the same point over the
    right palm. The grasp sites sit 33.7 cm along the fingers from the bases and 4.5 cm above them
    (palms up): underarm, the fingers point at each other; abreast, both along -x."""
    cls = getattr(bidex, TASKS[task])
    p = cls.params_cls()
    m = model(bidex, task)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for side, hand in ((1.0, "lh"), (-1.0, "rh")):
        grasp = d.site_xpos[m.site(f"{hand}_grasp").id]
        np.testing.assert_allclose(grasp - d.xpos[m.body(f"{hand}_base").id], reach[hand], atol=1e-3)
        np.testing.assert_allclose(cls._ball_start(p, side) - grasp, [0.0, 0.0, 0.04], atol=2e-3)


def test_grasp_and_place_cube_rests_in_the_cup_and_the_reward_is_bi_dexhands(bidex):
    """A cube dropped over the cup comes to rest inside it, 3.5 cm (base 1 cm + half the cube) above
    the cup's origin; the reward terms on CPU MuJoCo states, against Bi-DexHands' formula written
    out here with the fingertip bodies by name: exp(-10 D_R) + exp(-10 D_L) + 2 exp(-10 |cube - target|)."""
    from symrl.envs import load

    env = load("bidex-grasp-and-place")
    m = env.mj_model
    d = mujoco.MjData(m)
    cube, cup = (int(m.joint(n).qposadr[0]) for n in ("cube", "cup"))
    d.qpos[cup:cup + 3] = [0.11, 0.12, 0.40]
    d.qpos[cube:cube + 3] = [0.11, 0.12, 0.50]
    for _ in range(480):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos[cube:cube + 3] - d.qpos[cup:cup + 3], [0.0, 0.0, 0.035], atol=1e-3)

    rng = np.random.default_rng(0)
    for _ in range(3):
        d.qpos[cube:cube + 3] = [0.11, -0.12, 0.425] + rng.uniform(-0.05, 0.05, 3)
        d.qpos[cup:cup + 3] = [0.11, 0.12, 0.40] + rng.uniform(-0.05, 0.05, 3)
        q = rng.normal(size=4)
        d.qpos[cup + 3:cup + 7] = q / np.linalg.norm(q)
        mujoco.mj_forward(m, d)
        R = d.xmat[m.body("cup").id].reshape(3, 3)
        target = d.qpos[cup:cup + 3] + R @ [0.0, 0.0, 0.035]
        tip = {s: [d.xpos[m.body(f"{s}_{f}distal").id] for f in ("ff", "mf", "rf", "lf", "th")] for s in ("lh", "rh")}
        d_r = sum(np.linalg.norm(t - d.qpos[cube:cube + 3]) for t in tip["rh"])
        d_l = sum(np.linalg.norm(t - target) for t in tip["lh"])
        terms, done, _ = env._reward_terms(None, d, None, {}, None)
        np.testing.assert_allclose([terms["right_reach"], terms["left_reach"], terms["place"]],
                                   [np.exp(-10 * d_r), np.exp(-10 * d_l),
                                    2 * np.exp(-10 * np.linalg.norm(d.qpos[cube:cube + 3] - target))], rtol=1e-5)
        assert float(done) == float(max(d_r, d_l) >= 1.5)


def test_grasp_and_place_contacts_are_its_pairs_and_mjx_keeps_the_deepest_64(bidex):
    """The contact structure that sets grasp-and-place's MJX cost, pinned: 113 explicit pairs (2
    box-plane: the cube and the cup's base on the table, 29 box-box, 80 capsule-box, 2 sphere-box),
    no geom colliding outside them, 286 candidate contacts in MJX (box-box and box-plane 4 each,
    capsule-box 2), of which MJX keeps the 64 deepest (`GraspAndPlaceParams.max_contacts`).
    Why pinned: MJX's Newton solve with an elliptic cone builds a dense [nefc, nefc] matrix for
    every Hessian; with all 302 contacts it had (the cup's walls, at MuJoCo's default contype 1, also
    met the table: 16 more), it stepped 30x slower than catch abreast on CPU and 40x on an H200."""
    import collections
    import dataclasses

    from mujoco.mjx._src.collision_driver import make_condim

    cls = bidex.GraspAndPlace
    m = model(bidex, "bidex-grasp-and-place")
    assert m.npair == 113
    assert not (m.geom_contype | m.geom_conaffinity).any()
    kind = lambda g: mujoco.mjtGeom(m.geom_type[g]).name[7:].lower()  # noqa: E731
    pairs = collections.Counter(tuple(sorted((kind(a), kind(b)))) for a, b in zip(m.pair_geom1, m.pair_geom2))
    assert pairs == {("box", "plane"): 2, ("box", "box"): 29, ("box", "capsule"): 80, ("box", "sphere"): 2}
    uncapped = cls.build_model(dataclasses.replace(cls.params_cls(), max_contacts=1000))
    assert make_condim(uncapped).size == 286
    assert make_condim(m).size == cls.params_cls().max_contacts == 64


def test_grasp_and_place_cube_is_graspable_within_the_contact_cap(bidex):
    """CPU MuJoCo (all contacts, no cap): at rest (the hands' mid targets, one second) the cube and
    the cup stay on the table; then the right hand, lowered onto the cube with its fingers open
    and then closed halfway, lifts it off the table; meanwhile at most 40 contacts touch (native
    box-box makes up to 8 where MJX makes 4), below the 64 MJX keeps."""
    from symrl.envs import load
    from symrl.envs.bidex.model import BLOCK_HALF, TABLE_Z

    env = load("bidex-grasp-and-place")
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    cube, cup = (int(m.joint(n).qposadr[0]) for n in ("cube", "cup"))
    d.qpos[cube:cube + 3] = [0.11, -0.12, 0.425]
    d.qpos[cup:cup + 3] = [0.11, 0.12, 0.40]
    aid, mid, half = np.asarray(env._aid), np.asarray(env._mid), np.asarray(env._half)
    names = [m.actuator(i).name for i in aid]
    d.ctrl[aid] = mid
    for _ in range(240):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos[cube:cube + 3], [0.11, -0.12, TABLE_Z + BLOCK_HALF], atol=2e-3)
    np.testing.assert_allclose(d.qpos[cup:cup + 3], [0.11, 0.12, TABLE_Z], atol=2e-3)
    most = 0
    for t in range(240):
        a = np.zeros(len(names))
        for k, n in enumerate(names):
            if "base_z" in n:
                a[k] = -0.6 if t < 120 else 0.3
            elif "_A_base" not in n and "WR" not in n:
                a[k] = 0.5 if t > 60 else -1.0
        d.ctrl[aid] = mid + half * a
        for _ in range(4):
            mujoco.mj_step(m, d)
        most = max(most, d.ncon)
    assert d.qpos[cube + 2] > TABLE_Z + 0.2
    assert most <= 40 < env.params.max_contacts
