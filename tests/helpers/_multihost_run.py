"""One process of a multi-process run for tests/train/test_multihost.py: ``python tests/helpers/_multihost_run.py
[--die-after-checkpoint K] symrl ARGS...``. With ``--die-after-checkpoint K`` this process sends
itself SIGKILL (which nothing can handle, as a crashed host or the OOM killer) right after it has
taken part in the checkpoint of iteration K and process 0 has written it (process 0 aborts as soon as
it notices its peer is gone, so a kill right after the collective could beat the write on a busy
machine); only the moment is chosen here."""

import os
import signal
import sys
import time
from pathlib import Path

from symrl.cli import compile_cache, main

compile_cache()  # before jax is imported

from symrl.train import loop  # noqa: E402
from symrl.train.checkpoint import read_checkpoint  # noqa: E402

WRITE_TIMEOUT = 120.0
"""Seconds to wait for process 0's checkpoint file before dying anyway (the test then fails)."""

args = sys.argv[1:]
if args[:1] == ["--die-after-checkpoint"]:
    at, args = int(args[1]), args[2:]
    save = loop._save

    def _written(ckpt: Path) -> bool:
        try:  # the file replaces its predecessor atomically: it is either absent, old or whole
            return read_checkpoint(ckpt)["meta"]["iteration"] == at
        except FileNotFoundError:
            return False

    def _save_then_die(ckpt, state, meta, config):
        save(ckpt, state, meta, config)
        if meta["iteration"] == at:
            deadline = time.monotonic() + WRITE_TIMEOUT
            while not _written(Path(ckpt)) and time.monotonic() < deadline:
                time.sleep(0.05)
            os.kill(os.getpid(), signal.SIGKILL)

    loop._save = _save_then_die
sys.exit(main(args))
