"""``bimanual-lift`` (symmetric): grasp the bar at both grasp points and lift it level."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from symrl.envs.bimanual.base import BimanualEnv, BimanualParams, kernel
from symrl.envs.bimanual.model import BAR_GRASP_Y, TABLE_X
from symrl.envs.mjx_env import quat_to_mat


@dataclasses.dataclass(frozen=True)
class LiftParams(BimanualParams):
    episode_length: int = 200
    lift_height: float = 0.12
    """Height gain of the bar [m] that counts as lifted."""


class BimanualLift(BimanualEnv):
    """``bimanual-lift``: grasp the bar at both grasp points and lift it level (symmetric, eq. 8).

    The bar (a 0.6 m capsule along y) starts at the workspace centre, x, y within +-object_noise,
    yaw within +-10 object_noise. Extrinsic obs (Table 26's layout): bar pos (3), quat (4),
    linear and angular velocity (3 + 3, world), grasp points left / right (3 + 3) -> 63 in all.

    Reward, each term summed over both hands, hence mirror-invariant:
    ``reach + grasp + 5 lift * hold + 2 success - tilt - 0.01 |a|^2`` with, per hand, k = 1 -
    tanh(10 d) of the grip point's distance d to its grasp point, reach = mean k, grasp = mean
    closure * k, hold = k_left * k_right, lift = bar height gain / lift_height in [0, 1], success
    = gain > 0.8 lift_height, tilt = (bar axis z)^2. Ends if the bar leaves the table (z < -5 cm).
    """

    spec_name = "bimanual-lift"
    params_cls = LiftParams

    def _reset_task(self, rng, data, info):
        k1, k2 = jax.random.split(rng)
        n = self.params.object_noise
        xy = jax.random.uniform(k1, (2,), minval=-n, maxval=n)
        yaw = jax.random.uniform(k2, (), minval=-10 * n, maxval=10 * n)
        return self._place(data, "bar", jnp.array([TABLE_X + xy[0], xy[1], self._rest_z("bar")]), yaw), info

    def _grasp_points(self, pos, quat):
        axis = quat_to_mat(quat)[:, 1]
        return pos + BAR_GRASP_Y * axis, pos - BAR_GRASP_Y * axis

    def _extrinsic(self, data, info):
        pos, quat, v, w = self._free(data, "bar")
        return [pos, quat, v, w, *self._grasp_points(pos, quat)]

    def _reward_terms(self, data0, data, info0, info, action):
        gl, gr = self._grips(data)
        pos, quat, _, _ = self._free(data, "bar")
        pl, pr = self._grasp_points(pos, quat)
        kl, kr = kernel(jnp.linalg.norm(gl - pl)), kernel(jnp.linalg.norm(gr - pr))
        cl, cr = self._closure(data)
        gain = pos[2] - self._rest_z("bar")
        h = self.params.lift_height
        axis_z = quat_to_mat(quat)[2, 1]
        m = {
            "reach": 0.5 * (kl + kr),
            "grasp": 0.5 * (cl * kl + cr * kr),
            "lift": 5.0 * jnp.clip(gain / h, 0.0, 1.0) * kl * kr,
            "success": 2.0 * (gain > 0.8 * h).astype(jnp.float32),
            "tilt": -(axis_z ** 2),
            "action": -0.01 * jnp.sum(action ** 2),
        }
        return m, (pos[2] < -0.05).astype(jnp.float32), {}
