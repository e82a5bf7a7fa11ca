"""The Rust verifier's rollout checks and its nearest-operator QP against Python baselines.

    PYTHONPATH=. python bench/verify_bench.py [--repeats 3] [--out bench/records/verify_cpu.md]

Needs cvxpy for the QP baseline (a benchmark-only dependency: ``pip install -e '.[bench]'``).

Data: humanoid-run's spec, whose observation is 110 entries plus the 2-entry side one-hot (112
columns). Synthetic samples stand in for rollouts (the checks only see arrays): x ~ N(0, 1), its
mirror y = M x with M the spec's M_s, plus 1e-6 noise where a paired check compares two
computations of the same number.

1. Rollout checks on 100,000 samples, as `symrl audit` runs them: obs_symmetry and
   dynamics_symmetry (paired, 112 entries each) and reward_symmetry (paired, 1 entry), through
   `symrl._verify.paired_check` (array conversion included) against a vectorised numpy
   implementation of the same statistics (per-sample max of |a-b| - rtol|b|, its mean and
   nearest-rank p99, the 5 worst entries by their max). Same inputs, results compared.
   The energy-distance two-sample test (initial_symmetry) costs O((N+M)^2) in time and memory, so
   it runs on the audit's scale instead (2 x 1,000 samples, 200 permutations), against numpy with
   the distance matrix from BLAS and all permutations as one matrix product.
2. The nearest symmetric operator from 10,000 samples: `symrl._verify.nearest_operator` against
   cvxpy + Clarabel from Python on the same QP per group (variables P+, P- >= 0, rows and columns of
   P+ + P- summing to 1, objective ||M L||_F^2 - 2<M, B> + lam ||M - M_spec||_F^2 with C = L L^T),
   rounded by scipy's linear_sum_assignment. Groups: `symrl.audit.rollout.qp_groups`. Planted
   truth: two joints' targets swapped (q, qdot and the previous action) and one block's flip.
   Then a "wide" spec: 110 entries with one 100-entry group of plain blocks, solved as one group
   and as split by `obs_groups` (MAX_GROUP).

Timings are the fastest of --repeats runs (the machine is shared).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from records_index import RECORDS, today

ROOT = Path(__file__).resolve().parents[1]
N_CHECK = 100_000
N_QP = 10_000
N_TWO = 1_000
ATOL, RTOL = 1e-3, 1e-3


def best(f, repeats):
    """(fastest wall seconds, result of the last call)."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


# --- numpy baselines -----------------------------------------------------------------------------

def np_paired(a, b, atol, rtol):
    e = np.abs(a - b) - rtol * np.abs(b)
    e[np.isnan(e)] = np.inf
    per_sample, per_entry = e.max(axis=1), e.max(axis=0)
    n = len(per_sample)
    p99 = np.partition(per_sample, min(max(math.ceil(0.99 * n), 1), n) - 1)[min(max(math.ceil(0.99 * n), 1), n) - 1]
    worst = np.argsort(-per_entry, kind="stable")[:5]
    residual = per_sample.max()
    return dict(residual=residual, mean=per_sample.mean(), p99=p99, worst=worst, passed=residual <= atol)


def np_two_sample(x, y, alpha=0.01, permutations=200, seed=0):
    n, m = len(x), len(y)
    z = np.vstack([x, y])
    vp = z.var(axis=0, ddof=1)
    z = z * np.where(vp > 0, 1 / np.sqrt(np.where(vp > 0, vp, 1)), 1.0)
    sq = (z * z).sum(axis=1)
    dist = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2 * z @ z.T, 0.0))
    np.fill_diagonal(dist, 0.0)
    total = dist.sum()
    rng = np.random.default_rng(seed)
    labels = np.zeros((n + m, permutations + 1))
    labels[:n, 0] = 1
    for k in range(1, permutations + 1):
        labels[rng.permutation(n + m)[:n], k] = 1
    dl = dist @ labels  # row sums of D over each labelling's x columns
    sxx = (labels * dl).sum(axis=0)
    syy = ((1 - labels) * (dist.sum(axis=1)[:, None] - dl)).sum(axis=0)
    sxy = (total - sxx - syy) / 2
    e = 2 * sxy / (n * m) - sxx / n**2 - syy / m**2
    observed, null = e[0], e[1:]
    p = (1 + np.sum(null >= observed - 1e-12 * max(abs(observed), 1))) / (1 + permutations)
    return dict(energy=observed, p=p, passed=p >= alpha)


