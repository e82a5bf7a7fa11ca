"""CG humanoid tasks (paper §7.2, Tables 9-13) on two models of one family: IsaacGymEnvs'
``nv_humanoid.xml``, the paper's own CG humanoid (``cg-humanoid-*``, read from
``$SYMRL_ISAACGYMENVS``), and dm_control's ``suite/humanoid.xml``, from which it is derived
(``humanoid-*``). Both have the same bodies, geoms, joints, actuators and sensors; they differ in
the left shoulder axes (mirrored in nv_humanoid only, so Table 9 holds there as printed), gears,
ranges, joint springs and friction (``../shared/isaacgymenvs/README.md`` lists it all).

The model's 21 actuated hinges are exactly Table 9's joints; the action is in Table 9's order
and is a normalised torque: τ = τ_max · a with τ_max the motor's gear (ctrlrange [-1, 1]), as eq.
(10). The joint table in ``tasks/*humanoid-*.toml`` is the one derived from the model's
kinematics (`symrl.envs.mirror.derive_actuator_table`); on dm_control's model it differs from the
printed Table 9 in the shoulders (see the spec files).

Rewards: ``humanoid-run`` has brax's humanoid running reward (`HumanoidRun`); ``cg-humanoid-run``
has IsaacGymEnvs' Humanoid task's reward and termination, the task the paper trained on this model
(`CgHumanoidRun`); both backflips have `HumanoidBackflip`'s.

Observation (Tables 10-12 adapted; the spec's blocks in this order):
``h`` torso height (1) | ``v_loc`` torso linear velocity in the torso frame (3) | ``w_loc`` torso
angular velocity in the torso frame (3) | ``quat`` torso orientation (w, x, y, z) (4) | ``q``,
``qdot`` actuated joint angles and speeds (21 + 21) | ``tau`` joint torques = qfrc_actuator at
the joints (21) | ``f_L``, ``f_R`` foot force/torque (6 + 6) | ``a_prev`` (21) | task extrinsic
| side one-hot (2).

Foot force/torque: MuJoCo's ``force``/``torque`` sensors on the model's ``left_ankle`` /
``right_ankle`` sites (each at the origin of its foot body, in the foot frame): the wrench the
shin exerts on the foot through the ankle (foot weight, inertia and ground reaction together),
computed by MJX's ``sensor_acc`` from ``cfrc_int``. After a step they hold the values of the
last physics substep's forward pass, like every derived MJX field.

What was pruned for MJX speed (and why):
* Contacts: every geom has contype = conaffinity = 0; only explicit floor pairs exist. With
  ``contacts = "feet"`` (default) those are the four foot capsules (8 contacts); ``"body"`` adds
  every other body geom against the floor (35 contacts). No self-collisions in either. On an
  H100 at 4096 envs (bench/sim_gpu_h100.md): 0.87M env-steps/s (2.6M physics steps/s) with the
  foot pairs, 0.62M with ``"body"``; shared/gpu/README.md measured 0.45M physics steps/s with
  the model's full contact set (self-collisions included). Falling bodies that would need the missing contacts
  end the episode instead (torso-height band, and any body but the feet within 0.15 m of the
  floor), so pruned contacts cannot be exploited.
* Sensors: only the four ankle force/torque sensors are kept (touch, accelerometer, velocimeter,
  gyro and subtree sensors are dropped; the torso velocities come from qvel).
* Solver: Newton, 1 iteration, 4 line-search iterations; Euler without implicit damping (joint
  damping here is 0.1-5, explicit is stable at dt = 5-5.55 ms). Control: dm_control's model at
  1/(3 × 5 ms) ≈ 67 Hz, nv_humanoid at its own 5.55 ms × 3 = 60 Hz, the paper's rate.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs import assets
from symrl.envs.mjx_env import MjxParams, MjxSymEnv, quat_to_mat

FEET = ("right_right_foot", "left_right_foot", "left_left_foot", "right_left_foot")
FT_SENSORS = ("left_ankle_force", "left_ankle_torque", "right_ankle_force", "right_ankle_torque")


MODELS = {"dm_control": lambda: assets.suite_spec("humanoid"), "isaacgymenvs": assets.isaacgymenvs_humanoid_spec}
"""Where each humanoid model comes from: dm_control's suite/humanoid.xml, or IsaacGymEnvs'
nv_humanoid.xml (the paper's CG humanoid; same bodies, geoms, joints, actuators and sensors)."""


@functools.lru_cache(maxsize=8)
def make_model(contacts: str = "feet", solver_iterations: int = 1, ls_iterations: int = 4,
               timestep: float = 0.005, source: str = "dm_control") -> mujoco.MjModel:
    """The humanoid of ``source`` (a key of `MODELS`) with pruned contacts and sensors (see the
    module docstring)."""
    spec = MODELS[source]()
    assets.keep_sensors(spec, FT_SENSORS)
    if contacts == "feet":
        geoms = FEET
    elif contacts == "body":
        geoms = [g.name for g in spec.geoms if g.name != "floor"]
    else:
        raise ValueError(f"humanoid: contacts must be 'feet' or 'body', got {contacts!r}")
    assets.floor_pairs_only(spec, "floor", geoms)
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep)
    return spec.compile()


