"""The notebooks: committed without outputs, one FULL switch each, and they run top to bottom.

Each notebook is executed with nbclient in a kernel of this interpreter (the venv's ipykernel),
with the JAX persistent compilation cache of conftest.py passed to the kernel through JAX's own
environment variables, so that repeated runs skip most of XLA's compile time (they pass with an
empty cache too, only slower).
"""

import json
import os
import re
import sys
import time
from pathlib import Path

import jax
import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
EXPECTED = ["01_symmetry_spec_and_audit", "02_train_and_compare", "03_bring_your_own_robot",
            "04_from_policy_to_robot"]
CELL_TIMEOUT = 600  # seconds per cell; a whole notebook takes well under a minute with a warm cache


def _read(path):
    return nbformat.read(path, as_version=4)


def test_the_notebooks_are_there():
    assert [p.stem for p in NOTEBOOKS] == EXPECTED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_without_outputs(path):
    nb = _read(path)
    nbformat.validate(nb)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: cell {i} has outputs (strip them before committing)"
            assert cell.execution_count is None, f"{path.name}: cell {i} has an execution count"
        assert "execution" not in cell.metadata, f"{path.name}: cell {i} has execution timings"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_one_full_switch_near_the_top(path):
    code = [c.source for c in _read(path).cells if c.cell_type == "code"]
    assert re.match(r"FULL = False\b", code[0]), f"{path.name}: the first code cell must start with `FULL = False`"
    assert sum(len(re.findall(r"(?m)^FULL = ", src)) for src in code) == 1


def _kernel_name(tmp_path, monkeypatch) -> str:
    """``python3`` if it launches this interpreter (jupyter_client runs a kernelspec whose argv[0]
    is ``python``/``python3`` with sys.executable), else a temporary kernelspec that does."""
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        argv0 = KernelSpecManager().get_kernel_spec("python3").argv[0]
    except NoSuchKernel:
        argv0 = None
    aliases = {"python", f"python{sys.version_info[0]}", "python{}.{}".format(*sys.version_info[:2])}
    if argv0 in aliases or (argv0 and os.path.realpath(argv0) == os.path.realpath(sys.executable)):
        return "python3"
    kdir = tmp_path / "jupyter" / "kernels" / "symrl-python"
    kdir.mkdir(parents=True)
    (kdir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "symrl (this interpreter)", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    return "symrl-python"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch):
    cache = jax.config.jax_compilation_cache_dir  # conftest.py's cache folder
    if cache:
        monkeypatch.setenv("SYMRL_JAX_CACHE", cache)
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", cache)
        monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
        monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
    nb = _read(path)
    work = tmp_path / "cwd"
    work.mkdir()
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name=_kernel_name(tmp_path, monkeypatch),
                                     resources={"metadata": {"path": str(work)}})
    t0 = time.perf_counter()
    client.execute()  # raises CellExecutionError naming the cell and its traceback
    print(f"{path.name}: {time.perf_counter() - t0:.1f} s")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    assert not list(work.iterdir()), "the notebook wrote into its working folder (use a temporary folder)"
