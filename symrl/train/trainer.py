"""`make_train`: one jit-compiled training iteration, and the pure `train(key)` built from it."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from symrl.envs.base import REWARD_PREFIX, Env
from symrl.methods import Method, group_operators, make_method
from symrl.methods.base import Batch
from symrl.methods.networks import (denormalize_value, init_obs_stats, init_value_stats, update_obs_stats,
                                    update_value_stats)
from symrl.symmetry import SpecError
from symrl.train.config import TrainConfig
from symrl.train.gae import compute_gae
from symrl.train.ppo import LossAux, make_optimizer, sgd_update
from symrl.train.rollout import EnvCarry, evaluate, reset_envs, rollout
from symrl.train.sharding import check_divisible, make_mesh, replicate, split


@struct.dataclass
class TrainState:
    """Everything one seed's training carries from iteration to iteration (checkpointed whole)."""

    params: Any
    """The method's network parameters."""
    opt_state: Any
    """optax state (Adam moments and the injected, adaptive learning rate)."""
    obs_stats: Any
    """brax running statistics of the observations."""
    value_stats: Any
    """brax running statistics of the value targets."""
    env: EnvCarry
    """The vmapped environments, mid-episode."""
    key: jax.Array
    """PRNG key (raw uint32[2]) for the next iteration."""
    iteration: jax.Array
    """int32: iterations completed."""


