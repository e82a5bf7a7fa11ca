"""The outer Python loop: progress bar, logs, checkpoints, evaluation, plot.

Everything per iteration runs in the trainer's one jitted (and seed-vmapped) step; this loop only
moves scalars to the host between iterations.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import platform
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from symrl.files import write_json
from symrl.train.checkpoint import (BEST, CHECKPOINT, CheckpointError, load_checkpoint, read_meta, save_best,
                                    save_checkpoint)
from symrl.train.config import TrainConfig
from symrl.train.logging import RunLogger, plot_rewards
from symrl.train.runfolder import run_lock
from symrl.train.sharding import any_process, is_writer, place_like, to_host
from symrl.train.trainer import Trainer, make_train

CONFIG_JSON = "config.json"
SUMMARY_JSON = "summary.json"
# configuration that may change on --resume (the run is extended, not changed)
# "checkpoint_envs": the boolean that checkpoint_envs_mib replaced, in the config of older checkpoints
_RESUMABLE = {"iterations", "eval_every", "checkpoint_every", "checkpoint_envs", "checkpoint_envs_mib", "devices",
              "fuse_mirror"}


class ResumeError(ValueError):
    """--resume without a checkpoint, or with one from a different run (one line)."""


class Stopped(Exception):
    """The run stopped before `config.iterations` (its time limit, Ctrl-C, SIGTERM) after writing a
    checkpoint of the last completed iteration; ``--resume`` continues it.

    ``written`` False: a run of several processes stopped by a signal that an error came with (see
    `run_training`) writes nothing; `iteration` is then its last checkpoint's (None: none yet)."""

    def __init__(self, out_dir: Path, iteration: int | None, total: int, reason: str, written: bool = True):
        if written:
            what = f"stopped at iteration {iteration}/{total} ({reason}); checkpoint written, --resume continues"
        elif iteration is not None:
            what = f"stopped ({reason}); the checkpoint of iteration {iteration}/{total} is kept, --resume continues"
        else:
            what = f"stopped ({reason}) before its first checkpoint; the same command without --resume starts it"
        super().__init__(f"{out_dir}: {what}")
        self.out_dir, self.iteration, self.total, self.reason, self.written = out_dir, iteration, total, reason, written


class PeerLost(Exception):
    """A multi-process run lost another process (killed, crashed, its host gone): the collective
    this process was in failed. Nothing more is written; the last checkpoint stands, and rerunning
    every process with ``--resume`` continues from it."""

    def __init__(self, out_dir: Path, checkpoint: int | None, total: int, cause: str):
        kept = (f"the checkpoint of iteration {checkpoint}/{total} is kept, every process rerun with --resume "
                f"continues it" if checkpoint is not None else "no checkpoint was written yet")
        super().__init__(f"{out_dir}: process {jax.process_index()} of {jax.process_count()}: another process "
                         f"stopped answering ({cause}); {kept}")
        self.out_dir, self.checkpoint, self.total, self.cause = out_dir, checkpoint, total, cause


@dataclasses.dataclass
class Diverged(Exception):
    """A non-finite loss, gradient norm or parameter after an iteration: the run stops without logging
    or checkpointing that iteration; the checkpoint holds the last finite one (`iteration`)."""

    def __init__(self, out_dir: Path, iteration: int, total: int, quantity: str, seed: int):
        super().__init__(f"{out_dir}: diverged at iteration {iteration + 1}/{total}: non-finite {quantity} "
                         f"(seed {seed}); the checkpoint of iteration {iteration} is kept")
        self.out_dir, self.iteration, self.total, self.quantity, self.seed = out_dir, iteration, total, quantity, seed


# what `_nonfinite` reads of an iteration's metrics, in the order it names them
_WATCHED = ("policy_loss", "value_loss", "entropy", "bounds_loss", "extra_loss", "kl", "grad_norm")
NAN_RESET_WARN = 0.01
"""Warn (once per run) when the rollout's NaN guard resets more than this fraction of an iteration's env steps."""


