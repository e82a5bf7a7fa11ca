"""``bidex-block-stack`` (asymmetric; Table 33): the hands, abreast over a table, stack two blocks."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from symrl.envs.bidex.base import BidexEnv, TableAbreastParams
from symrl.envs.bidex.model import BLOCK_HALF, BLOCK_X, BLOCK_Y, TABLE_Z, add_block, add_pairs, add_table, contact_geoms


@dataclasses.dataclass(frozen=True)
class BlockStackParams(TableAbreastParams):
    episode_length: int = 250
    block_mass: float = 0.1
    near: float = 0.5
    """The stacking terms count once both hands' summed fingertip distances are below this [m]."""


class BlockStack(BidexEnv):
    """``bidex-block-stack`` (asymmetric, eq. 9): two 5 cm blocks on a table, one under each hand;
    the left block goes on top of the right one, where the right one starts (the stacking order is
    in the reward, so the task's mirror image, right on left, is another task).

    In the model both blocks sit at y = 0 (x = BLOCK_X and BLOCK_X + 0.1), each its own mirror image,
    and a reset puts them at y = +-BLOCK_Y. Pairs: each block with the table, the other block, and
    both hands' contact geoms. Extrinsic observation (Table 33): per block (left, right) position,
    quaternion, linear velocity, 0.2 x angular velocity.

    Reward (Bi-DexHands'): 1.5 - D_L - D_R + 2 (0.24 - g_top - g_bottom) once both D < ``near`` +
    50 (0.05 - |z_top - z_goal_top|) once both g < 0.07; D a hand's summed fingertip distance to its
    block, g a block's distance to its goal (bottom: the right block's start; top: 5 cm above it).
    Ends at the time limit or when a block leaves the table (z below it).
    """

    spec_name = "bidex-block-stack"
    params_cls = BlockStackParams

    @classmethod
    def _add_objects(cls, scene, params):
        table = add_table(scene, 0.4)
        hands = contact_geoms(scene, "lh") + contact_geoms(scene, "rh")
        for k, x in enumerate((BLOCK_X, BLOCK_X + 0.1)):
            add_block(scene, f"block{k}", x, params.block_mass, [0.9, 0.5, 0.4, 1] if k == 0 else [0.4, 0.6, 0.9, 1])
            add_pairs(scene, [table], [f"block{k}"])
            add_pairs(scene, [f"block{k}"], hands)
        add_pairs(scene, ["block0"], ["block1"])

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        z = TABLE_Z + BLOCK_HALF
        self._starts = jnp.array([[BLOCK_X, BLOCK_Y, z], [BLOCK_X, -BLOCK_Y, z]])
        self._goals = jnp.array([[BLOCK_X, -BLOCK_Y, z + 2 * BLOCK_HALF], [BLOCK_X, -BLOCK_Y, z]])

    def _reset_task(self, rng, data, info):
        return self._place(data, {f"block{k}": self._starts[k] for k in range(2)}), info

    def _extrinsic(self, data, info):
        out = []
        for k in range(2):
            pos, quat, v, w = self._free(data, f"block{k}")
            out += [pos, quat, v, 0.2 * w]
        return out

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        pos = jnp.stack([self._free(data, f"block{k}")[0] for k in range(2)])
        d = jnp.stack([self._finger_dist(data, k, pos[k]) for k in range(2)])
        g = jnp.linalg.norm(self._goals - pos, axis=-1)
        near = jnp.all(d < p.near)
        terms = {"alive": jnp.float32(1.5), "reach": -(d[0] + d[1]),
                 "place": jnp.where(near, 2.0 * (0.24 - g[0] - g[1]), 0.0),
                 "stack": jnp.where(jnp.all(g < 0.07), 50.0 * (0.05 - jnp.abs(self._goals[0, 2] - pos[0, 2])), 0.0)}
        done = jnp.any(pos[:, 2] < TABLE_Z).astype(jnp.float32)
        return terms, done, {"goal_dist_top": g[0], "goal_dist_bottom": g[1]}
