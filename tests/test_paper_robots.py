"""The paper's own robots learn: a short CPU training of each of their locomotion tasks raises the
episode return (ppo, 64 envs x 32 steps an iteration, the task's other [train] defaults).

Reference (`symrl train cg-humanoid-run --method ppo --num-envs 64 --iterations 40`, 2-core CPU):
the mean return of iterations 0-2 is about 92, of 9-11 about 158, of 37-39 about 219 (falling
early earns the alive bonus for fewer steps; staying up longer and moving forward earns more). The
test asks for a rise of 25% over 12 iterations, less than half of what that run shows.

Each task compiles one trainer (about 1.5 min on 2 cores); tasks whose model files are not at hand
(tests/conftest.py points $MENAGERIE_ROOT and $SYMRL_ISAACGYMENVS at ../shared) are skipped.
"""

import jax
import numpy as np
import pytest

import symrl.envs as envs
from symrl.train.config import TrainConfig
from symrl.train.trainer import make_train

ITERATIONS = 12
RISE = 1.25


def _env(task):
    try:
        return envs.load(task)
    except envs.registry.ModelFilesError as e:
        pytest.skip(f"{task}: model files not found ({e})")


@pytest.mark.parametrize("task", ["cg-humanoid-run"])
def test_a_short_ppo_run_raises_the_return(task):
    env = _env(task)
    cfg = TrainConfig.from_spec(env.spec, {"method": "ppo", "num_envs": 64, "unroll_length": 32,
                                           "iterations": ITERATIONS})
    tr = make_train(cfg, env)
    state = tr.init(jax.random.PRNGKey(0))
    returns = []
    for _ in range(ITERATIONS):
        state, metrics = tr.step(state)
        returns.append(float(metrics.episode_return))
    first, last = np.mean(returns[:3]), np.mean(returns[-3:])
    assert np.isfinite(returns).all() and first > 0
    assert last > RISE * first, f"{task}: return {first:.1f} (iterations 0-2) -> {last:.1f} (last 3): {returns}"
