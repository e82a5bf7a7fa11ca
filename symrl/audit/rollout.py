"""The rollout audit: check a spec's operators against the simulator.

Sampling: N states from rollouts of a random (uniform) policy; for each state x its physical
mirror g·x (the env's ``mirror_state``: toy-reach's own, the MJX tasks' kinematics-derived
`DataMirror`, never the spec's table), a random action a and M_a a, and one step of both. The
checks compare, through the Rust verifier (``symrl._verify``):

=================== ====================================================== =====================
check               compared                                               tolerance
=================== ====================================================== =====================
obs_symmetry        obs(g·x) vs M_s obs(x)                                 atol + rtol·|b|
reward_symmetry     r(g·x, M_a a) vs r(x, a)                               atol + rtol·|b|
dynamics_symmetry   obs(step(g·x, M_a a)) vs M_s obs(step(x, a))          looser for MJX
initial_symmetry    initial obs vs M_s of other initial obs (two-sample)   p ≥ alpha
policy_invariance   log π(M_a a | M_s s) vs log π(a | s), `sym` method     float32 rounding
critic_invariance   V(M_s s) vs V(s)                                       float32 rounding
ratio_invariance    π'/π at (M_s s, M_a a) vs at (s, a), π' = perturbed π  float32 rounding
=================== ====================================================== =====================

Before sampling, an MJX task's joint table is compared with the model's kinematics
(``spec_vs_kinematics``: every row whose ``to``, ``flip`` or ``side`` differs, through the
comparison the env refuses a spec by, `symrl.envs.mirror.joint_table_disagreements`); where the
env refuses to build, nothing is sampled and the failing ``env_builds`` row says so: such an
audit never passes. ``--fix`` writes the derived joint rows (`kinematics_changes`).

The side one-hot (§2.5) is compared as the env emits it (always (1, 0), of |G| entries (1, 0, ...)),
not as M_s maps it. A spec of several generators is audited generator by generator (each row's name
ends in the generator's, ``obs_symmetry[front-hind]``), through the spec with that generator first
(`Spec.with_base`) and the env's mirror of it, and the policy, critic and ratio under every element of
G (``policy_invariance[left-right·front-hind]``). In ``asymmetric`` mode (eq. 9) the extrinsic
blocks are not claimed to mirror physically: the physical checks skip them, the reward check is
informational (an asymmetric task's reward may tell the hands apart), and the eq. 8 probe pairs them
as the physics says (the nearest operator) and runs the initial-state check with that operator; it
fails when no permutation of the extrinsic blocks is a symmetry of the task (the eq. 9 case).
Informational rows (``info``) are reported with their outcome and do not count towards
`RolloutAudit.passed`.

The paired checks tolerate rare outliers (`OUTLIER_RATE`, docs/spec.md; `allowed_outliers(N)` of N
samples): each failing row names every failing entry, by block; tolerated excesses are reported as
outliers with their samples.

The nearest signed permutation (``nearest_operator``) fitted to the pairs (obs(s), obs(g·s)) of
the walkers' states after each step gives the corrected operator; `fixed_toml` writes it back
into the spec text. Only physical pairs enter the fit: a state stepped with the spec's own M_a
agrees with that M_a, so such pairs would pull the fit towards the spec being audited.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

import numpy as np

from symrl.symmetry import Spec, SpecError, load_spec, standalone_text

# (atol, rtol) per check. Float32 simulation: the toy's mirror is exact, MJX steps are not
# (1 solver iteration: a mirrored step diverges ~1e-2 relative), so MJX tasks use looser ones.
TOLERANCES = {
    "toy": {"obs_symmetry": (1e-4, 1e-3), "reward_symmetry": (1e-4, 1e-3), "dynamics_symmetry": (1e-4, 1e-3)},
    "mjx": {"obs_symmetry": (1e-3, 1e-3), "reward_symmetry": (1e-2, 2e-2), "dynamics_symmetry": (5e-2, 5e-2)},
    "net": {"policy_invariance": (1e-3, 1e-4), "critic_invariance": (1e-4, 1e-4), "ratio_invariance": (1e-4, 1e-4)},
}
ALPHA = 0.01
OUTLIER_RATE = 0.01
"""ε of the paired checks' outlier rule (Rust's `OutlierRule`, docs/spec.md): a check fails when a
one-sided binomial test at level `ALPHA` rejects "at most 1% of states are over tolerance", so a
rare contact event at a high sample count is reported as an outlier, not as a failure."""


@dataclasses.dataclass(frozen=True)
class RolloutRow:
    name: str
    residual: float
    tolerance: float
    passed: bool
    max: float = 0.0
    mean: float = 0.0
    p99: float = 0.0
    worst: tuple = ()
    detail: str = ""
    p_value: float | None = None
    rtol: float = 0.0
    info: bool = False
    """Informational: reported with its outcome, not counted in `RolloutAudit.passed`."""
    over: int = 0
    """Paired checks: samples with an entry over tolerance."""
    allowed: int = 0
    """Paired checks: the most samples over tolerance the outlier rule tolerates."""
    failing: tuple = ()
    """Paired checks: every failing entry, worst first: (name, max excess, samples over)."""
    failing_blocks: tuple = ()
    """`failing` grouped by block, blocks worst first: (block, in-block indices, block dim)."""
    outliers: tuple = ()
    """Paired checks: tolerated excesses (not failing entries): (sample, entry name, excess)."""

    @property
    def failing_summary(self) -> str:
        """The failing entries by block, e.g. ``w_loc[0,2]; tau[15,16,18,19] (4 of 21)``."""
        def one(b, ks, dim):
            if dim == 1:
                return b
            if len(ks) == dim:
                return f"{b} (all {dim})"
            return f"{b}[{','.join(map(str, ks))}]" + (f" ({len(ks)} of {dim})" if dim > 3 else "")

        return "; ".join(one(*g) for g in self.failing_blocks)


@dataclasses.dataclass
class RolloutAudit:
    spec: Spec
    rows: list
    samples: int
    changed: list = dataclasses.field(default_factory=list)
    """Spec rows the fix changes: dicts (kind "joint"/"obs", name, field, old, new, source): source
    "qp" for the nearest operator's, "kinematics" for the joint rows derived from the model (which
    replace the operator's joint rows: `kinematics_changes`)."""
    fixed_toml: str | None = None
    qp: dict | None = None
    notes: list = dataclasses.field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(r.passed or r.info for r in self.rows)

    def to_dict(self) -> dict:
        rows = []
        for row in self.rows:
            r = dataclasses.asdict(row)
            r["worst"] = [list(w) for w in r["worst"]]
            r["failing"] = [dict(entry=n, excess=e, samples=k) for n, e, k in row.failing]
            r["failing_blocks"] = [dict(block=b, entries=list(ks), dim=dim) for b, ks, dim in row.failing_blocks]
            r["failing_summary"] = row.failing_summary
            r["outliers"] = [dict(sample=i, entry=n, excess=e) for i, n, e in row.outliers]
            rows.append(r)
        return {"spec": self.spec.path, "task": self.spec.name, "mode": self.spec.mode, "passed": self.passed,
                "samples": self.samples, "checks": rows, "changed": self.changed, "qp": self.qp,
                "fixed_toml": self.fixed_toml, "notes": self.notes}

    def render(self) -> str:
        head = f"{self.spec.name} rollout audit ({self.samples} samples): {'PASS' if self.passed else 'FAIL'}"
        table = [("check", "max", "mean", "p99", "tolerance", "over/allowed", "", "failing entries")]
        for r in self.rows:
            tol = f"{r.tolerance:.2g}" + (f"+{r.rtol:.2g}|b|" if r.rtol else "")
            if r.p_value is not None:
                tol = f"p>={ALPHA} (p={r.p_value:.3g})"
            if r.passed:
                named = ""
            elif r.failing_blocks:  # a paired check: every failing entry
                named = r.failing_summary
            else:  # the two-sample test ranks entries (top 5); spec_vs_kinematics lists every row
                shown = r.worst[:5] if r.p_value is not None else r.worst
                named = ", ".join(f"{n}: {v:.3g}" for n, v in shown) or r.detail
            if r.outliers:
                shown = ", ".join(f"sample {i} {n} {e:.3g}" for i, n, e in r.outliers[:3])
                more = f" (+{len(r.outliers) - 3} more)" if len(r.outliers) > 3 else ""
                named = "; ".join(x for x in (named, f"outliers: {shown}{more}") if x)
            status = (f"info: {'pass' if r.passed else 'fail'}" if r.info else "PASS" if r.passed else "FAIL")
            over = f"{r.over}/{r.allowed}" if r.allowed else ""  # paired checks (allowed >= 1 from 8 samples)
            table.append((r.name, f"{r.max:.3g}", f"{r.mean:.3g}", f"{r.p99:.3g}", tol, over, status, named))
        widths = [max(len(t[i]) for t in table) for i in range(7)]
        lines = [head] + [("  " + "  ".join(t[i].ljust(widths[i]) for i in range(7)) + "  " + t[7]).rstrip()
                          for t in table]
        for source, title in (("qp", "nearest symmetric operator differs from the spec:"),
                              ("kinematics", "the joint rows the model's kinematics give differ from the spec:")):
            changed = [c for c in self.changed if c.get("source", "qp") == source]
            if changed:
                lines.append(f"  {title}")
                lines += [f"    {'[' + c['generator'] + '] ' if c.get('generator') else ''}"
                          f"{'block' if c['kind'] == 'obs' else 'joint'} {c['name']}: {c['field']} {c['old']!r} -> "
                          f"{c['new']!r}" for c in changed]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _native():
    from symrl.audit.static import _native as native  # RuntimeError when the module is not built

    return native()


