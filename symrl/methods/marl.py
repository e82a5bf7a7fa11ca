"""`marl`: the shared base policy of `sym` trained with J_MARL (§2.4, Yan et al. 2024).

Networks, sampling, the virtual-action sample (a_l, a'_r) and the merge of L+R joints are those of
`sym` (this class only swaps the objective): each side is clipped on its own ratio,

    J_MARL = ½ Σ_{i∈{l,r}} min(ρ_i A, clip(ρ_i, 1-ε, 1+ε) A),

with the shared advantage A (MAPPO with a centralised critic).

Critic: V_sym, the same symmetric critic as `sym`. §2.4 defines J_MARL with per-side advantages
A_i and then argues that in a symmetric MDP they coincide, A = A_l = A_r; a centralised critic is
what MAPPO uses, and taking V_sym makes `marl` and `sym` differ *only* in the objective (per-side
vs coupled clipping), which is the comparison §2.4 is about.

Over a group G of several generators: one agent per element (for a quadruped's K4, one per leg), each
clipped on its own ratio, J = (1/|G|) Σ_b min(ρ_b A, clip(ρ_b, 1-ε, 1+ε) A) (`j_marl_group`), with
`sym`'s V_G.
"""

from __future__ import annotations

from symrl.methods.losses import j_marl, j_marl_group
from symrl.methods.sym import Sym


class MARL(Sym):
    name = "marl"

    def objective(self, logp, old_logp, advantage, clip: float):
        """J_MARL; over a group (1/|G|) Σ_b of each part's clipped surrogate (`j_marl_group`)."""
        if self.group_path:
            return j_marl_group(logp, old_logp, advantage, clip)
        return j_marl(logp[..., 0], logp[..., 1], old_logp[..., 0], old_logp[..., 1], advantage, clip)
