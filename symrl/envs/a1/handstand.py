"""``a1-handstand``: the handstand task (`symrl.envs.legged.Handstand`) on the A1."""

from __future__ import annotations

import dataclasses

from symrl.envs.a1.base import A1Env, A1Params
from symrl.envs.legged import Handstand, HandstandWeights


@dataclasses.dataclass(frozen=True)
class HandstandParams(A1Params, HandstandWeights):
    """Handstand parameters: reward weights (`symrl.envs.legged.HandstandWeights`)."""

    episode_length: int = 500


class A1Handstand(Handstand, A1Env):
    """``a1-handstand``: balance on the forelegs, trunk pitched head-down, hind feet off the
    ground (`symrl.envs.legged.Handstand`). Ends when the trunk or a leg link is too low
    (`A1Env._fallen`).
    """

    spec_name = "a1-handstand"
    params_cls = HandstandParams
