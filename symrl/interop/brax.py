"""Train a symrl task with brax's PPO (`brax.training.agents.ppo.train`), at symrl's hyper-parameters.

symrl's envs are brax `Env`s, so brax's trainer runs them unchanged; what this module adds is the
translation of a task's `TrainConfig` into brax's arguments (the same rollout batch, minibatches,
epochs, networks and optimiser settings, so the two trainers can be compared on one env and card),
and a compatibility shim: brax 0.14 calls `jax.device_put_replicated`, which jax 0.5+ removed. The
shim is installed only while `train_ppo` runs.

    from symrl.interop.brax import train_ppo
    make_policy, params, metrics = train_ppo("toy-reach", num_timesteps=200_000)

Only brax's PPO is used here: it is the plain `ppo` method (no symmetry); symrl's own trainer runs
the symmetric methods.
"""

from __future__ import annotations

import contextlib
import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp


@contextlib.contextmanager
def replicated_put_shim():
    """`jax.device_put_replicated(x, devices)` for the duration of the block, where jax lacks it:
    each leaf stacked once per device and laid out one slice a device, as the removed function did."""
    if hasattr(jax, "device_put_replicated"):
        yield
        return

    def device_put_replicated(x, devices):
        mesh = jax.sharding.Mesh(list(devices), ("d",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("d"))
        return jax.tree_util.tree_map(lambda a: jax.device_put(jnp.stack([jnp.asarray(a)] * len(devices)), sharding),
                                      x)

    jax.device_put_replicated = device_put_replicated
    try:
        yield
    finally:
        del jax.device_put_replicated


def brax_ppo_kwargs(config, env) -> dict[str, Any]:
    """brax `ppo.train` keyword arguments equal to `config` (a symrl `TrainConfig`) where brax has the
    setting: one update consumes one rollout of ``num_envs × unroll_length`` steps in
    ``num_minibatches`` minibatches for ``num_epochs`` epochs; the same hidden sizes, activation,
    learning rate, discount, GAE λ, clip ε, gradient-norm clip, entropy and value coefficients, and
    observation normalisation. Not translated (brax has no equivalent): rl_games' adaptive learning
    rate, the value normaliser, the clipped value loss and the bounds loss."""
    from brax.training.agents.ppo import networks as ppo_networks

    return dict(
        num_envs=config.num_envs, episode_length=int(getattr(env, "episode_length", 1000)),
        unroll_length=config.unroll_length, batch_size=config.num_envs // config.num_minibatches,
        num_minibatches=config.num_minibatches, num_updates_per_batch=config.num_epochs,
        learning_rate=config.learning_rate, discounting=config.gamma, gae_lambda=config.gae_lambda,
        clipping_epsilon=config.clip, max_grad_norm=config.max_grad_norm, entropy_cost=config.entropy_coef,
        vf_loss_coefficient=config.value_coef, normalize_observations=config.normalize_obs,
        network_factory=functools.partial(ppo_networks.make_ppo_networks,
                                          policy_hidden_layer_sizes=tuple(config.actor_hidden),
                                          value_hidden_layer_sizes=tuple(config.critic_hidden),
                                          activation=getattr(jax.nn, config.activation)),
    )


def train_ppo(task: str, *, num_timesteps: int | None = None, seed: int = 0, overrides: dict | None = None,
              progress_fn: Callable[[int, dict], None] | None = None, env_params: dict | None = None, **brax_kwargs):
    """Train `task` with brax's PPO at the task's symrl hyper-parameters (`brax_ppo_kwargs`).

    Args:
        task: a registered symrl task (``symrl tasks`` lists them).
        num_timesteps: env steps in all (default: the task's ``iterations × num_envs × unroll_length``).
        overrides: symrl training settings to change first (``{"num_envs": 64}``), as ``--set`` does.
        progress_fn: brax's callback, ``progress_fn(step, metrics)``.
        env_params: the task's ``[env]`` parameters to override, as ``--env`` does.
        brax_kwargs: passed to ``brax.training.agents.ppo.train`` last (e.g. ``num_evals=5``).

    Returns:
        brax's ``(make_policy, params, metrics)``.
    """
    from brax.training.agents.ppo import train as ppo

    from symrl.envs import load
    from symrl.train.config import TrainConfig

    env = load(task, **(env_params or {}))
    config = TrainConfig.from_spec(env.spec, overrides or {})
    kwargs = {**brax_ppo_kwargs(config, env), "seed": seed, **brax_kwargs}
    if progress_fn is not None:
        kwargs["progress_fn"] = progress_fn
    steps = num_timesteps or config.iterations * config.batch_size
    with replicated_put_shim():
        return ppo.train(environment=env, num_timesteps=steps, **kwargs)
