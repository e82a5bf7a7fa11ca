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


class CgHumanoidRun(HumanoidRun):
    """``cg-humanoid-run``: `HumanoidRun` on the paper's CG humanoid (IsaacGymEnvs' nv_humanoid.xml,
    spec ``[env] model = "isaacgymenvs"``; its joint table is Table 9 as printed)."""

    spec_name = "cg-humanoid-run"


class CgHumanoidBackflip(HumanoidBackflip):
    """``cg-humanoid-backflip``: `HumanoidBackflip` on the paper's CG humanoid (nv_humanoid.xml)."""

    spec_name = "cg-humanoid-backflip"
