"""The methods' building blocks in numpy, float64, written from the equations (docs/methods.md): the
references that tests/methods/ pins the JAX code against."""

import math

import numpy as np

LOG_2PI = math.log(2 * math.pi)


def np_mlp(p, x):
    """flax Dense layers (x @ kernel + bias), ELU between them."""
    layers = sorted(p, key=lambda k: int(k.split("_")[1]))
    x = np.asarray(x, np.float64)
    for i, name in enumerate(layers):
        x = x @ np.asarray(p[name]["kernel"], np.float64) + np.asarray(p[name]["bias"], np.float64)
        if i < len(layers) - 1:
            x = np.where(x > 0, x, np.expm1(np.minimum(x, 0)))
    return x


def np_logp(x, mean, log_std):
    """log N(x; mean, exp(log_std)^2), summed over the last axis."""
    return np.sum(-0.5 * ((x - mean) / np.exp(log_std)) ** 2 - log_std - 0.5 * LOG_2PI, axis=-1)


def clipped(ratio, adv, eps):
    """PPO's clipped surrogate min(r A, clip(r, 1 - eps, 1 + eps) A)."""
    return np.minimum(ratio * adv, np.clip(ratio, 1 - eps, 1 + eps) * adv)


def np_loss_terms(j, v, mean, ls, rho, b, n, value_stats, c, extra=0.0):
    """rl_games' loss from the surrogate `j` of each sample, the critic's normalised values `v` and the policy's
    `mean`, `ls` (log-std) over the batch learnt from `b` (its first `n` rows the original samples):
    -J + c_v · clipped value loss - c_e · entropy + c_b · bounds + `extra`; KL on the original samples only,
    the clip fraction of the joint ratio (the product of `rho`'s last axis)."""
    policy_loss = -np.mean(j)
    vm, vs = float(value_stats.mean[0]), float(value_stats.std[0])
    target, old_v = (b["returns"] - vm) / vs, (b["old_value"] - vm) / vs
    v_clipped = old_v + np.clip(v - old_v, -c.clip, c.clip)
    value_loss = np.mean(np.maximum((v - target) ** 2, (v_clipped - target) ** 2))
    entropy = np.sum(0.5 + 0.5 * LOG_2PI + ls)
    bounds = np.mean(np.sum(np.maximum(mean - c.bounds_soft, 0) ** 2 + np.minimum(mean + c.bounds_soft, 0) ** 2, -1))
    loss = policy_loss + c.value_coef * value_loss - c.entropy_coef * entropy + c.bounds_coef * bounds + extra
    old_ls = b["old_log_std"][:n]
    kl = np.mean(np.sum((old_ls - ls) + (np.exp(2 * ls) + (mean[:n] - b["old_mean"][:n]) ** 2)
                        / (2 * np.exp(2 * old_ls)) - 0.5, -1))
    clip_frac = np.mean(np.abs(np.prod(rho, -1) - 1) > c.clip)
    return dict(loss=loss, policy_loss=policy_loss, value_loss=value_loss, entropy=entropy, bounds_loss=bounds,
                extra_loss=extra, kl=kl, clip_frac=clip_frac)


def near_the_policy(b, mean, ls, logp_parts, seed=2):
    """Batch `b` with samples drawn from the current policy (`mean`, `ls`: log-densities of a few units, so
    float32 ratios stay accurate) and old log-probs near the current ones (`logp_parts` of the samples plus
    N(0, 0.4) noise: ratios in about [0.5, 2]), so that both sides of the clip are taken."""
    import jax.numpy as jnp

    rng = np.random.default_rng(seed)
    sample = mean + np.exp(ls) * rng.normal(size=mean.shape)
    near = logp_parts(sample)
    return b.replace(sample=jnp.asarray(sample, jnp.float32),
                     old_logp=jnp.asarray(near + rng.normal(0, 0.4, near.shape), jnp.float32))
