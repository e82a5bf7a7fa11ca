"""Symmetry operators M_s, M_a, M_split, M̂_a of a spec as index + sign arrays (paper §2.2, §2.5).

Every operator is a signed permutation, applied as ``x[..., perm] * sign``: a gather that jits to
one fused op and works on any batch shape. Dense matrices are built only on request (tests, the
verifier, notebooks).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the spec module imports this one (`Spec.operators`); this one needs Spec only as a type
    from symrl.symmetry.spec import Spec


@dataclasses.dataclass(frozen=True, eq=False)
class Operators:
    """Signed-permutation operators of one spec: numpy constants that jitted code closes over.

    Shapes: obs_dim = observation size (with the one-hot), n = action size, h = half size
    (number of L and L+R joints).
    """

    obs_perm: np.ndarray
    """[obs_dim] int32: M_s(s)[i] = obs_sign[i] * s[obs_perm[i]]."""
    obs_sign: np.ndarray
    """[obs_dim] float32."""
    act_perm: np.ndarray
    """[n] int32: M_a(a)[i] = act_sign[i] * a[act_perm[i]]."""
    act_sign: np.ndarray
    """[n] float32."""
    left: np.ndarray
    """[h] int32: physical action index of each entry of the left half A_l."""
    right: np.ndarray
    """[h] int32: physical action index of each entry of A_r (right[k] = act_perm[left[k]])."""
    half_sign: np.ndarray
    """[h] float32: M̂_a(a_l) = half_sign * a_l (maps A_l coordinates to A_r coordinates)."""
    merge_weight: np.ndarray
    """[n] float32: 1 / the joint's copies in the two halves: 1 for an L or R joint, 1/2 for an L+R joint
    (the mean of its two copies)."""
    onehot: tuple[int, int] | None = None
    """Indices of the §2.5 side one-hot in the observation, if present."""

    @property
    def obs_dim(self) -> int:
        return int(self.obs_perm.shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.act_perm.shape[0])

    @property
    def half_dim(self) -> int:
        return int(self.left.shape[0])

    def dense(self) -> dict[str, np.ndarray]:
        """Dense float64 matrices: M_s, M_a, M_split [2h, n] (rows: left, right), M_split_inv [n, 2h],
        Mhat_a [h, h]."""
        n, h = self.act_dim, self.half_dim
        m_split = np.zeros((2 * h, n))
        m_split[np.arange(h), self.left] = 1.0
        m_split[h + np.arange(h), self.right] = 1.0
        m_split_inv = m_split.T * np.asarray(self.merge_weight, np.float64)[:, None]
        return {
            "M_s": _signed_perm(self.obs_perm, self.obs_sign),
            "M_a": _signed_perm(self.act_perm, self.act_sign),
            "M_split": m_split,
            "M_split_inv": m_split_inv,
            "Mhat_a": np.diag(np.asarray(self.half_sign, np.float64)),
        }


def _signed_perm(perm, sign) -> np.ndarray:
    m = np.zeros((len(perm), len(perm)))
    m[np.arange(len(perm)), perm] = sign
    return m


def build_operators(spec: Spec) -> Operators:
    """Build the operators exactly as docs/spec.md defines them."""
    n = spec.act_dim
    act_perm = np.array([j.to for j in spec.joints], np.int32)
    act_sign = np.array([j.flip for j in spec.joints], np.float32)
    left = np.array([i for i, j in enumerate(spec.joints) if j.side in ("L", "L+R")], np.int32)
    right = act_perm[left]
    # 1 / the joint's copies in (a_l, a_r): 1/2 for an L+R joint, 1 for an L or R joint of a valid spec. By copy
    # count, not side label, so that M_split⁻¹ is M_split's left inverse (and the Rust reader's) for any spec.
    copies = np.bincount(left, minlength=n) + np.bincount(right, minlength=n)
    merge_weight = (1.0 / np.maximum(copies, 1)).astype(np.float32)

    offsets = np.cumsum([0] + [b.dim for b in spec.obs])
    perm, sign = [], []
    for b in spec.obs:
        if b.joints:
            perm.extend(offsets[spec.obs.index(b)] + act_perm)
            sign.extend(act_sign)
            continue
        target = b.to
        if spec.mode == "asymmetric" and b.kind == "extrinsic":
            target = spec.obs.index(b)  # eq. 9: extrinsic entries flip but do not permute
        period = b.flip_period or b.dim
        flips = set(b.flip)
        perm.extend(offsets[target] + np.arange(b.dim))
        sign.extend(-1.0 if (i % period) in flips else 1.0 for i in range(b.dim))
    onehot = None
    if spec.side_onehot:
        o = int(offsets[-1])
        perm.extend([o + 1, o])
        sign.extend([1.0, 1.0])
        onehot = (o, o + 1)
    return Operators(
        obs_perm=np.asarray(perm, np.int32), obs_sign=np.asarray(sign, np.float32),
        act_perm=act_perm, act_sign=act_sign, left=left, right=right.astype(np.int32),
        half_sign=act_sign[left].astype(np.float32), merge_weight=merge_weight, onehot=onehot,
    )


# --- jit-able mirror functions; x may have any leading batch shape --------------------------------

def mirror_obs(s, ops: Operators):
    """M_s(s). [..., obs_dim] -> [..., obs_dim]."""
    return s[..., ops.obs_perm] * ops.obs_sign


def mirror_act(a, ops: Operators):
    """M_a(a). [..., n] -> [..., n]."""
    return a[..., ops.act_perm] * ops.act_sign


def split_action(a, ops: Operators):
    """M_split(a) = (a_l, a_r). [..., n] -> ([..., h], [..., h]); L+R joints appear in both."""
    return a[..., ops.left], a[..., ops.right]


def merge_action(a_l, a_r, ops: Operators):
    """M_split⁻¹(a_l, a_r) -> a [..., n].

    An L or R joint takes its half's value. A joint on the symmetry plane (L+R) has two virtual
    copies, a_l[k] and a_r[k] (already in physical coordinates, i.e. a_r = M̂_a(a'_r)); the single
    physical command is their mean, which keeps the full policy equivariant:
    mirroring swaps the copies and applies F to both, so the mean maps to F times the mean.
    """
    import jax.numpy as jnp

    shape = a_l.shape[:-1] + (ops.act_dim,)
    out = jnp.zeros(shape, a_l.dtype)
    w_l = ops.merge_weight[ops.left]
    w_r = ops.merge_weight[ops.right]
    out = out.at[..., ops.left].add(a_l * w_l)
    return out.at[..., ops.right].add(a_r * w_r)


def left_to_right(a_l, ops: Operators):
    """M̂_a: A_l -> A_r. [..., h] -> [..., h]."""
    return a_l * ops.half_sign


def right_to_left(a_r, ops: Operators):
    """M̂_a⁻¹: A_r -> A_l (M̂_a is a diagonal sign matrix, its own inverse)."""
    return a_r * ops.half_sign


def swap_onehot(s, ops: Operators):
    """Swap the §2.5 side one-hot, (1, 0) <-> (0, 1), leaving the rest of s unchanged."""
    if ops.onehot is None:
        return s
    i, j = ops.onehot
    return s.at[..., i].set(s[..., j]).at[..., j].set(s[..., i])
