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
    onehot: tuple[int, ...] | None = None
    """Indices of the §2.5 side one-hot in the observation, if present: |G| entries, (1, 0, ...) as the env
    emits it."""
    generators: tuple[str, ...] = ("mirror",)
    """The generators' names; generator 0 is the one `obs_perm`, `act_perm`, ... describe."""
    group_obs_perm: np.ndarray | None = None
    """[|G|, obs_dim] int32: M_s(g_e) for every element e of the group (e = 0 the identity, e = 1 the
    first generator; e's set bits name its generators)."""
    group_obs_sign: np.ndarray | None = None
    """[|G|, obs_dim] float32."""
    group_act_perm: np.ndarray | None = None
    """[|G|, n] int32: M_a(g_e)."""
    group_act_sign: np.ndarray | None = None
    """[|G|, n] float32."""
    part_index: np.ndarray | None = None
    """[|G|, h] int32: the physical joint of each base-policy output under element e (e = 0: `left`, e = 1
    for one generator: `right`)."""
    part_sign: np.ndarray | None = None
    """[|G|, h] float32: its sign (e = 1 for one generator: `half_sign`)."""
    split_left: np.ndarray | None = None
    """The joint table's own left half (every L or L+R joint of generator 0), which `dense`'s M_split,
    M_split⁻¹ and M̂_a split by; None: `left` (a spec of one mirror, where the two are the same)."""

    @property
    def obs_dim(self) -> int:
        return int(self.obs_perm.shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.act_perm.shape[0])

    @property
    def half_dim(self) -> int:
        return int(self.left.shape[0])

    @property
    def group_size(self) -> int:
        """|G|: 2 for one mirror."""
        return 2 ** len(self.generators)

    def dense(self) -> dict[str, np.ndarray]:
        """Dense float64 matrices: M_s, M_a, M_split [2h, n] (rows: left, right), M_split_inv [n, 2h],
        Mhat_a [h, h]; the group's G_M_s [|G|, obs_dim, obs_dim] and G_M_a [|G|, n, n], the parts [|G|, h]
        (int64), their signs and the merge weights [n]."""
        n = self.act_dim
        left = self.left if self.split_left is None else self.split_left
        right, h = self.act_perm[left], len(left)
        m_split = np.zeros((2 * h, n))
        m_split[np.arange(h), left] = 1.0
        m_split[h + np.arange(h), right] = 1.0
        m_split_inv = m_split.T * np.asarray(_merge_weight([left, right], n), np.float64)[:, None]
        return {
            "M_s": _signed_perm(self.obs_perm, self.obs_sign),
            "M_a": _signed_perm(self.act_perm, self.act_sign),
            "M_split": m_split,
            "M_split_inv": m_split_inv,
            "Mhat_a": np.diag(np.asarray(self.act_sign[left], np.float64)),
            "G_M_s": np.stack([_signed_perm(p, s) for p, s in zip(self.group_obs_perm, self.group_obs_sign)]),
            "G_M_a": np.stack([_signed_perm(p, s) for p, s in zip(self.group_act_perm, self.group_act_sign)]),
            "parts": np.asarray(self.part_index, np.int64),
            "part_sign": np.asarray(self.part_sign, np.float64),
            "merge_weight": np.asarray(self.merge_weight, np.float64),
        }


def _merge_weight(parts, n: int) -> np.ndarray:
    """[n] float32: 1 / each joint's copies over the index arrays `parts` (1 for a joint none places). By copy
    count, not side label, so that merging is splitting's left inverse (and the Rust reader's) for any spec."""
    copies = sum(np.bincount(idx, minlength=n) for idx in parts)
    return (1.0 / np.maximum(copies, 1)).astype(np.float32)


def _signed_perm(perm, sign) -> np.ndarray:
    m = np.zeros((len(perm), len(perm)))
    m[np.arange(len(perm)), perm] = sign
    return m


def _generator_perms(spec: Spec, g: int) -> tuple[list, list, np.ndarray, np.ndarray]:
    """(obs_perm, obs_sign, act_perm, act_sign) of generator `g` of `spec` (docs/spec.md, "The operators
    this defines"; generator i maps the one-hot's entry b to entry b xor 2^i, `Spec.onehot_bit`)."""
    gen = spec.generators[g]
    act_perm = np.array([j.to for j in gen.joints], np.int32)
    act_sign = np.array([j.flip for j in gen.joints], np.float32)
    offsets = np.cumsum([0] + [b.dim for b in spec.obs])
    perm, sign = [], []
    for k, b in enumerate(spec.obs):
        if b.joints:
            perm.extend(offsets[k] + act_perm)
            sign.extend(act_sign)
            continue
        target = gen.to[k]
        if spec.mode == "asymmetric" and b.kind == "extrinsic":
            target = k  # eq. 9: extrinsic entries flip but do not permute
        period = b.flip_period or b.dim
        flips = set(gen.flip[k])
        perm.extend(offsets[target] + np.arange(b.dim))
        sign.extend(-1.0 if (i % period) in flips else 1.0 for i in range(b.dim))
    if spec.side_onehot:
        o = int(offsets[-1])
        perm.extend(o + (e ^ (1 << spec.onehot_bit(g))) for e in range(spec.onehot_dim))
        sign.extend([1.0] * spec.onehot_dim)
    return perm, sign, act_perm, act_sign


