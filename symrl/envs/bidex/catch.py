"""The catch tasks: ``bidex-catch-underarm`` (asymmetric; Table 37), ``bidex-two-catch-underarm``
(symmetric; Table 27) and ``bidex-catch-abreast`` (asymmetric; Table 37): balls thrown between the
hands."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from symrl.envs.bidex.base import BidexEnv, BidexParams
from symrl.envs.bidex.model import GRASP_REACH, add_pairs, contact_geoms
from symrl.envs.mirror import _quat_mul

BALL_RADIUS = 0.03


@dataclasses.dataclass(frozen=True)
class CatchParams(BidexParams):
    episode_length: int = 75
    """Bi-DexHands' episodeLength for the catch tasks: 1.25 s at 60 Hz."""
    base_y: float = 0.60
    """The palms' grasp points 0.53 m apart (Bi-DexHands: the balls start 0.39 m apart)."""
    base_force: float = 10.0
    """Bi-DexHands' catch tasks move the bases 5x less than the lift (transition_scale 0.05 vs 0.25)."""
    base_torque: float = 2.0
    reset_noise: float = 0.05
    """Hinge angles at reset ~ U[-r, r] [rad] (Bi-DexHands: 0.2 of each joint's range)."""
    ball_noise: float = 0.01
    """Ball start position noise ~ U[-r, r]^3 [m] (Bi-DexHands' resetPositionNoise)."""
    ball_mass: float = 0.057
    """A 3 cm ball of density 500 kg/m^3 (Bi-DexHands' object density)."""
    dist_scale: float = 50.0
    """Reward per ball exp(-0.2 (dist_scale d + rotation distance)) (Bi-DexHands' distRewardScale)."""
    fall_z: float = 0.15
    """The episode ends when a ball drops this far [m] below the hand bases (Bi-DexHands: 0.3 below the
    hands' start)."""


def _rot_dist(q, g):
    """Rotation angle between unit quaternions q and g (Bi-DexHands' 2 asin |vec(q conj(g))|)."""
    d = _quat_mul(q, g * jnp.array([1.0, -1.0, -1.0, -1.0]))
    return 2.0 * jnp.arcsin(jnp.minimum(jnp.linalg.norm(d[1:]), 1.0))


def _random_rotation(key):
    """Bi-DexHands' ``randomize_rotation``: R_x(pi u0) R_y(pi u1), u ~ U[-1, 1]^2. Its mirror image
    R_x(-pi u0) R_y(pi u1) has the same law."""
    u = jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0) * jnp.pi / 2
    qx = jnp.array([jnp.cos(u[0]), jnp.sin(u[0]), 0.0, 0.0])
    qy = jnp.array([jnp.cos(u[1]), 0.0, jnp.sin(u[1]), 0.0])
    return _quat_mul(qx, qy)


