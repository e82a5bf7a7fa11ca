"""symrl.train: learning on toy-reach, kill-and-resume, vmapped seeds, repeatability, the NaN guard, the CLI.

Compile time dominates on CPU, so the tests share trainers: every test that can uses toy-reach's
default config (tasks/toy-reach.toml), so `trainer("ppo")` compiles once, and the CLI's runs hit
the persistent compilation cache set up in conftest.py (they build the same programs).
"""

import json
import math
import os
import signal
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symrl.envs as envs
from symrl.cli import main
from symrl.train.checkpoint import load_checkpoint, read_meta, save_checkpoint
from symrl.train.config import ConfigError, TrainConfig, parse_set
from symrl.train.logging import read_metrics
from symrl.train.loop import run_training
from symrl.train.trainer import make_train

TASK = "toy-reach"
_TRAINERS = {}

# Learning threshold on the deterministic evaluation return (16 episodes of 50 steps). Reference
# points on toy-reach (tests/envs/test_toy_env.py): uniform random actions about -78, zero actions -76,
# the scripted analytic-IK reacher about +27 (both arms on target after ~10 steps and collecting
# the success bonus). -10 closes two thirds of that gap: both fingertips must reach targets drawn
# over a half-disc within the first ~20 steps, which no target-agnostic policy can. With the
# default config (60 iterations, 245,760 env steps) seeds 0-2 reach +13..+21 with ppo and
# +22..+24 with sym, so the margin is more than 20.
THRESHOLD = -10.0


def env():
    return envs.load(TASK)


def config(**overrides) -> TrainConfig:
    return TrainConfig.from_spec(envs.load(TASK).spec, overrides)


def trainer(method: str):
    if method not in _TRAINERS:
        _TRAINERS[method] = make_train(config(method=method), env())
    return _TRAINERS[method]


def _leaves(state):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(state)]


def _assert_trees_close(a, b, atol=1e-6):
    for x, y in zip(_leaves(a), _leaves(b), strict=True):
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y, atol=atol, rtol=1e-6, equal_nan=True)
        else:
            np.testing.assert_array_equal(x, y)


def _max_abs_diff(a, b) -> float:
    return max(float(jnp.max(jnp.abs(x - y))) for x, y in zip(jax.tree_util.tree_leaves(a),
                                                               jax.tree_util.tree_leaves(b), strict=True))


def _run(tr, key, iterations):
    state = tr.init(key)
    for _ in range(iterations):
        state, metrics = tr.step(state)
    return state, metrics


# --- learning ------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("method", ["ppo", "sym"])
def test_learns_toy_reach(method):
    tr = trainer(method)
    state, metrics = _run(tr, jax.random.PRNGKey(0), tr.config.iterations)
    ret, length = tr.evaluate(state, jax.random.PRNGKey(123))
    assert float(length) == tr.episode_length
    assert float(ret) > THRESHOLD, f"{method}: eval return {float(ret):.2f} <= {THRESHOLD}"
    assert math.isfinite(float(metrics.episode_return)) and float(metrics.nan_resets) == 0


# --- determinism: resume, seeds, the pure train(key) ---------------------------------------------

def test_kill_and_resume_matches_uninterrupted_run(tmp_path):
    tr = trainer("ppo")
    k, K = 3, 6
    straight, _ = _run(tr, jax.random.PRNGKey(0), K)
    first, _ = _run(tr, jax.random.PRNGKey(0), k)
    save_checkpoint(tmp_path / "ckpt.msgpack", first, {"iteration": k})
    del first  # "killed"
    template = tr.init(jax.random.PRNGKey(99))
    resumed, meta = load_checkpoint(tmp_path / "ckpt.msgpack", template)
    assert meta == {"iteration": k} and int(resumed.iteration) == k
    resumed = jax.tree_util.tree_map(jnp.asarray, resumed)
    for _ in range(K - k):
        resumed, _ = tr.step(resumed)
    _assert_trees_close(resumed, straight, atol=0.0)  # bitwise on CPU


