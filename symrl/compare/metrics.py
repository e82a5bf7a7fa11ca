"""The paper's evaluation metrics (§3.4) over methods × seeds, in plain numpy.

Input is one :class:`Curves` per method: ``returns[seed, k]``, the mean episode return logged at
the k-th log point of training (NaN where no episode had finished yet), with the env steps and
training iteration of each log point. Everything here is deterministic: the bootstrap uses a
fixed RNG seed.

Conventions (one rule each, used by every function, the table writers and the plots):

- **Highest reward** of a seed: the maximum logged return over training (NaN-aware; NaN when the
  seed never logged a finished episode).
- **Normalisation** (:class:`Normaliser`): ``(R - R_ref) / (H_ppo - R_ref)``, where ``H_ppo`` is
  the mean over PPO's seeds of their highest rewards and ``R_ref = min(0, R_start)``, with
  ``R_start`` the median over PPO's seeds of their *first logged* return. For the paper's tasks,
  whose returns are non-negative, ``R_ref = 0`` and this is the paper's plain ratio ``R / H_ppo``
  ("normalized by the value of the baseline PPO"). For tasks with negative returns the ratio
  would flip sign or blow up, so the scale is shifted to start where PPO typically starts:
  0 = PPO's median initial return, 1 = PPO's mean highest reward. Both ends come from PPO's runs
  alone, so adding or dropping a method changes no other method's numbers, and the median keeps
  one seed's diverged first episode from setting the scale. Where PPO's mean highest reward does
  not exceed its median start (PPO did not improve within the budget), ``R_ref`` is PPO's lowest
  logged return instead. The normalisation is affine and increasing, so rankings are those of
  the raw returns.
- **Steps-to-threshold**: thresholds are fractions (50/75/90/100 %) of PPO's mean highest
  reward *on the normalised scale*, i.e. raw ``R_ref + f·(H_ppo − R_ref)``. The value is the
  first training iteration (1-based count of completed iterations) whose logged return reaches
  the threshold, divided by the iteration budget; 1.0 when never reached within the budget.
- **Spread over seeds**: mean ± sample standard deviation (``ddof=1``; NaN for one seed), and a
  95 % percentile-bootstrap confidence interval of the mean (`symrl.stats`: seeds resampled with
  replacement, 10 000 resamples, RNG seed 0). Non-finite per-seed values are left out of all three.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from symrl.gait import circular_mean
from symrl.methods import METHOD_NAMES
from symrl.stats import BOOTSTRAP_SEED, CI_LEVEL, N_RESAMPLES, bootstrap_ci

BASELINE = "ppo"
THRESHOLDS = (0.5, 0.75, 0.9, 1.0)
"""Steps-to-threshold fractions of PPO's mean highest reward (paper §3.4)."""
THRESHOLD_RTOL = 1e-9
"""A return counts as reaching a threshold when ``R >= thr - THRESHOLD_RTOL * scale``: without it
the PPO seed that defines the 100 % threshold could miss it by one ulp of the mean."""


