"""Reliability: a diverged run stops (exit 4) and compare marks it; bad input gets one line and exit 2;
checkpoints are verified; one writer per run folder; files replaced whole; SIGTERM at any point
after the first iteration is exit 3 with a checkpoint, and so are SIGTERM and Ctrl-C during a compile
that they make fail; a resumed run compiles its step once."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symrl.train.loop import Diverged, _nonfinite

# a learning rate that makes every parameter non-finite in the first iteration
BLOW_UP = ["--set", "learning_rate=1e3", "--set", "lr_max=1e3", "--set", "desired_kl=0", "--set", "max_grad_norm=1e30"]
SHORT = ["--iterations", "3", "--num-envs", "16", "--set", "unroll_length=8", "--no-progress", "--no-audit"]


class _State:
    def __init__(self, params):
        self.params = params


def _rows(**bad):
    rows = [{"policy_loss": 0.1, "value_loss": 0.2, "grad_norm": 1.0, "kl": 0.0, "nan_resets": 0.0} for _ in range(2)]
    for k, (seed, v) in bad.items():
        rows[seed][k] = v
    return rows


def test_nonfinite_names_the_quantity_and_seed():
    finite = _State({"w": jnp.ones((2, 3, 4)), "b": jnp.zeros((2, 4))})
    assert _nonfinite(_rows(), finite) is None
    assert _nonfinite(_rows(grad_norm=(1, math.inf)), finite) == ("gradient norm", 1)
    assert _nonfinite(_rows(value_loss=(0, math.nan), grad_norm=(1, math.nan)), finite) == ("value_loss", 0)
    nan_b = _State({"w": jnp.ones((2, 3, 4)), "b": jnp.zeros((2, 4)).at[1, 2].set(jnp.nan)})
    assert _nonfinite(_rows(), nan_b) == ("parameters", 1)
    # the NaN reset count is not a divergence (the rollout's guard handled those envs)
    assert _nonfinite(_rows(nan_resets=(0, 128.0)), finite) is None


def test_a_diverged_train_exits_4_with_one_line_and_keeps_the_finite_checkpoint(tmp_path, capsys):
    from symrl.cli import main
    from symrl.train.checkpoint import CHECKPOINT, read_meta

    out = tmp_path / "run"
    status = main(["train", "toy-reach", "--method", "ppo", *SHORT, *BLOW_UP, "--out", str(out)])
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warp" not in ln]
    assert status == 4
    assert len(err) == 1 and "diverged at iteration 1/3: non-finite" in err[0], err
    assert read_meta(out / CHECKPOINT)["iteration"] == 0
    from flax import serialization

    payload = serialization.msgpack_restore((out / CHECKPOINT).read_bytes())
    leaves = [np.asarray(x) for x in _leaves(payload["state"]["params"])]
    assert leaves and all(np.isfinite(x).all() for x in leaves)
    assert not (out / "metrics.csv").exists() or len((out / "metrics.csv").read_text().splitlines()) <= 1


def _leaves(tree):
    if isinstance(tree, dict):
        for v in tree.values():
            yield from _leaves(v)
    else:
        yield tree


def test_compare_footnote_marks_a_diverged_method_unranked():
    from symrl.compare.report import footnote

    text = footnote([], diverged={"sym": {"iteration": 3, "quantity": "parameters", "seed": 1}})
    assert "Diverged (no row, not ranked): " in text and "at iteration 3 (non-finite parameters, seed 1)" in text
    assert "Diverged" not in footnote([])


def test_diverged_message_names_iteration_and_quantity(tmp_path):
    e = Diverged(tmp_path, 4, 10, "gradient norm", 0)
    assert str(e) == (f"{tmp_path}: diverged at iteration 5/10: non-finite gradient norm (seed 0); "
                      "the checkpoint of iteration 4 is kept")
    assert json.dumps({"quantity": e.quantity})


@pytest.mark.parametrize("key,value", [("gamma", math.nan), ("gamma", 2.0), ("gamma", 0.0), ("clip", -1.0),
                                       ("desired_kl", -1.0), ("checkpoint_envs_mib", -1.0), ("max_grad_norm", math.nan),
                                       ("obs_clip", math.inf), ("gae_lambda", 1.5)])
def test_config_ranges(key, value):
    from symrl.train.config import ConfigError, TrainConfig

    with pytest.raises(ConfigError, match=f"^{key}: must be"):
        TrainConfig(**{key: value})


@pytest.mark.parametrize("argv,words", [
    (["--seed", str(2**64)], "--seed must be in"), (["--time-limit", "nan"], "--time-limit must be"),
    (["--out", "/proc/x"], "cannot create the run folder"), (["--set", "method=bogus"], "given by --method too"),
    (["--set", "gamma=nan"], "gamma: must be finite"), (["--env", "episode_length=0"], "'episode_length' must be at"),
    (["--env", "dt=nan"], "'dt' must be finite")])
def test_bad_train_flags_get_one_line_and_exit_2(argv, words, capsys):
    from symrl.cli import main

    status = main(["train", "toy-reach", "--method", "ppo", "--no-audit", *argv])
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warp" not in ln]
    assert status == 2 and len(err) == 1 and words in err[0], err


def test_a_damaged_checkpoint_is_one_line_and_resume_refuses_it(tmp_path, capsys):
    """The checksum save_checkpoint writes catches changed bytes that still parse (which resumed
    silently before); unparseable files, empty ones and a folder in its place are one line too, and
    `train --resume` exits 2 naming the file."""
    from symrl.cli import main
    from symrl.train.checkpoint import CheckpointError, read_checkpoint, save_checkpoint

    path = save_checkpoint(tmp_path / "c.msgpack", {"w": np.arange(4096, dtype=np.float32)}, {"iteration": 3})
    assert read_checkpoint(path)["meta"] == {"iteration": 3}
    good = path.read_bytes()
    i = good.index(np.float32(2000).tobytes())  # inside the array: the file still parses
    for damaged, words in ((good[:i] + b"\x00\x00\x80\x7f" + good[i + 4:], "checksum mismatch"),
                           (good[: len(good) // 2], "not a symrl checkpoint, or a damaged one"),
                           (b"", "not a symrl checkpoint, or a damaged one")):
        path.write_bytes(damaged)
        with pytest.raises(CheckpointError, match=words):
            read_checkpoint(path)
    run = tmp_path / "run"
    (run / "checkpoint.msgpack").mkdir(parents=True)  # a folder where the file should be
    with pytest.raises(CheckpointError, match="not a symrl checkpoint"):
        read_checkpoint(run / "checkpoint.msgpack")
    (run / "checkpoint.msgpack").rmdir()
    (run / "checkpoint.msgpack").write_bytes(good[:i] + b"\x00\x00\x80\x7f" + good[i + 4:])
    capsys.readouterr()
    assert main(["train", "toy-reach", "--method", "ppo", "--out", str(run), "--resume", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--resume:" in err and "checksum mismatch" in err, err


# --- one writer per run folder -------------------------------------------------------------------

# a process that takes the folder's lock, says so, and holds it until its stdin closes
HOLDER = textwrap.dedent("""
    import sys
    from symrl.train.runfolder import run_lock
    with run_lock(sys.argv[1]):
        print("held", flush=True)
        sys.stdin.read()
