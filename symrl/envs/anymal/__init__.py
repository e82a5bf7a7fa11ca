"""ANYmal C tasks on MuJoCo Menagerie's ``anybotics_anymal_c`` (MJX variant): a quadruped with two
mirrors, left-right and front-hind, whose group is K4 (docs/methods.md, "Groups of several generators").

Layout, as the A1's (`symrl.envs.a1`): `symrl.envs.anymal.model` (the model, pruned for MJX, its
PD gains), `.base` (`AnymalEnv`: the A1's PD control, observation and randomisation on ANYmal C's
bodies, both mirrors, its episode end), one module per task: `.locomotion`.
"""

from symrl.envs.anymal.base import AnymalEnv, AnymalParams
from symrl.envs.anymal.locomotion import AnymalLocomotion, LocomotionParams
from symrl.envs.anymal.model import ACTUATORS, FEET, HOME, LEGS, load_spec, make_model

__all__ = ["ACTUATORS", "AnymalEnv", "AnymalLocomotion", "AnymalParams", "FEET", "HOME", "LEGS", "LocomotionParams",
           "load_spec", "make_model"]
