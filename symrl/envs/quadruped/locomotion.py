"""``quadruped-locomotion``: the velocity-tracking task (`symrl.envs.legged.Locomotion`)."""

from __future__ import annotations

import dataclasses

from symrl.envs.legged import Locomotion, VelocityCommand
from symrl.envs.quadruped.base import QuadrupedEnv, QuadrupedParams


@dataclasses.dataclass(frozen=True)
class LocomotionParams(QuadrupedParams, VelocityCommand):
    """Locomotion parameters: command ranges and reward weights (`symrl.envs.legged.VelocityCommand`)."""

    episode_length: int = 1000


class QuadrupedLocomotion(Locomotion, QuadrupedEnv):
    """``quadruped-locomotion``: track a commanded (vx, vy, yaw rate), sampled per episode
    (`symrl.envs.legged.Locomotion`). Ends when the torso is below ``min_height`` or upside down.
    """

    spec_name = "quadruped-locomotion"
    params_cls = LocomotionParams
