"""The six methods over a group of several generators (docs/methods.md, "Groups of several generators").

On a K4 toy (four one-joint legs and a waist, two mirrors), with random parameters: equivariance of
`emlp`, `sym` and `marl` under all four elements, invariance of their critics and of `sym`'s coupled
ratio, and every group formula against numpy written from the equations with the group's operators as
literal index and sign arrays (never the code's own): the normaliser over the four images, `sym`'s
four parts, one clip on their product and V_G, `marl`'s four clips averaged, `aug`'s four copies,
`mirror`'s loss averaged over the three non-identity elements, `emlp`'s Reynolds average, the whole
PPO loss of each method. With one generator (toy-reach, and the central spec with a joint on the
symmetry plane) the group path gives today's numbers bit for bit, down to a short training. The
trainer runs on a K4 toy env, and `--group` restricts a run to a subgroup.

Tolerance: float32 networks of a few units against float64 numpy, rtol = atol = 1e-5 (as
tests/methods/test_core_values.py); the C2 comparisons are exact (`assert_array_equal`).
"""

from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from k4_toy import ACT, K4, OBS
from np_ref import clipped, near_the_policy, np_logp, np_loss_terms, np_mlp
from xla_options import XLA_DEFAULTS

from symrl.methods import Batch, make_method
from symrl.methods.group import group_mean, group_sum
from symrl.methods.losses import group_coupled_ratio, j_marl, j_marl_group, j_sym, j_sym_group
from symrl.methods.networks import init_obs_stats, init_value_stats, update_obs_stats, update_obs_stats_over_group
from symrl.symmetry import load_spec
from symrl.train.ppo import ppo_loss

TOL = dict(rtol=1e-5, atol=1e-5)
METHOD_NAMES = ["ppo", "aug", "emlp", "marl", "sym", "mirror"]
CENTRAL_SPEC = Path(__file__).resolve().parents[1] / "data" / "central.toml"

G = 4
D = [0, 4]  # the base policy's joints: L or L+R under both mirrors, fl and the waist (h = 2)
H = len(D)
OBS_DIM, ACT_DIM = 16, 5
OBS_CLIP = 5.0
CONFIG = SimpleNamespace(clip=0.2, normalize_value=True, value_coef=2.0, entropy_coef=0.03, bounds_coef=0.05,
                         bounds_soft=0.4)


def ms(x, e):
    perm, sign = OBS[e]
    return np.asarray(x, np.float64)[..., perm] * np.asarray(sign, np.float64)


def ma(a, e):
    perm, sign = ACT[e]
    return np.asarray(a, np.float64)[..., perm] * np.asarray(sign, np.float64)


def np_merge(parts):
    """a[j] = (1/c_j) Σ_{b,k: P_b[D_k] = j} F_b[D_k] parts[b, k]: the equation, from the literal M_a(g_b)."""
    out = np.zeros(parts.shape[:-2] + (ACT_DIM,))
    count = np.zeros(ACT_DIM)
    for b in range(G):
        perm, sign = ACT[b]
        for k, j in enumerate(D):
            out[..., perm[j]] += sign[j] * parts[..., b, k]
            count[perm[j]] += 1
    return out / count




@pytest.fixture(scope="module")
def k4_spec(tmp_path_factory):
    p = tmp_path_factory.mktemp("k4") / "k4-toy.toml"
    p.write_text(K4)
    return load_spec(p, warn=False)


@pytest.fixture(scope="module")
def k4(k4_spec):
    return k4_spec.operators()


@pytest.fixture(scope="module")
def stats():
    """An observation normaliser invariant under the four elements (as trained), away from the identity,
    made in numpy, and a value normaliser."""
    rng = np.random.default_rng(7)
    mean0, std0 = rng.normal(size=OBS_DIM), rng.uniform(0.5, 2.0, OBS_DIM)
    mean = sum(ms(mean0, e) for e in range(G)) / G
    std = sum(std0[OBS[e][0]] for e in range(G)) / G
    obs = init_obs_stats(OBS_DIM).replace(mean=jnp.asarray(mean, jnp.float32), std=jnp.asarray(std, jnp.float32))
    value = init_value_stats().replace(mean=jnp.asarray([0.7], jnp.float32), std=jnp.asarray([1.9], jnp.float32))
    return obs, value


