"""`TrainConfig`: every training hyper-parameter, with its defaults from the task's ``[train]``.

Precedence: the field defaults below < the spec's ``[train]`` table < explicit overrides
(``symrl train --set key=value``, ``--iterations``, ``--num-envs``). Defaults not in the spec follow
rl_games' PPO as used by the paper (IsaacGym humanoid configs).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from typing import Any, Mapping


class ConfigError(ValueError):
    """A bad training parameter; the message is one line naming it."""


# (field, low, high, low excluded): the range of each float field beyond being finite
_RANGES = (("gamma", 0.0, 1.0, True), ("gae_lambda", 0.0, 1.0, False), ("clip", 0.0, math.inf, True),
           ("desired_kl", 0.0, math.inf, False), ("max_grad_norm", 0.0, math.inf, True),
           ("obs_clip", 0.0, math.inf, True), ("bounds_soft", 0.0, math.inf, True),
           ("entropy_coef", 0.0, math.inf, False), ("value_coef", 0.0, math.inf, False),
           ("bounds_coef", 0.0, math.inf, False), ("mirror_coef", 0.0, math.inf, False),
           ("checkpoint_envs_mib", 0.0, math.inf, False))


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    method: str = "ppo"
    """One of ppo, aug, emlp, marl, sym, mirror."""
    actor_hidden: tuple[int, ...] = (64, 64)
    """Hidden-layer widths of the actor MLP."""
    critic_hidden: tuple[int, ...] = (64, 64)
    """Hidden-layer widths of the critic MLP."""
    activation: str = "elu"
    """Hidden activation (paper: ELU)."""
    clip: float = 0.2
    """PPO clip range ε; also the clip of the value loss (rl_games uses e_clip for both)."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE λ."""
    desired_kl: float = 0.008
    """Target KL of the adaptive learning rate (rl_games' `kl_threshold`); 0 keeps it fixed."""
    learning_rate: float = 3e-4
    """Initial Adam learning rate."""
    lr_min: float = 1e-6
    """Lower clamp of the adaptive learning rate."""
    lr_max: float = 1e-2
    """Upper clamp of the adaptive learning rate."""
    num_envs: int = 64
    """Parallel (vmapped) environments per seed."""
    unroll_length: int = 16
    """Env steps per environment per iteration (the paper's "steps per iteration")."""
    iterations: int = 100
    """Training iterations (rollout + update)."""
    num_minibatches: int = 4
    """Minibatches per epoch; must divide num_envs * unroll_length."""
    num_epochs: int = 5
    """Passes over the iteration's batch (rl_games' mini_epochs)."""
    entropy_coef: float = 0.0
    """Weight of the entropy bonus."""
    value_coef: float = 2.0
    """Weight of the value loss (rl_games: 0.5 * critic_coef, critic_coef = 4)."""
    bounds_coef: float = 1e-4
    """Weight of rl_games' bounds loss on the action mean."""
    mirror_coef: float = 0.1
    """Weight of `mirror`'s mirror loss (rsl_rl's mirror_loss_coeff; 0.1 as in its examples)."""
    bounds_soft: float = 1.1
    """The bounds loss penalises a mean beyond ±bounds_soft (rl_games' soft bound, just outside
    the action range [-1, 1])."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip."""
    normalize_obs: bool = True
    """Running mean/std observation normalisation (brax running_statistics)."""
    normalize_value: bool = True
    """Running mean/std normalisation of the value targets (rl_games' normalize_value)."""
    normalize_advantage: bool = True
    """Standardise advantages over the iteration's batch."""
    obs_clip: float = 5.0
    """Normalised observations are clipped to ±obs_clip."""
    fuse_mirror: str = "auto"
    """Symmetric methods evaluate their networks on s and M_s s (over a group of several generators, on
    the |G| images of s) in one call on them stacked ("on"), in one call each ("off"), or "auto": on,
    except on CPU."""
    group: tuple[str, ...] | None = None
    """The generators whose group the methods use (``--group left-right``): None, the spec's whole group;
    a subset of its generators' names, the subgroup they generate (`symrl.symmetry.Spec.subgroup`,
    `symrl.methods.group_operators`). Recorded in the run's config, so that loading it rebuilds the same
    operators."""
    init_log_std: float = 0.0
    """Initial state-independent log-std of the policy."""
    eval_every: int = 0
    """Run deterministic evaluation episodes every k iterations (0: only at the end)."""
    eval_envs: int = 16
    """Deterministic evaluation episodes per seed."""
    checkpoint_every: int = 10
    """Write a checkpoint every k iterations and at the end (0: only at the end and when stopped)."""
    devices: int = 0
    """Devices to split the envs and minibatches over (0: all; symrl.train.sharding); num_envs and
    the minibatch size must divide by it."""
    checkpoint_envs_mib: float = 32.0
    """Also checkpoint the environments mid-episode where their state (all seeds together) is at
    most this many MiB (0: never), so that a resumed run continues exactly as if it had not stopped.
    Otherwise a resumed run's envs start new episodes, and for about an episode its logged
    returns come only from episodes that ended early. An MJX humanoid env's state is 29 KB: 64 envs
    x 5 seeds are 9 MiB, 4096 envs x 5 seeds 590 MiB."""

    @property
    def batch_size(self) -> int:
        """Transitions per iteration per seed."""
        return self.num_envs * self.unroll_length

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    def __post_init__(self):
        from symrl.methods import METHOD_NAMES

        if self.method not in METHOD_NAMES:
            raise ConfigError(f"method: unknown method {self.method!r}; valid: {', '.join(METHOD_NAMES)}")
        if self.devices < 0:
            raise ConfigError(f"devices: must be 0 (all) or more, got {self.devices}")
        for name in ("num_envs", "unroll_length", "num_minibatches", "num_epochs", "eval_envs"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}: must be at least 1, got {getattr(self, name)}")
        for name in ("iterations", "eval_every", "checkpoint_every"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name}: must be non-negative, got {getattr(self, name)}")
        if self.batch_size % self.num_minibatches:
            raise ConfigError(f"num_minibatches: {self.num_minibatches} does not divide num_envs * unroll_length "
                              f"= {self.batch_size}")
        if not 0.0 < self.lr_min <= self.learning_rate <= self.lr_max:
            raise ConfigError(f"learning_rate: need 0 < lr_min <= learning_rate <= lr_max, got "
                              f"{self.lr_min}, {self.learning_rate}, {self.lr_max}")
        for name, v in dataclasses.asdict(self).items():  # every float field: finite, in its range
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"{name}: must be finite, got {v}")
        for name, lo, hi, lo_open in _RANGES:
            v = getattr(self, name)
            if (v <= lo if lo_open else v < lo) or v > hi:
                raise ConfigError(f"{name}: must be in {'(' if lo_open else '['}{lo}, {hi}], got {v}")
        if self.group is not None and (not self.group or len(set(self.group)) != len(self.group)
                                       or not all(isinstance(n, str) and n for n in self.group)):
            raise ConfigError(f"group: expected one or more distinct generator names, got {list(self.group)!r}")
        if self.fuse_mirror not in ("auto", "on", "off"):
            raise ConfigError(f"fuse_mirror: expected auto, on or off, got {self.fuse_mirror!r}")
        from symrl.methods.networks import ACTIVATIONS

        if self.activation not in ACTIVATIONS:
            raise ConfigError(f"activation: unknown {self.activation!r}; valid: {', '.join(ACTIVATIONS)}")

    # --- construction ------------------------------------------------------------------------------

    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_spec(cls, spec, overrides: Mapping[str, Any] | None = None) -> "TrainConfig":
        """Defaults from `spec.train` (the task's ``[train]``), then `overrides`.

        Raises:
            ConfigError: an unknown key (in the spec or the overrides) or a value of the wrong type.
        """
        values = {k: _coerce(k, v, f"{spec.path}: [train]") for k, v in spec.train.items()}
        values.update({k: _coerce(k, v, "override") for k, v in (overrides or {}).items()})
        return cls(**values)

    def replace(self, **overrides) -> "TrainConfig":
        return dataclasses.replace(self, **{k: _coerce(k, v, "override") for k, v in overrides.items()})

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


