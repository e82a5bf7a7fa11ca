"""ROBOTIS OP3 full-body humanoid tasks on MuJoCo Menagerie's ``robotis_op3`` (paper §7.3,
Tables 5 and 14-18): ``op3-locomotion`` (run toward a commanded heading) and ``op3-pickup-box``.

Layout: `symrl.envs.op3.model` (the model: Menagerie's OP3 edited for MJX), `.base` (`Op3Env`:
eq. (11) control, the stacked observation, the mirror), `.randomize` (Table 5's domain
randomisation), one module per task: `.locomotion`, `.pickup`.
"""

from symrl.envs.op3.base import HISTORY, Op3Env, Op3Params
from symrl.envs.op3.locomotion import LocomotionParams, Op3Locomotion
from symrl.envs.op3.model import ACTUATORS, BOX_HALF, FEET, FOOT_BODIES, HANDS, STANCE, make_model
from symrl.envs.op3.pickup import Op3PickupBox, PickupParams

__all__ = ["ACTUATORS", "BOX_HALF", "FEET", "FOOT_BODIES", "HANDS", "HISTORY", "LocomotionParams", "Op3Env",
           "Op3Locomotion", "Op3Params", "Op3PickupBox", "PickupParams", "STANCE", "make_model"]
