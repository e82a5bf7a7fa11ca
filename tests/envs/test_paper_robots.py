"""The paper's own robots learn: a short CPU training of each of their locomotion tasks (the ones
the GPU queue trains at the paper's budget) raises the episode return (ppo, 64 envs, the task's
other [train] defaults).

Reference (bench/records/learn_cpu_paper-robots.md, 30 iterations, 2-core CPU): the mean return of
iterations 1-3 and of iterations 10-12 is 92 and 158 on cg-humanoid-run, 34 and 48 on
op3-locomotion, 9.5 and 15 on a1-locomotion (falling early earns the alive bonus for fewer steps;
staying up longer and moving earns more). The test asks for a rise of 25% over 12 iterations.
The cg-humanoid-run numbers are of its former brax running reward; with IsaacGymEnvs' Humanoid reward
(2.6 a step upright against 5) this test's 12 iterations gave 30.7 (iterations 1-3) and 44.8 (10-12).

Each task compiles one trainer (about 1.5 min on 2 cores); tasks whose model files are not at hand
(tests/conftest.py points $MENAGERIE_ROOT and $SYMRL_ISAACGYMENVS at ../shared) are skipped. The seed is
vmapped, as `symrl train` runs it, so a1-locomotion's programs are those of tests/policy/test_sim2sim.py's run
(its trainer differs in iterations and evaluation only), which then reads them from the compilation cache.
Measured with the vmapped seed (2-core CPU): iterations 1-3 and 10-12 average 30.8 and 48.6 on cg-humanoid-run,
34.4 and 49.5 on op3-locomotion, 9.6 and 15.4 on a1-locomotion.
"""

import numpy as np
import pytest

import symrl.envs as envs
from symrl.train.config import TrainConfig
from symrl.train.loop import seed_keys
from symrl.train.trainer import make_train

ITERATIONS = 12
RISE = 1.25


def _env(task):
    try:
        return envs.load(task)
    except envs.registry.ModelFilesError as e:
        pytest.skip(f"{task}: model files not found ({e})")


@pytest.mark.parametrize("task", ["cg-humanoid-run", "op3-locomotion", "a1-locomotion"])
def test_a_short_ppo_run_raises_the_return(task):
    env = _env(task)
    cfg = TrainConfig.from_spec(env.spec, {"method": "ppo", "num_envs": 64, "iterations": ITERATIONS})
    tr = make_train(cfg, env)
    state = tr.init_seeds(seed_keys(0, 1))  # one seed, vmapped as `symrl train` runs it
    returns = []
    for _ in range(ITERATIONS):
        state, metrics = tr.step_seeds(state)
        returns.append(float(metrics.episode_return[0]))
    first, last = np.mean(returns[:3]), np.mean(returns[-3:])
    assert np.isfinite(returns).all() and first > 0
    assert last > RISE * first, f"{task}: return {first:.1f} (iterations 0-2) -> {last:.1f} (last 3): {returns}"
