"""The core's numbers pinned against references written out independently (bench/records/mutation.md).

Each test recomputes a value in numpy from the parameters and toy-reach's M_s and M_a as literal index
and sign arrays, never from the code's own operators, so a wrong formula that still satisfies an
invariance (a sum for a mean, a flipped sign, a missing coefficient) fails here: the PPO loss and its
diagnostics for every method, EMLP's symmetrised mean and std, `aug`'s mirrored half, the first epoch's
ratio, the symmetric normaliser's moments and the rollout's time-limit flags.

Tolerance: float32 networks of a few units against float64 numpy, rtol = atol = 1e-5.
"""

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from np_ref import clipped, near_the_policy, np_logp, np_loss_terms, np_mlp

from symrl.methods import Batch, make_method
from symrl.methods.networks import init_obs_stats, init_value_stats, update_obs_stats
from symrl.symmetry import load_spec
from symrl.train.ppo import ppo_loss

TOL = dict(rtol=1e-5, atol=1e-5)

# toy-reach (tasks/toy-reach.toml read by eye): obs q(4) qdot(4) target_l target_r tip_l tip_r (2 each)
# one-hot (2); the arms swap with every joint sign flipped, the 2-D points swap with y flipped
P_S = np.array([2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13, 17, 16])
S_S = np.array([-1, -1, -1, -1, -1, -1, -1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, 1], np.float64)
P_A = np.array([2, 3, 0, 1])
S_A = np.array([-1.0, -1.0, -1.0, -1.0])
LEFT = np.array([0, 1])  # the left half A_l: left_shoulder, left_elbow; A_r = (right_shoulder, right_elbow)
OBS_CLIP = 5.0
CONFIG = SimpleNamespace(clip=0.2, normalize_value=True, value_coef=2.0, entropy_coef=0.03, bounds_coef=0.05,
                         bounds_soft=0.4)


def ms(x):
    return x[..., P_S] * S_S


def ma(a):
    return a[..., P_A] * S_A




@pytest.fixture(scope="module")
def ops():
    return load_spec("toy-reach", warn=False).operators()


@pytest.fixture(scope="module")
def stats():
    """A symmetric observation normaliser (as trained) and a value normaliser, both away from identity."""
    rng = np.random.default_rng(7)
    mean, std = rng.normal(size=18), rng.uniform(0.5, 2.0, 18)
    mean, std = (mean + ms(mean)) / 2, (std + std[P_S]) / 2
    obs = init_obs_stats(18).replace(mean=jnp.asarray(mean, jnp.float32), std=jnp.asarray(std, jnp.float32))
    value = init_value_stats().replace(mean=jnp.asarray([0.7], jnp.float32), std=jnp.asarray([1.9], jnp.float32))
    return obs, value


def _method(name, ops, seed=0):
    m = make_method(name, ops, actor_hidden=(8,), critic_hidden=(8,), fuse_mirror="off")
    k_p, k_ls = jax.random.split(jax.random.PRNGKey(seed))
    params = m.init(k_p)
    # an actor far from its near-zero initial output (means beyond the soft bound), a random log-std
    params["actor"] = jax.tree_util.tree_map(lambda x: 40.0 * x, params["actor"])
    params["log_std"] = 0.4 * jax.random.normal(k_ls, params["log_std"].shape)
    return m, params


def _np_policy(name, params, obs_stats, obs):
    """(mean, log_std) of the method's sample in numpy, the literal M_s, M_a and halves."""
    mean, std = np.asarray(obs_stats.mean, np.float64), np.asarray(obs_stats.std, np.float64)

    def f(x):
        return np_mlp(params["actor"], np.clip((x - mean) / std, -OBS_CLIP, OBS_CLIP))

    ls = np.asarray(params["log_std"], np.float64)
    if name in ("sym", "marl"):  # (a_l, a'_r): the base policy on s and on M_s s, one log-std per half
        return np.concatenate([f(obs), f(ms(obs))], -1), np.concatenate([ls, ls])
    if name == "emlp":
        return 0.5 * (f(obs) + ma(f(ms(obs)))), 0.5 * (ls + ls[P_A])
    return f(obs), ls


