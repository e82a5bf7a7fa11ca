"""`symrl tasks`: the registered tasks with their observation and action sizes (read from the specs)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("tasks", help="list the registered tasks (obs/action dims, symmetric or not)",
                       description="List every registered task with its spec's observation and action dimensions.")
    p.set_defaults(func=run)


def run(args) -> int:
    from symrl.envs import names
    from symrl.symmetry import load_spec

    rows = [("task", "obs", "act", "half", "mode", "spec")]
    for n in names():
        s = load_spec(n, warn=False)
        rows.append((n, str(s.obs_dim), str(s.act_dim), str(s.operators().half_dim), s.mode, s.path))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip())
    return 0