@pytest.mark.parametrize("envs", [True, False])
def test_resume_through_run_training(tmp_path, envs):
    """--resume semantics of the outer loop: 2 then resumed to 4 iterations == 4 straight (2 seeds),
    exactly when the envs are checkpointed (the default for a batch this small); envs larger than
    checkpoint_envs_mib are left out and the resumed envs start new episodes."""
    tr = trainer("ppo")
    cfg = tr.config if envs else tr.config.replace(checkpoint_envs_mib=0.01)  # toy-reach's envs: 37 KB a seed
    a = run_training(cfg.replace(iterations=2), tr.env, tmp_path / "a", seeds=2, progress=False, trainer=tr)
    assert read_meta(tmp_path / "a" / "checkpoint.msgpack")["envs_saved"] is envs
    size = (tmp_path / "a" / "checkpoint.msgpack").stat().st_size
    a = run_training(cfg.replace(iterations=4), tr.env, tmp_path / "a", seeds=2, resume=True, progress=False,
                     trainer=tr)
    b = run_training(cfg.replace(iterations=4), tr.env, tmp_path / "b", seeds=2, progress=False, trainer=tr)
    if envs:
        _assert_trees_close(a.state, b.state, atol=0.0)
    else:
        nbytes = lambda t: sum(x.nbytes for x in jax.tree_util.tree_leaves(t))
        assert size < nbytes(b.state) - nbytes(b.state.env) // 2
        assert int(a.state.iteration[0]) == 4
        assert max(float(jnp.max(jnp.abs(x - y))) for x, y in zip(jax.tree_util.tree_leaves(a.state.params),
                                                                  jax.tree_util.tree_leaves(b.state.params))) > 0
    rows = read_metrics(tmp_path / "a" / "metrics.csv")
    assert [(r["iteration"], r["seed"]) for r in rows] == [(i, s) for i in range(1, 5) for s in range(2)]


class _During:
    """`trainer`, with `action()` run at the start of its `at`-th iteration (Ctrl-C pressed, SIGTERM sent)."""

    def __init__(self, trainer, at, action):
        self.trainer, self.at, self.action, self.calls = trainer, at, action, 0

    def __getattr__(self, name):
        return getattr(self.trainer, name)

    def step_seeds(self, state):
        self.calls += 1
        if self.calls == self.at:
            self.action()
        return self.trainer.step_seeds(state)


def test_ctrl_c_and_time_limit_checkpoint_then_resume(tmp_path):
    """Ctrl-C during iteration 3 stops at 2 with a checkpoint; a time limit that has passed stops
    before the next iteration; resuming both reaches the uninterrupted run exactly."""
    from symrl.train.loop import Stopped

    tr = trainer("ppo")

    def ctrl_c():
        raise KeyboardInterrupt

    cfg = tr.config.replace(iterations=4, checkpoint_every=100)  # envs checkpointed (small)
    with pytest.raises(Stopped) as e:
        run_training(cfg, tr.env, tmp_path / "a", seeds=2, progress=False, trainer=_During(tr, 3, ctrl_c))
    assert (e.value.iteration, e.value.reason) == (2, "interrupted")
    assert read_meta(tmp_path / "a" / "checkpoint.msgpack")["iteration"] == 2
    with pytest.raises(Stopped) as e:
        run_training(cfg, tr.env, tmp_path / "a", seeds=2, resume=True, progress=False, trainer=tr, time_limit=0.0)
    assert (e.value.iteration, e.value.reason) == (2, "time limit")
    a = run_training(cfg, tr.env, tmp_path / "a", seeds=2, resume=True, progress=False, trainer=tr)
    b = run_training(cfg, tr.env, tmp_path / "b", seeds=2, progress=False, trainer=tr)
    _assert_trees_close(a.state, b.state, atol=0.0)
    rows = read_metrics(tmp_path / "a" / "metrics.csv")
    assert [(r["iteration"], r["seed"]) for r in rows] == [(i, s) for i in range(1, 5) for s in range(2)]