def _np_value(name, params, obs_stats, obs):
    mean, std = np.asarray(obs_stats.mean, np.float64), np.asarray(obs_stats.std, np.float64)

    def v(x):
        return np_mlp(params["critic"], np.clip((x - mean) / std, -OBS_CLIP, OBS_CLIP))[..., 0]

    if name in ("sym", "marl", "emlp"):
        return 0.5 * (v(obs) + v(ms(obs)))
    return v(obs)


def _np_logp_parts(name, mean, log_std, sample):
    if name in ("sym", "marl"):
        h = LEFT.size
        return np.stack([np_logp(sample[:, :h], mean[:, :h], log_std[:h]),
                         np_logp(sample[:, h:], mean[:, h:], log_std[h:])], -1)
    return np_logp(sample, mean, log_std)[:, None]


def _batch(name, ops, n=24, seed=1):
    rng = np.random.default_rng(seed)
    d = 2 * LEFT.size if name in ("sym", "marl") else 4
    k = 2 if name in ("sym", "marl") else 1
    f32 = np.float32
    return Batch(
        obs=jnp.asarray(2.0 * rng.normal(size=(n, 18)), f32), sample=jnp.asarray(1.5 * rng.normal(size=(n, d)), f32),
        old_logp=jnp.asarray(rng.normal(-4.0, 1.5, size=(n, k)), f32),
        old_mean=jnp.asarray(rng.normal(size=(n, d)), f32), old_log_std=jnp.asarray(rng.normal(0, 0.3, (n, d)), f32),
        advantage=jnp.asarray(rng.normal(size=n), f32), returns=jnp.asarray(3.0 * rng.normal(size=n), f32),
        old_value=jnp.asarray(3.0 * rng.normal(size=n), f32),
    )


def np_ppo_loss(name, params, obs_stats, value_stats, b, c=CONFIG, mirror_coef=0.1):
    """rl_games' loss written out: -J + c_v · clipped value loss - c_e · entropy + c_b · bounds (+ the mirror
    loss); KL on the original samples only, clip fraction of the joint ratio over the batch learnt from."""
    b = {k: np.asarray(getattr(b, k), np.float64) for k in ("obs", "sample", "old_logp", "old_mean", "old_log_std",
                                                            "advantage", "returns", "old_value")}
    n = b["obs"].shape[0]
    if name == "aug":  # the minibatch, then (M_s s, M_a a) with everything else copied
        b = {k: np.concatenate([v, ms(v) if k == "obs" else ma(v) if k in ("sample", "old_mean")
                                else v[:, P_A] if k == "old_log_std" else v]) for k, v in b.items()}
    mean, ls = _np_policy(name, params, obs_stats, b["obs"])
    logp = _np_logp_parts(name, mean, ls, b["sample"])
    rho = np.exp(logp - b["old_logp"])
    adv = b["advantage"]
    if name == "sym":
        j = clipped(rho[:, 0] * rho[:, 1], adv, c.clip)
    elif name == "marl":
        j = 0.5 * (clipped(rho[:, 0], adv, c.clip) + clipped(rho[:, 1], adv, c.clip))
    else:
        j = clipped(rho[:, 0], adv, c.clip)
    v = _np_value(name, params, obs_stats, b["obs"])
    extra = 0.0
    if name == "mirror":
        on_s = _np_policy("ppo", params, obs_stats, b["obs"])[0]
        on_ms = _np_policy("ppo", params, obs_stats, ms(b["obs"]))[0]
        extra = mirror_coef * np.mean((on_ms - ma(on_s)) ** 2)
    return {**np_loss_terms(j, v, mean, ls, rho, b, n, value_stats, c, extra), "rho": np.prod(rho, -1)}


# --- the loss ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["ppo", "aug", "emlp", "sym", "marl", "mirror"])
def test_ppo_loss_and_its_diagnostics_match_numpy(name, ops, stats):
    m, params = _method(name, ops)
    b = _batch(name, ops)
    mean, ls = _np_policy(name, params, stats[0], np.asarray(b.obs, np.float64))
    b = near_the_policy(b, mean, ls, lambda x: _np_logp_parts(name, mean, ls, x))
    ref = np_ppo_loss(name, params, *stats, b)
    assert 0.1 < ref["clip_frac"] < 0.9 and ref["bounds_loss"] > 0.1 and ref["extra_loss"] >= 0
    assert np.isfinite(ref["loss"])
    loss, aux = jax.jit(lambda p, bb: ppo_loss(p, m, CONFIG, *stats, bb))(params, b)
    np.testing.assert_allclose(loss, ref["loss"], **TOL)
    for field in ("policy_loss", "value_loss", "entropy", "bounds_loss", "extra_loss", "kl", "clip_frac"):
        np.testing.assert_allclose(getattr(aux, field), ref[field], **TOL, err_msg=field)
    if name == "mirror":
        assert ref["extra_loss"] > 1e-3  # the 40× actor is far from equivariant: the term is exercised