def _method(name, ops, seed=0, scale=40.0, fuse="off"):
    m = make_method(name, ops, actor_hidden=(8,), critic_hidden=(8,), fuse_mirror=fuse)
    k_p, k_ls = jax.random.split(jax.random.PRNGKey(seed))
    params = m.init(k_p)
    # an actor far from its near-zero initial output, a random log-std (so its symmetrisation matters)
    params["actor"] = jax.tree_util.tree_map(lambda x: scale * x, params["actor"])
    params["log_std"] = 0.4 * jax.random.normal(k_ls, params["log_std"].shape)
    return m, params


def _obs(n=16, seed=3):
    return jnp.asarray(2.0 * np.random.default_rng(seed).normal(size=(n, OBS_DIM)), jnp.float32)


def _np_norm(obs_stats, x):
    mean, std = np.asarray(obs_stats.mean, np.float64), np.asarray(obs_stats.std, np.float64)
    return np.clip((np.asarray(x, np.float64) - mean) / std, -OBS_CLIP, OBS_CLIP)


def _np_policy(name, params, obs_stats, obs):
    """(mean, log_std) of the method's sample over K4 in numpy."""
    def f(x):
        return np_mlp(params["actor"], _np_norm(obs_stats, x))

    ls = np.asarray(params["log_std"], np.float64)
    if name in ("sym", "marl"):  # the base policy at M_s(g_b) s for every b, one log-std per part
        return np.concatenate([f(ms(obs, b)) for b in range(G)], -1), np.tile(ls, G)
    if name == "emlp":  # the Reynolds average over the four elements
        return (sum(ma(f(ms(obs, b)), b) for b in range(G)) / G, sum(ls[ACT[b][0]] for b in range(G)) / G)
    return f(obs), ls


def _np_value(name, params, obs_stats, obs):
    def v(x):
        return np_mlp(params["critic"], _np_norm(obs_stats, x))[..., 0]

    if name in ("sym", "marl", "emlp"):
        return sum(v(ms(obs, b)) for b in range(G)) / G
    return v(obs)


def _np_logp_parts(name, mean, log_std, sample):
    if name in ("sym", "marl"):
        return np.stack([np_logp(sample[:, b * H:(b + 1) * H], mean[:, b * H:(b + 1) * H], log_std[b * H:(b + 1) * H])
                         for b in range(G)], -1)
    return np_logp(sample, mean, log_std)[:, None]


def _permute_parts(sample, c):
    """The virtual samples at M_s(g_c) s of the same action: part b there is part b ⊕ c at s."""
    parts = np.asarray(sample).reshape(sample.shape[:-1] + (G, H))
    return parts[..., [b ^ c for b in range(G)], :].reshape(sample.shape)


def _transform_sample(name, sample, c):
    return _permute_parts(sample, c) if name in ("sym", "marl") else ma(sample, c)


# --- the operators the references use ---------------------------------------------------------------

def test_the_literal_arrays_are_the_groups_operators(k4):
    assert k4.group_size == G and k4.obs_dim == OBS_DIM and list(k4.left) == D
    for e in range(G):
        np.testing.assert_array_equal(k4.group_act_perm[e], ACT[e][0])
        np.testing.assert_array_equal(k4.group_act_sign[e], ACT[e][1])
        np.testing.assert_array_equal(k4.group_obs_perm[e], OBS[e][0])
        np.testing.assert_array_equal(k4.group_obs_sign[e], OBS[e][1])


