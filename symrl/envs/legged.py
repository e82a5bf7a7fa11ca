"""What the quadruped tasks share whatever the robot (dm_control's quadruped, the Unitree A1; paper
§7.6): the locomotion task's velocity command and reward terms (legged_gym's), and the handstand's
reward terms. Each robot's module keeps its model, control, observation and episode end.

The parameter classes are dataclass mixins: a task's parameters inherit from its robot's and from
these (``class LocomotionParams(A1Params, VelocityCommand)``), so the spec's ``[env]`` sets them.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

COMMAND_MIRROR = (1.0, -1.0, -1.0)
"""The mirror of a (vx, vy, yaw rate) command: the lateral speed and the yaw rate flip."""


@dataclasses.dataclass(frozen=True)
class VelocityCommand:
    """Command ranges and reward weights of the locomotion task (legged_gym's defaults)."""

    vx_max: float = 1.0
    """Commanded forward speed ~ U[-vx_max, vx_max] [m/s]."""
    vy_max: float = 0.5
    """Commanded lateral speed ~ U[-vy_max, vy_max] [m/s] (symmetric: the mirror flips it)."""
    yaw_max: float = 1.0
    """Commanded yaw rate ~ U[-yaw_max, yaw_max] [rad/s] (symmetric: the mirror flips it)."""
    tracking_sigma: float = 0.25
    lin_vel_weight: float = 1.0
    ang_vel_weight: float = 0.5
    lin_vel_z_cost: float = 2.0
    ang_vel_xy_cost: float = 0.05
    orientation_cost: float = 1.0


def sample_command(p: VelocityCommand, rng) -> jax.Array:
    """[3] (vx, vy, yaw rate), uniform in the box of `p`'s ranges, one draw per episode."""
    lim = jnp.array([p.vx_max, p.vy_max, p.yaw_max])
    return jax.random.uniform(rng, (3,), minval=-lim, maxval=lim)


def tracking_terms(p, v, w, g, cmd, action, prev_action) -> dict:
    """Reward terms of velocity tracking (base-frame velocities `v`, `w`, gravity direction `g`):
    ``tracking_lin_vel`` = lin_vel_weight · exp(-|cmd_xy - v_xy|² / σ), ``tracking_ang_vel`` =
    ang_vel_weight · exp(-(cmd_yaw - w_z)² / σ), ``cost`` = -(lin_vel_z_cost · v_z² + ang_vel_xy_cost
    · |w_xy|² + orientation_cost · |g_xy|² + action_rate_cost · |a - a_prev|²). Each is invariant
    when state and command are mirrored: (v_y, cmd_y) and (w_z, cmd_yaw) flip together. The four
    costs stay one term: adding them one by one would change the float sum (and the curves)."""
    lin = p.lin_vel_weight * jnp.exp(-jnp.sum(jnp.square(cmd[:2] - v[:2])) / p.tracking_sigma)
    ang = p.ang_vel_weight * jnp.exp(-jnp.square(cmd[2] - w[2]) / p.tracking_sigma)
    cost = (p.lin_vel_z_cost * v[2] ** 2 + p.ang_vel_xy_cost * jnp.sum(jnp.square(w[:2]))
            + p.orientation_cost * jnp.sum(jnp.square(g[:2]))
            + p.action_rate_cost * jnp.sum(jnp.square(action - prev_action)))
    return {"tracking_lin_vel": lin, "tracking_ang_vel": ang, "cost": -cost}


@dataclasses.dataclass(frozen=True)
class HandstandWeights:
    """Reward weights of the handstand task."""

    pitch_weight: float = 1.0
    """Reward for the body's forward axis pointing down: pitch_weight · (1 - x_b,z) / 2 ∈ [0, 1]."""
    feet_weight: float = 1.0
    """Reward for the hind feet's clearance: feet_weight · mean(clip((z - r) / feet_height, 0, 1))."""
    feet_height: float = 0.3
    """Clearance [m] at which a hind foot earns the full feet reward."""
    sway_cost: float = 0.05
    """Weight of |w|² + |v_xy|² (base frame)."""
    alive_bonus: float = 0.2


def handstand_terms(p, rot, v, w, hind_clearance, action, prev_action) -> dict:
    """Reward terms of the handstand: ``pitch`` = pitch_weight · (1 - x_b,z) / 2 (x_b the body's
    forward axis, the first column of `rot`; 1 pointing straight down), ``feet`` = feet_weight ·
    mean of the two hind feet's clearance scores (`hind_clearance` [2] above the floor [m]; they
    swap under the mirror and enter through their mean), ``alive``, and ``cost`` = -(sway_cost ·
    (|w|² + |v_xy|²) + action_rate_cost · |a - a_prev|²)."""
    pitch = p.pitch_weight * (1.0 - rot[2, 0]) / 2.0
    feet = p.feet_weight * jnp.mean(jnp.clip(hind_clearance / p.feet_height, 0.0, 1.0))
    cost = (p.sway_cost * (jnp.sum(jnp.square(w)) + jnp.sum(jnp.square(v[:2])))
            + p.action_rate_cost * jnp.sum(jnp.square(action - prev_action)))
    return {"pitch": pitch, "feet": feet, "alive": jnp.float32(p.alive_bonus), "cost": -cost}
