"""The paper's five methods side by side, `ppo`, `aug`, `emlp`, `marl`, `sym`, and the `mirror`
baseline (rsl_rl's mirror loss); see each module.

Each is built for the group G of the task's symmetry (`group_operators`): G = {e, g} for a spec of one
mirror, |G| = 2^k for k commuting generators (docs/methods.md, "Groups of several generators"). Over
any G, `emlp`, `sym` and `marl` are equivariant (their critics invariant) under every element, `sym`'s
coupled ratio is invariant, and `aug` and `mirror` use every element's image; with one mirror each
method runs the code of one mirror, unchanged."""

import importlib

METHOD_NAMES = ("ppo", "aug", "emlp", "marl", "sym", "mirror")
"""The methods, in the order of tables, plots and ``symrl train --help``; the keys of `METHODS`
(a test checks), kept here as plain strings for what must not import jax (the CLI's parser)."""

# Imported on first use (PEP 562): building the CLI's parser needs only METHOD_NAMES, and must not pay
# for importing jax and flax (nor import jax before `symrl.cli.compile_cache` sets its cache folder).
_EXPORTS = {
    "Aug": "aug", "mirror_batch": "aug", "transform_batch": "aug", "Batch": "base", "Method": "base",
    "group_operators": "group", "EMLP": "emlp", "MARL": "marl", "Mirror": "mirror", "MLP": "networks",
    "Gaussian": "networks", "PPO": "ppo", "Sym": "sym",
    "METHODS": "registry", "UnknownMethodError": "registry", "make_method": "registry", "names": "registry",
}
__all__ = sorted([*_EXPORTS, "METHOD_NAMES"])


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"symrl.methods.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'symrl.methods' has no attribute {name!r}")
