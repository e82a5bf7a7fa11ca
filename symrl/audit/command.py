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
                   help="algebraic checks of the operators (the rollout audit of issue #5 is not built yet)")
    p.add_argument("--json", action="store_true", help="print the reports as JSON instead of tables")
    p.set_defaults(func=run)


def run(args) -> int:
    from symrl.audit.static import audits_to_json, static_audit
    from symrl.cli import UsageError
    from symrl.symmetry import spec_files

    if not args.static:
        raise UsageError("symrl audit: only the static audit exists so far; run with --static")
    targets = [str(p) for p in spec_files()] if args.all else args.tasks
    if not targets:
        raise UsageError("symrl audit: name a task or spec file, or pass --all")
    audits = [static_audit(t) for t in targets]  # a SpecError stops here: exit 2, nothing printed
    if args.json:
        print(audits_to_json(audits))
    else:
        print("\n\n".join(a.render() for a in audits))
        failed = [a.spec.name for a in audits if not a.passed]
        print(f"\n{len(audits) - len(failed)}/{len(audits)} specs pass" + (f"; failing: {', '.join(failed)}" if failed else ""))
    sys.stdout.flush()
    return 0 if all(a.passed for a in audits) else 1