def allowed_outliers(n: int, max_rate: float = OUTLIER_RATE, alpha: float = ALPHA) -> int:
    """The most of `n` paired samples over tolerance that the paired checks tolerate: the smallest
    `m` with `P(X > m) <= alpha`, `X ~ Binomial(n, max_rate)` (4 at n = 100, 7 at 256, 31 at 2000).

    Read from the verifier itself (Rust's `OutlierRule::allowed`, through a paired check of `n`
    equal samples), so that checks outside the audit (the env tests' mirror checks) apply the
    audit's rule, not a copy of it."""
    z = np.zeros((int(n), 1))
    return int(_native().paired_check("allowed_outliers", z, z, 0.0, max_rate=max_rate, alpha=alpha).allowed)


def _row(c, rtol=0.0, names=None, blocks=None) -> RolloutRow:
    """A row from a Rust check; `names`, `blocks`: per checked entry its name and (block, in-block
    index, block dim), for the paired checks' failing entries and outliers."""
    row = RolloutRow(c.name, float(c.residual), float(c.tolerance), bool(c.passed), float(c.max), float(c.mean),
                     float(c.p99), tuple((str(n), float(v)) for n, v in c.worst), c.detail,
                     None if c.p_value is None else float(c.p_value), rtol)
    if names is None:
        return row
    groups = {}
    for j, _, _ in c.failing:  # worst first: blocks in the order of their worst entry
        b, k, dim = blocks[j]
        groups.setdefault((b, dim), []).append(k)
    return dataclasses.replace(
        row, over=int(c.over), allowed=int(c.allowed),
        failing=tuple((names[j], float(e), int(k)) for j, e, k in c.failing),
        failing_blocks=tuple((b, tuple(sorted(ks)), dim) for (b, dim), ks in groups.items()),
        outliers=tuple((int(i), names[j], float(e)) for i, j, e in c.outliers))


def _fail(name, detail) -> RolloutRow:
    return RolloutRow(name, float("inf"), 0.0, False, float("inf"), float("inf"), float("inf"), (), detail)


# --- sampling ------------------------------------------------------------------------------------

