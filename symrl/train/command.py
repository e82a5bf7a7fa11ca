"""`symrl train TASK --method M`: train one method on one task (N seeds vmapped in one process)."""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path

from symrl.methods import METHOD_NAMES
from symrl.train import distributed
from symrl.train.config import add_override_arguments


def register(sub) -> None:
    p = sub.add_parser(
        "train", help="train a policy (ppo, aug, emlp, marl, sym, mirror) on a task",
        description="Train METHOD on TASK with the task's [train] defaults. Runs the static symmetry audit "
                    "first and refuses a failing spec (exit 1) unless --no-audit. Exit 2 on bad input, or when "
                    "another process is writing the run folder (one line names its PID; the lock a killed process "
                    "left is taken over); exit 3 when stopped by --time-limit, Ctrl-C or SIGTERM (SIGTERM or "
                    "Ctrl-C at any point, during a compile and after the last iteration too: a checkpoint is "
                    "written; --resume continues); exit 4 "
                    "when it diverged (a non-finite loss, gradient or parameter: one line names the iteration and "
                    "the quantity; the checkpoint of the last finite iteration is kept); exit 5 in a "
                    "multi-process run when another process dies or stops answering (one line; the last "
                    "checkpoint is kept).",
    )
    p.add_argument("task", metavar="TASK", help="registered task name (tasks/<TASK>.toml)")
    p.add_argument("--method", required=True, choices=METHOD_NAMES)
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="train N seeds in one process (vmapped)")
    p.add_argument("--seed", type=int, default=0, help="seed i uses PRNGKey(seed + i) (default 0)")
    add_override_arguments(p)
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/<TASK>-<METHOD>)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's last checkpoint")
    p.add_argument("--no-audit", action="store_true", help="skip the static symmetry audit")
    p.add_argument("--audit", action="store_true",
                   help="also run the rollout symmetry audit (`symrl audit`) first and refuse a failing one "
                        "unless --no-audit")
    p.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="checkpoint and stop after this much wall time (exit 3); --resume continues")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--wandb", metavar="PROJECT",
                   help="also log every iteration to Weights & Biases project PROJECT (needs wandb; "
                        "WANDB_MODE=offline keeps the run local)")
    distributed.add_arguments(p)
    p.set_defaults(func=run)


def _wandb(project: str, out: Path, args):
    """(progress_fn, finish) logging to a Weights & Biases run named after the run folder in
    `project`, its files under ``<out>/wandb``; its config is the task, method and seeds (the run
    folder's config.json holds the rest)."""
    from symrl.errors import UsageError

    try:
        import wandb
    except ModuleNotFoundError:
        raise UsageError("symrl train: --wandb needs the wandb package: pip install wandb") from None
    run = wandb.init(project=project, name=out.name, dir=str(out), reinit=True,
                     config={"task": args.task, "method": args.method, "seeds": args.seeds, "seed": args.seed})

    def progress_fn(env_steps: int, metrics: dict) -> None:
        run.log(metrics, step=int(env_steps))

    return progress_fn, run.finish


def _audit(task: str) -> int | None:
    """Exit status 1 if the static audit fails, else None (passed, or not available)."""
    try:
        from symrl.audit import static_audit
    except ModuleNotFoundError as e:
        if e.name and "symrl.audit".startswith(e.name):
            return None
        raise
    try:
        report = static_audit(task)
    except RuntimeError as e:  # the native verifier is not built
        print(f"warning: static audit not run: {e}", file=sys.stderr)
        return None
    if not report.passed:
        failed = [c.name for c in report.checks if not c.passed]
        print(f"error: {task}: static symmetry audit failed ({', '.join(failed)}); see `symrl audit {task} --static`, "
              f"or pass --no-audit", file=sys.stderr)
        return 1
    return None


def _rollout_audit(task: str) -> int | None:
    """Exit status 1 if the rollout audit fails (its report on stdout, one line on stderr), else None."""
    from symrl.audit.rollout import rollout_audit

    try:
        report = rollout_audit(task)
    except RuntimeError as e:  # the native verifier is not built
        print(f"warning: rollout audit not run: {e}", file=sys.stderr)
        return None
    print(report.render())
    if not report.passed:
        failed = [r.name for r in report.rows if not (r.passed or r.info)]
        print(f"error: {task}: rollout symmetry audit failed ({', '.join(failed)}); see `symrl audit {task}`, "
              f"or pass --no-audit to train anyway", file=sys.stderr)
        return 1
    return None


