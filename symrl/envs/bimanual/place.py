"""``bimanual-place`` (asymmetric): put the block into the cup."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from symrl.envs.bimanual.base import BimanualEnv, BimanualParams, kernel
from symrl.envs.bimanual.model import CUP_RIM, TABLE_X
from symrl.envs.mjx_env import quat_to_mat


@dataclasses.dataclass(frozen=True)
class PlaceParams(BimanualParams):
    solver_iterations: int = 3
    """With 2, the 12 table contacts of block and cup chatter after small disturbances (objects
    hop by centimetres); 3 settles them."""


class BimanualPlace(BimanualEnv):
    """``bimanual-place``: put the block into the cup (asymmetric, eq. 9; Table 34).

    The block (4 cm) starts near the right hand, y in -0.16 +- object_noise; the cup (9 cm inside,
    4 cm high) nearer the left hand, y in 0.06 +- object_noise / 2 (both arms reach it). The cup
    is bottomless (four wall capsules standing on the table; the block rests on the table inside
    it): capsule walls reuse the pad-box collision function and need no box-box test, which
    roughly halves this task's CPU compile time.
    Extrinsic obs (Table 34): block pos, quat, linear and angular velocity (13), the same for the
    cup (13) -> 70 in all.

    Reward: ``0.5 reach_right + lifted + 3 over_cup * max(lifted, [d_xy < 6 cm]) + 5 inside
    - 2 cup_tilt - 0.01 |a|^2`` with reach_right = 1 - tanh(10 d(right grip, block)), lifted =
    block height gain / 5 cm in [0, 1], over_cup = 1 - tanh(5 d_xy(block, cup)), inside = block
    centre within 3 cm of the cup's axis and below its rim (+1 cm), cup_tilt = 1 - (cup up axis)_z. Ends
    when the cup tips over (up axis z < 0.5) or the block leaves the table.
    """

    spec_name = "bimanual-place"
    params_cls = PlaceParams

    def _reset_task(self, rng, data, info):
        k1, k2, k3, k4 = jax.random.split(rng, 4)
        n = self.params.object_noise
        ub = jax.random.uniform(k1, (2,), minval=-n, maxval=n)
        uc = jax.random.uniform(k2, (2,), minval=-n, maxval=n) * jnp.array([1.0, 0.5])
        data = self._place(data, "block", jnp.array([TABLE_X + ub[0], -0.16 + ub[1], self._rest_z("block")]),
                           jax.random.uniform(k3, (), minval=-10 * n, maxval=10 * n))
        data = self._place(data, "cup", jnp.array([TABLE_X + uc[0], 0.06 + uc[1], self._rest_z("cup")]),
                           jax.random.uniform(k4, (), minval=-10 * n, maxval=10 * n))
        return data, info

    def _extrinsic(self, data, info):
        return [*self._free(data, "block"), *self._free(data, "cup")]

    def _reward_terms(self, data0, data, info0, info, action):
        _, gr = self._grips(data)
        bpos = self._free(data, "block")[0]
        cpos, cquat, _, _ = self._free(data, "cup")
        up = quat_to_mat(cquat)[2, 2]
        dxy = jnp.linalg.norm(bpos[:2] - cpos[:2])
        lifted = jnp.clip((bpos[2] - self._rest_z("block")) / 0.05, 0.0, 1.0)
        rel_z = bpos[2] - cpos[2]
        inside = (dxy < 0.03) & (rel_z > 0.0) & (rel_z < 2 * CUP_RIM + 0.01)
        m = {
            "reach_right": 0.5 * kernel(jnp.linalg.norm(gr - bpos)),
            "lifted": lifted,
            "over_cup": 3.0 * kernel(dxy, 5.0) * jnp.maximum(lifted, (dxy < 0.06).astype(jnp.float32)),
            "inside": 5.0 * inside.astype(jnp.float32),
            "cup_tilt": -2.0 * (1.0 - up),
            "action": -0.01 * jnp.sum(action ** 2),
        }
        done = ((bpos[2] < -0.05) | (up < 0.5)).astype(jnp.float32)
        return m, done, {}
