"""``op3-pickup-box``: walk to a 0.15 m cube on the floor and lift it (Table 17)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from symrl.envs.mjx_env import quat_to_mat
from symrl.envs.op3.base import Op3Env, Op3Params
from symrl.envs.op3.model import BOX_HALF, HAND_TO


@dataclasses.dataclass(frozen=True)
class PickupParams(Op3Params):
    """Pickup parameters: the box's placement and reward weights."""

    episode_length: int = 500
    cone: str = "elliptic"
    min_height: float = 0.12
    """A squat to a box on the floor takes the torso below the locomotion threshold."""
    min_upright: float = 0.2
    """Reaching down tilts the torso forward."""
    box_mass: float = 0.1
    """[kg]"""
    box_distance_min: float = 0.5
    """The box's centre is U[min, max] [m] ahead of the torso (§7.3.3: 0.5-1.0 m) ..."""
    box_distance_max: float = 1.0
    box_lateral: float = 0.2
    """... U[-box_lateral, box_lateral] [m] to the side ..."""
    box_yaw: float = 0.5236
    """... and turned by U[-box_yaw, box_yaw] [rad] about z."""
    standoff: float = 0.2
    """Torso-box horizontal distance [m] at which the approach reward is full."""
    approach_weight: float = 1.0
    """approach = approach_weight · (1 - tanh(2 · max(d_xy - standoff, 0)))."""
    reach_weight: float = 1.0
    """reach = reach_weight · mean over hands of k = 1 - tanh(10 · distance(hand tip, box))."""
    grasp_weight: float = 1.0
    """grasp = grasp_weight · k_left · k_right (both hands at the box)."""
    lift_weight: float = 5.0
    """lift = lift_weight · clip(box height gain / lift_height, 0, 1)."""
    lift_height: float = 0.1
    """[m]"""


class Op3PickupBox(Op3Env):
    """``op3-pickup-box``: walk to a 0.15 m cube on the floor and lift it (Table 17).

    The box (a free body, ``box_mass``) is placed at reset U[box_distance_min, box_distance_max]
    ahead, U[-box_lateral, box_lateral] to the side, yawed U[-box_yaw, box_yaw]: symmetric laws.
    Observed: its position, up (+z) and forward (+x) axes in the torso frame (polar: y flips);
    `DataMirror` mirrors its free joint and pose with the robot's (y -> -y, quaternion
    (w, -x, y, -z)).

    Reward: approach + reach + grasp + lift + alive_bonus - action_rate_cost · |a - a_prev|^2 (see
    `PickupParams`; the hand distance is from the tip of each hand capsule to the box's surface);
    the hands swap under the mirror and enter through their mean and product, so every term is
    invariant. Ends as locomotion does, with the lower ``min_height`` / ``min_upright``.
    """

    spec_name = "op3-pickup-box"
    task = "pickup"
    params_cls = PickupParams
    extrinsic_dim = 9

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        j = mj.joint("box")
        self._box_q, self._box = int(j.qposadr[0]), mj.body("box").id
        self._elbows = np.array([mj.body(f"{s}_el_link").id for s in "lr"], np.int32)
        self._tips = jnp.asarray([HAND_TO, np.multiply(HAND_TO, (1, -1, 1))], jnp.float32)

    def _reset_command(self, rng, data, info):
        p = self.params
        k_x, k_y, k_yaw = jax.random.split(rng, 3)
        x = data.qpos[0] + jax.random.uniform(k_x, (), minval=p.box_distance_min, maxval=p.box_distance_max)
        y = jax.random.uniform(k_y, (), minval=-p.box_lateral, maxval=p.box_lateral)
        yaw = jax.random.uniform(k_yaw, (), minval=-p.box_yaw, maxval=p.box_yaw)
        a = self._box_q
        qpos = data.qpos.at[a:a + 3].set(jnp.array([x, y, BOX_HALF]))
        qpos = qpos.at[a + 3:a + 7].set(jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)]))
        return data.replace(qpos=qpos), info

    def _box_pose(self, data):
        a = self._box_q
        return data.qpos[a:a + 3], quat_to_mat(data.qpos[a + 3:a + 7])

    def _extrinsic(self, data, info):
        rot = self._rot(data)
        pos, box = self._box_pose(data)
        return jnp.concatenate([rot.T @ (pos - data.qpos[0:3]), rot.T @ box[:, 2], rot.T @ box[:, 0]])

    def hand_gaps(self, data):
        """[2] distance of the (left, right) hand tips to the box's surface [m] (0 inside)."""
        pos, box = self._box_pose(data)
        tips = data.xpos[self._elbows] + jnp.einsum("hij,hj->hi", data.xmat[self._elbows], self._tips)
        local = (tips - pos) @ box  # box-frame coordinates
        return jnp.linalg.norm(jnp.maximum(jnp.abs(local) - BOX_HALF, 0.0), axis=-1)

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        pos, _ = self._box_pose(data)
        d_xy = jnp.linalg.norm(pos[0:2] - data.qpos[0:2])
        k = 1.0 - jnp.tanh(10.0 * self.hand_gaps(data))
        gain = pos[2] - BOX_HALF
        terms = {
            "approach": p.approach_weight * (1.0 - jnp.tanh(2.0 * jnp.maximum(d_xy - p.standoff, 0.0))),
            "reach": p.reach_weight * jnp.mean(k),
            "grasp": p.grasp_weight * k[0] * k[1],
            "lift": p.lift_weight * jnp.clip(gain / p.lift_height, 0.0, 1.0),
            "alive": jnp.float32(p.alive_bonus),
            "action_rate": -(p.action_rate_cost * jnp.sum(jnp.square(action - info0["prev_action"]))),
        }
        done = ~self._healthy(data, p.min_height, p.min_upright)
        return terms, done.astype(jnp.float32), {"box_distance": d_xy, "box_height": pos[2]}
