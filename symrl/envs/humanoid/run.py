"""``humanoid-run``: brax's humanoid running reward on dm_control's humanoid."""

from __future__ import annotations

import jax.numpy as jnp

from symrl.envs.humanoid.base import HumanoidEnv
from symrl.envs.mjx_env import quat_to_mat


class HumanoidRun(HumanoidEnv):
    """``humanoid-run``: run toward +x (Table 11: heading angle, up and forward projections).

    Reward (brax's humanoid running reward): forward_weight · v_x(centre of mass) + alive_bonus
    - ctrl_cost · |a|^2; the episode ends when the torso height leaves [min_height, max_height]
    or a body other than the feet comes within min_body_height of the floor.
    Every term is invariant under the mirror (v_x and |a|^2 are).
    """

    spec_name = "humanoid-run"
    gait = True
    """A walking task: `symrl compare` measures its gait symmetry (`symrl.gait`)."""

    def _obs_parts(self, data, info):
        rot = quat_to_mat(data.qpos[3:7])
        heading = jnp.arctan2(rot[1, 0], rot[0, 0])  # angle of the torso's forward axis from +x
        return self._intrinsic(data, info) + [heading[None], rot[2, 2:3], rot[0, 0:1]]

    def deploy_info(self):
        info = super().deploy_info()
        info["blocks"] = {**info["blocks"],
                          "theta": {"quantity": "base_yaw", "unit": "rad", "note": "the torso forward axis from +x"},
                          "u": {"quantity": "base_up_z", "unit": "1", "note": "world z of the torso's up axis"},
                          "d": {"quantity": "base_forward_x", "unit": "1", "note": "world x of the torso forward axis"}}
        return info

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        vel = (data.subtree_com[self._torso] - data0.subtree_com[self._torso]) / self.dt
        healthy = self._healthy(data)
        terms = {"forward": p.forward_weight * vel[0], "alive": jnp.float32(p.alive_bonus),
                 "ctrl": -(p.ctrl_cost * jnp.sum(jnp.square(action)))}
        metrics = {"x_velocity": vel[0], "torso_height": data.qpos[2]}
        return terms, 1.0 - healthy.astype(jnp.float32), metrics