def _compose(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The signed permutation A·B (apply B, then A) of two (perm, sign) pairs."""
    return b[0][a[0]], a[1] * b[1][a[0]]


def build_operators(spec: Spec) -> Operators:
    """Build the operators exactly as docs/spec.md defines them, for the spec's whole group (docs/methods.md,
    "Groups of several generators")."""
    n = spec.act_dim
    gens = [_generator_perms(spec, g) for g in range(len(spec.generators))]
    perm, sign, act_perm, act_sign = gens[0]
    # the base policy's joints: L or L+R under every generator (for one generator, the left half)
    left = np.array([i for i in range(n) if all(g.joints[i].side in ("L", "L+R") for g in spec.generators)],
                    np.int32)
    obs_ident = (np.arange(len(perm), dtype=np.int32), np.ones(len(perm), np.float32))
    act_ident = (np.arange(n, dtype=np.int32), np.ones(n, np.float32))
    g_obs, g_act = [], []
    for e in range(spec.group_size):  # element e = the product of the generators of its set bits, lowest first
        o, a = obs_ident, act_ident
        for i, (p_o, s_o, p_a, s_a) in enumerate(gens):
            if e >> i & 1:
                o = _compose(o, (np.asarray(p_o, np.int32), np.asarray(s_o, np.float32)))
                a = _compose(a, (p_a, s_a))
        g_obs.append(o)
        g_act.append(a)
    part_index = np.stack([p[left] for p, _ in g_act]).astype(np.int32)
    part_sign = np.stack([s[left] for _, s in g_act]).astype(np.float32)
    right = act_perm[left]
    merge_weight = _merge_weight(part_index, n)  # 1/2 for an L+R joint of one mirror, 1 for an L or R joint
    split_left = np.array([i for i, j in enumerate(spec.joints) if j.side in ("L", "L+R")], np.int32)
    onehot = None
    if spec.side_onehot:
        o = sum(b.dim for b in spec.obs)
        onehot = tuple(range(o, o + spec.onehot_dim))
    return Operators(
        obs_perm=np.asarray(perm, np.int32), obs_sign=np.asarray(sign, np.float32),
        act_perm=act_perm, act_sign=act_sign, left=left, right=right.astype(np.int32),
        half_sign=act_sign[left].astype(np.float32), merge_weight=merge_weight, onehot=onehot,
        generators=tuple(g.name for g in spec.generators),
        group_obs_perm=np.stack([p for p, _ in g_obs]).astype(np.int32),
        group_obs_sign=np.stack([s for _, s in g_obs]).astype(np.float32),
        group_act_perm=np.stack([p for p, _ in g_act]).astype(np.int32),
        group_act_sign=np.stack([s for _, s in g_act]).astype(np.float32),
        part_index=part_index, part_sign=part_sign,
        split_left=None if np.array_equal(split_left, left) else split_left,
    )


# --- jit-able mirror functions; x may have any leading batch shape --------------------------------

def mirror_obs(s, ops: Operators):
    """M_s(s). [..., obs_dim] -> [..., obs_dim]."""
    return s[..., ops.obs_perm] * ops.obs_sign


def mirror_act(a, ops: Operators):
    """M_a(a). [..., n] -> [..., n]."""
    return a[..., ops.act_perm] * ops.act_sign


def transform_obs(s, ops: Operators, e: int):
    """M_s(g_e)(s) for the group element `e` (a Python int; e = 1 is `mirror_obs`). [..., obs_dim]."""
    return s[..., ops.group_obs_perm[e]] * ops.group_obs_sign[e]


def transform_act(a, ops: Operators, e: int):
    """M_a(g_e)(a). [..., n] -> [..., n]."""
    return a[..., ops.group_act_perm[e]] * ops.group_act_sign[e]


def merge_parts(parts, ops: Operators):
    """The physical action [..., n] from the base policy's outputs under every element, parts [..., |G|, h]:
    joint j = the mean over its copies of part_sign[e, k] * parts[..., e, k] with part_index[e, k] = j
    (docs/methods.md, "Groups of several generators"). For one mirror, `merge_action` of (a_l, M̂_a a'_r)."""
    import jax.numpy as jnp

    out = jnp.zeros(parts.shape[:-2] + (ops.act_dim,), parts.dtype)
    for e in range(ops.group_size):
        idx = ops.part_index[e]
        out = out.at[..., idx].add(parts[..., e, :] * ops.part_sign[e] * ops.merge_weight[idx])
    return out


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
    """Swap the §2.5 side one-hot as `mirror_obs` does, (1, 0) <-> (0, 1) (of |G| entries: entry b with
    b xor 1), leaving the rest of s unchanged: undoes `mirror_obs` on the one-hot."""
    if ops.onehot is None:
        return s
    idx = np.asarray(ops.onehot)
    return s.at[..., idx].set(s[..., idx[np.arange(len(idx)) ^ 1]])