@dataclasses.dataclass
class RunResult:
    out_dir: Path
    state: Any
    """Final `TrainState`, with a leading seed axis [N]."""
    eval_return: list[float]
    """Deterministic evaluation return per seed at the end."""
    summary: dict[str, Any]


def seed_keys(seed: int, seeds: int):
    """Seed i trains from ``PRNGKey(seed + i)``, so a single run with that key reproduces it."""
    return jnp.stack([jax.random.PRNGKey(seed + i) for i in range(seeds)])


def run_training(config: TrainConfig, env, out_dir: str | Path, *, seeds: int = 1, seed: int = 0, resume: bool = False,
                 progress: bool = True, trainer: Trainer | None = None, task: str | None = None,
                 time_limit: float | None = None, progress_fn=None) -> RunResult:
    """Train `config.method` on `env` for `config.iterations` iterations, N = `seeds` seeds vmapped.

    Writes to `out_dir`: config.json, metrics.csv (one row per iteration and seed; a compare packs a
    finished run's into metrics.csv.gz, which a resume unpacks),
    eval.jsonl, tb/ (TensorBoard), checkpoint.msgpack (every `checkpoint_every` iterations and at
    the end), best.msgpack (each seed's policy at its best evaluation: `save_best`), reward.png and,
    last, summary.json (whose presence marks the run finished). The JSON files and checkpoints are
    replaced whole (`symrl.files.write_atomic`). The run holds the folder's writer lock
    (`run_lock`) throughout: a second writer gets `FolderLocked`. In a multi-process run
    (`symrl.train.distributed`) every process trains its share of the envs and only process 0 writes
    (and locks) `out_dir`; every process reads the same checkpoint on resume. summary.json's
    ``env_steps_per_s`` is over every segment of a
    run that stopped and resumed on the same kind of device (``timed_iterations`` of them; each segment's
    first iteration, which compiles, is left out and its time is ``first_iteration_s``; so is any later
    iteration during which the step compiled again, counted in ``step_recompiles``).

    `time_limit`: seconds of wall time after which the run checkpoints and stops (for job limits:
    rerun with ``resume=True`` to continue).

    `progress_fn(env_steps, metrics)`: called after every iteration and evaluation with the seeds'
    mean of each logged scalar (`RunLogger`), e.g. to log to an experiment tracker (`--wandb`).

    Stopping: SIGTERM and Ctrl-C (SIGINT) while the run is active (`stop_on_signals`) stop it at the
    next iteration boundary, or before summary.json once the last iteration is done, with the
    checkpoint of the last completed iteration. An exception raised once such a signal has arrived is
    that stop, not a failure: `timeout` and a terminal's Ctrl-C signal the whole process group, so the
    signal also kills the compiler's child processes (on GPU, XLA's ptxas: `jax.errors.JaxRuntimeError`
    "ptxas exited with non-zero error code 15") and the compile in progress (the first iteration, an
    evaluation) raises before this loop sees the flag. Such a failure before the first iteration (the
    trainer's set-up and initial state) is done again, as the signal has passed, so that even then a
    checkpoint (of iteration 0) is written. Without a signal, an error surfaces as itself.

    Raises:
        Stopped: the time limit passed or KeyboardInterrupt arrived before the last iteration, or
            SIGTERM or SIGINT arrived at any point before summary.json was written (after the last
            iteration too: during the final checkpoint, evaluation or plot), whether or not an error
            came with it; the checkpoint of the last completed iteration has been written (several
            processes stopped by an error that came with a signal write nothing: the last checkpoint stands).
        Diverged: an iteration gave a non-finite loss, gradient norm or parameter (any seed); the
            checkpoint of the iteration before it has been written, the diverged one is not logged.
        FolderLocked: another process is writing `out_dir`.
        PeerLost: (several processes) another process of the run died or stopped answering.
    """
    out = Path(out_dir)
    with run_lock(out) if is_writer() else contextlib.nullcontext(), stop_on_signals() as stop:
        try:
            return _run(config, env, out, seeds=seeds, seed=seed, resume=resume, progress=progress, trainer=trainer,
                        task=task, time_limit=time_limit, progress_fn=progress_fn, stop=stop)
        except jax.errors.JaxRuntimeError as e:
            if jax.process_count() == 1:
                raise
            raise PeerLost(out, _checkpoint_iteration(out / CHECKPOINT), config.iterations, _first_line(e)) from None


