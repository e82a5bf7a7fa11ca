"""The trainer: one jit-compiled PPO iteration over vmapped envs, for all six methods (the paper's
five and rsl_rl's mirror loss).

    from symrl.envs import load
    from symrl.train import TrainConfig, make_train

    env = load("toy-reach")
    train = make_train(TrainConfig.from_spec(env.spec, {"method": "sym"}), env)
    state, metrics = train(jax.random.PRNGKey(0))      # pure: every iteration in one lax.scan

    state = train.init(key)                             # or step by step, to log and checkpoint
    state, metrics = train.step(state)

`run_training` is the outer loop behind ``symrl train`` (progress bar, logs, checkpoints, eval).
"""

import importlib

# Imported on first use (PEP 562), so that `symrl --help` and `symrl audit`, which import
# symrl.train.command, do not pay for importing jax, flax, optax and brax.
_EXPORTS = {
    "load_checkpoint": "checkpoint", "read_meta": "checkpoint", "save_checkpoint": "checkpoint",
    "ConfigError": "config", "TrainConfig": "config", "parse_set": "config",
    "compute_gae": "gae",
    "ResumeError": "loop", "RunResult": "loop", "Stopped": "loop", "run_training": "loop", "seed_keys": "loop",
    "adapt_learning_rate": "ppo", "make_optimizer": "ppo", "ppo_loss": "ppo", "sgd_update": "ppo",
    "EnvCarry": "rollout", "Transition": "rollout", "evaluate": "rollout", "rollout": "rollout",
    "Metrics": "trainer", "Trainer": "trainer", "TrainState": "trainer", "make_train": "trainer",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"symrl.train.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'symrl.train' has no attribute {name!r}")
