"""symrl.interop.playground: MuJoCo Playground's HumanoidRun as the symrl task playground-humanoid-run.

The wrapper's action and observation mapping is checked against Playground's model (the action put
into Playground's actuator order by name), its mirror against the spec (the rollout audit
passes), and symrl's trainer runs `sym` on it."""

import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symrl.cli import main
from symrl.envs import load


@pytest.fixture(scope="module")
def env():
    return load("playground-humanoid-run")


def test_the_wrapper_maps_actions_and_observations(env, monkeypatch):
    """Playground's step receives the action in its actuator order (written out by name here, not
    from the wrapper) and the observation without the one-hot; what it returns comes back with the
    one-hot appended and its metrics as playground/<name>. Playground's step is replaced by a
    recorder, so nothing compiles."""
    from mujoco_playground._src import mjx_env

    mj = env.playground.mj_model
    joint_order = [mj.joint(j).name for j in range(1, mj.njnt)]
    assert [mj.actuator(a).name for a in range(mj.nu)][:2] == ["abdomen_y", "abdomen_z"] != joint_order[:2]
    a = jax.random.uniform(jax.random.PRNGKey(3), (21,), minval=-1.0, maxval=1.0)  # joint (spec) order
    ctrl = np.zeros(mj.nu, np.float32)
    for k, name in enumerate(joint_order):
        ctrl[mj.actuator(name).id] = a[k]
    seen = {}

    def recorder(state, action):
        seen.update(state=state, action=action)
        return state.replace(obs=state.obs + 1.0, reward=state.reward + 2.0, metrics={"reward/move": jnp.ones(())})

    monkeypatch.setattr(env.playground, "step", recorder)
    pg_state = mjx_env.State(data=mjx_env.make_data(mj, impl="jax"), obs=jnp.arange(67.0), reward=jnp.zeros(()),
                             done=jnp.zeros(()), metrics={"reward/move": jnp.zeros(())},
                             info={"rng": jax.random.PRNGKey(0)})
    state = env._wrap(pg_state)
    np.testing.assert_array_equal(np.asarray(state.obs), np.r_[np.arange(67.0), 1.0, 0.0])  # the side one-hot
    out = env.step(state, a)
    np.testing.assert_array_equal(np.asarray(seen["action"]), ctrl)
    np.testing.assert_array_equal(np.asarray(seen["state"].obs), np.arange(67.0))
    np.testing.assert_array_equal(np.asarray(out.obs), np.r_[np.arange(67.0) + 1.0, 1.0, 0.0])
    assert float(out.reward) == 2.0 and set(out.metrics) == {"playground/reward/move"}
    assert out.info.keys() == {"rng"}


@pytest.mark.slow
def test_the_spec_passes_the_rollout_audit(env):
    from symrl.audit.rollout import rollout_audit

    report = rollout_audit("playground-humanoid-run", samples=16, seed=0, env=env)
    assert report.passed, report.render()


@pytest.mark.slow
def test_sym_trains_on_it():
    from symrl.train.config import TrainConfig
    from symrl.train.loop import seed_keys
    from symrl.train.trainer import make_train

    env = load("playground-humanoid-run", episode_length=8)
    cfg = TrainConfig.from_spec(env.spec, {"method": "sym", "num_envs": 4, "unroll_length": 4,
                                           "num_minibatches": 1, "num_epochs": 1})
    trainer = make_train(cfg, env)
    state = trainer.init_seeds(seed_keys(0, 1))
    for _ in range(2):  # an episode ends at step 8
        state, m = trainer.step_seeds(state)
    assert int(state.iteration[0]) == 2 and np.isfinite(np.asarray(m.episode_return)).all()
    assert np.isfinite(np.asarray(m.policy_loss)).all() and float(m.grad_norm[0]) > 0  # it learns from the batch


@pytest.mark.parametrize("argv", [["train", "playground-humanoid-run", "--method", "sym", "--iterations", "1"],
                                  ["compare", "playground-humanoid-run", "--iterations", "1"]])
def test_without_playground_the_task_says_what_to_install(argv, monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "mujoco_playground", None)  # as if not installed: import fails
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs the 'playground' package: pip install playground" in err[0], err