# XLA options for the MJX sampling program. On the 2-core CPU, bimanual-place at n = 16: compile
# 37 s -> 21 s, run 0.33 s -> 0.25 s (n = 256: 3.2 s); optimisation level 0 compiled only ~10%
# faster and ran 15x slower.
MJX_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def sample_pairs(env, ops, n: int, seed: int = 0, steps: int = 8, generator: int = 0):
    """Rollouts of a uniform random policy: states x (after `steps` steps from reset), g·x, one
    step of both with a and M_a a, and 2n initial observations; ``fit_obs``/``fit_mobs``: the
    observations of the states after steps 1..`steps` and of their physical mirrors (`steps`·n
    pairs, for the operator fit). Returns numpy arrays.

    One program with one copy of each env function (XLA compile time dominates on CPU): a single
    reset of 3n envs (n walkers, 2n initial samples), then a scan whose body mirrors the walkers
    and steps (x, g·x) with (a, M_a a) in one batch; the last iteration is the sample. MJX envs
    are batched with `lax.map` (under vmap, bimanual-place at n = 256 compiled and then hung in
    the CPU runtime in our one try: no progress, threads in futex waits) and compiled without
    XLA's CPU fusion emitters (`MJX_COMPILER_OPTIONS`). M_a is an argument of the program, not a
    constant, so every spec audited against one env shares it (`_sampler`)."""
    import jax
    import jax.numpy as jnp

    k_reset, k_act = jax.random.split(jax.random.PRNGKey(seed))
    out = _sampler(env, n, steps, generator)(k_reset, k_act, jnp.asarray(ops.act_perm), jnp.asarray(ops.act_sign))
    return {k: np.asarray(v, np.float64) for k, v in out.items()}


@functools.lru_cache(maxsize=8)
def _sampler(env, n: int, steps: int, generator: int = 0):
    """`sample_pairs`' jitted program for one env (traced once per process)."""
    import jax
    import jax.numpy as jnp

    mjx = getattr(env, "backend", "jax") == "mjx"

    def batch(f, *xs):
        return jax.lax.map(lambda x: f(*x), xs) if mjx else jax.vmap(f)(*xs)

    act_dim = env.action_size
    # the env's mirror `generator` (0: the one of its spec's joint table; envs of one mirror take no argument)
    mirror = env.mirror_state if generator == 0 else functools.partial(env.mirror_state, generator=generator)

    def run(k_reset, k_act, act_perm, act_sign):
        start = batch(env.reset, jax.random.split(k_reset, 3 * n))
        state = jax.tree_util.tree_map(lambda x: x[:n], start)
        acts = jax.random.uniform(k_act, (steps + 1, n, act_dim), minval=-1.0, maxval=1.0)

        def body(s, a):
            m = batch(mirror, s)
            ma = a[..., act_perm] * act_sign
            pair = jax.tree_util.tree_map(lambda x, y: jnp.concatenate([x, y]), s, m)
            nb = batch(env.step, pair, jnp.concatenate([a, ma]))
            out = dict(obs=s.obs, mobs=m.obs, act=a, mact=ma, rew=nb.reward[:n], mrew=nb.reward[n:],
                       obs1=nb.obs[:n], mobs1=nb.obs[n:])
            return jax.tree_util.tree_map(lambda x: x[:n], nb), out

        _, out = jax.lax.scan(body, state, acts)
        # the operator fit's pairs: every walker state after >= 1 step and its physical mirror,
        # never a state stepped with the audited spec's M_a (those agree with the spec, wrong or not)
        fit = {f"fit_{k}": out[k][1:].reshape(-1, out[k].shape[-1]) for k in ("obs", "mobs")}
        return {**{k: v[-1] for k, v in out.items()}, "init": start.obs[n:], **fit}

    return jax.jit(run, compiler_options=MJX_COMPILER_OPTIONS if mjx else None)


def _registered_env(name: str):
    """The registered env `name`, built once per process and text of its spec file (so planted
    copies of one task, audited one after another, share the env and its sampling program).

    Raises:
        UnknownEnvError: `name` is not registered. JointTableError: the env refuses its spec.
    """
    from symrl.envs import load, names

    if name not in names():
        return load(name)  # raises, listing the valid names
    try:
        text = standalone_text(name)  # the robot file's rows included: an edited robot rebuilds too
    except SpecError:  # a task registered with a spec file of its own (`spec_path`): built each time
        return load(name)
    return _env_of_spec_text(name, text)


@functools.lru_cache(maxsize=4)
def _env_of_spec_text(name: str, spec_text: str):  # the text is the cache key: an edited spec rebuilds
    from symrl.envs import load

    return load(name)


# The `sym` network's arguments that a task's [train] table or a checkpoint's config may set.
def policy_terms(ops, obs, act, params=None, obs_stats=None, seed: int = 0, noise: float = 1e-2,
                 net: dict | None = None, element: int = 1):
    """log π, V and the ratio against a perturbed copy, at (s, a) and (M_s(g) s, M_a(g) a) for the group
    element g = g_`element` (1: the joint table's mirror), for a `sym` policy (random parameters unless
    given; `net`: `make_method`'s network arguments)."""
    import jax
    import jax.numpy as jnp

    from symrl.methods import make_method
    from symrl.methods.networks import init_obs_stats
    from symrl.symmetry import mirror_act, mirror_obs, transform_act, transform_obs
    from symrl.symmetry.operators import split_action

    method = make_method("sym", ops, **(net or {}))
    key = jax.random.PRNGKey(seed + 1)
    if params is None:
        params = jax.jit(method.init)(key)
    if obs_stats is None:
        obs_stats = init_obs_stats(ops.obs_dim)

    @jax.jit
    def perturb(params):
        leaves, tree = jax.tree_util.tree_flatten(params)
        ks = jax.random.split(jax.random.fold_in(key, 7), len(leaves))
        return jax.tree_util.tree_unflatten(
            tree, [x + noise * jax.random.normal(k, jnp.shape(x), jnp.asarray(x).dtype) for x, k in zip(leaves, ks)])

    perturbed = perturb(params)

    @jax.jit  # one program: op by op, the large MJX tasks' networks took ~10 s on CPU
    def terms(params, perturbed, obs_stats, s, a):
        if ops.group_size == 2:
            ms, ma = mirror_obs(s, ops), mirror_act(a, ops)

            def lp(p, s, a):
                return method.log_prob_halves(p, obs_stats, s, *split_action(a, ops))
        else:  # log π(a|s) = Σ_e log π̂(â_e | M_s(g_e) s), â_e = the element's part of a (docs/methods.md)
            ms, ma = transform_obs(s, ops, element), transform_act(a, ops, element)

            def lp(p, s, a):
                return method.log_prob_action(p, obs_stats, s, a)

        return dict(logp=lp(params, s, a), mlogp=lp(params, ms, ma),
                    v=method.value(params, obs_stats, s), mv=method.value(params, obs_stats, ms),
                    ratio=jnp.exp(lp(perturbed, s, a) - lp(params, s, a)),
                    mratio=jnp.exp(lp(perturbed, ms, ma) - lp(params, ms, ma)))

    out = terms(params, perturbed, obs_stats, jnp.asarray(obs, jnp.float32), jnp.asarray(act, jnp.float32))
    return {k: np.asarray(v, np.float64).reshape(len(obs), -1) for k, v in out.items()}


