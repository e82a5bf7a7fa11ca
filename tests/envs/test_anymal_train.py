"""ANYmal C under K4 end to end on CPU: the rollout audit of the shipped spec passes, a sign planted wrong
in either generator fails that generator's row and names the entry, and ppo and sym train on the task (a few
iterations, a small batch: each compiles one trainer with the MJX step inside, about 40 s on 2 cores). The other
methods' group paths are the same code on any env: tests/methods/test_group_training.py trains each under K4 on
a toy.

The shipped spec passes the audit at the CLI's 256 samples too (bench/records/audit_anymal_cpu.md); here
64 samples keep the sampling programs small (the planted specs share them with the shipped one)."""

import jax
import numpy as np
import pytest

import symrl.envs as envs
from symrl.audit.rollout import rollout_audit
from symrl.symmetry import resolve_spec_path
from symrl.train.config import TrainConfig
from symrl.train.trainer import make_train

SAMPLES = 64
SMALL = dict(num_envs=8, unroll_length=8, num_minibatches=2, num_epochs=1, actor_hidden=(16,), critic_hidden=(16,),
             eval_envs=2, iterations=2)
# omega is a pseudovector: left-right flips its x and z, front-hind its y and z; each plant drops the z
PLANTED = {
    "left-right": ('name = "omega"                      # base angular velocity, base frame\ndim = 3\n'
                   'kind = "intrinsic"\nflip = [0, 2]', "flip = [0, 2]", "flip = [0]"),
    "front-hind": ('{ name = "omega", flip = [1, 2] }', "flip = [1, 2]", "flip = [1]"),
}


@pytest.fixture(scope="module")
def env():
    try:
        return envs.load("anymal-locomotion")
    except envs.registry.ModelFilesError as e:
        pytest.skip(f"anymal-locomotion: model files not found ({e})")


def test_the_shipped_spec_passes_the_rollout_audit(env):
    audit = rollout_audit("anymal-locomotion", samples=SAMPLES, qp=False, env="anymal-locomotion")
    assert audit.passed, audit.render()
    names = [r.name for r in audit.rows]
    for g in ("left-right", "front-hind"):
        assert f"obs_symmetry[{g}]" in names and f"dynamics_symmetry[{g}]" in names
    assert "policy_invariance[left-right·front-hind]" in names


@pytest.mark.parametrize("generator", list(PLANTED))
def test_a_sign_planted_wrong_in_either_generator_fails_its_row(env, generator, tmp_path):
    text = resolve_spec_path("anymal-locomotion").read_text()
    row, old, new = PLANTED[generator]
    assert text.count(row) == 1, f"the spec's {generator} omega row moved"
    planted = tmp_path / "anymal-locomotion.toml"
    planted.write_text(text.replace(row, row.replace(old, new)))
    audit = rollout_audit(planted, samples=SAMPLES, qp=False, env="anymal-locomotion")
    failed = {r.name: r for r in audit.rows if not r.passed and not r.info}
    other = next(g for g in PLANTED if g != generator)
    assert f"obs_symmetry[{generator}]" in failed and f"obs_symmetry[{other}]" not in failed, audit.render()
    assert failed[f"obs_symmetry[{generator}]"].failing_summary.startswith("omega[2]"), audit.render()


@pytest.mark.parametrize("method", ["ppo", "sym"])
def test_ppo_and_sym_train_under_k4(env, method):
    cfg = TrainConfig.from_spec(env.spec, {"method": method, **SMALL})
    tr = make_train(cfg, env)
    state = tr.init(jax.random.PRNGKey(0))
    for _ in range(cfg.iterations):
        state, metrics = tr.step(state)
    assert np.isfinite(float(metrics.reward))  # no episode ends in so few steps: episode_return is nan
    leaves = jax.tree_util.tree_leaves((state.params, state.obs_stats))
    assert all(np.isfinite(np.asarray(x)).all() for x in leaves)
    if method == "sym":  # the base policy drives one leg: |G| = 4 parts of h = 3
        assert tr.method.sample_dim == 12 and tr.method.num_parts == 4