def cvxpy_nearest(x, y, spec_perm, spec_sign, groups, lam=1e-3):
    import cvxpy as cp
    from scipy.optimize import linear_sum_assignment

    perm, sign = np.array(spec_perm), np.array(spec_sign, float)
    n = len(x)
    status, objective = "optimal", 0.0
    for g in groups:
        g = np.asarray(g)
        k = len(g)
        xg, yg = x[:, g], y[:, g]
        c = xg.T @ xg / n
        b = yg.T @ xg / n
        local = {e: i for i, e in enumerate(g)}
        ms = np.zeros((k, k))
        for a, j in enumerate(g):
            ms[a, local[spec_perm[j]]] = spec_sign[j]
        w, v = np.linalg.eigh(c)
        half = v * np.sqrt(np.maximum(w, 0.0))  # C = half half^T
        pp, pm = cp.Variable((k, k), nonneg=True), cp.Variable((k, k), nonneg=True)
        m = pp - pm
        s = pp + pm
        obj = cp.sum_squares(m @ half) - 2 * cp.sum(cp.multiply(m, b)) + lam * cp.sum_squares(m - ms)
        prob = cp.Problem(cp.Minimize(obj), [cp.sum(s, axis=1) == 1, cp.sum(s, axis=0) == 1])
        prob.solve(solver=cp.CLARABEL)
        if prob.status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"cvxpy: {prob.status}")
        if prob.status != "optimal":
            status = prob.status
        objective += prob.value + (yg * yg).sum() / n  # the lam term is in prob.value
        mv = pp.value - pm.value
        rows, cols = linear_sum_assignment(-np.abs(mv))
        for a, bcol in zip(rows, cols):
            perm[g[a]] = g[bcol]
            sign[g[a]] = -1.0 if mv[a, bcol] < 0 else 1.0
    return dict(perm=perm, sign=sign, status=status, objective=objective)


# --- the benchmark ---------------------------------------------------------------------------------

def planted(spec, ops):
    """The spec's M_s with two joints' targets swapped and one block's flip changed."""
    perm, sign = ops.obs_perm.copy(), ops.obs_sign.astype(float).copy()
    j0 = next(i for i, j in enumerate(spec.joints) if j.side == "L")
    j1 = next(i for i, j in enumerate(spec.joints) if j.side == "L" and i != j0)
    p0, p1 = spec.joints[j0].to, spec.joints[j1].to
    for b in spec.obs:
        if b.joints:
            o = spec.block_slice(b.name).start
            # j0 <-> p1 and j1 <-> p0 instead of j0 <-> p0 and j1 <-> p1
            perm[o + j0], perm[o + j1] = o + p1, o + p0
            perm[o + p1], perm[o + p0] = o + j0, o + j1
    blk = next(b for b in spec.obs if not b.joints and b.to == spec.obs.index(b))
    sl = spec.block_slice(blk.name)
    sign[sl.start] *= -1
    return perm, sign, blk.name


