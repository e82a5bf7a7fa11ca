"""The methods by name: `METHODS` and `make_method`."""

from __future__ import annotations

from symrl.methods.aug import Aug
from symrl.methods.base import Method
from symrl.methods.emlp import EMLP
from symrl.methods.marl import MARL
from symrl.methods.mirror import Mirror
from symrl.methods.ppo import PPO
from symrl.methods.sym import Sym

METHODS: dict[str, type[Method]] = {m.name: m for m in (PPO, Aug, EMLP, MARL, Sym, Mirror)}


class UnknownMethodError(KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def names() -> list[str]:
    return list(METHODS)


def make_method(name: str, ops, *, mirror_coef: float = 0.1, **net) -> Method:
    """Build method `name` for the operators `ops`; `net` are `Method`'s network arguments,
    `mirror_coef` the weight of `mirror`'s loss (ignored by the others).

    Raises:
        UnknownMethodError: the message lists the valid names.
    """
    try:
        cls = METHODS[name]
    except KeyError:
        raise UnknownMethodError(f"unknown method {name!r}; valid: {', '.join(METHODS)}") from None
    return cls(ops, mirror_coef=mirror_coef, **net) if cls is Mirror else cls(ops, **net)
