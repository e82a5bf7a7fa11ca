"""The environment interface: brax's `Env`, plus what a symmetric task needs.

Every symrl environment is a `brax.envs.base.Env` (``reset(rng) -> State``, ``step(state, action)
-> State``, ``observation_size``, ``action_size``, ``backend``), so brax's own trainers
(``brax.training.agents.ppo.train``) run on it unchanged. Environments are *raw*, as brax's are:
no time limit and no auto-reset inside; the trainer (or brax's wrappers) adds both, using
`episode_length`.

On top of brax's interface a `SymEnv` knows its spec (``tasks/<spec_name>.toml``) and can mirror
its own simulator state (`mirror_state`), which the tests use to check the spec against the
physics: ``obs(mirror_state(x)) == M_s(obs(x))`` and ``reward`` invariance.

Rewards are sums of named terms (MuJoCo Playground's convention): an env computes each term
already weighted by its scale (a field of its params), `sum_reward_terms` adds them in one place,
and ``State.metrics`` carries each as ``reward/<term>``, which the trainer logs per iteration.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from typing import Any, ClassVar

from brax.envs.base import Env, State

__all__ = ["REWARD_PREFIX", "Env", "EnvParamError", "State", "SymEnv", "params_from_dict", "reward_terms",
           "sum_reward_terms"]

REWARD_PREFIX = "reward/"
"""``State.metrics`` keys of the reward terms: ``reward/<term>``."""


class EnvParamError(ValueError):
    """An unknown or mistyped environment parameter (one line naming it)."""


def params_from_dict(cls, values: dict[str, Any], where: str):
    """Build the frozen params dataclass `cls` from a dict (the spec's [env] plus overrides).

    Raises:
        EnvParamError: an unknown key (naming it and the valid ones) or a value of the wrong type.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out = {}
    for k, v in values.items():
        if k not in fields:
            raise EnvParamError(f"{where}: unknown env parameter {k!r}; valid: {', '.join(fields)}")
        default = fields[k].default
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise EnvParamError(f"{where}: env parameter {k!r} must be a bool, got {v!r}")
        elif isinstance(default, (int, float)):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise EnvParamError(f"{where}: env parameter {k!r} must be a number, got {v!r}")
            if isinstance(default, int) and not float(v).is_integer():
                raise EnvParamError(f"{where}: env parameter {k!r} must be an integer, got {v!r}")
            v = type(default)(v)
        out[k] = v
    return cls(**out)


def sum_reward_terms(terms: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """(reward, metrics) from the weighted reward terms: reward = the terms added in their order,
    metrics = each term as ``reward/<term>``. A term is its weight times its value, the weight
    being a field of the env's params (e.g. ``ctrl = -ctrl_cost * |a|^2``)."""
    values = list(terms.values())
    reward = functools.reduce(lambda a, b: a + b, values[1:], values[0])
    return reward, {REWARD_PREFIX + k: v for k, v in terms.items()}


def reward_terms(metrics: dict[str, Any]) -> dict[str, Any]:
    """{term: value} of the ``reward/<term>`` entries of ``State.metrics`` (empty for an env
    without named terms)."""
    return {k[len(REWARD_PREFIX):]: v for k, v in metrics.items() if k.startswith(REWARD_PREFIX)}


class SymEnv(Env, abc.ABC):
    """A brax environment whose symmetry is described by ``tasks/<spec_name>.toml``."""

    spec_name: ClassVar[str]
    """Name of the task spec (and of the registry entry)."""
    spec_path: ClassVar[str | None] = None
    """A spec file outside ``tasks/`` (a robot of your own); default ``tasks/<spec_name>.toml``."""

    @property
    @abc.abstractmethod
    def episode_length(self) -> int:
        """Steps before the trainer truncates an episode (from the spec's ``[env]``)."""

    @abc.abstractmethod
    def mirror_state(self, state: State, generator: int = 0) -> State:
        """The mirror image g·x of an (unbatched) env state under the spec's generator `generator`
        (0: the joint table's own mirror; a spec with ``[[generators]]`` has more, docs/spec.md),
        with the observation recomputed. Raises ValueError for an index the spec does not have
        (`check_generator`)."""

    def check_generator(self, generator: int) -> int:
        """`generator` as an index into the spec's generators (``spec.generators``).

        Raises:
            ValueError: naming the task and its generators, for an index the spec does not have.
        """
        gens = self.spec.generators
        if isinstance(generator, bool) or not isinstance(generator, int) or not 0 <= generator < len(gens):
            known = ", ".join(f"{i} ({g.name})" for i, g in enumerate(gens))
            raise ValueError(f"{self.spec_name}: no mirror generator {generator!r}; its spec has {known}")
        return generator

    @functools.cached_property
    def spec(self):
        """The task's parsed `symrl.symmetry.Spec`."""
        from symrl.symmetry import load_spec

        return load_spec(self.spec_path or self.spec_name, warn=False)

    @property
    def backend(self) -> str:
        return "jax"
