"""`symrl audit`: check a task's symmetry spec before training."""

from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser(
        "audit", help="check symmetry specs (static algebraic checks, Rust verifier)",
        description="Check one or more symmetry specs. Exit 0 if every check passes, 1 if one fails, "
                    "2 on bad input.",
    )
    p.add_argument("tasks", nargs="*", metavar="TASK_OR_SPEC", help="task name (tasks/<name>.toml) or a .toml path")
    p.add_argument("--all", action="store_true", help="audit every shipped spec (tasks/ and tasks/paper/)")
    p.add_argument("--static", action="store_true",
                   help="only the algebraic checks of the operators (default: static, then the rollout audit)")
    p.add_argument("--samples", type=int, default=256, metavar="N", help="rollout audit: sampled states (default 256)")
    p.add_argument("--policy", metavar="CKPT", help="rollout audit: a `sym` checkpoint instead of random parameters")
    p.add_argument("--allow-spec-change", action="store_true",
                   help="rollout audit: use a --policy whose checkpoint records another hash of the spec (joint "
                        "table, observation blocks) than the audited one; without it, exit 2")
    p.add_argument("--seed", type=int, default=0, help="rollout audit: PRNG seed (default 0)")
    p.add_argument("--env", metavar="TASK",
                   help="rollout audit: sample this registered task instead of the one each spec names "
                        "(e.g. a paper transcription against the runnable task)")
    p.add_argument("--fix", action="store_true",
                   help="write the nearest symmetric operator as <name>.fixed.toml beside a failing spec (an MJX "
                        "task's joint rows: the table derived from the model's kinematics)")
    p.add_argument("--json", action="store_true", help="print the reports as JSON instead of tables")
    p.set_defaults(func=run)


def run(args) -> int:
    from symrl.audit.static import audits_to_json, static_audit
    from symrl.errors import UsageError
    from symrl.symmetry import spec_files

    targets = [str(p) for p in spec_files()] if args.all else args.tasks
    if not targets:
        raise UsageError("symrl audit: name a task or spec file, or pass --all")
    audits = [static_audit(t) for t in targets]  # a SpecError stops here: exit 2, nothing printed
    if not args.static:
        return _rollout(args, targets, audits)
    if args.json:
        print(audits_to_json(audits), file=args.stdout)
    else:
        print("\n\n".join(a.render() for a in audits))
        failed = [a.spec.name for a in audits if not a.passed]
        print(f"\n{len(audits) - len(failed)}/{len(audits)} specs pass"
              + (f"; failing: {', '.join(failed)}" if failed else ""))
    sys.stdout.flush()
    return 0 if all(a.passed for a in audits) else 1


def _rollout(args, targets, audits) -> int:
    import json
    from pathlib import Path

    from symrl.audit.rollout import rollout_audit
    from symrl.envs import UnknownEnvError, names
    from symrl.errors import UsageError
    from symrl.symmetry import SpecError

    if args.samples < 8:
        raise UsageError(f"symrl audit: --samples must be at least 8, got {args.samples}")
    if args.env and args.env not in names():
        raise UsageError(f"symrl audit: --env {args.env}: not a registered task; valid: {', '.join(names())}")
    if args.policy and not Path(args.policy).is_file():
        raise UsageError(f"symrl audit: --policy {args.policy}: no such file")
    targets = [t for t, a in zip(targets, audits) if a.spec.name in names()] if args.all else targets
    audits = [a for a in audits if a.spec.name in names()] if args.all else audits
    results = []
    for t, a in zip(targets, audits):
        from symrl.audit.model import with_model_check  # the model's own symmetry (docs/audits/model-symmetry.md)

        a = with_model_check(a)
        try:
            r = rollout_audit(t, samples=args.samples, policy=args.policy, seed=args.seed, env=args.env,
                              allow_spec_change=args.allow_spec_change)
        except UnknownEnvError as e:
            raise UsageError(f"symrl audit: {e}") from None
        except SpecError:  # a model file MuJoCo cannot parse: its own one line
            raise
        except ValueError as e:  # a checkpoint that does not fit the task
            raise UsageError(f"symrl audit: {e}") from None
        results.append((a, r))
    written = []
    if args.fix:
        for a, r in results:
            if r.fixed_toml is not None:
                src = Path(r.spec.path)
                dst = src.with_name(src.stem + ".fixed.toml")
                dst.write_text(r.fixed_toml)
                rows = list(dict.fromkeys(f"{'block' if c['kind'] == 'obs' else 'joint'} {c['name']}"
                                          for c in r.changed))
                written.append(f"{dst} ({len(rows)} rows changed: {', '.join(rows)})")
    if args.json:
        print(json.dumps([{"static": a.to_dict(), "rollout": r.to_dict()} for a, r in results], indent=2),
              file=args.stdout)
        for w in written:
            print(f"wrote {w}", file=sys.stderr)
    else:
        for a, r in results:
            print(a.render())
            print(r.render())
            print()
        failed = [a.spec.name for a, r in results if not (a.passed and r.passed)]
        for w in written:
            print(f"wrote {w}")
        print(f"{len(results) - len(failed)}/{len(results)} specs pass"
              + (f"; failing: {', '.join(failed)}" if failed else ""))
    sys.stdout.flush()
    return 0 if all(a.passed and r.passed for a, r in results) else 1