@dataclasses.dataclass(frozen=True)
class HumanoidParams(MjxParams):
    """Humanoid parameters (spec ``[env]`` and keyword overrides)."""

    n_frames: int = 3
    model: str = "dm_control"
    """Which humanoid (a key of `MODELS`): "dm_control" (suite/humanoid.xml) or "isaacgymenvs"
    (nv_humanoid.xml, the paper's CG humanoid: the cg-humanoid-* specs)."""
    forward_weight: float = 1.25
    """Reward per m/s of centre-of-mass velocity along +x (run)."""
    alive_bonus: float = 5.0
    """Reward per step while the episode goes on."""
    ctrl_cost: float = 0.1
    """Weight of |a|^2."""
    min_height: float = 0.9
    """The episode ends when the torso height leaves [min_height, max_height] [m] ..."""
    max_height: float = 2.0
    min_body_height: float = 0.15
    """... or when any body but the feet has its origin this close to the floor [m]: those bodies
    have no floor contacts by default, so touching the floor ends the episode instead."""


class HumanoidEnv(MjxSymEnv):
    """Shared model, control and intrinsic observation of the humanoid tasks."""

    params_cls = HumanoidParams

    @classmethod
    def build_model(cls, params) -> mujoco.MjModel:
        if params.model not in MODELS:
            raise ValueError(f"humanoid: env.model must be one of {sorted(MODELS)}, got {params.model!r}")
        return make_model(params.contacts, params.solver_iterations, params.ls_iterations, params.timestep,
                          params.model)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        adr = {n: int(mj.sensor(n).adr[0]) for n in FT_SENSORS}
        self._ft_l = np.r_[adr["left_ankle_force"]:adr["left_ankle_force"] + 3,
                           adr["left_ankle_torque"]:adr["left_ankle_torque"] + 3].astype(np.int32)
        self._ft_r = np.r_[adr["right_ankle_force"]:adr["right_ankle_force"] + 3,
                           adr["right_ankle_torque"]:adr["right_ankle_torque"] + 3].astype(np.int32)
        self._torso = mj.body("torso").id
        feet = {mj.body("left_foot").id, mj.body("right_foot").id}
        self._upper = np.array([b for b in range(1, mj.nbody) if b not in feet], np.int32)

    def _intrinsic(self, data, info):
        qpos, qvel = data.qpos, data.qvel
        rot = quat_to_mat(qpos[3:7])
        q, v = self.actuator_qpos_adr, self.actuator_dof_adr
        return [qpos[2:3], rot.T @ qvel[0:3], qvel[3:6], qpos[3:7], qpos[q], qvel[v], data.qfrc_actuator[v],
                data.sensordata[self._ft_l], data.sensordata[self._ft_r], info["prev_action"]]

    def _healthy(self, data):
        p, z = self.params, data.qpos[2]
        return (z > p.min_height) & (z < p.max_height) & (jnp.min(data.xpos[self._upper, 2]) > p.min_body_height)


class HumanoidRun(HumanoidEnv):
    """``humanoid-run``: run toward +x (Table 11: heading angle, up and forward projections).

    Reward (brax's humanoid running reward): forward_weight · v_x(centre of mass) + alive_bonus
    - ctrl_cost · |a|^2; the episode ends when the torso height leaves [min_height, max_height]
    or a body other than the feet comes within min_body_height of the floor.
    Every term is invariant under the mirror (v_x and |a|^2 are).
    """

    spec_name = "humanoid-run"

    def _obs_parts(self, data, info):
        rot = quat_to_mat(data.qpos[3:7])
        heading = jnp.arctan2(rot[1, 0], rot[0, 0])  # angle of the torso's forward axis from +x
        return self._intrinsic(data, info) + [heading[None], rot[2, 2:3], rot[0, 0:1]]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        vel = (data.subtree_com[self._torso] - data0.subtree_com[self._torso]) / self.dt
        healthy = self._healthy(data)
        terms = {"forward": p.forward_weight * vel[0], "alive": jnp.float32(p.alive_bonus),
                 "ctrl": -(p.ctrl_cost * jnp.sum(jnp.square(action)))}
        metrics = {"x_velocity": vel[0], "torso_height": data.qpos[2]}
        return terms, 1.0 - healthy.astype(jnp.float32), metrics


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
    touching the floor ends the episode instead (see the module docstring)."""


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


class CgHumanoidBackflip(HumanoidBackflip):
    """``cg-humanoid-backflip``: `HumanoidBackflip` on the paper's CG humanoid (nv_humanoid.xml)."""

    spec_name = "cg-humanoid-backflip"
