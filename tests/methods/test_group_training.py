"""The trainer over a group of several generators, and `--group`.

A K4-symmetric toy env on the spec of tests/methods/test_group_methods.py (a point in joint space that
integrates the action, a decaying velocity, fixed targets, the side one-hot of four entries): every
symmetric method trains a few iterations with the buffers of its |G| parts, and its normaliser stays
invariant under all four elements. `--group` (`TrainConfig.group`) restricts the operators to a
subgroup laid out on the env's own observation, is recorded in the run and rebuilt by
`symrl.policy.load`, and a generator the spec does not have is one line and exit 2.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State
from k4_toy import ACT, K4, OBS

from symrl.cli import main
from symrl.methods import group_operators
from symrl.symmetry import load_spec
from symrl.train.config import ConfigError, TrainConfig, resolve_group
from symrl.train.rollout import reset_envs, rollout
from symrl.train.trainer import make_train

SMALL = dict(num_envs=8, unroll_length=4, num_minibatches=2, num_epochs=1, actor_hidden=(8,), critic_hidden=(8,),
             eval_envs=2, iterations=2)


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    p = tmp_path_factory.mktemp("k4") / "k4-toy.toml"
    p.write_text(K4)
    return load_spec(p, warn=False)


class K4Toy(Env):
    """State x = (v [3], q [5], targets [4]); q += 0.1 a, v decays, reward -|q|²: every step commutes with
    the K4 toy's operators (q is joint-indexed, so it moves as the action does)."""

    def __init__(self, spec):
        self.spec = spec

    episode_length = 8
    observation_size = 16
    action_size = 5
    backend = "jax"

    def _obs(self, x):
        return jnp.concatenate([x, jnp.array([1.0, 0.0, 0.0, 0.0])])

    def reset(self, rng):
        x = jax.random.normal(rng, (12,))
        return State(pipeline_state=x, obs=self._obs(x), reward=jnp.zeros(()), done=jnp.zeros(()))

    def step(self, state, action):
        x = state.pipeline_state
        q = x[3:8] + 0.1 * action
        x = jnp.concatenate([0.9 * x[:3], q, x[8:]])
        return state.replace(pipeline_state=x, obs=self._obs(x), reward=-jnp.sum(jnp.square(q)), done=jnp.zeros(()))


def _invariant(stats, elements):
    mean, std = np.asarray(stats.mean), np.asarray(stats.std)
    return all(np.array_equal(mean[OBS[e][0]] * np.asarray(OBS[e][1], np.float32), mean)
               and np.array_equal(std[OBS[e][0]], std) for e in elements)


@pytest.mark.parametrize("name", ["aug", "emlp", "marl", "sym", "mirror"])
def test_every_method_trains_on_a_k4_spec(name, spec):
    env = K4Toy(spec)
    tr = make_train(TrainConfig(method=name, **SMALL), env)
    m = tr.method
    assert tr.ops.group_size == 4 and m.group_path
    k = 4 if name in ("sym", "marl") else 1
    d = 4 * 2 if name in ("sym", "marl") else 5  # the four parts of h = 2 (a leg and the waist), or the action
    assert (m.num_parts, m.sample_dim) == (k, d)
    # the rollout buffers have the method's sizes: sample [T, B, D], log-prob parts [T, B, K]
    carry = reset_envs(env, jax.random.PRNGKey(0), 8)
    params = m.init(jax.random.PRNGKey(1))
    _, out = jax.eval_shape(lambda c, key: rollout(env, m, params, tr.init(key).obs_stats, c, key, 4, 8), carry,
                            jax.random.PRNGKey(2))
    assert out.sample.shape == (4, 8, d) and out.logp.shape == (4, 8, k) and out.mean.shape == (4, 8, d)
    state = tr.init(jax.random.PRNGKey(0))
    first = state.params
    for _ in range(2):
        state, metrics = tr.step(state)
    for column, value in metrics.scalars().items():
        if column != "episode_return":
            assert np.isfinite(np.asarray(value)).all(), column
    moved = max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(jax.tree_util.tree_leaves(state.params),
                                                                jax.tree_util.tree_leaves(first)))
    assert moved > 1e-4
    if name != "mirror":  # updated with the four images, invariant under all four elements exactly
        assert _invariant(state.obs_stats, range(4)) and float(jnp.max(jnp.abs(state.obs_stats.mean))) > 1e-3
    else:  # mirror's normaliser sees the observed states only
        assert not _invariant(state.obs_stats, [1])
    if name in ("emlp", "marl", "sym"):
        assert float(metrics.symmetry_error) < 1e-5
    assert float(metrics.extra_loss) > 0 if name == "mirror" else float(metrics.extra_loss) == 0


