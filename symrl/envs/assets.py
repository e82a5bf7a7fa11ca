"""Model loading: dm_control suite MJCF files, edited in memory for MJX.

The suite folder is found through the installed ``dm_control`` package (without importing it:
its import pulls in rendering libraries) or, where dm_control is not installed (the GPU
machine), through the environment variable ``SYMRL_DM_CONTROL_SUITE`` pointing at a copy
(``.assets/dm_control_suite`` made by ``shared/gpu/prepare.sh``). The MJCF files are never
copied into this repository; every edit (removed bodies, sensors, contacts) happens on a
``mujoco.MjSpec`` in memory. Every file is read by `mjcf_spec`, which turns MuJoCo's parse error
into one line naming the file and the line (`ModelParseError`).
"""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path
from typing import Iterable, Sequence

import mujoco
import numpy as np

from symrl.symmetry import SpecError

SUITE_ENV = "SYMRL_DM_CONTROL_SUITE"


class ModelParseError(SpecError):
    """An MJCF file MuJoCo cannot parse: one line ``<file>: line <n>: <problem>`` naming the file
    the error is in (an included one where it is there; MuJoCo's message names neither it nor,
    for a schema error in it, the line). A `SpecError`, so every command reports it as bad input
    (one line, exit 2)."""


def mjcf_spec(path: str | os.PathLike) -> mujoco.MjSpec:
    """``mujoco.MjSpec.from_file(path)``, a parse error raised as `ModelParseError`."""
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise _parse_error(Path(path), str(e)) from None


_INCLUDE = re.compile(r"""<include\s+file\s*=\s*["']([^"']+)["']""")
_TINYXML = re.compile(r"Error=(\w+).*?Line number=(\d+)(?::\s*XMLElement name=(\S+))?", re.S)
_ELEMENT = re.compile(r"Element '([^']*)', line (\d+)")


def _parse_error(path: Path, message: str, depth: int = 0) -> ModelParseError:
    """Where MuJoCo's parse error `message` for the file `path` is, as one line. Its forms: an XML
    syntax error (tinyxml's, with the line), in the file or, as an "Include error", in the file an
    ``<include>`` names (the line given is the include's); a schema or value error ("Element
    'geom', line 19"), whose line is 0 when the element is in an included file: then each included
    file is parsed alone, and the one that fails with the same problem gives the line."""
    first = " ".join(re.sub(r"^XML Error:\s*", "", message.strip()).split("\n")[0].split())
    tiny = _TINYXML.search(message)
    elements = _ELEMENT.findall(message)
    lines = _lines(path)
    if elements and elements[-1][0] == "include" and int(elements[-1][1]) > 0:
        n = int(elements[-1][1])
        inc = _INCLUDE.search(lines[n - 1]) if n <= len(lines) else None
        target = path.parent / inc.group(1) if inc else None
        if target is not None and tiny:
            return _located(target, tiny.group(2), _tiny_problem(tiny) + f" (included from {path} line {n})")
        if target is not None and not target.is_file():
            return _located(path, n, f"cannot open the included file {target}")
        return _located(path, n, first)
    if tiny:
        return _located(path, tiny.group(2), _tiny_problem(tiny))
    problem = first + (f" (element {elements[-1][0]!r})" if elements else "")
    if elements and int(elements[-1][1]) > 0:
        return _located(path, elements[-1][1], problem)
    for inc in (_INCLUDE.search(ln) for ln in lines) if depth < 8 else ():
        target = path.parent / inc.group(1) if inc else None
        if target is None or not target.is_file():
            continue
        try:
            mujoco.MjSpec.from_file(str(target))
        except ValueError as e:
            inner = _parse_error(target, str(e), depth + 1)
            if first in inner.problem:
                return ModelParseError(inner.file, inner.field, f"{inner.problem} (included from {path})")
    where = "; the element is in a file it includes (MuJoCo names no line)" if elements else ""
    return ModelParseError(path, "model", f"MuJoCo cannot parse it: {problem}{where}")


def _lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []


def _tiny_problem(m: re.Match) -> str:
    return f"XML syntax error {m.group(1)}" + (f" in element {m.group(3)!r}" if m.group(3) else "")


def _located(path: Path, line, problem: str) -> ModelParseError:
    return ModelParseError(path, f"line {line}", f"MuJoCo cannot parse it: {problem}")


