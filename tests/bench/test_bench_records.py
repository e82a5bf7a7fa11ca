"""bench/records/: the benchmark records, in one folder beside the scripts, and their index
(bench/records/README.md), which is what bench/records_index.py writes from them (as docs/cli.md is
the ``--help`` output), so it cannot go stale."""

import importlib.util
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
spec = importlib.util.spec_from_file_location("records_index", ROOT / "bench" / "records_index.py")
index = importlib.util.module_from_spec(spec)
sys.modules.setdefault("records_index", index)
spec.loader.exec_module(index)


def test_the_index_is_what_the_generator_writes():
    assert index.INDEX.read_text(encoding="utf-8") == index.render(), \
        "bench/records/README.md is out of date: run .venv/bin/python bench/records_index.py"


def test_the_index_links_resolve():
    links = re.findall(r"\]\(([^)\s]+)\)", index.INDEX.read_text(encoding="utf-8"))
    assert len(links) > len(index.records()) and all((index.FOLDER / lk).exists() for lk in links)


def test_bench_holds_scripts_and_the_queue_and_every_record_is_in_the_records_folder():
    beside = sorted(p.name for p in (ROOT / "bench").iterdir() if p.is_file())
    assert all(n.endswith((".py", ".sh")) or n == "gpu_queue.toml" for n in beside), beside
    assert index.FOLDER == ROOT / "bench" / "records" and len(index.records()) > 20
    rows = [index.describe(p) for p in index.records()]
    # every report says what made it and when; a data file without its own facts has a report to take them from
    assert all(r["command"] and r["date"] for r in rows if r["file"].endswith((".md", ".json"))), \
        [r["file"] for r in rows if not (r["command"] and r["date"])]


def test_a_record_states_its_command_card_and_date_in_the_forms_the_scripts_write(tmp_path):
    (tmp_path / "sim_gpu_x_64.md").write_text(
        "Command: `python bench/sim_throughput.py --tasks x --out bench/records/sim_gpu_x_64.md`\n\n"
        "Date: 2026-01-02.\n\nDevice: gpu (NVIDIA H100 80GB HBM3), 1 device(s); host x86_64, jax 0.11.2.\n\n| t |\n")
    (tmp_path / "sim_gpu_x_64.json").write_text(json.dumps({"rows": [], "device": "NVIDIA H200"}))
    (tmp_path / "sim_gpu_x_64_card.txt").write_text("NVIDIA H200, 580.1, 143771 MiB\njax 0.11.2\n")
    (tmp_path / "trial.md").write_text("# A trial\n\nDate: 2026-01-03. Machine: 2 CPU cores; Python 3.11.\n\n"
                                       "## Commands as run\n\n```bash\na\nb\n```\n")
    (tmp_path / "one.md").write_text("# One\n\nCommand (from the root):\n\n    python bench/x.py --n 1\n\n"
                                     "Last run: NVIDIA H200; jax 0.11.2.\n")
    rows = {p.name: index.describe(p) for p in index.records(tmp_path)}
    assert rows["sim_gpu_x_64.md"] == {
        "file": "sim_gpu_x_64.md", "measures": "Sim-only throughput of the MJX tasks",
        "command": "`python bench/sim_throughput.py --tasks x --out bench/records/sim_gpu_x_64.md`",
        "card": "gpu (NVIDIA H100 80GB HBM3), 1 device(s)", "date": "2026-01-02"}
    # a JSON record's own fields first, the rest its report's
    assert rows["sim_gpu_x_64.json"] == {**rows["sim_gpu_x_64.md"], "file": "sim_gpu_x_64.json", "card": "NVIDIA H200",
                                         "measures": "the data behind [sim_gpu_x_64.md](sim_gpu_x_64.md)"}
    assert (rows["sim_gpu_x_64_card.txt"]["card"], rows["sim_gpu_x_64_card.txt"]["date"]) == \
        ("NVIDIA H200, 580.1, 143771 MiB", None)
    assert rows["trial.md"] == {"file": "trial.md", "measures": "A trial", "card": "2 CPU cores",
                                "command": 'the commands under "Commands as run"', "date": "2026-01-03"}
    assert (rows["one.md"]["command"], rows["one.md"]["card"]) == ("`python bench/x.py --n 1`",
                                                                   "NVIDIA H200 (the last run)")
    text = index.render(tmp_path)
    assert "| [sim_gpu_x_64_card.txt](sim_gpu_x_64_card.txt) |" in text and "| not recorded |" in text