def test_group_sum_is_pairwise_and_exactly_invariant_under_xor():
    """(t₀ + t₁) + (t₂ + t₃): the order that makes b ↦ b ⊕ c leave the float32 sum unchanged bit for bit,
    where the sum left to right does not."""
    rng = np.random.default_rng(0)
    t = (rng.normal(size=(G, 4096)) * np.array([1.0, 1e4, 1e-3, 3.0])[:, None]).astype(np.float32)
    np.testing.assert_array_equal(group_sum(list(t)), (t[0] + t[1]) + (t[2] + t[3]))
    np.testing.assert_array_equal(group_mean(list(t)), ((t[0] + t[1]) + (t[2] + t[3])) * np.float32(0.25))
    moved = 0
    for c in range(1, G):
        np.testing.assert_array_equal(group_sum([t[b ^ c] for b in range(G)]), group_sum(list(t)))
        moved += int(np.sum(((t[c] + t[1 ^ c]) + t[2 ^ c]) + t[3 ^ c] != ((t[0] + t[1]) + t[2]) + t[3]))
    assert moved > 0  # left to right, the permuted sums do differ somewhere
    with pytest.raises(ValueError, match="2\\^k"):
        group_sum(list(t[:3]))


# --- the normaliser -----------------------------------------------------------------------------------

def test_the_normaliser_has_the_moments_of_all_four_images_and_is_invariant_exactly(k4):
    rng = np.random.default_rng(5)
    x1 = rng.normal(size=(40, OBS_DIM)) * np.linspace(0.3, 3.0, OBS_DIM) + rng.uniform(-2, 2, OBS_DIM)
    x2 = rng.normal(size=(24, OBS_DIM)) * 2.0 + 1.0
    s = update_obs_stats(update_obs_stats(init_obs_stats(OBS_DIM), jnp.asarray(x1.reshape(8, 5, OBS_DIM), jnp.float32),
                                          k4), jnp.asarray(x2, jnp.float32), k4)
    images = np.concatenate([ms(x, e) for x in (x1, x2) for e in range(G)])
    np.testing.assert_allclose(s.mean, images.mean(0), **TOL)
    np.testing.assert_allclose(s.std, images.std(0), **TOL)
    assert int(np.asarray(s.count)) == G * (40 + 24)
    assert float(jnp.max(jnp.abs(s.mean))) > 0.1
    mean, std = np.asarray(s.mean), np.asarray(s.std)
    for e in range(G):  # exactly: normalize(M_s(g) s) = M_s(g) normalize(s)
        perm, sign = OBS[e]
        np.testing.assert_array_equal(mean[perm] * np.asarray(sign, np.float32), mean, err_msg=e)
        np.testing.assert_array_equal(std[perm], std, err_msg=e)
        np.testing.assert_array_equal(np.asarray(s.summed_variance)[perm], np.asarray(s.summed_variance))
    # the one mirror's normaliser only is not invariant under front-hind: the test can fail
    one = update_obs_stats(init_obs_stats(OBS_DIM), jnp.asarray(x1, jnp.float32), _one_mirror(k4))
    assert np.max(np.abs(np.asarray(one.mean)[OBS[2][0]] * np.asarray(OBS[2][1]) - np.asarray(one.mean))) > 1e-2


def _one_mirror(k4):
    """The K4 toy's operators with the second generator dropped (|G| = 2: the left-right mirror alone)."""
    import dataclasses

    return dataclasses.replace(k4, generators=k4.generators[:1], group_obs_perm=k4.group_obs_perm[:2],
                               group_obs_sign=k4.group_obs_sign[:2])


# --- equivariance over all four elements ---------------------------------------------------------------

@pytest.mark.parametrize("fuse", ["off", "on"])
@pytest.mark.parametrize("name", ["sym", "marl", "emlp"])
def test_policy_critic_and_action_are_equivariant_under_every_element(name, fuse, k4, stats):
    """π(M_a(g) a | M_s(g) s) = π(a | s), a(M_s(g) s) = M_a(g) a(s) and V(M_s(g) s) = V(s) for g ∈ K4."""
    m, params = _method(name, k4, fuse=fuse)
    obs = _obs()
    dist = m.policy(params, stats[0], obs)
    sample = np.asarray(dist.sample(jax.random.PRNGKey(7)))
    lp = np.asarray(m.log_prob(dist, jnp.asarray(sample)))
    a = np.asarray(m.env_action(dist.mean))
    v = np.asarray(m.value(params, stats[0], obs))
    for c in range(1, G):
        obs_c = jnp.asarray(ms(obs, c), jnp.float32)
        dist_c = m.policy(params, stats[0], obs_c)
        lp_c = np.asarray(m.log_prob(dist_c, jnp.asarray(_transform_sample(name, sample, c), jnp.float32)))
        np.testing.assert_allclose(lp_c.sum(-1), lp.sum(-1), **TOL, err_msg=c)
        if name != "emlp":  # the element permutes the parts: b at M_s(g_c) s is b ⊕ c at s
            np.testing.assert_allclose(lp_c, lp[:, [b ^ c for b in range(G)]], **TOL, err_msg=c)
        np.testing.assert_allclose(m.env_action(dist_c.mean), ma(a, c), **TOL, err_msg=c)
        np.testing.assert_allclose(m.value(params, stats[0], obs_c), v, **TOL, err_msg=c)
    assert np.abs(a).max() > 0.1
    if name == "emlp":
        ls = np.asarray(m.symmetric_log_std(params))
        for c in range(G):
            np.testing.assert_array_equal(ls[ACT[c][0]], ls)