def _first_line(e: Exception, limit: int = 200) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _checkpoint_iteration(ckpt: Path) -> int | None:
    try:
        return int(read_meta(ckpt)["iteration"])
    except (OSError, CheckpointError, KeyError, ValueError, TypeError):
        return None


class _NoLogger:
    """The `RunLogger` of a process that does not write the run folder (process k > 0)."""

    def log(self, *args) -> None:
        pass

    def log_eval(self, *args) -> None:
        pass

    def close(self) -> None:
        pass


def _run(config: TrainConfig, env, out: Path, *, seeds, seed, resume, progress, trainer, task, time_limit,
         progress_fn, stop: StopRequest) -> RunResult:
    stop_at = None if time_limit is None else time.monotonic() + time_limit
    task = task or getattr(env, "spec_name", type(env).__name__)
    meta = run_meta(config, env, task=task, seeds=seeds, seed=seed)
    writer = is_writer()
    # timed iterations and their seconds over every segment of the run on this device (a segment's first
    # iteration, which compiles, left out): the throughput of a run that stopped and resumed is the whole run's
    device, timed_n, timed_s = jax.devices()[0].device_kind, 0, 0.0
    ckpt = out / CHECKPOINT

    def setup():  # -> (state, start, the checkpoint's meta or None)
        nonlocal trainer
        trainer = trainer or make_train(config, env)
        state = trainer.init_seeds(np.asarray(seed_keys(seed, seeds)))  # numpy: the same value on every process
        if not resume:
            return state, 0, None
        if not ckpt.exists():
            raise ResumeError(f"--resume: no checkpoint at {ckpt}")
        try:
            saved = read_meta(ckpt)
            check_same_run(saved, meta, ckpt)
            template = state if saved.get("envs_saved", True) else state.replace(env=())
            restored, _ = load_checkpoint(ckpt, template)
        except CheckpointError as e:
            raise ResumeError(f"--resume: {e}") from None
        placed = placed_like(restored, template)
        # without saved envs, the envs start new episodes from their initial reset
        state = placed if saved.get("envs_saved", True) else placed.replace(env=state.env)
        return state, int(np.asarray(restored.iteration).reshape(-1)[0]), saved

    state, start, saved = _again_after_signals(stop, setup)
    total = config.iterations
    # the periodic evaluation of the checkpoint's iteration, which a stop interrupted: this run does it first
    evaluating = bool(saved and saved.get("eval_due")) and start < total
    if saved is not None and saved.get("timed", {}).get("device") == device:  # the tally goes on across resumes
        timed_n, timed_s = saved["timed"]["iterations"], saved["timed"]["seconds"]
    if writer:
        write_json(out / CONFIG_JSON, meta)

    # a run stopped after its final checkpoint repeats its final evaluation, one stopped during a periodic one
    # that: the one it may have logged goes
    redo = resume and (start == total or evaluating)
    logger = RunLogger(out, resume_from=start if resume else None, progress_fn=progress_fn,
                       evals_through=start - 1 if redo else None) if writer else _NoLogger()
    eval_key = np.asarray(jax.random.PRNGKey(seed + 1_000_003))  # the same evaluation episodes at every evaluation
    per_iter = trainer.env_steps_per_iteration
    bar = None
    if progress and writer:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=start, desc=f"{task} {config.method}", unit="it", dynamic_ncols=True)
    first_time = None
    done = start  # iterations completed and logged; `state` is their state
    warned = False  # the NaN-reset warning, once per run
    compiles = _compile_counter(trainer.step_seeds)
    recompiles = 0  # compiles of the step after this segment's first iteration (none expected)

    def meta_at(iteration: int, eval_due: bool = False) -> dict:  # a checkpoint's meta, with the throughput so far
        timed = {"iterations": timed_n, "seconds": timed_s, "device": device}
        return {**meta, "iteration": iteration, "timed": timed, **({"eval_due": True} if eval_due else {})}

    def periodic_eval(iteration: int) -> None:
        nonlocal evaluating
        evaluating = True  # until best.msgpack has it: a stop before then checkpoints it as due
        returns = _evaluate(trainer, state, eval_key, logger, iteration, per_iter)
        _save_best(out / BEST, state, returns, iteration, meta)
        evaluating = False

    def signal_stop(iteration: int, written: bool = False):
        """An error once a stop signal had arrived (`StopRequest.signalled`): the stop, with the checkpoint of
        `iteration` (`state`; `written`: it is on disk already)."""
        if jax.process_count() > 1:
            # no collective (the checkpoint's gather): another process may be in another one, or gone
            logger.close()
            raise Stopped(out, _checkpoint_iteration(ckpt), total, stop.reason, written=False)
        if written:
            logger.close()
            raise Stopped(out, iteration, total, stop.reason)
        _stop(ckpt, state, meta_at(iteration, evaluating), config, logger, Stopped(out, iteration, total, stop.reason))

    try:
        if evaluating:
            periodic_eval(start)
        for it in range(start, total):
            timed_out = stop_at is not None and time.monotonic() >= stop_at
            if any_process(stop.is_set() or timed_out):  # every process stops at the same iteration
                reason = stop.reason if stop.is_set() else "time limit"
                _stop(ckpt, state, meta_at(done), config, logger, Stopped(out, done, total, reason))
            before = compiles()
            t0 = time.perf_counter()
            new_state, metrics = trainer.step_seeds(state)
            m = to_host(metrics)
            dt = time.perf_counter() - t0
            compiled = compiles() != before
            rows = [{k: float(v[i]) for k, v in m.scalars().items()} for i in range(seeds)]
            bad = _nonfinite(rows, new_state)
            if bad is not None:
                _stop(ckpt, state, meta_at(done), config, logger, Diverged(out, done, total, *bad))
            resets = max(r.get("nan_resets", 0.0) for r in rows)
            if not warned and resets > NAN_RESET_WARN * per_iter:
                warned = True
                print(f"warning: {out}: iteration {it + 1}: the NaN guard reset {resets:.0f} of {per_iter} env steps "
                      f"(more than {NAN_RESET_WARN:.0%}); the env or the policy produces non-finite states",
                      file=sys.stderr)
            logger.log(it + 1, (it + 1) * per_iter, rows)
            state, done = new_state, it + 1
            if first_time is None:
                first_time = dt  # includes compilation
            elif compiled:  # compile time is no throughput
                recompiles += 1
            else:
                timed_n, timed_s = timed_n + 1, timed_s + dt
            if config.eval_every and (it + 1) % config.eval_every == 0 and it + 1 < total:
                periodic_eval(it + 1)
            if config.checkpoint_every and (it + 1) % config.checkpoint_every == 0 and it + 1 < total:
                _save(ckpt, state, meta_at(it + 1), config)
            if bar is not None:
                sps = per_iter * seeds / dt
                ended = [r["episode_return"] for r in rows if not np.isnan(r["episode_return"])]
                ret = f"{np.mean(ended):.2f}" if ended else "n/a"
                bar.set_postfix_str(f"{sps:,.0f} env-steps/s, return {ret}")
                bar.update(1)
    except KeyboardInterrupt:
        _stop(ckpt, state, meta_at(done, evaluating), config, logger, Stopped(out, done, total, "interrupted"))
    except (Stopped, Diverged):
        raise
    except Exception:
        if not stop.signalled():
            raise
        signal_stop(done)
    finally:
        if bar is not None:
            bar.close()

    # the last iteration is done: from here on the checkpoint of `total` stands, and a stop signal (checked
    # between the steps; the handler only sets the flag) stops before summary.json marks the run finished
    def check_stop():  # every process passes the same checks: all stop, or none
        if any_process(stop.is_set()):
            logger.close()
            raise Stopped(out, total, total, stop.reason)

    final_written = False
    try:
        _save(ckpt, state, meta_at(total), config)
        final_written = True
        check_stop()
        returns = _evaluate(trainer, state, eval_key, logger, total, per_iter)
        check_stop()
        _save_best(out / BEST, state, returns, total, meta)
        logger.close()
        check_stop()
        if writer:
            plot_rewards(out, title=f"{task}: {config.method}, {seeds} seed(s)")
        summary = {
            **meta, "iterations": total, "env_steps_per_seed": total * per_iter, "first_iteration_s": first_time,
            "env_steps_per_s": (per_iter * seeds * timed_n / timed_s) if timed_n else None,
            "timed_iterations": timed_n, "step_recompiles": recompiles, "eval_return": returns, "device": device,
            "cpu": cpu_description(),
        }
        check_stop()
        if writer:
            write_json(out / SUMMARY_JSON, summary)
    except Stopped:
        raise
    except Exception:
        if not stop.signalled():
            raise
        signal_stop(total, written=final_written)
    return RunResult(out, state, returns, summary)