def resolve_group(spec, group) -> tuple[str, ...] | None:
    """`group` (a `TrainConfig.group`) checked against `spec` and in the spec's order of its generators
    (None stays None), so that one subgroup is recorded one way however it was named.

    Raises:
        SpecError: a name that is not one of the spec's generators (one line naming them).
    """
    if group is None:
        return None
    kept = {g.name for g in spec.subgroup(group).generators}
    return tuple(g.name for g in spec.generators if g.name in kept)


def _parse_assignment(item: str, flag: str) -> tuple[str, Any]:
    """``"key=value"`` -> (key, value); the value is read as a TOML value (``3e-4``, ``[64, 64]``,
    ``true``), else kept as a string (``elu``). ConfigError (naming `flag`) without ``=``."""
    if "=" not in item:
        raise ConfigError(f"{flag} {item!r}: expected key=value")
    key, raw = (s.strip() for s in item.split("=", 1))
    try:
        return key, tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return key, raw


def parse_set(item: str) -> tuple[str, Any]:
    """A ``--set key=value`` item -> (key, value), the value read as TOML (see `_parse_assignment`).

    Raises:
        ConfigError: no ``=``, or a key that is not a `TrainConfig` field.
    """
    key, value = _parse_assignment(item, "--set")
    if key not in TrainConfig.keys():
        raise ConfigError(f"--set: unknown key {key!r}; valid: {', '.join(TrainConfig.keys())}")
    return key, value


