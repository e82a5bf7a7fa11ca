"""Statistics over seeds that several packages share: the percentile-bootstrap confidence interval
of the mean (`symrl.compare`'s tables and bands, `symrl eval`'s returns). Plain numpy, and
deterministic: the resamples come from a fixed RNG seed.
"""

from __future__ import annotations

import functools

import numpy as np

CI_LEVEL = 0.95
N_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
_CHUNK_ELEMS = 1 << 22  # floats per chunk of `bootstrap_mean_ci`'s quantiles: bounds its memory


@functools.lru_cache(maxsize=32)
def _resamples(n: int, n_resamples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The bootstrap's resamples of ``n`` seeds as distinct count vectors ``[U, n]`` and their
    multiplicities ``[U]`` (cached: every statistic over ``n`` seeds shares one set)."""
    idx = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))
    counts = np.bincount((idx + n * np.arange(n_resamples)[:, None]).ravel(), minlength=n_resamples * n)
    draws, mult = np.unique(counts.reshape(n_resamples, n), axis=0, return_counts=True)
    draws.setflags(write=False)
    mult.setflags(write=False)
    return draws, mult


def _weighted_quantiles(draws, mult, v, qs):
    """Linear-interpolation quantiles ``qs`` of the resample means, per column of ``v`` [n, t];
    resample ``u`` (counts ``draws[u]``) occurs ``mult[u]`` times."""
    finite = np.isfinite(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = (draws @ np.where(finite, v, 0.0)) / (draws @ finite)  # [U, t]; NaN: drew only NaN seeds
    order = np.argsort(means, axis=0)  # NaN last
    sorted_means = np.take_along_axis(means, order, axis=0)
    w = np.where(np.isnan(sorted_means), 0, mult[order])
    cum = np.cumsum(w, axis=0)  # resample j of the sorted expansion lies in run #(cum <= j)
    total = cum[-1]

    def expanded(j):  # j-th smallest resample mean, per column
        k = np.minimum((cum <= j[None]).sum(axis=0), len(mult) - 1)
        return np.take_along_axis(sorted_means, k[None], axis=0)[0]

    out = []
    for q in qs:
        h = (np.maximum(total, 1) - 1) * q
        j0 = np.floor(h)
        j1 = np.minimum(j0 + 1, np.maximum(total - 1, 0))
        x0, x1 = expanded(j0), expanded(j1)
        out.append(np.where(total > 0, x0 + (h - j0) * (x1 - x0), np.nan))
    return out


def bootstrap_mean_ci(
    values, level: float = CI_LEVEL, n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile-bootstrap confidence interval of the mean over seeds, per column.

    Seeds (rows) are resampled with replacement, the same ``n_resamples`` resamples for every
    column (so a curve's band is one consistent set of resampled runs); NaN entries are left out
    of each resample's mean, as in ``nanmean``. The quantiles equal ``np.nanquantile`` (linear
    interpolation) of the ``n_resamples`` resample means; they are computed on the distinct
    resamples with their multiplicities (126 of them for 5 seeds), which keeps a 10k-resample band
    over thousands of log points cheap.

    Args:
        values: ``[seeds]`` or ``[seeds, T]``.
        level: confidence level.
        n_resamples: bootstrap resamples.
        seed: RNG seed (the result is deterministic).

    Returns:
        ``(low, high)``, each of shape ``values.shape[1:]``; NaN where a column has no finite value.
    """
    v = np.asarray(values, dtype=np.float64)
    scalar = v.ndim == 1
    v = v[:, None] if scalar else v
    n = v.shape[0]
    if n == 0:
        raise ValueError("bootstrap_mean_ci: no seeds")
    draws, mult = _resamples(n, n_resamples, seed)
    q = ((1.0 - level) / 2.0, (1.0 + level) / 2.0)
    step = max(1, _CHUNK_ELEMS // len(mult))  # columns per chunk: bounds memory at ~_CHUNK_ELEMS floats
    parts = [_weighted_quantiles(draws, mult, v[:, s : s + step], q) for s in range(0, v.shape[1], step)]
    low, high = (np.concatenate(p) for p in zip(*parts)) if parts else (np.empty(0), np.empty(0))
    return (low[0], high[0]) if scalar else (low, high)


def bootstrap_ci(
    values, level: float = CI_LEVEL, n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> tuple[float, float]:
    """Percentile-bootstrap CI of the mean of ``[seeds]`` values: ``(low, high)``."""
    lo, hi = bootstrap_mean_ci(np.asarray(values, dtype=np.float64).ravel(), level, n_resamples, seed)
    return float(lo), float(hi)
