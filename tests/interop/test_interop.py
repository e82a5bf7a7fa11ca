"""symrl.interop.brax: a task's symrl settings as brax PPO arguments, and the replicated-put shim."""

import jax
import numpy as np

from symrl.envs import load
from symrl.interop.brax import brax_ppo_kwargs, replicated_put_shim
from symrl.train.config import TrainConfig


def test_brax_arguments_are_the_task_settings():
    env = load("humanoid-run")
    cfg = TrainConfig.from_spec(env.spec)
    kw = brax_ppo_kwargs(cfg, env)
    # humanoid-run's [train] (paper Table 13) and symrl's defaults, written out
    assert (kw["num_envs"], kw["unroll_length"], kw["episode_length"]) == (4096, 32, 1000)
    assert (kw["batch_size"], kw["num_minibatches"], kw["num_updates_per_batch"]) == (1024, 4, 5)
    assert kw["batch_size"] * kw["num_minibatches"] == kw["num_envs"]  # one rollout per update
    assert (kw["learning_rate"], kw["discounting"], kw["gae_lambda"], kw["clipping_epsilon"]) == (5e-4, 0.99, 0.95, 0.2)
    assert (kw["max_grad_norm"], kw["entropy_cost"], kw["vf_loss_coefficient"]) == (1.0, 0.0, 2.0)
    factory = kw["network_factory"]
    assert factory.keywords["policy_hidden_layer_sizes"] == (400, 200, 100)
    assert factory.keywords["value_hidden_layer_sizes"] == (400, 200, 100)
    assert factory.keywords["activation"] is jax.nn.elu


def test_the_shim_replicates_on_every_device_and_leaves_jax_as_it_was():
    had = hasattr(jax, "device_put_replicated")
    with replicated_put_shim():
        out = jax.device_put_replicated({"w": np.arange(3.0)}, jax.local_devices())
        assert out["w"].shape == (jax.local_device_count(), 3)
        np.testing.assert_array_equal(np.asarray(out["w"])[0], np.arange(3.0))
    assert hasattr(jax, "device_put_replicated") == had
