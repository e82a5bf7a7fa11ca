"""`emlp`: an actor equivariant and a critic invariant under the task's group, C2 or G (Su et al. 2024).

Construction. We symmetrise an ordinary MLP over the group {e, g} with the Reynolds operator:

    μ(s) = ½ (f(s) + M_a f(M_s s)),        V(s) = ½ (v(s) + v(M_s s)),

and symmetrise the state-independent log-std over the action permutation,
log σ = ½ (ℓ + ℓ[P]). Then μ(M_s s) = M_a μ(s) exactly (M_a² = I) and σ is invariant under M_a
(a sign flip does not change a standard deviation), so π(M_a a | M_s s) = π(a | s) for every
parameter value, and V(M_s s) = V(s).

Su et al. instead parameterise each layer in an equivariant basis (EMLP, Finzi et al. 2021), so
every hidden layer is equivariant too. The group-averaged network spans the same space of
equivariant functions (any equivariant function is its own Reynolds average), so the two agree in
function space; ours costs two forward passes and is exact for any base architecture.

Observations are normalised with symmetric statistics (see `update_obs_stats`); the
construction above is equivariant with any normaliser, since both branches see the same function
of s and of M_s s.

Over a group G of several generators, the Reynolds average over G (`EMLP.group_policy`):

    μ(s) = (1/|G|) Σ_b M_a(g_b) f(M_s(g_b) s),    log σ = (1/|G|) Σ_b ℓ[P_b],
    V(s) = (1/|G|) Σ_b v(M_s(g_b) s),

so that μ(M_s(g) s) = M_a(g) μ(s), σ[P_g] = σ and V(M_s(g) s) = V(s) for every g ∈ G (every M_a(g_b) is
an involution, and g ↦ g g_c permutes G).
"""

from __future__ import annotations

from symrl.methods.group import group_mean
from symrl.methods.networks import Gaussian
from symrl.methods.ppo import PPO
from symrl.symmetry import mirror_act, transform_act


class EMLP(PPO):
    name = "emlp"
    symmetric_stats = True

    def symmetric_log_std(self, params):
        """½ (ℓ + ℓ[P]); over a group (1/|G|) Σ_b ℓ[P_b]. [n]."""
        ls = params["log_std"]
        if self.group_path:
            return group_mean([ls] + [ls[self.ops.group_act_perm[b]] for b in range(1, self.group_size)])
        return 0.5 * (ls + ls[self.ops.act_perm])

    def policy(self, params, obs_stats, obs) -> Gaussian:
        if self.group_path:
            return self.group_policy(params, obs_stats, obs)
        f, f_mirror = self.on_both(lambda x: self.actor(params, x), obs_stats, obs)
        return Gaussian(0.5 * (f + mirror_act(f_mirror, self.ops)), self.symmetric_log_std(params))

    def group_policy(self, params, obs_stats, obs) -> Gaussian:
        """μ(s) = (1/|G|) Σ_b M_a(g_b) f(M_s(g_b) s) with the symmetric log-std. [..., n]."""
        f = self.on_group(lambda x: self.actor(params, x), obs_stats, obs)
        mean = group_mean([f[0]] + [transform_act(f[b], self.ops, b) for b in range(1, self.group_size)])
        return Gaussian(mean, self.symmetric_log_std(params))

    def value(self, params, obs_stats, obs):
        """½ (v(s) + v(M_s s)); over a group (1/|G|) Σ_b v(M_s(g_b) s). [...]."""
        if self.group_path:
            return group_mean(self.on_group(lambda x: self.critic(params, x), obs_stats, obs))
        v, v_mirror = self.on_both(lambda x: self.critic(params, x), obs_stats, obs)
        return 0.5 * (v + v_mirror)
