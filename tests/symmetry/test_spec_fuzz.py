"""Fuzzing the Python spec reader (hypothesis), and the two readers against each other.

Whatever the bytes, `load_spec` returns a `Spec` or raises `SpecError` with one line naming the
file; nothing else escapes. On TOML documents over the spec's vocabulary (robots and `use` rows
included) and on shipped specs and robot files with a number replaced, the Python and Rust readers
accept the same files and build the same operators.

Examples per property: ``SYMRL_FUZZ_CASES``, by default 1,000 (bytes), 300 (TOML: hypothesis draws these slowly),
800 (valid-looking specs) and 200 (shipped specs, 4-20 KB each): 2,300 in all. The longer run:
``SYMRL_FUZZ_CASES=50000 .venv/bin/python -m pytest -q tests/symmetry/test_spec_fuzz.py``. The crashing inputs
found are kept in verify/tests/fuzz_regressions/ (read here and by verify/tests/fuzz_spec.rs).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symrl.symmetry import SpecError, load_spec, spec_files
from symrl.symmetry.spec import MAX_OBS_DIM

ROOT = Path(__file__).resolve().parents[2]
REGRESSIONS = ROOT / "verify" / "tests" / "fuzz_regressions"
_CASES = os.environ.get("SYMRL_FUZZ_CASES")


def fuzz(default: int):
    """hypothesis settings: `default` examples (or SYMRL_FUZZ_CASES), the same ones every run."""
    return settings(max_examples=int(_CASES or default), deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


_verify = pytest.importorskip("symrl._verify")
_DIR = tempfile.mkdtemp(prefix="symrl-fuzz-")
# fuzz.toml's robots: the shipped ones (for the shipped specs), `a` over the fuzzer's words and `q`,
# whose file says it is robot `a`
shutil.copytree(ROOT / "tasks" / "robots", Path(_DIR) / "robots")
(Path(_DIR) / "robots" / "a.toml").write_text("""[robot]
name = "a"
[[joints]]
name = "a"
side = "L+R"
flip = -1
to = "a"
[[joints]]
name = "b"
side = "L"
flip = 1
to = "c"
[[joints]]
name = "c"
side = "R"
flip = 1
to = "b"
[[obs]]
name = "q"
dim = 3
kind = "intrinsic"
joints = true
[[obs]]
name = "b"
dim = 2
kind = "intrinsic"
flip = [1]
to = "c"
[[obs]]
name = "c"
dim = 2
kind = "intrinsic"
flip = [1]
to = "b"
""")
(Path(_DIR) / "robots" / "q.toml").write_text((Path(_DIR) / "robots" / "a.toml").read_text())


def _file(data: bytes) -> Path:
    p = Path(_DIR) / "fuzz.toml"
    p.write_bytes(data)
    return p


def _python(path: Path):
    """The Python reader's spec, or the SpecError's message (anything else fails the test)."""
    try:
        return load_spec(path, warn=False)
    except SpecError as e:
        msg = str(e)  # naming the spec, or a robot file of the spec's robots/ folder
        assert "\n" not in msg and msg.startswith((str(path), str(path.parent / "robots"))), msg
        return msg


def _rust(path: Path):
    try:
        return _verify.dense_operators(str(path))
    except _verify.SpecError as e:
        msg = str(e)  # naming the spec, or a robot file of the spec's robots/ folder
        assert "\n" not in msg and msg.startswith((str(path), str(path.parent / "robots"))), msg
        return msg


def _agree(data: bytes) -> None:
    path = _file(data)
    py, rs = _python(path), _rust(path)
    assert isinstance(py, str) == isinstance(rs, str), f"python: {py if isinstance(py, str) else 'accepted'}; " \
                                                       f"rust: {rs if isinstance(rs, str) else 'accepted'}"
    if not isinstance(py, str):
        dense = py.operators().dense()
        for k, m in dense.items():
            np.testing.assert_array_equal(m, rs[k], err_msg=k)


@fuzz(1000)
@given(st.binary(max_size=512))
def test_arbitrary_bytes_give_a_spec_or_one_line(data):
    got = _python(_file(data))
    if not isinstance(got, str):
        assert got.obs_dim <= MAX_OBS_DIM


# --- TOML over the spec's vocabulary -------------------------------------------------------------------

WORDS = ["symmetric", "asymmetric", "L", "R", "L+R", "intrinsic", "extrinsic", "a", "b", "c", "q",
         "obs.q.dim", "task.total_obs", "task.total_act", "", "é"]
INTS = st.one_of(st.integers(-3, 8), st.sampled_from([2**63 - 1, -2**63, 10**12, 4094, 4095, 2**32]),
                 st.integers(-2**63, 2**63 - 1))
LEAF = st.one_of(INTS, st.sampled_from(WORDS), st.booleans(), st.sampled_from([math.nan, math.inf, 0.5, -1.0]))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"


VALUE = st.recursive(LEAF, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                   st.dictionaries(st.sampled_from(WORDS[:6] + ["x"]), inner,
                                                                   max_size=4)), max_leaves=12)


def _row(keys):
    return st.dictionaries(st.sampled_from(keys), st.one_of(LEAF, LEAF, LEAF, VALUE), max_size=7)


@st.composite
def documents(draw) -> str:
    task = draw(_row(["name", "mode", "side_onehot", "total_obs", "total_act", "description", "robot", "x"]))
    joints = draw(st.lists(_row(["name", "side", "flip", "to", "x"]), max_size=5))
    obs = draw(st.lists(_row(["name", "dim", "kind", "joints", "flip", "flip_period", "to", "use", "x"]), max_size=5))
    known = draw(st.lists(_row(["field", "printed", "used", "note"]), max_size=2))
    lines = ["[task]"] + [f'"{k}" = {_toml_value(v)}' for k, v in task.items()]
    for name, rows in (("joints", joints), ("obs", obs), ("known_inconsistencies", known)):
        for r in rows:
            lines += [f"[[{name}]]"] + [f'"{k}" = {_toml_value(v)}' for k, v in r.items()]
    return "\n".join(lines) + "\n"


@fuzz(300)
@given(documents())
def test_arbitrary_toml_readers_agree(doc):
    _agree(doc.encode())


@st.composite
def valid_looking(draw) -> str:
    """Specs that get past the field checks often: n joints and a few blocks with random targets."""
    n = draw(st.integers(1, 4))
    names = [f"j{i}" for i in range(n)]
    robot = draw(st.sampled_from([None, None, "a", "a", "q"]))  # robots/a.toml: 3 joints, blocks q, b, c
    lines = ['[task]', 'name = "t"', f'mode = "{draw(st.sampled_from(["symmetric", "asymmetric"]))}"',
             f"side_onehot = {_toml_value(draw(st.booleans()))}"] + ([f'robot = "{robot}"'] if robot else [])
    n = 3 if robot else n
    for i in range(0 if robot else n):
        lines += ["[[joints]]", f'name = "{names[i]}"', f'side = "{draw(st.sampled_from(["L", "R", "L+R"]))}"',
                  f"flip = {draw(st.sampled_from([1, -1, 1, -1, 0]))}", f'to = "{draw(st.sampled_from(names))}"']
    for name in (draw(st.lists(st.sampled_from(["q", "b", "c", "d"]), max_size=3)) if robot else []):
        lines += ["[[obs]]", f'use = "{name}"']
    blocks = draw(st.integers(1, 4))
    bnames = [f"b{i}" for i in range(blocks)] + (["b", "c"] if robot else [])
    for i in range(blocks):
        lines += ["[[obs]]", f'name = "{bnames[i]}"', f'kind = "{draw(st.sampled_from(["intrinsic", "extrinsic"]))}"']
        if draw(st.booleans()):
            lines += ["joints = true", f"dim = {draw(st.sampled_from([n, n, n + 1]))}"]
            continue
        dim = draw(st.integers(1, 4))
        lines.append(f"dim = {dim}")
        if draw(st.booleans()):
            lines.append(f"flip = {draw(st.lists(st.integers(0, dim), max_size=3))}")
        if draw(st.booleans()):
            lines.append(f"flip_period = {draw(st.integers(1, dim))}")
        if draw(st.booleans()):
            lines.append(f'to = "{draw(st.sampled_from(bnames))}"')
    return "\n".join(lines) + "\n"


@fuzz(800)
@given(valid_looking())
def test_valid_looking_specs_readers_agree(doc):
    _agree(doc.encode())


SHIPPED = [p.read_text() for p in spec_files()]
NUMBER = re.compile(r"(?<![A-Za-z0-9_.])\d+")
# each shipped robot file and a shipped spec that names it
ROBOTS = sorted({s.robot_file: s.path for s in reversed([load_spec(p, warn=False) for p in spec_files()])
                 if s.robot_file}.items())


@fuzz(200)
@given(st.integers(0, len(SHIPPED) - 1), st.integers(0, 10**6),
       st.sampled_from(["0", "-1", "4095", "1000000000000", "9223372036854775807", "99999999999999999999", "nan",
                        "3", "7"]))
def test_shipped_specs_with_a_number_replaced_readers_agree(k, which, new):
    text = SHIPPED[k]
    spans = [m.span() for m in NUMBER.finditer(text)]
    a, b = spans[which % len(spans)]
    _agree((text[:a] + new + text[b:]).encode())


@fuzz(200)
@given(st.integers(0, len(ROBOTS) - 1), st.integers(0, 10**6),
       st.sampled_from(["0", "-1", "2", "4095", "1000000000000", "99999999999999999999", "nan", "3", "7"]))
def test_shipped_robot_files_with_a_number_replaced_readers_agree(k, which, new):
    """A number of a robot file changed, read through a spec that names it (in a folder of their own)."""
    robot, spec = (Path(f) for f in ROBOTS[k])
    text = robot.read_text()
    spans = [m.span() for m in NUMBER.finditer(text)]
    a, b = spans[which % len(spans)]
    d = Path(_DIR) / "robot-fuzz"
    (d / "robots").mkdir(parents=True, exist_ok=True)
    (d / "robots" / robot.name).write_text(text[:a] + new + text[b:])
    (d / spec.name).write_text(spec.read_text())
    py, rs = _python(d / spec.name), _rust(d / spec.name)
    assert isinstance(py, str) == isinstance(rs, str), (py if isinstance(py, str) else "accepted", rs)
    if not isinstance(py, str):
        for key, m in py.operators().dense().items():
            np.testing.assert_array_equal(m, rs[key], err_msg=key)


def test_regression_files_give_one_line():
    files = sorted(REGRESSIONS.iterdir())
    assert len(files) >= 5
    for p in files:
        py, rs = _python(p), _rust(p)
        assert isinstance(py, str) and isinstance(rs, str), p


def test_special_files_give_one_line(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    assert _python(tmp_path / "dir.toml").endswith(": file: a directory")
    assert "a directory" in _rust(tmp_path / "dir.toml")
    os.mkfifo(tmp_path / "fifo.toml")  # reading would block: both readers look before they read
    assert _python(tmp_path / "fifo.toml").endswith(": file: not a regular file")
    assert "not a regular file" in _rust(tmp_path / "fifo.toml")
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert _python(deep).endswith(": toml: nested too deeply")
    assert isinstance(_rust(deep), str)


def test_used_dims_past_the_bound_are_rejected_as_by_the_rust_reader(tmp_path):
    """Printed dims within the bound, but five joint-indexed blocks of 1,024 used entries each (through
    known_inconsistencies): both readers refuse the spec with the same line."""
    import symrl._verify as v

    text = "[task]\nname = \"t\"\nmode = \"symmetric\"\nside_onehot = false\n"
    text += "".join(f'[[joints]]\nname = "j{i}"\nside = "L+R"\nflip = 1\nto = "j{i}"\n' for i in range(1024))
    text += "".join(f'[[obs]]\nname = "q{b}"\ndim = 1\nkind = "intrinsic"\njoints = true\n' for b in range(5))
    text += "".join(f'[[known_inconsistencies]]\nfield = "obs.q{b}.dim"\nprinted = 1\nused = 1024\n' for b in range(5))
    path = tmp_path / "used.toml"
    path.write_text(text)
    want = ("known_inconsistencies[0].used: the used dims bring the observation to 5120 entries, more than the 4094 "
            "a spec may have")
    with pytest.raises(SpecError) as e:
        load_spec(str(path), warn=False)
    assert str(e.value) == f"{path}: {want}"
    with pytest.raises(v.SpecError) as e:
        v.static_audit(str(path))
    assert want in str(e.value)
