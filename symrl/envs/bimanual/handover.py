"""``bimanual-handover`` (asymmetric): the left hand passes a cube to the right."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from symrl.envs.bimanual.base import BimanualEnv, BimanualParams, kernel
from symrl.envs.bimanual.model import TABLE_X


@dataclasses.dataclass(frozen=True)
class HandoverParams(BimanualParams):
    goal_noise: float = 0.03
    """Half-width of the uniform noise on each goal coordinate [m]."""
    success_radius: float = 0.04


class BimanualHandover(BimanualEnv):
    """``bimanual-handover``: the left hand passes a cube to the right (asymmetric, eq. 9).

    The cube (5 cm) starts near the left hand, y in 0.18 +- object_noise; the goal is a point
    0.12 +- goal_noise above the table at y = -0.26 +- goal_noise, out of the left arm's reach (its
    yaw range stops it near y = -0.13; the right one's near y = +0.13, short of the cube). Extrinsic obs (Table 37's
    layout): cube pos (3), quat (4), linear and angular velocity (3 + 3), goal position (3) -> 60.

    Reward: ``0.5 reach_left + lifted + 0.5 reach_right * [cube y < 0.1] + 3 transfer + 5 success
    - 0.01 |a|^2``, reach = 1 - tanh(10 d(grip, cube)), lifted = height gain / 5 cm in [0, 1],
    transfer = 1 - tanh(5 d(cube, goal)), success = d(cube, goal) < success_radius. The
    hand-specific terms and the one-sided initial state make the task asymmetric by design.
    """

    spec_name = "bimanual-handover"
    params_cls = HandoverParams

    def _reset_task(self, rng, data, info):
        k1, k2, k3 = jax.random.split(rng, 3)
        n, g = self.params.object_noise, self.params.goal_noise
        xy = jax.random.uniform(k1, (2,), minval=-n, maxval=n)
        yaw = jax.random.uniform(k2, (), minval=-10 * n, maxval=10 * n)
        data = self._place(data, "object", jnp.array([TABLE_X + xy[0], 0.18 + xy[1], self._rest_z("object")]), yaw)
        goal = jnp.array([TABLE_X, -0.26, 0.12]) + jax.random.uniform(k3, (3,), minval=-g, maxval=g)
        return data, {**info, "goal": goal}

    def _mirror_info(self, info):
        return {**info, "goal": info["goal"] * jnp.array([1.0, -1.0, 1.0])}

    def _extrinsic(self, data, info):
        return [*self._free(data, "object"), info["goal"]]

    def _reward_terms(self, data0, data, info0, info, action):
        gl, gr = self._grips(data)
        pos = self._free(data, "object")[0]
        d_goal = jnp.linalg.norm(pos - info["goal"])
        m = {
            "reach_left": 0.5 * kernel(jnp.linalg.norm(gl - pos)),
            "reach_right": 0.5 * kernel(jnp.linalg.norm(gr - pos)) * (pos[1] < 0.1),
            "lifted": jnp.clip((pos[2] - self._rest_z("object")) / 0.05, 0.0, 1.0),
            "transfer": 3.0 * kernel(d_goal, 5.0),
            "success": 5.0 * (d_goal < self.params.success_radius).astype(jnp.float32),
            "action": -0.01 * jnp.sum(action ** 2),
        }
        return m, (pos[2] < -0.05).astype(jnp.float32), {}