def test_ppo_is_not_equivariant_under_the_group(k4, stats):
    """Control: the plain policy breaks the identity by O(1) under each element, so the test above can fail."""
    m, params = _method("ppo", k4)
    obs = _obs()
    mean = np.asarray(m.policy(params, stats[0], obs).mean)
    for c in range(1, G):
        mean_c = np.asarray(m.policy(params, stats[0], jnp.asarray(ms(obs, c), jnp.float32)).mean)
        assert np.max(np.abs(mean_c - ma(mean, c))) > 0.1, c


@pytest.mark.parametrize("name", ["sym", "marl"])
def test_coupled_ratio_is_invariant_and_the_product_of_four(name, k4, stats):
    """ρ_G(M_s(g) s, M_a(g) a) = ρ_G(s, a) and ρ_G = Π_b ρ_b, for two random parameter sets."""
    m, old = _method(name, k4, seed=0, scale=3.0)
    _, other = _method(name, k4, seed=1, scale=3.0)
    new = jax.tree_util.tree_map(lambda a, b: 0.8 * a + 0.2 * b, old, other)  # ratios of order 1
    obs = _obs()
    sample = np.asarray(m.policy(old, stats[0], obs).sample(jax.random.PRNGKey(5)))

    def parts(o, a):
        o, a = jnp.asarray(o, jnp.float32), jnp.asarray(a, jnp.float32)
        return m.log_prob(m.policy(new, stats[0], o), a), m.log_prob(m.policy(old, stats[0], o), a)

    lp_new, lp_old = parts(obs, sample)
    rho = np.asarray(group_coupled_ratio(lp_new, lp_old))
    np.testing.assert_allclose(rho, np.prod(np.exp(np.asarray(lp_new, np.float64) - np.asarray(lp_old)), -1),
                               rtol=1e-5)
    assert np.std(np.log(rho)) > 0.1
    for c in range(1, G):
        new_c, old_c = parts(ms(obs, c), _permute_parts(sample, c))
        np.testing.assert_allclose(group_coupled_ratio(new_c, old_c), rho, rtol=1e-4, err_msg=c)


def test_log_prob_of_a_physical_action_over_the_group(k4, stats):
    """`log_prob_action`: Σ_b log π̂(F_b(D) a[P_b(D)] | M_s(g_b) s) (numpy), invariant under every element;
    merging the virtual sample gives the action back."""
    m, params = _method("sym", k4)
    obs = _obs()
    a = np.random.default_rng(8).normal(size=(16, ACT_DIM))
    lp = np.asarray(m.log_prob_action(params, stats[0], obs, jnp.asarray(a, jnp.float32)))
    ls = np.asarray(params["log_std"], np.float64)
    ref = sum(np_logp(ma(a, b)[:, D], np_mlp(params["actor"], _np_norm(stats[0], ms(obs, b))), ls) for b in range(G))
    np.testing.assert_allclose(lp, ref, **TOL)
    np.testing.assert_allclose(m.env_action(m.virtual_sample(jnp.asarray(a, jnp.float32))), a, **TOL)
    for c in range(1, G):
        lp_c = m.log_prob_action(params, stats[0], jnp.asarray(ms(obs, c), jnp.float32), jnp.asarray(ma(a, c)))
        np.testing.assert_allclose(lp_c, lp, **TOL, err_msg=c)


