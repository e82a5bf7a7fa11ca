"""Reading a task's symmetry spec (`tasks/*.toml`, format in docs/spec.md).

The Rust verifier parses the same file independently; tests check that both readers build the
same operators. Every problem with the file raises `SpecError` with one line:
``<file>: <field>: <problem>``. Both readers bound the sizes before building anything from them: a
regular file of at most `MAX_FILE_BYTES` of UTF-8 text, at most `MAX_JOINTS` joints and an
observation of at most `MAX_OBS_DIM` entries (the one-hot included).

A spec may name its robot (``task.robot``): the joint table and the observation blocks several
tasks share are then read from ``robots/<robot>.toml`` beside the spec, and the spec takes those
blocks by name (``[[obs]] use = "q"``) where they go in its own observation order. The parsed
`Spec` is the one the same spec with the robot's rows written in gives (`standalone_text`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import stat
import tomllib
import warnings
from pathlib import Path
from typing import Any

SIDES = ("L", "R", "L+R")
KINDS = ("intrinsic", "extrinsic")
MODES = ("symmetric", "asymmetric")
_JOINT_FIELDS = {"name", "side", "flip", "to"}
_OBS_FIELDS = {"name", "dim", "kind", "joints", "flip", "flip_period", "to"}
_TASK_FIELDS = {"name", "description", "platform", "source", "mode", "side_onehot", "total_obs", "total_act",
                "robot", "generator", "group_order"}
_GENERATOR_FIELDS = {"name", "joints", "obs"}
_GENERATOR_OBS_FIELDS = {"name", "flip", "to"}
_ROBOT_FIELDS = {"name", "description", "model"}
_ROBOT_TABLES = ("robot", "joints", "obs")
ROBOT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
"""A robot's name, the stem of its file ``robots/<name>.toml`` (no path separators, no leading dot)."""
_KNOWN_FIELDS = {"field", "printed", "used", "note"}
# the bounds of the Rust reader (verify/src/spec.rs)
MAX_FILE_BYTES = 4 << 20
MAX_JOINTS = 1024
MAX_OBS_DIM = 4096
MAX_GENERATORS = 4
"""The most generators a spec may have, its joint table's own included (|G| at most 16)."""


class SpecError(ValueError):
    """A spec file that cannot be read; the message is one line naming file and field."""

    def __init__(self, file: str | os.PathLike, field: str, problem: str):
        self.file, self.field, self.problem = str(file), field, problem
        super().__init__(f"{self.file}: {field}: {problem}")


class SpecWarning(UserWarning):
    """A printed inconsistency that the spec acknowledges under `known_inconsistencies`."""


@dataclasses.dataclass(frozen=True)
class Joint:
    """One row of the joint list (paper §7.1)."""

    name: str
    """MJCF joint name."""
    side: str
    """"L", "R" or "L+R" (on the symmetry plane)."""
    flip: int
    """F_joint, +1 or -1."""
    to: int
    """P_joint: index of the joint this row maps to."""


@dataclasses.dataclass(frozen=True)
class ObsBlock:
    """One observation block (an intrinsic or extrinsic table row)."""

    name: str
    dim: int
    """Number of entries actually used (the joint count for a joint-indexed block)."""
    kind: str
    """"intrinsic" or "extrinsic"."""
    joints: bool
    """Joint-indexed: entry i follows joint i's F_joint and P_joint."""
    flip: tuple[int, ...]
    """Indices inside the block (within one period if `flip_period`) that change sign."""
    flip_period: int | None
    to: int
    """Index of the block this one maps to (itself if the table has no `to`)."""
    printed_dim: int
    """The dimension as printed in the table."""


@dataclasses.dataclass(frozen=True)
class Generator:
    """One mirror of the spec's symmetry group: the joint table's own (generator 0, from ``[[joints]]``
    and the blocks' ``flip``/``to``) or a ``[[generators]]`` row (docs/spec.md, "Several generators")."""

    name: str
    joints: tuple[Joint, ...]
    """In joint-table order: each joint's side, F and P (an index into the joint table) under this mirror."""
    flip: tuple[tuple[int, ...], ...]
    """Per observation block: the entries (within one period if the block's `flip_period`) that change sign;
    empty for a joint-indexed block."""
    to: tuple[int, ...]
    """Per observation block: the index of the block it maps to (its own for a joint-indexed block)."""


