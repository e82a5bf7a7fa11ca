"""symrl: morphological-symmetry-aware deep RL (JAX trainer, MJX tasks, Rust verifier)."""

import os as _os

__version__ = "0.1.0"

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
