"""Unitree A1 tasks on MuJoCo Menagerie's ``unitree_a1`` (the paper's quadruped, §7.6, Tables 7
and 29-32).

Layout: `symrl.envs.a1.model` (the model: Menagerie's A1 with the paper's PD gains, pruned for
MJX), `.base` (`A1Env`: PD control, observation, episode end), `.randomize` (Table 7's domain
randomisation and the system delay), one module per task: `.locomotion`, `.handstand` (both tasks'
code is `symrl.envs.legged`'s, shared with dm_control's quadruped).
"""

from symrl.envs.a1.base import A1Env, A1Params
from symrl.envs.a1.handstand import A1Handstand, HandstandParams
from symrl.envs.a1.locomotion import A1Locomotion, LocomotionParams
from symrl.envs.a1.model import ACTUATORS, FEET, HOME, LEGS, LINKS, load_spec, make_model

__all__ = ["A1Env", "A1Handstand", "A1Locomotion", "A1Params", "ACTUATORS", "FEET", "HOME", "HandstandParams", "LEGS",
           "LINKS", "LocomotionParams", "load_spec", "make_model"]