def test_a_subgroup_keeps_the_envs_observation_layout(spec):
    """front-hind alone: G's element 2 on the 16 observation entries (the one-hot of four stays, the env
    emits it), the subgroup's own base policy (the front legs and the waist)."""
    ops = group_operators(spec, ["front-hind"])
    assert ops.group_size == 2 and ops.generators == ("front-hind",) and ops.obs_dim == 16
    np.testing.assert_array_equal(ops.obs_perm, OBS[2][0])
    np.testing.assert_array_equal(ops.obs_sign, OBS[2][1])
    np.testing.assert_array_equal(ops.group_obs_perm, [OBS[0][0], OBS[2][0]])
    np.testing.assert_array_equal(ops.act_perm, ACT[2][0])
    np.testing.assert_array_equal(ops.act_sign, ACT[2][1])
    np.testing.assert_array_equal(ops.left, [0, 1, 4])
    assert ops.onehot == (12, 13, 14, 15)
    lr = group_operators(spec, ["left-right"])
    np.testing.assert_array_equal(lr.obs_perm, OBS[1][0])
    np.testing.assert_array_equal(lr.left, [0, 2, 4])
    whole = group_operators(spec, ["front-hind", "left-right"])
    assert whole.group_size == 4
    np.testing.assert_array_equal(whole.group_obs_perm, spec.operators().group_obs_perm)
    toy = load_spec("toy-reach", warn=False)
    for names in (None, ["mirror"]):  # one mirror: the spec's own operators
        np.testing.assert_array_equal(group_operators(toy, names).obs_perm, toy.operators().obs_perm)


def test_a_run_with_a_subgroup_trains_records_it_and_loads_with_it(spec, tmp_path):
    import symrl.policy
    from symrl.train.loop import run_training

    env = K4Toy(spec)
    config = TrainConfig(method="sym", group=("left-right",), checkpoint_every=0, **{**SMALL, "iterations": 1})
    tr = make_train(config, env)
    assert tr.ops.generators == ("left-right",) and tr.method.sample_dim == 2 * 3 and tr.method.num_parts == 2
    out = tmp_path / "run"
    run_training(config, env, out, progress=False, trainer=tr, task="k4-toy")
    assert json.loads((out / "config.json").read_text())["config"]["group"] == ["left-right"]
    policy = symrl.policy.load(out, spec=spec)
    assert policy.method.ops.generators == ("left-right",) and policy.method.ops.obs_dim == 16
    np.testing.assert_array_equal(policy.method.ops.obs_perm, OBS[1][0])
    assert policy.params["log_std"].shape == (3,)  # the left half's base policy, not one leg's


def test_group_in_the_config(spec):
    toy = load_spec("toy-reach", warn=False)
    assert TrainConfig().group is None and TrainConfig().to_dict()["group"] is None
    cfg = TrainConfig.from_spec(toy, {"group": "front-hind, left-right"})
    assert cfg.group == ("front-hind", "left-right") and cfg.to_dict()["group"] == ["front-hind", "left-right"]
    assert resolve_group(spec, cfg.group) == ("left-right", "front-hind")  # the spec's order
    assert resolve_group(spec, None) is None
    assert TrainConfig.from_spec(toy, {"group": ["mirror"]}).group == ("mirror",)
    for bad, needle in ((3, "group: expected generator names"), ("", "group: expected one or more distinct"),
                        ("a,a", "distinct"), ([], "one or more")):
        with pytest.raises(ConfigError, match=needle):
            TrainConfig.from_spec(toy, {"group": bad})
    from symrl.symmetry import SpecError

    with pytest.raises(SpecError, match="no generator 'up-down'; the spec's: left-right, front-hind"):
        resolve_group(spec, ("up-down",))


@pytest.mark.parametrize("argv", [
    ["train", "toy-reach", "--method", "sym", "--group", "up-down"],
    ["compare", "toy-reach", "--methods", "ppo", "--seeds", "1", "--group", "up-down"],
])
def test_a_generator_the_spec_does_not_have_is_one_line_and_exit_2(capsys, tmp_path, argv):
    status = main(argv + ["--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1, err
    assert "no generator 'up-down'; the spec's: mirror" in err
    assert not (tmp_path / "out").exists()


def test_group_and_set_group_together_are_refused(capsys, tmp_path):
    status = main(["train", "toy-reach", "--method", "sym", "--group", "mirror", "--set", "group=mirror",
                   "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and "given by --group too" in err and err.count("\n") == 1
