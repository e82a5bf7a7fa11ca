"""Toy tasks in pure JAX: two mirrored planar 2-link arms (`toy-reach`, `toy-reach-asym`).

Geometry. The world's symmetry plane is y = 0 (the reflection g: (x, y) -> (x, -y)). The left arm's
base is at (0, +d), the right arm's at (0, -d). Joint angles are about z, measured
counter-clockwise from +x: shoulder θ1 absolute, elbow θ2 relative to the upper link. Under g a
rotation about z reverses, θ -> -θ (F_joint = -1), and left and right swap (P_joint), exactly as
``tasks/toy-reach.toml`` says.

Exactness. ``obs(mirror_state(x)) == M_s(obs(x))`` and ``reward(mirror_state(x), M_a a) ==
reward(x, a)`` hold bitwise, not just to rounding: the right arm's forward kinematics is computed
as the mirror image of the left arm's kinematics at the mirrored angles (one batched call for both
arms), so swapping the arms feeds the same numbers through the same ops; the dynamics are
element-wise and odd; and every sum over the two arms is a single commutative addition.

Dynamics (per joint, element-wise): ``qdot' = α qdot + (1 - α) v_max clip(a, -1, 1)``,
``q' = q + dt qdot'``. Reward per step: ``-(d_l + d_r) + bonus (1[d_l < r] + 1[d_r < r]) -
c (|a_l|² + |a_r|²)``, where d is the fingertip-to-target distance.

Targets. Each target is drawn in polar coordinates about its arm's base: radius in
``[target_rmin, target_rmax] × reach``, angle ``φ`` from +x towards the outside (+y for the left
arm; the right arm's target is the mirror image of such a draw). In `toy-reach` both arms use the
same angle range, so the initial-state distribution is mirror invariant (a symmetric MDP). In
`toy-reach-asym` the ranges differ (left: behind the base, right: in front), so mirroring a state
yields a state the task never starts in; its spec uses ``mode = "asymmetric"`` (eq. 9).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
from flax import struct

from symrl.envs.base import State, SymEnv, params_from_dict


@dataclasses.dataclass(frozen=True)
class ToyReachParams:
    """Parameters of the toy reacher; defaults are overridden by the spec's ``[env]``."""

    episode_length: int = 50
    """Steps per episode (the trainer's time limit)."""
    base_offset: float = 0.6
    """d: the left base is at (0, d), the right one at (0, -d)."""
    link1: float = 0.5
    """Upper-link length."""
    link2: float = 0.5
    """Lower-link length."""
    dt: float = 0.05
    """Control period in seconds."""
    max_speed: float = 3.0
    """Joint speed (rad/s) commanded by an action of 1."""
    smoothing: float = 0.5
    """α in qdot' = α qdot + (1 - α) v_max a: first-order lag of the joint speed."""
    init_noise: float = 0.3
    """Half-width of the uniform noise on the initial joint angles (rad)."""
    target_rmin: float = 0.3
    """Smallest target radius as a fraction of the reach link1 + link2."""
    target_rmax: float = 0.9
    """Largest target radius as a fraction of the reach."""
    left_angle_min: float = 0.0
    """Left target's polar angle range (rad, from +x towards +y, about the left base)."""
    left_angle_max: float = math.pi
    right_angle_min: float = 0.0
    """Right target's angle range, measured in the mirror image (from +x towards -y)."""
    right_angle_max: float = math.pi
    success_radius: float = 0.1
    """A fingertip within this distance of its target earns the bonus."""
    success_bonus: float = 0.5
    """Reward per arm per step within `success_radius`."""
    ctrl_cost: float = 0.01
    """Weight of the squared action."""


@struct.dataclass
class ToyState:
    """Simulator state of the two arms (unbatched shapes)."""

    q: jax.Array
    """[4] joint angles: left shoulder, left elbow, right shoulder, right elbow (joint-table order)."""
    qdot: jax.Array
    """[4] joint speeds."""
    target_l: jax.Array
    """[2] left arm's target (x, y)."""
    target_r: jax.Array
    """[2] right arm's target (x, y)."""


def _reflect(p):
    """g on points: (x, y) -> (x, -y). [..., 2]."""
    return p * jnp.array([1.0, -1.0], p.dtype)


