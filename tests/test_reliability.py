"""Issue #51: a diverged run stops (exit 4) and compare marks it; bad input gets one line and exit 2;
checkpoints are verified; one writer per run folder."""

from __future__ import annotations

import json
import math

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