def test_throughput_of_a_resumed_run_covers_every_segment(tmp_path):
    """summary.json's env_steps_per_s of a run stopped at 2 and resumed to 4 counts the timed
    iterations of both segments (each segment's first, compiling, iteration left out): 0.3 s of
    sleep in segment 1's timed iteration caps it, though segment 2 runs at full speed."""
    import time

    tr = trainer("ppo")
    slow = _During(tr, 2, lambda: time.sleep(0.3))
    cfg = tr.config.replace(iterations=2)
    first = run_training(cfg, tr.env, tmp_path / "a", seeds=2, progress=False, trainer=slow).summary
    assert first["timed_iterations"] == 1 and first["env_steps_per_s"] < tr.env_steps_per_iteration * 2 / 0.3
    assert read_meta(tmp_path / "a" / "checkpoint.msgpack")["timed"]["iterations"] == 1
    a = run_training(cfg.replace(iterations=4), tr.env, tmp_path / "a", seeds=2, resume=True, progress=False,
                     trainer=tr).summary
    assert a["timed_iterations"] == 2
    assert a["env_steps_per_s"] < tr.env_steps_per_iteration * 2 * 2 / 0.3


def test_sigterm_stops_at_the_next_iteration_boundary(tmp_path):
    """SIGTERM (`kill`; a background run ignores Ctrl-C) during iteration 3 lets it finish, then
    checkpoints iteration 3 and stops (checkpoint_every=0: no periodic checkpoints, but the one on
    stopping); the handler from before the run is back afterwards."""
    from symrl.train.loop import Stopped

    tr = trainer("ppo")
    kill = _During(tr, 3, lambda: os.kill(os.getpid(), signal.SIGTERM))
    before = signal.getsignal(signal.SIGTERM)
    cfg = tr.config.replace(iterations=6, checkpoint_every=0)
    with pytest.raises(Stopped) as e:
        run_training(cfg, tr.env, tmp_path / "a", seeds=2, progress=False, trainer=kill)
    assert (e.value.iteration, e.value.reason) == (3, "SIGTERM")
    assert read_meta(tmp_path / "a" / "checkpoint.msgpack")["iteration"] == 3
    rows = read_metrics(tmp_path / "a" / "metrics.csv")
    assert rows[-1]["iteration"] == 3
    assert signal.getsignal(signal.SIGTERM) is before


def test_vmapped_seeds_match_single_seed_runs():
    tr = trainer("ppo")
    keys = jnp.stack([jax.random.PRNGKey(i) for i in range(2)])
    states = tr.init_seeds(keys)
    for _ in range(3):
        states, _ = tr.step_seeds(states)
    p0, p1 = (jax.tree_util.tree_map(lambda x: x[i], states.params) for i in range(2))
    assert _max_abs_diff(p0, p1) > 1e-3
    for i in range(2):
        single, _ = _run(tr, jax.random.PRNGKey(i), 3)
        # vmapping may batch matmuls differently: equal to float32 rounding, not bitwise. Adam turns a
        # rounding difference in a near-zero gradient into a step of up to the learning rate, so the
        # bound is relative to how far training moved the parameters (a seed mixed up with another, or
        # statistics shared across seeds, differs by more than that movement). Seen: 6e-7 and 8e-5 of
        # movements 0.21 and 0.09 on an AMD EPYC host (CI's hosts had stayed within 1e-5).
        moved = _max_abs_diff(single.params, tr.init(jax.random.PRNGKey(i)).params)
        err = _max_abs_diff(jax.tree_util.tree_map(lambda x: x[i], states.params), single.params)
        assert err <= 1e-2 * moved, (err, moved)


def test_pure_train_equals_the_stepped_loop():
    tr = trainer("ppo")
    pure = make_train(tr.config.replace(iterations=3), tr.env)
    final, metrics = pure(jax.random.PRNGKey(0))
    assert metrics.kl.shape == (3,)
    stepped, _ = _run(tr, jax.random.PRNGKey(0), 3)
    _assert_trees_close(final.params, stepped.params, atol=1e-5)


