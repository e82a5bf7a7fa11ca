"""Rollouts: `lax.scan` over vmapped environments with time limits, auto-reset and a NaN guard."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from symrl.envs.base import Env, State, reward_terms
from symrl.methods.base import Method


@struct.dataclass
class EnvCarry:
    """Batched env state carried between steps and iterations. B = num_envs."""

    state: State
    """brax State with leading axis [B]."""
    t: jax.Array
    """[B] int32 steps taken in the current episode."""
    ep_return: jax.Array
    """[B] undiscounted return of the current episode so far."""
    last_return: jax.Array
    """[B] return of the last completed episode (NaN until one completes)."""


@struct.dataclass
class StepResult:
    """What one `env_step` of B envs produced (before the auto-reset replaced ended episodes).
    Shapes are [B]; inside a `Transition` they gain the leading time axis, [T, B]."""

    reward: jax.Array
    """[B] (0 where non-finite)"""
    terminal: jax.Array
    """[B] bool: s' is absorbing (env termination, or a non-finite state)."""
    done: jax.Array
    """[B] bool: the episode ended (terminal or time limit); the env was reset."""
    next_obs: jax.Array
    """[B, obs_dim] observation reached, before any reset (zeros where non-finite)."""
    nonfinite: jax.Array
    """[B] bool: the env state became non-finite and was reset."""
    episode_return: jax.Array
    """[B] return of the episode that ended (0 where not done)."""
    reward_terms: dict[str, jax.Array]
    """{term: [B]} the env's named reward terms (``State.metrics["reward/<term>"]``; 0 where non-finite;
    empty for an env without them), whose sum is `reward`."""


@struct.dataclass
class Transition:
    """One rollout, time-major: T = unroll_length, B = num_envs, D = the method's sample size."""

    obs: jax.Array
    """[T, B, obs_dim]"""
    sample: jax.Array
    """[T, B, D] what the policy drew."""
    logp: jax.Array
    """[T, B, K] log-prob parts of the sample."""
    mean: jax.Array
    """[T, B, D] policy mean."""
    log_std: jax.Array
    """[T, B, D] policy log-std."""
    step: StepResult
    """What the envs did with it, each field [T, B, ...] (reward, terminal, done, next_obs, ...)."""


@struct.dataclass
class EvalCarry:
    state: State
    alive: jax.Array
    """[B] 1 until the episode ends."""
    ret: jax.Array
    """[B] return so far."""
    length: jax.Array
    """[B] steps so far."""


def _finite(state: State):
    """[B] bool: every float leaf of each env's state is finite."""
    ok = None
    for leaf in jax.tree_util.tree_leaves(state):
        if not jnp.issubdtype(leaf.dtype, jnp.floating):
            continue
        leaf_ok = jnp.isfinite(leaf).reshape(leaf.shape[0], -1).all(axis=-1) if leaf.ndim else jnp.isfinite(leaf)
        ok = leaf_ok if ok is None else ok & leaf_ok
    return ok


def _where(mask, a, b):
    """Select per env between two batched pytrees. mask: [B]."""
    return jax.tree_util.tree_map(lambda x, y: jnp.where(mask.reshape(mask.shape + (1,) * (x.ndim - 1)), x, y), a, b)


def reset_envs(env: Env, key, num_envs: int) -> EnvCarry:
    state = jax.vmap(env.reset)(jax.random.split(key, num_envs))
    zeros = jnp.zeros((num_envs,), jnp.float32)
    return EnvCarry(state=state, t=jnp.zeros((num_envs,), jnp.int32), ep_return=zeros,
                    last_return=jnp.full((num_envs,), jnp.nan, jnp.float32))


