"""A MuJoCo Playground environment as a symrl task: Playground's env with a symrl spec.

MuJoCo Playground (the ``playground`` package, module ``mujoco_playground``) has its own env API,
``MjxEnv``: ``reset(rng)`` and ``step(state, action)`` on a ``State(data, obs, reward, done,
metrics, info)``. `PlaygroundTask` wraps one, so that symrl's trainer, audit and comparisons run on
it with the symmetry a spec describes:

- the action follows the spec's joint table (each row names an actuator); it is placed into
  Playground's actuator order before Playground's ``step``;
- the observation is Playground's, with the §2.5 side one-hot appended where the spec asks;
- the state mirror (`mirror_state`, which ``symrl audit`` checks the spec against) is derived from
  the model's kinematics (`symrl.envs.mirror.DataMirror`), and the mirrored observation is
  recomputed by Playground's own observation function;
- Playground's metrics are kept under ``playground/<name>`` (they are not symrl's additive reward
  terms).

Playground's default MJX implementation for its suite is ``warp`` (GPU); the wrapper asks for
``impl="jax"``, which runs on every backend. A task of your own::

    from symrl.envs import register
    from symrl.interop.playground import PlaygroundTask

    class MyCheetah(PlaygroundTask):
        spec_name = "my-cheetah"
        spec_path = "my-cheetah.toml"
        playground_name = "CheetahRun"

    register("my-cheetah", MyCheetah)

Shipped: ``playground-humanoid-run`` (Playground's ``HumanoidRun``, spec
``tasks/playground-humanoid-run.toml``).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from symrl.envs.base import State
from symrl.envs.mjx_env import MjxSpecEnv

METRIC_PREFIX = "playground/"


@dataclasses.dataclass(frozen=True)
class PlaygroundParams:
    """Parameters of a wrapped Playground env (the spec's ``[env]`` and overrides)."""

    episode_length: int = 1000
    """Steps before the trainer truncates an episode (Playground's suite uses 1000)."""
    impl: str = "jax"
    """MJX implementation passed to Playground (``jax`` runs everywhere; ``warp`` needs a GPU)."""


class PlaygroundTask(MjxSpecEnv):
    """A Playground env (`playground_name`) under the spec `spec_name` (see the module docstring)."""

    playground_name: ClassVar[str]
    """The env's name in ``mujoco_playground.registry``."""

    def __init__(self, **overrides):
        from mujoco_playground import registry

        from symrl.envs.base import params_from_dict
        from symrl.envs.mjx_env import register_flax_serialization

        self.params = params_from_dict(PlaygroundParams, {**self.spec.env, **overrides}, self.spec_name)
        self.playground = registry.load(self.playground_name, config_overrides={"impl": self.params.impl})
        mj = self.playground.mj_model
        # checkpoints hold the envs mid-episode: their mjx.Data must serialise
        register_flax_serialization(jax.eval_shape(self.playground.reset, jax.random.PRNGKey(0)).data)
        self._bind_model(mj)
        if sorted(self._aid.tolist()) != list(range(mj.nu)):
            raise ValueError(f"{self.spec.path}: the joint table must name each of the model's {mj.nu} actuators once")
        extra = 2 if self.spec.side_onehot else 0
        if self.playground.observation_size + extra != self.spec.obs_dim:
            raise ValueError(f"{self.spec.path}: the spec's blocks hold {self.spec.obs_dim} entries, "
                             f"{self.playground_name}'s observation {self.playground.observation_size}"
                             + (" + the one-hot 2" if extra else ""))

    # --- brax's Env interface ----------------------------------------------------------------------

    @property
    def dt(self) -> float:
        return float(self.playground.dt)

    def reset(self, rng: jax.Array) -> State:
        return self._wrap(self.playground.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        ctrl = jnp.zeros(self.mj_model.nu).at[self._aid].set(action)
        return self._wrap(self.playground.step(self._unwrap(state), ctrl))

    # --- symmetry ----------------------------------------------------------------------------------

    def mirror_state(self, state: State) -> State:
        """g·x: the MJX data reflected across y = 0 (`DataMirror`, after-step convention), the
        observation recomputed by Playground's observation function; reward, done, metrics and
        info (the env's random key) stay."""
        data = self.mirror_tables(state.pipeline_state)
        return state.replace(pipeline_state=data, obs=self._obs(self.playground._get_obs(data, dict(state.info))))

    # --- the wrapping ------------------------------------------------------------------------------

    def _obs(self, obs):
        return jnp.concatenate([obs, jnp.array([1.0, 0.0])]) if self.spec.side_onehot else obs

    def _wrap(self, s) -> State:
        metrics = {METRIC_PREFIX + k: v for k, v in s.metrics.items()}
        return State(pipeline_state=s.data, obs=self._obs(s.obs), reward=s.reward, done=s.done, metrics=metrics,
                     info=dict(s.info))

    def _unwrap(self, state: State):
        from mujoco_playground._src.mjx_env import State as PgState

        metrics = {k[len(METRIC_PREFIX):]: v for k, v in state.metrics.items() if k.startswith(METRIC_PREFIX)}
        n = self.playground.observation_size
        return PgState(data=state.pipeline_state, obs=state.obs[..., :n], reward=state.reward, done=state.done,
                       metrics=metrics, info=dict(state.info))


class PlaygroundHumanoidRun(PlaygroundTask):
    """``playground-humanoid-run``: MuJoCo Playground's ``HumanoidRun`` (its dm_control-suite
    humanoid, reward: move at 10 m/s while standing upright, small controls)."""

    spec_name = "playground-humanoid-run"
    playground_name = "HumanoidRun"
