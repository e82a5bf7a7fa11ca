"""The paper's five methods side by side, `ppo`, `aug`, `emlp`, `marl`, `sym`, and the `mirror`
baseline (rsl_rl's mirror loss); see each module."""

import importlib

METHOD_NAMES = ("ppo", "aug", "emlp", "marl", "sym", "mirror")
"""The methods, in the order of tables, plots and ``symrl train --help``; the keys of `METHODS`
(a test checks), kept here as plain strings for what must not import jax (the CLI's parser)."""

# Imported on first use (PEP 562): building the CLI's parser needs only METHOD_NAMES, and must not pay
# for importing jax and flax (nor import jax before `symrl.cli.compile_cache` sets its cache folder).
_EXPORTS = {
    "Aug": "aug", "mirror_batch": "aug", "Batch": "base", "Method": "base", "EMLP": "emlp", "MARL": "marl",
    "Mirror": "mirror", "MLP": "networks", "Gaussian": "networks", "PPO": "ppo", "Sym": "sym",
    "METHODS": "registry", "UnknownMethodError": "registry", "make_method": "registry", "names": "registry",
}
__all__ = sorted([*_EXPORTS, "METHOD_NAMES"])


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"symrl.methods.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'symrl.methods' has no attribute {name!r}")
