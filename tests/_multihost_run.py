"""One process of a multi-process run for tests/test_multihost.py: ``python tests/_multihost_run.py
[--die-after-checkpoint K] symrl ARGS...``. With ``--die-after-checkpoint K`` this process sends
itself SIGKILL (which nothing can handle, as a crashed host or the OOM killer) right after it has
taken part in the checkpoint of iteration K; only the moment is chosen here."""

import os
import signal
import sys

from symrl.cli import compile_cache, main

compile_cache()  # before jax is imported

from symrl.train import loop  # noqa: E402

args = sys.argv[1:]
if args[:1] == ["--die-after-checkpoint"]:
    at, args = int(args[1]), args[2:]
    save = loop._save

    def _save_then_die(ckpt, state, meta, config):
        save(ckpt, state, meta, config)
        if meta["iteration"] == at:
            os.kill(os.getpid(), signal.SIGKILL)

    loop._save = _save_then_die
sys.exit(main(args))
