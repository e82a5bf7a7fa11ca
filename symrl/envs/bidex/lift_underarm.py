"""``bidex-lift-underarm`` (symmetric; Tables 24, 26): both hands lift a pot by its handles."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.bidex.base import BidexEnv, BidexParams
from symrl.envs.bidex.model import TABLE_Z, add_pairs, add_table, contact_geoms
from symrl.envs.mjx_env import quat_to_mat

POT_HALF = (0.10, 0.10, 0.05)
"""Half sizes of the pot's body (a box) [m]."""
POT_HANDLE_Y = 0.15
POT_HANDLE_Z = 0.06
"""Handles at (0, +-POT_HANDLE_Y, POT_HANDLE_Z) in the pot frame, as Bi-DexHands' handle points."""


@dataclasses.dataclass(frozen=True)
class LiftUnderarmParams(BidexParams):
    base_y: float = 0.57
    """Grasp points start 8.5 cm from the handles, just outside ``hold_dist``."""
    base_range: float = 0.5
    goal_height: float = 0.4
    """The goal is the pot's start raised by this [m] (Bi-DexHands' goal displacement)."""
    up_offset: float = 0.385
    """The lift term is 3 (up_offset - |goal - pot|) while both hands hold (Bi-DexHands' 0.385)."""
    hold_dist: float = 0.08
    """A hand holds its handle when its grasp point is within this [m]."""
    lost_dist: float = 0.2
    """The episode ends when a grasp point is this far [m] from its handle."""
    pot_mass: float = 0.5


class LiftUnderarm(BidexEnv):
    """``bidex-lift-underarm``: both hands lift a pot by its two handles to a goal 0.4 m above its
    start (symmetric, eq. 8).

    Objects: the pot, a free body at y = 0 on the table (a 0.2 x 0.2 x 0.1 m box of mass
    ``pot_mass`` with a capsule handle on each side, at y = +-0.15, 6 cm up); the table top is the
    plane z = TABLE_Z (Bi-DexHands: a 0.3 m square box; here the pot cannot fall off it). Pairs: the
    pot's box with the table; each handle with its own hand's contact geoms (`contact_geoms`): a
    hand reaching for the far handle ends the episode anyway (``lost_dist``).

    Extrinsic observation (Table 26): pot position, quaternion, linear velocity, 0.2 x angular
    velocity (world frame), left and right handle positions.

    Reward (Bi-DexHands' ``compute_hand_reward``): 0.2 - d_L - d_R + lift, d the distance of
    each hand's grasp point to its handle, lift = 3 (up_offset - |goal - pot|) when both d <
    hold_dist, else 0. Ends when a d exceeds lost_dist.
    """

    spec_name = "bidex-lift-underarm"
    params_cls = LiftUnderarmParams

    @classmethod
    def _add_objects(cls, scene, params):
        table = add_table(scene, 0.3)
        pot = scene.worldbody.add_body(name="pot", pos=[0, 0, TABLE_Z + POT_HALF[2]], mass=params.pot_mass,
                                       inertia=[0.004, 0.004, 0.006])
        pot.add_freejoint(name="pot")
        pot.add_geom(name="pot_body", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(POT_HALF), rgba=[0.6, 0.7, 0.9, 1])
        for side, y in (("l", POT_HANDLE_Y), ("r", -POT_HANDLE_Y)):
            pot.add_geom(name=f"pot_handle_{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.04, 0],
                         pos=[0, y, POT_HANDLE_Z], quat=[np.sqrt(0.5), 0, np.sqrt(0.5), 0], rgba=[0.3, 0.3, 0.8, 1])
        add_pairs(scene, [table], ["pot_body"])
        add_pairs(scene, ["pot_handle_l"], contact_geoms(scene, "lh"))
        add_pairs(scene, ["pot_handle_r"], contact_geoms(scene, "rh"))

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self._pot0 = jnp.asarray(self._qpos0[self.mj_model.joint("pot").qposadr[0]:][:3])
        self._handles = jnp.array([[0.0, POT_HANDLE_Y, POT_HANDLE_Z], [0.0, -POT_HANDLE_Y, POT_HANDLE_Z]])

    def _handle_points(self, pos, quat):
        return pos + self._handles @ quat_to_mat(quat).T

    def _extrinsic(self, data, info):
        pos, quat, v, w = self._free(data, "pot")
        h = self._handle_points(pos, quat)
        return [pos, quat, v, 0.2 * w, h[0], h[1]]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        pos, quat, _, _ = self._free(data, "pot")
        d = jnp.linalg.norm(self._handle_points(pos, quat) - self.grasp_points(data), axis=-1)
        goal = self._pot0 + jnp.array([0.0, 0.0, p.goal_height])
        goal_dist = jnp.linalg.norm(goal - pos)
        hold = jnp.all(d < p.hold_dist)
        terms = {"alive": jnp.float32(0.2), "reach": -(d[0] + d[1]),
                 "lift": jnp.where(hold, 3.0 * (p.up_offset - goal_dist), 0.0)}
        done = jnp.any(d >= p.lost_dist).astype(jnp.float32)
        return terms, done, {"goal_dist": goal_dist, "hold": hold.astype(jnp.float32), "pot_z": pos[2]}