@dataclass(frozen=True, eq=False)
class Curves:
    """Training curves of one method on one task, over seeds.

    ``returns`` is ``[seeds, T]``; ``env_steps`` and ``iterations`` are ``[T]`` and shared by the
    seeds (seeds of one method train in lock-step). A 1-D ``returns`` is read as one seed.
    """

    returns: np.ndarray
    """[seeds, T] float64: mean episode return at each log point; NaN where none finished yet."""
    env_steps: np.ndarray | None = None
    """[T] cumulative environment steps at each log point (x axis of the curve plot); defaults to
    ``iterations``."""
    iterations: np.ndarray | None = None
    """[T] training iteration each log point was taken after, 1-based (the count of completed
    iterations); defaults to ``1, 2, ..., T`` (one log per iteration)."""

    def __post_init__(self):
        r = np.array(self.returns, dtype=np.float64)  # a copy: callers keep their buffers
        if r.ndim == 1:
            r = r[None]
        if r.ndim != 2:
            raise ValueError(f"Curves.returns: expected [seeds, T], got shape {r.shape}")
        t = r.shape[1]
        it = np.arange(1, t + 1) if self.iterations is None else np.asarray(self.iterations)
        steps = it if self.env_steps is None else np.asarray(self.env_steps)
        for name, a in (("iterations", it), ("env_steps", steps)):
            if a.shape != (t,):
                raise ValueError(f"Curves.{name}: expected shape ({t},) to match returns {r.shape}, got {a.shape}")
        if t > 1 and np.any(np.diff(it) <= 0):
            raise ValueError("Curves.iterations: must be strictly increasing")
        object.__setattr__(self, "returns", r)
        object.__setattr__(self, "iterations", it.astype(np.int64))
        object.__setattr__(self, "env_steps", steps.astype(np.float64))

    @property
    def n_seeds(self) -> int:
        return int(self.returns.shape[0])

    @property
    def n_logs(self) -> int:
        return int(self.returns.shape[1])

    @classmethod
    def stack(cls, per_seed: Sequence[np.ndarray], env_steps=None, iterations=None) -> Curves:
        """Curves from one 1-D return array per seed; shorter ones (a run stopped early) are
        padded with NaN to the longest. ``env_steps``/``iterations`` describe the longest."""
        if not per_seed:
            raise ValueError("Curves.stack: no seeds")
        t = max(len(c) for c in per_seed)
        out = np.full((len(per_seed), t), np.nan)
        for i, c in enumerate(per_seed):
            out[i, : len(c)] = np.asarray(c, dtype=np.float64)
        return cls(out, env_steps, iterations)

    def save(self, path: str | Path) -> None:
        """Write ``returns``, ``env_steps``, ``iterations`` to an ``.npz`` file."""
        np.savez(path, returns=self.returns, env_steps=self.env_steps, iterations=self.iterations)

    @classmethod
    def load(cls, path: str | Path) -> Curves:
        with np.load(path) as z:
            return cls(z["returns"], z["env_steps"], z["iterations"])


CurvesLike = Curves | np.ndarray | Sequence[Sequence[float]]


def as_curves(x: CurvesLike) -> Curves:
    """A :class:`Curves` from itself or a ``[seeds, T]`` (or ``[T]``) array."""
    return x if isinstance(x, Curves) else Curves(np.asarray(x, dtype=np.float64))


def highest_reward(curves: CurvesLike) -> np.ndarray:
    """Maximum logged return over training, per seed.

    Args:
        curves: ``[seeds, T]`` returns (NaN allowed) or :class:`Curves`.

    Returns:
        ``[seeds]`` float64; NaN for a seed with no finite return.
    """
    r = as_curves(curves).returns
    finite = np.isfinite(r)
    best = np.where(finite, r, -np.inf).max(axis=1)
    return np.where(finite.any(axis=1), best, np.nan)


def first_return(curves: CurvesLike) -> np.ndarray:
    """First finite logged return per seed, ``[seeds]`` (NaN if none)."""
    r = as_curves(curves).returns
    finite = np.isfinite(r)
    first = np.argmax(finite, axis=1)
    return np.where(finite.any(axis=1), r[np.arange(r.shape[0]), first], np.nan)


def reference_return(baseline: CurvesLike) -> float:
    """``R_ref`` of the baseline's curves (module docstring): ``min(0, median first logged return
    over its seeds)``; where the baseline's mean highest reward does not exceed that, the
    baseline's lowest logged return instead; 0 when no seed has logged a return."""
    c = as_curves(baseline)
    starts = first_return(c)
    starts = starts[np.isfinite(starts)]
    if not starts.size:
        return 0.0
    ref = float(min(0.0, np.median(starts)))
    if mean_std(highest_reward(c))[0] <= ref:
        ref = float(min(0.0, np.nanmin(c.returns)))
    return ref