def load_policy(path, spec: Spec, allow_spec_change: bool = False):
    """(params, obs_stats, net) of seed 0 of a `symrl train` checkpoint of the `sym` method on
    `spec`'s task (`symrl.policy.load`, which refuses a checkpoint trained under another spec hash
    unless `allow_spec_change`); `net`: the network arguments of the run's saved config.

    Raises:
        ValueError: one line naming the file: not a checkpoint, another task, spec or method, or
            parameters whose shapes do not fit the task's network.
    """
    from symrl.policy import load, net_kwargs

    pi = load(path, spec=spec, allow_spec_change=allow_spec_change)
    if pi.method_name != "sym":
        raise ValueError(f"{path}: a {pi.method_name!r} checkpoint; the audit needs a 'sym' one")
    return pi.params, pi.obs_stats, net_kwargs({**spec.train, **pi.run["config"]})


# --- the operator fit and the corrected spec ---------------------------------------------------

def _entries(spec: Spec):
    """Per obs entry: (block index, offset)."""
    out = []
    for bi, b in enumerate(spec.obs):
        out += [(bi, k) for k in range(b.dim)]
    if spec.side_onehot:
        out += [(-1, k) for k in range(spec.group_size)]
    return out


def qp_groups(spec: Spec, v) -> list[list[int]]:
    """The spec's QP groups, with the groups of plain blocks (not joint-indexed, no
    `flip_period`) of equal size merged, so that a wrong `to` between two such blocks can be
    corrected. Rust's `obs_groups` splits a plain-block group over `MAX_GROUP` entries into one
    group per in-block offset; those merge offset by offset, and a merged group over `MAX_GROUP`
    is split the same way (plain blocks map offset i to offset i: groups stay closed under the
    spec's permutation)."""
    limit = getattr(v, "MAX_GROUP", 60)
    ent = _entries(spec)
    out, mergeable = [], {}
    for g in v.obs_groups(spec.path):
        g = list(g)
        blocks = {ent[i][0] for i in g}
        if all(b >= 0 and not spec.obs[b].joints and spec.obs[b].flip_period is None for b in blocks):
            key = (spec.obs[next(iter(blocks))].dim, frozenset(ent[i][1] for i in g))
            mergeable.setdefault(key, []).append(g)
        else:
            out.append(g)
    for gs in mergeable.values():
        merged = sorted(i for g in gs for i in g)
        if len(gs) == 1 or len(merged) <= limit:
            out.append(merged)
            continue
        by_offset = {}
        for i in merged:
            by_offset.setdefault(ent[i][1], []).append(i)
        out += by_offset.values()
    return sorted(out)


def spec_changes(spec: Spec, perm, sign, x=None, y=None, tol=TOLERANCES["mjx"]["obs_symmetry"]
                 ) -> tuple[list[dict], list[str]]:
    """The spec rows (joint `to`/`flip`, block `to`/`flip`) that operator (perm, sign) implies,
    where they differ from the spec. Returns (changes, notes): a note says, in spec terms, what the
    data say where no row of the spec can express it, and what to edit.

    `x`, `y`: the fitted pairs (y ≈ M x, samples by rows), so that a joint-indexed block whose data
    do not tell two joint rows apart (a history slice that still holds the reset's value) does not
    count as disagreeing with the blocks that do (see `_joint_rows`); `tol`: the (atol, rtol) within
    which a row fits an entry. Without them every joint-indexed block's rounded reading counts.
    The joint rows are proposed as one table: changed only where the result is a valid joint table."""
    ops = spec.operators()
    ent = _entries(spec)
    perm, sign = np.asarray(perm), np.asarray(sign)

    def entry(i):  # an entry in spec terms: `tau[3] (left_knee)`, `w_loc[2]`
        b, k = ent[i]
        if b < 0:
            return f"onehot[{k}]"
        blk = spec.obs[b]
        return f"{blk.name}[{k}]" + (f" ({spec.joints[k].name})" if blk.joints else "")

    def maps(idx):
        return ", ".join(f"{entry(i)} -> {'-' if sign[i] < 0 else ''}{entry(perm[i])}" for i in idx)

    changes, notes, readings = [], [], {}
    for bi, b in enumerate(spec.obs):
        sl = spec.block_slice(b.name)
        idx = np.arange(sl.start, sl.stop)
        if b.joints:  # every joint-indexed block reads the joint rows, one that agrees with the spec too
            for k, i in enumerate(idx):
                tb, tk = ent[perm[i]]
                if tb != bi:
                    notes.append(f"block {b.name}: the data map {maps([i])}; a joint-indexed block maps within "
                                 f"itself, so no spec row expresses this: check where the env writes {b.name}")
                    continue
                readings.setdefault(k, {}).setdefault((tk, int(sign[i])), []).append(bi)
            continue
        if np.array_equal(perm[idx], ops.obs_perm[idx]) and np.array_equal(sign[idx], ops.obs_sign[idx]):
            continue
        targets = {ent[perm[i]][0] for i in idx}
        offsets = [ent[perm[i]][1] for i in idx]
        if len(targets) != 1 or offsets != list(range(b.dim)):
            notes.append(f"block {b.name}: the data map {maps(idx)}; a block row maps entry k to entry k of one "
                         f"block (`to`, `flip`): split {b.name} into blocks that do")
            continue
        tb = targets.pop()
        flip = [k for k, i in enumerate(idx) if sign[i] < 0]
        if b.flip_period is not None:
            p = b.flip_period
            if any((sign[i] < 0) != (sign[idx[k % p]] < 0) for k, i in enumerate(idx)):
                notes.append(f"block {b.name}: the data flip entries {flip}, which do not repeat with "
                             f"flip_period = {p}: edit `flip_period` and `flip` to {flip} (no period)")
                continue
            flip = [k for k in flip if k < p]
        if tb != b.to:
            changes.append(dict(kind="obs", name=b.name, field="to", old=spec.obs[b.to].name, new=spec.obs[tb].name))
        if tuple(flip) != tuple(b.flip):
            changes.append(dict(kind="obs", name=b.name, field="flip", old=list(b.flip), new=flip))
    joint_changes, joint_notes = _joint_rows(spec, readings, x, y, tol)
    return changes + joint_changes, notes + joint_notes


