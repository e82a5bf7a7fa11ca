"""symrl.envs: the registry, the brax interface, and the toy reachers' symmetry (exact)."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env

import symrl.envs as envs
from symrl.symmetry import load_spec, mirror_act, mirror_obs, standalone_text, swap_onehot

B = 256


def test_registry_names_and_unknown_name():
    assert {"toy-reach", "toy-reach-asym"} <= set(envs.names())
    with pytest.raises(envs.UnknownEnvError) as e:
        envs.load("no-such-task")
    msg = str(e.value)
    assert "no-such-task" in msg and "toy-reach" in msg and "\n" not in msg


def test_env_overrides_and_bad_override():
    env = envs.load("toy-reach", episode_length=20, base_offset=0.7)
    assert env.episode_length == 20 and env.params.base_offset == 0.7
    with pytest.raises(envs.EnvParamError, match="no_such_param"):
        envs.load("toy-reach", no_such_param=1)
    with pytest.raises(envs.EnvParamError, match="episode_length"):
        envs.load("toy-reach", episode_length=2.5)


@pytest.mark.parametrize("name", envs.names())
def test_every_registered_env_matches_its_spec(name):
    """Registry-wide contract (no compilation): a brax Env tied to its spec, with the spec's sizes."""
    env = envs.load(name)
    assert isinstance(env, Env) and env.spec_name == name
    spec = load_spec(name)
    assert env.spec.path == spec.path
    assert env.observation_size == spec.obs_dim and env.action_size == spec.act_dim
    assert env.episode_length > 0 and callable(env.mirror_state)


@pytest.mark.parametrize("name", [n for n in envs.names() if n.startswith("toy-")])
def test_toy_envs_reset_step_and_mirror(name):
    """(The MJX envs' dynamics are tested in tests/envs/test_mjx_envs.py.)"""
    env = envs.load(name)
    spec = env.spec
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    s2 = jax.jit(env.step)(s, jnp.zeros(env.action_size))
    assert s.obs.shape == (spec.obs_dim,) and s2.reward.shape == () and s2.done.shape == ()
    assert np.all(np.isfinite(s2.obs))
    np.testing.assert_array_equal(s.obs[-2:], [1.0, 0.0])  # the §2.5 one-hot, appended by the env
    assert jax.jit(env.mirror_state)(s).obs.shape == s.obs.shape


def test_toy_env_reads_its_env_table():
    env = envs.load("toy-reach-asym")
    assert env.episode_length == env.spec.env["episode_length"]
    assert env.params.left_angle_min == env.spec.env["left_angle_min"]
    assert env.backend == "jax"


def _rollout_pairs(env, steps=60, seed=0):
    """Random batched states and actions along a rollout (actions beyond ±1 test the clipping)."""
    reset, step, mirror = jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.step)), jax.jit(jax.vmap(env.mirror_state))
    key = jax.random.PRNGKey(seed)
    s = reset(jax.random.split(key, B))
    for t in range(steps):
        a = jax.random.uniform(jax.random.fold_in(key, t), (B, env.action_size), minval=-1.5, maxval=1.5)
        yield s, a, step, mirror
        s = step(s, a)


def test_toy_reach_mirror_is_exact():
    """obs(g·x) = M_s(obs(x)) (bitwise, up to the one-hot, which M_s swaps but a physical state always
    shows as (1, 0)); step(g·x, M_a a) = g·step(x, a); reward(g·x, M_a a) = reward(x, a)."""
    env = envs.load("toy-reach")
    ops = env.spec.operators()
    for s, a, step, mirror in _rollout_pairs(env):
        m = mirror(s)
        np.testing.assert_array_equal(m.obs, swap_onehot(mirror_obs(s.obs, ops), ops))
        np.testing.assert_array_equal(mirror_obs(s.obs, ops)[:, -2:], np.tile([0.0, 1.0], (B, 1)))
        nxt, nxt_m = step(s, a), step(m, mirror_act(a, ops))
        np.testing.assert_array_equal(nxt_m.reward, nxt.reward)
        np.testing.assert_array_equal(nxt_m.obs, mirror(nxt).obs)