@dataclass(frozen=True)
class Normaliser:
    """The affine map ``R -> (R - ref) / (baseline_highest - ref)`` of one task."""

    ref: float
    """R_ref = min(0, median first logged return of the baseline's seeds)."""
    baseline_highest: float
    """H_ppo: mean over the baseline's seeds of their highest rewards (raw)."""

    def __post_init__(self):
        if not np.isfinite(self.baseline_highest):
            raise ValueError("Normaliser: the baseline has no finite highest reward (no episode finished)")
        if not self.baseline_highest > self.ref:
            raise ValueError(
                f"Normaliser: baseline mean highest reward {self.baseline_highest:g} does not exceed the reference "
                f"R_ref = {self.ref:g}; the normalisation is undefined"
            )

    @property
    def scale(self) -> float:
        return self.baseline_highest - self.ref

    @classmethod
    def from_curves(cls, baseline: CurvesLike) -> Normaliser:
        """From the baseline's curves alone (``R_ref`` and ``H_ppo``)."""
        return cls(reference_return(baseline), mean_std(highest_reward(baseline))[0])

    def __call__(self, r):
        return (np.asarray(r, dtype=np.float64) - self.ref) / self.scale

    def raw_threshold(self, fraction: float) -> float:
        """Raw return at normalised level ``fraction``; exactly ``baseline_highest`` for 1."""
        return self.baseline_highest - (1.0 - fraction) * self.scale


def normalised_highest_reward(
    method_curves: CurvesLike, ppo_curves: CurvesLike, *, normaliser: Normaliser | None = None
) -> np.ndarray:
    """Highest reward per seed of a method on the scale where PPO's mean highest reward is 1.

    Args:
        method_curves: ``[seeds, T]`` returns of the method.
        ppo_curves: ``[ppo_seeds, T']`` returns of PPO on the same task.
        normaliser: the task's :class:`Normaliser`; by default built from `ppo_curves`.

    Returns:
        ``[seeds]``: ``(H_i - R_ref) / (H_ppo - R_ref)``; for non-negative returns ``H_i / H_ppo``.
    """
    norm = normaliser or Normaliser.from_curves(ppo_curves)
    return norm(highest_reward(method_curves))


def steps_to_threshold(curve, threshold: float, budget: int, iterations=None, *, atol: float = 0.0) -> float:
    """First iteration whose logged return reaches ``threshold``, over the iteration budget.

    Args:
        curve: ``[T]`` returns of one seed (NaN never reaches).
        threshold: raw return to reach (``>=``).
        budget: the task's maximum number of training iterations.
        iterations: ``[T]`` 1-based iteration of each entry; default ``1..T``. Entries past the
            budget are ignored.
        atol: slack: ``curve >= threshold - atol`` counts as reached.

    Returns:
        ``iteration / budget`` in ``(0, 1]``; ``1.0`` when never reached.
    """
    c = np.asarray(curve, dtype=np.float64)
    if c.ndim != 1:
        raise ValueError(f"steps_to_threshold: expected one seed's curve [T], got shape {c.shape}")
    it = np.arange(1, c.size + 1) if iterations is None else np.asarray(iterations)
    if budget <= 0:
        raise ValueError(f"steps_to_threshold: budget must be positive, got {budget}")
    hit = np.flatnonzero((c >= threshold - atol) & (it <= budget))  # NaN compares False
    return float(it[hit[0]]) / budget if hit.size else 1.0


def steps_to_thresholds(
    curves: CurvesLike, normaliser: Normaliser, budget: int, thresholds: Sequence[float] = THRESHOLDS
) -> np.ndarray:
    """Steps-to-threshold of every seed at every fraction: ``[len(thresholds), seeds]``."""
    c = as_curves(curves)
    atol = THRESHOLD_RTOL * normaliser.scale
    return np.array([
        [steps_to_threshold(row, normaliser.raw_threshold(f), budget, c.iterations, atol=atol) for row in c.returns]
        for f in thresholds
    ])