def test_value_loss_without_value_normalisation_is_in_return_units(ops, stats):
    m, params = _method("ppo", ops)
    b = _batch("ppo", ops)
    config = SimpleNamespace(**{**vars(CONFIG), "normalize_value": False})
    identity = init_value_stats()  # mean 0, std 1: the numpy reference then works in return units
    ref = np_ppo_loss("ppo", params, stats[0], identity, b, c=config)
    _, aux = ppo_loss(params, m, config, *stats, b)
    np.testing.assert_allclose(aux.value_loss, ref["value_loss"], **TOL)


@pytest.mark.parametrize("name", ["ppo", "sym"])
def test_first_epoch_ratio_is_exactly_one(name, ops, stats):
    """With old log-probs from the current policy (the first minibatch of an update) every ratio is 1:
    nothing is clipped, the KL is 0 and the policy loss is -mean(A); its gradient is -mean(A ∇ log π)."""
    m, params = _method(name, ops)
    b = _batch(name, ops)
    dist = m.policy(params, stats[0], b.obs)
    b = b.replace(old_logp=m.log_prob(dist, b.sample), old_mean=dist.mean,
                  old_log_std=jnp.broadcast_to(dist.log_std, dist.mean.shape))
    loss, aux = ppo_loss(params, m, CONFIG, *stats, b)
    assert float(aux.clip_frac) == 0.0 and float(aux.kl) == 0.0
    np.testing.assert_allclose(aux.policy_loss, -np.mean(np.asarray(b.advantage)), rtol=1e-6, atol=1e-7)

    def policy_loss(p):
        return ppo_loss(p, m, CONFIG, *stats, b)[1].policy_loss

    def surrogate(p):  # -mean(A log π): the policy gradient at ratio 1
        return -jnp.mean(b.advantage * jnp.sum(m.log_prob(m.policy(p, stats[0], b.obs), b.sample), -1))

    g, g_ref = jax.grad(policy_loss)(params), jax.grad(surrogate)(params)
    for x, y in zip(jax.tree_util.tree_leaves(g), jax.tree_util.tree_leaves(g_ref)):
        np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-6)


# --- the symmetric methods' networks against the literal M_s, M_a -----------------------------------

def test_emlp_mean_and_std_against_the_literal_mirror(ops, stats):
    """μ(s) = ½ (f(n(s)) + M_a f(n(M_s s))), log σ = ½ (ℓ + ℓ[P_a]), V = ½ (v(s) + v(M_s s))."""
    m, params = _method("emlp", ops)
    x = 2.0 * np.random.default_rng(3).normal(size=(16, 18))
    dist = m.policy(params, stats[0], jnp.asarray(x, jnp.float32))
    mean, ls = _np_policy("emlp", params, stats[0], x)
    np.testing.assert_allclose(dist.mean, mean, **TOL)
    np.testing.assert_allclose(dist.log_std, ls, **TOL)
    np.testing.assert_allclose(m.value(params, stats[0], jnp.asarray(x, jnp.float32)),
                               _np_value("emlp", params, stats[0], x), **TOL)
    assert np.abs(mean).max() > 0.1  # not the near-zero initial actor


def test_sym_env_action_against_the_literal_halves(ops):
    """toy-reach has no L+R joint: a = (a_l, M̂_a a'_r) with M̂_a = F of the right joints = -1."""
    m, _ = _method("sym", ops)
    s = np.random.default_rng(4).normal(size=(5, 4)).astype(np.float32)
    np.testing.assert_array_equal(np.asarray(m.env_action(jnp.asarray(s))),
                                  np.concatenate([s[:, :2], -s[:, 2:]], -1))