@dataclasses.dataclass(frozen=True)
class Spec:
    """A parsed, validated symmetry spec."""

    path: str
    name: str
    mode: str
    side_onehot: bool
    joints: tuple[Joint, ...]
    obs: tuple[ObsBlock, ...]
    warnings: tuple[str, ...]
    train: dict[str, Any]
    env: dict[str, Any]
    task: dict[str, Any]
    """The ``[task]`` table as written, less ``robot``."""
    robot: str | None = None
    """The robot the spec names (``task.robot``), or None for a spec with its own joint table."""
    robot_file: str | None = None
    """The robot's file (``robots/<robot>.toml`` beside the spec) the joints and `use` blocks come from."""
    generator: str = "mirror"
    """The name of the joint table's own mirror (``task.generator``)."""
    extra_generators: tuple[Generator, ...] = ()
    """The ``[[generators]]`` rows: the group's further generators."""
    group_order: int | None = None
    """``task.group_order`` as written (the static audit checks it), or None."""
    onehot_bits: tuple[int, ...] | None = None
    """Per generator, the bit of the one-hot's entry index it flips, and the one-hot's size as the log2 of
    its entries: None for a parsed spec (generator i flips bit i of |G| entries). A `subgroup` keeps the
    whole group's one-hot (the env emits it) and each kept generator's bit."""
    onehot_size: int | None = None

    @property
    def act_dim(self) -> int:
        return len(self.joints)

    @property
    def generators(self) -> tuple[Generator, ...]:
        """Every generator: the joint table's mirror first, then the ``[[generators]]`` rows."""
        base = Generator(self.generator, self.joints, tuple(b.flip for b in self.obs), tuple(b.to for b in self.obs))
        return (base, *self.extra_generators)

    @property
    def group_size(self) -> int:
        """|G| = 2^k for k generators (commuting involutions; 2 for a spec of one mirror)."""
        return 2 ** (1 + len(self.extra_generators))

    @property
    def onehot_dim(self) -> int:
        """The side one-hot's entries (§2.5): |G| of the spec as written (2 for one mirror), 0 without it."""
        return (self.onehot_size or self.group_size) if self.side_onehot else 0

    def onehot_bit(self, g: int) -> int:
        """The bit of the one-hot's entry index that generator `g` flips."""
        return g if self.onehot_bits is None else self.onehot_bits[g]

    @property
    def obs_dim(self) -> int:
        return sum(b.dim for b in self.obs) + self.onehot_dim

    def with_base(self, name: str) -> "Spec":
        """The same spec and group with generator `name` first: the joint table and the blocks' flips are
        that generator's (what the rollout audit checks it through). The one-hot's entries are indexed
        by the reordered group."""
        return self._ordered([name] + [g.name for g in self.generators if g.name != name])

    def subgroup(self, names) -> "Spec":
        """The spec restricted to the generators `names` (in the spec's order; the first kept becomes the
        joint table's mirror): the task with a smaller group, e.g. the left-right mirror alone of a K4 spec.

        Raises:
            SpecError: a name that is not one of the spec's generators, or no name.
        """
        names = list(names)
        known = [g.name for g in self.generators]
        for n in names:
            if n not in known:
                raise SpecError(self.path, "generators", f"no generator {n!r}; the spec's: {', '.join(known)}")
        if not names:
            raise SpecError(self.path, "generators", "no generator to keep")
        return self._ordered([g.name for g in self.generators if g.name in names])

    def _ordered(self, names: list[str]) -> "Spec":
        """The spec with the generators `names` (existing names), in that order."""
        index = {g.name: i for i, g in enumerate(self.generators)}
        keep = [self.generators[index[n]] for n in names]
        base = keep[0]
        obs = tuple(b if b.joints else dataclasses.replace(b, flip=f, to=t)
                    for b, f, t in zip(self.obs, base.flip, base.to))
        return dataclasses.replace(self, joints=base.joints, obs=obs, generator=base.name,
                                   extra_generators=tuple(keep[1:]), group_order=None,
                                   onehot_bits=tuple(self.onehot_bit(index[n]) for n in names),
                                   onehot_size=self.onehot_size or self.group_size)

    @property
    def symmetric(self) -> bool:
        return self.mode == "symmetric"

    def operators(self):
        from symrl.symmetry.operators import build_operators

        return build_operators(self)

    def block_slice(self, name: str) -> slice:
        """Slice of the observation occupied by block `name`."""
        off = 0
        for b in self.obs:
            if b.name == name:
                return slice(off, off + b.dim)
            off += b.dim
        raise KeyError(f"{self.path}: no observation block named {name!r}; blocks: {[b.name for b in self.obs]}")

    def joint_index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(f"{self.path}: no joint named {name!r}")


def spec_hash(spec: Spec) -> str:
    """The sha256 (hex) of what a trained policy depends on in `spec`: its mode, side one-hot, joint
    table (name, side, F_joint, P_joint), observation blocks (name, dim, kind, joint-indexed, flip,
    flip period, `to`) and further generators, as the parsed `Spec` holds them. Comments, whitespace,
    key order, the printed dimensions, the [task] text and the [train] / [env] tables (which a run
    records itself) do not change it; one changed flip, sign, permutation or block does. A spec that
    takes its joint table from its robot's file hashes as the same spec written standalone
    (`standalone_text`)."""
    content = {"mode": spec.mode, "side_onehot": spec.side_onehot,
               "joints": [[j.name, j.side, j.flip, j.to] for j in spec.joints],
               "obs": [[b.name, b.dim, b.kind, b.joints, list(b.flip), b.flip_period, b.to] for b in spec.obs]}
    if spec.extra_generators:  # a spec of one mirror hashes as it did before generators existed
        content["generators"] = [[g.name, [[j.name, j.side, j.flip, j.to] for j in g.joints],
                                  [list(f) for f in g.flip], list(g.to)] for g in spec.generators]
    if spec.onehot_bits is not None:  # a subgroup: the whole group's one-hot
        content["onehot"] = [spec.onehot_dim, [spec.onehot_bit(g) for g in range(len(spec.generators))]]
    return hashlib.sha256(json.dumps(content, separators=(",", ":")).encode()).hexdigest()