def env_step(env: Env, carry: EnvCarry, action, key, episode_length: int):
    """Step every env; episodes that end (terminal, time limit or non-finite) restart from a fresh
    reset.

    Resets are drawn fresh for every ended episode (not replayed from a stored first state, as brax's
    AutoResetWrapper does), so the initial-state distribution stays the task's. The reset is
    computed for every env each step and selected where needed: cheap for the toy tasks; an MJX
    task whose reset is costly may want a pool of pre-drawn resets instead.

    Returns:
        (EnvCarry, StepResult)
    """
    b = carry.t.shape[0]
    with jax.named_scope("env_step"):
        nxt = jax.vmap(env.step)(carry.state, action)
    nonfinite = ~_finite(nxt)
    reward = jnp.where(nonfinite, 0.0, nxt.reward)
    terminal = (nxt.done > 0.5) | nonfinite
    t = carry.t + 1
    done = terminal | (t >= episode_length)
    next_obs = jnp.where(nonfinite[:, None], 0.0, nxt.obs)
    ep_return = carry.ep_return + reward
    with jax.named_scope("reset"):
        fresh = jax.vmap(env.reset)(jax.random.split(key, b))
    # the stored done flag means "episode ended"; the state fed back is the fresh one where done
    state = _where(done, fresh, nxt.replace(reward=reward, done=jnp.zeros_like(nxt.done)))
    carry = EnvCarry(
        state=state, t=jnp.where(done, 0, t), ep_return=jnp.where(done, 0.0, ep_return),
        last_return=jnp.where(done, ep_return, carry.last_return),
    )
    terms = {k: jnp.where(nonfinite, 0.0, v) for k, v in reward_terms(nxt.metrics).items()}
    return carry, StepResult(reward=reward, terminal=terminal, done=done, next_obs=next_obs, nonfinite=nonfinite,
                             episode_return=jnp.where(done, ep_return, 0.0), reward_terms=terms)


def rollout(env: Env, method: Method, params, obs_stats, carry: EnvCarry, key, unroll_length: int,
            episode_length: int) -> tuple[EnvCarry, Transition]:
    """Collect `unroll_length` steps from every env with the method's stochastic policy."""

    def one_step(carry: EnvCarry, key):
        k_act, k_reset = jax.random.split(key)
        obs = carry.state.obs
        with jax.named_scope("policy"):
            dist = method.policy(params, obs_stats, obs)
            sample = dist.sample(k_act)
            action = jnp.clip(method.env_action(sample), -1.0, 1.0)
        carry, out = env_step(env, carry, action, k_reset, episode_length)
        tr = Transition(obs=obs, sample=sample, logp=method.log_prob(dist, sample), mean=dist.mean,
                        log_std=jnp.broadcast_to(dist.log_std, dist.mean.shape), step=out)
        return carry, tr

    return jax.lax.scan(one_step, carry, jax.random.split(key, unroll_length))


def deterministic_action(method: Method, params, obs_stats, obs):
    """The policy mean through the method's `env_action`, clipped to the actuators' [-1, 1]."""
    return jnp.clip(method.env_action(method.policy(params, obs_stats, obs).mean), -1.0, 1.0)


def eval_episodes(env: Env, act, key, num_envs: int, episode_length: int, record=None):
    """`num_envs` episodes of ``act(obs) -> action`` from fresh resets, each at most `episode_length`
    steps; a non-finite state ends its episode (and its last finite state is kept).

    Returns:
        (returns [B], lengths [B], recorded): ``record(state)`` of the reset state and of the state
        after each step, stacked on a leading time axis [episode_length + 1, ...] (None without
        `record`).
    """
    state = jax.vmap(env.reset)(jax.random.split(key, num_envs))

    def one_step(c: EvalCarry, _):
        nxt = jax.vmap(env.step)(c.state, act(c.state.obs))
        finite = _finite(nxt)
        reward = jnp.where(finite, nxt.reward, 0.0)
        alive = c.alive * (finite & (nxt.done < 0.5))
        kept = _where(finite, nxt, c.state)
        return (EvalCarry(state=kept, alive=alive, ret=c.ret + c.alive * reward, length=c.length + c.alive),
                None if record is None else record(kept))

    zeros = jnp.zeros((num_envs,), jnp.float32)
    carry = EvalCarry(state=state, alive=zeros + 1.0, ret=zeros, length=zeros)
    carry, frames = jax.lax.scan(one_step, carry, None, length=episode_length)
    if record is not None:
        frames = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), record(state), frames)
    return carry.ret, carry.length, frames


def evaluate(env: Env, method: Method, params, obs_stats, key, num_envs: int, episode_length: int):
    """Deterministic episodes (the policy mean, `deterministic_action`) from fresh resets.

    Returns:
        (mean return, mean episode length) over `num_envs` episodes (`eval_episodes`).
    """
    ret, length, _ = eval_episodes(env, lambda obs: deterministic_action(method, params, obs_stats, obs), key,
                                   num_envs, episode_length)
    return jnp.mean(ret), jnp.mean(length)
