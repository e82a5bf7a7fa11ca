"""Toy tasks in pure JAX: two mirrored planar 2-link arms (`symrl.envs.toy.reach`)."""

from symrl.envs.toy.reach import ToyReach, ToyReachAsym, ToyReachParams, ToyState

__all__ = ["ToyReach", "ToyReachAsym", "ToyReachParams", "ToyState"]