# --- NaN guard -----------------------------------------------------------------------------------

class _NaNReach(envs.ToyReach):
    """toy-reach whose state turns NaN whenever the left shoulder spins fast."""

    spec_name = "toy-reach"

    def step(self, state, action):
        nxt = super().step(state, action)
        bad = nxt.pipeline_state.qdot[0] > 1.5
        x = nxt.pipeline_state
        return nxt.replace(pipeline_state=x.replace(q=jnp.where(bad, jnp.nan, x.q)),
                           obs=jnp.where(bad, jnp.nan, nxt.obs))


def test_nan_states_are_reset_and_counted():
    tr = make_train(config(method="ppo"), _NaNReach())
    state = tr.init(jax.random.PRNGKey(0))
    total = 0.0
    for _ in range(3):
        state, metrics = tr.step(state)
        total += float(metrics.nan_resets)
    assert total > 0
    assert all(np.all(np.isfinite(x)) for x in _leaves(state.params))
    assert np.all(np.isfinite(np.asarray(state.env.state.obs)))
    assert math.isfinite(float(metrics.policy_loss)) and math.isfinite(float(metrics.value_loss))


# --- config --------------------------------------------------------------------------------------

def test_config_defaults_come_from_the_spec_and_overrides_win():
    spec = envs.load(TASK).spec
    cfg = TrainConfig.from_spec(spec)
    for k, v in spec.train.items():
        assert getattr(cfg, k) == (tuple(v) if isinstance(v, list) else v), k
    cfg = TrainConfig.from_spec(spec, dict([parse_set("learning_rate=1e-3"), parse_set("actor_hidden=[8, 8]"),
                                            parse_set("activation=tanh")]))
    assert cfg.learning_rate == 1e-3 and cfg.actor_hidden == (8, 8) and cfg.activation == "tanh"
    with pytest.raises(ConfigError, match="no_such_key"):
        parse_set("no_such_key=1")
    with pytest.raises(ConfigError, match="num_envs"):
        TrainConfig.from_spec(spec, {"num_envs": "many"})
    with pytest.raises(ConfigError, match="num_minibatches"):
        TrainConfig.from_spec(spec, {"num_minibatches": 3, "num_envs": 5, "unroll_length": 1})
    with pytest.raises(ConfigError, match="checkpoint_every: must be non-negative"):
        TrainConfig.from_spec(spec, {"checkpoint_every": -1})
    with pytest.raises(AttributeError):
        cfg.clip = 0.1  # frozen


# --- CLI -----------------------------------------------------------------------------------------

def _cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("argv, needle", [
    (["train", TASK, "--method", "ppo", "--bogus-flag"], "--bogus-flag"),
    (["train", "no-such-task", "--method", "ppo"], "no-such-task"),
    (["train", TASK, "--method", "no-such-method"], "no-such-method"),
    (["train", TASK, "--method", "ppo", "--set", "no_such_key=1"], "no_such_key"),
    (["train", TASK, "--method", "ppo", "--set", "num_envs=many"], "num_envs"),
    (["train", TASK, "--method", "ppo", "--set", "novalue"], "novalue"),
    (["train", TASK, "--method", "ppo", "--env", "no_such_param=1"], "no_such_param"),
    (["train", TASK, "--method", "ppo", "--env", "episode_length=long"], "episode_length"),
    (["train", TASK, "--method", "ppo", "--env", "novalue"], "--env 'novalue'"),
])
def test_cli_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    status, out, err = _cli(capsys, *argv)
    assert status == 2
    assert err.count("\n") == 1 and needle in err, err


def test_cli_refuses_a_spec_failing_the_static_audit(capsys, monkeypatch, tmp_path):
    import symrl.audit

    class Failing:
        passed = False
        checks = [type("Row", (), {"name": "involution_M_s", "passed": False})()]

        def render(self):
            return "FAIL"

    monkeypatch.setattr(symrl.audit, "static_audit", lambda task: Failing())
    status, out, err = _cli(capsys, "train", TASK, "--method", "ppo", "--out", str(tmp_path / "r"), "--no-progress")
    assert status == 1 and err.count("\n") == 1 and "involution_M_s" in err
    assert not (tmp_path / "r" / "checkpoint.msgpack").exists()


