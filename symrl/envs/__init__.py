"""Environments: brax-compatible, each tied to its symmetry spec (``tasks/<name>.toml``)."""

from symrl.envs.base import Env, EnvParamError, State, SymEnv
from symrl.envs.registry import REGISTRY, UnknownEnvError, lazy, load, names
from symrl.envs.toy import ToyReach, ToyReachAsym, ToyReachParams, ToyState

__all__ = [
    "REGISTRY", "Env", "EnvParamError", "State", "SymEnv", "ToyReach", "ToyReachAsym", "ToyReachParams",
    "ToyState", "UnknownEnvError", "lazy", "load", "names",
]
