"""``op3-locomotion``: run toward a commanded heading (Table 16)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from symrl.envs.mirror import POLAR
from symrl.envs.op3.base import Op3Env, Op3Params


@dataclasses.dataclass(frozen=True)
class LocomotionParams(Op3Params):
    """Locomotion parameters: the heading command and reward weights."""

    heading_range: float = 0.7854
    """Initial heading ~ U[-heading_range, heading_range] [rad] from +x (the robot faces +x)."""
    heading_turn: float = 0.7854
    """A resampled heading is the torso's yaw + U[-heading_turn, heading_turn] [rad] ..."""
    heading_interval_min: int = 120
    """... every U{min, ..., max} control steps (3-10 s at 40 Hz)."""
    heading_interval_max: int = 400
    target_speed: float = 0.5
    """Speed along the heading beyond which there is no more reward [m/s]."""
    velocity_weight: float = 2.0
    """Reward per m/s of torso velocity along the heading (up to target_speed)."""
    facing_weight: float = 0.5
    """Reward per unit of (torso forward axis, horizontal) · heading."""


class Op3Locomotion(Op3Env):
    """``op3-locomotion``: run toward a target heading direction (Table 16), resampled at random
    intervals.

    Command: a unit direction d = (cos ψ, sin ψ, 0) in the world's horizontal plane
    (``info["heading"]``), ψ ~ U[-heading_range, heading_range] at reset and, every U{...}
    steps, the torso's yaw + U[-heading_turn, heading_turn]: laws symmetric under ψ -> -ψ.
    Observed as d_loc = R^T d in the torso frame (polar: y flips); the mirror flips d's y.

    Reward: velocity_weight · min(v · d, target_speed) (v the torso's world velocity) +
    facing_weight · (x_torso · d) + upright_weight · z_torso,z + alive_bonus
    - action_rate_cost · |a - a_prev|^2; each is invariant when state and d are mirrored.
    """

    spec_name = "op3-locomotion"
    params_cls = LocomotionParams
    extrinsic_dim = 3
    gait = True
    """A walking task: `symrl compare` measures its gait symmetry (`symrl.gait`)."""

    def _heading(self, psi):
        return jnp.array([jnp.cos(psi), jnp.sin(psi), 0.0])

    def _reset_command(self, rng, data, info):
        p = self.params
        k_h, k_t = jax.random.split(rng)
        psi = jax.random.uniform(k_h, (), minval=-p.heading_range, maxval=p.heading_range)
        countdown = jax.random.randint(k_t, (), p.heading_interval_min, p.heading_interval_max + 1)
        return data, {**info, "heading": self._heading(psi), "heading_countdown": countdown}

    def _update_task(self, data, info):
        p = self.params
        rng, k_h, k_t = jax.random.split(info["rng"], 3)
        rot = self._rot(data)
        yaw = jnp.arctan2(rot[1, 0], rot[0, 0])
        countdown = info["heading_countdown"] - 1
        fire = countdown <= 0
        new = self._heading(yaw + jax.random.uniform(k_h, (), minval=-p.heading_turn, maxval=p.heading_turn))
        nxt = jax.random.randint(k_t, (), p.heading_interval_min, p.heading_interval_max + 1)
        return {**info, "rng": rng, "heading": jnp.where(fire, new, info["heading"]),
                "heading_countdown": jnp.where(fire, nxt, countdown)}

    def _mirror_command(self, info):
        return {**info, "heading": info["heading"] * POLAR}

    def _extrinsic(self, data, info):
        return self._rot(data).T @ info["heading"]

    def deploy_info(self):
        """The intrinsic slices, then d_loc: the commanded heading (a horizontal unit vector in the
        world) in the torso frame, slice k of k control steps ago."""
        info = super().deploy_info()
        for k in range(self.history):
            info["blocks"][f"d_loc_t{k}"] = {
                "quantity": "heading_direction", "command": "heading", "frame": "base", "unit": "1",
                "formula": "R^T d, d = (cos psi, sin psi, 0) the commanded heading in the world",
                **({"history": k, "slice_of": "d_loc_t0"} if k else {})}
        return info

    def deploy_commands(self, info):
        return {"heading": info["heading"]}

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        rot = self._rot(data)
        d = info0["heading"]  # the command the action was chosen for
        v = data.qvel[0:3] @ d
        terms = {
            "heading_velocity": p.velocity_weight * jnp.minimum(v, p.target_speed),
            "facing": p.facing_weight * (rot[0:2, 0] @ d[0:2]),
            "upright": p.upright_weight * rot[2, 2],
            "alive": jnp.float32(p.alive_bonus),
            "action_rate": -(p.action_rate_cost * jnp.sum(jnp.square(action - info0["prev_action"]))),
        }
        done = ~self._healthy(data, p.min_height, p.min_upright)
        return terms, done.astype(jnp.float32), {"heading_speed": v, "torso_height": data.qpos[2]}
