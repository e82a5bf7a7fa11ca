"""Two processes, one run (symrl.train.distributed): `symrl train` started twice on this machine with
--coordinator/--num-processes/--process-id, each process with 2 simulated CPU devices, the
all-reduces over gloo (jax's CPU collectives), against one process with 4 devices.

Tolerance: the two runs have the same mesh of 4 devices, the same total batch (16 envs) and seed;
only the all-reduces' summation differs (gloo across processes against XLA's in-process one), so
after 4 iterations of sym on toy-reach the parameters agree to 1e-5 absolute, as in
tests/train/test_sharding.py (measured: 2.9e-7), the normaliser to 1e-5 relative (measured: 1.5e-7). A
run whose process 1 is killed after the checkpoint of iteration 2 ends process 0 with one line and
exit 5 within PEER_TIMEOUT seconds (measured: under 0.1 s), and both processes resumed with
--resume finish bit for bit where the uninterrupted run did. The file takes about 105 s on 2 cores
with a warm compilation cache.
"""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from symrl.cli import main
from symrl.train.checkpoint import CHECKPOINT, read_checkpoint

ROOT = Path(__file__).resolve().parents[2]
CHILD = ROOT / "tests" / "helpers" / "_multihost_run.py"
ARGS = ["train", "toy-reach", "--method", "sym", "--num-envs", "16", "--iterations", "4", "--set", "unroll_length=16",
        "--set", "num_minibatches=2", "--set", "num_epochs=2", "--set", "checkpoint_every=2", "--no-audit",
        "--no-progress"]
PEER_TIMEOUT = 60.0
"""Seconds within which process 0 must exit once process 1 is gone."""
RUN_TIMEOUT = 600


def _env(devices: int) -> dict:
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}"
    return {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _two(out: Path, *extra, die_after: int | None = None) -> list[subprocess.CompletedProcess]:
    """Both processes of one run in `out`; process 1 killed after checkpoint `die_after` if given.
    Returns their results, with ``.seconds`` (process 0's wall time after process 1 ended)."""
    port = _free_port()
    procs = []
    for i in range(2):
        pre = ["--die-after-checkpoint", str(die_after)] if die_after is not None and i == 1 else []
        argv = [sys.executable, str(CHILD), *pre, *ARGS, "--out", str(out), *extra, "--coordinator",
                f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", str(i)]
        procs.append(subprocess.Popen(argv, env=_env(2), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True))
    try:
        out1, err1 = procs[1].communicate(timeout=RUN_TIMEOUT)
        ended = time.monotonic()
        try:  # a process left hanging by its dead peer is killed after twice the timeout: the test then fails
            out0, err0 = procs[0].communicate(timeout=RUN_TIMEOUT if die_after is None else 2 * PEER_TIMEOUT)
        except subprocess.TimeoutExpired:
            procs[0].kill()
            out0, err0 = procs[0].communicate()
        after = time.monotonic() - ended
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    results = [subprocess.CompletedProcess(p.args, p.returncode, o, e) for p, o, e in
               ((procs[0], out0, err0), (procs[1], out1, err1))]
    results[0].seconds = after
    return results


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("multihost")
    t0 = time.monotonic()
    two = _two(tmp / "two")
    one = subprocess.run([sys.executable, str(CHILD), *ARGS, "--out", str(tmp / "one")], env=_env(4), cwd=ROOT,
                         capture_output=True, text=True, timeout=RUN_TIMEOUT)
    killed = _two(tmp / "killed", die_after=2)
    ckpt_after_kill = read_checkpoint(tmp / "killed" / CHECKPOINT)["meta"]["iteration"]
    resumed = _two(tmp / "killed", "--resume")
    return {"tmp": tmp, "two": two, "one": one, "killed": killed, "resumed": resumed,
            "ckpt_after_kill": ckpt_after_kill, "seconds": time.monotonic() - t0}


def _state(folder: Path) -> dict:
    return read_checkpoint(folder / CHECKPOINT)["state"]


def _leaves(tree) -> list[np.ndarray]:
    if isinstance(tree, dict):
        return [x for k in sorted(tree) for x in _leaves(tree[k])]
    return [np.asarray(tree)]


def _max_diff(a, b) -> float:
    return max(float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64))))
               for x, y in zip(_leaves(a), _leaves(b)))


def test_two_processes_match_one_process_with_four_devices(runs):
    for r in (*runs["two"], runs["one"]):
        assert r.returncode == 0, r.stderr[-3000:]
    two, one = _state(runs["tmp"] / "two"), _state(runs["tmp"] / "one")
    assert int(two["iteration"][0]) == int(one["iteration"][0]) == 4
    diff = _max_diff(two["params"], one["params"])
    print(f"multihost: max |params(2 processes x 2) - params(1 process x 4)| = {diff:.3g}; "
          f"fixture {runs['seconds']:.0f} s")
    assert diff < 1e-5
    rel = max(float(np.max(np.abs(x.astype(np.float64) - y) / (1.0 + np.abs(y.astype(np.float64)))))
              for x, y in zip(_leaves(two["obs_stats"]), _leaves(one["obs_stats"])))
    print(f"multihost: normaliser relative difference {rel:.3g}")
    assert rel < 1e-5  # its summed variance is in the thousands: relative, as in tests/train/test_sharding.py


def test_only_process_zero_writes(runs):
    p0, p1 = runs["two"]
    folder = runs["tmp"] / "two"
    assert {"config.json", "summary.json", "metrics.csv", CHECKPOINT} <= {p.name for p in folder.iterdir()}
    assert not (folder / ".symrl.lock").exists()  # process 0 released it; process 1 never took it
    rows = (folder / "metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4  # header, one row per iteration: process 1 logged nothing
    assert "eval return" in p0.stdout and "eval return" in p1.stdout


def test_killing_a_process_ends_the_other_with_one_line(runs):
    p0, p1 = runs["killed"]
    assert p1.returncode == -signal.SIGKILL
    assert p0.returncode == 5, p0.stderr[-3000:]
    print(f"multihost: process 0 ended {p0.seconds:.1f} s after process 1 was killed")
    assert p0.seconds < PEER_TIMEOUT
    lines = p0.stderr.strip().splitlines()
    assert len(lines) == 1, p0.stderr[-3000:]
    assert lines[0].startswith("error: symrl train: ") and "process 0 of 2" in lines[0]
    assert "the checkpoint of iteration 2/4 is kept" in lines[0]
    assert runs["ckpt_after_kill"] == 2


def test_resume_after_the_kill_continues_bit_for_bit(runs):
    for r in runs["resumed"]:
        assert r.returncode == 0, r.stderr[-3000:]
    resumed, whole = _state(runs["tmp"] / "killed"), _state(runs["tmp"] / "two")
    assert int(resumed["iteration"][0]) == 4
    for a, b in zip(_leaves(resumed), _leaves(whole)):
        assert a.dtype == b.dtype and np.array_equal(a, b)


@pytest.mark.parametrize("argv, message", [
    (["--process-id", "2", "--num-processes", "2", "--coordinator", "127.0.0.1:1234"],
     "--process-id must be in [0, 1], got 2"),
    (["--num-processes", "0"], "--num-processes must be at least 1, got 0"),
    (["--coordinator", "localhost", "--num-processes", "2", "--process-id", "0"],
     "--coordinator must be HOST:PORT, got 'localhost'"),
])
def test_bad_process_options_are_one_line(capsys, tmp_path, argv, message):
    assert main([*ARGS, "--out", str(tmp_path / "r"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: symrl train: {message}"]