class ToyReach(SymEnv):
    """Two mirrored planar 2-link arms, each reaching its own target (symmetric MDP)."""

    spec_name = "toy-reach"

    def __init__(self, params: ToyReachParams | None = None, **overrides):
        if params is None:
            env_table = dict(self.spec.env)
            env_table.update(overrides)
            params = params_from_dict(ToyReachParams, env_table, self.spec_name)
        self.params = params

    # --- brax Env interface -----------------------------------------------------------------------

    @property
    def observation_size(self) -> int:
        return 18

    @property
    def action_size(self) -> int:
        return 4

    @property
    def episode_length(self) -> int:
        return self.params.episode_length

    def reset(self, rng: jax.Array) -> State:
        p = self.params
        # one draw for everything: each random call costs XLA compile time on CPU
        u = jax.random.uniform(rng, (8,))
        noise = p.init_noise * (2.0 * u[:4] - 1.0)
        # left arm points outward (θ1 = π/2); the right one is the mirror image of an independent draw
        home = jnp.array([math.pi / 2, 0.0, math.pi / 2, 0.0])
        q_draw = home + noise
        q = jnp.concatenate([q_draw[:2], -q_draw[2:]])
        x = ToyState(
            q=q, qdot=jnp.zeros(4),
            target_l=self._target(u[4], u[5], p.left_angle_min, p.left_angle_max),
            target_r=_reflect(self._target(u[6], u[7], p.right_angle_min, p.right_angle_max)),
        )
        _, metrics = self._reward(x, jnp.zeros(4))
        return State(pipeline_state=x, obs=self._obs(x), reward=jnp.zeros(()), done=jnp.zeros(()), metrics=metrics)

    def step(self, state: State, action: jax.Array) -> State:
        p = self.params
        x: ToyState = state.pipeline_state
        a = jnp.clip(action, -1.0, 1.0)
        qdot = p.smoothing * x.qdot + (1.0 - p.smoothing) * p.max_speed * a
        x = x.replace(q=x.q + p.dt * qdot, qdot=qdot)
        reward, metrics = self._reward(x, a)
        # keep keys that wrappers added (brax's EvalWrapper stores 'reward' there), as brax envs do
        return state.replace(pipeline_state=x, obs=self._obs(x), reward=reward, done=jnp.zeros(()),
                             metrics={**state.metrics, **metrics})

    # --- symmetry ---------------------------------------------------------------------------------

    def mirror_state(self, state: State) -> State:
        """g·x: swap the arms and reverse every angle; reflect and swap the targets."""
        x: ToyState = state.pipeline_state
        swap = jnp.array([2, 3, 0, 1])
        m = ToyState(q=-x.q[swap], qdot=-x.qdot[swap], target_l=_reflect(x.target_r), target_r=_reflect(x.target_l))
        return state.replace(pipeline_state=m, obs=self._obs(m))

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.params.dt

    def render_frames(self, states: ToyState, width: int = 480, height: int = 320) -> list:
        """RGB images [height, width, 3] uint8 of recorded states (a ToyState with a leading time
        axis, `symrl.policy.evaluate`): the links in grey (left arm blue-grey), the targets as
        rings (left green, right red), seen from above with +x up and +y to the left."""
        import numpy as np

        p = self.params
        reach = p.link1 + p.link2
        # one scale for both axes: the arms' whole reach (x in [-reach, reach], y in [-(d + reach), d + reach])
        scale = min(width / (2.1 * (p.base_offset + reach)), height / (2.1 * reach))  # pixels per metre
        yy, xx = np.mgrid[0:height, 0:width]
        wx = ((height - 1) / 2 - yy) / scale  # image row -> world x (up)
        wy = ((width - 1) / 2 - xx) / scale  # image column -> world y (left)
        half = 1.0 / scale * min(width, height) / 2
        thick = 0.02 * half

        def seg_dist(a, b):
            ab, ap = b - a, np.stack([wx - a[0], wy - a[1]], -1)
            t = np.clip((ap @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
            return np.linalg.norm(ap - t[..., None] * ab, axis=-1)

        frames = []
        for t in range(np.shape(states.q)[0]):
            x = jax.tree_util.tree_map(lambda v: jnp.asarray(v[t]), states)
            img = np.full((height, width, 3), 255, np.uint8)
            q = np.asarray(x.q)
            tips = self.fingertips(x)
            for side, (target, colour) in enumerate(((x.target_l, (40, 160, 60)), (x.target_r, (200, 50, 50)))):
                base = np.array([0.0, p.base_offset if side == 0 else -p.base_offset])
                shoulder = q[2 * side]  # absolute, counter-clockwise from +x, for both arms
                elbow = base + p.link1 * np.array([np.cos(shoulder), np.sin(shoulder)])
                tip = np.asarray(tips[side])
                arm = (90, 100, 140) if side == 0 else (110, 110, 110)
                img[(seg_dist(base, elbow) < thick) | (seg_dist(elbow, tip) < thick)] = arm
                ring = np.abs(np.hypot(wx - float(target[0]), wy - float(target[1])) - p.success_radius) < thick / 2
                img[ring] = colour
            frames.append(img)
        return frames

    # --- kinematics, observation, reward ----------------------------------------------------------

    def fingertips(self, x: ToyState):
        """(tip_l [2], tip_r [2]). The right tip is g applied to the left arm's kinematics at the
        mirrored right angles; both arms go through one batched call (see the module docstring)."""
        p = self.params
        angles = jnp.stack([x.q[:2], -x.q[2:]])  # [2 arms, 2 joints], both in left-arm coordinates
        a1, a12 = angles[:, 0], angles[:, 0] + angles[:, 1]
        tips = jnp.stack([p.link1 * jnp.cos(a1) + p.link2 * jnp.cos(a12),
                          p.base_offset + p.link1 * jnp.sin(a1) + p.link2 * jnp.sin(a12)], axis=-1)
        return tips[0], _reflect(tips[1])

    def _obs(self, x: ToyState):
        tip_l, tip_r = self.fingertips(x)
        onehot = jnp.array([1.0, 0.0])  # §2.5 side one-hot, appended by the env
        return jnp.concatenate([x.q, x.qdot, x.target_l, x.target_r, tip_l, tip_r, onehot])

    def _reward(self, x: ToyState, a):
        p = self.params
        tip_l, tip_r = self.fingertips(x)
        d_l = jnp.sqrt(jnp.sum(jnp.square(tip_l - x.target_l)))
        d_r = jnp.sqrt(jnp.sum(jnp.square(tip_r - x.target_r)))
        ok_l = (d_l < p.success_radius).astype(jnp.float32)
        ok_r = (d_r < p.success_radius).astype(jnp.float32)
        ctrl = (a[0] ** 2 + a[1] ** 2) + (a[2] ** 2 + a[3] ** 2)
        reward = -(d_l + d_r) + p.success_bonus * (ok_l + ok_r) - p.ctrl_cost * ctrl
        metrics = {"distance": 0.5 * (d_l + d_r), "success": 0.5 * (ok_l + ok_r)}
        return reward, metrics

    def _target(self, u_radius, u_angle, angle_min, angle_max):
        """A target about the left base (left-arm coordinates) from two uniforms in [0, 1). [2]."""
        p = self.params
        reach = p.link1 + p.link2
        radius = reach * (p.target_rmin + (p.target_rmax - p.target_rmin) * u_radius)
        phi = angle_min + (angle_max - angle_min) * u_angle
        return jnp.stack([radius * jnp.cos(phi), p.base_offset + radius * jnp.sin(phi)])

    # --- a scripted reference controller (tests, benchmarks) --------------------------------------

    def scripted_action(self, state: State, gain: float = 2.0):
        """Analytic 2-link IK for each arm plus a proportional joint command: a reference for what
        a good policy earns. [4]."""
        p = self.params
        x: ToyState = state.pipeline_state

        def ik(target, q):  # left-arm coordinates
            v = target - jnp.array([0.0, p.base_offset])
            r2 = jnp.sum(v ** 2)
            c2 = jnp.clip((r2 - p.link1 ** 2 - p.link2 ** 2) / (2 * p.link1 * p.link2), -1.0, 1.0)
            # pick the elbow branch nearer the current elbow angle
            t2 = jnp.where(q[1] >= 0, 1.0, -1.0) * jnp.arccos(c2)
            t1 = jnp.arctan2(v[1], v[0]) - jnp.arctan2(p.link2 * jnp.sin(t2), p.link1 + p.link2 * jnp.cos(t2))
            t1 = q[0] + jnp.mod(t1 - q[0] + math.pi, 2 * math.pi) - math.pi  # nearest equivalent angle
            return jnp.stack([t1, t2])

        goal_l = ik(x.target_l, x.q[:2])
        goal_r = -ik(_reflect(x.target_r), -x.q[2:])
        goal = jnp.concatenate([goal_l, goal_r])
        return jnp.clip(gain * (goal - x.q), -1.0, 1.0)


class ToyReachAsym(ToyReach):
    """The same arms with asymmetric target regions (its spec: ``mode = "asymmetric"``, eq. 9)."""

    spec_name = "toy-reach-asym"
