"""Gait symmetry of one episode, in plain numpy: the stride, each foot pair's phase offset and the
mirrored-joint trajectory error (docs/methods.md, "Gait symmetry").

Input is what `symrl.policy.gait` records: a foot-contact timeline ``contacts [T, F]`` (bool, one
row per control step), the pairing of the feet (each left foot's column with its mirrored right
partner's) and, for the joint error, the joint trajectories ``q [T, J]`` in the spec's action order
with the spec's action operator (``perm``, ``sign``: M_a(q)[j] = sign[j] · q[perm[j]]).

- A **touchdown** of a foot is a step whose contact is on after at least `MIN_SWING` steps off (a
  shorter lift is contact chatter, not a step). The **stride** is the median of every foot's
  touchdown-to-touchdown intervals [steps].
- The **steady part** starts `skip_strides` strides into the episode.
- The **phase offset** of a pair (l, r): for each touchdown of l in the steady part, the signed time
  to the nearest touchdown of r over the stride, modulo 1; their circular mean, in [0, 1).
  0.5 is a symmetric walk, run or trot; 0 a hop, pronk or a bound's pair in phase. The offset error
  is |offset - 0.5|.
- The **mirrored-joint error**: with the mirror half a stride later, m(t) = sign · q[perm](t + S/2)
  (linear interpolation between steps for an odd stride), over the steady part,
  E = sqrt(mean_{t,j} (q_j(t) - m_j(t))²) / sqrt(mean_{t,j} (q_j(t) - q̄_j)²),
  q̄_j the joint's mean over the same steps: the RMS mismatch over the RMS motion of the joints
  about their means. 0 is a gait whose second half-stride is the mirror of its first; two
  uncorrelated trajectories of equal spread and mean give about √2.

A timeline the metric cannot read (a foot that never lifts or never touches, fewer than
`MIN_STRIDES` strides, joints that do not move) gives NaN with the reason, never an exception.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

MIN_SWING = 2
"""Steps a foot must be off the floor before its next contact counts as a touchdown."""
MIN_STRIDES = 2
"""Touchdown-to-touchdown intervals (of one foot), and touchdowns of a pair's left foot in the steady
part, that a stride and a phase offset need."""
SKIP_STRIDES = 1.0
"""Strides at the start of an episode left out of the offsets and the joint error (the start-up)."""


@dataclasses.dataclass(frozen=True)
class Gait:
    """The gait metric of one episode (module docstring). NaN where undefined; `reasons` says why."""

    stride: float
    """Median touchdown-to-touchdown interval [control steps]."""
    offsets: np.ndarray
    """[pairs] phase offset of each pair's right foot after its left, a fraction of the stride in [0, 1)."""
    joint_error: float
    """Normalised mirrored-joint trajectory error (0 = symmetric); NaN without joint trajectories."""
    steps: int
    """Length of the timeline [control steps]."""
    reasons: tuple[str, ...] = ()
    """One line per undefined quantity."""

    @property
    def offset_error(self) -> np.ndarray:
        """[pairs] |offset - 0.5|: 0 for a symmetric gait, 0.5 for a pair in phase."""
        return np.abs(self.offsets - 0.5)

    def summary(self) -> dict:
        """JSON-ready: stride, offsets, their errors, joint error (None for NaN) and the reasons."""
        def num(x):
            return None if not math.isfinite(x) else float(x)

        return {"steps": int(self.steps), "stride": num(self.stride), "offsets": [num(x) for x in self.offsets],
                "offset_error": [num(x) for x in self.offset_error], "joint_error": num(self.joint_error),
                "reasons": list(self.reasons)}


def touchdowns(contact, min_swing: int = MIN_SWING) -> np.ndarray:
    """Steps at which a foot (``contact [T]`` bool) lands after at least `min_swing` steps off the floor."""
    c = np.asarray(contact, bool)
    if c.ndim != 1:
        raise ValueError(f"touchdowns: expected one foot's timeline [T], got shape {c.shape}")
    landed = np.flatnonzero(~c[:-1] & c[1:]) + 1
    if not landed.size:
        return landed
    lifted = np.flatnonzero(c[:-1] & ~c[1:]) + 1  # first step off of each swing
    # the swing before each landing began at the latest lift before it (or at step 0 if it started off)
    k = np.searchsorted(lifted, landed, side="right") - 1
    began = np.where(k >= 0, lifted[np.maximum(k, 0)], 0)
    return landed[landed - began >= min_swing]


def stride_period(contacts, min_swing: int = MIN_SWING, feet: Sequence[str] | None = None) -> tuple[float, str]:
    """(median touchdown-to-touchdown interval over every foot [steps], "") or (NaN, the reason)."""
    c = _contacts(contacts)
    feet = _names(feet, c.shape[1])
    intervals, why = [], []
    for f in range(c.shape[1]):
        if not c[:, f].any():
            why.append(f"{feet[f]} never touches the floor")
        elif c[:, f].all():
            why.append(f"{feet[f]} never lifts")
        d = np.diff(touchdowns(c[:, f], min_swing))
        if d.size >= MIN_STRIDES:
            intervals.append(d)
    if not intervals:
        detail = "; ".join(why) or f"no foot lands {MIN_STRIDES + 1} times"
        return math.nan, f"stride: fewer than {MIN_STRIDES} strides of any foot in {c.shape[0]} steps ({detail})"
    return float(np.median(np.concatenate(intervals))), ""


