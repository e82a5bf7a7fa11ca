"""Environments: brax-compatible, each tied to its symmetry spec (``tasks/<name>.toml``).

What every task shares lives here: the env interface (`base`), the MJX env base (`mjx_env`), the
kinematic mirror (`mirror`), the registry, model loading helpers (`assets`), the legged tasks
(`legged`) and the model symmetriser (`symmetrize`). Each robot family has a folder: `toy`,
`humanoid` (dm_control's and the paper's CG humanoid), `quadruped`, `a1`, `op3`, `bidex`,
`bimanual`, each with its model, its base env, one module per task and its randomisation.
"""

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
