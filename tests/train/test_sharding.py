"""Data parallelism (symrl.train.sharding) on 4 simulated CPU devices.

Tolerance: 4 devices reproduce 1 device with the same total batch, seeds and config up to float32
summation order (all-reduced means). After 4 iterations (2 epochs x 2 minibatches each, Adam), the
parameters agree to 1e-5 absolute (measured: 3.4e-7, while training moved them by 8e-2), the
normaliser's moments to 1e-5 relative, and the training episode returns to 1e-4.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from symrl.cli import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sharded():
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=4"
    env = {**os.environ, "XLA_FLAGS": flags, "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, str(ROOT / "tests" / "helpers" / "_sharded_run.py"), "sym", "4"], env=env,
                         capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_four_devices_match_one_device(sharded):
    assert sharded["moved"] > 1e-2  # training did change the parameters
    assert sharded["param_diff"] < 1e-5
    assert sharded["obs_stats_rel_diff"] < 1e-5
    assert sharded["return_diff"] < 1e-4


def test_envs_are_split_and_params_replicated(sharded):
    """2 seeds x 16 envs over 4 devices: each device holds [2 seeds, 4 envs] of every env leaf."""
    assert sharded["env_spec"] == "P(None, 'data')"
    assert [s[:2] for s in sharded["env_shards"]] == [[2, 4]] * 4
    assert sharded["param_spec"] == "P()"


def test_uneven_batches_are_rejected_with_one_line(sharded):
    errors = {tuple(json.loads(k)): v for k, v in sharded["errors"].items()}
    assert errors[("num_envs",)] == "num_envs: 18 envs do not divide over 4 devices"
    assert errors[("unroll_length", "num_minibatches")] == \
        "num_minibatches: minibatches of 2 samples do not divide over 4 devices"
    assert errors[("devices",)] == "devices: 5 requested, 4 cpu device(s) available"


def test_cli_rejects_more_devices_than_there_are(capsys, tmp_path):
    assert main(["train", "toy-reach", "--method", "ppo", "--devices", "4", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "devices: 4 requested, 1 cpu device(s) available" in err[0]
