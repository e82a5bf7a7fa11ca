"""`sym`: the paper's method (§2.2-2.4): a mirrored base policy, a symmetric critic and the
coupled ratio ρ_sym = ρ_l ρ_r with one clip (eq. 7).

Policy (eqs. 4-6). The base policy π̂ acts on the left half A_l (h = ops.half_dim outputs,
state-independent log-std). For a state s:

    a_l ~ π̂(·|s),    a'_r ~ π̂(·|M_s s),    a_r = M̂_a(a'_r),    a = M_split⁻¹(a_l, a_r).

The rollout stores the *virtual* actions actually sampled, (a_l, a'_r) [2h], and the PPO ratio is
computed on them: log π(a|s) = log π̂(a_l|s) + log π̂(a'_r|M_s s), with a'_r = M̂_a⁻¹(a_r).

Joints on the symmetry plane (L+R) have a copy in each half. `merge_action`
(symrl.symmetry.operators) turns the two copies into one physical command: their mean, after
M̂_a has applied F to the right copy, a[j] = (a_l[k] + F_j a'_r[k]) / 2. The mean keeps the full
physical policy equivariant (mirroring swaps the copies and applies F to both) while the ratio
stays on the two virtual samples the policy drew.

Critic (§2.3). V_sym(s) = (V(s) + V(M_s s)) / 2, used both for GAE and the value loss.

Over a group G of several generators (docs/methods.md, "Groups of several generators"; |G| > 2) the
same with one part per element b: π̂ (h outputs: the joints `L` or `L+R` under every generator) draws
â_b ~ π̂(·|M_s(g_b) s); the sample is the |G| virtual samples [|G| h] in element order; the physical
action is `symrl.symmetry.operators.merge_parts` of them (each joint the mean of its copies);
`log_prob` gives the |G| parts [log π̂(â_b|M_s(g_b) s)]_b; the coupled ratio is their product ρ_G,
clipped once (`symrl.methods.losses.j_sym_group`); the critic is V_G(s) = (1/|G|) Σ_b V(M_s(g_b) s).
Then π(M_a(g) a | M_s(g) s) = π(a | s), V_G and ρ_G are invariant, for every g ∈ G.

`marl` (symrl.methods.marl) shares all of this and changes only the objective.
"""

from __future__ import annotations

import jax.numpy as jnp

from symrl.methods.group import group_mean
from symrl.methods.losses import j_sym, j_sym_group
from symrl.methods.networks import Gaussian
from symrl.methods.ppo import PPO
from symrl.symmetry import left_to_right, merge_action, merge_parts, right_to_left


