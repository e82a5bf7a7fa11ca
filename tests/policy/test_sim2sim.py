"""Sim-to-sim on a1-locomotion: the sidecar (format symrl-policy/2) against the A1's documented values,
the observation and the PD mapping a controller builds from the sidecar alone against the MJX env's
own `_obs` and `_ctrl`, `symrl sim2sim` end to end on a short CPU-trained policy, and its bad inputs.

One run is trained for all tests (ppo, 64 envs, 2 iterations: about 2 min on 2 cores with an empty
compilation cache); what is tested is the deployment path, not learning. Its trainer is test_paper_robots.py's
a1-locomotion one and notebook 04 trains this run again: tests/conftest.py runs the three files in one worker, so
that they compile these programs once.
"""

import json
import shutil

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import symrl.envs as envs
from symrl.cli import main
from symrl.policy import sim2sim
from symrl.policy.export import export_onnx
from symrl.train.config import TrainConfig
from symrl.train.loop import run_training

from cli_errors import one_line_exit_2  # noqa: E402 - tests/helpers/, on sys.path by conftest.py

TASK = "a1-locomotion"
LEG_DEFAULT = [0.0, 0.9, -1.8]
"""q_def per leg (hip, thigh, calf) [rad]: Menagerie's ``home`` keyframe, symrl/envs/a1/model.py's docstring."""
A1_JOINTS = [f"{leg}_{link}_joint" for leg in ("FL", "FR", "RL", "RR") for link in ("hip", "thigh", "calf")]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(run folder, .onnx path, sidecar dict) of a 2-iteration ppo run."""
    try:
        env = envs.load(TASK)
    except envs.registry.ModelFilesError as e:
        pytest.skip(f"{TASK}: model files not found ({e})")
    root = tmp_path_factory.mktemp("a1")
    cfg = TrainConfig.from_spec(env.spec, {"method": "ppo", "num_envs": 64, "iterations": 2, "eval_envs": 4})
    run_training(cfg, env, root / "run", seeds=1, progress=False)
    import symrl.policy

    pi = symrl.policy.load(root / "run")
    onnx, side = export_onnx(pi, root / "onnx" / "a1.onnx", pi.make_env())
    return root / "run", onnx, json.loads(side.read_text())


def test_the_sidecar_describes_the_a1_as_its_docstrings_and_params_say(exported):
    run, _, side = exported
    assert side["format"] == "symrl-policy/2" and side["task"] == TASK
    assert side["checkpoint"] == str((run / "checkpoint.msgpack").resolve())
    # Table 30 then Table 31, then the side one-hot (symrl/envs/a1/base.py's docstring)
    want = [("v", 0, 3, "base_linear_velocity"), ("omega", 3, 3, "base_angular_velocity"), ("g", 6, 3, "gravity"),
            ("q", 9, 12, "joint_position"), ("qdot", 21, 12, "joint_velocity"), ("a_prev", 33, 12, "previous_action"),
            ("v_target", 45, 2, "command"), ("omega_target", 47, 1, "command"), ("side_onehot", 48, 2, "constant")]
    got = [(b["name"], b["start"], b["dim"], b["quantity"]) for b in side["input"]["blocks"]]
    assert got == want
    blocks = {b["name"]: b for b in side["input"]["blocks"]}
    assert blocks["v"]["frame"] == "base" and blocks["v"]["unit"] == "m/s"
    assert blocks["q"]["relative_to"] == "default" and blocks["q"]["joints"] == A1_JOINTS
    assert blocks["v_target"]["range"] == [[-1.0, 1.0], [-0.5, 0.5]] and blocks["omega_target"]["range"] == [[-1, 1]]
    entries = side["output"]["entries"]
    assert [e["mjcf_joint"] for e in entries] == A1_JOINTS
    assert [e["default"] for e in entries] == pytest.approx(LEG_DEFAULT * 4, abs=1e-6)
    assert all(e["kind"] == "position" and e["kp"] == 30.0 and e["kd"] == 0.75 for e in entries)
    assert all(e["forcerange"] == [-33.5, 33.5] for e in entries)  # a1.xml's servo class
    assert entries[0]["ctrlrange"] == [-0.802851, 0.802851]  # a1.xml's abduction class
    assert side["action"]["mapping"] == "pd_target" and side["action"]["scale"] == 0.25
    assert side["control"] == {"dt_s": 0.02, "rate_hz": 50.0, "physics_dt_s": 0.005, "physics_steps": 4}
    r = side["randomization"]  # Table 7 as symrl/envs/a1/randomize.py implements it
    assert r["delay_s"] == [0.01, 0.04] and r["observation_noise"] is None
    assert r["push"]["force_n"] == [0.0, 30.0] and r["push"]["interval_s"] == [5.0, 10.0]
    assert r["push"]["duration_s"] == 0.1 and r["push"]["body"] == "trunk"


def _env(side):
    return envs.load(side["task"], **{k: tuple(v) if isinstance(v, list) else v for k, v in side["env"].items()})


def test_the_observation_from_the_sidecar_is_the_mjx_envs_own(exported):
    """With no noise, along an episode of random actions: the controller's observation from a CPU
    MjData at the MJX state equals the env's `_obs` (float32 rounding)."""
    _, _, side = exported
    env = _env(side)
    model = env.deploy_model()
    ctl = sim2sim.Controller(side, model)
    d = mujoco.MjData(model)
    state = env.reset(jax.random.PRNGKey(3))
    ctl.reset({k: np.asarray(v) for k, v in env.deploy_commands(state.info).items()})
    step = jax.jit(env.step)
    rng = np.random.default_rng(0)
    for t in range(12):
        d.qpos[:], d.qvel[:] = np.asarray(state.pipeline_state.qpos), np.asarray(state.pipeline_state.qvel)
        mujoco.mj_forward(model, d)
        np.testing.assert_allclose(ctl.observe(d), np.asarray(state.obs), atol=2e-6, err_msg=f"step {t}")
        a = rng.uniform(-1.2, 1.2, env.action_size).astype(np.float32)  # beyond [-1, 1]: both clip
        ctl.act(a)
        state = step(state, jnp.asarray(a))
    assert float(jnp.abs(state.pipeline_state.qvel).max()) > 0.1  # the robot moved: the states differ


