"""`Op3Randomization`: the domain randomisation of the OP3 tasks, the base of `symrl.envs.op3.base.Op3Env`.

Domain randomisation (Table 5; ``randomize = true``), every draw mirror symmetric or from a
mirror-symmetric law whose draw `mirror_state` mirrors with the state:
* joint stiffness: each servo's kp ~ U[11, 21.5] N·m/rad (gain and bias), one draw per mirror pair;
* joint damping: a servo derivative gain kd ~ U[0.2, 0.5] N·m·s/rad (the actuator's velocity bias,
  clipped with kp by the force range), one draw per mirror pair: Table 5's stiffness and damping
  are the PD drive's gains (Isaac Gym's DOF stiffness/damping); Menagerie's servos have no kd, and
  its passive joint damping 1.084 (motor and gearbox) stays;
* body friction: the sliding friction of every floor pair ~ U[0.5, 1.0], one draw;
* system delay ~ U{1, ..., 4} control steps (25-100 ms at 40 Hz): the servos get the target of
  that many steps ago (``info["target_buf"]``);
* joint angle offset: δ ~ U[-2.9°, 2.9°] per joint, a right joint's δ = F × its left partner's
  (symmetric draw; head pan, F = -1 on itself, gets 0); the encoders read q + δ and the servos
  drive q + δ to q~, i.e. ctrl = q~ - δ;
* IMU rotational offset: a rotation by U[0°, 2°] about a uniformly random axis applied to the
  observed angular velocity and gravity (mirrored draw: R -> S R S);
* added weight U[0, 0.5] kg at the torso's centre of mass + U[-7.5, 7.5 cm]^3 (a jointless
  ``payload`` body of the torso; mirrored draw: y -> -y);
* push: a horizontal force U[2, 5] N in a uniformly random direction on the torso for
  ``push_duration`` every U{3 s, ..., 5 s} (mirrored: y -> -y). Table 5 gives no duration.
Body restitution [0, 0.3] is left out: MuJoCo (and MJX) has no restitution coefficient; contact
bounce follows solref's damping ratio, which is not one.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from symrl.envs.mirror import POLAR, partner_classes
from symrl.envs.mjx_env import MjxSymEnv


class Op3Randomization(MjxSymEnv):
    """Table 5's draws (`_sample_randomization`), the randomised model (`_model`), the pushes
    (`_advance_push`) and the mirror of the draws (`_mirror_draws`) of `Op3Env`, whose ``step``
    applies the delay, the joint offsets and the push."""

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj, p = self.mj_model, self.params
        self._payload = mj.body("payload").id
        self._payload_pos0 = jnp.asarray(mj.body_pos[self._payload], jnp.float32)
        self._floor_pairs = jnp.asarray(mj.pair_geom1 == mj.geom("floor").id)
        self._act_class = partner_classes(self.mirror_tables.ctrl_perm)
        # joint offsets: joint i takes joint rep[i]'s draw times sgn[i] (a right joint F x its left
        # partner's; a joint on the plane with F = -1 gets 0), so that δ = F · δ[P]
        perm, flip = np.asarray(self.ops.act_perm), np.asarray(self.ops.act_sign)
        idx = np.arange(len(perm))
        self._offset_rep = np.minimum(idx, perm).astype(np.int32)
        self._offset_sign = jnp.asarray(np.where(idx <= perm, 1.0, flip) * np.where(perm == idx, (flip + 1) / 2, 1.0),
                                        jnp.float32)
        ctrl_dt = p.timestep * p.n_frames
        self._delay_steps = (round(p.delay_min / ctrl_dt), round(p.delay_max / ctrl_dt))
        self._push_steps = max(1, round(p.push_duration / ctrl_dt))

    def _mirror_draws(self, info: dict) -> dict:
        """``info`` (a fresh dict of `Op3Env._mirror_info`) with the delay buffer mirrored by the
        joint table, and the draws of a symmetric law that are not symmetric themselves."""
        if "target_buf" in info:
            info["target_buf"] = self._mirror_joints(info["target_buf"])
        if "dr" in info:  # the draws of a symmetric law that are not symmetric themselves
            smat = jnp.asarray(np.outer(POLAR, POLAR), jnp.float32)
            info["dr"] = {**info["dr"], "imu": info["dr"]["imu"] * smat,
                          "payload_pos": info["dr"]["payload_pos"] * POLAR}
            info["push_force"] = info["push_force"] * POLAR
        return info

    def _sample_randomization(self, rng) -> dict:
        p = self.params
        ks = jax.random.split(rng, 10)
        nu, n = self.mj_model.nu, self.action_size
        u = lambda k, shape, lo, hi: jax.random.uniform(k, shape, minval=lo, maxval=hi)  # noqa: E731
        axis = jax.random.normal(ks[5], (3,))
        axis = axis / jnp.maximum(jnp.linalg.norm(axis), 1e-9)
        angle = u(ks[6], (), 0.0, math.radians(p.imu_offset))
        k = jnp.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        imu = jnp.eye(3) + jnp.sin(angle) * k + (1.0 - jnp.cos(angle)) * (k @ k)  # Rodrigues
        offset = math.radians(p.joint_offset)
        dr = {
            "kp": u(ks[0], (nu,), p.kp_min, p.kp_max)[self._act_class],
            "kd": u(ks[1], (nu,), p.kd_min, p.kd_max)[self._act_class],
            "friction": u(ks[2], (), p.floor_friction_min, p.floor_friction_max),
            "delay": jax.random.randint(ks[3], (), self._delay_steps[0], self._delay_steps[1] + 1),
            "offset": u(ks[4], (n,), -offset, offset)[self._offset_rep] * self._offset_sign,
            "imu": imu,
            "payload_mass": u(ks[7], (), 0.0, p.payload_max),
            "payload_pos": self._payload_pos0 + u(ks[8], (3,), -p.payload_offset, p.payload_offset),
        }
        return {"dr": dr, "push_countdown": jax.random.randint(ks[9], (), p.push_interval_min, p.push_interval_max + 1),
                "push_left": jnp.zeros((), jnp.int32), "push_force": jnp.zeros(3)}

    def _model(self, info):
        if not self.params.randomize:
            return self.sys
        dr, m = info["dr"], self.sys
        return m.replace(
            actuator_gainprm=m.actuator_gainprm.at[:, 0].set(dr["kp"]),
            actuator_biasprm=m.actuator_biasprm.at[:, 1].set(-dr["kp"]).at[:, 2].set(-dr["kd"]),
            pair_friction=m.pair_friction.at[:, 0:2].set(
                jnp.where(self._floor_pairs[:, None], dr["friction"], m.pair_friction[:, 0:2])),
            body_mass=m.body_mass.at[self._payload].set(dr["payload_mass"]),
            body_pos=m.body_pos.at[self._payload].set(dr["payload_pos"]))

    def _advance_push(self, info):
        """Count the current push down; start the next one when its interval has passed."""
        p = self.params
        rng, k_f, k_a, k_t = jax.random.split(info["rng"], 4)
        countdown = info["push_countdown"] - 1
        fire = countdown <= 0
        mag = jax.random.uniform(k_f, (), minval=p.push_force_min, maxval=p.push_force_max)
        ang = jax.random.uniform(k_a, (), minval=-math.pi, maxval=math.pi)
        force = mag * jnp.array([jnp.cos(ang), jnp.sin(ang), 0.0])
        nxt = jax.random.randint(k_t, (), p.push_interval_min, p.push_interval_max + 1)
        return {**info, "rng": rng, "push_countdown": jnp.where(fire, nxt, countdown),
                "push_left": jnp.where(fire, self._push_steps, jnp.maximum(info["push_left"] - 1, 0)),
                "push_force": jnp.where(fire, force, info["push_force"])}
