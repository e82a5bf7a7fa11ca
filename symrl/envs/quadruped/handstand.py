"""``quadruped-handstand``: the handstand task (`symrl.envs.legged.Handstand`)."""

from __future__ import annotations

import dataclasses

from symrl.envs.legged import Handstand, HandstandWeights
from symrl.envs.quadruped.base import QuadrupedEnv, QuadrupedParams


@dataclasses.dataclass(frozen=True)
class HandstandParams(QuadrupedParams, HandstandWeights):
    """Handstand parameters: reward weights (`symrl.envs.legged.HandstandWeights`)."""

    episode_length: int = 500


class QuadrupedHandstand(Handstand, QuadrupedEnv):
    """``quadruped-handstand``: balance on the forelegs, body pitched head-down, hind toes off the
    ground (`symrl.envs.legged.Handstand`). Ends when the torso is below ``min_height``.
    """

    spec_name = "quadruped-handstand"
    params_cls = HandstandParams