# --- each formula against numpy ------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["sym", "marl", "emlp", "ppo"])
def test_policy_value_and_parts_against_numpy(name, k4, stats):
    """sym/marl: π̂ at the four transformed states, one log-std per part, four log-prob parts, V_G;
    emlp: the Reynolds average of mean, log-std and critic; ppo: plain."""
    m, params = _method(name, k4)
    x = np.asarray(_obs(), np.float64)
    dist = m.policy(params, stats[0], jnp.asarray(x, jnp.float32))
    mean, ls = _np_policy(name, params, stats[0], x)
    np.testing.assert_allclose(dist.mean, mean, **TOL)
    np.testing.assert_allclose(jnp.broadcast_to(dist.log_std, dist.mean.shape), np.broadcast_to(ls, mean.shape),
                               **TOL)
    np.testing.assert_allclose(m.value(params, stats[0], jnp.asarray(x, jnp.float32)),
                               _np_value(name, params, stats[0], x), **TOL)
    # about the float32 mean (checked above): large means would leave float32 rounding in x - μ
    sample = np.asarray(dist.mean, np.float64) + 0.5
    np.testing.assert_allclose(m.log_prob(dist, jnp.asarray(sample, jnp.float32)),
                               _np_logp_parts(name, np.asarray(dist.mean, np.float64), ls, sample), **TOL)
    assert (m.num_parts, m.sample_dim) == ((G, G * H) if name in ("sym", "marl") else (1, ACT_DIM))


def test_sym_env_action_is_the_mean_of_each_joints_copies(k4):
    m, _ = _method("sym", k4)
    s = np.random.default_rng(4).normal(size=(6, G * H)).astype(np.float32)
    np.testing.assert_allclose(m.env_action(jnp.asarray(s)), np_merge(s.reshape(6, G, H).astype(np.float64)), **TOL)


RNG = np.random.default_rng(0)
LOGP, OLD = (RNG.normal(size=(32, G)) * 0.3 for _ in range(2))
ADV = RNG.normal(size=32)
EPS = 0.2


def test_j_sym_group_is_one_clip_on_the_product_of_four_ratios():
    rho = np.prod([np.exp(LOGP[:, b]) / np.exp(OLD[:, b]) for b in range(G)], axis=0)
    np.testing.assert_allclose(j_sym_group(LOGP, OLD, ADV, EPS), clipped(rho, ADV, EPS), rtol=1e-5)
    assert np.mean(np.abs(rho - 1) > EPS) > 0.2  # the clip is taken


def test_j_marl_group_averages_four_clips():
    expected = np.mean([clipped(np.exp(LOGP[:, b] - OLD[:, b]), ADV, EPS) for b in range(G)], axis=0)
    np.testing.assert_allclose(j_marl_group(LOGP, OLD, ADV, EPS), expected, rtol=1e-5)
    assert np.max(np.abs(expected - np.asarray(j_sym_group(LOGP, OLD, ADV, EPS)))) > 1e-3


def _batch(name, n=12, seed=1):
    rng = np.random.default_rng(seed)
    d = G * H if name in ("sym", "marl") else ACT_DIM
    k = G if name in ("sym", "marl") else 1
    f32 = np.float32
    return Batch(
        obs=jnp.asarray(2.0 * rng.normal(size=(n, OBS_DIM)), f32),
        sample=jnp.asarray(1.5 * rng.normal(size=(n, d)), f32),
        old_logp=jnp.asarray(rng.normal(-4.0, 1.5, size=(n, k)), f32),
        old_mean=jnp.asarray(rng.normal(size=(n, d)), f32), old_log_std=jnp.asarray(rng.normal(0, 0.3, (n, d)), f32),
        advantage=jnp.asarray(rng.normal(size=n), f32), returns=jnp.asarray(3.0 * rng.normal(size=n), f32),
        old_value=jnp.asarray(3.0 * rng.normal(size=n), f32),
    )


