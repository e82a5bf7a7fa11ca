"""`symrl ARGS...` that sends itself SIGTERM at one point of a training run, as a job scheduler or
`kill` might: ``python tests/_sigterm_at.py [--kill] POINT train TASK ... --iterations K ...``
(``--kill``: SIGKILL instead, which no process can handle: it leaves a stale lock). A child process
of tests/test_reliability.py and tests/probe_inputs.py.

POINT: ``iteration 1`` or ``last iteration`` (after that iteration is logged), ``final checkpoint``
(after it is written), ``final evaluation`` (after it), ``plot`` (after reward.png), ``summary.json``
(after it is written). The signal is real (os.kill); only the moment is chosen here.
"""

import os
import signal
import sys

from symrl.cli import compile_cache, main

compile_cache()  # before jax is imported

from symrl.train import loop  # noqa: E402

POINTS = ("iteration 1", "last iteration", "final checkpoint", "final evaluation", "plot", "summary.json")


SIGNAL = signal.SIGTERM


def _after(fn, when):
    def wrapped(*args, **kwargs):
        out = fn(*args, **kwargs)
        if when(*args):
            os.kill(os.getpid(), SIGNAL)
        return out
    return wrapped


def arm(point: str, last: int) -> None:
    if point in ("iteration 1", "last iteration"):
        at = 1 if point == "iteration 1" else last
        loop.RunLogger.log = _after(loop.RunLogger.log, lambda self, it, *a: it == at)
    elif point == "final checkpoint":
        loop._save = _after(loop._save, lambda ckpt, state, meta, *a: meta["iteration"] == last)
    elif point == "final evaluation":
        loop._evaluate = _after(loop._evaluate, lambda trainer, state, key, logger, it, *a: it == last)
    elif point == "plot":
        loop.plot_rewards = _after(loop.plot_rewards, lambda *a: True)
    elif point == "summary.json":
        loop.write_json = _after(loop.write_json, lambda path, *a: path.name == loop.SUMMARY_JSON)
    else:
        raise SystemExit(f"unknown point {point!r}; valid: {', '.join(POINTS)}")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[0] == "--kill":
        SIGNAL, args = signal.SIGKILL, args[1:]
    point, argv = args[0], args[1:]
    arm(point, int(argv[argv.index("--iterations") + 1]))
    sys.exit(main(argv))