def test_the_pd_targets_from_the_sidecar_are_the_envs_ctrl(exported):
    _, _, side = exported
    env = _env(side)
    model = env.deploy_model()
    ctl = sim2sim.Controller(side, model)
    ctl.reset({})
    names = [env.mj_model.actuator(i).name for i in range(env.mj_model.nu)]
    order = [model.actuator(n).id for n in names]
    for a in np.random.default_rng(1).uniform(-1.5, 1.5, (20, env.action_size)):
        got = ctl.ctrl(ctl.act(a))[order]
        np.testing.assert_allclose(got, np.asarray(env._ctrl(jnp.clip(jnp.asarray(a), -1, 1))), atol=1e-6)


def test_sim2sim_of_a_run_reports_return_length_falls_and_writes_the_plot(exported, tmp_path, capsys):
    run, _, _ = exported
    rc = main(["sim2sim", str(run), "--episodes", "2", "--steps", "40", "--json", "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    for k in ("sim2sim", "mjx"):
        r = out[k]
        assert r["episodes"] == 2 and len(r["returns"]) == 2 and all(1 <= n <= 40 for n in r["lengths"])
        assert r["return_mean"] == pytest.approx(np.mean(r["returns"]))
        assert r["fall_rate"] == np.mean([n < 40 for n in r["lengths"]])
    assert out["control_rate_hz"] == 50.0 and out["randomization"] is True
    assert (tmp_path / f"sim2sim-{TASK}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the gait of each sim2sim episode: its timeline is the reset and each step
    assert [g["steps"] for g in out["sim2sim"]["gait"]] == [n + 1 for n in out["sim2sim"]["lengths"]]


def test_the_gait_line_takes_circular_means_and_says_why_there_is_none():
    from symrl.gait import Gait
    from symrl.policy.sim2sim_command import gait_line

    # pair 0: 0.95 and 0.15 average to 0.05 on the circle (not 0.55); pair 1: 0.5 (episode 1 has none);
    # |offset - 0.5| over the three offsets seen: (0.45 + 0.35 + 0) / 3 = 0.267
    gaits = [Gait(20.0, np.array([0.95, 0.5]), 0.1, 100), Gait(21.0, np.array([0.15, np.nan]), 0.1, 100)]
    assert gait_line(gaits) == "phase offsets 0.05, 0.50, |offset - 0.5| 0.267 over 2 episode(s)"
    none = [Gait(np.nan, np.array([np.nan, np.nan]), np.nan, 41, ("stride: FL never lifts",))]
    assert gait_line(none) == "stride: FL never lifts"


def _one_line_exit_2(argv, capsys, *needles):
    err = one_line_exit_2(argv, capsys)
    for n in needles:
        assert n in err, err


def test_bad_inputs_get_one_line_and_exit_2(exported, tmp_path, capsys):
    run, onnx, side = exported
    lone = tmp_path / "lone.onnx"
    shutil.copy(onnx, lone)
    _one_line_exit_2(["sim2sim", str(lone)], capsys, "lone.json", "no sidecar")
    for name, edit, needle in (("unknown", {"task": "no-such-task"}, "not a registered task"),
                               ("old", {"format": "symrl-policy/1"}, "symrl-policy/1")):
        f = tmp_path / f"{name}.onnx"
        shutil.copy(onnx, f)
        f.with_suffix(".json").write_text(json.dumps({**side, **edit}))
        _one_line_exit_2(["sim2sim", str(f)], capsys, f"{name}.json", needle)
    other = tmp_path / "other.onnx"
    shutil.copy(onnx, other)
    other.with_suffix(".json").write_text(json.dumps({**side, "task": "a1-handstand"}))
    _one_line_exit_2(["sim2sim", str(other), "--run", str(run)], capsys, "--run", "a1-locomotion", "a1-handstand")


def test_record_gait_of_the_run_writes_its_gait_json(exported):
    """`symrl.compare.runner.record_gait`, what `symrl compare` runs after each method on a walking task,
    on this run: gait.json names the A1's feet in mirror pairs (Table 29's leg order), each episode's
    steps (its reset and each step) and phase offsets in [0, 1), a stride only where no reason says why
    not; a second call with the same checkpoints and episodes keeps the file; compare's `GaitSummary`
    reads it back (its table and figure from a gait.json: tests/test_gait.py)."""
    from symrl.compare.metrics import GaitSummary
    from symrl.compare.runner import GAIT_JSON, record_gait

    run, _, _ = exported
    env = envs.load(TASK)
    record = record_gait(run, env, seeds=1, episodes=2)
    assert json.loads((run / GAIT_JSON).read_text()) == record
    assert record["feet"] == ["FL", "FR", "RL", "RR"] and record["pairs"] == [[0, 1], [2, 3]]
    assert record["checkpoint"] == "best" and record["episodes"] == 2 and record["dt"] == pytest.approx(0.02)
    (seed,) = record["seeds"]
    assert len(seed["episodes"]) == 2
    for e in seed["episodes"]:
        assert 1 <= e["length"] <= env.episode_length and e["steps"] == e["length"] + 1
        assert all(o is None or 0 <= o < 1 for o in e["offsets"])
        assert (e["stride"] is None) == any(r.startswith("stride:") for r in e["reasons"])
    mtime = (run / GAIT_JSON).stat().st_mtime_ns
    assert record_gait(run, env, seeds=1, episodes=2) == record and (run / GAIT_JSON).stat().st_mtime_ns == mtime
    assert GaitSummary.of(record).pairs == ("FL/FR", "RL/RR")


def test_json_stdout_is_only_json_in_a_fresh_process(exported):
    """`symrl sim2sim --json` as a user runs it: stdout parses as JSON (what else is printed goes to
    stderr), for an exported file and its sidecar."""
    import subprocess
    import sys

    _, onnx, _ = exported
    r = subprocess.run([sys.executable, "-m", "symrl.cli", "sim2sim", str(onnx), "--episodes", "1", "--steps", "5",
                        "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["task"] == TASK and out["sim2sim"]["episodes"] == 1 and "mjx" not in out
