"""Quadruped tasks on dm_control's ``suite/quadruped.xml``, the analogue of the paper's A1 (§7.6,
Tables 29-32).

Layout: `symrl.envs.quadruped.model` (the model, pruned for MJX), `.base` (`QuadrupedEnv`: control,
observation, episode end), one module per task: `.locomotion`, `.handstand` (both tasks'
code is `symrl.envs.legged`'s, shared with the A1).
"""

from symrl.envs.quadruped.base import QuadrupedEnv, QuadrupedParams
from symrl.envs.quadruped.handstand import HandstandParams, QuadrupedHandstand
from symrl.envs.quadruped.locomotion import LocomotionParams, QuadrupedLocomotion
from symrl.envs.quadruped.model import LEGS, TOES, make_model

__all__ = ["HandstandParams", "LEGS", "LocomotionParams", "QuadrupedEnv", "QuadrupedHandstand",
           "QuadrupedLocomotion", "QuadrupedParams", "TOES", "make_model"]
