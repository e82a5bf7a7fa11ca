"""`AnymalEnv`: ANYmal C's PD control, observation, episode end and domain randomisation, the A1's
(`symrl.envs.a1.base.A1Env`, `symrl.envs.a1.randomize.A1Randomization`) on ANYmal C's model and its
two mirrors.

Observation (as the A1's, then the task's command, then the side one-hot of |G| = 4 entries):
``v`` base linear velocity in the base frame (3) | ``omega`` base angular velocity, base frame (3) |
``g`` gravity direction in the base frame (3) | ``q`` joint positions relative to q_def (12; q_def
is symmetric under both mirrors, so q - q_def mirrors as q does) | ``qdot`` joint velocities (12) |
``a_prev`` the policy's previous action (12) | locomotion: ``v_target`` (vx, vy), ``omega_target``
(yaw rate) | (1, 0, 0, 0).

The mirrors (`mirror_axes`): the spec's ``left-right`` generator is the reflection y -> -y of the
robot's frame, ``front-hind`` x -> -x; `mirror_state(state, 1)` reflects the state across the
world's plane x = 0: for a base at heading ψ, the front-hind mirror of the robot (in its own frame)
at heading -ψ, a change the observation does not see (every block is in the base frame).

Domain randomisation (``randomize = true``) is the A1's (Table 7's draws, pushes and system delay),
every draw shared over the orbits of both mirrors (one stiffness per joint type, one mass per link
type, COM offsets carried to the other three legs by the reflections, the base's only along z), with
ranges for ANYmal C: kp ~ U[80, 120] and kd ~ U[1.6, 2.4] (±20 % about the nominal gains, as Table 7's
[24, 36] and [0.6, 0.9] are about the A1's), an added base mass ~ U[-5, 5] kg (legged_gym's ANYmal
C), the A1's link masses, COM offsets, friction, pushes (force up to 30 N x 45/12 ≈ 110 N for the
heavier robot) and delay.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.a1.base import A1Env, A1Params
from symrl.envs.anymal.model import ACTUATORS, BASE, FEET, HOME, LEGS, make_full_model, make_model


@dataclasses.dataclass(frozen=True)
class AnymalParams(A1Params):
    """ANYmal C parameters (spec ``[env]`` and keyword overrides): the A1's, with ANYmal's defaults."""

    n_frames: int = 4
    """Physics steps per control step: 4 x 5 ms = 50 Hz."""
    symmetric_trunk: bool = True
    """Make the model symmetric under both mirrors: the base's centre of mass on both planes and the
    left-right pairs averaged (`symrl.envs.anymal.model`)."""
    action_scale: float = 0.5
    """PD target = q_def + action_scale · a [rad] (legged_gym's ANYmal C uses 0.5)."""
    kp: float = 100.0
    """PD stiffness [N·m/rad]: the model's ``affine`` actuator class."""
    kd: float = 2.0
    """PD damping [N·m·s/rad]: legged_gym's ANYmal C (`symrl.envs.anymal.model`)."""
    min_height: float = 0.25
    """The episode ends when the base's origin drops below this [m] (0.54 standing): the base has no
    collision geom, so a lower base would soon pass through the floor."""
    min_hip_height: float = 0.08
    """... or a hip or thigh origin (the HAA and HFE drives, about 6 cm in radius) below this [m]."""
    min_knee_height: float = 0.06
    """... or a shank origin (the knee drive) below this [m]."""
    kp_min: float = 80.0
    kp_max: float = 120.0
    kd_min: float = 1.6
    kd_max: float = 2.4
    base_mass_range: float = 5.0
    """Added base mass ~ U[-r, r] [kg] (legged_gym's ANYmal C)."""
    push_force: float = 110.0
    """Push force magnitude ~ U[0, f] [N] on the base (the A1's 30 N scaled by the masses, 45 / 12 kg)."""


class AnymalEnv(A1Env):
    """ANYmal C's model, PD control and intrinsic observation (the A1's `A1Env` methods on its model,
    keyframe and bodies: the class attributes and `_bind_bodies`), its episode end, and the A1's
    randomisation (`A1Randomization`) over both mirrors."""

    params_cls = AnymalParams
    robot = "anymal"
    make_model = staticmethod(make_model)
    make_full_model = staticmethod(make_full_model)
    actuators = ACTUATORS
    home = HOME
    base_body = BASE
    mirror_axes = {"left-right": 1, "front-hind": 0}
    """The spec's generators: the reflections of the robot's y (left-right) and x (front-hind)."""
    foot_geoms = {leg: (f"{leg}_foot",) for leg in LEGS}
    gait_feet = (("LF", "RF"), ("LH", "RH"))
    """The feet in (left, right) mirror pairs: `foot_contact`'s order, pairs flattened."""

    def _bind_bodies(self, mj: mujoco.MjModel) -> None:
        """The hip and thigh bodies (``_hips``), the shanks (``_calves``), each foot's offset in its shank's
        frame and the foot radius."""
        self._hips = np.array([mj.body(f"{leg}_{link}").id for leg in LEGS for link in ("HIP", "THIGH")], np.int32)
        self._calves = np.array([mj.body(f"{leg}_SHANK").id for leg in LEGS], np.int32)
        feet = [mj.geom(f).id for f in FEET]
        self._foot_offsets = jnp.asarray(mj.geom_pos[feet], jnp.float32)  # [4, 3] in each shank's frame
        self._foot_radius = float(mj.geom_size[feet[0], 0])

    @staticmethod
    def _link_kind(body: str) -> str:
        """Table 7's link of an ANYmal body: its ``base``, ``<leg>_HIP``, ``_THIGH``, ``_SHANK`` (the
        A1's calf, carrying the foot)."""
        return "base" if body == BASE else {"HIP": "hip", "THIGH": "thigh", "SHANK": "calf"}[body.split("_", 1)[1]]

    def _feet(self, data):
        """[4, 3] world positions of the foot centres (LF, RF, LH, RH), from the shank poses."""
        return data.xpos[self._calves] + jnp.einsum("fij,fj->fi", data.xmat[self._calves], self._foot_offsets)

    def _fallen(self, data):
        """The base's origin below ``min_height``, a hip or thigh origin below ``min_hip_height`` or a
        shank origin (knee) below ``min_knee_height``: the bodies without collision geoms. Invariant
        under both mirrors (minima over every leg)."""
        p = self.params
        return ((data.xpos[self._trunk, 2] < p.min_height) | (jnp.min(data.xpos[self._hips, 2]) < p.min_hip_height)
                | (jnp.min(data.xpos[self._calves, 2]) < p.min_knee_height))

    def _height_metric(self, data):
        return {"base_height": data.xpos[self._trunk, 2]}