def mean_std(values) -> tuple[float, float]:
    """Mean and sample standard deviation (``ddof=1``) of the finite values; std NaN for fewer
    than two, both NaN for none. Equal values give exactly (value, 0), not a rounding residue."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    if v.size > 1 and v.min() == v.max():
        return float(v[0]), 0.0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else float("nan")


@dataclass(frozen=True, eq=False)
class Stat:
    """One metric of one method over seeds."""

    values: np.ndarray
    """[seeds] per-seed values."""
    mean: float
    std: float
    """Sample standard deviation, ddof=1."""
    ci_low: float
    ci_high: float

    @property
    def n(self) -> int:
        """Number of finite per-seed values (those the statistics use)."""
        return int(np.isfinite(self.values).sum())

    @classmethod
    def of(cls, values, level: float = CI_LEVEL, n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> Stat:
        v = np.asarray(values, dtype=np.float64).ravel()
        m, s = mean_std(v)
        lo, hi = bootstrap_ci(v, level, n_resamples, seed) if np.isfinite(v).any() else (np.nan, np.nan)
        return cls(v, m, s, lo, hi)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A method's last deterministic evaluation (its run's eval.jsonl): per seed, the mean return and
    length of that seed's evaluation episodes, and their ratio, the return per step. On tasks with
    an alive bonus the length says how much of a return is survival."""

    iteration: int
    """The training iteration the evaluation was taken after."""
    returns: Stat
    lengths: Stat
    per_step: Stat

    @classmethod
    def of(cls, iteration: int, returns, lengths, level: float = CI_LEVEL, n_resamples: int = N_RESAMPLES,
           seed: int = BOOTSTRAP_SEED) -> Evaluation:
        r = np.asarray(returns, dtype=np.float64).ravel()
        n = np.asarray(lengths, dtype=np.float64).ravel()
        with np.errstate(divide="ignore", invalid="ignore"):
            per_step = np.where(n > 0, r / n, np.nan)
        kw = dict(level=level, n_resamples=n_resamples, seed=seed)
        return cls(int(iteration), Stat.of(r, **kw), Stat.of(n, **kw), Stat.of(per_step, **kw))


@dataclass(frozen=True, eq=False)
class GaitSummary:
    """A method's gait symmetry (`symrl.gait`) over its seeds: each seed's deterministic episodes from
    one checkpoint (what `symrl.compare.runner.record_gait` writes to the run's gait.json). Per seed,
    a quantity is the mean over its episodes where defined (a phase offset: the circular mean)."""

    checkpoint: str
    """"best" or "last": which checkpoint of each seed the episodes ran."""
    iterations: tuple[int, ...]
    """Per seed, the iteration of its checkpoint."""
    episodes: int
    """Episodes per seed."""
    pairs: tuple[str, ...]
    """The foot pairs, "left/right"."""
    offsets: np.ndarray
    """[seeds, pairs] phase offset of each pair (circular mean over the seed's episodes), in [0, 1)."""
    offset_error: Stat
    """Per seed: |offset - 0.5| averaged over its episodes and pairs (0 symmetric, 0.5 in phase)."""
    joint_error: Stat
    """Per seed: the mirrored-joint trajectory error, averaged over its episodes (0 symmetric)."""
    stride: Stat
    """Per seed: the stride period [s], averaged over its episodes."""

    @classmethod
    def of(cls, record: Mapping, level: float = CI_LEVEL, n_resamples: int = N_RESAMPLES,
           seed: int = BOOTSTRAP_SEED) -> GaitSummary:
        """From a gait.json record: ``checkpoint``, ``iterations``, ``episodes``, ``feet``, ``pairs``,
        ``dt`` and ``seeds`` (per seed, the episodes of `symrl.gait.Gait.summary`; None for NaN)."""
        feet, dt = record["feet"], float(record["dt"])
        pairs = tuple(f"{feet[a]}/{feet[b]}" for a, b in record["pairs"])

        def per_episode(s, key):
            return np.array([[np.nan if x is None else x for x in np.atleast_1d(e[key])] for e in s["episodes"]],
                            np.float64)

        seeds = record["seeds"]
        offsets = np.array([[circular_mean(col) for col in per_episode(s, "offsets").T] for s in seeds])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # "mean of empty slice": a seed with no value is NaN
            err = [np.nanmean(per_episode(s, "offset_error")) for s in seeds]
            joint = [np.nanmean(per_episode(s, "joint_error")) for s in seeds]
            stride = [np.nanmean(per_episode(s, "stride")) * dt for s in seeds]
        kw = dict(level=level, n_resamples=n_resamples, seed=seed)
        return cls(str(record["checkpoint"]), tuple(int(i) for i in record["iterations"]), int(record["episodes"]),
                   pairs, offsets.reshape(len(seeds), len(pairs)), Stat.of(err, **kw), Stat.of(joint, **kw),
                   Stat.of(stride, **kw))