def test_aug_minibatch_is_four_copies_in_element_order(k4):
    m, _ = _method("aug", k4)
    b = _batch("aug", n=6)
    out = m.augment(b)
    assert out.obs.shape == (G * 6, OBS_DIM)
    for e in range(G):
        rows = slice(6 * e, 6 * (e + 1))
        np.testing.assert_array_equal(out.obs[rows], ms(b.obs, e).astype(np.float32))
        np.testing.assert_array_equal(out.sample[rows], ma(b.sample, e).astype(np.float32))
        np.testing.assert_array_equal(out.old_mean[rows], ma(b.old_mean, e).astype(np.float32))
        np.testing.assert_array_equal(out.old_log_std[rows], np.asarray(b.old_log_std)[:, ACT[e][0]])
        for field in ("advantage", "returns", "old_value", "old_logp"):  # copied, as rsl_rl does
            np.testing.assert_array_equal(getattr(out, field)[rows], getattr(b, field))


def test_mirror_loss_averages_the_three_elements_and_holds_its_target_fixed(k4, stats):
    m, params = _method("mirror", k4)
    x = np.asarray(_obs(), np.float64)
    f = lambda o: np_mlp(params["actor"], _np_norm(stats[0], o))  # noqa: E731
    expected = np.mean([np.mean((f(ms(x, b)) - ma(f(x), b)) ** 2) for b in range(1, G)])
    assert expected > 1e-2
    np.testing.assert_allclose(m.mirror_loss(params, stats[0], jnp.asarray(x, jnp.float32)), expected, **TOL)
    targets = [jnp.asarray(ma(f(x), b), jnp.float32) for b in range(1, G)]

    def fixed(p):  # the same squared errors to constant targets
        return sum(jnp.mean(jnp.square(m.policy(p, stats[0], jnp.asarray(ms(x, b), jnp.float32)).mean - t))
                   for b, t in zip(range(1, G), targets)) / (G - 1)

    obs = jnp.asarray(x, jnp.float32)
    for g, r in zip(jax.tree_util.tree_leaves(jax.grad(m.mirror_loss)(params, stats[0], obs)),
                    jax.tree_util.tree_leaves(jax.grad(fixed)(params))):
        np.testing.assert_allclose(g, r, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("name", METHOD_NAMES)
def test_symmetry_error_averages_the_non_identity_elements(name, k4, stats):
    m, params = _method(name, k4)
    obs = _obs()
    mu = np.asarray(m.action_mean(params, stats[0], obs), np.float64)
    want = np.mean([np.mean(np.linalg.norm(np.asarray(m.action_mean(params, stats[0], jnp.asarray(ms(obs, b),
                                                                                                   jnp.float32)))
                                           - ma(mu, b), axis=-1)) for b in range(1, G)])
    err = float(m.symmetry_error(params, stats[0], obs))
    np.testing.assert_allclose(err, want, rtol=1e-5, atol=1e-6)
    if name in ("sym", "marl", "emlp"):
        assert err < 1e-5
    else:
        assert err > 1e-2


def np_ppo_loss(name, params, obs_stats, value_stats, b, c=CONFIG, mirror_coef=0.1):
    """rl_games' loss over K4 written out (tests/methods/test_core_values.py's, with four elements)."""
    b = {k: np.asarray(getattr(b, k), np.float64) for k in ("obs", "sample", "old_logp", "old_mean", "old_log_std",
                                                            "advantage", "returns", "old_value")}
    n = b["obs"].shape[0]
    if name == "aug":  # four copies (M_s(g_e) s, M_a(g_e) a), everything else copied
        b = {k: np.concatenate([ms(v, e) if k == "obs" else ma(v, e) if k in ("sample", "old_mean")
                                else v[:, ACT[e][0]] if k == "old_log_std" else v for e in range(G)])
             for k, v in b.items()}
    mean, ls = _np_policy(name, params, obs_stats, b["obs"])
    logp = _np_logp_parts(name, mean, ls, b["sample"])
    rho = np.exp(logp - b["old_logp"])
    adv = b["advantage"]
    if name == "sym":
        j = clipped(np.prod(rho, -1), adv, c.clip)
    elif name == "marl":
        j = np.mean([clipped(rho[:, i], adv, c.clip) for i in range(G)], axis=0)
    else:
        j = clipped(rho[:, 0], adv, c.clip)
    v = _np_value(name, params, obs_stats, b["obs"])
    extra = 0.0
    if name == "mirror":
        on_s = _np_policy("ppo", params, obs_stats, b["obs"])[0]
        extra = mirror_coef * np.mean([np.mean((_np_policy("ppo", params, obs_stats, ms(b["obs"], e))[0]
                                                - ma(on_s, e)) ** 2) for e in range(1, G)])
    return np_loss_terms(j, v, mean, ls, rho, b, n, value_stats, c, extra)


@pytest.mark.parametrize("name", METHOD_NAMES)
def test_ppo_loss_over_the_group_matches_numpy(name, k4, stats):
    m, params = _method(name, k4)
    b = _batch(name)
    mean, ls = _np_policy(name, params, stats[0], np.asarray(b.obs, np.float64))
    b = near_the_policy(b, mean, ls, lambda x: _np_logp_parts(name, mean, ls, x))
    ref = np_ppo_loss(name, params, *stats, b)
    assert 0.05 < ref["clip_frac"] < 0.95 and np.isfinite(ref["loss"])
    loss, aux = jax.jit(lambda p, bb: ppo_loss(p, m, CONFIG, *stats, bb))(params, b)
    np.testing.assert_allclose(loss, ref["loss"], **TOL)
    for field in ("policy_loss", "value_loss", "entropy", "bounds_loss", "extra_loss", "kl", "clip_frac"):
        np.testing.assert_allclose(getattr(aux, field), ref[field], **TOL, err_msg=field)


# --- one generator: the group path gives today's numbers, bit for bit ------------------------------------

@pytest.fixture(scope="module", params=["toy-reach", "central"])
def c2(request):
    return load_spec(CENTRAL_SPEC if request.param == "central" else "toy-reach", warn=False).operators()


def _c2_stats(ops):
    rng = np.random.default_rng(9)
    data = jnp.asarray(rng.normal(size=(256, ops.obs_dim)) * np.linspace(0.2, 2.0, ops.obs_dim) + 0.5, jnp.float32)
    return update_obs_stats(init_obs_stats(ops.obs_dim), data, ops)


def _pair(name, ops, fuse):
    today, params = _method(name, ops, fuse=fuse, scale=10.0)
    group, _ = _method(name, ops, fuse=fuse, scale=10.0)
    group.group_path = True
    assert not today.group_path and ops.group_size == 2
    return today, group, params


def _equal_trees(a, b, what):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=what)