def tasks_dir() -> Path:
    """The folder of shipped spec files (``tasks/`` at the project root)."""
    env = os.environ.get("SYMRL_TASKS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "tasks"


def spec_files() -> list[Path]:
    """Every shipped spec: ``tasks/*.toml`` and the paper transcriptions ``tasks/paper/*.toml``."""
    root = tasks_dir()
    return sorted(root.glob("*.toml")) + sorted((root / "paper").glob("*.toml"))


REGISTERED_SPECS: dict[str, Path] = {}
"""Task name -> spec file of tasks outside ``tasks/`` (`symrl.envs.register` fills it from an env
class's ``spec_path``), so that a task name finds its spec as a shipped one's does."""


def resolve_spec_path(task_or_path: str | os.PathLike) -> Path:
    """A path to an existing file, or a task name: a registered task's spec (`REGISTERED_SPECS`),
    else one looked up in ``tasks/`` and ``tasks/paper/``."""
    p = Path(task_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    if str(task_or_path) in REGISTERED_SPECS:
        return REGISTERED_SPECS[str(task_or_path)]
    for cand in (tasks_dir() / f"{p}.toml", tasks_dir() / "paper" / f"{p}.toml"):
        if cand.exists():
            return cand
    names = ", ".join(sorted({f.stem for f in spec_files()} | set(REGISTERED_SPECS)))
    raise SpecError(str(task_or_path), "task", f"no spec named {str(task_or_path)!r}; valid: {names}")


def load_spec(task_or_path: str | os.PathLike, *, warn: bool = True) -> Spec:
    """Parse and validate a spec file or a shipped task's spec.

    Args:
        task_or_path: a ``.toml`` path or a task name (``toy-reach``).
        warn: emit a `SpecWarning` for each acknowledged printed inconsistency.

    Raises:
        SpecError: with one line ``<file>: <field>: <problem>``.
    """
    path = resolve_spec_path(task_or_path)
    spec = _parse(str(path), _read_toml(path, _read_text(path)))
    if warn:
        for w in spec.warnings:
            warnings.warn(w, SpecWarning, stacklevel=2)
    return spec


def _read_toml(path: Path, text: str) -> dict:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(path, "toml", " ".join(str(e).split())) from None
    except RecursionError:
        raise SpecError(path, "toml", "nested too deeply") from None
    _check_integers(raw, str(path))
    return raw


def _read_text(path: Path) -> str:
    """The file's text: a regular file (a FIFO would block), at most `MAX_FILE_BYTES`, UTF-8."""
    try:  # O_NONBLOCK: opening a FIFO would wait for a writer
        with open(os.open(path, os.O_RDONLY | os.O_NONBLOCK), "rb") as f:
            info = os.fstat(f.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise SpecError(path, "file", "a directory" if stat.S_ISDIR(info.st_mode) else "not a regular file")
            data = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise SpecError(path, "file", "not found") from None
    except IsADirectoryError:  # open() of a directory fails before fstat
        raise SpecError(path, "file", "a directory") from None
    except OSError as e:
        raise SpecError(path, "file", f"cannot read: {e.strerror or e}") from None
    if len(data) > MAX_FILE_BYTES:
        raise SpecError(path, "file", f"more than the {MAX_FILE_BYTES} bytes a spec may have")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SpecError(path, "file", f"not UTF-8 text (invalid byte at offset {e.start})") from None


def _check_integers(raw: dict, file: str) -> None:
    """TOML integers are 64-bit (tomllib reads any size; the Rust reader rejects the rest)."""
    stack: list[tuple[str, Any]] = [("", raw)]
    while stack:
        where, v = stack.pop()
        if isinstance(v, dict):
            stack.extend((f"{where}.{k}" if where else k, x) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((f"{where}[{i}]", x) for i, x in enumerate(v))
        elif isinstance(v, int) and not isinstance(v, bool) and not -2**63 <= v < 2**63:
            raise SpecError(file, where, f"integer {v} does not fit 64 bits")


def _get(raw: dict, key: str, typ, where: str, file: str, default=...):
    if key not in raw:
        if default is ...:
            raise SpecError(file, where, "missing")
        return default
    val = raw[key]
    ok = isinstance(val, typ) and not (typ is int and isinstance(val, bool))
    if not ok:
        names = typ.__name__ if isinstance(typ, type) else "/".join(t.__name__ for t in typ)
        raise SpecError(file, where, f"expected {names}, got {type(val).__name__} {val!r}")
    return val


def _check_unknown(raw: dict, allowed: set, where: str, file: str):
    extra = sorted(set(raw) - allowed)
    if extra:
        raise SpecError(file, f"{where}.{extra[0]}", f"unknown field; allowed: {', '.join(sorted(allowed))}")


def _index_rows(rows: list, section: str, what: str, allowed: set, file: str) -> dict[str, int]:
    """Name -> row index of a ``[[joints]]`` or ``[[obs]]`` list; each row a table of known fields
    with a unique name."""
    index: dict[str, int] = {}
    for i, r in enumerate(rows):
        if not isinstance(r, dict):
            raise SpecError(file, f"{section}[{i}]", "expected a table")
        _check_unknown(r, allowed, f"{section}[{i}]", file)
        n = _get(r, "name", str, f"{section}[{i}].name", file)
        if n in index:
            raise SpecError(file, f"{section}[{i}].name", f"duplicate {what} name {n!r} (also {section}[{index[n]}])")
        index[n] = i
    return index


def robot_file(spec_file: str | os.PathLike, robot: str) -> Path:
    """The file of the robot a spec names: ``robots/<robot>.toml`` in the spec's folder."""
    return Path(spec_file).parent / "robots" / f"{robot}.toml"


@dataclasses.dataclass(frozen=True)
class _Robot:
    """A robot file, validated on its own: its joint table and the raw rows of its blocks."""

    path: str
    joints: tuple[Joint, ...]
    blocks: dict[str, dict]


def _load_robot(file: str, name: str) -> _Robot:
    """The robot `name` of the spec `file`; a problem inside the robot file names that file."""
    if not ROBOT_NAME.fullmatch(name):
        raise SpecError(file, "task.robot", f"{name!r} is not a robot name (letters, digits, '_', '-' and '.', "
                                            "not starting with '.': the stem of robots/<name>.toml)")
    path = robot_file(file, name)
    try:
        text = _read_text(path)
    except SpecError as e:
        if e.problem != "not found":
            raise
        there = sorted(f.stem for f in path.parent.glob("*.toml")) if path.parent.is_dir() else []
        raise SpecError(file, "task.robot", f"robot file {path} not found"
                        + (f"; robots there: {', '.join(there)}" if there else "")) from None
    rf = str(path)
    raw = _read_toml(path, text)
    extra = sorted(set(raw) - set(_ROBOT_TABLES))
    if extra:
        raise SpecError(rf, extra[0], "unknown table; a robot file holds [robot], [[joints]] and [[obs]]")
    if "robot" not in raw:
        raise SpecError(rf, "robot", "missing table [robot]")
    head = _get(raw, "robot", dict, "robot", rf)
    _check_unknown(head, _ROBOT_FIELDS, "robot", rf)
    own = _get(head, "name", str, "robot.name", rf)
    for k in ("description", "model"):
        _get(head, k, str, f"robot.{k}", rf, None)
    if own != name:
        raise SpecError(file, "task.robot", f"{rf} is robot {own!r} (its robot.name), not {name!r}")
    joints = _parse_joints(rf, _get(raw, "joints", list, "joints", rf))
    brows = _get(raw, "obs", list, "obs", rf, [])

    def inconsistent(field: str, where: str, printed: int, actual: int, what: str):
        raise SpecError(rf, where, f"{what} (a robot file lists no known_inconsistencies)")

    _parse_blocks(rf, brows, len(joints), {}, inconsistent)
    return _Robot(rf, joints, {r["name"]: r for r in brows})


def _take_robot_blocks(file: str, brows: list, robot: _Robot | None) -> list:
    """The observation rows with each ``use`` row replaced by the robot's block of that name."""
    out, taken = [], {}
    for i, r in enumerate(brows):
        if not (isinstance(r, dict) and "use" in r):
            out.append(r)
            continue
        extra = sorted(set(r) - {"use"})
        if extra:
            raise SpecError(file, f"obs[{i}].{extra[0]}", "not allowed beside use (the row is the robot's block, "
                                                          "as the robot file defines it)")
        name = _get(r, "use", str, f"obs[{i}].use", file)
        if robot is None:
            raise SpecError(file, f"obs[{i}].use", f"the spec names no robot (task.robot) to take block {name!r} from")
        if name not in robot.blocks:
            have = f"its blocks: {', '.join(robot.blocks)}" if robot.blocks else "it defines no [[obs]] blocks"
            raise SpecError(file, f"obs[{i}].use", f"no block {name!r} in {robot.path} ({have})")
        if name in taken:
            raise SpecError(file, f"obs[{i}].use", f"block {name!r} of {robot.path} is already obs[{taken[name]}]")
        taken[name] = i
        out.append(robot.blocks[name])
    if robot is None:
        return out
    for i, r in enumerate(brows):
        if isinstance(r, dict) and "use" not in r and isinstance(r.get("name"), str) and r["name"] in robot.blocks:
            raise SpecError(file, f"obs[{i}].name", f"{r['name']!r} is a block of {robot.path}: take it with "
                                                    f"use = {r['name']!r}, or name this one otherwise")
    for name, i in taken.items():  # a block's partner comes with it, or M_s would map it out of the spec
        to = robot.blocks[name].get("to")
        if to is not None and to not in taken:
            raise SpecError(file, f"obs[{i}].use", f"block {name!r} of {robot.path} maps to {to!r}, which the spec "
                                                   f"does not take (add an [[obs]] row use = {to!r})")
    return out


def _parse_joints(file: str, rows: list, section: str = "joints") -> tuple[Joint, ...]:
    """The joint rows `rows` (of ``[[joints]]``, or of a generator's ``joints`` list: `section`), in their
    order; each `to` an index into `rows`."""
    if not rows:
        raise SpecError(file, section, "the joint list is empty")
    if len(rows) > MAX_JOINTS:
        raise SpecError(file, section, f"{len(rows)} rows, more than the {MAX_JOINTS} a spec may list")
    names = _index_rows(rows, section, "joint", _JOINT_FIELDS, file)
    joints, targeted = [], {}
    for i, r in enumerate(rows):
        side = _get(r, "side", str, f"{section}[{i}].side", file)
        if side not in SIDES:
            raise SpecError(file, f"{section}[{i}].side", f"must be one of L, R, L+R, got {side!r}")
        flip = _get(r, "flip", int, f"{section}[{i}].flip", file)
        if flip not in (1, -1):
            raise SpecError(file, f"{section}[{i}].flip", f"must be 1 or -1, got {flip}")
        to = _get(r, "to", str, f"{section}[{i}].to", file)
        if to not in names:
            raise SpecError(file, f"{section}[{i}].to", f"unknown joint {to!r}")
        if to in targeted:
            raise SpecError(file, f"{section}[{i}].to",
                            f"{to!r} is already the target of {section}[{targeted[to]}]")
        targeted[to] = i
        joints.append(Joint(r["name"], side, flip, names[to]))
    return tuple(joints)


def _parse_blocks(file: str, brows: list, n: int, known: dict, mismatch) -> tuple[list[ObsBlock], list[int]]:
    """The blocks of `brows` (``[[obs]]`` rows) and the dims used, over a joint table of `n` rows;
    `mismatch` accepts a joint-indexed dim other than `n` that `known` lists, or raises."""
    bnames = _index_rows(brows, "obs", "block", _OBS_FIELDS, file)
    dims, total, raised = [], 0, []
    for i, r in enumerate(brows):
        d = _get(r, "dim", int, f"obs[{i}].dim", file)
        if d < 1:
            raise SpecError(file, f"obs[{i}].dim", f"must be at least 1, got {d}")
        total += d  # as printed, as the Rust reader counts; the one-hot's two entries count too
        if total > MAX_OBS_DIM - 2:
            raise SpecError(file, f"obs[{i}].dim", f"{d} brings the observation to {total} entries, more than the "
                                                   f"{MAX_OBS_DIM - 2} a spec may have")
        if _get(r, "joints", bool, f"obs[{i}].joints", file, False) and d != n:
            mismatch(f"obs.{r['name']}.dim", f"obs[{i}].dim", d, n,
                     f"joint-indexed block has dim {d} but the joint list has {n} entries")
            raised.append(known[f"obs.{r['name']}.dim"]["_index"])
            d = n
        dims.append(d)
    if sum(dims) > MAX_OBS_DIM - 2:  # the dims used, through known_inconsistencies (as the Rust reader checks)
        raise SpecError(file, f"known_inconsistencies[{raised[0]}].used", f"the used dims bring the observation to "
                                                                         f"{sum(dims)} entries, more than the "
                                                                         f"{MAX_OBS_DIM - 2} a spec may have")
    blocks, btargeted = [], {}
    for i, r in enumerate(brows):
        kind = _get(r, "kind", str, f"obs[{i}].kind", file)
        if kind not in KINDS:
            raise SpecError(file, f"obs[{i}].kind", f"must be intrinsic or extrinsic, got {kind!r}")
        is_j = r.get("joints", False)
        if is_j:
            for f in ("flip", "flip_period", "to"):
                if f in r:
                    raise SpecError(file, f"obs[{i}].{f}",
                                    "not allowed on a joint-indexed block (it follows the joint list)")
        period = _get(r, "flip_period", int, f"obs[{i}].flip_period", file, None)
        if period is not None and (period < 1 or dims[i] % period):
            raise SpecError(file, f"obs[{i}].flip_period", f"{period} does not divide dim {dims[i]}")
        flip = _parse_flip(file, f"obs[{i}]", r, dims[i], period)
        to = i
        if "to" in r:
            t = _get(r, "to", str, f"obs[{i}].to", file)
            if t not in bnames:
                raise SpecError(file, f"obs[{i}].to", f"unknown block {t!r}")
            to = bnames[t]
            if dims[to] != dims[i]:
                raise SpecError(file, f"obs[{i}].to",
                                f"block {t!r} has dim {dims[to]}, {r['name']!r} has dim {dims[i]}")
        if to in btargeted:
            raise SpecError(file, f"obs[{i}].to",
                            f"{brows[to]['name']!r} is already the target of obs[{btargeted[to]}]")
        btargeted[to] = i
        blocks.append(ObsBlock(r["name"], dims[i], kind, bool(is_j), tuple(flip), period, to, r["dim"]))
    return blocks, dims


def _parse_flip(file: str, where: str, r: dict, dim: int, period: int | None) -> list[int]:
    """The ``flip`` list of the row `r` at `where`: distinct integer indices inside the block (of dim `dim`),
    or inside one period."""
    flip = _get(r, "flip", list, f"{where}.flip", file, [])
    span = period or dim
    for x in flip:
        if not isinstance(x, int) or isinstance(x, bool):
            raise SpecError(file, f"{where}.flip", f"indices must be integers, got {x!r}")
        if not 0 <= x < span:
            raise SpecError(file, f"{where}.flip", f"index {x} out of range for {'period' if period else 'dim'} {span}")
    if len(set(flip)) != len(flip):
        raise SpecError(file, f"{where}.flip", f"duplicate index in {flip}")
    return flip


def _rows_by_name(file: str, rows: list, where: str, fields, kind: str, known: dict[str, int],
                  allowed: dict[str, int] | None = None, not_allowed: str = "") -> dict[str, int]:
    """{name: row index} of a generator's `rows` (tables of `fields`), each naming a `known` joint or block
    (`kind`) once; a known name not in `allowed` (default: every known one) fails with `not_allowed`."""
    row_of: dict[str, int] = {}
    for i, row in enumerate(rows):
        w = f"{where}[{i}]"
        if not isinstance(row, dict):
            raise SpecError(file, w, "expected a table")
        _check_unknown(row, fields, w, file)
        n = _get(row, "name", str, f"{w}.name", file)
        if n not in known:
            raise SpecError(file, f"{w}.name", f"unknown {kind} {n!r}")
        if allowed is not None and n not in allowed:
            raise SpecError(file, f"{w}.name", f"{n!r} {not_allowed}")
        if n in row_of:
            raise SpecError(file, f"{w}.name", f"{kind} {n!r} is already {where}[{row_of[n]}]")
        row_of[n] = i
    return row_of


def _parse_generators(file: str, rows: list, joints: tuple[Joint, ...], blocks: list[ObsBlock],
                      base: str) -> tuple[Generator, ...]:
    """The ``[[generators]]`` rows: each lists every joint once (side, flip, partner) and every block that
    is not joint-indexed once (its flips and partner); `base` is the joint table's own generator's name."""
    jindex = {j.name: i for i, j in enumerate(joints)}
    bindex = {b.name: i for i, b in enumerate(blocks)}
    seen: dict[str, str] = {base: "task.generator"}
    out = []
    for g, r in enumerate(rows):
        where = f"generators[{g}]"
        if not isinstance(r, dict):
            raise SpecError(file, where, "expected a table")
        _check_unknown(r, _GENERATOR_FIELDS, where, file)
        name = _get(r, "name", str, f"{where}.name", file)
        if not name:
            raise SpecError(file, f"{where}.name", "must not be empty")
        if name in seen:
            raise SpecError(file, f"{where}.name", f"duplicate generator name {name!r} (also {seen[name]})")
        seen[name] = where
        jrows = _get(r, "joints", list, f"{where}.joints", file)
        row_of = _rows_by_name(file, jrows, f"{where}.joints", _JOINT_FIELDS, "joint", jindex)
        missing = [j.name for j in joints if j.name not in row_of]
        if missing:
            raise SpecError(file, f"{where}.joints", f"no row for joint {missing[0]!r} (a generator lists every "
                                                     "joint once)")
        parsed = _parse_joints(file, jrows, f"{where}.joints")  # in the rows' order; `to` indexes the rows
        gjoints = []
        for j in joints:
            row = parsed[row_of[j.name]]
            gjoints.append(Joint(j.name, row.side, row.flip, jindex[parsed[row.to].name]))
        orows = _get(r, "obs", list, f"{where}.obs", file, [])
        listable = {n: i for n, i in bindex.items() if not blocks[i].joints}
        brow_of = _rows_by_name(file, orows, f"{where}.obs", _GENERATOR_OBS_FIELDS, "block", bindex, listable,
                                "is joint-indexed: it follows the generator's joint rows and is not listed")
        missing = [b.name for b in blocks if not b.joints and b.name not in brow_of]
        if missing:
            raise SpecError(file, f"{where}.obs", f"no row for block {missing[0]!r} (a generator lists every block "
                                                  "that is not joint-indexed once)")
        flips, tos, targeted = [], [], {}
        for k, b in enumerate(blocks):
            if b.joints:
                flips.append(())
                tos.append(k)
                continue
            i = brow_of[b.name]
            w = f"{where}.obs[{i}]"
            orow = orows[i]
            flips.append(tuple(_parse_flip(file, w, orow, b.dim, b.flip_period)))
            to = k
            if "to" in orow:
                t = _get(orow, "to", str, f"{w}.to", file)
                if t not in bindex or blocks[bindex[t]].joints:
                    raise SpecError(file, f"{w}.to", f"{t!r} is not a block that is not joint-indexed")
                to = bindex[t]
                if blocks[to].dim != b.dim:
                    raise SpecError(file, f"{w}.to",
                                    f"block {t!r} has dim {blocks[to].dim}, {b.name!r} has dim {b.dim}")
            if to in targeted:
                raise SpecError(file, f"{w}.to", f"{blocks[to].name!r} is already the target of {targeted[to]}")
            targeted[to] = w
            tos.append(to)
        out.append(Generator(name, tuple(gjoints), tuple(flips), tuple(tos)))
    return tuple(out)


def _parse(file: str, raw: dict) -> Spec:
    if "task" not in raw and "robot" in raw:
        raise SpecError(file, "task", "missing: this is a robot file ([robot]), which a spec names in task.robot")
    task = _get(raw, "task", dict, "task", file)
    _check_unknown(task, _TASK_FIELDS, "task", file)
    name = _get(task, "name", str, "task.name", file)
    mode = _get(task, "mode", str, "task.mode", file)
    if mode not in MODES:
        raise SpecError(file, "task.mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    onehot = _get(task, "side_onehot", bool, "task.side_onehot", file, True)

    known: dict[str, dict] = {}
    for i, k in enumerate(_get(raw, "known_inconsistencies", list, "known_inconsistencies", file, [])):
        where = f"known_inconsistencies[{i}]"
        if not isinstance(k, dict):
            raise SpecError(file, where, "expected a table")
        _check_unknown(k, _KNOWN_FIELDS, where, file)
        field = _get(k, "field", str, f"{where}.field", file)
        _get(k, "printed", int, f"{where}.printed", file)
        _get(k, "used", int, f"{where}.used", file)
        known[field] = {**k, "_index": i}
    warns: list[str] = []

    def mismatch(field: str, where: str, printed: int, actual: int, what: str):
        k = known.get(field)
        if k is None:
            raise SpecError(file, where, f"{what} (not listed in known_inconsistencies)")
        if k["printed"] != printed or k["used"] != actual:
            raise SpecError(file, where,
                            f"{what}, but known_inconsistencies lists printed {k['printed']}, used {k['used']}")
        warns.append(f"{file}: {field}: printed {printed}, using {actual} ({k.get('note', 'printed inconsistency')})")

    robot = None
    if "robot" in task:
        robot = _load_robot(file, _get(task, "robot", str, "task.robot", file))
        if "joints" in raw:
            raise SpecError(file, "joints", f"the joint table is the robot's, in {robot.path}: a spec that names a "
                                            "robot (task.robot) lists no [[joints]]")
        joints = robot.joints
    else:
        joints = _parse_joints(file, _get(raw, "joints", list, "joints", file))

    total_act = _get(task, "total_act", int, "task.total_act", file, None)
    if total_act is not None and total_act != len(joints):
        mismatch("task.total_act", "task.total_act", total_act, len(joints),
                 f"printed {total_act} but the joint list has {len(joints)} entries")

    brows = _get(raw, "obs", list, "obs", file)
    if not brows:
        raise SpecError(file, "obs", "the observation list is empty (no [[obs]] rows)")
    blocks, dims = _parse_blocks(file, _take_robot_blocks(file, brows, robot), len(joints), known, mismatch)

    total_obs = _get(task, "total_obs", int, "task.total_obs", file, None)
    if total_obs is not None and total_obs != sum(dims):
        mismatch("task.total_obs", "task.total_obs", total_obs, sum(dims),
                 f"printed {total_obs} but the blocks sum to {sum(dims)}")
    unused = sorted(set(known) - {w.split(": ")[1] for w in warns})
    if unused:
        raise SpecError(file, "known_inconsistencies", f"{unused[0]!r} is listed but the spec is consistent there")

    generator = _get(task, "generator", str, "task.generator", file, "mirror")
    if not generator:
        raise SpecError(file, "task.generator", "must not be empty")
    group_order = _get(task, "group_order", int, "task.group_order", file, None)
    if group_order is not None and group_order < 1:
        raise SpecError(file, "task.group_order", f"must be at least 1, got {group_order}")
    grows = _get(raw, "generators", list, "generators", file, [])
    if grows and robot is not None:
        raise SpecError(file, "generators", "a spec with generators lists its own joint table (it names no robot, "
                                            "task.robot)")
    if grows and mode == "asymmetric":
        raise SpecError(file, "generators", 'mode = "asymmetric" (eq. 9) allows one generator only')
    if len(grows) > MAX_GENERATORS - 1:
        raise SpecError(file, "generators", f"{len(grows)} rows, more than the {MAX_GENERATORS - 1} a spec may list "
                                            f"(|G| at most {2 ** MAX_GENERATORS})")
    extra = _parse_generators(file, grows, joints, blocks, generator)
    order = 2 ** (1 + len(extra))
    if extra and onehot and sum(dims) + order > MAX_OBS_DIM:
        raise SpecError(file, "generators", f"the one-hot's {order} entries bring the observation to "
                                            f"{sum(dims) + order} entries, more than the {MAX_OBS_DIM} a spec may have")

    return Spec(
        path=file, name=name, mode=mode, side_onehot=onehot, joints=joints, obs=tuple(blocks),
        warnings=tuple(warns), train=dict(raw.get("train", {})), env=dict(raw.get("env", {})),
        task={k: v for k, v in task.items() if k != "robot"}, robot=task.get("robot"),
        robot_file=robot.path if robot else None, generator=generator, extra_generators=extra,
        group_order=group_order,
    )


_HEADER = re.compile(r"^\s*\[")
_KEY_LINE = {key: re.compile(rf"""^\s*{key}\s*=\s*(?:"([^"\\]*)"|'([^']*)')""") for key in ("name", "use", "robot")}


def _tables(lines: list[str]) -> list[tuple[str, int, int]]:
    """(header, first line, end) of each table of TOML text: its header line to its last key line
    (the comments and blank lines after it go with what follows)."""
    heads = [i for i, ln in enumerate(lines) if _HEADER.match(ln)]
    out = []
    for a, b in zip(heads, heads[1:] + [len(lines)]):
        end = a + 1
        for k in range(a + 1, b):
            if lines[k].strip() and not lines[k].lstrip().startswith("#"):
                end = k + 1
        out.append((lines[a].split("#")[0].replace(" ", "").strip(), a, end))
    return out


def _key(lines: list[str], a: int, end: int, key: str) -> tuple[int, str] | None:
    """The line and string value of ``key = "..."`` in the table at lines[a:end]."""
    for k in range(a + 1, end):
        m = _KEY_LINE[key].match(lines[k])
        if m:
            return k, m.group(1) if m.group(1) is not None else m.group(2)
    return None


def standalone_text(task_or_path: str | os.PathLike) -> str:
    """The spec's text with its robot written in: the robot's joint rows before the first
    ``[[obs]]`` row, each ``use`` row replaced by the robot's block (comments included), no
    ``task.robot``. It parses to the same `Spec` (which is checked), needs no robot file, and is
    what `symrl audit --fix` edits into ``<name>.fixed.toml``. A spec without a robot: its text.

    Raises:
        SpecError: the spec does not load, or (TOML this function does not follow, such as a
            multi-line array opening a line with ``[``) its text cannot be written out so.
    """
    spec = load_spec(task_or_path, warn=False)
    text = _read_text(Path(spec.path))
    if spec.robot is None:
        return text
    rlines = _read_text(Path(spec.robot_file)).split("\n")
    rtables = _tables(rlines)
    joint_rows, blocks, prev = [], {}, 0
    for header, a, end in rtables:
        start = a  # with the comments right above the header (after the previous table)
        while start > prev and rlines[start - 1].lstrip().startswith("#"):
            start -= 1
        if header == "[[joints]]":
            joint_rows += ([""] if joint_rows else []) + rlines[start:end]
        elif header == "[[obs]]" and (name := _key(rlines, a, end, "name")):
            blocks[name[1]] = rlines[a:end]
        prev = end
    lines = text.split("\n")
    first_obs = None
    for header, a, end in reversed(_tables(lines)):  # from the end: a replacement leaves the rows above in place
        if header == "[task]" and (robot := _key(lines, a, end, "robot")):
            lines[robot[0]] = None  # dropped below, once the line numbers are no longer needed
        elif header == "[[obs]]":
            first_obs = a
            use = _key(lines, a, end, "use")
            if use and use[1] in blocks:
                lines[a:end] = blocks[use[1]]
    if first_obs is not None:  # the joint rows before the first block and the comments right above it
        while first_obs > 0 and (lines[first_obs - 1] or "").lstrip().startswith("#"):
            first_obs -= 1
        note = f"# The joint table of robot {spec.robot!r} (robots/{spec.robot}.toml), written in."
        lines[first_obs:first_obs] = [note, *joint_rows, ""]
    out = "\n".join(ln for ln in lines if ln is not None)
    try:
        again = _parse(spec.path, _read_toml(Path(spec.path), out))
    except SpecError as e:
        again = e
    # the same Spec but that it names no robot
    if isinstance(again, SpecError) or dataclasses.replace(again, robot=spec.robot, robot_file=spec.robot_file) != spec:
        raise SpecError(spec.path, "task.robot", f"cannot write the rows of {spec.robot_file} into the spec's text "
                                                 f"({again if isinstance(again, SpecError) else 'it reads otherwise'})")
    return out
