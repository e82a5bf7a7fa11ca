"""``cg-humanoid-run``: IsaacGymEnvs' Humanoid task on its model, the paper's CG humanoid."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from symrl.envs.humanoid.run import HumanoidRun
from symrl.envs.mjx_env import MjxParams, quat_to_mat


@dataclasses.dataclass(frozen=True)
class CgHumanoidParams(MjxParams):
    """``cg-humanoid-run`` parameters: IsaacGymEnvs' Humanoid task (``cfg/task/Humanoid.yaml``'s
    ``env`` keys in brackets; the constants its ``compute_humanoid_reward`` writes in the code are
    fields here too)."""

    n_frames: int = 3
    model: str = "isaacgymenvs"
    """Which humanoid (a key of `MODELS`); the task is IsaacGymEnvs', on its nv_humanoid.xml."""
    target_distance: float = 1000.0
    """[m] The walk target: this far along +x from the world origin, on the mirror plane (IsaacGym
    puts it at (1000, 0) in every env's frame, where the torso starts at x = y = 0)."""
    alive_bonus: float = 2.0
    """Reward per step while the episode goes on (a constant in the code)."""
    up_weight: float = 0.1
    """[upWeight] Reward per step while the torso's up axis has a world-z component > up_threshold."""
    up_threshold: float = 0.93
    heading_weight: float = 0.5
    """[headingWeight] Reward per step while the heading projection (torso forward axis · the
    horizontal unit vector to the target) is > heading_threshold; below it, heading_weight ·
    projection / heading_threshold (negative when facing away)."""
    heading_threshold: float = 0.8
    actions_cost: float = 0.01
    """[actionsCost] Weight of |a|^2."""
    energy_cost: float = 0.05
    """[energyCost] Weight of sum_j |a_j · dof_velocity_scale · qdot_j| · gear_j / max gear."""
    dof_velocity_scale: float = 0.1
    """[dofVelocityScale] IsaacGym's observation scale of the joint speeds, which its energy cost reads."""
    joints_at_limit_cost: float = 0.25
    """[jointsAtLimitCost] Weight of sum_j max(|s_j| - m, 0) / (1 - m) · gear_j / max gear over joints
    with |s_j| > m = joint_limit_margin, s_j = the joint angle mapped from its range to [-1, 1]."""
    joint_limit_margin: float = 0.98
    death_cost: float = -1.0
    """[deathCost] The reward of the step that ends the episode (it replaces every other term)."""
    termination_height: float = 0.8
    """[terminationHeight] [m] The episode ends when the torso height drops below this ..."""
    min_body_height: float = 0.15
    """... or when any body but the feet has its origin this close to the floor [m]: not
    IsaacGym's (it collides every body); here those bodies have no floor contacts by default, so
    touching the floor ends the episode instead (see `symrl.envs.humanoid.model`)."""