def test_cli_trains_resumes_and_writes_the_run_folder(capsys, tmp_path):
    out = tmp_path / "run"
    common = ["--seeds", "2", "--out", str(out), "--no-progress", "--no-audit"]
    status, stdout, err = _cli(capsys, "train", TASK, "--method", "ppo", "--iterations", "2", *common)
    assert status == 0, err
    for name in ("checkpoint.msgpack", "metrics.csv", "eval.jsonl", "reward.png", "config.json",
                 "summary.json"):
        assert (out / name).exists(), name
    assert any((out / "tb").iterdir())
    # the same command in a fresh process (other hash seed: no set or dict order leaks into the
    # numbers) logs the same metrics bit for bit on the same CPU
    other = tmp_path / "again"
    argv = [sys.executable, "-m", "symrl.cli", "train", TASK, "--method", "ppo", "--iterations", "2", *common]
    argv[argv.index(str(out))] = str(other)
    r = subprocess.run(argv, env={**os.environ, "PYTHONHASHSEED": "7", "JAX_PLATFORMS": "cpu"}, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (other / "metrics.csv").read_bytes() == (out / "metrics.csv").read_bytes()
    # the policy's distance from equivariance is logged for every method
    assert all(row["symmetry_error"] > 0 for row in read_metrics(out / "metrics.csv"))  # ppo: not equivariant
    # a second run into the same folder must say --resume
    status, _, err = _cli(capsys, "train", TASK, "--method", "ppo", "--iterations", "2", *common)
    assert status == 2 and "--resume" in err
    status, _, err = _cli(capsys, "train", TASK, "--method", "ppo", "--iterations", "3", "--resume", *common)
    assert status == 0, err
    rows = read_metrics(out / "metrics.csv")
    assert [(r["iteration"], r["seed"]) for r in rows] == [(i, s) for i in (1, 2, 3) for s in (0, 1)]
    assert len((out / "metrics.csv").read_text().splitlines()) == 1 + 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["iterations"] == 3 and len(summary["eval_return"]) == 2
    # resuming with another method, or other env parameters, is refused
    status, _, err = _cli(capsys, "train", TASK, "--method", "sym", "--iterations", "3", "--resume", *common)
    assert status == 2 and "method" in err
    assert json.loads((out / "config.json").read_text())["env"]["episode_length"] == 50
    status, _, err = _cli(capsys, "train", TASK, "--method", "ppo", "--iterations", "4", "--resume",
                          "--env", "episode_length=30", *common)
    assert status == 2 and err.count("\n") == 1 and "episode_length=50" in err and "30" in err


def test_resume_check_compares_parameters_as_the_checkpoint_stores_them(tmp_path):
    """A tuple env parameter (humanoid-backflip's phase_degrees) comes back from the checkpoint's JSON
    as a list: the same value, so the resume goes on; another value is still refused."""
    from symrl.train.loop import ResumeError, check_same_run

    meta = {"task": "t", "method": "ppo", "seeds": 2, "seed": 0, "config": {"lr": 3e-4},
            "env": {"phase_degrees": (90.0, 180.0)}}
    saved = json.loads(json.dumps(meta))
    assert saved["env"]["phase_degrees"] == [90.0, 180.0]
    check_same_run(saved, meta, tmp_path / "checkpoint.msgpack")
    with pytest.raises(ResumeError, match="phase_degrees"):
        check_same_run(saved, {**meta, "env": {"phase_degrees": (90.0, 270.0)}}, tmp_path / "checkpoint.msgpack")
    # a record older than the env parameters (either side: `summary --pool` checks a newer folder against an
    # older one) is compared on the rest
    older = {k: v for k, v in saved.items() if k != "env"}
    check_same_run(saved, older, tmp_path / "config.json")
    check_same_run(older, meta, tmp_path / "config.json")
    with pytest.raises(ResumeError, match="lr"):
        check_same_run(saved, {**older, "config": {"lr": 1e-3}}, tmp_path / "config.json")
    # a checkpoint past this run's budget would log iterations beyond it
    at = {**saved, "config": {"lr": 3e-4, "iterations": 8}, "iteration": 8}
    check_same_run(at, {**meta, "config": {"lr": 3e-4, "iterations": 8}}, tmp_path / "checkpoint.msgpack")
    with pytest.raises(ResumeError, match="is at iteration 8, past this run's iterations=6"):
        check_same_run(at, {**meta, "config": {"lr": 3e-4, "iterations": 6}}, tmp_path / "checkpoint.msgpack")


def test_cli_method_names_match_the_registry():
    from symrl.methods import METHODS, METHOD_NAMES

    assert tuple(METHODS) == METHOD_NAMES


def test_metrics_csv_reads_back_what_was_logged_with_nan_as_none(tmp_path):
    """metrics.csv round trip: ints stay ints, floats keep every float32 digit in the fewest
    characters (the trainer's precision; a float64 file of the same values reads the same), NaN (no
    episode ended yet) is an empty cell that reads as None; a resume from iteration 1 drops the rows
    after it; a new run replaces them."""
    from symrl.train.logging import RunLogger

    logger = RunLogger(tmp_path, tensorboard=False)
    logger.log(1, 100, [{"episode_return": float("nan"), "kl": 0.1}, {"episode_return": 1 / 3, "kl": 0.2}])
    logger.log(2, 200, [{"episode_return": -2.5, "kl": 0.3}, {"episode_return": 7.0, "kl": float("inf")}])
    logger.close()
    rows = read_metrics(tmp_path / "metrics.csv")
    f32 = lambda x: float(np.float32(x))
    assert rows == [
        {"iteration": 1, "env_steps": 100, "seed": 0, "episode_return": None, "kl": f32(0.1)},
        {"iteration": 1, "env_steps": 100, "seed": 1, "episode_return": f32(1 / 3), "kl": f32(0.2)},
        {"iteration": 2, "env_steps": 200, "seed": 0, "episode_return": -2.5, "kl": f32(0.3)},
        {"iteration": 2, "env_steps": 200, "seed": 1, "episode_return": 7.0, "kl": None},
    ]
    assert (tmp_path / "metrics.csv").read_text().splitlines()[2] == "1,100,1,0.33333334,0.2"
    wide = tmp_path / "wide.csv"  # as written before: float64's repr of each float32
    wide.write_text("iteration,env_steps,seed,episode_return,kl\n"
                    f"1,100,1,{f32(1 / 3)!r},{f32(0.2)!r}\n")
    assert read_metrics(wide) == rows[1:2]
    assert all(type(r[k]) is int for r in rows for k in ("iteration", "env_steps", "seed"))
    RunLogger(tmp_path, tensorboard=False, resume_from=1).close()
    assert read_metrics(tmp_path / "metrics.csv") == rows[:2]
    assert read_metrics(tmp_path / "missing.csv") == []
    # a new run into the folder (no checkpoint to resume) starts the files again
    logger = RunLogger(tmp_path, tensorboard=False)
    logger.log(1, 100, [{"episode_return": 5.0, "kl": 0.4}])
    logger.close()
    assert read_metrics(tmp_path / "metrics.csv") == [
        {"iteration": 1, "env_steps": 100, "seed": 0, "episode_return": 5.0, "kl": f32(0.4)}]


def test_packed_metrics_read_the_same_and_a_resume_unpacks_them(tmp_path):
    """pack_metrics: metrics.csv becomes metrics.csv.gz (the same curves, the same bytes each time),
    which reads back row for row; a resume unpacks it, drops the rows after its checkpoint and
    appends; a new run removes it."""
    import gzip

    from symrl.train.logging import METRICS_GZ, RunLogger, metrics_file, pack_metrics

    logger = RunLogger(tmp_path, tensorboard=False)
    for it in (1, 2, 3):
        logger.log(it, 100 * it, [{"episode_return": it / 3}, {"episode_return": -float(it)}])
    logger.close()
    plain = (tmp_path / "metrics.csv").read_bytes()
    rows = read_metrics(tmp_path / "metrics.csv")
    pack_metrics(tmp_path)
    packed = tmp_path / METRICS_GZ
    assert not (tmp_path / "metrics.csv").exists() and metrics_file(tmp_path) == packed
    assert gzip.decompress(packed.read_bytes()) == plain and len(packed.read_bytes()) < len(plain)
    assert read_metrics(packed) == rows
    first = packed.read_bytes()
    RunLogger(tmp_path, tensorboard=False, resume_from=3).close()
    assert metrics_file(tmp_path) == tmp_path / "metrics.csv" and not packed.exists()
    pack_metrics(tmp_path)
    assert packed.read_bytes() == first  # no file name or time in the gzip header
    logger = RunLogger(tmp_path, tensorboard=False, resume_from=1)
    logger.log(2, 200, [{"episode_return": 9.0}, {"episode_return": 8.0}])
    logger.close()
    got = read_metrics(metrics_file(tmp_path))
    assert got[:2] == rows[:2] and [r["episode_return"] for r in got[2:]] == [9.0, 8.0] and len(got) == 4
    pack_metrics(tmp_path)
    RunLogger(tmp_path, tensorboard=False).close()
    assert not packed.exists() and read_metrics(metrics_file(tmp_path)) == []


def test_reward_plot_leaves_the_callers_matplotlib_backend_alone(tmp_path):
    """A notebook that trains keeps its inline backend: plot_rewards draws on a bare Figure."""
    import matplotlib

    from symrl.train.logging import RunLogger, plot_rewards

    logger = RunLogger(tmp_path, tensorboard=False)
    logger.log(1, 100, [{"episode_return": -3.0}])
    logger.close()
    before = matplotlib.get_backend()
    matplotlib.use("svg")
    try:
        assert plot_rewards(tmp_path, "t").stat().st_size > 1000
        assert matplotlib.get_backend() == "svg"
    finally:
        matplotlib.use(before)


def test_progress_fn_gets_the_seed_means_and_wandb_logs_offline(tmp_path, monkeypatch, capsys):
    """run_training's progress_fn: per iteration the seeds' mean of each metrics.csv column at that
    iteration's env steps, then the evaluation; `symrl train --wandb` writes an offline W&B run."""
    calls = []
    cfg = config(method="ppo", iterations=2, num_envs=16)
    run_training(cfg, env(), tmp_path / "run", seeds=2, progress=False, progress_fn=lambda s, m: calls.append((s, m)))
    rows = read_metrics(tmp_path / "run" / "metrics.csv")
    per_iter = 16 * cfg.unroll_length
    assert [s for s, _ in calls] == [per_iter, 2 * per_iter, 2 * per_iter]
    for it, (steps, m) in enumerate(calls[:2], start=1):
        mine = [r for r in rows if r["iteration"] == it]
        assert m["iteration"] == it and len(mine) == 2
        np.testing.assert_allclose(m["policy_loss"], np.mean([r["policy_loss"] for r in mine]), rtol=1e-6)
    assert set(calls[2][1]) == {"iteration", "eval/return", "eval/length"} and calls[2][1]["eval/length"] == 50.0

    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    out = tmp_path / "wb"
    assert main(["train", TASK, "--method", "ppo", "--iterations", "2", "--num-envs", "16", "--out", str(out),
                 "--no-progress", "--no-audit", "--wandb", "symrl-test"]) == 0
    logs = list((out / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(logs) == 1 and logs[0].stat().st_size > 0
    monkeypatch.setitem(sys.modules, "wandb", None)  # not installed: one line, exit 2
    capsys.readouterr()
    assert main(["train", TASK, "--method", "ppo", "--out", str(tmp_path / "x"), "--wandb", "p"]) == 2
    assert "--wandb needs the wandb package: pip install wandb" in capsys.readouterr().err