def test_aug_mirrored_half_against_the_literal_mirror(ops):
    m, _ = _method("aug", ops)
    b = _batch("aug", ops, n=6)
    out = m.augment(b)
    np.testing.assert_array_equal(np.asarray(out.obs[6:]), ms(np.asarray(b.obs)).astype(np.float32))
    np.testing.assert_array_equal(np.asarray(out.sample[6:]), ma(np.asarray(b.sample)).astype(np.float32))
    np.testing.assert_array_equal(np.asarray(out.old_mean[6:]), ma(np.asarray(b.old_mean)).astype(np.float32))
    np.testing.assert_array_equal(np.asarray(out.old_log_std[6:]), np.asarray(b.old_log_std)[:, P_A])


# --- the observation normaliser ---------------------------------------------------------------------

def test_symmetric_normaliser_has_the_moments_of_s_and_its_mirror(ops):
    """Two updates give the population mean and std of [s; M_s s] over all the data (M_s literal);
    without operators, those of s alone."""
    rng = np.random.default_rng(5)
    x1 = rng.normal(size=(40, 18)) * np.linspace(0.3, 3.0, 18) + rng.uniform(-2, 2, 18)
    x2 = rng.normal(size=(24, 18)) * 2.0 + 1.0
    # the first batch time-major [T, B, obs_dim], as the trainer passes a rollout's observations
    s = update_obs_stats(update_obs_stats(init_obs_stats(18), jnp.asarray(x1.reshape(8, 5, 18), jnp.float32), ops),
                         jnp.asarray(x2, jnp.float32), ops)
    both = np.concatenate([x1, x2, ms(x1), ms(x2)])
    np.testing.assert_allclose(s.mean, both.mean(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(s.std, both.std(0), rtol=1e-5, atol=1e-5)
    assert int(np.asarray(s.count)) == 2 * (40 + 24)
    plain = update_obs_stats(init_obs_stats(18), jnp.asarray(x1, jnp.float32), None)
    np.testing.assert_allclose(plain.mean, x1.mean(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(plain.std, x1.std(0), rtol=1e-5, atol=1e-5)


# --- the rollout's time limit -----------------------------------------------------------------------

def test_time_limit_gives_done_not_terminal_and_the_pre_reset_observation():
    from symrl.envs import registry
    from symrl.train.rollout import env_step, reset_envs

    env = registry.load("toy-reach")
    carry = reset_envs(env, jax.random.PRNGKey(0), 3)
    action = jnp.full((3, 4), 0.5)
    step = jax.jit(lambda c, k: env_step(env, c, action, k, 2))
    c1, r1 = step(carry, jax.random.PRNGKey(1))
    assert not np.asarray(r1.done).any() and not np.asarray(r1.terminal).any()
    reached = jax.vmap(env.step)(c1.state, action)  # what the envs reach at the second step, before a reset
    c2, r2 = step(c1, jax.random.PRNGKey(2))
    assert np.asarray(r2.done).all() and not np.asarray(r2.terminal).any()
    np.testing.assert_allclose(np.asarray(r2.next_obs), np.asarray(reached.obs), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.asarray(r2.reward), np.asarray(reached.reward), rtol=1e-6, atol=1e-6)
    assert not np.allclose(np.asarray(c2.state.obs), np.asarray(reached.obs))  # the carry restarted
    np.testing.assert_array_equal(np.asarray(c2.t), 0)
    np.testing.assert_allclose(np.asarray(r2.episode_return), np.asarray(r1.reward + r2.reward), rtol=1e-6)


# --- the rollout audit's network rows --------------------------------------------------------------

def test_a_planted_non_equivariant_policy_fails_the_audits_policy_critic_and_ratio_rows(monkeypatch):
    """A `sym` network whose mirrored branch is fed s instead of M_s s (a forgotten mirror) is not
    equivariant: the audit's policy, critic and ratio rows fail while the env's rows still pass; the
    same parameters in the real `sym` network pass them."""
    import symrl.methods
    from symrl.audit import rollout
    from symrl.methods import Sym

    class ForgotTheMirror(Sym):
        def on_both(self, fn, obs_stats, obs):
            return fn(self.normalize(obs_stats, obs)), fn(self.normalize(obs_stats, obs))

    ops = load_spec("toy-reach", warn=False).operators()
    params = make_method("sym", ops).init(jax.random.PRNGKey(0))
    # an actor 3× its initial scale, whose means differ between s and M_s s; much larger, and float32 log-densities
    # of hundreds would move the ratios of the real network past the audit's 1e-4
    params["actor"] = jax.tree_util.tree_map(lambda x: 3.0 * x, params["actor"])
    monkeypatch.setattr(rollout, "load_policy", lambda path, spec, allow=False: (params, init_obs_stats(18), {}))
    real = symrl.methods.make_method
    rows = {}
    for name, factory in (("planted", lambda n, o, **net: ForgotTheMirror(o, **net)), ("real", real)):
        monkeypatch.setattr(symrl.methods, "make_method", factory)
        audit = rollout.rollout_audit("toy-reach", 32, policy=name, qp=False)
        rows[name] = {r.name: r.passed for r in audit.rows}
    net = ("policy_invariance", "critic_invariance", "ratio_invariance")
    assert [rows["planted"][r] for r in net] == [False] * 3, rows["planted"]
    assert [rows["real"][r] for r in net] == [True] * 3, rows["real"]
    assert rows["planted"]["obs_symmetry"] and rows["planted"]["dynamics_symmetry"]


# --- the update: the learning-rate rule, the optimiser, epochs × minibatches --------------------------

def test_adaptive_learning_rate_at_and_between_its_thresholds():
    from symrl.train.ppo import adapt_learning_rate

    d = 0.01
    for kl, expected in ((2.0 * d, 1e-3), (2.5 * d, 1e-3 / 1.5), (0.5 * d, 1e-3), (0.4 * d, 1.5e-3), (d, 1e-3)):
        np.testing.assert_allclose(adapt_learning_rate(1e-3, kl, d, 1e-6, 1e-2), expected, rtol=1e-6, err_msg=kl)


def test_optimizer_clips_the_global_norm_then_steps_adam():
    import optax

    from symrl.train.ppo import make_optimizer

    params = {"a": jnp.ones(3), "b": jnp.zeros((2, 2))}
    grads = {"a": jnp.array([3.0, -4.0, 12.0]), "b": jnp.array([[1.0, 0.0], [0.0, -2.0]])}
    ours = make_optimizer(1e-2, 0.5)
    ref = optax.chain(optax.clip_by_global_norm(0.5), optax.adam(1e-2))
    s, r = ours.init(params), ref.init(params)
    for _ in range(2):
        u, s = ours.update(grads, s, params)
        v, r = ref.update(grads, r, params)
        for x, y in zip(jax.tree_util.tree_leaves(u), jax.tree_util.tree_leaves(v)):
            np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-9)
    assert float(s.hyperparams["learning_rate"]) == pytest.approx(1e-2)


@pytest.mark.parametrize("desired_kl", [0.0, 0.002])
def test_sgd_update_matches_a_python_loop_over_epochs_and_minibatches(ops, stats, desired_kl):
    """Each epoch a fresh permutation of the batch (split from the key), cut into minibatches; one Adam step
    per minibatch; with desired_kl > 0 the learning rate adapts after every minibatch from its KL."""
    import optax

    from symrl.train.ppo import make_optimizer, sgd_update

    m = make_method("ppo", ops, actor_hidden=(8,), critic_hidden=(8,), fuse_mirror="off")
    params = m.init(jax.random.PRNGKey(4))
    b = _batch("ppo", ops, n=12)
    dist = m.policy(params, stats[0], b.obs)
    noise = jax.random.normal(jax.random.PRNGKey(6), dist.mean.shape)
    b = b.replace(sample=dist.mean + noise, old_mean=dist.mean + 0.1,
                  old_logp=m.log_prob(dist, dist.mean + noise) + 0.2 * noise[:, :1],
                  old_log_std=jnp.broadcast_to(dist.log_std, dist.mean.shape))
    config = SimpleNamespace(**vars(CONFIG), num_minibatches=3, minibatch_size=4, num_epochs=2,
                             desired_kl=desired_kl, lr_min=1e-4, lr_max=0.5)
    opt = make_optimizer(0.02, 1.0)
    key = jax.random.PRNGKey(11)
    p_out, s_out, aux, gnorm = sgd_update(m, config, opt, params, opt.init(params), *stats, b, key)

    grad = jax.jit(jax.value_and_grad(lambda p, mb: ppo_loss(p, m, config, *stats, mb), has_aux=True))
    p, s, kls, norms, lrs = params, opt.init(params), [], [], []
    for k in jax.random.split(key, 2):
        perm = np.asarray(jax.random.permutation(k, 12))
        for i in range(3):
            mb = jax.tree_util.tree_map(lambda x: x[perm[4 * i: 4 * i + 4]], b)
            (_, a), g = grad(p, mb)
            u, s = opt.update(g, s, p)
            p = optax.apply_updates(p, u)
            kls.append(float(a.kl))
            norms.append(float(optax.global_norm(g)))
            if desired_kl > 0:
                lr = float(s.hyperparams["learning_rate"])
                lr = lr / 1.5 if a.kl > 2 * desired_kl else lr * 1.5 if a.kl < desired_kl / 2 else lr
                s.hyperparams["learning_rate"] = jnp.asarray(min(max(lr, 1e-4), 0.5), jnp.float32)
            lrs.append(float(s.hyperparams["learning_rate"]))
    moved = 0.0
    leaves = jax.tree_util.tree_leaves
    for x, y, x0 in zip(leaves(p_out), leaves(p), leaves(params)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6, equal_nan=False)
        moved = max(moved, float(jnp.abs(x - x0).max()))
    assert moved > 0.05  # six Adam steps of about the learning rate each
    np.testing.assert_allclose(s_out.hyperparams["learning_rate"], lrs[-1], rtol=1e-6)
    np.testing.assert_allclose(aux.kl, np.mean(kls), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(gnorm, np.mean(norms), rtol=1e-4)
    assert (len(set(lrs)) > 1) == (desired_kl > 0)  # the rule moved the learning rate, or nothing did


# --- small literal cases ----------------------------------------------------------------------------

def test_one_step_gae_and_the_losses_on_batched_shapes():
    """T = 1: A = r + γ (1 - terminal) V(s') - V(s), literal numbers; the KL sums the last axis of any
    batch shape; the bounds loss's default soft bound is rl_games' 1.1."""
    from symrl.methods.losses import bounds_loss, gaussian_kl
    from symrl.train.gae import compute_gae

    r, v, v1 = jnp.array([[1.0, 2.0]]), jnp.array([[0.5, 0.25]]), jnp.array([[3.0, 4.0]])
    adv, ret = compute_gae(r, v, v1, jnp.array([[False, True]]), jnp.array([[False, True]]), 0.5, 0.9)
    np.testing.assert_allclose(adv, [[1.0 + 1.5 - 0.5, 2.0 - 0.25]])
    np.testing.assert_allclose(ret, [[2.5, 2.0]])
    rng = np.random.default_rng(9)
    m1, m0, l1, l0 = (rng.normal(size=(2, 3, 4)) * 0.5 for _ in range(4))
    kl = np.sum(l0 - l1 + (np.exp(2 * l1) + (m1 - m0) ** 2) / (2 * np.exp(2 * l0)) - 0.5, -1)
    np.testing.assert_allclose(gaussian_kl(*(jnp.asarray(x, jnp.float32) for x in (m1, l1, m0, l0))), kl, rtol=1e-5,
                               atol=1e-6)
    mean = jnp.array([[[1.2, -1.5, 0.0]], [[1.0, 2.1, -1.1]]])
    np.testing.assert_allclose(bounds_loss(mean), [[0.1 ** 2 + 0.4 ** 2], [1.0]], rtol=1e-5)


@pytest.mark.parametrize("name", ["ppo", "emlp", "sym"])  # aug and mirror have ppo's networks, marl sym's
def test_declared_sizes_and_any_batch_shape(name, ops, stats):
    """D (`sample_dim`) and K (`num_parts`) are the sizes the policy and its log-prob give; one observation
    [obs_dim] and a batch [2, 3, obs_dim] give the rows of the flat batch (toy-reach: n = 4, h = 2)."""
    m, params = _method(name, ops)
    assert (m.sample_dim, m.num_parts) == ((4, 2) if name in ("sym", "marl") else (4, 1))
    x = jnp.asarray(np.random.default_rng(10).normal(size=(6, 18)), jnp.float32)
    flat = m.policy(params, stats[0], x)
    logp = m.log_prob(flat, flat.mean + 0.5)
    assert flat.mean.shape == (6, m.sample_dim) and logp.shape == (6, m.num_parts)
    for shape in ((18,), (2, 3, 18)):
        rows = 1 if len(shape) == 1 else 6
        xs = x[0] if rows == 1 else x.reshape(shape)
        d = m.policy(params, stats[0], xs)
        assert d.mean.shape == shape[:-1] + (m.sample_dim,)
        np.testing.assert_allclose(d.mean.reshape(rows, -1), flat.mean[:rows], **TOL)
        np.testing.assert_allclose(m.log_prob(d, d.mean + 0.5).reshape(rows, -1), logp[:rows], **TOL)
        np.testing.assert_allclose(m.value(params, stats[0], xs).reshape(rows), m.value(params, stats[0], x)[:rows],
                                   **TOL)
        assert m.env_action(d.mean).shape == shape[:-1] + (4,)
        err = m.symmetry_error(params, stats[0], xs)  # the mean over rows of one norm per row
        np.testing.assert_allclose(err, m.symmetry_error(params, stats[0], x[:rows]), **TOL)
        if name == "sym":  # log π(a|s) of physical halves, one per row
            a = jnp.asarray(np.random.default_rng(11).normal(size=(6, 4)), jnp.float32)
            a_l, a_r = a[:, :2], a[:, 2:]
            halves = m.log_prob_halves(params, stats[0], x, a_l, a_r)
            assert halves.shape == (6,)
            got = m.log_prob_halves(params, stats[0], xs, *(h[:rows].reshape(shape[:-1] + (2,)) for h in (a_l, a_r)))
            assert got.shape == shape[:-1]
            np.testing.assert_allclose(got.reshape(rows), halves[:rows], **TOL)



def test_network_shapes_initial_scale_and_defaults(ops):
    """Parameter shapes (toy-reach: obs 18, n = 4, h = 2; hidden (8,)); the initial actor is near zero
    (output scale 0.01, so π starts close to N(0, σ)), the critic is not; mirror's default weight is 0.1."""
    from symrl.methods import Mirror

    x = jnp.asarray(np.random.default_rng(12).normal(size=(64, 18)), jnp.float32)
    for name, out in (("ppo", 4), ("emlp", 4), ("sym", 2)):
        m = make_method(name, ops, actor_hidden=(8,), critic_hidden=(8,))
        p = m.init(jax.random.PRNGKey(0))
        assert p["actor"]["Dense_1"]["kernel"].shape == (8, out) and p["log_std"].shape == (out,)
        assert p["critic"]["Dense_1"]["kernel"].shape == (8, 1) and p["actor"]["Dense_0"]["kernel"].shape == (18, 8)
        np.testing.assert_array_equal(p["log_std"], 0.0)
        assert 1e-4 < float(jnp.abs(m.actor(p, x)).max()) < 0.05, name
        assert float(jnp.abs(m.critic(p, x)).max()) > 0.5, name
    assert Mirror(ops).mirror_coef == make_method("mirror", ops).mirror_coef == 0.1


def test_operators_are_frozen_and_hashed_by_identity(ops):
    """Jitted code closes over the operators: they cannot change, and hash and compare by identity (numpy
    fields have no value hash)."""
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        ops.obs_perm = np.arange(18)
    other = load_spec("toy-reach", warn=False).operators()
    assert len({ops: 1, other: 2}) == 2 and ops != other and ops == ops


def test_a_spec_without_the_one_hot_has_none_and_swap_onehot_is_the_identity(tmp_path):
    from pathlib import Path

    from symrl.symmetry import swap_onehot

    text = (Path(__file__).resolve().parents[1] / "data" / "central.toml").read_text()
    p = tmp_path / "central.toml"
    p.write_text(text.replace('mode = "symmetric"\n', 'mode = "symmetric"\nside_onehot = false\n', 1))
    with_onehot = load_spec(Path(__file__).resolve().parents[1] / "data" / "central.toml", warn=False).operators()
    ops = load_spec(p, warn=False).operators()
    assert ops.onehot is None and ops.obs_dim == with_onehot.obs_dim - 2
    s = jnp.arange(1.0, ops.obs_dim + 1)
    assert swap_onehot(s, ops) is s


@pytest.mark.parametrize("activation", ["elu", "relu", "tanh", "silu", None])
def test_mlp_against_numpy_and_its_initial_output_scale(activation):
    """flax Dense layers with the named activation (None: the default, ELU); the output layer's kernel is
    variance-scaling uniform with scale out_scale² over fan_avg: |w| ≤ sqrt(3 out_scale² / fan_avg)."""
    from symrl.methods import MLP

    act = {"elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0))), "relu": lambda x: np.maximum(x, 0),
           "tanh": np.tanh, "silu": lambda x: x / (1 + np.exp(-x))}[activation or "elu"]
    net = MLP((16,), 3, activation) if activation else MLP((16,), 3)
    x = np.random.default_rng(13).normal(size=(5, 6)).astype(np.float32)
    p = net.init(jax.random.PRNGKey(1), jnp.asarray(x))["params"]
    ref = act(x @ np.asarray(p["Dense_0"]["kernel"]) + np.asarray(p["Dense_0"]["bias"]))
    ref = ref @ np.asarray(p["Dense_1"]["kernel"]) + np.asarray(p["Dense_1"]["bias"])
    np.testing.assert_allclose(net.apply({"params": p}, jnp.asarray(x)), ref, rtol=1e-5, atol=1e-5)
    w = np.abs(np.asarray(p["Dense_1"]["kernel"]))
    limit = math.sqrt(3.0 / ((16 + 3) / 2))
    assert 0.5 * limit < w.max() <= limit
    small = MLP((16,), 3, out_scale=0.01).init(jax.random.PRNGKey(1), jnp.asarray(x))["params"]
    assert 0.5 * 0.01 * limit < np.abs(np.asarray(small["Dense_1"]["kernel"])).max() <= 0.01 * limit


def test_value_normaliser_and_gaussian_sampling():
    """The value normaliser has the moments of all the returns [T, B]; normalise and denormalise invert each
    other; a sample is mean + σ · N(0, 1) drawn from the key."""
    from symrl.methods import Gaussian
    from symrl.methods.networks import denormalize_value, normalize_value, update_value_stats

    r = np.random.default_rng(14).normal(3.0, 2.0, size=(6, 5))
    st = update_value_stats(init_value_stats(), jnp.asarray(r, jnp.float32))
    np.testing.assert_allclose(st.mean, [r.mean()], rtol=1e-5)
    np.testing.assert_allclose(st.std, [r.std()], rtol=1e-5)
    v = jnp.array([-1.0, 0.5, 4.0])
    np.testing.assert_allclose(normalize_value(st, v), (np.asarray(v) - r.mean()) / r.std(), rtol=1e-5)
    np.testing.assert_allclose(denormalize_value(st, v), np.asarray(v) * r.std() + r.mean(), rtol=1e-5)
    g = Gaussian(jnp.array([1.0, -2.0, 0.5]), jnp.array([0.0, np.log(2.0), np.log(0.5)]))
    key = jax.random.PRNGKey(5)
    z = np.asarray(jax.random.normal(key, (3,)))
    np.testing.assert_allclose(g.sample(key), [1.0 + z[0], -2.0 + 2.0 * z[1], 0.5 + 0.5 * z[2]], rtol=1e-6)


def test_method_defaults_and_the_fuse_mirror_switch(ops):
    """The default networks are rl_games' (64, 64) ELU MLPs; `fuse_mirror` is what was asked, auto meaning
    off on CPU (these tests' backend); a bad value is one line naming the choices."""
    m = make_method("ppo", ops)
    p = m.init(jax.random.PRNGKey(0))
    assert [p["actor"][f"Dense_{i}"]["kernel"].shape for i in range(3)] == [(18, 64), (64, 64), (64, 4)]
    assert [p["critic"][f"Dense_{i}"]["kernel"].shape for i in range(3)] == [(18, 64), (64, 64), (64, 1)]
    assert (m.activation, m.init_log_std, m.obs_clip) == ("elu", 0.0, 5.0)
    assert jax.default_backend() == "cpu"
    assert [make_method("sym", ops, fuse_mirror=f).fuse_mirror for f in ("on", "off", "auto")] == [True, False, False]
    with pytest.MonkeyPatch.context() as mp:  # auto is on for any other backend
        mp.setattr(jax, "default_backend", lambda: "gpu")
        assert [make_method("sym", ops, fuse_mirror=f).fuse_mirror for f in ("on", "off", "auto")] == [True, False,
                                                                                                      True]
    with pytest.raises(ValueError, match="^fuse_mirror: expected auto, on or off, got 'yes'$"):
        make_method("sym", ops, fuse_mirror="yes")
