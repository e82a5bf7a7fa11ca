"""`symrl ARGS...` that sends itself SIGTERM at one point of a training run, as a job scheduler or
`kill` might: ``python tests/helpers/_sigterm_at.py [--kill | --signal INT | --no-signal] POINT train TASK ...
--iterations K ...`` (``--kill``: SIGKILL instead, which no process can handle: it leaves a stale lock;
``--signal INT``: SIGINT, as Ctrl-C in a terminal sends it). A child process of
tests/train/test_reliability.py and tests/helpers/probe_inputs.py.

POINT: ``iteration 1`` or ``last iteration`` (after that iteration is logged), ``final checkpoint``
(after it is written), ``final evaluation`` (after it), ``plot`` (after reward.png), ``summary.json``
(after it is written). The signal is real (os.kill); only the moment is chosen here.

Or a compile that the signal kills, as on GPU, where `timeout` and Ctrl-C signal the whole process
group and XLA's ptxas child dies of it: at the start of a compile-carrying call the process signals
itself, then the call raises what jax then raises (`jax.errors.JaxRuntimeError`, "ptxas exited with
non-zero error code 15"). ``--no-signal``: the same error with no signal (a genuine failure). POINT:
``init compile`` (the trainer's initial state), ``step compile`` (its first iteration), ``evaluation
compile`` (the first evaluation before the last iteration), ``final evaluation compile``, ``later
method compile`` (the first iteration of the second trainer the process builds: a compare's second method).
"""

import os
import signal
import sys

from symrl.cli import compile_cache, main

compile_cache()  # before jax is imported

import jax  # noqa: E402

from symrl.train import loop  # noqa: E402

POINTS = ("iteration 1", "last iteration", "final checkpoint", "final evaluation", "plot", "summary.json",
          "init compile", "step compile", "evaluation compile", "final evaluation compile", "later method compile")


SIGNAL = signal.SIGTERM  # None: --no-signal


def _after(fn, when):
    def wrapped(*args, **kwargs):
        out = fn(*args, **kwargs)
        if when(*args):
            os.kill(os.getpid(), SIGNAL)
        return out
    return wrapped


def _compile_killed(*args, **kwargs):
    """The signal, then the error XLA's compile raises once its ptxas died of it."""
    if SIGNAL is not None:
        os.kill(os.getpid(), SIGNAL)
    raise jax.errors.JaxRuntimeError(f"INTERNAL: ptxas exited with non-zero error code {int(SIGNAL or 15)}, "
                                     "output: ")


def _failing_once(fn, when=lambda *a: True):
    """`fn`, whose first call for which `when(*args)` holds is a killed compile instead."""
    armed = [True]

    def wrapped(*args, **kwargs):
        if armed[0] and when(*args):
            armed[0] = False
            _compile_killed()
        return fn(*args, **kwargs)
    return wrapped


def _trainer_fails(attr: str, nth: int) -> None:
    """The `nth` trainer `make_train` builds has `attr` (init_seeds, step_seeds) fail once."""
    built = [0]
    make = loop.make_train

    def make_train(*args, **kwargs):
        trainer = make(*args, **kwargs)
        built[0] += 1
        if built[0] == nth:
            setattr(trainer, attr, _failing_once(getattr(trainer, attr)))
        return trainer

    loop.make_train = make_train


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
    elif point in ("init compile", "step compile", "later method compile"):
        nth = 2 if point == "later method compile" else 1
        _trainer_fails("init_seeds" if point == "init compile" else "step_seeds", nth)
    elif point in ("evaluation compile", "final evaluation compile"):
        final = point.startswith("final")  # else the first evaluation before the last iteration
        loop._evaluate = _failing_once(loop._evaluate, lambda trainer, state, key, log, it, *a: (it == last) == final)
    else:
        raise SystemExit(f"unknown point {point!r}; valid: {', '.join(POINTS)}")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[0] == "--kill":
        SIGNAL, args = signal.SIGKILL, args[1:]
    elif args[0] == "--signal":
        SIGNAL, args = signal.Signals["SIG" + args[1]], args[2:]
        if SIGNAL == signal.SIGINT:  # as in a terminal's foreground, also where this runs in a background job
            signal.signal(signal.SIGINT, signal.default_int_handler)
    elif args[0] == "--no-signal":
        SIGNAL, args = None, args[1:]
    point, argv = args[0], args[1:]
    arm(point, int(argv[argv.index("--iterations") + 1]))
    sys.exit(main(argv))