def _again_after_signals(stop: StopRequest, fn):
    """`fn()`, done again while each failure came with a new stop signal (`StopRequest.signalled`): the signal
    has passed, and the caller then stops at its first check with what `fn` gave. Without one, or when
    a second try fails with no new signal, the error surfaces."""
    seen = None
    while True:
        try:
            return fn()
        except Exception:
            if not stop.signalled() or stop.signals == seen:
                raise
            seen = stop.signals


def placed_like(restored, template):
    """`restored` (numpy leaves, as `load_checkpoint` returns them) on the devices and with the
    sharding of `template`'s leaves (a freshly initialised state; `symrl.train.sharding.place_like`,
    every process taking its own slices). A plain ``jnp.asarray`` would give
    uncommitted single-device arrays: the first step then compiles for those, and the second,
    getting the step's own committed, mesh-sharded outputs, compiles again (which the throughput
    of every resumed run timed)."""
    return place_like(restored, template)


def _compile_counter(fn):
    """A function returning how many programs the jitted `fn` has compiled so far (0 where it is not
    a jitted function, e.g. a wrapper in a test)."""
    size = getattr(fn, "_cache_size", None)
    return size if callable(size) else (lambda: 0)


@jax.jit
def _params_finite(params):
    """[N] bool: every parameter of seed i is finite (`params` with a leading seed axis)."""
    leaves = [jnp.isfinite(x).reshape(x.shape[0], -1).all(axis=1) for x in jax.tree_util.tree_leaves(params)]
    return jnp.stack(leaves).all(axis=0)