class CgHumanoidRun(HumanoidRun):
    """``cg-humanoid-run``: IsaacGymEnvs' Humanoid task, the one the paper trained on its CG
    humanoid, on that task's model (nv_humanoid.xml, spec ``[env] model = "isaacgymenvs"``; its
    joint table is Table 9 as printed). The observation is `HumanoidRun`'s (Tables 10-11, not
    IsaacGym's own 108 numbers); the reward and termination are IsaacGym's
    ``compute_humanoid_reward`` (isaacgymenvs/tasks/humanoid.py) with its cfg/task/Humanoid.yaml
    constants (`CgHumanoidParams`). Named terms, all on the state after the step:

    * ``progress``: the change of the potential -|target - p_xy| / dt over the step, p the torso
      position, dt the control step: the speed toward the target [m/s]. Computed as
      (p1 - p0)·(d0 + d1) / ((|d0| + |d1|) dt), d = target - p, which is |d0| - |d1| over dt
      without the float32 cancellation of two 1000 m distances (IsaacGym subtracts them: ~4e-3
      m/s of rounding a step).
    * ``alive``: alive_bonus (2).
    * ``up``: up_weight (0.1) while the torso up axis' world z > up_threshold (0.93).
    * ``heading``: heading_weight (0.5), times h / heading_threshold below it (0.8), h = torso
      forward axis (3-D) · the horizontal unit vector to the target.
    * ``actions``: -actions_cost (0.01) · |a|^2.
    * ``energy``: -energy_cost (0.05) · sum_j |a_j · 0.1 qdot_j| · gear_j / 135.
    * ``joints_at_limit``: -joints_at_limit_cost (0.25) · sum_j (|s_j| - 0.98) / 0.02 · gear_j / 135
      over joints with |s_j| > 0.98, s_j = (2 q_j - hi_j - lo_j) / (hi_j - lo_j) (MuJoCo's ranges).
    * ``death``: death_cost (-1) on the step that ends the episode, where every other term is 0:
      the reward is replaced, as IsaacGym does.

    The episode ends when the torso height < termination_height (0.8 m), IsaacGym's only
    condition, or, as in `HumanoidRun`, when a body but the feet comes within min_body_height of
    the floor (the contacts it would need are pruned). There is no upper height bound (IsaacGym
    has none). Actions: τ = gear · a with a clipped to [-1, 1]: IsaacGym's motor_effort · a ·
    powerScale (1) with clipActions 1; its motor efforts are the MJCF gears, so gear / max gear is
    its effort ratio.

    Where it differs from IsaacGym (besides the physics engine):
    * Control: 3 MuJoCo steps of the model's own 5.55 ms = 16.65 ms (60.06 Hz); IsaacGym steps at
      its sim dt 0.0166 s (2 PhysX substeps). The potential uses each env's own control step, so
      ``progress`` is the speed toward the target in both. Episodes: 1000 steps in both
      (16.65 s here).
    * The target: a fixed point (target_distance, 0) in the world frame, on the mirror plane, so
      the reward stays mirror invariant (the mirror negates y of the torso and of d alike; the
      up and heading projections are invariant). The observation does not carry it: the
      direction to it is +x to within atan(|y| / 1000 m), 0.3° at 5 m off the plane, so Table 11's
      heading angle and forward projection stand for IsaacGym's angle to the target and heading
      projection; the spec's blocks are unchanged.
    * Reset: the base env's (the pose on the floor, ±reset_noise on hinges and velocities), not
      IsaacGym's ±0.2 rad joint / ±0.1 rad/s speed noise from 1.34 m up.
    """

    spec_name = "cg-humanoid-run"
    params_cls = CgHumanoidParams

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        gear = mj.actuator_gear[self._aid, 0]
        self._effort_ratio = jnp.asarray(gear / gear.max(), jnp.float32)
        lo, hi = mj.jnt_range[mj.actuator_trnid[self._aid, 0]].T
        self._q_mid = jnp.asarray((hi + lo) / 2, jnp.float32)
        self._q_half = jnp.asarray((hi - lo) / 2, jnp.float32)

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        rot = quat_to_mat(data.qpos[3:7])
        target = jnp.array([p.target_distance, 0.0])
        p0, p1 = data0.qpos[0:2], data.qpos[0:2]
        d0, d1 = target - p0, target - p1
        n0, n1 = jnp.linalg.norm(d0), jnp.linalg.norm(d1)
        progress = jnp.dot(p1 - p0, d0 + d1) / (jnp.maximum(n0 + n1, 1e-9) * self.dt)
        heading_proj = jnp.dot(rot[0:2, 0], d1) / jnp.maximum(n1, 1e-9)
        up_proj = rot[2, 2]
        qdot = data.qvel[self.actuator_dof_adr]
        s = jnp.abs(data.qpos[self.actuator_qpos_adr] - self._q_mid) / self._q_half
        m = p.joint_limit_margin
        at_limit = jnp.where(s > m, (s - m) / (1.0 - m), 0.0)
        z = data.qpos[2]
        done = (z < p.termination_height) | (jnp.min(data.xpos[self._upper, 2]) <= p.min_body_height)
        terms = {
            "progress": progress,
            "alive": jnp.float32(p.alive_bonus),
            "up": jnp.where(up_proj > p.up_threshold, p.up_weight, 0.0),
            "heading": p.heading_weight * jnp.where(heading_proj > p.heading_threshold, 1.0,
                                                    heading_proj / p.heading_threshold),
            "actions": -(p.actions_cost * jnp.sum(jnp.square(action))),
            "energy": -(p.energy_cost * jnp.sum(jnp.abs(action * p.dof_velocity_scale * qdot) * self._effort_ratio)),
            "joints_at_limit": -(p.joints_at_limit_cost * jnp.sum(at_limit * self._effort_ratio)),
        }
        terms = {k: jnp.where(done, 0.0, v) for k, v in terms.items()}
        terms["death"] = jnp.where(done, p.death_cost, 0.0)
        metrics = {"progress_speed": progress, "heading_proj": heading_proj, "up_proj": up_proj, "torso_height": z}
        return terms, done.astype(jnp.float32), metrics
