"""Bi-DexHands tasks on a mirrored pair of Shadow Hands (the paper's §3.2, §7.5 and §7.7; Tables
23-28 and 33-38), on MuJoCo Menagerie's ``shadow_hand`` (E3M5): its ``right_hand.xml`` and its
``left_hand.xml``, a separate model, not a mirrored copy made here.

Layout: `symrl.envs.bidex.model` (the two hands' scene, its parts for the tasks' objects, the model
build), `.base` (`BidexEnv`: control and the intrinsic observation of Table 24), one module per
task, the two catch underarm tasks and catch abreast together in `.catch`: `.lift_underarm`,
`.catch`, `.door_open_inward`, `.block_stack`, `.grasp_and_place`.
"""

from symrl.envs.bidex.base import BidexEnv, BidexParams, TableAbreastParams
from symrl.envs.bidex.block_stack import BlockStack, BlockStackParams
from symrl.envs.bidex.catch import CatchAbreast, CatchAbreastParams, CatchParams, CatchUnderarm, TwoCatchUnderarm
from symrl.envs.bidex.door_open_inward import DoorOpenInward, DoorParams
from symrl.envs.bidex.grasp_and_place import GraspAndPlace, GraspAndPlaceParams
from symrl.envs.bidex.lift_underarm import LiftUnderarm, LiftUnderarmParams
from symrl.envs.bidex.model import action_names, hands_scene

__all__ = ["BidexEnv", "BidexParams", "BlockStack", "BlockStackParams", "CatchAbreast", "CatchAbreastParams",
           "CatchParams", "CatchUnderarm", "DoorOpenInward", "DoorParams", "GraspAndPlace", "GraspAndPlaceParams",
           "LiftUnderarm", "LiftUnderarmParams", "TableAbreastParams", "TwoCatchUnderarm", "action_names",
           "hands_scene"]