def _joint_rows(spec: Spec, readings: dict, x=None, y=None, tol=TOLERANCES["mjx"]["obs_symmetry"]
                ) -> tuple[list[dict], list[str]]:
    """The joint rows that the joint-indexed blocks' readings imply: (changes, notes).

    `readings`: per joint index, {(to, flip): [indices of the blocks whose fitted operator reads
    that row]}. Each block's QP is solved on its own, and a block whose data do not tell two rows
    apart still rounds to one of them (towards the spec, or by a tie): OP3's ``qtilde_prev_t4``
    holds the reset's stance on every fitted state, so its reading of a swapped pair is arbitrary.
    With the pairs `x`, `y`, a row fits a block's entry when at most `OUTLIER_RATE` of the samples
    miss it by more than atol + rtol·|y|; a joint's row is the one that fits every joint-indexed
    block (the spec's own row where it does; else the one most blocks read). Where no row fits
    every block (without data: where the blocks read different rows) the blocks disagree: a note
    names the readings and the joint keeps its row. The rows found are changed only as a whole
    and only where the table they make is valid (`_joint_table_problem`); one row edited on its
    own can leave two rows with one target, a file the reader refuses."""
    atol, rtol = tol
    jblocks = [bi for bi, b in enumerate(spec.obs) if b.joints]

    def fits(bi, k, row):
        if bi in readings[k].get(row, ()):
            return True
        if x is None:
            return False
        o = spec.block_slice(spec.obs[bi].name).start
        want = y[:, o + k]
        over = np.abs(row[1] * x[:, o + row[0]] - want) > atol + rtol * np.abs(want)
        return over.mean() <= OUTLIER_RATE

    rows = [(j.to, j.flip) for j in spec.joints]
    found, notes = {}, []
    for k, by in sorted(readings.items()):
        j = spec.joints[k]
        blocks = jblocks if x is not None else sorted({bi for bs in by.values() for bi in bs})
        ranked = sorted(by.items(), key=lambda r: -len(r[1]))
        fit_all = [r for r in dict.fromkeys([rows[k]] + [r for r, _ in ranked]) if all(fits(b, k, r) for b in blocks)]
        if rows[k] in fit_all:
            continue
        if len(fit_all) == 1 or (fit_all and len(by.get(fit_all[0], ())) > len(by.get(fit_all[1], ()))):
            found[k] = fit_all[0]
            continue
        said = "; ".join(f"{', '.join(spec.obs[b].name for b in bs)}: to = {spec.joints[tk].name!r}, flip = {s}"
                         for (tk, s), bs in ranked)
        if fit_all:
            notes.append(f"joint {j.name}: the joint-indexed blocks' data fit several rows equally well ({said}); "
                         f"no edit is proposed for {j.name}")
            continue
        edit = ""
        if len(ranked) == 1 or len(ranked[0][1]) > len(ranked[1][1]):
            (tk, s), _ = ranked[0]
            edits = ([f'to "{spec.joints[j.to].name}" -> "{spec.joints[tk].name}"'] if tk != j.to else []) + \
                    ([f"flip {j.flip} -> {s}"] if s != j.flip else [])
            edit = (f"; most blocks ask for joint {j.name}: {', '.join(edits)}" if edits
                    else f"; most blocks agree with the spec's row of {j.name}")
        notes.append(f"joint {j.name}: the joint-indexed blocks disagree ({said}); one joint row sets them all, "
                     f"so no spec edit fits every block{edit}; check how the env fills the others")
    if not found:
        return [], notes
    table = [found.get(k, r) for k, r in enumerate(rows)]
    problem = _joint_table_problem(spec, table)
    if problem:
        asked = ", ".join(f"{spec.joints[k].name} to {spec.joints[tk].name!r} flip {s}"
                          for k, (tk, s) in sorted(found.items()))
        why = "with the rows the blocks disagree on unchanged, " if notes else ""
        notes.append(f"joint table: the rows the data ask for ({asked}) do not make a valid table ({why}{problem}); "
                     f"no joint row is changed")
        return [], notes
    changes = []
    for k, (tk, s) in sorted(found.items()):
        j = spec.joints[k]
        if tk != j.to:
            changes.append(dict(kind="joint", name=j.name, field="to", old=spec.joints[j.to].name,
                                new=spec.joints[tk].name))
        if s != j.flip:
            changes.append(dict(kind="joint", name=j.name, field="flip", old=j.flip, new=s))
    return changes, notes


def _joint_table_problem(spec: Spec, table: list) -> str | None:
    """Why the joint rows `table` (per joint, (to index, flip)) are not a valid joint table, or
    None: as the spec reader and the static audit require, every joint is the target of one row,
    `to` is mutual, partners flip alike and sides pair L with R (an L+R joint maps to itself)."""
    names = [j.name for j in spec.joints]
    by = {}
    for k, (tk, _) in enumerate(table):
        if tk in by:
            return f"{names[tk]!r} would be the target of both {names[by[tk]]} and {names[k]}"
        by[tk] = k
    for k, (tk, s) in enumerate(table):
        if table[tk][0] != k:
            return f"{names[k]} would map to {names[tk]}, which maps to {names[table[tk][0]]}"
        if table[tk][1] != s:
            return f"{names[k]} would flip {s}, its partner {names[tk]} {table[tk][1]}"
        side, other = spec.joints[k].side, spec.joints[tk].side
        if {"L": "R", "R": "L", "L+R": "L+R"}[side] != other or (side == "L+R" and tk != k):
            return f"{names[k]} (side {side}) would map to {names[tk]} (side {other})"
    return None


