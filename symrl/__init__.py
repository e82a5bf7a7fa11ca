"""symrl: morphological-symmetry-aware deep RL (JAX trainer, MJX tasks, Rust verifier)."""

import os as _os


def _version() -> str:
    """The installed package's version, which maturin takes from verify/Cargo.toml; from that file
    where symrl runs from a source tree it was not installed from (``PYTHONPATH=.``)."""
    from importlib import metadata

    try:
        return metadata.version("symrl")
    except metadata.PackageNotFoundError:
        import re

        cargo = _os.path.join(_os.path.dirname(_os.path.dirname(__file__)), "verify", "Cargo.toml")
        with open(cargo, encoding="utf-8") as f:
            return re.search(r'^version = "([^"]+)"', f.read(), re.M).group(1)


__version__ = _version()

XLA_CPU_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler"


def _avoid_xla_cpu_deadlock() -> None:
    """Turn off XLA:CPU's concurrency-optimised scheduler unless XLA_FLAGS already sets it.

    On jaxlib 0.10 a batched LAPACK call (MJX's Cholesky factorisations: the Newton solver, implicit
    damping) splits its batch over XLA's CPU thread pool and blocks its worker until the shards are
    done. When that scheduler runs two such calls side by side inside a scan, on a machine with few
    cores, both workers block and the shards behind them never run: the process hangs at 0% CPU
    (seen on 2 cores: quadruped-locomotion with 5 vmapped seeds of 64 envs). The flag only affects
    CPU programs and is read when jax creates its first backend, so it must be set before that.
    ``SYMRL_XLA_CPU_CONCURRENT=1`` keeps XLA's default.
    """
    if _os.environ.get("SYMRL_XLA_CPU_CONCURRENT", "") not in ("", "0"):
        return
    flags = _os.environ.get("XLA_FLAGS", "")
    if XLA_CPU_SCHEDULER_FLAG not in flags:
        _os.environ["XLA_FLAGS"] = f"{flags} {XLA_CPU_SCHEDULER_FLAG}=false".strip()


_avoid_xla_cpu_deadlock()


class _QuietWarpImport:
    """``mujoco.mjx`` imports its optional warp backend at import time and prints "Failed to import
    warp: ..." and "Failed to import mujoco_warp: ..." where warp is not installed (every machine
    symrl runs on: it steps MJX's jax implementation). This finder, consulted once when
    ``mujoco.mjx.warp`` is first imported (by brax or mjx, whichever comes first), drops those two
    lines and prints anything else the import prints. ``SYMRL_SHOW_WARP=1`` keeps them."""

    NAME = "mujoco.mjx.warp"

    def find_spec(self, name, path=None, target=None):
        import sys

        if name != self.NAME:
            return None
        sys.meta_path.remove(self)
        from importlib.util import find_spec

        spec = find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            import contextlib
            import io

            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                run(module)
            kept = [line for line in buf.getvalue().splitlines()
                    if not line.startswith(("Failed to import warp:", "Failed to import mujoco_warp:"))]
            if kept:
                print("\n".join(kept))

        spec.loader.exec_module = exec_module
        return spec


if _os.environ.get("SYMRL_SHOW_WARP", "") in ("", "0"):
    import sys as _sys

    if "mujoco.mjx.warp" not in _sys.modules:
        _sys.meta_path.insert(0, _QuietWarpImport())
