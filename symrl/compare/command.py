"""`symrl compare TASK --methods ppo,aug,emlp,marl,sym --seeds 5`: the paper's comparison on one task;
`symrl summary DIR...`: one table and figure over several such comparisons."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from symrl.train import distributed
from symrl.train.config import add_override_arguments


def register(sub) -> None:
    p = sub.add_parser(
        "compare", help="train several methods x seeds on a task; write Table 3-style tables and Figures 4-6",
        description="Train each method (seeds vmapped) on TASK, then compute the paper's metrics (§3.4): highest "
                    "reward normalised by PPO's, steps-to-threshold at 50/75/90/100% of PPO's highest reward, "
                    "mean ± std and bootstrap 95% CIs. A killed compare resumes where it stopped. `aug` is left "
                    "out on asymmetric tasks, as in the paper. Exit 2: bad input, or another process is writing --out "
                    "(one line names its PID). Exit 3: stopped at --time-limit, Ctrl-C or SIGTERM (the report "
                    "holds the curves so far). Exit 4: a method diverged (non-finite loss, gradient or "
                    "parameter): the report marks it, unranked; the other methods still train. Exit 5: in a "
                    "multi-process run, another process died or stopped answering (one line; the running "
                    "method's last checkpoint is kept, the same command resumes).",
    )
    p.add_argument("task", metavar="TASK")
    p.add_argument("--methods", default="ppo,aug,emlp,marl,sym,mirror",
                   help="comma-separated (default: the paper's five and mirror); must include ppo unless "
                        "--out holds it already: methods trained there before stay in the report")
    p.add_argument("--seeds", type=int, default=5, metavar="N")
    p.add_argument("--seed", type=int, default=0, help="seed i uses PRNGKey(seed + i)")
    add_override_arguments(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default results/<TASK>)")
    p.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="stop after this much wall time (checkpointed; exit 3); the same command resumes")
    p.add_argument("--report-only", action="store_true",
                   help="train nothing: rewrite the tables and figures in --out from its stored curves and "
                        "compare.json")
    p.add_argument("--gait-episodes", type=int, metavar="N",
                   help="on a walking task, deterministic episodes per seed whose gait symmetry the report shows "
                        "(default 4; 0: none)")
    p.add_argument("--no-progress", action="store_true")
    distributed.add_arguments(p)
    p.set_defaults(func=run)

    s = sub.add_parser(
        "summary", help="one Table 3 and Figures 5-6 over several compare folders",
        description="Gather the comparisons in DIR... (folders `symrl compare` wrote) into one table, CSV and bar "
                    "charts, a group of rows per folder, each normalised by its own PPO (a folder that --pool wrote "
                    "counts as one, its seeds pooled); with --pool, folders of one comparison on disjoint seeds as "
                    "one group of rows. Trains nothing.",
    )
    s.add_argument("folders", nargs="+", metavar="DIR")
    s.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (summary.md, .csv, .json, figures); left out of DIR... where a glob matches it")
    s.add_argument("--pool", action="store_true",
                   help="the folders are one comparison run on disjoint seeds (--seed 0, --seed 5, ...): pool their "
                        "seeds into one group of rows, normalised by the pooled PPO")
    s.set_defaults(func=run_summary)


def run(args) -> int:
    from symrl.envs import EnvParamError, names
    from symrl.envs.registry import UnknownEnvError
    from symrl.errors import UsageError
    from symrl.methods import METHOD_NAMES
    from symrl.train.config import ConfigError, cli_overrides, env_overrides

    if args.task not in names():
        raise UsageError(f"symrl compare: unknown task {args.task!r}; valid: {', '.join(names())}")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHOD_NAMES]
    if bad or not methods:
        raise UsageError(f"symrl compare: --methods: unknown method {bad[0] if bad else ''!r}; "
                         f"valid: {', '.join(METHOD_NAMES)}")
    if args.seeds < 1:
        raise UsageError(f"symrl compare: --seeds must be at least 1, got {args.seeds}")
    try:
        overrides = cli_overrides(args.set, iterations=args.iterations, num_envs=args.num_envs, devices=args.devices,
                                  group=args.group)
        env = env_overrides(args.env)
    except ConfigError as e:
        raise UsageError(f"symrl compare: {e}") from None
    from symrl.compare.runner import CompareFolderError, run_compare
    from symrl.symmetry import SpecError
    from symrl.train.runfolder import FolderLocked

    out_dir = Path(args.out or Path("results") / args.task)
    if args.report_only:
        return _report_only(args.task, out_dir)
    try:  # before anything touches a device
        distributed.initialize(args)
    except distributed.DistributedError as e:
        raise UsageError(f"symrl compare: {e}") from None
    from symrl.train.loop import PeerLost
    from symrl.train.sharding import is_writer

    if args.gait_episodes is not None and args.gait_episodes < 0:
        raise UsageError(f"symrl compare: --gait-episodes must be 0 or more, got {args.gait_episodes}")
    gait = {} if args.gait_episodes is None else {"gait_episodes": args.gait_episodes}
    try:
        result = run_compare(args.task, methods, seeds=args.seeds, seed=args.seed, out_dir=out_dir, overrides=overrides,
                             env=env, progress=not args.no_progress, command=_command(args, methods, out_dir),
                             time_limit=args.time_limit, **gait)
    except (ConfigError, EnvParamError, CompareFolderError, UnknownEnvError, FolderLocked) as e:
        raise UsageError(f"symrl compare: {e}") from None
    except SpecError:  # a spec the env refuses, a model MuJoCo cannot parse: one line, exit 2 (symrl.cli)
        raise
    except ValueError as e:  # e.g. no PPO episode finished within the budget: nothing to normalise by
        print(f"error: symrl compare: {e}", file=sys.stderr)
        return 1
    except PeerLost as e:
        print(f"error: symrl compare: {e}", file=sys.stderr)
        distributed.exit_now(5)
    meta = result["meta"]
    if not is_writer():  # the exit status is process 0's, which reports
        print(f"symrl compare: {distributed.describe()}: trained; process 0 writes the report in {out_dir}")
        return 4 if meta.get("diverged") else 3 if not meta["complete"] or result.get("stopped") else 0
    _print_written(result)
    if not result["files"]:
        print(f"symrl compare: no table: no ppo episode has ended yet (curves so far in {out_dir}); "
              "run more iterations", file=sys.stderr)
        if meta["complete"]:
            return 1
    if meta.get("diverged"):
        what = ", ".join(f"{m} at iteration {d['iteration']} (non-finite {d['quantity']})"
                         for m, d in meta["diverged"].items())
        print(f"error: symrl compare: diverged: {what}; marked in the report, not ranked", file=sys.stderr)
        return 4
    if not meta["complete"]:
        done = ", ".join(f"{m} {meta['done'].get(m, 0)}/{meta['iterations']}" for m in meta["methods"])
        print(f"symrl compare: stopped before the end ({done}); the same command resumes", file=sys.stderr)
        return 3
    if result.get("stopped"):
        print(f"symrl compare: {result['stopped']} after the last method finished; the report is complete",
              file=sys.stderr)
        return 3
    return 0


def _command(args, methods: list[str], out_dir: Path) -> str:
    """The command that trains what this call trains, for the report: its settings, not how the call
    was scheduled (``--time-limit``, ``--no-progress`` and ``--devices`` change no result)."""
    words = ["symrl", "compare", args.task, "--methods", ",".join(methods), "--seeds", str(args.seeds)]
    if args.seed:
        words += ["--seed", str(args.seed)]
    for flag, value in (("--iterations", args.iterations), ("--num-envs", args.num_envs),
                        ("--group", args.group), ("--gait-episodes", args.gait_episodes)):
        if value is not None:
            words += [flag, str(value)]
    words += [w for kv in args.set for w in ("--set", kv)] + [w for kv in args.env for w in ("--env", kv)]
    return shlex.join(words + ["--out", str(out_dir)])


def _print_written(result: dict) -> None:
    if result["files"]:
        print(Path(result["files"]["markdown"]).read_text())
        print("wrote " + ", ".join(str(p) for p in result["files"].values()))


def _report_only(task: str, out_dir: Path) -> int:
    from symrl.compare.runner import CompareFolderError, rewrite_report
    from symrl.errors import UsageError

    from symrl.train.runfolder import FolderLocked

    try:
        result = rewrite_report(out_dir, task)
    except (CompareFolderError, FolderLocked) as e:
        raise UsageError(f"symrl compare: --report-only: {e}") from None
    except ValueError as e:  # e.g. PPO's curves give no scale to normalise by
        print(f"error: symrl compare: {e}", file=sys.stderr)
        return 1
    _print_written(result)
    if not result["files"]:
        print(f"symrl compare: no table: no ppo episode has ended in {out_dir}", file=sys.stderr)
        return 1
    return 0


def run_summary(args) -> int:
    from symrl.compare.runner import CompareFolderError, pool, summarise
    from symrl.errors import UsageError

    from symrl.train.runfolder import FolderLocked

    try:
        result = (pool if args.pool else summarise)(args.folders, args.out)
    except (CompareFolderError, FolderLocked) as e:
        raise UsageError(f"symrl summary: {e}") from None
    _print_written(result)
    return 0
