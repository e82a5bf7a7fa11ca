"""Shared test set-up: faster XLA CPU compiles and a persistent compilation cache outside the repo.

XLA compile time dominates these tests on CPU.
- The persistent cache (default ``~/.cache/symrl/jax``, or ``$SYMRL_JAX_CACHE``) lets repeated runs,
  and tests within one run that build identical programs, skip recompiling. Every test passes
  with an empty cache, only slower.
- ``--xla_cpu_use_fusion_emitters=false`` (XLA's older elemental emitters) cuts CPU compile time of
  a training step by about 40% at no measurable cost in run time for these small programs (see
  bench/toy_cpu.md). It is only set for jaxlib versions known to have the flag: XLA aborts on an
  unknown flag. Set SYMRL_TEST_XLA_FLAGS=0 to keep XLA's defaults.
"""

import os

_FAST_COMPILE = "--xla_cpu_use_fusion_emitters=false"
if os.environ.get("SYMRL_TEST_XLA_FLAGS", "1") != "0":
    from importlib.metadata import version

    if version("jaxlib").startswith(("0.10.", "0.11.")) and "fusion_emitters" not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _FAST_COMPILE).strip()

import jax  # noqa: E402  (after XLA_FLAGS: the backend reads them when it starts)

_CACHE = os.environ.get("SYMRL_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "symrl", "jax"))
os.makedirs(_CACHE, exist_ok=True)
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
