"""The five methods, side by side: `ppo`, `aug`, `emlp`, `marl`, `sym` (see each module)."""

from __future__ import annotations

from symrl.methods.aug import Aug, mirror_batch
from symrl.methods.base import Batch, Method
from symrl.methods.emlp import EMLP
from symrl.methods.marl import MARL
from symrl.methods.networks import MLP, Gaussian
from symrl.methods.ppo import PPO
from symrl.methods.sym import Sym

METHODS: dict[str, type[Method]] = {m.name: m for m in (PPO, Aug, EMLP, MARL, Sym)}


class UnknownMethodError(KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def names() -> list[str]:
    return list(METHODS)


def make_method(name: str, ops, **net) -> Method:
    """Build method `name` for the operators `ops`; `net` are `Method`'s network arguments.

    Raises:
        UnknownMethodError: the message lists the valid names.
    """
    try:
        cls = METHODS[name]
    except KeyError:
        raise UnknownMethodError(f"unknown method {name!r}; valid: {', '.join(METHODS)}") from None
    return cls(ops, **net)


__all__ = ["METHODS", "MLP", "Aug", "Batch", "EMLP", "Gaussian", "MARL", "Method", "PPO", "Sym",
           "UnknownMethodError", "make_method", "mirror_batch", "names"]