def suite_dir() -> Path:
    """The folder holding dm_control's suite MJCF files (``humanoid.xml``, ``common/`` ...)."""
    env = os.environ.get(SUITE_ENV)
    spec = importlib.util.find_spec("dm_control")
    if spec is not None and spec.origin is not None:
        d = Path(spec.origin).parent / "suite"
        if (d / "humanoid.xml").is_file():
            return d
    if env:
        d = Path(env).expanduser()
        if (d / "humanoid.xml").is_file():
            return d
        raise FileNotFoundError(f"{SUITE_ENV}={env}: no humanoid.xml there (run shared/gpu/prepare.sh)")
    raise FileNotFoundError(
        f"dm_control's suite folder not found: install dm_control, or set {SUITE_ENV} to a copy of "
        "its suite folder (shared/gpu/prepare.sh makes .assets/dm_control_suite)")


def suite_spec(name: str) -> mujoco.MjSpec:
    """A fresh, editable MjSpec of ``suite/<name>.xml`` (includes resolved relative to the file)."""
    path = suite_dir() / f"{name}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such dm_control suite model")
    return mjcf_spec(path)


def delete_named(spec: mujoco.MjSpec, kind: str, names: Iterable[str]) -> None:
    """Delete elements (``kind`` in body, geom, site, sensor, actuator, hfield, tendon...) by name."""
    for n in names:
        el = getattr(spec, kind)(n)
        if el is None:
            raise KeyError(f"{spec.modelname}: no {kind} named {n!r}")
        spec.delete(el)


def keep_sensors(spec: mujoco.MjSpec, names: Sequence[str]) -> None:
    """Delete every sensor not in ``names`` (MJX computes all of them every step)."""
    keep = set(names)
    for s in list(spec.sensors):
        if s.name not in keep:
            spec.delete(s)
    missing = keep - {s.name for s in spec.sensors}
    if missing:
        raise KeyError(f"{spec.modelname}: no sensors {sorted(missing)}")


def floor_pairs_only(spec: mujoco.MjSpec, floor: str, geoms: Sequence[str]) -> None:
    """Disable every contact, then add explicit ``floor``–geom pairs for ``geoms``.

    Contact parameters of each pair follow MuJoCo's own mixing for two geoms of equal priority
    and solmix: condim and friction the maximum, solref and solimp the mean. So a kept contact
    behaves as it did in the unedited model; the pruned ones simply no longer exist.
    """
    by_name = {g.name: g for g in spec.geoms}
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
    f = by_name[floor]
    for n in geoms:
        g = by_name[n]
        spec.add_pair(
            name=f"{floor}_{n}", geomname1=floor, geomname2=n,
            condim=int(max(f.condim, g.condim)),
            friction=np.maximum(_friction5(f.friction), _friction5(g.friction)),
            solref=(np.asarray(f.solref) + np.asarray(g.solref)) / 2,
            solimp=(np.asarray(f.solimp) + np.asarray(g.solimp)) / 2,
        )


def floor_contact_geoms(spec: mujoco.MjSpec, contacts: str, feet: Sequence[str], robot: str,
                        feet_word: str = "feet") -> Sequence[str]:
    """The geoms a robot's ``contacts`` setting pairs with the plane ``floor`` (`floor_pairs_only`):
    `feet` for `feet_word` ("feet"; dm_control's quadruped: "toes"), every geom but the floor for
    "body".

    Raises:
        ValueError: naming `robot`, for any other setting.
    """
    if contacts == feet_word:
        return feet
    if contacts == "body":
        return [g.name for g in spec.geoms if g.name != "floor"]
    raise ValueError(f"{robot}: contacts must be '{feet_word}' or 'body', got {contacts!r}")


def pairs_by_priority(spec: mujoco.MjSpec, floor: str, condim: int) -> None:
    """Give every ``floor``–geom pair (`floor_pairs_only`) MuJoCo's mixing for unequal priorities:
    the parameters (friction, solref, solimp) of the geom of higher priority (a Menagerie robot's
    feet, priority 1), the floor's on a tie; and `condim`."""
    by_name = {g.name: g for g in spec.geoms}
    f = by_name[floor]
    for pair in spec.pairs:
        g = by_name[pair.geomname2]
        src = g if g.priority > f.priority else f
        fr = np.asarray(src.friction, np.float64)
        pair.friction = np.array([fr[0], fr[0], fr[1], fr[2], fr[2]])
        pair.solref, pair.solimp = np.asarray(src.solref), np.asarray(src.solimp)
        pair.condim = condim


