"""The import graph of symrl/, read with `ast` from every module (imports at module level and inside
functions, ``import x`` and ``from x import y``, and a module named by a string in a call, as a lazy
registry entry does): packages point one way, down `LAYERS`; no circle between packages, nor between
the modules of one package; the CLI names each command module in an import statement; ``import symrl``
does only what its comments justify."""

import ast
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "symrl"

LAYERS = [
    # From the top down: a module may import modules of its own node and of lower layers only; the
    # nodes of one layer import none of each other. A node is a package (symrl.train), the CLI, one
    # command module (symrl/<area>/command.py: argument parsing, which may call an audit before
    # training), or a module at the top of symrl/ (symrl.errors; `symrl` itself for __version__).
    ("symrl.cli",),
    ("symrl.audit.command", "symrl.compare.command", "symrl.envs.command", "symrl.policy.command",
     "symrl.train.command"),
    ("symrl.compare",),
    ("symrl.audit",),
    ("symrl.policy",),
    ("symrl.interop",),  # brax's trainer and Playground envs: over train and envs, under policy (sim-to-sim)
    ("symrl.train",),
    ("symrl.envs", "symrl.methods"),
    ("symrl.symmetry",),
    ("symrl.user_modules",),
    ("symrl", "symrl._verify", "symrl.errors", "symrl.files", "symrl.gait", "symrl.stats"),
]

# Imports that break the rules and are on their way out, as (importing module, imported module). An
# entry whose import is gone fails the test: delete it then.
KNOWN_CYCLE_EDGES: set = set()  # circles inside a package
KNOWN_LAYER_EDGES = {  # imports up the layers
    # the registry's `playground-humanoid-run` entry names its class in symrl/interop/playground.py
    ("symrl.envs.registry", "symrl.interop.playground"),
}


class Edge(NamedTuple):
    """One import of a symrl module by another."""

    source: str
    target: str
    where: str
    """``symrl/x.py:LINE``."""
    typing_only: bool
    """Under ``if TYPE_CHECKING:``: never run, so it closes no import circle (it still counts for the layers)."""
    by_name: bool = False
    """The module named by a string in a call (``lazy("symrl.envs.toy", "ToyReach")``): imported on
    first use, so it closes no import circle either (it counts for the layers)."""


def _modules() -> dict[str, Path]:
    """Dotted name -> file of every module under symrl/, the native extension included."""
    out = {}
    for path in sorted(PACKAGE.rglob("*")):
        if path.suffix not in (".py", ".so", ".pyd") or "__pycache__" in path.parts:
            continue
        rel = path.relative_to(ROOT).with_name(path.name.split(".")[0])
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _typing_only_nodes(tree: ast.AST) -> set[int]:
    """ids of the import statements inside ``if TYPE_CHECKING:`` blocks."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            ids |= {id(n) for stmt in node.body for n in ast.walk(stmt) if isinstance(n, (ast.Import, ast.ImportFrom))}
    return ids


def _existing(name: str) -> str:
    """The longest prefix of dotted `name` that is a module of the package."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def imports_of(name: str, path: Path, source: str | None = None) -> list[Edge]:
    """The symrl modules that module `name` (file `path`, or the text `source`) imports."""
    tree = ast.parse(source if source is not None else path.read_text(encoding="utf-8"))
    typing_only = _typing_only_nodes(tree)
    where = lambda node: f"{path.relative_to(ROOT)}:{node.lineno}"  # noqa: E731
    edges = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package, one level up per extra dot
                base = name.split(".") if path.name.startswith("__init__.") else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # `from pkg import sub` imports the module pkg.sub where there is one
            targets = [f"{module}.{a.name}" if f"{module}.{a.name}" in MODULES else module for a in node.names]
        for target in targets:
            if target.split(".")[0] == "symrl" and _existing(target) != name:
                edges.append(Edge(name, _existing(target), where(node), id(node) in typing_only))
        if isinstance(node, ast.Call):
            for arg in node.args:
                target = arg.value.split(":")[0] if isinstance(arg, ast.Constant) and isinstance(arg.value, str) else ""
                if "." in target and target in MODULES and target != name:
                    edges.append(Edge(name, target, where(node), id(node) in typing_only, by_name=True))
    return edges


def all_imports() -> list[Edge]:
    return [e for name, path in MODULES.items() if path.suffix == ".py" for e in imports_of(name, path)]


def node_of(module: str) -> str:
    """The graph node module `module` belongs to (see `LAYERS`)."""
    parts = module.split(".")
    if module == "symrl.cli" or (len(parts) == 3 and parts[2] == "command"):
        return module
    if len(parts) >= 2 and (PACKAGE / parts[1]).is_dir():
        return ".".join(parts[:2])
    return module