def run(args) -> int:
    from symrl.envs import EnvParamError, UnknownEnvError, load, names
    from symrl.errors import UsageError
    from symrl.symmetry import SpecError
    from symrl.train.config import ConfigError, TrainConfig, cli_overrides, env_overrides, resolve_group

    if args.task not in names():
        raise UsageError(f"symrl train: unknown task {args.task!r}; valid: {', '.join(names())}")
    if args.seeds < 1:
        raise UsageError(f"symrl train: --seeds must be at least 1, got {args.seeds}")
    if not 0 <= args.seed <= 2**31 - args.seeds:  # PRNGKey(seed + i) for i < seeds
        raise UsageError(f"symrl train: --seed must be in [0, {2**31 - args.seeds}], got {args.seed}")
    if args.time_limit is not None and not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise UsageError(f"symrl train: --time-limit must be a positive number of seconds, got {args.time_limit}")
    try:  # before anything touches a device
        distributed.initialize(args)
    except distributed.DistributedError as e:
        raise UsageError(f"symrl train: {e}") from None
    try:
        overrides = cli_overrides(args.set, method=args.method, iterations=args.iterations, num_envs=args.num_envs,
                                  devices=args.devices, group=args.group)
        env = load(args.task, **env_overrides(args.env))
        config = TrainConfig.from_spec(env.spec, overrides)
    except (ConfigError, EnvParamError, UnknownEnvError) as e:
        raise UsageError(f"symrl train: {e}") from None
    try:
        config = config.replace(group=resolve_group(env.spec, config.group))
    except SpecError as e:  # --group names a generator the spec does not have
        raise UsageError(f"symrl train: --group: {e}") from None
    from symrl.train.loop import env_params

    for k, v in (env_params(env) or {}).items():  # the env's own checks cover types; these, values
        if isinstance(v, float) and not math.isfinite(v):
            raise UsageError(f"symrl train: env parameter {k!r} must be finite, got {v}")
        if k == "episode_length" and v < 1:
            raise UsageError(f"symrl train: env parameter 'episode_length' must be at least 1, got {v}")

    out = Path(args.out or Path("runs") / f"{args.task}-{args.method}")
    from symrl.train.checkpoint import CHECKPOINT
    from symrl.train.loop import stop_on_signals
    from symrl.train.runfolder import FolderLocked, run_lock
    from symrl.train.sharding import is_writer

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a file of that name, /proc/..., no permission
        raise UsageError(f"symrl train: --out {out}: cannot create the run folder ({e.strerror or e})") from None
    with contextlib.ExitStack() as stack:
        try:  # one writer per run folder, from here to the end (process 0 of a multi-process run)
            if is_writer():
                stack.enter_context(run_lock(out))
        except FolderLocked as e:
            raise UsageError(f"symrl train: {e}") from None
        except OSError as e:
            raise UsageError(f"symrl train: --out {out}: cannot write its lock file ({e.strerror or e})") from None
        if not args.resume and (out / CHECKPOINT).exists():
            raise UsageError(f"symrl train: {out} already holds a run; pass --resume or another --out")
        stop = stack.enter_context(stop_on_signals())
        return _train(args, config, env, out, stop)


def _train(args, config, env, out: Path, stop) -> int:
    """The audits, then the run in `out` (whose lock the caller holds); exit status. SIGTERM or Ctrl-C
    (`stop`, `symrl.train.loop.stop_on_signals`) from here on is exit 3 with the checkpoint written, also
    when it arrives after the run's last file (summary.json) was written."""
    from symrl.errors import UsageError
    from symrl.train.config import ConfigError
    from symrl.train.loop import Diverged, PeerLost, ResumeError, Stopped, run_training
    from symrl.train.sharding import is_writer

    if not args.no_audit:
        try:
            status = _audit(args.task)
            if status is None and args.audit:
                status = _rollout_audit(args.task)
        except Exception:
            if not stop.signalled():
                raise
            # the stop signal killed a compile's child (run_training): the run only checkpoints and stops,
            # and its --resume audits again
            status = None
        if status is not None:
            return status
    progress_fn, finish = _wandb(args.wandb, out, args) if args.wandb and is_writer() else (None, None)
    try:
        result = run_training(config, env, out, seeds=args.seeds, seed=args.seed, resume=args.resume,
                              progress=not args.no_progress, task=args.task, time_limit=args.time_limit,
                              progress_fn=progress_fn)
    except (ResumeError, ConfigError) as e:  # ConfigError: e.g. num_envs does not divide over --devices
        raise UsageError(f"symrl train: {e}") from None
    except Stopped as e:
        print(f"symrl train: {e}", file=sys.stderr)
        return 3
    except Diverged as e:
        print(f"error: symrl train: {e}", file=sys.stderr)
        return 4
    except PeerLost as e:
        print(f"error: symrl train: {e}", file=sys.stderr)
        distributed.exit_now(5)
    finally:
        if finish is not None:
            finish()
    rets = ", ".join(f"{r:.2f}" for r in result.eval_return)
    if stop.is_set():  # after summary.json: the run is complete, the signal still says stop
        print(f"symrl train: {out}: {stop.reason} after the last iteration; the run is complete (checkpoint and "
              f"summary written), deterministic eval return per seed [{rets}]", file=sys.stderr)
        return 3
    print(f"{args.task} {args.method}: deterministic eval return per seed [{rets}]; run folder {out}")
    return 0