@dataclass(frozen=True, eq=False)
class Row:
    """One line of the paper's Table 3: a method on a task."""

    task: str
    method: str
    n_seeds: int
    highest: Stat
    """Normalised highest reward (PPO's mean = 1)."""
    steps: tuple[Stat, ...]
    """Steps-to-threshold, one per entry of ``thresholds``."""
    thresholds: tuple[float, ...]
    raw_highest: Stat
    """Highest reward on the task's own scale."""
    normaliser: Normaliser
    budget: int
    level: float = CI_LEVEL
    n_resamples: int = N_RESAMPLES
    trained: int | None = None
    """Iterations the method has trained when fewer than ``budget`` (a stopped compare: its numbers
    cover those only); None when it trained the whole budget."""
    evaluation: Evaluation | None = None
    """The method's last deterministic evaluation, where the caller has one."""
    gait: GaitSummary | None = None
    """The method's gait symmetry on a walking task, where the caller has it."""
    extras: dict = field(default_factory=dict)
    """Free-form annotations a caller may add (e.g. wall-clock); ignored by the writers."""


def method_order(methods) -> list[str]:
    """The canonical order (`symrl.methods.METHOD_NAMES`) first, then the others as given."""
    methods = list(methods)
    return [m for m in METHOD_NAMES if m in methods] + [m for m in methods if m not in METHOD_NAMES]


def summary_table(
    results: Mapping[str, CurvesLike],
    budget: int,
    *,
    task: str = "",
    baseline: str = BASELINE,
    thresholds: Sequence[float] = THRESHOLDS,
    level: float = CI_LEVEL,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    evaluations: Mapping[str, Evaluation] | None = None,
    gaits: Mapping[str, GaitSummary] | None = None,
) -> list[Row]:
    """Table 3 rows of one task: per method, normalised highest reward and steps-to-threshold.

    Args:
        results: method name -> its curves (``[seeds, T]`` or :class:`Curves`); must include
            ``baseline``.
        budget: the task's maximum number of training iterations.
        task: task name printed in the table.
        baseline: the method that defines the scale and the thresholds.
        thresholds: fractions of the baseline's mean highest reward.
        level, n_resamples, seed: bootstrap CI settings.
        evaluations: method -> its last :class:`Evaluation`, attached to its row (methods without
            one get None).
        gaits: method -> its :class:`GaitSummary`, attached likewise.

    Returns:
        One :class:`Row` per method, in :func:`method_order`.
    """
    if baseline not in results:
        raise ValueError(f"summary_table: baseline {baseline!r} missing; methods given: {', '.join(results) or 'none'}")
    curves = {m: as_curves(c) for m, c in results.items()}
    norm = Normaliser.from_curves(curves[baseline])
    thresholds = tuple(float(f) for f in thresholds)
    kw = dict(level=level, n_resamples=n_resamples, seed=seed)
    rows = []
    for m in method_order(curves):
        c = curves[m]
        raw = highest_reward(c)
        steps = steps_to_thresholds(c, norm, budget, thresholds)
        last = int(c.iterations[-1]) if c.n_logs else 0
        rows.append(Row(
            task=task, method=m, n_seeds=c.n_seeds, highest=Stat.of(norm(raw), **kw),
            steps=tuple(Stat.of(s, **kw) for s in steps), thresholds=thresholds,
            raw_highest=Stat.of(raw, **kw), normaliser=norm, budget=int(budget), level=level,
            n_resamples=n_resamples, trained=last if last < budget else None,
            evaluation=(evaluations or {}).get(m), gait=(gaits or {}).get(m),
        ))
    return rows
