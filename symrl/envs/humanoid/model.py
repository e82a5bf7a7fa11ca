"""The humanoid models (paper §7.2, Table 9): IsaacGymEnvs' ``nv_humanoid.xml``, the paper's CG
humanoid, and dm_control's ``suite/humanoid.xml``, from which it is derived; both edited for MJX
by `make_model`.

The model's 21 actuated hinges are exactly Table 9's joints; the action is in Table 9's order
and is a normalised torque: τ = τ_max · a with τ_max the motor's gear (ctrlrange [-1, 1]), as eq.
(10). The joint table in ``tasks/*humanoid-*.toml`` is the one derived from the model's
kinematics (`symrl.envs.mirror.derive_actuator_table`); on dm_control's model it differs from the
printed Table 9 in the shoulders (see the spec files).

Foot force/torque: MuJoCo's ``force``/``torque`` sensors on the model's ``left_ankle`` /
``right_ankle`` sites (each at the origin of its foot body, in the foot frame): the wrench the
shin exerts on the foot through the ankle (foot weight, inertia and ground reaction together),
computed by MJX's ``sensor_acc`` from ``cfrc_int``. After a step they hold the values of the
last physics substep's forward pass, like every derived MJX field.

What was pruned for MJX speed (and why):
* Contacts: every geom has contype = conaffinity = 0; only explicit floor pairs exist. With
  ``contacts = "feet"`` (default) those are the four foot capsules (8 contacts); ``"body"`` adds
  every other body geom against the floor (35 contacts). No self-collisions in either. On an
  H100 at 4096 envs (bench/records/sim_gpu_h100.md): 0.87M env-steps/s (2.6M physics steps/s) with the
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

import functools

import mujoco

from symrl.envs import assets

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
    assets.floor_pairs_only(spec, "floor", assets.floor_contact_geoms(spec, contacts, FEET, "humanoid"))
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep)
    return spec.compile()
