"""Environments: brax-compatible, each tied to its symmetry spec (``tasks/<name>.toml``)."""

import importlib

from symrl.envs.registry import REGISTRY, UnknownEnvError, lazy, load, names, register

# Imported on first use (PEP 562): listing or naming tasks (`symrl tasks`, `symrl --help`) must not
# pay for importing jax, brax and MuJoCo.
_EXPORTS = {
    "Env": "base", "EnvParamError": "base", "State": "base", "SymEnv": "base",
    "MjxParams": "mjx_env", "MjxSymEnv": "mjx_env", "derive_actuator_table": "mirror",
    "ToyReach": "toy", "ToyReachAsym": "toy", "ToyReachParams": "toy", "ToyState": "toy",
}
__all__ = sorted([*_EXPORTS, "REGISTRY", "UnknownEnvError", "lazy", "load", "names", "register"])


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"symrl.envs.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'symrl.envs' has no attribute {name!r}")
