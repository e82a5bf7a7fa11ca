"""The documentation cannot rot: the CLI reference is the current ``--help`` output, every code name
and repository path the pages mention exists, and every page is linked from the README."""

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))
README = ROOT / "README.md"


def _gen_cli():
    spec = importlib.util.spec_from_file_location("gen_cli", DOCS / "gen_cli.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cli_reference_matches_help():
    gen = _gen_cli()
    assert gen.DOC.read_text() == gen.render(), "docs/cli.md is out of date: run .venv/bin/python docs/gen_cli.py"


def _resolve(dotted: str):
    """Import the longest importable module prefix of `dotted`, then getattr the rest."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for name in parts[k:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(dotted)


@pytest.mark.parametrize("page", [*PAGES, README], ids=lambda p: p.name)
def test_named_code_exists(page):
    text = page.read_text()
    names = sorted(set(re.findall(r"`(symrl(?:\.\w+)+)`", text)))
    missing = []
    for n in names:
        try:
            _resolve(n)
        except (ImportError, AttributeError):
            missing.append(n)
    assert not missing, f"{page.name} names code that does not exist: {missing}"


@pytest.mark.parametrize("page", [*PAGES, README], ids=lambda p: p.name)
def test_named_paths_exist(page):
    text = page.read_text()
    paths = re.findall(r"`((?:symrl|tests|docs|notebooks|tasks|bench|verify)/[\w./-]+"
                       r"\.(?:py|md|ipynb|toml)(?:::\w+)?)`", text)
    missing = []
    for p in sorted(set(paths)):
        file, _, func = p.partition("::")
        if not (ROOT / file).is_file() or (func and not re.search(rf"(?m)^def {func}\b", (ROOT / file).read_text())):
            missing.append(p)
    assert not missing, f"{page.name} names paths that do not exist: {missing}"


@pytest.mark.parametrize("page", [*PAGES, README], ids=lambda p: p.name)
def test_relative_links_resolve(page):
    links = re.findall(r"\]\(([^)\s]+)\)", page.read_text())
    bad = [lk for lk in links if not re.match(r"[a-z]+://|#|mailto:", lk)
           and not (page.parent / lk.split("#")[0]).exists()]
    assert not bad, f"{page.name}: broken links {bad}"


def test_every_page_is_linked_from_the_readme():
    linked = {(ROOT / lk.split("#")[0]).resolve() for lk in re.findall(r"\]\(([^)\s]+)\)", README.read_text())}
    unlinked = [p.name for p in PAGES if p.resolve() not in linked]
    assert not unlinked, f"README.md does not link {unlinked}"


TRACKER_WORDS = re.compile(r"\bissue #\d+|\(#\d+\)|design card|issue note", re.I)


@pytest.mark.parametrize("page", [*PAGES, README], ids=lambda p: p.name)
def test_no_tracker_words(page):
    """User text speaks of the tool, not of the tracker the project is planned in ("issue #5",
    "the design card"): a reader of the docs has neither."""
    hits = [m.group(0) for m in TRACKER_WORDS.finditer(page.read_text())]
    assert not hits, f"{page.name} speaks of the tracker: {hits}"


def test_help_has_no_tracker_words():
    hits = [m.group(0) for m in TRACKER_WORDS.finditer(_gen_cli().render())]
    assert not hits, f"symrl --help speaks of the tracker: {hits}"
