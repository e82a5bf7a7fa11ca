"""A rollout that steps each state and its mirror side by side, shared by the robot env tests."""

import jax
import jax.numpy as jnp

from symrl.symmetry import mirror_act


def mirror_pair_rollout(env, key, actions, record):
    """From env.reset(key), steps each state x and its mirror g·x with (a, M_a a) for each action a, going on from
    x's next state. Returns the first state and, stacked over steps, record(x, g·x, both next states stacked,
    x's next state)."""
    def one(x, a):
        gx = env.mirror_state(x)
        pair = jax.tree.map(lambda u, v: jnp.stack([u, v]), x, gx)
        nxt = jax.vmap(env.step)(pair, jnp.stack([a, mirror_act(a, env.ops)]))
        n0 = jax.tree.map(lambda u: u[0], nxt)
        return n0, record(x, gx, nxt, n0)

    state = env.reset(key)
    return state, jax.lax.scan(one, state, actions)[1]
