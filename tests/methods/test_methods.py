"""symrl.methods: equivariance of the symmetric methods, the objectives against numpy, `aug` batches.

Tolerance: float32 throughout. Log-densities are sums of a few dozen terms of magnitude up to
~10, so they are compared with rtol = atol = 1e-5 (a few float32 ulps of the sum, far below the
O(1) differences a broken symmetry gives; the `ppo` control shows such a difference).
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symrl.methods import METHODS, Batch, make_method, mirror_batch
from symrl.methods.losses import (bounds_loss, clipped_value_loss, coupled_ratio, gaussian_kl, j_marl, j_ppo,
                                  j_sym)
from symrl.methods.networks import init_obs_stats, normalize_obs, update_obs_stats
from symrl.symmetry import left_to_right, load_spec, merge_action, mirror_act, mirror_obs, right_to_left
from symrl.train.gae import compute_gae
from symrl.train.ppo import adapt_learning_rate

TOL = dict(rtol=1e-5, atol=1e-5)

# A spec with a joint on the symmetry plane (L+R), so merge_action's mean is exercised (the Rust tests read it too).
CENTRAL_SPEC = Path(__file__).resolve().parents[1] / "data" / "central.toml"


@pytest.fixture(scope="module", params=["toy-reach", "central"])
def ops(request):
    return load_spec(CENTRAL_SPEC if request.param == "central" else "toy-reach").operators()


def _fitted_stats(ops, key):
    """A normaliser fitted on skewed data (non-zero means, unequal scales), kept symmetric."""
    k1, k2 = jax.random.split(key)
    data = 3.0 * jax.random.normal(k1, (512, ops.obs_dim)) * jnp.linspace(0.2, 2.0, ops.obs_dim) + \
        jax.random.uniform(k2, (ops.obs_dim,), minval=-2, maxval=2)
    return update_obs_stats(init_obs_stats(ops.obs_dim), data, ops)


def _setup(name, ops, seed=0, fitted=True):
    m = make_method(name, ops, actor_hidden=(32, 32), critic_hidden=(32, 32))
    k_p, k_ls, k_s, k_o = jax.random.split(jax.random.PRNGKey(seed), 4)
    params = m.init(k_p)
    # random (not the initial all-zero) log-std, so its symmetrisation matters
    params["log_std"] = 0.5 * jax.random.normal(k_ls, params["log_std"].shape)
    stats = _fitted_stats(ops, k_s) if fitted else init_obs_stats(ops.obs_dim)
    obs = 2.0 * jax.random.normal(k_o, (64, ops.obs_dim))
    return m, params, stats, obs


def _mirror_sample(m, sample):
    """M_a on what the method samples: (a_l, a'_r) -> (a'_r, a_l) for sym/marl, M_a a otherwise."""
    if m.name in ("sym", "marl"):
        a_l, a_rv = m.split_sample(sample)
        return jnp.concatenate([a_rv, a_l], axis=-1)
    return mirror_act(sample, m.ops)


# --- equivariance ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["sym", "marl", "emlp"])
@pytest.mark.parametrize("fitted", [False, True])
def test_policy_equivariance(name, fitted, ops):
    """π(M_a a | M_s s) = π(a | s) on random parameters, states and actions."""
    m, params, stats, obs = _setup(name, ops, fitted=fitted)
    dist = m.policy(params, stats, obs)
    sample = dist.sample(jax.random.PRNGKey(7))
    lp = m.log_prob(dist, sample).sum(-1)
    lp_m = m.log_prob(m.policy(params, stats, mirror_obs(obs, ops)), _mirror_sample(m, sample)).sum(-1)
    np.testing.assert_allclose(lp_m, lp, **TOL)
    # the physical action is equivariant too (incl. the L+R mean): a(M_s s) = M_a a(s) for the mean policy
    a = m.env_action(dist.mean)
    a_m = m.env_action(m.policy(params, stats, mirror_obs(obs, ops)).mean)
    np.testing.assert_allclose(a_m, mirror_act(a, ops), **TOL)


def test_ppo_is_not_equivariant(ops):
    """Control: the plain policy breaks the identity by O(1), so the tests above can fail."""
    m, params, stats, obs = _setup("ppo", ops)
    params["actor"] = jax.tree_util.tree_map(lambda x: 30.0 * x, params["actor"])  # undo the small init
    dist = m.policy(params, stats, obs)
    sample = dist.sample(jax.random.PRNGKey(7))
    lp = m.log_prob(dist, sample).sum(-1)
    lp_m = m.log_prob(m.policy(params, stats, mirror_obs(obs, ops)), mirror_act(sample, ops)).sum(-1)
    assert np.max(np.abs(lp_m - lp)) > 0.1


def test_sym_log_prob_of_physical_halves(ops):
    """log π(a|s) = log π̂(a_l|s) + log π̂(M̂_a⁻¹ a_r | M_s s), and its invariance under
    (s, a_l, a_r) -> (M_s s, M̂_a⁻¹ a_r, M̂_a a_l) (§2.2)."""
    m, params, stats, obs = _setup("sym", ops)
    k1, k2 = jax.random.split(jax.random.PRNGKey(3))
    a_l = jax.random.normal(k1, (64, ops.half_dim))
    a_r = jax.random.normal(k2, (64, ops.half_dim))
    lp = m.log_prob_halves(params, stats, obs, a_l, a_r)
    base = m.base_policy(params, m.normalize(stats, obs)).log_prob(a_l).sum(-1) + \
        m.base_policy(params, m.normalize(stats, mirror_obs(obs, ops))).log_prob(right_to_left(a_r, ops)).sum(-1)
    np.testing.assert_allclose(lp, base, **TOL)
    lp_m = m.log_prob_halves(params, stats, mirror_obs(obs, ops), right_to_left(a_r, ops), left_to_right(a_l, ops))
    np.testing.assert_allclose(lp_m, lp, **TOL)


def test_sym_env_action_merges_central_joints(ops):
    """a = M_split⁻¹(a_l, M̂_a a'_r): L/R joints take their half, L+R joints the mean of the copies."""
    m = make_method("sym", ops)
    sample = jax.random.normal(jax.random.PRNGKey(0), (8, 2 * ops.half_dim))
    a_l, a_rv = m.split_sample(sample)
    a = m.env_action(sample)
    np.testing.assert_allclose(a, merge_action(a_l, left_to_right(a_rv, ops), ops), **TOL)
    expected = np.zeros((8, ops.act_dim))
    counts = np.zeros(ops.act_dim)
    for k in range(ops.half_dim):
        expected[:, ops.left[k]] += np.asarray(a_l[:, k])
        expected[:, ops.right[k]] += np.asarray(ops.half_sign[k] * a_rv[:, k])
        counts[ops.left[k]] += 1
        counts[ops.right[k]] += 1
    np.testing.assert_allclose(a, expected / counts, **TOL)


@pytest.mark.parametrize("name", METHODS)
def test_symmetry_error_is_zero_exactly_for_the_equivariant_methods(name, ops):
    """The logged ‖μ(M_s s) − M_a μ(s)‖: rounding for sym, marl, emlp; O(1) for a random ppo-like actor."""
    m, params, stats, obs = _setup(name, ops)
    mu = m.action_mean(params, stats, obs)
    want = np.mean(np.linalg.norm(np.asarray(m.action_mean(params, stats, mirror_obs(obs, ops)))
                                  - np.asarray(mirror_act(mu, ops)), axis=-1))
    err = float(m.symmetry_error(params, stats, obs))
    np.testing.assert_allclose(err, want, rtol=1e-5, atol=1e-7)
    if name in ("sym", "marl", "emlp"):
        assert err < 1e-5
    else:
        assert err > 1e-2


@pytest.mark.parametrize("name", ["sym", "marl", "emlp"])
@pytest.mark.parametrize("fitted", [False, True])
def test_critic_invariance(name, fitted, ops):
    """V_sym(M_s s) = V_sym(s)."""
    m, params, stats, obs = _setup(name, ops, fitted=fitted)
    np.testing.assert_allclose(m.value(params, stats, mirror_obs(obs, ops)), m.value(params, stats, obs), **TOL)


def test_emlp_std_is_invariant(ops):
    m, params, stats, obs = _setup("emlp", ops)
    ls = m.symmetric_log_std(params)
    np.testing.assert_array_equal(ls, ls[ops.act_perm])


@pytest.mark.parametrize("name", ["sym", "marl"])
def test_coupled_ratio_invariance_and_product(name, ops):
    """ρ_sym(M_s s, M_a a) = ρ_sym(s, a) and ρ_sym = ρ_l · ρ_r, for two random parameter sets."""
    m, params_old, stats, obs = _setup(name, ops, seed=0)
    _, params_new, _, _ = _setup(name, ops, seed=1)
    sample = m.policy(params_old, stats, obs).sample(jax.random.PRNGKey(5))
    obs_m, sample_m = mirror_obs(obs, ops), _mirror_sample(m, sample)

    def ratios(o, a):
        new = m.log_prob(m.policy(params_new, stats, o), a)
        old = m.log_prob(m.policy(params_old, stats, o), a)
        return new, old

    new, old = ratios(obs, sample)
    new_m, old_m = ratios(obs_m, sample_m)
    rho = coupled_ratio(new[:, 0], new[:, 1], old[:, 0], old[:, 1])
    rho_m = coupled_ratio(new_m[:, 0], new_m[:, 1], old_m[:, 0], old_m[:, 1])
    np.testing.assert_allclose(rho_m, rho, rtol=1e-4)
    rho_l, rho_r = np.exp(new[:, 0] - old[:, 0]), np.exp(new[:, 1] - old[:, 1])
    np.testing.assert_allclose(rho, rho_l * rho_r, rtol=1e-5)
    # mirroring swaps the per-side ratios
    np.testing.assert_allclose(new_m[:, ::-1] - old_m[:, ::-1], new - old, **TOL)


def test_symmetric_normaliser_commutes_with_mirror(ops):
    """Fitted symmetric statistics: normalize(M_s s) = M_s normalize(s), exactly."""
    stats = _fitted_stats(ops, jax.random.PRNGKey(0))
    assert float(jnp.max(jnp.abs(stats.mean))) > 0.1  # non-trivial
    np.testing.assert_array_equal(stats.mean[ops.obs_perm] * ops.obs_sign, stats.mean)
    np.testing.assert_array_equal(stats.std[ops.obs_perm], stats.std)
    obs = 3.0 * jax.random.normal(jax.random.PRNGKey(1), (64, ops.obs_dim))
    np.testing.assert_allclose(normalize_obs(stats, mirror_obs(obs, ops), 5.0),
                               mirror_obs(normalize_obs(stats, obs, 5.0), ops), rtol=1e-6, atol=1e-6)


# --- the objectives against the paper's formulas in numpy ----------------------------------------

RNG = np.random.default_rng(0)
LOGP_L, LOGP_R, OLD_L, OLD_R = (RNG.normal(size=32) * 0.3 for _ in range(4))
ADV = RNG.normal(size=32)
EPS = 0.2


def _np_clip_obj(rho, adv):
    return np.minimum(rho * adv, np.clip(rho, 1 - EPS, 1 + EPS) * adv)


def test_j_ppo_matches_numpy():
    logp, old = LOGP_L + LOGP_R, OLD_L + OLD_R
    rho = np.exp(logp - old)
    np.testing.assert_allclose(j_ppo(logp, old, ADV, EPS), _np_clip_obj(rho, ADV), rtol=1e-5)


def test_j_sym_matches_numpy():
    rho = (np.exp(LOGP_L) / np.exp(OLD_L)) * (np.exp(LOGP_R) / np.exp(OLD_R))  # ρ_l ρ_r, eq. 7
    np.testing.assert_allclose(j_sym(LOGP_L, LOGP_R, OLD_L, OLD_R, ADV, EPS), _np_clip_obj(rho, ADV), rtol=1e-5)


def test_j_marl_matches_numpy():
    rho_l, rho_r = np.exp(LOGP_L - OLD_L), np.exp(LOGP_R - OLD_R)
    expected = 0.5 * (_np_clip_obj(rho_l, ADV) + _np_clip_obj(rho_r, ADV))
    np.testing.assert_allclose(j_marl(LOGP_L, LOGP_R, OLD_L, OLD_R, ADV, EPS), expected, rtol=1e-5)
    # and it differs from J_sym where the two sides move differently
    assert np.max(np.abs(expected - np.asarray(j_sym(LOGP_L, LOGP_R, OLD_L, OLD_R, ADV, EPS)))) > 1e-3


def test_auxiliary_losses_match_numpy():
    v, v_old, ret = RNG.normal(size=(3, 32))
    clipped = v_old + np.clip(v - v_old, -EPS, EPS)
    np.testing.assert_allclose(clipped_value_loss(v, v_old, ret, EPS),
                               np.maximum((v - ret) ** 2, (clipped - ret) ** 2), rtol=1e-5)
    mu = 2.0 * RNG.normal(size=(32, 4))
    expected = (np.maximum(mu - 1.1, 0) ** 2 + np.minimum(mu + 1.1, 0) ** 2).sum(-1)
    np.testing.assert_allclose(bounds_loss(mu, 1.1), expected, rtol=1e-5)
    m1, m0 = RNG.normal(size=(2, 32, 4))
    s1, s0 = np.exp(0.3 * RNG.normal(size=(2, 32, 4)))
    kl = (np.log(s0 / s1) + (s1 ** 2 + (m1 - m0) ** 2) / (2 * s0 ** 2) - 0.5).sum(-1)
    np.testing.assert_allclose(gaussian_kl(m1, np.log(s1), m0, np.log(s0)), kl, rtol=1e-4, atol=1e-6)


def test_adaptive_learning_rate_rule():
    lr = 1e-3
    assert np.isclose(adapt_learning_rate(lr, 0.05, 0.008, 1e-6, 1e-2), lr / 1.5)
    assert np.isclose(adapt_learning_rate(lr, 0.001, 0.008, 1e-6, 1e-2), lr * 1.5)
    assert np.isclose(adapt_learning_rate(lr, 0.008, 0.008, 1e-6, 1e-2), lr)
    assert np.isclose(adapt_learning_rate(9e-3, 0.0, 0.008, 1e-6, 1e-2), 1e-2)
    assert np.isclose(adapt_learning_rate(1.2e-6, 1.0, 0.008, 1e-6, 1e-2), 1e-6)


def test_gae_matches_python_loop():
    T, B, gamma, lam = 12, 3, 0.97, 0.9
    r = RNG.normal(size=(T, B)).astype(np.float32)
    v = RNG.normal(size=(T, B)).astype(np.float32)
    v_next = RNG.normal(size=(T, B)).astype(np.float32)
    terminal = RNG.random((T, B)) < 0.1
    truncated = (RNG.random((T, B)) < 0.15) & ~terminal
    done = terminal | truncated
    adv, ret = compute_gae(jnp.asarray(r), jnp.asarray(v), jnp.asarray(v_next), jnp.asarray(terminal),
                           jnp.asarray(done), gamma, lam)
    expected = np.zeros((T, B))
    for b in range(B):
        a = 0.0
        for t in reversed(range(T)):
            if done[t, b]:
                a = 0.0  # the recursion stops at an episode boundary
            bootstrap = 0.0 if terminal[t, b] else gamma * v_next[t, b]  # truncation still bootstraps
            a = r[t, b] + bootstrap - v[t, b] + gamma * lam * a
            expected[t, b] = a
    np.testing.assert_allclose(adv, expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ret, expected + v, rtol=1e-5, atol=1e-5)


# --- aug ------------------------------------------------------------------------------------------

def test_aug_minibatch_holds_samples_and_mirrored_copies(ops):
    m = make_method("aug", ops)
    n, k = 16, jax.random.split(jax.random.PRNGKey(0), 6)
    batch = Batch(
        obs=jax.random.normal(k[0], (n, ops.obs_dim)), sample=jax.random.normal(k[1], (n, ops.act_dim)),
        old_logp=jax.random.normal(k[2], (n, 1)), old_mean=jax.random.normal(k[3], (n, ops.act_dim)),
        old_log_std=jnp.broadcast_to(jnp.arange(ops.act_dim, dtype=jnp.float32), (n, ops.act_dim)),
        advantage=jax.random.normal(k[4], (n,)), returns=jax.random.normal(k[5], (n,)), old_value=jnp.ones(n),
    )
    aug = m.augment(batch)
    assert aug.obs.shape == (2 * n, ops.obs_dim)
    np.testing.assert_array_equal(aug.obs[:n], batch.obs)
    np.testing.assert_array_equal(aug.obs[n:], mirror_obs(batch.obs, ops))
    np.testing.assert_array_equal(aug.sample[:n], batch.sample)
    np.testing.assert_array_equal(aug.sample[n:], mirror_act(batch.sample, ops))
    for field in ("advantage", "returns", "old_value", "old_logp"):  # copied, as rsl_rl does
        np.testing.assert_array_equal(getattr(aug, field)[n:], getattr(batch, field))
    np.testing.assert_array_equal(mirror_batch(batch, ops).old_log_std, batch.old_log_std[:, ops.act_perm])
    assert make_method("ppo", ops).augment(batch) is batch


def test_aug_and_symmetric_methods_use_symmetric_statistics():
    assert {n for n, c in METHODS.items() if c.symmetric_stats} == {"aug", "emlp", "marl", "sym"}


# --- mirror: rsl_rl's mirror loss -------------------------------------------------------------------

def test_mirror_loss_matches_numpy_and_holds_its_target_fixed(ops):
    """loss = mean (μ(M_s s) − M_a μ(s))², and its gradient is that of the squared error to a
    constant target (rsl_rl detaches M_a μ(s))."""
    m, params, stats, obs = _setup("mirror", ops)
    params["actor"] = jax.tree_util.tree_map(lambda x: 30.0 * x, params["actor"])  # a non-equivariant actor
    mean = np.asarray(m.policy(params, stats, obs).mean)
    mean_m = np.asarray(m.policy(params, stats, mirror_obs(obs, ops)).mean)
    target = mean[:, ops.act_perm] * np.asarray(ops.act_sign)
    expected = np.mean((mean_m - target) ** 2)
    assert expected > 1e-2
    np.testing.assert_allclose(m.mirror_loss(params, stats, obs), expected, rtol=1e-5)
    batch = Batch(obs=obs, sample=jnp.zeros((64, ops.act_dim)), old_logp=jnp.zeros((64, 1)),
                  old_mean=jnp.zeros((64, ops.act_dim)), old_log_std=jnp.zeros((64, ops.act_dim)),
                  advantage=jnp.zeros(64), returns=jnp.zeros(64), old_value=jnp.zeros(64))
    np.testing.assert_allclose(m.extra_loss(params, stats, batch), m.mirror_coef * expected, rtol=1e-5)
    grad = jax.grad(m.mirror_loss)(params, stats, obs)
    fixed = jnp.asarray(target)
    grad_ref = jax.grad(lambda p: jnp.mean(jnp.square(m.policy(p, stats, mirror_obs(obs, ops)).mean - fixed)))(params)
    for g, r in zip(jax.tree_util.tree_leaves(grad), jax.tree_util.tree_leaves(grad_ref)):
        np.testing.assert_allclose(g, r, rtol=1e-4, atol=1e-6)
    assert make_method("ppo", ops).extra_loss(params, stats, batch) == 0.0


def test_mirror_loss_drives_the_actor_towards_equivariance(ops):
    """Minimising the mirror loss alone makes μ(M_s s) ≈ M_a μ(s) on held-out states."""
    import optax

    m, params, stats, obs = _setup("mirror", ops)
    params["actor"] = jax.tree_util.tree_map(lambda x: 30.0 * x, params["actor"])
    held_out = 2.0 * jax.random.normal(jax.random.PRNGKey(99), (256, ops.obs_dim))
    train = 2.0 * jax.random.normal(jax.random.PRNGKey(98), (1024, ops.obs_dim))
    opt = optax.adam(3e-3)
    state = opt.init(params)

    @jax.jit
    def step(p, s):
        g = jax.grad(m.mirror_loss)(p, stats, train)
        u, s = opt.update(g, s, p)
        return optax.apply_updates(p, u), s

    before = float(m.mirror_loss(params, stats, held_out))
    for _ in range(300):
        params, state = step(params, state)
    after = float(m.mirror_loss(params, stats, held_out))
    assert after < 0.05 * before, (before, after)


@pytest.mark.parametrize("name", ["sym", "emlp", "mirror"])
def test_fused_and_split_mirror_evaluation_agree(name, ops):
    """`fuse_mirror` on (one call on [s; M_s s]) and off (two calls) compute the same thing."""
    m, params, stats, obs = _setup(name, ops)
    on = make_method(name, ops, actor_hidden=(32, 32), critic_hidden=(32, 32), fuse_mirror="on")
    off = make_method(name, ops, actor_hidden=(32, 32), critic_hidden=(32, 32), fuse_mirror="off")
    for a, b in ((on.policy(params, stats, obs).mean, off.policy(params, stats, obs).mean),
                 (on.value(params, stats, obs), off.value(params, stats, obs))):
        np.testing.assert_allclose(a, b, **TOL)
    x, y = (mm.on_both(lambda v: v * 1.0, stats, obs) for mm in (on, off))
    np.testing.assert_allclose(x[1], y[1], **TOL)
    assert not np.allclose(x[0], x[1])


# --- values pinned against references written out by hand (not against the code's own operators) ---

# toy-reach's M_s and M_a as literal arrays, from tasks/toy-reach.toml read by eye: q and qdot swap the
# arms with every sign flipped (F_joint = -1), the targets and fingertips swap with y flipped, the
# one-hot swaps; obs layout q(4) qdot(4) target_l target_r tip_l tip_r (2 each) one-hot (2)
TOY_OBS_PERM = [2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13, 17, 16]
TOY_OBS_SIGN = [-1, -1, -1, -1, -1, -1, -1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, 1]
TOY_ACT_PERM = [2, 3, 0, 1]
TOY_ACT_SIGN = [-1, -1, -1, -1]


def test_toy_reach_operators_equal_the_literal_arrays():
    ops = load_spec("toy-reach", warn=False).operators()
    x = np.random.default_rng(0).normal(size=(5, 18)).astype(np.float32)
    a = np.random.default_rng(1).normal(size=(5, 4)).astype(np.float32)
    np.testing.assert_array_equal(np.asarray(mirror_obs(jnp.asarray(x), ops)),
                                  x[:, TOY_OBS_PERM] * np.array(TOY_OBS_SIGN, np.float32))
    np.testing.assert_array_equal(np.asarray(mirror_act(jnp.asarray(a), ops)),
                                  a[:, TOY_ACT_PERM] * np.array(TOY_ACT_SIGN, np.float32))


def _np_mlp(p, x):
    """The MLP forward pass in numpy: ELU hidden layers, linear output (flax Dense: x @ kernel + bias)."""
    layers = sorted(p, key=lambda k: int(k.split("_")[1]))
    for i, name in enumerate(layers):
        x = x @ np.asarray(p[name]["kernel"]) + np.asarray(p[name]["bias"])
        if i < len(layers) - 1:
            x = np.where(x > 0, x, np.expm1(np.minimum(x, 0)))
    return x


@pytest.mark.parametrize("name", ["sym", "marl"])
def test_symmetric_critic_is_the_mean_of_the_two_evaluations(name):
    """V_sym(s) = (V(n(s)) + V(n(M_s s))) / 2 with n the normaliser, computed in numpy from the
    critic's parameters and the literal M_s (a sum instead of the mean would double it)."""
    ops = load_spec("toy-reach", warn=False).operators()
    m = make_method(name, ops, actor_hidden=(16,), critic_hidden=(16, 8))
    params = m.init(jax.random.PRNGKey(3))
    rng = np.random.default_rng(4)
    stats = init_obs_stats(18)
    mean, std = rng.normal(size=18).astype(np.float32), rng.uniform(0.5, 2.0, 18).astype(np.float32)
    mean = (mean + mean[TOY_OBS_PERM] * np.array(TOY_OBS_SIGN)) / 2  # a symmetric normaliser, as trained
    std = (std + std[TOY_OBS_PERM]) / 2
    stats = stats.replace(mean=jnp.asarray(mean, jnp.float32), std=jnp.asarray(std, jnp.float32))
    x = rng.normal(size=(32, 18)).astype(np.float32)
    mx = x[:, TOY_OBS_PERM] * np.array(TOY_OBS_SIGN, np.float32)

    def v(obs):
        return _np_mlp(params["critic"], np.clip((obs - mean) / std, -m.obs_clip, m.obs_clip))[..., 0]

    np.testing.assert_allclose(np.asarray(m.value(params, stats, jnp.asarray(x))), (v(x) + v(mx)) / 2,
                               rtol=1e-5, atol=1e-5)
