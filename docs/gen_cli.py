"""Write docs/cli.md from the real ``symrl --help`` output of every command.

    .venv/bin/python docs/gen_cli.py           # regenerate docs/cli.md
    .venv/bin/python docs/gen_cli.py --check   # exit 1 if docs/cli.md is out of date

Each help text comes from running the ``symrl`` entry point (``symrl.cli:main``) in a subprocess
of this interpreter with a fixed terminal width, so the page does not depend on the terminal that
regenerates it. tests/test_docs.py runs the check.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().with_name("cli.md")
COLUMNS = 100
_MAIN = "import sys; from symrl.cli import main; sys.exit(main())"

HEADER = """\
# Command-line reference

Generated from `symrl --help` and each command's `--help` by `docs/gen_cli.py`; do not edit by
hand (`tests/test_docs.py` fails when this page and the `--help` output disagree). Regenerate with

```bash
.venv/bin/python docs/gen_cli.py
```

Exit status, for every command: 0 success, 1 a check failed, 2 bad input (one line on stderr
naming the file, field or flag; for `train` and `compare` also a run folder another process is
writing, the line naming its PID), 3 `train` or `compare` stopped by `--time-limit`, Ctrl-C or SIGTERM after
writing a checkpoint (the same `compare` command, or `train` with `--resume`, continues).

The Python functions behind the commands, which the notebooks call directly: `symrl audit` runs
`symrl.audit.static_audit` and `symrl.audit.rollout.rollout_audit`, `symrl train` runs
`symrl.train.run_training`, `symrl compare` runs `symrl.compare.runner.run_compare`.
"""


def help_text(*args: str) -> str:
    """stdout of ``symrl <args> --help``."""
    env = {**os.environ, "COLUMNS": str(COLUMNS), "NO_COLOR": "1", "PYTHON_COLORS": "0"}
    env.pop("FORCE_COLOR", None)
    out = subprocess.run([sys.executable, "-c", _MAIN, *args, "--help"], capture_output=True, text=True, env=env,
                         check=True)
    return out.stdout.rstrip() + "\n"


def commands(top: str) -> list[str]:
    """The sub-commands named in the top-level usage line, in ``--help`` order."""
    m = re.search(r"\{([\w,-]+)\}", top)
    if m is None:
        raise RuntimeError("symrl --help lists no sub-commands")
    return m.group(1).split(",")


def render() -> str:
    top = help_text()
    parts = [HEADER, "## `symrl`\n", "```text\n" + top + "```\n"]
    for cmd in commands(top):
        parts += [f"## `symrl {cmd}`\n", "```text\n" + help_text(cmd) + "```\n"]
    return "\n".join(parts)


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        if not DOC.exists() or DOC.read_text() != text:
            print(f"{DOC} is out of date: run {sys.executable} {__file__}", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