class Sym(PPO):
    name = "sym"
    symmetric_stats = True

    @property
    def num_parts(self) -> int:
        """K = |G|: one log-prob part per element (2, left and right, for one mirror)."""
        return self.group_size

    @property
    def half_dim(self) -> int:
        return self.ops.half_dim

    @property
    def actor_out_dim(self) -> int:
        return self.half_dim

    @property
    def sample_dim(self) -> int:
        """D = |G| h: the virtual samples of every element (2h for one mirror)."""
        return self.group_size * self.half_dim

    def base_policy(self, params, x) -> Gaussian:
        """π̂ on A_l from a normalised observation. [..., obs_dim] -> Gaussian [..., h]."""
        return Gaussian(self.actor(params, x), params["log_std"])

    def policy(self, params, obs_stats, obs) -> Gaussian:
        """The joint distribution of the virtual sample (a_l, a'_r): [..., 2h]; over a group, of the |G|
        virtual samples (â_b)_b, π̂ at M_s(g_b) s for each element b: [..., |G| h]."""
        if self.group_path:
            means = self.on_group(lambda x: self.actor(params, x), obs_stats, obs)
            return Gaussian(jnp.concatenate(means, axis=-1), jnp.concatenate([params["log_std"]] * len(means)))
        mu_l, mu_r_virtual = self.on_both(lambda x: self.actor(params, x), obs_stats, obs)
        ls = params["log_std"]
        return Gaussian(jnp.concatenate([mu_l, mu_r_virtual], axis=-1), jnp.concatenate([ls, ls]))

    def split_sample(self, sample):
        """(a_l, a'_r), each [..., h] (one mirror)."""
        return sample[..., : self.half_dim], sample[..., self.half_dim:]

    def sample_parts(self, sample):
        """The |G| virtual samples of a sample: [..., |G| h] -> [..., |G|, h] (for one mirror (a_l, a'_r))."""
        return sample.reshape(sample.shape[:-1] + (self.group_size, self.half_dim))

    def log_prob(self, dist: Gaussian, sample):
        """[log π̂(a_l|s), log π̂(a'_r|M_s s)]. [..., 2h] -> [..., 2]; over a group the |G| parts
        [log π̂(â_b|M_s(g_b) s)]_b. [..., |G| h] -> [..., |G|]."""
        lp = dist.log_prob(sample)
        if self.group_path:
            h = self.half_dim
            return jnp.stack([jnp.sum(lp[..., b * h: (b + 1) * h], -1) for b in range(self.group_size)], -1)
        return jnp.stack([jnp.sum(lp[..., : self.half_dim], -1), jnp.sum(lp[..., self.half_dim:], -1)], -1)

    def env_action(self, sample):
        """a = M_split⁻¹(a_l, M̂_a(a'_r)); L+R joints take the mean of their two copies. [..., n]. Over a
        group, `merge_parts` of the |G| virtual samples: each joint the mean of its copies."""
        if self.group_path:
            return merge_parts(self.sample_parts(sample), self.ops)
        a_l, a_r_virtual = self.split_sample(sample)
        return merge_action(a_l, left_to_right(a_r_virtual, self.ops), self.ops)

    def value(self, params, obs_stats, obs):
        """V_sym(s) = (V(s) + V(M_s s)) / 2; over a group V_G(s) = (1/|G|) Σ_b V(M_s(g_b) s)."""
        if self.group_path:
            return group_mean(self.on_group(lambda x: self.critic(params, x), obs_stats, obs))
        v, v_mirror = self.on_both(lambda x: self.critic(params, x), obs_stats, obs)
        return 0.5 * (v + v_mirror)

    def objective(self, logp, old_logp, advantage, clip: float):
        """J_sym (eq. 7); over a group J_G, one clip on ρ_G = Π_b ρ_b (`j_sym_group`)."""
        if self.group_path:
            return j_sym_group(logp, old_logp, advantage, clip)
        return j_sym(logp[..., 0], logp[..., 1], old_logp[..., 0], old_logp[..., 1], advantage, clip)

    def log_prob_halves(self, params, obs_stats, obs, a_l, a_r):
        """log π(a|s) = log π̂(a_l|s) + log π̂(M̂_a⁻¹ a_r | M_s s) for the halves (a_l, a_r) of a
        full action in physical coordinates (§2.2). [...]. One mirror; `log_prob_action` for any group."""
        sample = jnp.concatenate([a_l, right_to_left(a_r, self.ops)], axis=-1)
        return jnp.sum(self.log_prob(self.policy(params, obs_stats, obs), sample), axis=-1)

    def virtual_sample(self, a):
        """The virtual sample of a physical action a [..., n]: part b is F_b(D) a[P_b(D)] (a joint's
        every copy takes the joint's value), so that ``env_action(virtual_sample(a)) = a``. For one mirror
        (a_l, M̂_a⁻¹ a_r) of M_split(a) = (a_l, a_r). [..., |G| h]."""
        if self.group_path:
            return jnp.concatenate([a[..., self.ops.part_index[b]] * self.ops.part_sign[b]
                                    for b in range(self.group_size)], axis=-1)
        return jnp.concatenate([a[..., self.ops.left], right_to_left(a[..., self.ops.right], self.ops)], axis=-1)

    def log_prob_action(self, params, obs_stats, obs, a):
        """log π(a|s) = Σ_b log π̂(â_b | M_s(g_b) s) of a physical action a [..., n] (`virtual_sample`):
        for one mirror `log_prob_halves` of M_split(a). Invariant under (s, a) ↦ (M_s(g) s, M_a(g) a) for
        every g ∈ G. [...]."""
        return jnp.sum(self.log_prob(self.policy(params, obs_stats, obs), self.virtual_sample(a)), axis=-1)
