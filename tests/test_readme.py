"""The README's two set-up commands are what CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    return [b.strip() for b in blocks[:2]]


def test_readme_has_two_setup_commands():
    install, test = readme_commands()
    assert "pip install" in install and "symrl" in install
    assert "cargo test" in test and "pytest" in test


def test_ci_runs_the_readme_test_command():
    install, test = readme_commands()
    ci = (ROOT / ".ci" / "run").read_text()
    assert test in ci.splitlines()
    # CI installs exactly as the README does (the README's first command without its main job)
    assert install.split(" && .venv/bin/symrl")[0] in ci


def test_the_version_is_written_once():
    """verify/Cargo.toml holds the version; the package, CITATION.cff and pyproject.toml follow it."""
    import tomllib

    import symrl

    cargo = tomllib.loads((ROOT / "verify" / "Cargo.toml").read_text())["package"]["version"]
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in pyproject and "version" in pyproject["dynamic"]
    assert symrl.__version__ == cargo
    assert re.search(r"^version: (\S+)$", (ROOT / "CITATION.cff").read_text(), re.M).group(1) == cargo


def test_the_readme_fits_a_newcomer_and_its_images_exist():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text) <= 8000, f"README.md has {len(text)} characters, more than 8,000"
    for path in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (ROOT / path).is_file(), path


def test_the_test_schedule_names_test_files_that_exist():
    """tests/conftest.py's SHARED groups and COST table (the order and workers of `-n 2 --dist loadfile`) name
    test files: a renamed file would lose its group, or its place in the queue, without a failure."""
    import conftest

    named = {path for group in conftest.SHARED for path in group} | set(conftest.COST)
    assert all(path.startswith("tests/") and path.endswith(".py") for path in named), named
    assert not [path for path in named if not (ROOT / path).is_file()]
    assert len(conftest._GROUP) == sum(len(group) for group in conftest.SHARED)  # a file in one group only