""")


def _holder(folder: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline() == "held\n"
    return p


def test_a_second_writer_is_refused_naming_the_holder_pid(tmp_path, capsys):
    from symrl.train.runfolder import LOCK, FolderLocked, run_lock

    holder = _holder(tmp_path)
    try:
        assert (tmp_path / LOCK).read_text().strip() == str(holder.pid)
        with pytest.raises(FolderLocked, match=f"being written by another symrl process \\(PID {holder.pid}\\)"):
            with run_lock(tmp_path):
                pass
        assert (tmp_path / LOCK).read_text().strip() == str(holder.pid)  # the refused one changed nothing
    finally:
        holder.communicate("")
    assert holder.returncode == 0 and not (tmp_path / LOCK).exists()  # released: the file goes
    with run_lock(tmp_path):  # free again, and nothing stale to take over
        assert (tmp_path / LOCK).read_text().strip() == str(os.getpid())
        with run_lock(tmp_path):  # nested holds in one process share the lock
            pass
        assert (tmp_path / LOCK).exists()
    assert not (tmp_path / LOCK).exists()
    assert "stale" not in capsys.readouterr().err


def test_a_stale_lock_of_a_killed_process_is_taken_over(tmp_path, capsys):
    from symrl.train.runfolder import LOCK, run_lock

    holder = _holder(tmp_path)
    holder.kill()  # SIGKILL: no release, the file keeps its PID, the kernel drops the flock
    holder.communicate()
    assert (tmp_path / LOCK).read_text().strip() == str(holder.pid)
    with run_lock(tmp_path):
        assert (tmp_path / LOCK).read_text().strip() == str(os.getpid())
    err = capsys.readouterr().err
    assert f"taking over a stale lock left by PID {holder.pid}" in err
    # a lock file written by hand with a PID no process has
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / LOCK).write_text(dead.stdout)
    with run_lock(tmp_path):
        pass
    assert f"taking over a stale lock left by PID {dead.stdout.strip()}" in capsys.readouterr().err


def _symrl(*argv: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([str(Path(sys.executable).with_name("symrl")), *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _err_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip() and "warp" not in ln]


def _wait_for(cond, seconds: float, proc: subprocess.Popen):
    end = time.monotonic() + seconds
    while not cond():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "timed out"
        time.sleep(0.2)


@pytest.mark.slow
def test_two_trains_into_one_folder_the_second_is_refused(tmp_path):
    """Two real `symrl train` processes with the same --out: while the first trains, a second with
    another seed, and a --resume, each exit 2 with one line naming the first's PID and write
    nothing; SIGTERM then stops the first (exit 3) with its checkpoint."""
    from symrl.train.checkpoint import CHECKPOINT, read_meta
    from symrl.train.logging import read_metrics

    out = tmp_path / "run"
    first = _symrl("train", "toy-reach", "--method", "ppo", *SHORT[2:], "--iterations", "100000", "--out", str(out))
    try:
        _wait_for(lambda: len(read_metrics(out / "metrics.csv")) >= 1, 300, first)  # past its first iteration
        for extra in (["--seed", "7"], ["--resume"]):
            second = _symrl("train", "toy-reach", "--method", "ppo", *SHORT, "--out", str(out), *extra)
            _, err = second.communicate(timeout=300)
            lines = _err_lines(err)
            assert second.returncode == 2 and len(lines) == 1, err
            assert f"being written by another symrl process (PID {first.pid})" in lines[0], lines
        assert json.loads((out / "config.json").read_text())["seed"] == 0
    finally:
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=300)
    assert first.returncode == 3, err
    assert "stopped at iteration" in err and read_meta(out / CHECKPOINT)["iteration"] >= 1
    assert {r["seed"] for r in read_metrics(out / "metrics.csv")} == {0}


def test_a_train_into_a_folder_with_a_stale_lock_takes_it_over(tmp_path, capsys):
    from symrl.cli import main
    from symrl.train.runfolder import LOCK

    out = tmp_path / "run"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (out / LOCK).write_text(dead.stdout)
    status = main(["train", "toy-reach", "--method", "ppo", *SHORT, "--iterations", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 0, err
    assert f"taking over a stale lock left by PID {dead.stdout.strip()}" in err
    assert not (out / LOCK).exists() and (out / "summary.json").exists()


# --- files replaced whole ------------------------------------------------------------------------

def test_write_atomic_keeps_the_old_file_when_the_write_fails(tmp_path, monkeypatch):
    from symrl import files

    path = files.write_json(tmp_path / "summary.json", {"a": 1})
    assert json.loads(path.read_text()) == {"a": 1}

    def fail(*a):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", fail)
    with pytest.raises(OSError, match="No space"):
        files.write_json(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]  # no temporary file left


def test_run_and_compare_json_files_are_written_whole(tmp_path, monkeypatch):
    """config.json, summary.json, checkpoints, the metrics a resume truncates, compare.json: each
    goes through `write_atomic` (fsync, os.replace)."""
    from symrl import files
    from symrl.compare.runner import _report
    from symrl.envs import load
    from symrl.train.config import TrainConfig
    from symrl.train.loop import run_training

    replaced = []
    real = files.os.replace
    monkeypatch.setattr(files.os, "replace", lambda src, dst: (replaced.append(Path(dst).name), real(src, dst)))
    env = load("toy-reach")
    cfg = TrainConfig.from_spec(env.spec, {"method": "ppo", "iterations": 1, "num_envs": 16, "unroll_length": 8})
    run_training(cfg, env, tmp_path / "run", progress=False)
    assert {"config.json", "summary.json", "checkpoint.msgpack", "best.msgpack"} <= set(replaced)
    replaced.clear()
    run_training(cfg.replace(iterations=2), env, tmp_path / "run", progress=False, resume=True)
    assert {"config.json", "summary.json", "metrics.csv", "eval.jsonl"} <= set(replaced)
    replaced.clear()
    _report(tmp_path, {"task": "toy-reach", "methods": ["ppo"], "seeds": 1, "iterations": 2})
    assert replaced == ["compare.json"]
    assert not [p for p in tmp_path.rglob("*") if ".tmp" in p.name]


def test_a_resume_drops_a_row_cut_short_by_a_kill(tmp_path):
    from symrl.train.logging import RunLogger, read_metrics

    log = RunLogger(tmp_path, tensorboard=False)
    for it in (1, 2, 3):
        log.log(it, it * 10, [{"episode_return": 1.0}])
    log.close()
    with open(tmp_path / "metrics.csv", "a") as f:
        f.write("1")  # the start of iteration 11's row
    RunLogger(tmp_path, tensorboard=False, resume_from=2).close()
    assert [r["iteration"] for r in read_metrics(tmp_path / "metrics.csv")] == [1, 2]


# --- SIGTERM at any point after the first iteration ----------------------------------------------

# `symrl ...` that sends itself SIGTERM at a point
SIGTERM_AT = str(Path(__file__).resolve().parents[1] / "helpers" / "_sigterm_at.py")


@pytest.mark.slow
@pytest.mark.parametrize("point,iteration", [("iteration 1", 1), ("last iteration", 3), ("final checkpoint", 3),
                                             ("final evaluation", 3), ("plot", 3), ("summary.json", 3)])
def test_sigterm_at_any_point_after_the_first_iteration_is_exit_3_with_a_checkpoint(tmp_path, point, iteration):
    """A real process sent SIGTERM mid-run, after its last iteration, while it writes its final
    checkpoint, evaluates, plots or after summary.json: exit 3, one line, and a checkpoint that
    loads, at the last completed iteration; a resume then finishes with each iteration and the final
    evaluation logged once."""
    from symrl.train.checkpoint import CHECKPOINT, read_checkpoint
    from symrl.train.logging import read_jsonl, read_metrics

    out = tmp_path / "run"
    argv = ["train", "toy-reach", "--method", "ppo", *SHORT, "--out", str(out)]
    p = subprocess.run([sys.executable, SIGTERM_AT, point, *argv], capture_output=True, text=True, timeout=600)
    lines = _err_lines(p.stderr)
    assert p.returncode == 3 and len(lines) == 1, p.stderr
    assert read_checkpoint(out / CHECKPOINT)["meta"]["iteration"] == iteration
    assert (out / "summary.json").exists() is (point == "summary.json")
    if point in ("iteration 1", "final evaluation"):
        p = subprocess.run([str(Path(sys.executable).with_name("symrl")), *argv, "--resume"], capture_output=True,
                           text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        rows = read_metrics(out / "metrics.csv")
        assert [r["iteration"] for r in rows] == [1, 2, 3]
        assert [r["iteration"] for r in read_jsonl(out / "eval.jsonl")] == [3]
        assert json.loads((out / "summary.json").read_text())["iterations"] == 3


# --- a stop signal that kills a compile (GPU: ptxas dies of it) -----------------------------------

def test_ctrl_c_sets_the_stop_request_and_a_second_one_raises_keyboardinterrupt():
    """SIGINT, like SIGTERM, only sets the flag while a run is active (nested requests share it); Ctrl-C
    again is the previous handler's KeyboardInterrupt; an ignored SIGINT (a background job's) stays
    ignored; the handlers from before are back afterwards."""
    from symrl.train.loop import stop_on_signals

    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # a terminal's foreground process
    try:
        term = signal.getsignal(signal.SIGTERM)
        with stop_on_signals() as outer:
            os.kill(os.getpid(), signal.SIGINT)
            assert outer.signalled() and (outer.reason, outer.signals) == ("SIGINT", 1)
            with stop_on_signals() as inner:
                assert inner.is_set() and inner.reason == "SIGINT"
                with pytest.raises(KeyboardInterrupt):
                    os.kill(os.getpid(), signal.SIGINT)
                    inner.signalled()  # the handler has run by here
                os.kill(os.getpid(), signal.SIGTERM)
                assert inner.signalled() and (outer.reason, outer.signals, inner.signals) == ("SIGINT", 2, 1)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert signal.getsignal(signal.SIGTERM) is term
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with stop_on_signals() as stop:
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
            assert not stop.signalled()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_set_up_that_failed_with_a_stop_signal_is_done_again_once_per_signal():
    from symrl.train.loop import StopRequest, _again_after_signals

    stop, calls = StopRequest(), []

    def fails(*errors):
        def fn():
            calls.append(1)
            if len(calls) <= len(errors):
                signalled, message = errors[len(calls) - 1]
                if signalled:
                    stop.request("SIGTERM")
                raise RuntimeError(message)
            return "state"
        return fn

    with pytest.raises(RuntimeError, match="genuine"):  # no signal: surfaces at once
        _again_after_signals(stop, fails((False, "genuine")))
    assert len(calls) == 1
    calls.clear()
    assert _again_after_signals(stop, fails((True, "ptxas"), (True, "ptxas"))) == "state" and len(calls) == 3
    calls.clear()
    with pytest.raises(RuntimeError, match="again"):  # a second failure with no new signal: surfaces
        _again_after_signals(stop, fails((False, "ptxas"), (False, "again")))
    assert len(calls) == 2


@pytest.mark.slow
def test_a_stop_signal_that_kills_a_compile_is_exit_3_and_resume_continues(tmp_path):
    """On GPU, `timeout` and Ctrl-C signal the whole process group: XLA's ptxas dies of the signal and
    the compile in progress raises (JaxRuntimeError) before the loop sees the flag, which ended in a
    traceback. Each such error is the stop: SIGTERM or SIGINT at the compile of the initial state, of
    the first iteration, of an evaluation and of the final one is exit 3, one line, a checkpoint of
    the last completed iteration, and each --resume continues (an evaluation the stop cut short is done
    first); the same error without a signal surfaces as itself and changes nothing. One run folder,
    stopped and resumed in turn, keeps it to 6 processes."""
    from symrl.train.checkpoint import CHECKPOINT, read_checkpoint
    from symrl.train.logging import read_jsonl, read_metrics

    out = tmp_path / "run"
    argv = ["train", "toy-reach", "--method", "ppo", *SHORT, "--set", "eval_every=2", "--out", str(out)]

    def run(*options):  # [signal option] POINT [--resume]
        resume = ["--resume"] if options[-1] == "--resume" else []
        return subprocess.run([sys.executable, SIGTERM_AT, *options[:len(options) - len(resume)], *argv, *resume],
                              capture_output=True, text=True, timeout=600)

    evals = lambda: [r["iteration"] for r in read_jsonl(out / "eval.jsonl")]
    for options, iteration, evaluated, reason in (
            (["--signal", "TERM", "init compile"], 0, [], "SIGTERM"),  # fresh: the set-up is done again
            (["--signal", "INT", "step compile", "--resume"], 0, [], "SIGINT"),
            (["--signal", "TERM", "evaluation compile", "--resume"], 2, [], "SIGTERM"),  # eval at 2 due
            (["--no-signal", "evaluation compile", "--resume"], 2, [], None),  # the control: its redo fails
            (["--signal", "INT", "final evaluation compile", "--resume"], 3, [2], "SIGINT")):
        p = run(*options)
        lines = _err_lines(p.stderr)
        if reason is None:
            assert p.returncode == 1 and "Traceback" in p.stderr, p.stderr
            assert lines[-1].startswith("jax.errors.JaxRuntimeError: INTERNAL: ptxas exited with non-zero error "
                                        "code 15"), lines[-3:]
            assert not [ln for ln in lines if ln.startswith("symrl train:")], lines  # no stop reported
        else:
            assert p.returncode == 3 and len(lines) == 1, (options, p.stderr)
            assert f"stopped at iteration {iteration}/3 ({reason}); checkpoint written" in lines[0], lines
        meta = read_checkpoint(out / CHECKPOINT)["meta"]
        assert meta["iteration"] == iteration and meta.get("eval_due", False) is (iteration == 2), (options, meta)
        assert evals() == evaluated and not (out / "summary.json").exists()
    p = subprocess.run([str(Path(sys.executable).with_name("symrl")), *argv, "--resume"], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert [r["iteration"] for r in read_metrics(out / "metrics.csv")] == [1, 2, 3]
    assert evals() == [2, 3] and json.loads((out / "summary.json").read_text())["iterations"] == 3


@pytest.mark.slow
def test_a_stop_signal_that_kills_a_later_methods_compile_stops_the_compare_with_exit_3(tmp_path):
    """`timeout` stopping a compare while its second method compiles (the error the signal gives
    there, on GPU): exit 3 with the report of the curves so far and that method's checkpoint; the
    same command then finishes it."""
    from symrl.train.checkpoint import CHECKPOINT, read_meta

    out = tmp_path / "cmp"
    argv = ["compare", "toy-reach", "--methods", "ppo,sym", "--seeds", "1", "--iterations", "2", "--num-envs", "16",
            "--set", "unroll_length=16", "--set", "num_minibatches=2", "--set", "num_epochs=1",
            "--env", "episode_length=16", "--no-progress", "--out", str(out)]
    p = subprocess.run([sys.executable, SIGTERM_AT, "later method compile", *argv], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 3, p.stderr
    assert "Traceback" not in p.stderr, p.stderr
    assert "stopped before the end (ppo 2/2, sym 0/2)" in p.stderr, p.stderr
    assert read_meta(out / "sym" / CHECKPOINT)["iteration"] == 0
    assert not json.loads((out / "compare.json").read_text())["complete"]
    p = _symrl(*argv)
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert json.loads((out / "compare.json").read_text())["complete"] and (out / "sym" / "summary.json").exists()


# --- a resumed run compiles its step once ---------------------------------------------------------

def test_a_resumed_run_compiles_its_step_once(tmp_path):
    """The restored state is placed as a fresh one is (committed, with the init's sharding): the
    step compiles for it once, not again on the second resumed iteration for the step's own output
    (which summary.json's env_steps_per_s used to time)."""
    from symrl.envs import load
    from symrl.train.checkpoint import load_checkpoint
    from symrl.train.config import TrainConfig
    from symrl.train.loop import placed_like, run_training, seed_keys
    from symrl.train.trainer import make_train

    env = load("toy-reach")
    cfg = TrainConfig.from_spec(env.spec, {"method": "sym", "iterations": 2, "num_envs": 16, "unroll_length": 8})
    run_training(cfg, env, tmp_path, progress=False)
    tr = make_train(cfg.replace(iterations=5), env)
    summary = run_training(cfg.replace(iterations=5), env, tmp_path, progress=False, resume=True, trainer=tr).summary
    assert tr.step_seeds._cache_size() == 1
    assert summary["step_recompiles"] == 0 and summary["timed_iterations"] == 1 + 2
    fresh = tr.init_seeds(seed_keys(0, 1))
    restored, _ = load_checkpoint(tmp_path / "checkpoint.msgpack", fresh)
    for a, b in zip(jax.tree_util.tree_leaves(placed_like(restored, fresh)), jax.tree_util.tree_leaves(fresh)):
        assert a.committed and a.sharding == b.sharding and a.dtype == b.dtype


# --- compare: its folder's lock, SIGTERM while it writes its report --------------------------------

def test_a_compare_into_a_folder_being_written_is_refused(tmp_path, capsys):
    from symrl.cli import main

    holder = _holder(tmp_path)
    try:
        status = main(["compare", "toy-reach", "--methods", "ppo", "--seeds", "1", "--out", str(tmp_path),
                       "--no-progress"])
        err = _err_lines(capsys.readouterr().err)
        assert status == 2 and len(err) == 1 and f"(PID {holder.pid})" in err[0], err
        assert main(["compare", "toy-reach", "--report-only", "--out", str(tmp_path)]) == 2
    finally:
        holder.communicate("")
    assert not (tmp_path / "compare.json").exists() and not (tmp_path / "ppo").exists()


def test_sigterm_while_compare_writes_its_report_still_writes_it_and_says_stopped(tmp_path, monkeypatch):
    from symrl.compare import runner

    real = runner.write_report

    def report_then_sigterm(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler sets a flag: the report is still written whole
        return real(*a, **k)

    monkeypatch.setattr(runner, "write_report", report_then_sigterm)
    before = signal.getsignal(signal.SIGTERM)
    small = {"iterations": 2, "num_envs": 16, "unroll_length": 16, "num_minibatches": 2, "num_epochs": 1}
    res = runner.run_compare("toy-reach", ["ppo"], seeds=1, out_dir=tmp_path, overrides=small,
                             env={"episode_length": 16}, progress=False)
    assert res["stopped"] == "SIGTERM" and res["meta"]["complete"]
    assert json.loads((tmp_path / "compare.json").read_text())["files"]["markdown"] == "compare.md"
    assert signal.getsignal(signal.SIGTERM) is before