def fixed_toml(text: str, changes: list[dict]) -> str:
    """The spec text with the changed rows edited in place (the rest of the file untouched)."""
    lines = text.splitlines(keepends=True)
    header = re.compile(r"^\s*\[")
    for c in changes:
        section = "[[joints]]" if c["kind"] == "joint" else "[[obs]]"
        start = None
        for i, ln in enumerate(lines):
            if ln.strip().startswith(section):
                j = i + 1
                while j < len(lines) and not header.match(lines[j]):
                    if re.match(rf'^\s*name\s*=\s*"{re.escape(c["name"])}"', lines[j]):
                        start = i
                    j += 1
                if start is not None:
                    end = j
                    break
        if start is None:
            raise ValueError(f"row {c['kind']} {c['name']!r} not found in the spec text")
        new = c["new"]
        if c["field"] in ("to", "side"):
            value = f'"{new}"'
            if c["kind"] == "obs" and new == c["name"]:
                value = None  # a block mapping to itself has no `to`
        else:
            value = str(new) if c["kind"] == "joint" else "[" + ", ".join(str(k) for k in new) + "]"
            if c["kind"] == "obs" and not new:
                value = None
        key = re.compile(rf"^(\s*){c['field']}\s*=\s*[^#\n]*?(\s*#.*)?$")
        for i in range(start + 1, end):
            m = key.match(lines[i].rstrip("\n"))
            if m:
                if value is None:
                    del lines[i]
                else:
                    lines[i] = f"{m.group(1)}{c['field']} = {value}{m.group(2) or ''}\n"
                break
        else:
            if value is not None:
                name_line = next(i for i in range(start + 1, end) if re.match(r"^\s*name\s*=", lines[i]))
                lines.insert(name_line + 1, f"{c['field']} = {value}\n")
    return "".join(lines)


# --- the audit -----------------------------------------------------------------------------------

def kinematics_check(spec: Spec, model, rows=None) -> RolloutRow:
    """``spec_vs_kinematics``: one worst entry per disagreement of the joint table with the model
    (`symrl.envs.mirror.joint_table_disagreements`, the comparison the env refuses a spec by: a
    row whose ``to``, ``flip`` or ``side`` differs, a row naming no actuator), and one naming the
    actuators no row names. `rows`: those disagreements, when already computed."""
    from symrl.envs.mirror import joint_table_disagreements, rows_disagree

    rows = joint_table_disagreements(spec, model) if rows is None else rows
    worst = [(str(r), 1.0) for r in rows if r.spec is not None]
    missing = [r.name for r in rows if r.spec is None]
    if missing:
        worst.append((f"actuators of the model that no joint row names: {', '.join(missing)}", 1.0))
    n = len(rows)
    detail = f"joint table: {rows_disagree(n)} with the model's kinematics" if n else ""
    return RolloutRow("spec_vs_kinematics", float(n), 0.0, n == 0, float(n), float(n) / max(len(spec.joints), 1),
                      float(n), tuple(worst), detail)


def kinematics_changes(spec: Spec, rows) -> list[dict]:
    """The spec edits (`fixed_toml` changes, source "kinematics") that make the joint table the
    derived one: ``to``, ``flip`` and ``side`` of every disagreeing row (`rows`, from
    `joint_table_disagreements`). Empty where a row names no actuator or an actuator has no row:
    rows are not renamed, added or removed."""
    if any(r.spec is None or r.model is None for r in rows):
        return []
    changes = []
    for r in rows:
        want = dict(zip(("to", "flip", "side"), (r.model.partner, r.model.flip, r.model.side)))
        for field, old in zip(("to", "flip", "side"), r.spec):
            if field in r.fields:
                changes.append(dict(kind="joint", name=r.name, field=field, old=old, new=want[field],
                                    source="kinematics"))
    return changes


INIT_GRID = 1e-6
"""Initial observations are compared on this grid: a deterministic entry computed for the two
sides of a mirror-image state differs by rounding (seen: 7.6e-18 against 7.1e-18 in a fingertip's
zero force), which the permutation test on an entry constant in both samples would call a
difference of infinitely many standard deviations. float32 entries below 8 in size are exact to
better than the grid; a real asymmetry of a constant entry (a hand placed 5 cm off its mirror
image) stays."""


def _on_grid(x):
    return np.round(np.asarray(x, np.float64) / INIT_GRID) * INIT_GRID


