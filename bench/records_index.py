"""The index of the benchmark records (bench/records/README.md): one row per record, with what it
measures, the command that wrote it, the card or machine it ran on and its date, each read from the
record itself.

    python bench/records_index.py            # write bench/records/README.md
    python bench/records_index.py --check    # exit 1 where the index is not what the records say

How a record states each (the scripts in bench/ write the first form of each):

- command: its ``Command: `...` `` or ``Commands: `...`; `...` `` paragraphs, as written; else a line that
  begins with "Command" and ends in a colon (or a heading that begins so) before a code block: the block's
  command where it has one line, else a pointer to the block;
- card: its first ``Device:``, ``Machine:`` or ``Last run:`` statement, up to the first ". " or "; ";
- date: its first ``Date:`` statement, likewise;
- what it measures: its first ``# `` heading, else the first sentence, up to its first colon, of the
  docstring of the bench/ script its command runs.

A data file states what it can: a JSON record its ``command``/``commands``, ``device`` and ``date`` fields,
a ``*_card.txt`` (bench/gpu_run.sh's card.txt) its card on its first line and its ``Command:`` and ``Date:``
lines. The rest of a JSON record is its report's, the ``.md`` whose name its own begins with
(``train_gpu_humanoid-run.json``: ``train_gpu_humanoid-run.md``; ``mutation_before.json``: ``mutation.md``),
which the same command writes. What no file states is "not recorded".
"""

from __future__ import annotations

import argparse
import ast
import json
import re
import sys
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = "bench/records"
"""The folder of the records, relative to the repository root, as the commands in them name it."""
FOLDER = ROOT / RECORDS
INDEX = FOLDER / "README.md"
NOT_RECORDED = "not recorded"

HEAD = """# Benchmark records

What the scripts in [bench/](..) measured, one file each; written by `python bench/records_index.py`
from the records themselves (tests/bench/test_bench_records.py fails when this page and the folder disagree).
Each column is what the record states: its first heading (else the first sentence of the docstring of the
script its command runs), its `Command:` line, its `Device:` or `Machine:` line and its `Date:` line.
A data file (`.json`, `_card.txt`) states what it can and takes the rest from its report, the `.md` whose
name its own begins with. The dates of the records made before the scripts wrote one are each record's
last commit before it moved into this folder (`git log -1 --format=%cs`). The GPU runs still to do are in
[bench/gpu_queue.toml](../gpu_queue.toml).
"""


def today() -> str:
    """The date a script stamps its record with (``Date:``), in UTC."""
    return datetime.now(timezone.utc).date().isoformat()


def _clip(value: str) -> str:
    """A statement's value up to its first sentence or clause end."""
    return re.split(r"\.\s|;\s|\.$", value.strip(), maxsplit=1)[0].strip()


def stated(text: str, *labels: str) -> str | None:
    """The value of the first ``<label>: value`` statement of `labels` in `text` (at a line start or after
    ". "), clipped; "Last run" gets "(the last run)" after it. None where none is."""
    m = re.search(rf"(?:^|(?<=\. ))({'|'.join(map(re.escape, labels))}): ([^\n]+)", text, re.M)
    if not m:
        return None
    return _clip(m.group(2)) + (" (the last run)" if m.group(1) == "Last run" else "")


def _block(lines: list[str], i: int) -> list[str] | None:
    """The lines of the code block (fenced or indented) that starts at the first non-blank line from `i`."""
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i < len(lines) and lines[i].startswith("```"):
        end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("```")), len(lines))
        return lines[i + 1:end]
    block = []
    while i < len(lines) and lines[i].startswith("    "):
        block.append(lines[i].strip())
        i += 1
    return block or None


def command(text: str) -> str | None:
    """The command(s) `text` states (see the module docstring), as Markdown; None where it states none."""
    lines = text.splitlines()
    inline = [" ".join(m.group(1).split()) for para in re.split(r"\n\s*\n", text)
              if (m := re.match(r"Commands?: (.+)", para, re.S))]
    if inline:
        return "; ".join(inline)
    for i, ln in enumerate(lines):
        m = re.match(r"(#+ )?(Commands?\b.*?):?$", ln)
        if m and (m.group(1) or ln.endswith(":")):
            block = [b for b in _block(lines, i + 1) or [] if b.strip()]
            if len(block) == 1:
                return f"`{block[0]}`"
            if block:
                return f"the commands under \"{m.group(2)}\""
    return None


def measures(text: str, cmd: str | None) -> str | None:
    """The record's first heading, else the first sentence (to its first colon) of its command's script."""
    m = re.search(r"^# (.+)$", text, re.M)
    if m:
        return m.group(1).strip()
    script = re.search(r"\bbench/(\w+\.py)\b", cmd or "")
    if not script or not (ROOT / "bench" / script.group(1)).is_file():
        return None
    doc = " ".join((ast.get_docstring(ast.parse((ROOT / "bench" / script.group(1)).read_text())) or "").split())
    return re.split(r": |\.\s|\.$", doc, maxsplit=1)[0] or None


def report_of(path: Path) -> Path | None:
    """The report (.md) a data file belongs to: the one whose name (less .md) is the longest that its own
    name begins with, ending where a "_" or the name ends."""
    stem = path.name.split(".")[0]
    reports = [p for p in path.parent.glob("*.md") if p != path and p.name != INDEX.name
               and (stem == p.stem or stem.startswith(p.stem + "_"))]
    return max(reports, key=lambda p: len(p.stem), default=None)


def describe(path: Path) -> dict:
    """The row of one record: file, measures, command, card, date (None where the record states none)."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".md":
        cmd = command(text)
        return {"file": path.name, "measures": measures(text, cmd), "command": cmd,
                "card": stated(text, "Device", "Machine", "Last run"), "date": stated(text, "Date")}
    report = report_of(path)
    of = f"[{report.name}]({report.name})" if report else "its report"
    if path.suffix == ".json":
        data = json.loads(text)
        own = data if isinstance(data, dict) else {}
        cmds = own.get("commands") or ([own["command"]] if own.get("command") else [])
        row = {"file": path.name, "measures": f"the data behind {of}",
               "command": "; ".join(f"`{c}`" for c in cmds) or None, "card": own.get("device"),
               "date": own.get("date")}
        theirs = describe(report) if report else {}
        return {k: v if v is not None or k == "file" else theirs.get(k) for k, v in row.items()}
    return {"file": path.name, "measures": f"the card and package versions of the machine, beside {of}",
            "command": command(text), "card": text.splitlines()[0].strip() if text.strip() else None,
            "date": stated(text, "Date")}


def records(folder: Path = FOLDER) -> list[Path]:
    """Every record in `folder`: its files but the index."""
    return sorted(p for p in folder.iterdir() if p.is_file() and p.name != INDEX.name)


def render(folder: Path = FOLDER) -> str:
    """The index page of `folder`."""
    cell = lambda v: (v or NOT_RECORDED).replace("|", "\\|")  # noqa: E731
    lines = [HEAD, "| record | what it measures | command | card | date |", "|---|---|---|---|---|"]
    for p in records(folder):
        r = describe(p)
        lines.append(f"| [{r['file']}]({r['file']}) | {cell(r['measures'])} | {cell(r['command'])} | "
                     f"{cell(r['card'])} | {cell(r['date'])} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 where the index is out of date")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        if INDEX.exists() and INDEX.read_text(encoding="utf-8") == text:
            return 0
        print(f"{RECORDS}/README.md is out of date: run python bench/records_index.py", file=sys.stderr)
        return 1
    INDEX.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
