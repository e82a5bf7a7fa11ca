"""CG humanoid tasks (paper §7.2, Tables 9-13) on two models of one family: IsaacGymEnvs'
``nv_humanoid.xml``, the paper's own CG humanoid (``cg-humanoid-*``, read from
``$SYMRL_ISAACGYMENVS``), and dm_control's ``suite/humanoid.xml``, from which it is derived
(``humanoid-*``). Both have the same bodies, geoms, joints, actuators and sensors; they differ in
the left shoulder axes (mirrored in nv_humanoid only, so Table 9 holds there as printed), gears,
ranges, joint springs and friction (``../shared/isaacgymenvs/README.md`` lists it all).

Layout: `symrl.envs.humanoid.model` (the two models, their pruning for MJX), `.base` (`HumanoidEnv`:
control and the observation both models share), one module per task: `.run`, `.cg_run`, `.backflip`.

Rewards: ``humanoid-run`` has brax's humanoid running reward (`HumanoidRun`); ``cg-humanoid-run``
has IsaacGymEnvs' Humanoid task's reward and termination, the task the paper trained on this model
(`CgHumanoidRun`); both backflips have `HumanoidBackflip`'s.
"""

from symrl.envs.humanoid.backflip import BackflipParams, CgHumanoidBackflip, HumanoidBackflip
from symrl.envs.humanoid.base import HumanoidEnv, HumanoidParams
from symrl.envs.humanoid.cg_run import CgHumanoidParams, CgHumanoidRun
from symrl.envs.humanoid.model import FEET, FT_SENSORS, MODELS, make_model
from symrl.envs.humanoid.run import HumanoidRun

__all__ = ["BackflipParams", "CgHumanoidBackflip", "CgHumanoidParams", "CgHumanoidRun", "FEET", "FT_SENSORS",
           "HumanoidBackflip", "HumanoidEnv", "HumanoidParams", "HumanoidRun", "MODELS", "make_model"]