def env_overrides(items) -> dict[str, Any]:
    """The ``--env key=value`` items of a command line as a dict of env parameters (their names
    and types are checked when the env is built).

    Raises:
        ConfigError: an item without ``=``.
    """
    return dict(_parse_assignment(s, "--env") for s in items)


def add_override_arguments(parser) -> None:
    """The options of `symrl train` and `symrl compare` that override the spec's [train] and [env] tables
    (read back by `cli_overrides` and `env_overrides`)."""
    parser.add_argument("--iterations", type=int, metavar="K", help="override [train].iterations")
    parser.add_argument("--num-envs", type=int, metavar="E", help="override [train].num_envs")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override any training parameter (repeatable), e.g. --set learning_rate=1e-3")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="override an env parameter of the spec's [env] (repeatable), e.g. --env "
                             "episode_length=200")
    parser.add_argument("--devices", type=int, metavar="D",
                        help="split the envs over the first D devices (default: all; num_envs must divide by D)")
    parser.add_argument("--group", metavar="NAME[,NAME...]",
                        help="use the subgroup of the symmetry group that these generators of the spec generate "
                             "(default: the whole group), e.g. --group left-right on a spec with a second mirror")


def cli_overrides(sets, **flags) -> dict[str, Any]:
    """The overrides a command line gives: its ``--set key=value`` items, then the flags that
    name a field directly (``iterations=args.iterations``), those left unset (None) skipped.

    Raises:
        ConfigError: a bad ``--set`` item (see `parse_set`), or one that a flag also sets.
    """
    overrides = dict(parse_set(s) for s in sets)
    for k, v in flags.items():
        if v is None:
            continue
        if k in overrides:  # e.g. --set method=x beside --method y: neither silently wins
            flag = "--" + k.replace("_", "-")
            raise ConfigError(f"--set {k}: given by {flag} too ({flag} {v}); pass one of them")
        overrides[k] = v
    return overrides


_HINTS = typing.get_type_hints(TrainConfig)


def _coerce(key: str, value: Any, where: str):
    if key not in _HINTS:
        raise ConfigError(f"{where}: unknown key {key!r}; valid: {', '.join(TrainConfig.keys())}")
    hint = _HINTS[key]
    bad = ConfigError(f"{where}: {key}: expected {getattr(hint, '__name__', str(hint))}, got {value!r}")
    if key == "group":  # generator names: "a,b" (as --group takes them) or a list of strings; None: all
        if value is None:
            return None
        if isinstance(value, str):
            value = [n.strip() for n in value.split(",")]
        if not isinstance(value, (list, tuple)) or not all(isinstance(n, str) for n in value):
            raise ConfigError(f"{where}: group: expected generator names (a,b or a list of strings), got {value!r}")
        return tuple(value)
    if hint is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
            raise bad
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise bad
        return value
    # tuple[int, ...]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0
                                                        for v in value):
        raise bad
    return tuple(value)
