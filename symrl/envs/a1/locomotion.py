"""``a1-locomotion``: the velocity-tracking task (`symrl.envs.legged.Locomotion`) on the A1."""

from __future__ import annotations

import dataclasses

from symrl.envs.a1.base import A1Env, A1Params
from symrl.envs.legged import Locomotion, VelocityCommand


@dataclasses.dataclass(frozen=True)
class LocomotionParams(A1Params, VelocityCommand):
    """Locomotion parameters: command ranges and reward weights (`symrl.envs.legged.VelocityCommand`)."""

    episode_length: int = 1000


class A1Locomotion(Locomotion, A1Env):
    """``a1-locomotion``: track a commanded (vx, vy, yaw rate), sampled per episode
    (`symrl.envs.legged.Locomotion`). Ends when the trunk or a leg link is too low
    (`A1Env._fallen`) or the trunk is upside down.
    """

    spec_name = "a1-locomotion"
    params_cls = LocomotionParams

    def _reward_terms(self, data0, data, info0, info, action):
        # plus the trunk's height, a diagnostic the quadruped's locomotion does not report
        terms, done, metrics = super()._reward_terms(data0, data, info0, info, action)
        return terms, done, {**metrics, **self._height_metric(data)}