def _nonfinite(rows: list[dict[str, float]], state) -> tuple[str, int] | None:
    """(quantity, seed) of the first non-finite loss term, gradient norm or parameter, or None. Reads
    values only: what the trainer computes is unchanged."""
    for k in _WATCHED:
        for i, r in enumerate(rows):
            if k in r and not np.isfinite(r[k]):
                return ("gradient norm" if k == "grad_norm" else k), i
    finite = np.asarray(to_host(_params_finite(state.params))).reshape(-1)
    if not finite.all():
        return "parameters", int(np.argmin(finite))
    return None


def cpu_description() -> str:
    """The host CPU: model, cores and the widest vector instruction set XLA's CPU backend may use,
    e.g. ``"AMD EPYC, 2 cores, AVX2"``. XLA compiles for the host's instruction set, so the float
    rounding of a CPU run (and a chaotic task's trajectory after it) is reproduced bit for bit only
    where this matches; ``XLA_FLAGS=--xla_cpu_max_isa=...`` caps it and is named when set."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        info = Path("/proc/cpuinfo").read_text()
        model = re.search(r"^model name\s*:\s*(.+)$", info, re.M).group(1).strip()
        flags = set(re.search(r"^flags\s*:\s*(.+)$", info, re.M).group(1).split())
    except (OSError, AttributeError):
        pass
    isa = next((name for name, flag in (("AVX-512", "avx512f"), ("AVX2", "avx2"), ("AVX", "avx"), ("SSE4.2", "sse4_2"))
                if flag in flags), None)
    cap = re.search(r"--xla_cpu_max_isa=(\S+)", os.environ.get("XLA_FLAGS", ""))
    return ", ".join(x for x in (model, f"{os.cpu_count()} cores", isa) if x) + (
        f" (XLA capped at {cap.group(1)})" if cap else "")


class StopRequest(threading.Event):
    """Set by the first stop signal while `stop_on_signals` is active."""

    def __init__(self):
        super().__init__()
        self.reason: str | None = None
        """The first signal's name: ``"SIGTERM"`` or ``"SIGINT"``."""
        self.signals = 0
        """How many stop signals arrived (a second SIGINT is not one: it raises KeyboardInterrupt)."""

    def request(self, reason: str) -> None:
        self.reason = self.reason or reason
        self.signals += 1
        self.set()

    def signalled(self) -> bool:
        """Whether a stop signal has arrived, asked once an exception was raised (`run_training`: the
        signal that stops a run also reaches the compiler's child processes, and a compile that lost
        one raises). The signal reaches this process in the same ``kill(2)``, before the child's death
        can be noticed; its Python handler (which sets the flag) runs only between bytecodes of the
        main thread, perhaps not yet when the error leaves XLA's C++, but at the latest on entering a
        Python function: this one."""
        return self.is_set()