def layer_of() -> dict[str, int]:
    return {node: i for i, layer in enumerate(LAYERS) for node in layer}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of `graph` as ``[a, b, ..., a]``, or None."""
    state = {}  # node -> 1 on the current path, 2 done

    def visit(node, path):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt, path)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node, [])):
            return found
    return None


def layer_violations(edges: list[Edge], allowed=frozenset()) -> list[str]:
    """One line per import that does not point down `LAYERS` (or whose node is in no layer); `allowed`
    edges left out."""
    layers = layer_of()
    bad = []
    for e in edges:
        src, dst = node_of(e.source), node_of(e.target)
        if src == dst or (e.source, e.target) in allowed:
            continue
        if src not in layers or dst not in layers:
            bad.append(f"{e.where}: {next(n for n in (src, dst) if n not in layers)} is in no layer of LAYERS")
        elif layers[dst] <= layers[src]:
            how = "beside it in" if layers[dst] == layers[src] else "above it, in"
            bad.append(f"{e.where}: {src} imports {e.target}: {dst} is {how} layer {layers[dst]} (LAYERS)")
    return bad


def node_graph(edges: list[Edge]) -> dict[str, set[str]]:
    """Node -> the other nodes it imports (`KNOWN_LAYER_EDGES` left out)."""
    graph = defaultdict(set)
    for e in edges:
        if node_of(e.source) != node_of(e.target) and (e.source, e.target) not in KNOWN_LAYER_EDGES:
            graph[node_of(e.source)].add(node_of(e.target))
    return graph


def module_cycle(edges: list[Edge], allowed=frozenset()) -> list[str] | None:
    """A circle among the modules of one package (imports that run only; `allowed` edges left out)."""
    graph = defaultdict(set)
    for e in edges:
        runs = not (e.typing_only or e.by_name)
        if runs and node_of(e.source) == node_of(e.target) and (e.source, e.target) not in allowed:
            graph[e.source].add(e.target)
    return find_cycle(graph)


def test_every_node_has_a_layer_and_one_only():
    nodes = [n for layer in LAYERS for n in layer]
    assert len(nodes) == len(set(nodes))
    missing = sorted({node_of(m) for m in MODULES} - set(nodes))
    assert not missing, f"modules in no layer of LAYERS: {missing}"


def test_imports_point_down_the_layers():
    edges = all_imports()
    bad = layer_violations(edges, KNOWN_LAYER_EDGES)
    assert not bad, "\n".join(bad)
    present = {(e.source, e.target) for e in edges}
    assert not KNOWN_LAYER_EDGES - present, f"gone: delete from KNOWN_LAYER_EDGES: {KNOWN_LAYER_EDGES - present}"


def test_no_circle_between_packages():
    cycle = find_cycle(node_graph(all_imports()))
    assert cycle is None, " -> ".join(cycle)


def test_no_circle_between_the_modules_of_a_package():
    edges = all_imports()
    cycle = module_cycle(edges, KNOWN_CYCLE_EDGES)
    assert cycle is None, " -> ".join(cycle)
    present = {(e.source, e.target) for e in edges if not (e.typing_only or e.by_name)}
    assert not KNOWN_CYCLE_EDGES - present, f"gone: delete from KNOWN_CYCLE_EDGES: {KNOWN_CYCLE_EDGES - present}"


def test_the_checks_catch_planted_imports():
    """Imports planted in symrl/train/gae.py: one of compare (up the layers, and a circle: compare
    imports policy, which imports train), one of the loop (a circle inside symrl.train: the loop imports gae through the
    trainer)."""
    edges = all_imports()
    up = imports_of("symrl.train.gae", MODULES["symrl.train.gae"], "def f():\n    from symrl.compare import metrics\n")
    assert layer_violations(up) == [
        "symrl/train/gae.py:2: symrl.train imports symrl.compare.metrics: symrl.compare is above it, in layer 2 "
        "(LAYERS)"]
    # the circle through the planted import: compare loads policies (its gait episodes), policy imports train
    assert find_cycle(node_graph(edges + up)) == ["symrl.policy", "symrl.train", "symrl.compare", "symrl.policy"]
    assert find_cycle(node_graph(edges)) is None
    loop = imports_of("symrl.train.gae", MODULES["symrl.train.gae"], "import symrl.train.loop\n")
    assert module_cycle(edges + loop, KNOWN_CYCLE_EDGES) is not None
    assert module_cycle(edges, KNOWN_CYCLE_EDGES) is None


def test_the_cli_imports_every_command_module_by_name():
    """`symrl.cli.commands` imports each symrl/<area>/command.py in an import statement (no module
    names in strings), and no other module imports a command module or the CLI."""
    commands = {m for m in MODULES if node_of(m) == m and m.endswith(".command")}
    tree = ast.parse((PACKAGE / "cli.py").read_text(encoding="utf-8"))
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "commands")
    named = {f"{n.module}.{a.name}" for n in ast.walk(fn) if isinstance(n, ast.ImportFrom) for a in n.names}
    assert named == commands
    assert "importlib" not in (PACKAGE / "cli.py").read_text(encoding="utf-8")
    into = [e.where for e in all_imports() if node_of(e.target) in commands | {"symrl.cli"} and e.source != "symrl.cli"]
    assert not into, into


def test_import_symrl_only_sets_the_xla_flag_and_the_warp_finder():
    """``import symrl`` imports no other symrl module and no jax; building the CLI's parser imports no
    jax either (`symrl.cli.compile_cache`, which runs after it, must come before jax)."""
    code = ("import os, sys; import symrl; print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('symrl', 'jax', 'numpy'))); print(type(sys.meta_path[0]).__name__); print(os.environ['XLA_FLAGS']); "
            "from symrl.cli import build_parser; build_parser(); print('jax' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "SYMRL_XLA_CPU_CONCURRENT", "SYMRL_SHOW_WARP")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env, cwd=ROOT)
    mods, finder, flags, jax = out.stdout.splitlines()
    assert mods == "['symrl']" and finder == "_QuietWarpImport"
    assert flags == "--xla_cpu_enable_concurrency_optimized_scheduler=false" and jax == "False"