def test_toy_reach_initial_distribution_is_mirror_invariant():
    """p0(M_s s) = p0(s): the mirrored reset states have the same statistics (8σ of a 4096-sample mean)."""
    env = envs.load("toy-reach")
    ops = env.spec.operators()
    obs = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), 4096)).obs[:, :-2]
    mirrored = mirror_obs(jnp.pad(obs, ((0, 0), (0, 2))), ops)[:, :-2]
    tol = 8 * obs.std(0) / np.sqrt(len(obs)) + 1e-6
    assert np.all(np.abs(obs.mean(0) - mirrored.mean(0)) < tol)


def test_toy_reach_asym_targets_are_asymmetric_and_do_not_permute():
    env = envs.load("toy-reach-asym")
    spec = env.spec
    ops = spec.operators()
    assert spec.mode == "asymmetric"
    tl, tr = spec.block_slice("target_l"), spec.block_slice("target_r")
    # eq. 9: each extrinsic target block maps to itself (flip only)
    np.testing.assert_array_equal(ops.obs_perm[tl], np.arange(tl.start, tl.stop))
    np.testing.assert_array_equal(ops.obs_sign[tl], [1.0, -1.0])
    obs = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(2), 1024)).obs
    assert np.all(obs[:, tl.start] <= 1e-6) and np.all(obs[:, tr.start] >= -1e-6)  # left behind, right in front
    # the arms are still mirror images: the intrinsic part of M_s matches the physics exactly
    intr = np.concatenate([np.r_[spec.block_slice(b.name)] for b in spec.obs if b.kind == "intrinsic"])
    s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(3), 64))
    m = jax.jit(jax.vmap(env.mirror_state))(s)
    np.testing.assert_array_equal(m.obs[:, intr], mirror_obs(s.obs, ops)[:, intr])


def test_scripted_reacher_beats_random_actions():
    """The reference points of the learning test's threshold (tests/train/test_train.py)."""
    env = envs.load("toy-reach")

    def episode_return(policy, key):
        s = jax.vmap(env.reset)(jax.random.split(key, 128))

        def body(c, k):
            s, ret = c
            s = jax.vmap(env.step)(s, policy(s, k))
            return (s, ret + s.reward), None

        (s, ret), _ = jax.lax.scan(body, (s, jnp.zeros(128)), jax.random.split(key, env.episode_length))
        return ret.mean()

    scripted = jax.jit(lambda k: episode_return(lambda s, _: jax.vmap(env.scripted_action)(s), k))(
        jax.random.PRNGKey(0))
    rand = jax.jit(lambda k: episode_return(lambda s, k: jax.random.uniform(k, (128, 4), minval=-1, maxval=1), k))(
        jax.random.PRNGKey(0))
    assert scripted > 20.0 and rand < -60.0


@pytest.mark.slow
def test_brax_ppo_runs_on_toy_reach():
    """brax's own PPO trains on our env unchanged (the env is a plain brax `Env`), through
    `symrl.interop.brax` on the installed jax."""
    from symrl.interop.brax import train_ppo

    steps = []
    _, params, metrics = train_ppo("toy-reach", num_timesteps=8192, num_evals=2, num_eval_envs=16,
                                   overrides={"num_envs": 16, "unroll_length": 8, "num_minibatches": 4,
                                              "num_epochs": 1},
                                   progress_fn=lambda step, m: steps.append(step))
    assert np.isfinite(metrics["eval/episode_reward"]) and steps[-1] >= 8192
    assert not hasattr(jax, "device_put_replicated") or jax.__version_info__ < (0, 5)  # the shim is gone again


def test_a_task_of_your_own_registers_with_its_spec_file(tmp_path):
    """`register` + `spec_path`: an env class and spec outside tasks/ load like a shipped task."""
    import symrl.envs as envs
    from symrl.envs.toy import ToyReach
    from symrl.symmetry import load_spec

    text = standalone_text(envs.load("toy-reach").spec.path).replace('name = "toy-reach"', 'name = "my-reach"', 1)
    (tmp_path / "my-reach.toml").write_text(text)

    class MyReach(ToyReach):
        spec_name = "my-reach"
        spec_path = str(tmp_path / "my-reach.toml")

    envs.register("my-reach", MyReach)
    try:
        env = envs.load("my-reach")
        assert "my-reach" in envs.names() and env.spec.name == "my-reach"
        assert Path(env.spec.path) == tmp_path / "my-reach.toml"
        mine, shipped = load_spec(MyReach.spec_path).operators().dense(), load_spec("toy-reach").operators().dense()
        for k in shipped:
            np.testing.assert_array_equal(mine[k], shipped[k])
    finally:
        del envs.REGISTRY["my-reach"]