_STOP_SIGNALS = {signal.SIGTERM: "SIGTERM", signal.SIGINT: "SIGINT"}
# one request per active `stop_on_signals`, innermost last: a signal sets them all
_WATCHES: list[StopRequest] = []
_PREVIOUS: dict[int, Any] = {}  # the handlers that `stop_on_signals` replaced, back when the outermost ends


@contextlib.contextmanager
def stop_on_signals():
    """While active, SIGTERM (``kill``, ``timeout``, a job scheduler's limit) and SIGINT (Ctrl-C)
    set the yielded `StopRequest` instead of ending the process or raising KeyboardInterrupt; the
    training loop stops at the next iteration boundary with a checkpoint, as the time limit does,
    or, once the last iteration is done, before writing summary.json (and an error raised once a
    signal has arrived is that stop: `run_training`).

    SIGINT too, rather than KeyboardInterrupt: that is raised at whatever bytecode the main thread
    is at (inside jax, the logger, a checkpoint's write), only once a compile or a step running in
    C++ returns, and races an error from a compile whose ptxas the same Ctrl-C killed; a flag
    stops the same way at every point. A second Ctrl-C, once a stop is requested, is the previous
    handler's (KeyboardInterrupt, as without this). A SIGINT that is ignored stays ignored (a
    background ``nohup ... &`` run: SIGTERM stops it).

    Nested uses (the CLI, then `run_training`) share one handler: a signal sets every active
    request, and a new one starts set if an enclosing one is. Main thread only (elsewhere the
    request never fires); the previous handlers are back when the outermost ends."""
    hit = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield hit
        return
    for w in _WATCHES:
        if w.is_set():
            hit.reason = w.reason
            hit.set()
            break
    if not _WATCHES:
        for sig in _STOP_SIGNALS:
            if sig == signal.SIGINT and signal.getsignal(sig) is signal.SIG_IGN:
                continue
            _PREVIOUS[sig] = signal.signal(sig, _on_signal)
    _WATCHES.append(hit)
    try:
        yield hit
    finally:
        if len(_WATCHES) == 1:  # the outermost: its handlers go back before its request goes
            for sig, previous in _PREVIOUS.items():
                # None: a handler that C code installed, which Python cannot reinstall
                signal.signal(sig, signal.SIG_DFL if previous is None else previous)
            _PREVIOUS.clear()
        _WATCHES.remove(hit)


def _on_signal(signum, frame):
    if signum == signal.SIGINT and any(w.is_set() for w in _WATCHES):  # Ctrl-C again: the previous handler's
        previous = _PREVIOUS.get(signum)
        if callable(previous):
            return previous(signum, frame)
        raise KeyboardInterrupt
    for w in _WATCHES:
        w.request(_STOP_SIGNALS[signum])


