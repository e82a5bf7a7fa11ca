"""The PPO objectives of the paper (§2.1, §2.4) and rl_games' auxiliary losses, as small functions.

Every objective is returned *per sample* (shape [B]); the trainer averages it and maximises it
(minimises its negative). Log-probabilities are of the coordinates each method samples.
"""

from __future__ import annotations

import jax.numpy as jnp

from symrl.methods.group import group_mean, group_sum


def clipped_surrogate(ratio, advantage, clip: float):
    """min(ρ A, clip(ρ, 1-ε, 1+ε) A). Any matching shapes."""
    return jnp.minimum(ratio * advantage, jnp.clip(ratio, 1.0 - clip, 1.0 + clip) * advantage)


def j_ppo(logp, old_logp, advantage, clip: float):
    """J_PPO per sample: one ratio ρ = π(a|s)/π_old(a|s). logp, old_logp, advantage: [B]."""
    return clipped_surrogate(jnp.exp(logp - old_logp), advantage, clip)


def coupled_ratio(logp_l, logp_r, old_logp_l, old_logp_r):
    """ρ_sym = ρ_l · ρ_r (§2.4), computed as one exponential of the summed log-ratios. [B]."""
    return jnp.exp((logp_l - old_logp_l) + (logp_r - old_logp_r))


def j_sym(logp_l, logp_r, old_logp_l, old_logp_r, advantage, clip: float):
    """J_sym per sample (eq. 7): ONE clip on the coupled ratio ρ_sym = ρ_l ρ_r. [B]."""
    return clipped_surrogate(coupled_ratio(logp_l, logp_r, old_logp_l, old_logp_r), advantage, clip)


def j_marl(logp_l, logp_r, old_logp_l, old_logp_r, advantage, clip: float):
    """J_MARL per sample (§2.4): ½ Σ_{i∈{l,r}} min(ρ_i A, clip(ρ_i) A), the shared advantage A. [B]."""
    rho_l = jnp.exp(logp_l - old_logp_l)
    rho_r = jnp.exp(logp_r - old_logp_r)
    return 0.5 * (clipped_surrogate(rho_l, advantage, clip) + clipped_surrogate(rho_r, advantage, clip))


def group_coupled_ratio(logp, old_logp):
    """ρ_G = Π_b ρ_b over the |G| parts (docs/methods.md, "Groups of several generators"), as one
    exponential of the summed log-ratios, summed pairwise (`symrl.methods.group.group_sum`) so that the
    permutation b ↦ b ⊕ c of the parts that an element makes leaves it unchanged bit for bit.
    logp, old_logp: [B, |G|] -> [B]; for |G| = 2, `coupled_ratio`."""
    d = logp - old_logp
    return jnp.exp(group_sum([d[..., b] for b in range(d.shape[-1])]))


def j_sym_group(logp, old_logp, advantage, clip: float):
    """J_G per sample: ONE clip on the coupled ratio ρ_G of the |G| parts (`group_coupled_ratio`).
    logp, old_logp: [B, |G|]; advantage [B] -> [B]; for |G| = 2, `j_sym`."""
    return clipped_surrogate(group_coupled_ratio(logp, old_logp), advantage, clip)


def j_marl_group(logp, old_logp, advantage, clip: float):
    """J_MARL over G per sample: (1/|G|) Σ_b min(ρ_b A, clip(ρ_b) A), one clip per part (one agent per
    element). logp, old_logp: [B, |G|]; advantage [B] -> [B]; for |G| = 2, `j_marl`."""
    rho = jnp.exp(logp - old_logp)
    return group_mean([clipped_surrogate(rho[..., b], advantage, clip) for b in range(rho.shape[-1])])


def clipped_value_loss(value, old_value, target, clip: float):
    """rl_games' clipped critic loss: max((V - R)², (V_old + clip(V - V_old, ±ε) - R)²). [B]."""
    clipped = old_value + jnp.clip(value - old_value, -clip, clip)
    return jnp.maximum(jnp.square(value - target), jnp.square(clipped - target))


def bounds_loss(mean, soft_bound: float = 1.1):
    """rl_games' `bounds_loss`: squared excess of the action mean beyond ±soft_bound, summed over
    coordinates. mean: [B, D] -> [B]."""
    high = jnp.square(jnp.maximum(mean - soft_bound, 0.0))
    low = jnp.square(jnp.minimum(mean + soft_bound, 0.0))
    return jnp.sum(high + low, axis=-1)


def gaussian_kl(mean_new, log_std_new, mean_old, log_std_old):
    """KL(π_new ‖ π_old) of diagonal Gaussians summed over coordinates, as rl_games' `policy_kl`
    (which feeds its adaptive learning rate). [..., D] -> [...]."""
    var_new, var_old = jnp.exp(2.0 * log_std_new), jnp.exp(2.0 * log_std_old)
    kl = (log_std_old - log_std_new) + (var_new + jnp.square(mean_new - mean_old)) / (2.0 * var_old) - 0.5
    return jnp.sum(kl, axis=-1)
