"""Environment registry: task name -> factory. The name is also the spec's (``tasks/<name>.toml``).

To add a task, add one line to `REGISTRY`. Use `lazy` for environments whose module is heavy to
import (MJX), so that listing names stays cheap::

    "humanoid-walk": lazy("symrl.envs.humanoid.walk", "HumanoidWalk"),
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    from symrl.envs.base import SymEnv


class UnknownEnvError(KeyError):
    """An environment name that is not registered; the message lists the valid ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def lazy(module: str, attr: str) -> Callable[..., "SymEnv"]:
    """A factory that imports ``module.attr`` only when called."""

    def factory(**overrides) -> "SymEnv":
        return getattr(importlib.import_module(module), attr)(**overrides)

    factory.__qualname__ = f"lazy({module}.{attr})"
    return factory


def optional(module: str, attr: str, package: str) -> Callable[..., "SymEnv"]:
    """`lazy`, for a task that needs a package symrl does not install (an interop wrapper): without
    it, building the env says which package to install."""
    inner = lazy(module, attr)

    def factory(**overrides) -> "SymEnv":
        try:
            return inner(**overrides)
        except ModuleNotFoundError as e:
            if e.name and e.name.split(".")[0] in (package, f"mujoco_{package}"):
                raise MissingPackageError(f"{attr} needs the {package!r} package: pip install {package}") from None
            raise

    factory.__qualname__ = f"optional({module}.{attr})"
    return factory


class MissingPackageError(UnknownEnvError):
    """A registered task whose wrapper needs a package that is not installed (one line naming it):
    the commands treat it as a task they cannot build, as an unknown one."""


class ModelFilesError(UnknownEnvError):
    """A registered task whose model files are not at hand (the paper's robots: ``$MENAGERIE_ROOT``
    or a download, ``$SYMRL_ISAACGYMENVS``): one line saying what to set, treated as above."""


REGISTRY: dict[str, Callable[..., "SymEnv"]] = {
    "toy-reach": lazy("symrl.envs.toy.reach", "ToyReach"),
    "toy-reach-asym": lazy("symrl.envs.toy.reach", "ToyReachAsym"),
    "humanoid-run": lazy("symrl.envs.humanoid.run", "HumanoidRun"),
    "humanoid-backflip": lazy("symrl.envs.humanoid.backflip", "HumanoidBackflip"),
    "cg-humanoid-run": lazy("symrl.envs.humanoid.cg_run", "CgHumanoidRun"),
    "cg-humanoid-backflip": lazy("symrl.envs.humanoid.backflip", "CgHumanoidBackflip"),
    "quadruped-locomotion": lazy("symrl.envs.quadruped.locomotion", "QuadrupedLocomotion"),
    "quadruped-handstand": lazy("symrl.envs.quadruped.handstand", "QuadrupedHandstand"),
    "op3-locomotion": lazy("symrl.envs.op3.locomotion", "Op3Locomotion"),
    "op3-pickup-box": lazy("symrl.envs.op3.pickup", "Op3PickupBox"),
    "a1-locomotion": lazy("symrl.envs.a1.locomotion", "A1Locomotion"),
    "a1-handstand": lazy("symrl.envs.a1.handstand", "A1Handstand"),
    "anymal-locomotion": lazy("symrl.envs.anymal.locomotion", "AnymalLocomotion"),
    "bidex-lift-underarm": lazy("symrl.envs.bidex.lift_underarm", "LiftUnderarm"),
    "bidex-two-catch-underarm": lazy("symrl.envs.bidex.catch", "TwoCatchUnderarm"),
    "bidex-catch-underarm": lazy("symrl.envs.bidex.catch", "CatchUnderarm"),
    "bidex-catch-abreast": lazy("symrl.envs.bidex.catch", "CatchAbreast"),
    "bidex-door-open-inward": lazy("symrl.envs.bidex.door_open_inward", "DoorOpenInward"),
    "bidex-block-stack": lazy("symrl.envs.bidex.block_stack", "BlockStack"),
    "bidex-grasp-and-place": lazy("symrl.envs.bidex.grasp_and_place", "GraspAndPlace"),
    # the paper's upper-body robot (HIRO) has no public model: the bimanual tasks are its stand-in
    "bimanual-lift": lazy("symrl.envs.bimanual.lift", "BimanualLift"),
    "bimanual-handover": lazy("symrl.envs.bimanual.handover", "BimanualHandover"),
    "bimanual-place": lazy("symrl.envs.bimanual.place", "BimanualPlace"),
    # MuJoCo Playground's HumanoidRun under a symrl spec (symrl.interop.playground; needs `playground`)
    "playground-humanoid-run": optional("symrl.interop.playground", "PlaygroundHumanoidRun", "playground"),
}


def register(name: str, factory: Callable[..., "SymEnv"]) -> None:
    """Register a task of your own (e.g. an env class defined in a notebook) under `name`, so that
    `load`, `symrl audit` and `symrl train` find it, and `load_spec(name)` its class's ``spec_path``.
    An existing name is replaced. From the shell, ``SYMRL_IMPORT`` names the module that calls this
    (`symrl.cli`)."""
    from symrl.symmetry.spec import REGISTERED_SPECS

    REGISTRY[name] = factory
    path = getattr(factory, "spec_path", None)
    if path:
        REGISTERED_SPECS[name] = Path(path)
    else:
        REGISTERED_SPECS.pop(name, None)


def names() -> list[str]:
    """Registered task names, sorted."""
    return sorted(REGISTRY)


def load(name: str, **env_overrides) -> "SymEnv":
    """Build the environment `name`, its ``[env]`` parameters overridden by `env_overrides`.

    Raises:
        UnknownEnvError: `name` is not registered (the message lists the valid names).
        MissingPackageError, ModelFilesError (both UnknownEnvErrors): the task's package or model
            files are not at hand.
        symrl.envs.base.EnvParamError: an unknown or mistyped override.
    """
    try:
        factory = REGISTRY[name]
    except KeyError:
        raise UnknownEnvError(f"unknown environment {name!r}; valid: {', '.join(names())}") from None
    try:
        return factory(**env_overrides)
    except FileNotFoundError as e:
        raise ModelFilesError(f"{name}: {e}") from None