@pytest.mark.parametrize("fuse", ["off", "on"])
@pytest.mark.parametrize("name", METHOD_NAMES)
def test_with_one_generator_the_group_path_gives_todays_numbers(name, fuse, c2):
    today, group, params = _pair(name, c2, fuse)
    stats = _c2_stats(c2)
    obs = jnp.asarray(2.0 * np.random.default_rng(3).normal(size=(24, c2.obs_dim)), jnp.float32)
    d_t, d_g = today.policy(params, stats, obs), group.policy(params, stats, obs)
    _equal_trees(d_t, d_g, "policy")
    sample = d_t.sample(jax.random.PRNGKey(1))
    lp = today.log_prob(d_t, sample)
    _equal_trees(lp, group.log_prob(d_g, sample), "log_prob")
    _equal_trees(today.value(params, stats, obs), group.value(params, stats, obs), "value")
    _equal_trees(today.env_action(sample), group.env_action(sample), "env_action")
    _equal_trees(today.symmetry_error(params, stats, obs), group.symmetry_error(params, stats, obs), "symmetry_error")
    old = lp + 0.3 * jax.random.normal(jax.random.PRNGKey(2), lp.shape)
    adv = jax.random.normal(jax.random.PRNGKey(3), lp.shape[:1])
    _equal_trees(today.objective(lp, old, adv, 0.2), group.objective(lp, old, adv, 0.2), "objective")
    batch = Batch(obs=obs, sample=sample, old_logp=old, old_mean=d_t.mean + 0.1,
                  old_log_std=jnp.broadcast_to(d_t.log_std, d_t.mean.shape), advantage=adv,
                  returns=jnp.linspace(-1.0, 1.0, 24), old_value=jnp.zeros(24))
    _equal_trees(today.augment(batch), group.augment(batch), "augment")
    _equal_trees(today.extra_loss(params, stats, batch), group.extra_loss(params, stats, batch), "extra_loss")
    fn = lambda x: 1.0 * x  # noqa: E731
    _equal_trees(today.on_both(fn, stats, obs), group.on_group(fn, stats, obs), "on_group")
    # the whole loss and its gradient, jitted as the trainer runs them
    values = init_value_stats()

    def grad(m):
        return jax.jit(jax.value_and_grad(lambda p: ppo_loss(p, m, CONFIG, stats, values, batch)[0]))(params)
    _equal_trees(grad(today), grad(group), "ppo_loss and its gradient")
    if name == "sym":
        a = jnp.asarray(np.random.default_rng(4).normal(size=(24, c2.act_dim)), jnp.float32)
        halves = today.log_prob_halves(params, stats, obs, a[..., c2.left], a[..., c2.right])
        _equal_trees(halves, today.log_prob_action(params, stats, obs, a), "log_prob_action")
        _equal_trees(halves, group.log_prob_action(params, stats, obs, a), "log_prob_action, group path")


