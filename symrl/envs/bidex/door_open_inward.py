"""``bidex-door-open-inward`` (symmetric; Table 25): the hands, abreast, pull a double door open."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.bidex.base import BidexEnv, BidexParams
from symrl.envs.bidex.model import add_pairs, contact_geoms

DOOR_HALF = (0.01, 0.19, 0.25)
"""Half sizes of a door leaf [m] (x thickness, y width, z height)."""
DOOR_HINGE_Y = 0.4
DOOR_Z = 0.45
HANDLE_LOCAL = (0.04, -0.36, 0.0)
"""The left leaf's handle in its frame (hinge at the origin): 4 cm proud of the leaf, by its inner edge."""


@dataclasses.dataclass(frozen=True)
class DoorParams(BidexParams):
    layout: str = "abreast"
    base_y: float = 0.12
    base_z: float = 0.495
    """The grasp points at the handles' height."""
    episode_length: int = 250
    near: float = 0.5
    """The opening term counts once both hands' summed fingertip distances are below this [m]."""
    door_damping: float = 0.5
    """Damping of the door hinges [N·m·s/rad]."""


class DoorOpenInward(BidexEnv):
    """``bidex-door-open-inward`` (symmetric, eq. 8): a double door, each leaf hinged at its outer
    edge (y = +-0.4, axes mirror images: +z on the left, -z on the right, so both open with a
    positive angle), which opens only toward the hands (hinge range [0, pi/2]); the hands, abreast
    in front of it, pull it open by its handles (vertical capsules by the inner edges).

    Pairs: each handle with its own hand's contact geoms (the hands pass through the leaves: pulling
    needs the handles only). Extrinsic observation (Table 25): the two handle positions.

    Reward (Bi-DexHands'): 2 - D_L - D_R + open, D a hand's summed fingertip distance to its handle,
    open = 2 |y_L - y_R| of the handles once both D < ``near``. Ends at the time limit only.
    """

    spec_name = "bidex-door-open-inward"
    params_cls = DoorParams

    @classmethod
    def _add_objects(cls, scene, params):
        for side, sign in (("l", 1.0), ("r", -1.0)):
            leaf = scene.worldbody.add_body(name=f"door_{side}", pos=[0.0, sign * DOOR_HINGE_Y, DOOR_Z])
            leaf.add_joint(name=f"door_{side}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, sign],
                           range=[0.0, np.pi / 2], limited=True, damping=params.door_damping)
            leaf.add_geom(name=f"door_{side}_leaf", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(DOOR_HALF),
                          pos=[0.0, -sign * (DOOR_HALF[1] + 0.01), 0.0], mass=2.0, rgba=[0.6, 0.5, 0.4, 1])
            hx, hy, hz = HANDLE_LOCAL
            leaf.add_geom(name=f"door_{side}_handle", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.05, 0],
                          pos=[hx, sign * hy, hz], mass=0.1, rgba=[0.3, 0.3, 0.3, 1])
        add_pairs(scene, ["door_l_handle"], contact_geoms(scene, "lh"))
        add_pairs(scene, ["door_r_handle"], contact_geoms(scene, "rh"))

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        mj = self.mj_model
        self._leaves = np.array([mj.body("door_l").id, mj.body("door_r").id], np.int32)
        self._handle_local = jnp.array([HANDLE_LOCAL, (HANDLE_LOCAL[0], -HANDLE_LOCAL[1], HANDLE_LOCAL[2])])

    def _handles(self, data):
        """[2, 3] world positions of the (left, right) handles."""
        return data.xpos[self._leaves] + jnp.einsum("hij,hj->hi", data.xmat[self._leaves], self._handle_local)

    def _extrinsic(self, data, info):
        h = self._handles(data)
        return [h[0], h[1]]

    def _reward_terms(self, data0, data, info0, info, action):
        h = self._handles(data)
        d = jnp.stack([self._finger_dist(data, k, h[k]) for k in range(2)])
        opening = jnp.abs(h[0, 1] - h[1, 1])
        terms = {"alive": jnp.float32(2.0), "reach": -(d[0] + d[1]),
                 "open": jnp.where(jnp.all(d < self.params.near), 2.0 * opening, 0.0)}
        return terms, jnp.float32(0.0), {"handle_gap": opening}
