"""Per-module counts of a mutation run (bench/mutation_run.py's JSON records).

    python bench/mutation_summary.py BEFORE.json [AFTER.json]

One Markdown row per module: mutants, killed, survived, timeout and the kill rate; with AFTER (a run over
BEFORE's survivors only, `--only-survivors`), the kill rate after as well, a mutant killed before counting
as killed after (the after tests include the before tests). Then the survivors left, one line each."""

from __future__ import annotations

import json
import sys
from collections import defaultdict


def _key(r):
    return r["module"], r["line_number"], r["index"]


def main(before: str, after: str | None = None) -> None:
    rows = json.load(open(before))
    later = {_key(r): r for r in json.load(open(after))} if after else {}
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    left = []
    for r in rows:
        c = counts[r["module"]]
        c["mutants"] += 1
        c[r["status"]] += 1
        final = r if r["status"] == "killed" else later.get(_key(r), r)
        c["after_killed"] += final["status"] == "killed"
        if final["status"] != "killed":
            left.append(final)
    head = "| module | mutants | killed | survived | timeout | killed % |"
    print(head + (" killed % after | survivors after |" if after else ""))
    print("|---" * (6 + 2 * bool(after)) + "|")
    for module, c in sorted(counts.items()):
        line = (f"| {module} | {c['mutants']} | {c['killed']} | {c['survived']} | {c['timeout']} | "
                f"{100 * c['killed'] / c['mutants']:.0f} |")
        if after:
            line += f" {100 * c['after_killed'] / c['mutants']:.0f} | {c['mutants'] - c['after_killed']} |"
        print(line)
    print()
    for r in left:
        print(f"- {r['module']}:{r['line_number']} `{r['line']}` -> `{r['mutated']}` ({r['status']})")


if __name__ == "__main__":
    main(*sys.argv[1:3])
