"""The house style: tracked Python, Rust and shell source lines are at most 120 characters."""

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WIDTH = 120


def test_source_lines_fit_the_house_width():
    try:
        files = subprocess.run(["git", "ls-files", "*.py", "*.rs", "*.sh"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.splitlines()
    except (OSError, subprocess.CalledProcessError) as e:
        pytest.skip(f"git ls-files unavailable: {e}")
    long = [f"{path}:{i} ({len(line)})" for path in files if (ROOT / path).is_file()
            for i, line in enumerate((ROOT / path).read_text(encoding="utf-8").split("\n"), 1) if len(line) > WIDTH]
    assert not long, f"{len(long)} lines longer than {WIDTH} characters:\n" + "\n".join(long)
