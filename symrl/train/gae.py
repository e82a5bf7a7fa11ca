"""Generalised advantage estimation (Schulman et al. 2016) with terminations and truncations."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def compute_gae(rewards, values, next_values, terminals, dones, gamma: float, lam: float):
    """GAE over a rollout of T steps and B envs.

    The value of the state *reached* at step t, `next_values[t]`, is given explicitly (computed
    from the observation before any auto-reset), so truncated episodes bootstrap correctly:

        δ_t = r_t + γ (1 - terminal_t) V(s'_t) - V(s_t)
        A_t = δ_t + γ λ (1 - done_t) A_{t+1}

    where `terminal_t` means s'_t is absorbing (no bootstrap) and `done_t` means the episode ended
    at t for any reason (termination or time limit), which cuts the recursion.

    Args:
        rewards, values, next_values: [T, B].
        terminals, dones: [T, B] bool or {0, 1}.

    Returns:
        (advantages, returns), each [T, B]; returns = advantages + values.
    """
    not_terminal = 1.0 - terminals.astype(rewards.dtype)
    not_done = 1.0 - dones.astype(rewards.dtype)
    deltas = rewards + gamma * not_terminal * next_values - values

    def backward(carry, xs):
        delta, nd = xs
        adv = delta + gamma * lam * nd * carry
        return adv, adv

    _, adv = jax.lax.scan(backward, jnp.zeros_like(rewards[0]), (deltas, not_done), reverse=True)
    return adv, adv + values