def rollout_audit(task_or_path, samples: int = 256, policy=None, seed: int = 0, steps: int | None = None,
                  qp: bool = True, env=None, allow_spec_change: bool = False) -> RolloutAudit:
    """Run the rollout audit of one spec (see the module docstring).

    `env`: the environment to sample (default: the registered task of the spec's name): an env
    of your own, or a registered task's name, to audit a spec file that is not that task's own
    (a paper transcription against the runnable task). An env whose observation or action size
    is not the spec's gets a failing ``spec_vs_env_size`` row (and the kinematics row) only.

    Raises:
        SpecError: the spec cannot be read. UnknownEnvError: no env is registered under its name.
        ValueError: `policy` is not a `sym` checkpoint of this task, or (unless `allow_spec_change`)
            was trained under another spec hash (see `load_policy`).
    """
    v = _native()
    spec = load_spec(task_or_path, warn=False)
    ops = spec.operators()
    params = stats = None
    from symrl.envs.mirror import JointTableError, joint_table_disagreements, rows_disagree
    from symrl.policy import net_kwargs

    net = net_kwargs(spec.train)
    if policy is not None:  # before sampling: a bad checkpoint fails fast
        params, stats, net = load_policy(policy, spec, allow_spec_change)
    names = list(v.obs_names(spec.path))
    audit = RolloutAudit(spec, [], samples)
    refused = None
    try:
        if env is None or isinstance(env, str):
            env = _registered_env(env or spec.name)
    except JointTableError as e:  # the env's own spec (this one, or the file its task reads)
        refused, env = e, None
    mjx = env is None or getattr(env, "backend", "jax") == "mjx"
    joint_fix = []
    if mjx:
        disagree = joint_table_disagreements(spec, env.mj_model if env is not None else refused.model)
        audit.rows.append(kinematics_check(spec, None, disagree))
        joint_fix = kinematics_changes(spec, disagree)
    if refused is not None:  # nothing was sampled: the audit fails, whatever the rows above say
        own = Path(refused.spec.path).resolve() == Path(spec.path).resolve()
        which = "this spec" if own else refused.spec.path
        audit.rows.append(_fail("env_builds", f"no rollouts: the env refuses {which} (joint table: "
                                f"{rows_disagree(len(refused.rows))} with the model's kinematics)"))
        if joint_fix:
            audit.changed = joint_fix
            audit.fixed_toml = fixed_toml(standalone_text(spec.path), joint_fix)
        return audit
    if (env.observation_size, env.action_size) != (ops.obs_dim, ops.act_dim):
        audit.rows.append(_fail("spec_vs_env_size", f"the spec has {ops.obs_dim} observation and {ops.act_dim} action "
                                f"entries, the env {env.observation_size} and {env.action_size}"))
        return audit
    if len(spec.generators) == 1:
        d = _physical_checks(audit, spec, ops, env, 0, "", names, samples, seed, steps, mjx)
        _policy_checks(audit, ops, {1: ""}, d, samples, seed, net, params, stats)
        if qp:
            _fit(audit, spec, ops, d, "", names, seed, mjx)
    else:  # each generator through the spec with it first, then the policy under every element of G
        for g, gen in enumerate(spec.generators):
            view, suffix = spec.with_base(gen.name), f"[{gen.name}]"
            if mjx and g:
                rows = joint_table_disagreements(view, env.mj_model, axis=env.mirror_axis(g))
                audit.rows.append(dataclasses.replace(kinematics_check(view, None, rows),
                                                      name=f"spec_vs_kinematics{suffix}"))
                audit.changed += [dict(c, generator=gen.name) for c in kinematics_changes(view, rows)]
            elif mjx:
                audit.rows[0] = dataclasses.replace(audit.rows[0], name=f"spec_vs_kinematics{suffix}")
            dg = _physical_checks(audit, view, view.operators(), env, g, suffix, names, samples, seed, steps, mjx)
            d = dg if g == 0 else d
            if qp:
                _fit(audit, view, view.operators(), dg, suffix, names, seed, mjx)
        _policy_checks(audit, ops, {e: f"[{element_name(spec, e)}]" for e in range(1, ops.group_size)}, d,
                       samples, seed, net, params, stats)
    # the joint rows the model determines replace the operator fit's reading of them, generator by generator
    several = len(spec.generators) > 1
    base = spec.generators[0].name if several else None
    joint_fix = [dict(c, generator=base) if several else c for c in joint_fix]
    for gen in spec.generators:
        name = gen.name if several else None
        if any(c["source"] == "kinematics" and c.get("generator") == name for c in audit.changed + joint_fix):
            audit.changed = [c for c in audit.changed if not (c["kind"] == "joint" and c["source"] == "qp"
                                                              and c.get("generator") == name)]
            prefix = f"{name}: joint " if several else "joint "
            audit.notes = [n for n in audit.notes if not n.startswith(prefix)]  # `_joint_rows`' notes
    audit.changed += joint_fix
    own = [c for c in audit.changed if c.get("generator") in (None, base)]  # rows of [[joints]] and [[obs]]
    if own:
        audit.fixed_toml = fixed_toml(standalone_text(spec.path), own)
    if len(own) < len(audit.changed):
        audit.notes.append("the changes of the [[generators]] rows are listed, not written into the fixed spec: "
                           "edit those rows by hand")
    return audit


def element_name(spec: Spec, e: int) -> str:
    """The group element e's name: its generators' names joined by "·" ("identity" for e = 0)."""
    return "·".join(g.name for i, g in enumerate(spec.generators) if e >> i & 1) or "identity"


def _physical_checks(audit, spec, ops, env, generator, suffix, names, samples, seed, steps, mjx):
    """obs, reward, dynamics and initial-state symmetry of `spec`'s first mirror against the env's mirror
    `generator` (rows named with `suffix`). Returns the sampled pairs."""
    v = _native()
    tol = TOLERANCES["mjx" if mjx else "toy"]
    d = sample_pairs(env, ops, samples, seed, steps if steps is not None else (4 if mjx else 8), generator)
    onehot = list(ops.onehot or ())

    def ms(x):  # M_s with the one-hot left as the env emits it (e_0, in every state)
        y = _mirror_np(x, ops)
        if onehot:
            y[:, onehot] = np.asarray(x)[:, onehot]
        return y

    keep = np.ones(ops.obs_dim, bool)
    if spec.mode == "asymmetric":
        for b in spec.obs:
            if b.kind == "extrinsic":
                keep[spec.block_slice(b.name)] = False
    kn = [n for n, k in zip(names, keep) if k]
    kb = [(spec.obs[b].name, k, spec.obs[b].dim) if b >= 0 else ("onehot", k, len(onehot))
          for (b, k), kept in zip(_entries(spec), keep) if kept]
    paired = _paired(audit, v, samples, tol)
    paired("obs_symmetry" + suffix, d["mobs"], ms(d["obs"]), kn, keep, blocks=kb)
    # eq. 9 claims the mirror of the intrinsic state only: an asymmetric task's reward may tell
    # the hands apart (bimanual-place rewards the right hand's reach), so it is reported, not judged
    paired("reward_symmetry" + suffix, d["mrew"].reshape(-1, 1), d["rew"].reshape(-1, 1), ["reward"],
           info=("asymmetric (eq. 9) task: its reward need not be mirror-invariant"
                 if spec.mode == "asymmetric" else None))
    paired("dynamics_symmetry" + suffix, d["mobs1"], ms(d["obs1"]), kn, keep, blocks=kb)
    half = len(d["init"]) // 2
    init = _on_grid(d["init"])
    audit.rows.append(_row(v.two_sample_check("initial_symmetry" + suffix, init[:half][:, keep],
                                              ms(init[half:])[:, keep], alpha=ALPHA, seed=seed,
                                              entry_names=kn)))
    return d


