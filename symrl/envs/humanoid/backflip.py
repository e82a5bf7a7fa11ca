"""``humanoid-backflip`` and ``cg-humanoid-backflip``: a standing backflip on either humanoid."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from symrl.envs.humanoid.base import HumanoidEnv, HumanoidParams
from symrl.envs.mjx_env import quat_to_mat


@dataclasses.dataclass(frozen=True)
class BackflipParams(HumanoidParams):
    """Backflip parameters."""

    alive_bonus: float = 1.0
    ctrl_cost: float = 0.01
    rotation_weight: float = 10.0
    """Reward per radian of new backward pitch progress (the running maximum)."""
    height_weight: float = 2.0
    """Reward per metre of torso height above stand_height during the flip (phases 1-3)."""
    stand_height: float = 1.25
    """Nominal standing torso height [m]."""
    complete_bonus: float = 50.0
    """One-off reward on reaching the landing phase."""
    landing_weight: float = 5.0
    """Per step in the landing phase: landing_weight · (upright projection) while healthy."""
    min_height: float = 0.6
    max_height: float = 3.0
    phase_degrees: tuple = (90.0, 180.0, 270.0, 330.0)
    """Pitch progress at which phases 1 (rotated 90°), 2 (180°), 3 (270°) and 4 (landing) begin."""


class HumanoidBackflip(HumanoidEnv):
    """``humanoid-backflip``: a standing backflip; extrinsic = five-phase one-hot (Table 12).

    Pitch progress φ: the backward rotation of the torso in the sagittal plane, from its up axis
    z_t as α = atan2(-z_t,x, z_t,z), unwrapped step to step (so a full flip reaches 2π); its
    running maximum φ_max only grows. Phase = number of ``phase_degrees`` thresholds φ_max has
    passed: 0 standing, 1 rotated 90°, 2 180°, 3 270°, 4 landing. z_t's x and z components do not
    change under the y-reflection, so φ and the phase are mirror invariant (Table 12: no flip).

    Reward: rotation_weight · (increase of φ_max) + height_weight · (torso height above
    stand_height) in phases 1-3 + complete_bonus on entering phase 4 + landing_weight · upright
    projection in phase 4 + alive_bonus - ctrl_cost |a|^2. Ends as `HumanoidRun` does (with a
    wider torso-height band).
    """

    spec_name = "humanoid-backflip"
    params_cls = BackflipParams

    def _pitch(self, data):
        rot = quat_to_mat(data.qpos[3:7])
        return jnp.arctan2(-rot[0, 2], rot[2, 2])

    def _phase(self, pitch_max):
        th = jnp.deg2rad(jnp.asarray(self.params.phase_degrees, jnp.float32))
        return jnp.sum(pitch_max >= th).astype(jnp.int32)

    def _reset_task(self, rng, data, info):
        pitch = self._pitch(data)
        return data, {**info, "pitch": pitch, "pitch_max": jnp.maximum(pitch, 0.0), "phase": jnp.zeros((), jnp.int32)}

    def _obs_parts(self, data, info):
        return self._intrinsic(data, info) + [jax.nn.one_hot(info["phase"], 5)]

    def _update_task(self, data, info):
        delta = jnp.mod(self._pitch(data) - info["pitch"] + math.pi, 2 * math.pi) - math.pi
        pitch = info["pitch"] + delta
        pitch_max = jnp.maximum(info["pitch_max"], pitch)
        return {**info, "pitch": pitch, "pitch_max": pitch_max, "phase": self._phase(pitch_max)}

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        phase = info["phase"]
        z = data.qpos[2]
        rot = quat_to_mat(data.qpos[3:7])
        flying = (phase >= 1) & (phase <= 3)
        landed = phase == 4
        entered = landed & (info0["phase"] < 4)
        terms = {
            "rotation": p.rotation_weight * (info["pitch_max"] - info0["pitch_max"]),
            "height": p.height_weight * jnp.where(flying, jnp.maximum(z - p.stand_height, 0.0), 0.0),
            "complete": p.complete_bonus * entered,
            "landing": p.landing_weight * jnp.where(landed, rot[2, 2], 0.0),
            "alive": jnp.float32(p.alive_bonus),
            "ctrl": -(p.ctrl_cost * jnp.sum(jnp.square(action))),
        }
        done = ~self._healthy(data)
        metrics = {"pitch_max": info["pitch_max"], "phase": phase.astype(jnp.float32), "torso_height": z}
        return terms, done.astype(jnp.float32), metrics


class CgHumanoidBackflip(HumanoidBackflip):
    """``cg-humanoid-backflip``: `HumanoidBackflip` on the paper's CG humanoid (nv_humanoid.xml)."""

    spec_name = "cg-humanoid-backflip"
