"""dm_control's ``suite/quadruped.xml``, edited for MJX (`make_model`).

The model has 12 actuators, 3 per leg: ``yaw_<leg>`` on the hip yaw joint, ``lift_<leg>`` and
``extend_<leg>`` on fixed tendons over the leg's pitch, knee and ankle joints (a fourth tendon
couples those three through an equality constraint). They are position servos (kp = 1000 with a
0.1 s first-order filter), so the action is a target, as the A1's PD targets of eq. (18): ctrl =
a (clipped to the actuator's ctrlrange; 0 is the model's default stance), at 50 Hz. Legs in
Table 29's order: front left, front right, back left, back right; per leg yaw, lift, extend
(the A1's hip, thigh, calf). The spec's joint table names these actuators; it is derived from
the kinematics (through the tendons' coefficients) and equals Table 29's pattern: yaw F = -1,
lift and extend F = +1.

What was pruned for MJX speed (and why):
* The ball, the height-field terrain and its asset, the four walls: not used by these tasks.
* Every sensor (rangefinders cast 20 rays per step; IMU and force sensors are replaced by qvel).
* Contacts: every geom has contype = conaffinity = 0; only explicit floor pairs exist: the four
  toe spheres with ``contacts = "toes"`` (default, 4 contacts), every body geom with ``"body"``.
  No self-collisions. An episode ends when the torso drops below ``min_height`` or turns over
  (locomotion), so a body that would need a pruned contact ends the episode instead.
* Solver: Newton, 2 iterations, 4 line-search iterations; implicit joint damping kept (joint
  damping is 30). On an H100 at 4096 envs (bench/records/sim_gpu_h100.md): 0.62M env-steps/s (2.5M
  physics steps/s) with the toe pairs, 0.40M with ``"body"``.
"""

from __future__ import annotations

import functools

import mujoco

from symrl.envs import assets

LEGS = ("front_left", "front_right", "back_left", "back_right")
TOES = tuple(f"toe_{leg}" for leg in LEGS)


@functools.lru_cache(maxsize=8)
def make_model(contacts: str = "toes", solver_iterations: int = 2, ls_iterations: int = 4,
               timestep: float = 0.005) -> mujoco.MjModel:
    """dm_control's quadruped without ball, terrain, walls and sensors; floor pairs only."""
    spec = assets.suite_spec("quadruped")
    assets.delete_named(spec, "body", ["ball"])
    assets.delete_named(spec, "geom", ["terrain", "wall_px", "wall_py", "wall_nx", "wall_ny"])
    assets.delete_named(spec, "hfield", ["terrain"])
    assets.keep_sensors(spec, [])
    assets.floor_pairs_only(spec, "floor", assets.floor_contact_geoms(spec, contacts, TOES, "quadruped", "toes"))
    assets.set_solver(spec, solver_iterations, ls_iterations, timestep, implicit_damping=True)
    return spec.compile()