def envs_checkpointed(state, config: TrainConfig) -> bool:
    """Whether checkpoints hold the envs mid-episode: their state is within `config.checkpoint_envs_mib`."""
    return sum(x.nbytes for x in jax.tree_util.tree_leaves(state.env)) <= config.checkpoint_envs_mib * 2**20


def _save(ckpt: Path, state, meta: dict, config: TrainConfig) -> None:
    """The whole state, or without the envs mid-episode (see `envs_checkpointed`). Every process
    calls this (the envs split over processes are gathered); process 0 writes the file."""
    saved = envs_checkpointed(state, config)
    host = to_host(state if saved else state.replace(env=()))
    if is_writer():
        save_checkpoint(ckpt, host, {**meta, "envs_saved": saved})


def _save_best(path: Path, state, returns, iteration: int, meta: dict) -> None:
    """`save_best` on process 0 (every process calls this; the policy's arrays are replicated)."""
    policy = to_host(state.replace(env=()))
    if is_writer():
        save_best(path, policy, returns, iteration, meta)


def _stop(ckpt: Path, state, meta: dict, config: TrainConfig, logger: RunLogger, error: Exception):
    _save(ckpt, state, meta, config)
    logger.close()
    raise error


def _evaluate(trainer: Trainer, state, key, logger: RunLogger, iteration: int, per_iter: int) -> list[float]:
    ret, length = to_host(trainer.evaluate_seeds(state, key))
    returns = [float(r) for r in np.atleast_1d(ret)]
    logger.log_eval(iteration, iteration * per_iter, returns, [float(n) for n in np.atleast_1d(length)])
    return returns


def env_params(env) -> dict | None:
    """The env's parameters (the spec's ``[env]`` with any overrides) as a dict, for config.json and
    the resume check; None for an env without a params dataclass."""
    params = getattr(env, "params", None)
    return dataclasses.asdict(params) if dataclasses.is_dataclass(params) else None


def run_meta(config: TrainConfig, env, *, task: str, seeds: int, seed: int) -> dict:
    """What identifies a run: written to its config.json and checkpoints, and compared on resume.
    ``spec_hash``: the `symrl.symmetry.spec_hash` of the env's spec (absent for an env without one),
    which `symrl.policy.load` compares with the spec it loads the policy under."""
    from symrl.symmetry import Spec, spec_hash

    spec = getattr(env, "spec", None)
    return {"task": task, "method": config.method, "seeds": seeds, "seed": seed, "config": config.to_dict(),
            "env": env_params(env), **({"spec_hash": spec_hash(spec)} if isinstance(spec, Spec) else {})}


def check_same_run(saved: dict, meta: dict, path: Path, prefix: str = "--resume: ") -> None:
    """Raise `ResumeError` (one line: `prefix`, `path`, the first field that differs) unless `saved`
    (a checkpoint's or config.json's `run_meta`) is the run `meta` describes, up to the settings a
    resumed run may change (`iterations`, logging, devices), and a checkpoint's iteration is within
    this run's `iterations`."""
    meta = json.loads(json.dumps(meta))  # as the checkpoint stores it (e.g. a tuple parameter as a list)
    for k in ("task", "method", "seeds", "seed"):
        if saved.get(k) != meta[k]:
            raise ResumeError(f"{prefix}{path} is from {k} {saved.get(k)!r}, this run has {meta[k]!r}")
    budget = meta["config"].get("iterations")
    if budget is not None and saved.get("iteration", 0) > budget:  # a checkpoint's: it would log past the budget
        raise ResumeError(f"{prefix}{path} is at iteration {saved['iteration']}, past this run's iterations={budget}")
    tables = [("", saved.get("config", {}), meta["config"], _RESUMABLE)]
    if saved.get("env") is not None and meta.get("env") is not None:  # older records have no env parameters
        tables.append(("env parameter ", saved["env"], meta["env"], ()))
    for what, old, new, may_change in tables:
        for k in sorted(set(old) | set(new)):
            if k not in may_change and old.get(k) != new.get(k):
                raise ResumeError(f"{prefix}{path} was trained with {what}{k}={old.get(k)!r}, "
                                  f"this run has {new.get(k)!r}")
