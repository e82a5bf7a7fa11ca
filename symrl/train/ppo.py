"""The PPO update: the actor-critic loss, epochs × minibatches, and rl_games' adaptive learning rate."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from symrl.methods.base import Batch, Method
from symrl.methods.losses import bounds_loss, clipped_value_loss, gaussian_kl
from symrl.methods.networks import normalize_value


@struct.dataclass
class LossAux:
    """Diagnostics of one minibatch (scalars)."""

    policy_loss: jax.Array
    value_loss: jax.Array
    entropy: jax.Array
    bounds_loss: jax.Array
    extra_loss: jax.Array
    """The method's extra term, weighted (`mirror`'s mirror loss; 0 for the others)."""
    kl: jax.Array
    """KL(π_θ ‖ π_old) on the original samples, before this minibatch's step."""
    clip_frac: jax.Array
    """Fraction of samples whose (joint) ratio lies outside [1 - ε, 1 + ε]."""


@struct.dataclass
class Learner:
    """What the minibatch scan carries."""

    params: Any
    opt_state: Any


def make_optimizer(learning_rate: float, max_grad_norm: float) -> optax.GradientTransformation:
    """Global-norm clip then Adam, with the learning rate injected as state so it can adapt."""

    def opt(learning_rate):
        return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(learning_rate))

    return optax.inject_hyperparams(opt)(learning_rate=learning_rate)


def adapt_learning_rate(lr, kl, desired_kl: float, lr_min: float, lr_max: float):
    """rl_games' adaptive rule: kl > 2·desired -> lr / 1.5; kl < desired / 2 -> lr · 1.5; clamped."""
    lr = jnp.where(kl > 2.0 * desired_kl, lr / 1.5, jnp.where(kl < 0.5 * desired_kl, lr * 1.5, lr))
    return jnp.clip(lr, lr_min, lr_max)


def ppo_loss(params, method: Method, config, obs_stats, value_stats, batch: Batch):
    """rl_games' actor-critic loss for one minibatch.

    loss = -J + value_coef · clipped value loss - entropy_coef · entropy + bounds_coef · bounds
    + the method's extra loss (`mirror`'s mirror loss), with J the method's per-sample objective
    (J_PPO, J_sym or J_MARL) averaged over the batch the
    method learns from (`aug` doubles it with mirrored copies). The value loss is computed in
    normalised-value units when `config.normalize_value`.

    Returns:
        (loss, LossAux)
    """
    n = batch.advantage.shape[0]
    batch = method.augment(batch)
    dist = method.policy(params, obs_stats, batch.obs)
    logp = method.log_prob(dist, batch.sample)
    objective = method.objective(logp, batch.old_logp, batch.advantage, config.clip)
    policy_loss = -jnp.mean(objective)

    value = method.value(params, obs_stats, batch.obs)
    target, old_value = batch.returns, batch.old_value
    if config.normalize_value:
        target, old_value = normalize_value(value_stats, target), normalize_value(value_stats, old_value)
    value_loss = jnp.mean(clipped_value_loss(value, old_value, target, config.clip))

    entropy = jnp.mean(jnp.sum(dist.entropy(), axis=-1))
    b_loss = jnp.mean(bounds_loss(dist.mean, config.bounds_soft))
    extra = method.extra_loss(params, obs_stats, batch)
    loss = (policy_loss + config.value_coef * value_loss - config.entropy_coef * entropy
            + config.bounds_coef * b_loss + extra)

    kl = jax.lax.stop_gradient(jnp.mean(gaussian_kl(dist.mean[:n], jnp.broadcast_to(dist.log_std, dist.mean.shape)[:n],
                                                    batch.old_mean[:n], batch.old_log_std[:n])))
    ratio = jnp.exp(jnp.sum(logp - batch.old_logp, axis=-1))
    clip_frac = jnp.mean((jnp.abs(ratio - 1.0) > config.clip).astype(jnp.float32))
    return loss, LossAux(policy_loss, value_loss, entropy, b_loss, extra, kl, clip_frac)


def sgd_update(method: Method, config, optimizer, params, opt_state, obs_stats, value_stats, batch: Batch, key,
               shard=lambda minibatches: minibatches):
    """`num_epochs` passes of `num_minibatches` minibatches over a flat batch [N].

    `shard` places an epoch's minibatches [m, size, ...] (the trainer splits `size` over devices).

    The learning rate adapts after every minibatch from that minibatch's KL (rl_games' "legacy"
    schedule) when `config.desired_kl > 0`.

    Returns:
        (params, opt_state, LossAux averaged over all minibatches, mean grad norm)
    """
    m, size = config.num_minibatches, config.minibatch_size
    grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)

    def minibatch_step(carry: Learner, mb: Batch):
        (_, aux), grads = grad_fn(carry.params, method, config, obs_stats, value_stats, mb)
        updates, opt_state = optimizer.update(grads, carry.opt_state, carry.params)
        params = optax.apply_updates(carry.params, updates)
        if config.desired_kl > 0:
            lr = adapt_learning_rate(opt_state.hyperparams["learning_rate"], aux.kl, config.desired_kl,
                                     config.lr_min, config.lr_max)
            opt_state = opt_state._replace(hyperparams={**opt_state.hyperparams, "learning_rate": lr})
        return Learner(params=params, opt_state=opt_state), (aux, optax.global_norm(grads))

    def epoch(carry: Learner, key):
        perm = jax.random.permutation(key, m * size)
        mbs = shard(jax.tree_util.tree_map(lambda x: x[perm].reshape((m, size) + x.shape[1:]), batch))
        return jax.lax.scan(minibatch_step, carry, mbs)

    learner, (aux, gnorm) = jax.lax.scan(epoch, Learner(params=params, opt_state=opt_state),
                                         jax.random.split(key, config.num_epochs))
    params, opt_state = learner.params, learner.opt_state
    return params, opt_state, jax.tree_util.tree_map(jnp.mean, aux), jnp.mean(gnorm)