def test_with_one_generator_the_losses_and_the_normaliser_give_todays_numbers(c2):
    l, o = (jnp.asarray(RNG.normal(size=(32, 2)) * 0.5, jnp.float32) for _ in range(2))
    a = jnp.asarray(ADV, jnp.float32)
    _equal_trees(j_sym(l[:, 0], l[:, 1], o[:, 0], o[:, 1], a, 0.2), j_sym_group(l, o, a, 0.2), "j_sym")
    _equal_trees(j_marl(l[:, 0], l[:, 1], o[:, 0], o[:, 1], a, 0.2), j_marl_group(l, o, a, 0.2), "j_marl")
    x = jnp.asarray(np.random.default_rng(5).normal(size=(8, 5, c2.obs_dim)) * 2.0 + 1.0, jnp.float32)
    s0 = _c2_stats(c2)
    _equal_trees(update_obs_stats(s0, x, c2), update_obs_stats_over_group(s0, x, c2), "update_obs_stats")


def test_with_one_generator_training_on_the_group_path_gives_todays_parameters(monkeypatch):
    """Two iterations of `sym` on toy-reach, every method call and the normaliser on the group path: the
    same parameters, normaliser and metrics, bit for bit, as today's code."""
    import symrl.envs as envs
    import symrl.train.trainer as trainer_module
    import toy_small  # tests/helpers/, on sys.path by conftest.py
    from symrl.train.config import TrainConfig
    from symrl.train.trainer import Trainer, make_train

    env = envs.load("toy-reach")
    config = TrainConfig.from_spec(env.spec, {**toy_small.SMALL, "method": "sym", "iterations": 2})
    today = make_train(config, env)
    # compiled at XLA's defaults (unoptimised, the two programs differ in their last bits); traced before the
    # normaliser is patched below
    s_t, m_t = jax.jit(today._train_impl, compiler_options=XLA_DEFAULTS)(jax.random.PRNGKey(0))
    method = make_method("sym", today.ops, actor_hidden=config.actor_hidden, critic_hidden=config.critic_hidden,
                         activation=config.activation, init_log_std=config.init_log_std, obs_clip=config.obs_clip,
                         fuse_mirror=config.fuse_mirror)
    method.group_path = True
    monkeypatch.setattr(trainer_module, "update_obs_stats",
                        lambda s, x, ops: update_obs_stats(s, x, None) if ops is None
                        else update_obs_stats_over_group(s, x, ops))
    group = Trainer(config, env, env.spec, method)
    s_g, m_g = jax.jit(group._train_impl, compiler_options=XLA_DEFAULTS)(jax.random.PRNGKey(0))
    _equal_trees((s_t.params, s_t.obs_stats, s_t.value_stats), (s_g.params, s_g.obs_stats, s_g.value_stats), "state")
    _equal_trees(m_t, m_g, "metrics")
    assert float(jnp.max(jnp.abs(s_t.obs_stats.mean))) > 0  # the normaliser was updated