class _Catch(BidexEnv):
    """Balls start above palms and must reach goals above the other palms (`BALLS`: which ball
    starts at which hand, ``+1`` left, ``-1`` right); the goal of a ball starting at one hand is
    where a ball starts at the other, with a random orientation (one draw for all balls), as
    Bi-DexHands' catch tasks. Pairs: each ball with both hands' contact geoms (`contact_geoms`);
    no table (a dropped ball ends the episode).

    Reward: sum over balls of exp(-0.2 (dist_scale |goal - ball| + rotation distance)); ends when a
    ball falls ``fall_z`` below the hand bases.
    """

    params_cls = CatchParams
    BALLS: tuple = ()

    @classmethod
    def _ball_start(cls, params, side: float) -> np.ndarray:
        """Above the palm's grasp point of the hand on `side` (+1 left, -1 right; 0: on y = 0)."""
        z = params.base_z + 0.045 + 0.01 + BALL_RADIUS
        if params.layout == "abreast-up":
            return np.array([params.base_x - GRASP_REACH, side * params.base_y, z])
        return np.array([0.0, side * (params.base_y - GRASP_REACH), z])

    @classmethod
    def _add_objects(cls, scene, params):
        hands = contact_geoms(scene, "lh") + contact_geoms(scene, "rh")
        for k, side in enumerate(cls.BALLS):
            # in the model, a lone ball sits at y = 0 so that it is its own mirror image; resets place it
            at = cls._ball_start(params, side if len(cls.BALLS) > 1 else 0.0)
            ball = scene.worldbody.add_body(name=f"ball{k}", pos=at, mass=params.ball_mass,
                                            inertia=[0.4 * params.ball_mass * BALL_RADIUS ** 2] * 3)
            ball.add_freejoint(name=f"ball{k}")
            ball.add_geom(name=f"ball{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS, 0, 0],
                          rgba=[0.9, 0.5, 0.4, 1] if k == 0 else [0.4, 0.6, 0.9, 1])
            add_pairs(scene, [f"ball{k}"], hands)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self._starts = jnp.asarray(np.stack([self._ball_start(self.params, s) for s in self.BALLS]), jnp.float32)
        self._goals = jnp.asarray(np.stack([self._ball_start(self.params, -s) for s in self.BALLS]), jnp.float32)

    def _reset_task(self, rng, data, info):
        n = self.params.ball_noise
        k_p, k_r, k_g = jax.random.split(rng, 3)
        pos = self._starts + jax.random.uniform(k_p, (3,), minval=-n, maxval=n)  # one draw for all balls
        quat = _random_rotation(k_r)
        qpos = data.qpos
        for k in range(len(self.BALLS)):
            a = int(self.mj_model.joint(f"ball{k}").qposadr[0])
            qpos = qpos.at[a:a + 3].set(pos[k]).at[a + 3:a + 7].set(quat)
        return data.replace(qpos=qpos), {**info, "goal_quat": _random_rotation(k_g)}

    def _mirror_info(self, info):
        return {**info, "goal_quat": info["goal_quat"] * jnp.array([1.0, -1.0, 1.0, -1.0])}

    def _ball_obs(self, data, info, k: int) -> list:
        pos, quat, v, w = self._free(data, f"ball{k}")
        g = info["goal_quat"]
        return [pos, quat, v, 0.2 * w, self._goals[k], g, _quat_mul(quat, g * jnp.array([1.0, -1.0, -1.0, -1.0]))]

    def _reward_terms(self, data0, data, info0, info, action):
        p = self.params
        terms, dists, fell = {}, [], []
        for k in range(len(self.BALLS)):
            pos, quat, _, _ = self._free(data, f"ball{k}")
            d = jnp.linalg.norm(self._goals[k] - pos)
            terms[f"ball{k}"] = jnp.exp(-0.2 * (p.dist_scale * d + _rot_dist(quat, info["goal_quat"])))
            dists.append(d)
            fell.append(pos[2] < p.base_z - p.fall_z)
        done = jnp.any(jnp.stack(fell)).astype(jnp.float32)
        return terms, done, {f"goal_dist{k}": d for k, d in enumerate(dists)}


class CatchUnderarm(_Catch):
    """``bidex-catch-underarm`` (asymmetric, eq. 9): the left hand throws a ball to the right hand.

    Extrinsic observation (Table 37): ball position, quaternion, linear velocity, 0.2 x angular
    velocity, goal position, goal quaternion, goal quaternion relative to the ball's
    (q_ball conj(q_goal)). The mirror image (the ball in the right hand, the goal at the left)
    is a different task: only eq. 9's flips apply.
    """

    spec_name = "bidex-catch-underarm"
    BALLS = (1.0,)

    def _extrinsic(self, data, info):
        return self._ball_obs(data, info, 0)


class TwoCatchUnderarm(_Catch):
    """``bidex-two-catch-underarm`` (symmetric, eq. 8): each hand holds a ball; they swap them.

    Extrinsic observation (Table 27): per ball, left (ball0) then right (ball1), the blocks of
    `CatchUnderarm` (7 blocks, 24 entries).
    """

    spec_name = "bidex-two-catch-underarm"
    BALLS = (1.0, -1.0)

    def _extrinsic(self, data, info):
        return self._ball_obs(data, info, 0) + self._ball_obs(data, info, 1)


@dataclasses.dataclass(frozen=True)
class CatchAbreastParams(CatchParams):
    layout: str = "abreast-up"
    base_y: float = 0.25
    """The palms' grasp points 0.5 m apart, side by side (Bi-DexHands places the hands about as far)."""


class CatchAbreast(CatchUnderarm):
    """``bidex-catch-abreast`` (asymmetric, eq. 9): as `CatchUnderarm`, with the hands side by side,
    palms up, fingers pointing along -x (layout "abreast-up"): the left hand throws the ball sideways
    to the right hand. Extrinsic observation: Table 37, as for Catch Underarm.
    """

    spec_name = "bidex-catch-abreast"
    params_cls = CatchAbreastParams