@struct.dataclass
class Metrics:
    """Per-iteration scalars (per seed). The loss diagnostics are the minibatch average of
    `LossAux`, nested under `loss` and also readable as ``metrics.policy_loss`` etc.; `scalars`
    flattens them into the logged columns."""

    episode_return: jax.Array
    """Mean over envs of the return of each env's last completed episode (NaN before any)."""
    episodes: jax.Array
    """Episodes completed during this iteration."""
    reward: jax.Array
    """Mean per-step reward in this iteration's rollout."""
    loss: LossAux
    """The loss terms and diagnostics (`symrl.train.ppo.LossAux`), averaged over all minibatches."""
    grad_norm: jax.Array
    learning_rate: jax.Array
    """Learning rate after this iteration's adaptation."""
    value_mean: jax.Array
    """Mean critic value (unnormalised) over the rollout."""
    nan_resets: jax.Array
    """Envs reset because their state became non-finite in this iteration."""
    reward_terms: dict[str, jax.Array]
    """{term: mean per-step value in this iteration's rollout} of the env's named reward terms,
    logged as ``reward/<term>`` (empty for an env without them); they add up to `reward`."""
    symmetry_error: jax.Array
    """Mean ‖μ(M_s s) − M_a μ(s)‖₂ over the rollout's last observation of each env, for the policy that
    collected it (`Method.symmetry_error`; over a group, its mean over the non-identity elements): ~0 for
    sym, marl and emlp, learnt for the others."""

    def __getattr__(self, name):  # metrics.policy_loss, ... : the fields of `loss`
        if name in _LOSS_FIELDS:
            return getattr(self.loss, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def scalars(self) -> dict[str, Any]:
        """{column: value}: the logged columns (metrics.csv, TensorBoard) in the order of the
        declarations, `loss`'s fields inlined after ``reward``, the reward terms as ``reward/<term>``."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if dataclasses.is_dataclass(v):
                out.update({g.name: getattr(v, g.name) for g in dataclasses.fields(v)})
            elif f.name == "reward_terms":
                out.update({REWARD_PREFIX + k: x for k, x in v.items()})
            else:
                out[f.name] = v
        return out


_LOSS_FIELDS = frozenset(f.name for f in dataclasses.fields(LossAux))


class Trainer:
    """What `make_train` returns: a callable ``train(key) -> (TrainState, Metrics[iterations])``.

    The pieces, for an outer loop that logs and checkpoints between iterations:
    - `init(key) -> TrainState`, `step(state) -> (state, Metrics)`: one seed, `step` jitted.
    - `init_seeds(keys[N])`, `step_seeds(states)`: N seeds vmapped over a leading axis, one compile.
    - `evaluate(state, key) -> (mean return, mean length)` and `evaluate_seeds`: deterministic
      episodes with the policy mean.

    The envs, the rollout and the minibatches are split over `config.devices` devices
    (symrl.train.sharding), those of every process in a multi-process run; with one device the
    annotations do nothing. The metrics and evaluation results are replicated.
    """

    def __init__(self, config: TrainConfig, env: Env, spec, method: Method):
        self.config, self.env, self.spec, self.method = config, env, spec, method
        self.ops = method.ops
        self.mesh = make_mesh(config.devices)
        check_divisible(config.num_envs, config.minibatch_size, self.mesh.size)
        self.optimizer = make_optimizer(config.learning_rate, config.max_grad_norm)
        self.episode_length = int(getattr(env, "episode_length", 1000))
        self.init = jax.jit(self._init)
        self.step = jax.jit(self._step)
        self.init_seeds = jax.jit(jax.vmap(self._init))
        self.step_seeds = jax.jit(jax.vmap(self._step))
        self.evaluate = jax.jit(self._evaluate)
        self.evaluate_seeds = jax.jit(jax.vmap(self._evaluate, in_axes=(0, None)))
        self._train = jax.jit(self._train_impl)

    @property
    def env_steps_per_iteration(self) -> int:
        return self.config.batch_size

    def __call__(self, key):
        """Pure: all `config.iterations` iterations in one `lax.scan`."""
        return self._train(key)

    def _train_impl(self, key):
        return jax.lax.scan(lambda s, _: self._step(s), self._init(key), None, length=self.config.iterations)

    def _init(self, key) -> TrainState:
        k_params, k_env, k_next = jax.random.split(key, 3)
        params = self.method.init(k_params)
        return TrainState(
            params=params, opt_state=self.optimizer.init(params), obs_stats=init_obs_stats(self.ops.obs_dim),
            value_stats=init_value_stats(), env=split(reset_envs(self.env, k_env, self.config.num_envs), self.mesh),
            key=k_next, iteration=jnp.zeros((), jnp.int32),
        )

    def _value(self, state: TrainState, obs):
        v = self.method.value(state.params, state.obs_stats, obs)
        return denormalize_value(state.value_stats, v) if self.config.normalize_value else v

    def _step(self, state: TrainState) -> tuple[TrainState, Metrics]:
        cfg, method = self.config, self.method
        key, k_roll, k_sgd = jax.random.split(state.key, 3)
        # the named scopes label the parts in a profile (bench/profile_iteration.py); they change nothing
        with jax.named_scope("rollout"):
            env, tr = rollout(self.env, method, state.params, state.obs_stats, state.env, k_roll, cfg.unroll_length,
                              self.episode_length)
        env, tr = split(env, self.mesh), split(tr, self.mesh, axis=1)

        with jax.named_scope("gae"):
            values, next_values = self._value(state, tr.obs), self._value(state, tr.step.next_obs)
            adv, returns = compute_gae(tr.step.reward, values, next_values, tr.step.terminal, tr.step.done, cfg.gamma,
                                       cfg.gae_lambda)
            if cfg.normalize_advantage:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            value_stats = update_value_stats(state.value_stats, returns) if cfg.normalize_value else state.value_stats

        # [T, B, ...] -> [B*T, ...], env-major, so that each device's envs stay a contiguous block
        flat = lambda x: jnp.swapaxes(x, 0, 1).reshape((-1,) + x.shape[2:])
        batch = split(Batch(obs=flat(tr.obs), sample=flat(tr.sample), old_logp=flat(tr.logp), old_mean=flat(tr.mean),
                            old_log_std=flat(tr.log_std), advantage=flat(adv), returns=flat(returns),
                            old_value=flat(values)), self.mesh)
        with jax.named_scope("update"):
            params, opt_state, aux, gnorm = sgd_update(method, cfg, self.optimizer, state.params, state.opt_state,
                                                       state.obs_stats, value_stats, batch, k_sgd,
                                                       shard=lambda mb: split(mb, self.mesh, axis=1))
        params, opt_state = replicate((params, opt_state), self.mesh)
        # The normaliser is updated after the SGD so that one iteration's rollout and SGD see the
        # same statistics (the first epoch's ratio is exactly 1).
        obs_stats = state.obs_stats
        if cfg.normalize_obs:
            with jax.named_scope("obs_stats"):
                obs_stats = update_obs_stats(obs_stats, tr.obs, self.ops if method.symmetric_stats else None)

        obs_stats, value_stats = replicate((obs_stats, value_stats), self.mesh)
        new_state = TrainState(params=params, opt_state=opt_state, obs_stats=obs_stats, value_stats=value_stats,
                               env=env, key=key, iteration=state.iteration + 1)
        # on the last step's [B] states (1/T of the rollout's cost); the barrier keeps XLA from fusing it with (or
        # sharing subexpressions of) the critic's pass over the same observations: the old columns keep their bits
        with jax.named_scope("symmetry_error"):
            inputs = jax.lax.optimization_barrier((state.params, state.obs_stats, tr.obs[-1]))
            sym_error = method.symmetry_error(*inputs)
        metrics = Metrics(
            episode_return=jnp.nanmean(env.last_return), episodes=jnp.sum(tr.step.done),
            reward=jnp.mean(tr.step.reward), loss=aux, grad_norm=gnorm,
            learning_rate=opt_state.hyperparams["learning_rate"], value_mean=jnp.mean(values),
            nan_resets=jnp.sum(tr.step.nonfinite),
            reward_terms={k: jnp.mean(v) for k, v in tr.step.reward_terms.items()}, symmetry_error=sym_error,
        )
        # held whole by every device, so that every process reads the same scalars without a gather
        return new_state, replicate(metrics, self.mesh)

    def _evaluate(self, state: TrainState, key):
        return replicate(evaluate(self.env, self.method, state.params, state.obs_stats, key, self.config.eval_envs,
                                  self.episode_length), self.mesh)


def make_train(config: TrainConfig, env: Env, spec=None) -> Trainer:
    """Build the trainer of `config.method` for `env`.

    Args:
        config: the hyper-parameters (`TrainConfig.from_spec(spec)` for a task's defaults).
        env: a brax-compatible environment (`symrl.envs.load(name)`).
        spec: the task's `Spec` (default: ``env.spec``); its operators define the symmetry: those of its
            whole group, or of the subgroup of the generators `config.group` names
            (`symrl.methods.group_operators`).

    Returns:
        a `Trainer`: call it as ``train(key)`` for the pure, fully-jitted run.

    Raises:
        SpecError: the spec's observation or action size is not the env's, or `config.group` names a
            generator the spec does not have (one line naming the file).
    """
    spec = env.spec if spec is None else spec
    ops = group_operators(spec, config.group)
    if env.observation_size != ops.obs_dim or env.action_size != ops.act_dim:
        raise SpecError(spec.path, "obs", f"the spec has {ops.obs_dim} observation and {ops.act_dim} action entries, "
                                          f"the env {env.observation_size} and {env.action_size}")
    method = make_method(config.method, ops, actor_hidden=config.actor_hidden, critic_hidden=config.critic_hidden,
                         activation=config.activation, init_log_std=config.init_log_std, obs_clip=config.obs_clip,
                         mirror_coef=config.mirror_coef, fuse_mirror=config.fuse_mirror)
    return Trainer(config, env, spec, method)
