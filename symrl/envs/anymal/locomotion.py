"""``anymal-locomotion``: the velocity-tracking task (`symrl.envs.legged.Locomotion`) on ANYmal C, symmetric
under the K4 group of its two mirrors."""

from __future__ import annotations

import dataclasses

from symrl.envs.anymal.base import AnymalEnv, AnymalParams
from symrl.envs.legged import Locomotion, VelocityCommand


@dataclasses.dataclass(frozen=True)
class LocomotionParams(AnymalParams, VelocityCommand):
    """Locomotion parameters: command ranges and reward weights (`symrl.envs.legged.VelocityCommand`)."""

    episode_length: int = 1000


class AnymalLocomotion(Locomotion, AnymalEnv):
    """``anymal-locomotion``: track a commanded (vx, vy, yaw rate), sampled per episode
    (`symrl.envs.legged.Locomotion`), with a1-locomotion's observation and reward terms. Each of
    vx, vy and the yaw rate is uniform on a range symmetric about 0, so the command distribution is
    itself invariant under both mirrors: left-right flips (vy, yaw rate), front-hind (vx, yaw rate).
    Ends when the base or a leg link is too low (`AnymalEnv._fallen`) or the base is upside down.
    """

    spec_name = "anymal-locomotion"
    params_cls = LocomotionParams

    def _reward_terms(self, data0, data, info0, info, action):
        # plus the base's height, a diagnostic
        terms, done, metrics = super()._reward_terms(data0, data, info0, info, action)
        return terms, done, {**metrics, **self._height_metric(data)}