def _fit(audit, spec, ops, d, suffix, names, seed, mjx):
    """The nearest signed permutation to the sampled pairs `d` of `spec`'s first mirror and the spec rows
    it changes; for a spec of several generators (`suffix`) each change names its generator."""
    v = _native()
    tol = TOLERANCES["mjx" if mjx else "toy"]
    onehot = list(ops.onehot or ())
    # y ≈ M x on physical pairs only (see `sample_pairs`), with the one-hot put in M_s's
    # convention (the env always emits e_0)
    x, y = d["fit_obs"], d["fit_mobs"].copy()
    if onehot:
        y[:, onehot] = x[:, ops.obs_perm[onehot]]
    groups = qp_groups(spec, v)
    if suffix:  # the groups are the joint table's mirror's: joined where this generator maps across them
        groups = _closed_groups(groups, ops.obs_perm)
    res = v.nearest_operator(x, y, np.asarray(ops.obs_perm, np.int64), np.asarray(ops.obs_sign, np.float64),
                             groups)
    fit = {k: (res[k] if isinstance(res[k], (str, float, int)) else None) for k in
           ("status", "objective", "residual_spec", "residual_fit", "rounding_gap")}
    changes, notes = spec_changes(spec, res["perm"], res["sign"], x, y, tol["obs_symmetry"])
    fit["perm"] = [int(p) for p in res["perm"]]
    fit["sign"] = [float(s) for s in res["sign"]]
    if spec.mode == "asymmetric":
        _eq8_probe(audit, spec, ops, d, res, names, v, seed)
        changes = [c for c in changes
                   if not (c["kind"] == "obs"
                           and spec.obs[[b.name for b in spec.obs].index(c["name"])].kind == "extrinsic")]
    if not suffix:
        audit.qp = fit
        audit.notes += notes
        audit.changed = [dict(c, source="qp") for c in changes]
        return
    name = spec.generators[0].name
    audit.qp = {**(audit.qp or {}), name: fit}
    audit.notes += [f"{name}: {n}" for n in notes]
    audit.changed += [dict(c, source="qp", generator=name) for c in changes]


def _closed_groups(groups: list[list[int]], perm) -> list[list[int]]:
    """`groups` with those that `perm` maps into one another joined (union-find), so that each is closed
    under `perm`."""
    root = {i: k for k, g in enumerate(groups) for i in g}
    parent = list(range(len(groups)))

    def find(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for i, k in root.items():
        parent[find(k)] = find(root[int(perm[i])])
    out: dict[int, list[int]] = {}
    for k, g in enumerate(groups):
        out.setdefault(find(k), []).extend(g)
    return sorted(sorted(g) for g in out.values())


def _paired(audit, v, samples, tol):
    """The paired check: a row from `v.paired_check` of (a, b) appended to the audit."""
    def paired(name, a, b, entry_names, mask=None, info=None, blocks=None):
        """`info`: the reason the check is informational (not counted), or None; `blocks`: per
        entry (block, index, dim) (default: each entry a block of its own)."""
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        if a.shape[0] != b.shape[0]:
            a, b = a.reshape(samples, -1), b.reshape(samples, -1)
        if mask is not None:
            a, b = a[:, mask], b[:, mask]
        at, rt = tol.get(name.split("[")[0]) or TOLERANCES["net"][name.split("[")[0]]
        c = v.paired_check(name, a, b, at, entry_names=entry_names, rtol=rt, max_rate=OUTLIER_RATE, alpha=ALPHA)
        row = _row(c, rt, entry_names, blocks or [(n, 0, 1) for n in entry_names])
        audit.rows.append(dataclasses.replace(row, info=True, detail=f"informational: {info}") if info else row)

    return paired


def _policy_checks(audit, ops, suffixes, d, samples, seed, net, params, stats):
    """policy, critic and ratio invariance of `sym` under each group element e of `suffixes` (e: the
    rows' name suffix), at the sampled states and actions of `d`."""
    v = _native()
    paired = _paired(audit, v, samples, {})
    for e, suffix in suffixes.items():
        pt = policy_terms(ops, d["obs"], d["act"], params, stats, seed=seed, net=net, element=e)
        paired("policy_invariance" + suffix, pt["mlogp"], pt["logp"], ["log_prob"])
        paired("critic_invariance" + suffix, pt["mv"], pt["v"], ["value"])
        paired("ratio_invariance" + suffix, pt["mratio"], pt["ratio"], ["ratio"])


def _mirror_np(x, ops):
    return np.asarray(x)[..., ops.obs_perm] * ops.obs_sign


def _eq8_probe(audit, spec, ops, d, res, names, v, seed):
    """Asymmetric mode: pair the extrinsic blocks as the physics does (the fitted operator, i.e.
    the eq. 8 operator) and test whether the initial-state distribution is invariant under it."""
    perm, sign = np.asarray(res["perm"]), np.asarray(res["sign"])
    ext = [b for b in spec.obs if b.kind == "extrinsic"]
    half = len(d["init"]) // 2
    m8 = lambda x: np.asarray(x)[..., perm] * sign  # noqa: E731
    init = _on_grid(d["init"])
    x0, y0 = init[:half], m8(init[half:])
    if ops.onehot is not None:
        i, j = ops.onehot
        y0[:, [i, j]] = y0[:, [j, i]]
    c = v.two_sample_check("initial_symmetry_eq8", x0, y0, alpha=ALPHA, seed=seed, entry_names=names)
    audit.rows.append(dataclasses.replace(_row(c), info=True,
                                          detail="informational: eq. 8 operator on an asymmetric spec"))
    pairs = []
    for b in ext:
        sl = spec.block_slice(b.name)
        tgt = {_entries(spec)[p][0] for p in perm[sl]}
        pairs.append(f"{b.name}->{'/'.join(spec.obs[t].name for t in sorted(tgt))}")
    if c.passed:
        audit.rows.append(_fail("asymmetric_mode", "the eq. 8 operator (" + ", ".join(pairs) + ") leaves the initial "
                                "distribution invariant: the task looks symmetric; use mode = \"symmetric\""))
    else:
        worst = ", ".join(n for n, _ in c.worst[:4])
        audit.notes.append(f"asymmetric (eq. 9) confirmed: with the physical pairing of the extrinsic blocks "
                           f"({', '.join(pairs)}) the initial distribution is not invariant (p={c.p_value:.3g}; "
                           f"{worst}); these blocks admit no permutation")
