"""`emlp`: a C2-equivariant actor and an invariant critic (Su et al. 2024).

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
"""

from __future__ import annotations

from symrl.methods.networks import Gaussian
from symrl.methods.ppo import PPO
from symrl.symmetry import mirror_act


class EMLP(PPO):
    name = "emlp"
    symmetric_stats = True

    def symmetric_log_std(self, params):
        ls = params["log_std"]
        return 0.5 * (ls + ls[self.ops.act_perm])

    def policy(self, params, obs_stats, obs) -> Gaussian:
        f, f_mirror = self.on_both(lambda x: self.actor(params, x), obs_stats, obs)
        return Gaussian(0.5 * (f + mirror_act(f_mirror, self.ops)), self.symmetric_log_std(params))

    def value(self, params, obs_stats, obs):
        v, v_mirror = self.on_both(lambda x: self.critic(params, x), obs_stats, obs)
        return 0.5 * (v + v_mirror)