def wide_spec_text():
    rows = ['[task]\nname = "wide"\nmode = "symmetric"\nside_onehot = false\n']
    for name, side, to in [("l0", "L", "r0"), ("l1", "L", "r1"), ("r0", "R", "l0"), ("r1", "R", "l1"),
                           ("waist", "L+R", "waist")]:
        rows.append(f'[[joints]]\nname = "{name}"\nside = "{side}"\nflip = 1\nto = "{to}"\n')
    rows.append('[[obs]]\nname = "q"\ndim = 5\nkind = "intrinsic"\njoints = true\n')
    for a, b in (("f_L", "f_R"), ("f_R", "f_L")):
        rows.append(f'[[obs]]\nname = "{a}"\ndim = 50\nkind = "intrinsic"\nflip = [1, 7]\nto = "{b}"\n')
    rows.append('[[obs]]\nname = "w"\ndim = 5\nkind = "intrinsic"\nflip = [0]\n')
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / RECORDS / "verify_cpu.md"))
    ap.add_argument("--skip-wide-cvxpy", action="store_true", help="skip cvxpy on the 100-entry group")
    args = ap.parse_args(argv)

    import symrl._verify as v
    from symrl.audit.rollout import qp_groups
    from symrl.symmetry import load_spec

    load0 = os.getloadavg()[0]
    spec = load_spec("humanoid-run", warn=False)
    ops = spec.operators()
    d = ops.obs_dim
    rng = np.random.default_rng(0)
    lines = []

    # 1. rollout checks ----------------------------------------------------------------------
    # As the audit hands them over: the env's mirrored obs (C order) and numpy's M_s obs
    # (x[:, perm] * sign: Fortran order), both through the audit's block mask `[:, keep]`
    # (all True here), which leaves both in Fortran order.
    keep = np.ones(d, bool)
    x = rng.normal(size=(N_CHECK, d))
    b_obs = x[:, ops.obs_perm] * ops.obs_sign
    a_obs_c = np.ascontiguousarray(b_obs + 1e-6 * rng.normal(size=b_obs.shape))
    a_obs, b_obs = a_obs_c[:, keep], b_obs[:, keep]
    x1 = rng.normal(size=(N_CHECK, d))
    b_dyn = x1[:, ops.obs_perm] * ops.obs_sign
    a_dyn = np.ascontiguousarray(b_dyn + 1e-6 * rng.normal(size=b_dyn.shape))
    a_dyn[123, 7] += 0.5  # one entry off: the check must fail and name it
    a_dyn, b_dyn = a_dyn[:, keep], b_dyn[:, keep]
    layouts = "/".join("F" if z.flags.f_contiguous else "C" for z in (a_obs, b_obs))
    r = rng.normal(size=(N_CHECK, 1))
    r_m = r + 1e-6 * rng.normal(size=r.shape)
    names = list(v.obs_names(spec.path))
    pairs = [("obs_symmetry", a_obs, b_obs, names), ("dynamics_symmetry", a_dyn, b_dyn, names),
             ("reward_symmetry", r_m, r, ["reward"])]

    def rust_checks():
        return [v.paired_check(nm, a, b, ATOL, entry_names=en, rtol=RTOL) for nm, a, b, en in pairs]

    def numpy_checks():
        return [np_paired(a, b, ATOL, RTOL) for _, a, b, _ in pairs]

    t_rust, rr = best(rust_checks, args.repeats)
    t_np, nr = best(numpy_checks, args.repeats)
    rows = []
    for (nm, a, b, en), c, npr in zip(pairs, rr, nr):
        assert math.isclose(c.residual, npr["residual"], rel_tol=1e-12, abs_tol=1e-15), (nm, c.residual, npr)
        assert math.isclose(c.mean, npr["mean"], rel_tol=1e-9) and math.isclose(c.p99, npr["p99"], rel_tol=1e-12)
        assert [w[0] for w in c.worst] == [en[j] for j in npr["worst"]], nm
        assert c.passed == bool(npr["passed"])
        t1, _ = best(lambda: v.paired_check(nm, a, b, ATOL, entry_names=en, rtol=RTOL), args.repeats)
        t2, _ = best(lambda: np_paired(a, b, ATOL, RTOL), args.repeats)
        rows.append(f"| {nm} | {a.shape[0]:,} x {a.shape[1]} | {'PASS' if c.passed else 'FAIL'} "
                    f"| {c.residual:.3g} | {t1 * 1e3:.0f} | {t2 * 1e3:.0f} | {t2 / t1:.1f}x |")
    rows.append(f"| **all three** | | | | **{t_rust * 1e3:.0f}** | **{t_np * 1e3:.0f}** | **{t_np / t_rust:.1f}x** |")
    # the same obs check on arrays of two memory orders (C vs Fortran: the verifier transposes tiles)
    t1, c_mixed = best(lambda: v.paired_check("obs_symmetry", a_obs_c, b_obs, ATOL, entry_names=names, rtol=RTOL),
                       args.repeats)
    t2, _ = best(lambda: np_paired(a_obs_c, b_obs, ATOL, RTOL), args.repeats)
    assert c_mixed.residual == rr[0].residual
    rows.append(f"| obs_symmetry, C vs Fortran order | {N_CHECK:,} x {d} | {'PASS' if c_mixed.passed else 'FAIL'} "
                f"| {c_mixed.residual:.3g} | {t1 * 1e3:.0f} | {t2 * 1e3:.0f} | {t2 / t1:.1f}x |")

    xi = rng.normal(size=(N_TWO, d))
    yi = rng.normal(size=(N_TWO, d)) + 0.05
    t_two_r, tr = best(lambda: v.two_sample_check("initial_symmetry", xi, yi, alpha=0.01, seed=0), args.repeats)
    t_two_n, tn = best(lambda: np_two_sample(xi, yi), args.repeats)
    assert math.isclose(tr.residual, tn["energy"], rel_tol=1e-9), (tr.residual, tn["energy"])

    # 2. QP --------------------------------------------------------------------------------------
    tp, ts, flipped = planted(spec, ops)
    xq = rng.normal(size=(N_QP, d))
    yq = xq[:, tp] * ts + 1e-3 * rng.normal(size=xq.shape)
    groups = qp_groups(spec, v)
    sp, ss = np.asarray(ops.obs_perm, np.int64), np.asarray(ops.obs_sign, float)
    t_qp_r, qr = best(lambda: v.nearest_operator(xq, yq, sp, ss, groups), args.repeats)
    try:
        import cvxpy  # noqa: F401
        t_qp_c, qc = best(lambda: cvxpy_nearest(xq, yq, sp, ss, groups), args.repeats)
    except ImportError:
        t_qp_c, qc = None, None
    rust_ok = np.array_equal(qr["perm"], tp) and np.array_equal(qr["sign"], ts)
    cv_ok = qc is not None and np.array_equal(qc["perm"], tp) and np.array_equal(qc["sign"], ts)

    # the wide spec: one 100-entry group, unsplit vs split
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        wp = Path(tmp) / "wide.toml"
        wp.write_text(wide_spec_text())
        wspec = load_spec(str(wp), warn=False)
        wops = wspec.operators()
        wgroups = [list(g) for g in v.obs_groups(str(wp))]
    wd = wops.obs_dim
    wtp, wts = wops.obs_perm.copy(), wops.obs_sign.astype(float).copy()
    wts[5 + 3] *= -1
    wts[55 + 3] *= -1
    xw = rng.normal(size=(N_QP, wd))
    yw = xw[:, wtp] * wts + 1e-3 * rng.normal(size=xw.shape)
    wsp, wss = np.asarray(wops.obs_perm, np.int64), np.asarray(wops.obs_sign, float)
    unsplit = [g for g in wgroups if g[0] < 5] + [list(range(5, 105))] + [g for g in wgroups if g[0] >= 105]
    t_w_split, wr = best(lambda: v.nearest_operator(xw, yw, wsp, wss, wgroups), args.repeats)
    t_w_one, wr1 = best(lambda: v.nearest_operator(xw, yw, wsp, wss, unsplit), 1)
    w_ok = np.array_equal(wr["perm"], wtp) and np.array_equal(wr["sign"], wts)
    w1_ok = np.array_equal(wr1["perm"], wtp) and np.array_equal(wr1["sign"], wts)
    if t_qp_c is not None and not args.skip_wide_cvxpy:
        t_w_c, wc = best(lambda: cvxpy_nearest(xw, yw, wsp, wss, unsplit), 1)
        wc_ok = np.array_equal(wc["perm"], wtp) and np.array_equal(wc["sign"], wts)
        t_w_cs, wcs = best(lambda: cvxpy_nearest(xw, yw, wsp, wss, wgroups), args.repeats)
        wcs_ok = np.array_equal(wcs["perm"], wtp) and np.array_equal(wcs["sign"], wts)
    else:
        t_w_c = t_w_cs = None
        wc_ok = wcs_ok = False

    # report -------------------------------------------------------------------------------------
    import clarabel
    import scipy

    try:
        import cvxpy as cp
        cv_version = cp.__version__
    except ImportError:
        cv_version = "not installed"
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor())
    largest = max(map(len, groups))
    fmt = lambda t: "-" if t is None else f"{t:.2f}"  # noqa: E731
    lines = [
        "# Rust verifier vs Python baselines (CPU)",
        "",
        "Command (from the repository root; cvxpy from the `bench` extra):",
        "",
        "```bash",
        f"PYTHONPATH=. .venv/bin/python bench/verify_bench.py --repeats {args.repeats}",
        "```",
        "",
        f"Date: {today()}.",
        "",
        f"Machine: {cpu}, {os.cpu_count()} logical cores, Python {platform.python_version()}, numpy "
        f"{np.__version__}, scipy {scipy.__version__}, cvxpy {cv_version}, clarabel (Python) "
        f"{getattr(clarabel, '__version__', '?')}; symrl._verify {v.__version__} "
        "(release build, clarabel 0.11 in Rust). "
        f"Load average before/after: {load0:.1f} / {os.getloadavg()[0]:.1f} (shared machine; fastest of "
        f"{args.repeats} runs, single runs where marked).",
        "",
        f"Data: humanoid-run's spec, {d} columns (110 observation entries + the side one-hot); synthetic "
        "samples (see the script's docstring). Rust timings are of the Python call (arrays are read in "
        f"place, C or Fortran order). The paired checks get their arrays as the audit passes them ({layouts} order).",
        "",
        f"## Rollout checks, {N_CHECK:,} samples (target: < 1 s and >= 5x numpy)",
        "",
        "| check | samples x entries | outcome | residual | Rust (ms) | numpy (ms) | speed-up |",
        "|---|---|---|---:|---:|---:|---:|",
        *rows,
        "",
        "Rust and numpy agree on every statistic (residual, mean, p99, the 5 worst entries, pass/fail);"
        " the dynamics row has one planted 0.5 error, found and named by both.",
        "",
        f"Two-sample energy test (initial_symmetry) at the audit's scale, {N_TWO:,} vs {N_TWO:,} samples x {d}, "
        f"200 permutations: Rust {t_two_r:.2f} s, numpy {t_two_n:.2f} s (BLAS distance matrix, permutations as "
        f"one matrix product): {t_two_n / t_two_r:.1f}x. Same energy distance ({tr.residual:.6g}); p = "
        f"{tr.p_value:.3g} (Rust) / {tn['p']:.3g} (numpy; another permutation stream). It is O((N+M)^2) in time and "
        "memory in both, so it is not run at 100k samples (a 200k x 200k distance matrix).",
        "",
        f"## Nearest symmetric operator, {N_QP:,} samples (target: < 30 s; baseline cvxpy + Clarabel)",
        "",
        "| case | groups (largest) | Rust (s) | cvxpy + Clarabel (s) | speed-up | recovered (Rust / cvxpy) |",
        "|---|---|---:|---:|---:|---|",
        f"| humanoid-run, planted: 2 joints' targets swapped, `{flipped}` flip | {len(groups)} ({largest}) | "
        f"{t_qp_r:.2f} | {fmt(t_qp_c)} | {'-' if t_qp_c is None else f'{t_qp_c / t_qp_r:.1f}x'} | "
        f"{'yes' if rust_ok else 'NO'} / {'yes' if cv_ok else ('-' if qc is None else 'NO')} |",
        f"| wide (110 entries), one 100-entry group, split by `obs_groups` | {len(wgroups)} "
        f"({max(map(len, wgroups))}) | {t_w_split:.2f} | {fmt(t_w_cs)} | "
        f"{'-' if t_w_cs is None else f'{t_w_cs / t_w_split:.1f}x'} | {'yes' if w_ok else 'NO'} / "
        f"{'-' if t_w_cs is None else 'yes' if wcs_ok else 'NO'} |",
        f"| wide, the 100-entry group solved whole (single run) | {len(unsplit)} (100) | {t_w_one:.2f} | "
        f"{fmt(t_w_c)} | {'-' if t_w_c is None else f'{t_w_c / t_w_one:.1f}x'} | {'yes' if w1_ok else 'NO'} / "
        f"{'-' if t_w_c is None else 'yes' if wc_ok else 'NO'} |",
        "",
        f"QP objective (relaxed, summed over groups): Rust {qr['objective']:.6g}"
        + ("" if qc is None else f", cvxpy {qc['objective']:.6g}") + f"; solver status {qr['status']}. The "
        "lambda terms differ: Rust weighs each row's pull towards the spec by that row's E[y_a^2] "
        "(verify/src/qp.rs), the cvxpy baseline uses one lambda for all rows.",
        "",
        "Reading the numbers:",
        "",
        "- The paired checks meet the target when both arrays come in one memory order, as the audit "
        "passes them; with one C and one Fortran array the verifier transposes tiles (~4x slower, still "
        "faster than numpy).",
        "- The two-sample test is slower than numpy/OpenBLAS here (single-threaded faer product and exact "
        "distances against a 2-thread BLAS and the Gram-matrix distances); at the audit's default "
        "2 x 256 samples it takes ~15 ms.",
        "- The QP is far under its target at humanoid-run's group sizes (<= 21). One 100-entry group costs "
        "~6 s in Rust and ~2x that through cvxpy (the solve grows as ~g^4); `obs_groups` splits such a "
        "plain-block group by offset, which keeps every `to`/`flip` row recoverable.",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