def phase_offset(left, right, stride: float, start: int = 0, min_swing: int = MIN_SWING) -> float:
    """Circular mean over the left foot's touchdowns at or after `start` of (signed time from it to
    the right foot's nearest touchdown) / `stride`, modulo 1: in [0, 1); NaN for fewer than
    `MIN_STRIDES` of them. The nearest touchdown, before or after, keeps a pair landing a step either
    side of in phase near 0 from both sides, not at 1/stride."""
    tl = touchdowns(left, min_swing)
    tl = tl[tl >= start]
    tr = touchdowns(right, min_swing)
    if tl.size < MIN_STRIDES or not tr.size or not math.isfinite(stride) or stride <= 0:
        return math.nan
    k = np.searchsorted(tr, tl)
    after, before = tr[np.minimum(k, tr.size - 1)], tr[np.maximum(k - 1, 0)]
    nearest = np.where(np.abs(after - tl) <= np.abs(tl - before), after, before)
    angle = 2 * np.pi * (nearest - tl) / stride
    mean = math.atan2(float(np.mean(np.sin(angle))), float(np.mean(np.cos(angle)))) / (2 * np.pi)
    return float(round(mean, 12) % 1.0)  # round: a circular mean of exact zeros may come out as -1e-17


def mirrored_joint_error(q, perm, sign, stride: float, start: int = 0) -> tuple[float, str]:
    """(E of the module docstring over steps ``start..`` of ``q [T, J]``, "") or (NaN, the reason):
    the joints against their mirror ``sign · q[:, perm]`` half a stride later."""
    q = np.asarray(q, np.float64)
    perm, sign = np.asarray(perm), np.asarray(sign, np.float64)
    if q.ndim != 2 or perm.shape != (q.shape[1],) or sign.shape != (q.shape[1],):
        raise ValueError(f"mirrored_joint_error: q must be [T, J] with perm and sign [J]; got q {q.shape}, "
                         f"perm {perm.shape}, sign {sign.shape}")
    if not math.isfinite(stride) or stride <= 0:
        return math.nan, "joint error: no stride"
    half = stride / 2.0
    k, frac = int(math.floor(half)), half - math.floor(half)
    last = q.shape[0] - 1 - k - (frac > 0)  # the last step whose mirror half a stride later is recorded
    if last - start + 1 < stride:
        return math.nan, (f"joint error: the steady part (steps {start}..{q.shape[0] - 1}) is shorter than a stride "
                          f"({stride:g} steps) plus half a stride")
    t = np.arange(start, last + 1)
    later = q[t + k] if frac == 0 else (1 - frac) * q[t + k] + frac * q[t + k + 1]
    mirror = later[:, perm] * sign
    now = q[t]
    spread = math.sqrt(float(np.mean(np.square(now - now.mean(axis=0)))))
    if not spread > 1e-12:
        return math.nan, "joint error: the joints do not move in the steady part"
    return math.sqrt(float(np.mean(np.square(now - mirror)))) / spread, ""


def gait_metric(contacts, pairs: Sequence[tuple[int, int]], q=None, perm=None, sign=None, *,
                feet: Sequence[str] | None = None, skip_strides: float = SKIP_STRIDES,
                min_swing: int = MIN_SWING) -> Gait:
    """The `Gait` of one episode: ``contacts [T, F]`` bool, `pairs` the (left, right) column of each
    mirrored foot pair, optionally ``q [T, J]`` with the action operator (`perm`, `sign`); `feet`
    names the columns in the reasons."""
    c = _contacts(contacts)
    names = _names(feet, c.shape[1])
    pairs = [(int(a), int(b)) for a, b in pairs]
    if not pairs or any(not (0 <= i < c.shape[1]) for p in pairs for i in p):
        raise ValueError(f"gait_metric: pairs {pairs} must name columns of the {c.shape[1]} feet")
    stride, why = stride_period(c, min_swing, names)
    reasons = [why] if why else []
    start = int(math.ceil(skip_strides * stride)) if math.isfinite(stride) else 0
    offsets = np.array([phase_offset(c[:, a], c[:, b], stride, start, min_swing) for a, b in pairs])
    if math.isfinite(stride):
        for (a, b), off in zip(pairs, offsets):
            if math.isnan(off):
                reasons.append(f"offset {names[a]}/{names[b]}: fewer than {MIN_STRIDES} touchdowns of {names[a]} "
                               f"after step {start}, or none of {names[b]}")
    error = math.nan
    if q is not None:
        q = np.asarray(q)
        if q.shape[0] != c.shape[0]:
            raise ValueError(f"gait_metric: q has {q.shape[0]} steps, contacts {c.shape[0]}")
        error, why = mirrored_joint_error(q, perm, sign, stride, start)
        if why and math.isfinite(stride):
            reasons.append(why)
    return Gait(stride, offsets, error, int(c.shape[0]), tuple(reasons))


def circular_mean(offsets) -> float:
    """Circular mean of phase offsets in [0, 1) (NaN left out; NaN for none)."""
    x = np.asarray(offsets, np.float64).ravel()
    x = x[np.isfinite(x)]
    if not x.size:
        return math.nan
    mean = math.atan2(float(np.mean(np.sin(2 * np.pi * x))), float(np.mean(np.cos(2 * np.pi * x)))) / (2 * np.pi)
    return float(round(mean, 12) % 1.0)


def pair_means(offsets) -> list[float]:
    """Per foot pair, the `circular_mean` of its column of ``offsets [episodes, pairs]`` (NaN: none)."""
    return [circular_mean(col) for col in np.asarray(offsets, np.float64).reshape(len(offsets), -1).T]


def _contacts(contacts) -> np.ndarray:
    c = np.asarray(contacts)
    if c.ndim != 2 or c.shape[1] == 0:
        raise ValueError(f"gait: contacts must be [T, feet], got shape {c.shape}")
    return c.astype(bool)


def _names(feet, n: int) -> list[str]:
    if feet is None:
        return [f"foot {i}" for i in range(n)]
    if len(feet) != n:
        raise ValueError(f"gait: {len(feet)} foot names for {n} feet")
    return list(feet)
