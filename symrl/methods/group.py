"""The group a method is built for: its operators (`group_operators`) and the average over its elements
(`group_sum`, `group_mean`).

A spec's generators (docs/spec.md, "Several generators") generate G = {g_b : b < 2^k}, g_b g_c = g_{b⊕c}
(docs/methods.md, "Groups of several generators"). Element b = 0 is the identity and b = 1 the joint
table's mirror, so a spec of one mirror has G = {e, g}, |G| = 2.
"""

from __future__ import annotations

from typing import Sequence

from symrl.symmetry import Operators


def group_sum(terms: Sequence):
    """Σ_b terms[b] over the |G| = 2^k elements, added pairwise along the bits of b: first b with b ⊕ 1,
    then those pairs with b ⊕ 2, and so on ((t₀ + t₁) + (t₂ + t₃) for K4; t₀ + t₁ for one mirror).

    An element c permutes the terms by b ↦ b ⊕ c, which maps every pair of this order to a pair (at
    most swapping its two sides), so the sum is invariant under it bit for bit, not only up to
    rounding: what keeps a group-averaged normaliser, critic or ratio exactly invariant."""
    terms = list(terms)
    if not terms or len(terms) & (len(terms) - 1):
        raise ValueError(f"group_sum: expected 2^k terms, got {len(terms)}")
    while len(terms) > 1:
        terms = [terms[i] + terms[i + 1] for i in range(0, len(terms), 2)]
    return terms[0]


def group_mean(terms: Sequence):
    """(1/|G|) Σ_b terms[b] (`group_sum`; 1/|G| is a power of two, so the scaling is exact)."""
    terms = list(terms)
    return group_sum(terms) * (1.0 / len(terms))


def group_operators(spec, names: Sequence[str] | None = None) -> Operators:
    """The operators a run's method is built with: the spec's whole group (`names` None), or the subgroup
    that its generators `names` generate (`symrl.symmetry.Spec.subgroup`; ``symrl train --group``).

    A subgroup's operators are laid out on `spec`'s own observation, the one its env emits (the side
    one-hot keeps the whole group's entries, each kept generator its bit); the action operators, the base
    policy's joints and the parts are the subgroup's (`--group left-right` on a quadruped: the left half,
    as for a spec of that mirror alone). Naming every generator gives ``spec.operators()`` itself.

    Raises:
        SpecError: a name that is not one of the spec's generators, or no name (one line).
    """
    if names is None:
        return spec.operators()
    sub = spec.subgroup(names)
    if len(sub.generators) == len(spec.generators):
        return spec.operators()
    return sub.operators()