def _friction5(fr) -> np.ndarray:
    """A geom's 3 friction coefficients as a pair's 5 (tangent, tangent, torsional, rolling, rolling)."""
    fr = np.asarray(fr, np.float64)
    return np.array([fr[0], fr[0], fr[1], fr[2], fr[2]])


def set_solver(spec: mujoco.MjSpec, iterations: int, ls_iterations: int, timestep: float | None = None,
               implicit_damping: bool = False) -> None:
    """Newton solver with few iterations (what MJX is fast with; see shared/gpu/README.md).

    ``implicit_damping=False`` disables Euler's implicit joint damping (one fewer linear solve per
    step), fine where joint damping is small; heavily damped joints (the quadruped's 30) keep it.
    """
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = iterations
    spec.option.ls_iterations = ls_iterations
    if not implicit_damping:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    if timestep is not None:
        spec.option.timestep = timestep


# --- the paper's robots: MuJoCo Menagerie and IsaacGymEnvs' humanoid ------------------------------

ISAACGYMENVS_ENV = "SYMRL_ISAACGYMENVS"
ISAACGYMENVS_URL = "https://github.com/isaac-sim/IsaacGymEnvs/blob/main/assets/mjcf/nv_humanoid.xml"


def menagerie_spec(name: str, entry: str = "scene") -> mujoco.MjSpec:
    """A fresh MjSpec of MuJoCo Menagerie's robot ``name`` (its ``entry``: "scene" or the robot's
    own file), through the ``mujoco-menagerie`` package: it downloads the model once, or reads the
    folder ``$MENAGERIE_ROOT`` points at (offline, e.g. a copy holding only the text files).

    Mesh geoms, meshes and file textures (and the materials that use them) are removed, so that
    the full model and a mesh-free copy give the same MJX model: every body of the robots used
    here has an explicit inertial, so masses do not change; contact geoms are primitives the
    task adds or keeps.

    Raises:
        FileNotFoundError: naming ``<name>/<entry>.xml`` and ``MENAGERIE_ROOT``, when the package can
            neither read the model there nor download it (it raises its own ``MenagerieError``).
    """
    import mujoco_menagerie

    try:
        xml = mujoco_menagerie.get(name).xml(entry)
    except mujoco_menagerie.MenagerieError as e:
        raise FileNotFoundError(f"{name}/{entry}.xml: not found ({e}); set MENAGERIE_ROOT to a MuJoCo Menagerie "
                                "folder (or let mujoco-menagerie download it)") from e
    spec = mjcf_spec(xml)  # the package's .spec(entry), read by mjcf_spec
    strip_meshes(spec)
    return spec


def strip_meshes(spec: mujoco.MjSpec) -> None:
    """Delete every mesh geom and mesh, and every file texture with the materials that use it."""
    for g in list(spec.geoms):
        if g.meshname:
            spec.delete(g)
    for m in list(spec.meshes):
        spec.delete(m)
    gone = {t.name for t in spec.textures if t.file}
    for t in list(spec.textures):
        if t.name in gone:
            spec.delete(t)
    for m in list(spec.materials):
        if any(t in gone for t in m.textures if t):
            for g in spec.geoms:
                if g.material == m.name:
                    g.material = ""
            spec.delete(m)


def isaacgymenvs_humanoid_spec() -> mujoco.MjSpec:
    """A fresh MjSpec of IsaacGymEnvs' ``nv_humanoid.xml`` (the paper's CG humanoid) from the folder
    ``$SYMRL_ISAACGYMENVS`` names. The file uses the materials ``self`` and ``grid`` without
    defining them (dm_control's common/materials.xml does); they are added here, in memory."""
    env = os.environ.get(ISAACGYMENVS_ENV)
    if not env:
        raise FileNotFoundError(f"the CG humanoid needs IsaacGymEnvs' nv_humanoid.xml: set {ISAACGYMENVS_ENV} to "
                                f"the folder holding it (download: {ISAACGYMENVS_URL})")
    path = Path(env).expanduser() / "nv_humanoid.xml"
    if not path.is_file():
        raise FileNotFoundError(f"{ISAACGYMENVS_ENV}={env}: no nv_humanoid.xml there (download: {ISAACGYMENVS_URL})")
    spec = mjcf_spec(path)
    have = {m.name for m in spec.materials}
    for name, rgba in (("self", (0.7, 0.5, 0.3, 1.0)), ("grid", (0.2, 0.3, 0.4, 1.0))):
        if name not in have:
            spec.add_material(name=name, rgba=rgba)
    return spec
