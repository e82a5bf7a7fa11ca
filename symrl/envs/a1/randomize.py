"""`A1Randomization`: the domain randomisation of the A1 tasks, the base of `symrl.envs.a1.base.A1Env`.

Domain randomisation (Table 7; ``randomize = true``), every draw mirror symmetric: joint stiffness
kp ~ U[24, 36] and damping kd ~ U[0.6, 0.9] (the PD gains: actuator gain and bias), one draw per
mirror pair of actuators; friction ~ U[0.4, 2.0] (absolute, the tangential coefficient of every
floor pair), one draw; added link masses, one draw per mirror pair of bodies: base U[-1, 1] kg,
hip U[0, 0.2], thigh U[-0.1, 0.1], calf U[-0.03, 0.03] plus foot U[-0.01, 0.01] (the foot is a
geom of the calf body, so its mass goes to the calf), inertia scaled with the mass; link COM
offset U[-0.02, 0.02]^3 m for every link, partner links' offsets mirror images (y flipped), the
trunk's y offset 0; a push force U[0, 30] N in a uniformly random horizontal direction on the
trunk for ``push_steps`` control steps every U[5, 10] s (a law symmetric in y); a system delay
U[10, 40] ms between the action and its PD target taking effect, resolved per physics step (5 ms):
the env keeps the two previous actions in ``info`` (40 ms = 2 control steps) and hands the physics
loop a per-physics-step target schedule (`A1Randomization.step`; MJX has no actuator delay of its own). The
Menagerie leg links (hips, thighs, calves) mirror exactly in mass, COM and inertia, so with the
symmetric trunk and these draws every randomised model is mirror symmetric. Body restitution
[0, 0.4] is left out: MuJoCo (and so MJX) has no restitution coefficient (contact bounce comes
from solref's damping ratio, which is not a restitution).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from symrl.envs.mirror import partner_classes, reflection
from symrl.envs.mjx_env import MjxSymEnv


class A1Randomization(MjxSymEnv):
    """Table 7's draws (`_sample_randomization`), the randomised model (`_model`), the pushes
    (`_push`) and the system delay (`step`, `pipeline_step`) of `A1Env`, which defines the
    control (``_ctrl``) and the trunk (``_trunk``) they act on. Every draw is shared by a partner
    class over the spec's whole group (one mirror for the A1; ANYmal C's two, `symrl.envs.anymal`),
    so each randomised model is symmetric under every generator."""

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        self._act_class = partner_classes(*(m.ctrl_perm for m in self.generator_mirrors))
        self._mass_ranges = self._link_mass_ranges()
        self._com_maps = jnp.asarray(self._com_offset_maps(), jnp.float32)
        # subtree mass = descendants' masses (the randomised model's body_subtreemass)
        sub = np.eye(mj.nbody)
        for b in range(mj.nbody - 1, 0, -1):
            sub[mj.body_parentid[b]] += sub[b]
        self._subtree = jnp.asarray(sub, jnp.float32)

    def _delay_index(self, delay):
        """[n_frames] int: how many control steps old the target in effect at each physics step
        is, for a delay [s]: physics step k starts k·dt after the action, so the newest action
        that has arrived is m_k = max(0, ceil((delay - k·dt) / T)) steps old (T the control step)."""
        p = self.params
        k = jnp.arange(p.n_frames)
        return jnp.clip(jnp.ceil((delay - k * p.timestep) / (p.n_frames * p.timestep) - 1e-6), 0, 2).astype(jnp.int32)

    def step(self, state, action):
        """`MjxSymEnv.step`; when randomising, with the system delay: the PD target in effect at
        each physics step is that of the action 0, 1 or 2 control steps old (`_delay_index`),
        written into ``userdata`` for `pipeline_step`. ``userdata`` is scratch: it is rewritten
        before every step, so the mirror (which leaves it alone) needs no rule for it."""
        if not self.params.randomize:
            return super().step(state, action)
        info = state.info
        a = jnp.clip(action, -1.0, 1.0)
        targets = jnp.stack([self._ctrl(a), self._ctrl(info["prev_action"]), self._ctrl(info["prev_action2"])])
        sched = targets[self._delay_index(info["dr"]["delay"])]
        data = state.pipeline_state.replace(userdata=sched.reshape(-1))
        nxt = super().step(state.replace(pipeline_state=data), action)
        return nxt.replace(info={**nxt.info, "prev_action2": info["prev_action"]})

    def pipeline_step(self, data, ctrl, model=None):
        if not self.params.randomize:
            return super().pipeline_step(data, ctrl, model)
        model = self.sys if model is None else model
        sched = data.userdata.reshape(self.params.n_frames, self.mj_model.nu)
        return jax.lax.scan(lambda d, c: (mjx.step(model, d.replace(ctrl=c)), None), data, sched)[0]

    @staticmethod
    def _link_kind(body: str) -> str:
        """Which of Table 7's links a body is: "base", "hip", "thigh" or "calf" (whose body carries
        the foot), from its name (the A1's ``trunk``, ``<leg>_hip``, ...)."""
        return "base" if body == "trunk" else body.split("_", 1)[1]

    def _link_mass_ranges(self) -> np.ndarray:
        """[nbody, 2, 2]: per body (lo, hi) of the link draw and of the foot draw [kg]."""
        p, mj = self.params, self.mj_model
        out = np.zeros((mj.nbody, 2, 2))
        for b in range(1, mj.nbody):
            link = self._link_kind(mj.body(b).name)
            out[b, 0] = {"base": (-p.base_mass_range, p.base_mass_range), "hip": (0.0, p.hip_mass_max),
                         "thigh": (-p.thigh_mass_range, p.thigh_mass_range),
                         "calf": (-p.calf_mass_range, p.calf_mass_range)}[link]
            if link == "calf":
                out[b, 1] = (-p.foot_mass_range, p.foot_mass_range)
        return out

    def _com_offset_maps(self) -> np.ndarray:
        """[nbody, 3, 3]: body b's COM offset (its frame) = maps[b] @ d[class(b)], d one draw per
        class (the orbit of the spec's group, `partner_classes`) and S_e the reflection of the
        group element e that carries the class's first body onto b: for the first body the mean
        of R^T S_e R over the elements that leave it in place (the identity alone: I; the trunk
        under the A1's one mirror: (I + R^T S R) / 2, no y offset), for another body R_b^T S_e
        R_first times that (the mirrored offset, in b's frame); zero for the world."""
        mj = self.mj_model
        d = mujoco.MjData(mj)
        mujoco.mj_kinematics(mj, d)
        rot = d.xmat.reshape(-1, 3, 3)
        # the group's elements (identity first): body permutation and world reflection of each
        gens = [(m.body_perm, reflection(self.mirror_axis(i)).S) for i, m in enumerate(self.generator_mirrors)]
        elements = [(np.arange(mj.nbody), None)]
        for perm, s in gens:
            elements += [(perm[p], s if r is None else s @ r) for p, r in elements]
        cls = partner_classes(*(p for p, _ in gens))
        out = np.zeros((mj.nbody, 3, 3))
        for b in range(1, mj.nbody):
            first = int(cls[b])
            fixed = [s for p, s in elements[1:] if p[first] == first]
            proj = (np.eye(3) + sum(rot[first].T @ s @ rot[first] for s in fixed)) / (1 + len(fixed)) if fixed else None
            if b == first:
                out[b] = np.eye(3) if proj is None else proj
                continue
            s = next(s for p, s in elements[1:] if p[first] == b)
            out[b] = rot[b].T @ s @ rot[first] if proj is None else rot[b].T @ s @ rot[first] @ proj
        return out

    def _sample_randomization(self, rng) -> dict:
        p, mj = self.params, self.mj_model
        k = jax.random.split(rng, 8)
        u = jax.random.uniform
        ranges = jnp.asarray(self._mass_ranges, jnp.float32)
        link_u, foot_u = u(k[2], (mj.nbody,))[self._body_class], u(k[3], (mj.nbody,))[self._body_class]
        mass = (ranges[:, 0, 0] + (ranges[:, 0, 1] - ranges[:, 0, 0]) * link_u
                + ranges[:, 1, 0] + (ranges[:, 1, 1] - ranges[:, 1, 0]) * foot_u)
        com = u(k[4], (mj.nbody, 3), minval=-p.com_offset, maxval=p.com_offset)[self._body_class]
        return {"dr": {
            "kp": u(k[0], (mj.nu,), minval=p.kp_min, maxval=p.kp_max)[self._act_class],
            "kd": u(k[1], (mj.nu,), minval=p.kd_min, maxval=p.kd_max)[self._act_class],
            "mass": mass,
            "com": jnp.einsum("bij,bj->bi", self._com_maps, com),
            "friction": u(k[5], (), minval=p.friction_min, maxval=p.friction_max),
            "delay": u(k[6], (), minval=p.delay_min, maxval=p.delay_max),
        }, "push_countdown": jax.random.randint(k[7], (), p.push_interval_min, p.push_interval_max + 1),
            "push_left": jnp.int32(0), "push_force": jnp.zeros(3), "prev_action2": jnp.zeros(self.action_size)}

    def _model(self, info):
        """The env's randomised MJX model: PD gains, link masses (inertia scaled alike, subtree
        masses recomputed), COM offsets and floor friction from ``info["dr"]``."""
        if not self.params.randomize:
            return self.sys
        dr, m = info["dr"], self.sys
        mass = m.body_mass + dr["mass"]
        scale = jnp.where(m.body_mass > 0, mass / jnp.where(m.body_mass > 0, m.body_mass, 1.0), 1.0)
        return m.replace(
            actuator_gainprm=m.actuator_gainprm.at[:, 0].set(dr["kp"]),
            actuator_biasprm=m.actuator_biasprm.at[:, 1].set(-dr["kp"]).at[:, 2].set(-dr["kd"]),
            body_mass=mass, body_inertia=m.body_inertia * scale[:, None], body_subtreemass=self._subtree @ mass,
            body_ipos=m.body_ipos + dr["com"], pair_friction=m.pair_friction.at[:, 0:2].set(dr["friction"]))

    def _push(self, data, info):
        """Every U{push_interval_min..max} control steps, a horizontal force of U[0, push_force] N
        in a uniform direction on the trunk, for ``push_steps`` steps (``xfrc_applied``, which
        the mirror reflects)."""
        p = self.params
        rng, k_f, k_a, k_t = jax.random.split(info["rng"], 4)
        countdown = info["push_countdown"] - 1
        fire = countdown <= 0
        mag = jax.random.uniform(k_f, (), minval=0.0, maxval=p.push_force)
        ang = jax.random.uniform(k_a, (), minval=0.0, maxval=2 * jnp.pi)
        force = jnp.where(fire, jnp.array([mag * jnp.cos(ang), mag * jnp.sin(ang), 0.0]), info["push_force"])
        left = jnp.where(fire, p.push_steps, jnp.maximum(info["push_left"] - 1, 0))
        applied = jnp.where(left > 0, force, 0.0)
        data = data.replace(xfrc_applied=data.xfrc_applied.at[self._trunk, 0:3].set(applied))
        nxt = jax.random.randint(k_t, (), p.push_interval_min, p.push_interval_max + 1)
        return data, {**info, "rng": rng, "push_countdown": jnp.where(fire, nxt, countdown), "push_left": left,
                      "push_force": force}

    def _mirror_info(self, info, generator=0):
        if not self.params.randomize:
            return info
        polar = jnp.asarray(self.mirror_reflection(generator).polar, jnp.float32)  # (1, -1, 1): y flips
        perm, sign = (self.ops.act_perm, self.ops.act_sign) if generator == 0 else self.generator_act(generator)
        return {**info, "push_force": info["push_force"] * polar,
                "prev_action2": info["prev_action2"][..., perm] * sign}
