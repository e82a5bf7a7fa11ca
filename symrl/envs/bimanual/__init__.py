"""Bimanual MuJoCo-MJX tasks: two mirrored arms over a table, symrl's stand-in for the paper's
upper-body humanoid HIRO (KAWADA Robotics, two 1-DoF grippers; §3.2, Tables 19-22), which has no
public model. The paper's five-fingered bimanual tasks run on its own robots in
`symrl.envs.bidex` (Bi-DexHands on MuJoCo Menagerie's Shadow Hands).

The robot is a pair of 5-hinge arms with a 1-DoF two-finger gripper each, mounted mirror-image
about the y = 0 plane (shoulders at (0, +-0.22, 0.32); upper arm 0.28 m, forearm 0.25 m, hand
0.12 m to the grip point), in front of a table whose top is the plane z = 0; the workspace
centre is x = 0.42. Three tasks share the arms and differ in their objects (free bodies):

* ``bimanual-lift`` (symmetric, eq. 8): a bar lies across the workspace centre; grasp it at both
  grasp points and lift it level (the Grasp Rod / Lift Underarm analogue, Tables 21 and 26).
* ``bimanual-handover`` (asymmetric, eq. 9): a cube starts near the left hand; the goal is on the
  right, out of the left arm's reach, so the left hand has to pass it to the right.
* ``bimanual-place`` (asymmetric, eq. 9): put a block (near the right hand) into a cup that stands
  nearer the left hand (Table 34's Grasp and Place).

Layout: `symrl.envs.bimanual.model` (the generated MJCF), `.base` (`BimanualEnv`: control and the
intrinsic observation), one module per task: `.lift`, `.handover`, `.place`.
"""

from symrl.envs.bimanual.base import BimanualEnv, BimanualParams
from symrl.envs.bimanual.handover import BimanualHandover, HandoverParams
from symrl.envs.bimanual.lift import BimanualLift, LiftParams
from symrl.envs.bimanual.model import (ARM_JOINTS, BAR_GRASP_Y, BASE_Y, BASE_Z, CUP_HALF, CUP_RIM, GRIP, TABLE_X, TASKS,
                                       make_model, model_xml)
from symrl.envs.bimanual.place import BimanualPlace, PlaceParams

__all__ = ["ARM_JOINTS", "BAR_GRASP_Y", "BASE_Y", "BASE_Z", "BimanualEnv", "BimanualHandover", "BimanualLift",
           "BimanualParams", "BimanualPlace", "CUP_HALF", "CUP_RIM", "ENVS", "GRIP", "HandoverParams", "LiftParams",
           "PlaceParams", "TABLE_X", "TASKS", "make", "make_model", "model_xml"]

ENVS = {"bimanual-lift": BimanualLift, "bimanual-handover": BimanualHandover, "bimanual-place": BimanualPlace}


def make(task: str, **overrides) -> BimanualEnv:
    """Build a bimanual env by task name (the registry's ``load`` does the same)."""
    if task not in ENVS:
        raise KeyError(f"unknown bimanual task {task!r}; valid: {', '.join(ENVS)}")
    return ENVS[task](**overrides)
