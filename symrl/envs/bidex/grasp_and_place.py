"""``bidex-grasp-and-place`` (asymmetric; Table 34): the right hand puts a cube into the cup the
left one holds."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco

from symrl.envs.bidex.base import BidexEnv, TableAbreastParams
from symrl.envs.bidex.model import (BLOCK_HALF, BLOCK_X, BLOCK_Y, SIDES, TABLE_Z, add_block, add_pairs, add_table,
                                    contact_geoms)
from symrl.envs.mjx_env import quat_to_mat

CUP_HALF = 0.05
"""Outer half width of the cup [m] (a square, open box of 1 cm walls)."""
CUP_WALL = 0.01
CUP_DEPTH = 0.07


@dataclasses.dataclass(frozen=True)
class GraspAndPlaceParams(TableAbreastParams):
    episode_length: int = 500
    solver_iterations: int = 4
    """Two more than the other tasks: at 2, fingertips pressed into the cup's walls resolved
    differently from their mirror image (the rollout audit's dynamics_symmetry, 15 of 256)."""
    max_contacts: int = 64
    """Contacts MJX keeps per physics step: the deepest of the 286 its pairs can make (its
    ``max_contact_points`` numeric; MuJoCo's own engine ignores it). MJX's Newton solver with an
    elliptic cone builds a dense [nefc, nefc] matrix for every Hessian, so a step costs about
    nefc^2 (and worse past the caches): the 302 contacts grasp-and-place once had (nefc 1014) ran
    30x slower than catch abreast's 36 (nefc 216) on CPU, 40x on an H200. With 64 (nefc 300)
    nothing is dropped while at most 64 touch; without the cap, MJX rollouts touched 12 at most
    under random actions and 36 with both hands closing on their objects (and native MuJoCo lifts
    the cube within 40: `tests/envs/test_bidex.py`). The pick is by depth, not by the contacts' order,
    so a state and its mirror image keep mirror-image contacts."""
    cube_mass: float = 0.1
    cup_mass: float = 0.2
    lost_dist: float = 1.5
    """The episode ends when a hand's summed fingertip distance to its object reaches this [m]."""


class GraspAndPlace(BidexEnv):
    """``bidex-grasp-and-place`` (asymmetric, eq. 9): a 5 cm cube on the table under the right hand
    and an open cup (10 cm square, 7 cm deep, 1 cm walls) under the left one; the cube goes into the cup. The
    roles are in the reward (the right hand's object is the cube), so the mirror image is another
    task.

    In the model the cube and the cup sit at y = 0 (x = BLOCK_X and BLOCK_X + 0.15), each its own
    mirror image, and a reset puts the cup at y = +BLOCK_Y, the cube at -BLOCK_Y. Pairs: the cube with
    the table, the cup's five walls and both hands' contact geoms (`contact_geoms`); the cup's base
    with the table; the cup's walls with each hand's two palm boxes and five fingertip capsules (a
    cup is pushed and held, not grasped between finger links): 113 pairs, up to 286 contacts in
    MJX (box-box 4 each, capsule-box 2, box-plane 4), of which MJX keeps the ``max_contacts``
    deepest. The objects' geoms collide through these pairs only (contype = conaffinity = 0): with
    MuJoCo's default 1 the cup's four walls also met the table, 16 contacts more, redundant with
    the base's 4 at the same corners. Extrinsic observation
    (Table 34): cube position, quaternion, linear velocity, 0.2 x angular velocity, the same of the
    cup (its origin: the centre of its base's underside).

    Reward (Bi-DexHands' ``compute_hand_reward`` of this task): exp(-10 D_R) + exp(-10 D_L) +
    2 exp(-10 |cube - target|), D_R the right hand's summed fingertip distance to the cube, D_L the
    left hand's to the target, the target the cube's centre resting in the cup. Ends when a D
    reaches ``lost_dist``, or at the time limit.
    """

    spec_name = "bidex-grasp-and-place"
    params_cls = GraspAndPlaceParams

    @classmethod
    def _add_objects(cls, scene, params):
        table = add_table(scene, 0.4)
        hands = contact_geoms(scene, "lh") + contact_geoms(scene, "rh")
        add_block(scene, "cube", BLOCK_X, params.cube_mass, [0.9, 0.5, 0.4, 1])
        h, w, d = CUP_HALF, CUP_WALL, CUP_DEPTH
        i_cup = params.cup_mass * (2 * h) ** 2 / 6
        cup = scene.worldbody.add_body(name="cup", pos=[BLOCK_X + 0.15, 0.0, TABLE_Z], mass=params.cup_mass,
                                       inertia=[i_cup, i_cup, i_cup], ipos=[0, 0, d / 3])
        cup.add_freejoint(name="cup")
        walls = {"cup_base": ([h, h, w / 2], [0, 0, w / 2]),
                 "cup_px": ([w / 2, h, d / 2], [h - w / 2, 0, d / 2]),
                 "cup_nx": ([w / 2, h, d / 2], [w / 2 - h, 0, d / 2]),
                 "cup_py": ([h - w, w / 2, d / 2], [0, h - w / 2, d / 2]),
                 "cup_ny": ([h - w, w / 2, d / 2], [0, w / 2 - h, d / 2])}
        for name, (size, pos) in walls.items():
            cup.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, rgba=[0.4, 0.6, 0.9, 1])
        add_pairs(scene, [table], ["cube", "cup_base"])
        add_pairs(scene, ["cube"], list(walls) + hands)
        tips = ("palm", "ffdistal", "mfdistal", "rfdistal", "lfdistal", "thdistal")
        add_pairs(scene, list(walls), [g for side in SIDES for g in contact_geoms(scene, side, tips)])
        for g in (table, "cube", *walls):  # the explicit pairs only (`_build` turned the hands' geoms off)
            scene.geom(g).contype = scene.geom(g).conaffinity = 0
        scene.add_numeric(name="max_contact_points", data=[params.max_contacts])

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self._starts = {"cube": jnp.array([BLOCK_X, -BLOCK_Y, TABLE_Z + BLOCK_HALF]),
                        "cup": jnp.array([BLOCK_X, BLOCK_Y, TABLE_Z])}
        self._in_cup = jnp.array([0.0, 0.0, CUP_WALL + BLOCK_HALF])

    def _reset_task(self, rng, data, info):
        return self._place(data, self._starts), info

    def _extrinsic(self, data, info):
        out = []
        for name in ("cube", "cup"):
            pos, quat, v, w = self._free(data, name)
            out += [pos, quat, v, 0.2 * w]
        return out

    def _reward_terms(self, data0, data, info0, info, action):
        cube, _, _, _ = self._free(data, "cube")
        cup, cup_quat, _, _ = self._free(data, "cup")
        target = cup + quat_to_mat(cup_quat) @ self._in_cup
        d_r, d_l = self._finger_dist(data, 1, cube), self._finger_dist(data, 0, target)
        place = jnp.linalg.norm(cube - target)
        terms = {"right_reach": jnp.exp(-10.0 * d_r), "left_reach": jnp.exp(-10.0 * d_l),
                 "place": 2.0 * jnp.exp(-10.0 * place)}
        done = ((d_r >= self.params.lost_dist) | (d_l >= self.params.lost_dist)).astype(jnp.float32)
        return terms, done, {"place_dist": place}
