"""symrl.policy: a run folder gives back the trainer's policy (every method), `symrl eval` with its
video, `symrl export` to ONNX with the equivariance check, and the best-evaluation checkpoint.

Runs are tiny (toy-reach, 2 seeds, the 16 envs of tests/helpers/toy_small.py, 3 iterations): what is
tested is the round trip from the trainer's state through the files, not learning.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symrl.envs as envs
import symrl.policy
from symrl.cli import main
from symrl.train.checkpoint import BEST, read_meta, save_best
from symrl.train.config import TrainConfig
from symrl.train.loop import run_training
from symrl.train.trainer import make_train

import toy_small  # noqa: E402 - tests/helpers/, on sys.path by conftest.py

METHODS = ["ppo", "aug", "emlp", "marl", "sym", "mirror"]
TASK = "toy-reach"


def _config(method: str) -> TrainConfig:
    return TrainConfig.from_spec(envs.load(TASK).spec, {"method": method, **toy_small.SMALL, "iterations": 3,
                                                        "eval_every": 1})


@pytest.fixture(scope="module")
def trainers():
    return {m: make_train(_config(m), envs.load(TASK)) for m in METHODS}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, trainers):
    """method -> (run folder, the trainer's final state): 2 seeds, an evaluation every iteration."""
    out = {}
    for m, tr in trainers.items():
        d = tmp_path_factory.mktemp(m) / "run"
        out[m] = (d, run_training(tr.config, tr.env, d, seeds=2, progress=False, trainer=tr).state)
    return out


@pytest.mark.parametrize("method", METHODS)
def test_a_run_resumed_from_its_checkpoint_ends_bit_for_bit_as_the_straight_run(runs, trainers, method, tmp_path):
    """2 iterations, then --resume to 3: the whole state (parameters, optimiser, normalisers, envs, keys)
    equals the straight 3-iteration run's exactly, for every method's parameters and statistics."""
    tr = trainers[method]
    run_training(tr.config.replace(iterations=2), tr.env, tmp_path, seeds=2, progress=False, trainer=tr)
    assert read_meta(tmp_path / "checkpoint.msgpack")["iteration"] == 2
    resumed = run_training(tr.config, tr.env, tmp_path, seeds=2, resume=True, progress=False, trainer=tr).state
    straight = runs[method][1]
    a, b = jax.tree_util.tree_leaves(resumed), jax.tree_util.tree_leaves(straight)
    assert len(a) == len(b) and int(resumed.iteration[0]) == 3
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def _obs(n=64, seed=0):
    spec = envs.load(TASK).spec
    x = np.random.default_rng(seed).normal(size=(n, spec.obs_dim)).astype(np.float32)
    x[:, -2:] = (1.0, 0.0)  # the side one-hot, as the env emits it
    return jnp.asarray(x)


@pytest.mark.parametrize("method", METHODS)
def test_loaded_policy_gives_the_trainers_actions_bit_for_bit(runs, trainers, method):
    run, state = runs[method]
    tr = trainers[method]
    obs, key = _obs(), jax.random.PRNGKey(7)
    for seed in (0, 1):
        pi = symrl.policy.load(run, seed=seed)
        assert (pi.task, pi.method_name, pi.seed_index, pi.iteration) == (TASK, method, seed, 3)
        params = jax.tree_util.tree_map(lambda x: x[seed], state.params)
        stats = jax.tree_util.tree_map(lambda x: x[seed], state.obs_stats)
        dist = tr.method.policy(params, stats, obs)  # what rollout.evaluate and rollout.rollout compute
        want = jnp.clip(tr.method.env_action(dist.mean), -1.0, 1.0)
        np.testing.assert_array_equal(np.asarray(jax.jit(pi.__call__)(obs)), np.asarray(want))
        sampled = jnp.clip(tr.method.env_action(dist.sample(key)), -1.0, 1.0)
        np.testing.assert_array_equal(np.asarray(pi.sample(obs, key)), np.asarray(sampled))
    # the two seeds are two policies
    assert np.abs(np.asarray(symrl.policy.load(run, seed=0)(obs) - symrl.policy.load(run, seed=1)(obs))).max() > 1e-4


def test_bad_run_folders_are_one_line(runs, tmp_path, capsys):
    run, _ = runs["sym"]
    for argv, want in (([str(tmp_path)], "no checkpoint.msgpack"), ([str(tmp_path / "nope")], "no such run folder"),
                       ([str(run), "--policy-seed", "2"], "seed index 2 out of range: the run has 2 seed(s)")):
        assert main(["eval", *argv]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and want in err, err
    (tmp_path / "checkpoint.msgpack").write_bytes(b"not msgpack")
    assert main(["export", str(tmp_path), "--onnx", str(tmp_path / "x.onnx")]) == 2
    assert "not a symrl checkpoint" in capsys.readouterr().err


def pi_dt(run) -> float:
    return float(symrl.policy.load(run).make_env().dt)


def test_eval_reports_returns_and_writes_a_video_of_the_first_episode(runs, tmp_path, capsys):
    run, _ = runs["sym"]
    video = tmp_path / "ep.gif"
    assert main(["eval", str(run), "--episodes", "6", "--video", str(video), "--size", "96x64", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["episodes"] == 6 and len(res["returns"]) == 6
    assert res["return_ci95"][0] <= res["return_mean"] <= res["return_ci95"][1]
    assert res["lengths"] == [50] * 6  # toy-reach episodes run to their time limit
    from PIL import Image

    from symrl.policy.evaluate import gif_frames

    # the reset and each of the first episode's 50 steps; Pillow merges a run of identical frames into
    # one frame of their summed duration, so the GIF's length in time is what shows them all
    keep, ms = gif_frames(51, 1.0 / pi_dt(run))
    with Image.open(video) as im:
        durations = [im.seek(i) or im.info["duration"] for i in range(im.n_frames)]
        assert im.size == (96, 64) and res["video_frames"] == len(keep) and sum(durations) == len(keep) * ms
    # the deterministic episodes are the trainer's evaluation: same mean return on the same resets
    from symrl.policy.evaluate import episodes
    from symrl.train.rollout import evaluate

    pi = symrl.policy.load(run)
    env = pi.make_env()
    ep = episodes(pi, env, 6, seed=3)
    mean, _ = evaluate(env, pi.method, pi.params, pi.obs_stats, jax.random.PRNGKey(3), 6, env.episode_length)
    np.testing.assert_allclose(np.mean(ep.returns), float(mean), rtol=1e-5)
    assert main(["eval", str(run), "--video", str(tmp_path / "ep.avi")]) == 2
    # .png: frames 0, 17, 33 and 50 of the same episode side by side, 4 white pixels apart
    still = tmp_path / "ep.png"
    assert main(["eval", str(run), "--episodes", "6", "--video", str(still), "--size", "96x64"]) == 0
    ep = episodes(pi, env, 6, seed=0)
    frames = env.render_frames(ep.frames_state, width=96, height=64)
    with Image.open(still) as im:
        strip = np.asarray(im.convert("RGB"))
    assert strip.shape == (64, 4 * 96 + 3 * 4, 3)
    for j, i in enumerate([0, 17, 33, 50]):
        np.testing.assert_array_equal(strip[:, j * 100:j * 100 + 96], frames[i])
        assert j == 3 or (strip[:, j * 100 + 96:(j + 1) * 100] == 255).all()


@pytest.mark.parametrize("method", METHODS)
def test_onnx_export_equals_jax_and_keeps_equivariance(runs, method, tmp_path):
    pytest.importorskip("jax2onnx")
    pytest.importorskip("onnxruntime")
    from symrl.policy.export import EQUIVARIANT, check, export_onnx

    run, _ = runs[method]
    pi = symrl.policy.load(run, seed=1)
    onnx_path, side = export_onnx(pi, tmp_path / "pi.onnx")
    res = check(onnx_path, pi, n=1000)
    assert res["onnx_vs_jax"] <= 1e-5, res
    if method in EQUIVARIANT:
        assert res["equivariance"] is not None and res["equivariance"] <= 1e-5 and res["passed"], res
    else:  # a network not symmetric by construction: the same check, forced, must fail (it can fail)
        assert res["equivariance"] is None and res["passed"]
        forced = check(onnx_path, pi, n=1000, equivariant=True)
        assert forced["equivariance"] > 1e-3 and not forced["passed"], forced
    meta = json.loads(side.read_text())
    spec = pi.spec
    assert meta["method"] == method and meta["input"]["shape"] == ["B", spec.operators().obs_dim]
    assert [b["name"] for b in meta["input"]["blocks"]] == [b.name for b in spec.obs] + ["side_onehot"]
    assert meta["output"]["shape"] == ["B", spec.act_dim] and len(meta["output"]["entries"]) == spec.act_dim
    assert meta["control"]["dt_s"] == pytest.approx(0.05) and meta["mirror"]["equivariant"] == (method in EQUIVARIANT)
    np.testing.assert_allclose(meta["normalizer"]["mean"], np.asarray(pi.obs_stats.mean), rtol=1e-6)


def test_export_check_on_the_command_line(runs, tmp_path, capsys):
    pytest.importorskip("jax2onnx")
    run, _ = runs["marl"]
    assert main(["export", str(run), "--onnx", str(tmp_path / "m.onnx"), "--check"]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "PASS" in out and (tmp_path / "m.json").exists()


def test_best_checkpoint_keeps_each_seeds_best_evaluation(runs, tmp_path):
    """save_best against a hand-computed reference: seed 0 improves at iteration 2 only, seed 1 at 1 and 3."""
    class S:
        def __init__(self, v):
            self.params = {"w": jnp.array([[v, v], [-v, -v]])}
            self.obs_stats = {"mean": jnp.array([[v], [-v]])}

    path = tmp_path / BEST
    assert save_best(path, S(1.0), [0.0, 5.0], 1, {"task": TASK})
    assert save_best(path, S(2.0), [3.0, 4.0], 2, {"task": TASK})  # seed 0 better, seed 1 worse
    assert save_best(path, S(3.0), [1.0, 6.0], 3, {"task": TASK})  # seed 1 better
    assert not save_best(path, S(4.0), [float("nan"), -1.0], 4, {"task": TASK})
    from flax import serialization

    st = serialization.msgpack_restore(path.read_bytes())["state"]
    np.testing.assert_array_equal(st["params"]["w"], [[2.0, 2.0], [-3.0, -3.0]])
    np.testing.assert_array_equal(st["obs_stats"]["mean"], [[2.0], [-3.0]])
    meta = read_meta(path)
    assert meta["best_returns"] == [3.0, 6.0] and meta["best_iterations"] == [2, 3]
    # a run's best.msgpack loads as a policy at each seed's best iteration
    run, _ = runs["ppo"]
    best = read_meta(run / BEST)
    for seed in (0, 1):
        pi = symrl.policy.load(run, seed=seed, checkpoint="best")
        assert pi.iteration == best["best_iterations"][seed] and pi.checkpoint.name == BEST
    evals = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    for seed in (0, 1):
        assert best["best_returns"][seed] == max(e["eval_return"] for e in evals if e["seed"] == seed)
