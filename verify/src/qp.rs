//! Nearest symmetric operator (issue #5): the signed permutation that best maps sampled
//! observations `x_i` onto their mirrored counterparts `y_i`, found by a convex QP (Clarabel)
//! over the relaxation of signed permutation matrices, then rounded.
//!
//! Per group `G` (`g` entries that may permute among themselves) the variables are the `g × g`
//! matrices `P⁺, P⁻ ≥ 0` with `M = P⁺ − P⁻`, and the rows and columns of `P⁺ + P⁻` each sum to 1
//! (the convex hull of signed permutations). The objective is
//!
//! ```text
//! (1/N) Σ_i ‖M x_i − y_i‖² + Σ_a λ_a ‖M_a − M_spec,a‖²
//!   = tr(M C Mᵀ) − 2 tr(M Bᵀ) + (1/N) Σ_i ‖y_i‖² + Σ_a λ_a ‖M_a − M_spec,a‖²,
//! C = (1/N) Σ_i x_i x_iᵀ,  B = (1/N) Σ_i y_i x_iᵀ     (restricted to G),
//! ```
//!
//! with row `a`'s weight `λ_a = λ · max(E[y_a²], 10⁻³ · mean_G E[y²])`: the pull towards the spec
//! is relative to the row's own spread, so that a wrong sign on an entry that moves little (a hip
//! angle of 0.03 rad) is corrected as readily as one on a large entry (with one λ for all rows, the
//! spec won there). The QP's Hessian in `vec(M)` (row-major) is `2 (I_g ⊗ C + diag(λ_a) ⊗ I_g)`;
//! the data enter only through `C`, `B` and `E[y_a²]`. The relaxed `M` is rounded by a
//! maximum-weight assignment (Hungarian) on `|M|`, the sign taken from `M` at the chosen entries.
//!
//! Complexity per group: `2g²` variables, `2g − 1` equalities, `2g²` sign constraints and about
//! `2g³` Hessian nonzeros (dense `g × g` blocks per row of `M`); forming `C`, `B` costs
//! `O(N g²)`; the rounding `O(g³)`. Entries of different groups never map to each other, so the
//! cost is the sum over groups, and entries outside every group keep the spec's mapping. The
//! solve grows as ~g⁴ (measured with N = 2000: g = 60 1.0 s, 80 3.2 s, 110 9.9 s, 130 18 s), so
//! [`obs_groups`] splits a group of more than [`MAX_GROUP`] entries of plain (not joint-indexed)
//! blocks into one group per in-block offset: a plain block maps entry `i` to entry `i` of its
//! `to` block, so a `to` or `flip` row is still found; only maps between offsets, which no spec
//! row can express, are left out. A joint-indexed block of more than `MAX_GROUP` joints stays one
//! group (its joint `to` rows permute within it): it is solved, slowly, up to [`MAX_SOLVE_GROUP`]
//! entries.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};

use faer::MatRef;

use crate::error::VerifyError;
use crate::rollout::first_non_finite;

/// Largest group [`obs_groups`] forms from plain blocks before splitting it by in-block offset.
pub const MAX_GROUP: usize = 60;

/// The rounded operator found from data, next to the spec's.
#[derive(Debug, Clone, PartialEq)]
pub struct NearestOperator {
    /// `(M y)_j = sign[j] · y[perm[j]]`, as the spec's operators.
    pub perm: Vec<usize>,
    pub sign: Vec<f64>,
    /// The worst solver status over the groups: `"Solved"` or `"AlmostSolved"`.
    pub status: String,
    /// The relaxed QP's optimum, summed over groups (constants included, so it is
    /// `(1/N) Σ_i ‖M x_i − y_i‖²` over the grouped entries plus the λ term).
    pub objective: f64,
    /// `(1/N) Σ_i ‖M_spec x_i − y_i‖²` over all entries.
    pub residual_spec: f64,
    /// The same for the rounded operator.
    pub residual_fit: f64,
    /// Max over grouped rows of `1 − |M_relaxed[j, perm[j]]|`: 0 when the relaxation is tight.
    pub rounding_gap: f64,
    /// Entries whose mapping changed: `(index, spec_perm, spec_sign, new_perm, new_sign)`.
    pub changed: Vec<(usize, usize, f64, usize, f64)>,
}

/// Largest group [`nearest_operator`] solves: one QP of `g` entries has `2g²` variables and ~`2g³`
/// Hessian nonzeros, and its solve grows as ~g⁴ (about 4 minutes at 256 entries on a 2-core
/// CPU); a larger group is an input error, before anything is allocated for it.
pub const MAX_SOLVE_GROUP: usize = 256;

/// The solver settings of [`nearest_operator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpOptions {
    /// Weight λ (finite, ≥ 0) of `‖M − M_spec‖_F²` (pulls ties towards the spec), relative to
    /// each row's `E[y_a²]` (see the module doc).
    pub lambda: f64,
    /// Clarabel's iteration limit.
    pub max_iter: u32,
}

impl Default for QpOptions {
    fn default() -> Self {
        QpOptions {
            lambda: 1e-3,
            max_iter: 200,
        }
    }
}

impl QpOptions {
    /// λ is finite and ≥ 0.
    pub fn validate(&self) -> Result<(), VerifyError> {
        if !(self.lambda >= 0.0 && self.lambda.is_finite()) {
            return Err(input(format!(
                "lambda = {} must be finite and ≥ 0",
                self.lambda
            )));
        }
        Ok(())
    }
}

/// The inputs of [`nearest_operator`]: paired samples, the spec's operator on their entries, the
/// groups to solve and the solver settings.
///
/// `x` and `y` are faer views of any strides (numpy's C and Fortran arrays are read in place).
/// [`NearestOperatorInput::new`] takes the default [`QpOptions`]; override them with
/// `NearestOperatorInput { options: QpOptions { lambda: 1e-2, ..Default::default() }, ..input }`.
#[derive(Debug, Clone, Copy)]
pub struct NearestOperatorInput<'a> {
    /// `N × d` samples `x_i`.
    pub x: MatRef<'a, f64>,
    /// `N × d` samples `y_i ≈ M x_i` (the mirrored counterparts).
    pub y: MatRef<'a, f64>,
    /// The spec's operator on the `d` entries, `(M_spec x)_j = spec_sign[j] · x[spec_perm[j]]`:
    /// a permutation of `0..d`.
    pub spec_perm: &'a [usize],
    /// ±1 per entry.
    pub spec_sign: &'a [f64],
    /// Disjoint lists of entry indices, each closed under `spec_perm` and of at most
    /// [`MAX_SOLVE_GROUP`] entries; entries outside every group keep the spec's mapping.
    pub groups: &'a [Vec<usize>],
    /// λ and the iteration limit.
    pub options: QpOptions,
}

fn input(msg: String) -> VerifyError {
    VerifyError::Input(msg)
}

impl<'a> NearestOperatorInput<'a> {
    /// The problem with the default [`QpOptions`].
    pub fn new(
        x: MatRef<'a, f64>,
        y: MatRef<'a, f64>,
        spec_perm: &'a [usize],
        spec_sign: &'a [f64],
        groups: &'a [Vec<usize>],
    ) -> Self {
        NearestOperatorInput {
            x,
            y,
            spec_perm,
            spec_sign,
            groups,
            options: QpOptions::default(),
        }
    }

    /// Shapes, finite samples, the spec's operator (a signed permutation of the `d` entries), the
    /// options, and groups that are disjoint, in range, closed under `spec_perm` and at most
    /// [`MAX_SOLVE_GROUP`] entries each.
    pub fn validate(&self) -> Result<(), VerifyError> {
        let NearestOperatorInput {
            x,
            y,
            spec_perm,
            spec_sign,
            groups,
            options,
        } = *self;
        let (n, d) = x.shape();
        if d == 0 {
            return Err(input("x: d must be positive".into()));
        }
        if y.shape() != (n, d) {
            return Err(input(format!(
                "y: {} × {} samples but x has {n} × {d}",
                y.nrows(),
                y.ncols()
            )));
        }
        if n == 0 {
            return Err(input("x: no samples".into()));
        }
        for (w, v) in [("x", x), ("y", y)] {
            if let Some((i, j)) = first_non_finite(v) {
                return Err(input(format!("{w}[{i}, {j}] is not finite")));
            }
        }
        if spec_perm.len() != d || spec_sign.len() != d {
            return Err(input(format!(
                "spec_perm/spec_sign: lengths {}/{} for d = {d}",
                spec_perm.len(),
                spec_sign.len()
            )));
        }
        let mut seen = vec![false; d];
        for (j, &p) in spec_perm.iter().enumerate() {
            if p >= d || seen[p] {
                return Err(input(format!(
                    "spec_perm[{j}] = {p} is out of range or repeated"
                )));
            }
            seen[p] = true;
        }
        if let Some(j) = spec_sign.iter().position(|s| s.abs() != 1.0) {
            return Err(input(format!(
                "spec_sign[{j}] = {} is not ±1",
                spec_sign[j]
            )));
        }
        options.validate()?;
        let mut group_of = vec![usize::MAX; d];
        for (k, g) in groups.iter().enumerate() {
            if g.is_empty() {
                return Err(input(format!("groups[{k}] is empty")));
            }
            if g.len() > MAX_SOLVE_GROUP {
                return Err(input(format!(
                    "groups[{k}] has {} entries, more than the {MAX_SOLVE_GROUP} one QP may take \
                     (its solve grows as ~g⁴): split it",
                    g.len()
                )));
            }
            for &j in g {
                if j >= d {
                    return Err(input(format!(
                        "groups[{k}]: index {j} out of range (d = {d})"
                    )));
                }
                if group_of[j] != usize::MAX {
                    return Err(input(format!(
                        "groups[{k}]: index {j} is already in groups[{}]",
                        group_of[j]
                    )));
                }
                group_of[j] = k;
            }
        }
        for (k, g) in groups.iter().enumerate() {
            for &j in g {
                if group_of[spec_perm[j]] != k {
                    return Err(input(format!(
                        "groups[{k}]: spec_perm maps {j} to {}, outside the group",
                        spec_perm[j]
                    )));
                }
            }
        }
        Ok(())
    }
}

/// `(1/N) Σ_i ‖M x_i − y_i‖²` of the signed permutation `(perm, sign)` on `N × d` samples.
pub fn residual(x: MatRef<'_, f64>, y: MatRef<'_, f64>, perm: &[usize], sign: &[f64]) -> f64 {
    let (n, d) = x.shape();
    let mut s = 0.0;
    for i in 0..n {
        for j in 0..d {
            s += (sign[j] * x[(i, perm[j])] - y[(i, j)]).powi(2);
        }
    }
    s / n as f64
}

/// Finds the signed permutation nearest to the data within each group (see the module doc).
///
/// Errors: [`VerifyError::Input`] when [`NearestOperatorInput::validate`] rejects the input;
/// [`VerifyError::Solver`] when Clarabel's status is anything but `Solved` / `AlmostSolved` (the
/// solution is never read then).
pub fn nearest_operator(
    problem: &NearestOperatorInput<'_>,
) -> Result<NearestOperator, VerifyError> {
    problem.validate()?;
    let NearestOperatorInput {
        x,
        y,
        spec_perm,
        spec_sign,
        groups,
        ..
    } = *problem;
    let d = x.ncols();
    let mut perm = spec_perm.to_vec();
    let mut sign = spec_sign.to_vec();
    let mut objective = 0.0;
    let mut worst = SolverStatus::Solved;
    let mut gap: f64 = 0.0;
    for (k, g) in groups.iter().enumerate() {
        let sol = solve_group(problem, g)
            .map_err(|s| VerifyError::Solver(format!("groups[{k}] ({} entries): {s}", g.len())))?;
        if sol.status == SolverStatus::AlmostSolved {
            worst = SolverStatus::AlmostSolved;
        }
        objective += sol.objective;
        let gs = g.len();
        let cost: Vec<f64> = sol.m.iter().map(|v| -v.abs()).collect();
        let cols = assignment(&cost, gs);
        for (a, &b) in cols.iter().enumerate() {
            let v = sol.m[a * gs + b];
            perm[g[a]] = g[b];
            sign[g[a]] = if v < 0.0 { -1.0 } else { 1.0 };
            gap = gap.max(1.0 - v.abs());
        }
    }
    let changed = (0..d)
        .filter(|&j| perm[j] != spec_perm[j] || sign[j] != spec_sign[j])
        .map(|j| (j, spec_perm[j], spec_sign[j], perm[j], sign[j]))
        .collect();
    Ok(NearestOperator {
        residual_spec: residual(x, y, spec_perm, spec_sign),
        residual_fit: residual(x, y, &perm, &sign),
        perm,
        sign,
        status: format!("{worst:?}"),
        objective,
        rounding_gap: gap.max(0.0),
        changed,
    })
}

/// A sparse matrix under construction, as `(row, col, value)` triplets.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, row: usize, col: usize, val: f64) {
        self.rows.push(row);
        self.cols.push(col);
        self.vals.push(val);
    }

    fn into_csc(self, m: usize, n: usize) -> CscMatrix<f64> {
        CscMatrix::new_from_triplets(m, n, self.rows, self.cols, self.vals)
    }
}

struct GroupSolution {
    /// Relaxed `M` on the group, `g × g` row-major (local indices).
    m: Vec<f64>,
    objective: f64,
    status: SolverStatus,
}

/// Builds and solves the QP of one group of a validated problem; `Err` carries the solver status
/// (or setup error).
fn solve_group(
    problem: &NearestOperatorInput<'_>,
    group: &[usize],
) -> Result<GroupSolution, String> {
    let NearestOperatorInput {
        x,
        y,
        spec_perm,
        spec_sign,
        options: opts,
        ..
    } = *problem;
    let n = x.nrows();
    let g = group.len();
    let gg = g * g;
    let local = |j: usize| {
        group
            .iter()
            .position(|&e| e == j)
            .expect("validated: closed group")
    };
    // Gram matrices of the group and each row's E[y_a²], scaled by 1/N below; a sample's group
    // entries are gathered first (the views may be of any stride).
    let mut c = vec![0.0; gg];
    let mut bm = vec![0.0; gg];
    let mut yy = 0.0;
    let mut ysq = vec![0.0; g];
    let (mut xg, mut yg) = (vec![0.0; g], vec![0.0; g]);
    for i in 0..n {
        for (a, &e) in group.iter().enumerate() {
            xg[a] = x[(i, e)];
            yg[a] = y[(i, e)];
        }
        for a in 0..g {
            let (xa, ya) = (xg[a], yg[a]);
            yy += ya * ya;
            ysq[a] += ya.powi(2);
            for b in 0..g {
                c[a * g + b] += xa * xg[b];
                bm[a * g + b] += ya * xg[b];
            }
        }
    }
    // Row a's pull towards the spec, λ_a = λ · max(E[y_a²], 1e-3 · scale) with scale the group's
    // mean E[y²]: relative to the row's own data, so that an entry of small spread (a joint that
    // moves little) is fitted as readily as a large one. The data are divided by `scale` (a common
    // factor: y ≈ M x is unchanged) so that the solver sees O(1) values whatever the units.
    let inv_n = 1.0 / n as f64;
    let scale = match ysq.iter().sum::<f64>() * inv_n / g as f64 {
        m if m > 0.0 && m.is_finite() => m,
        _ => 1.0,
    };
    let inv = inv_n / scale;
    c.iter_mut().chain(bm.iter_mut()).for_each(|v| *v *= inv);
    yy *= inv;
    let lam: Vec<f64> = ysq
        .iter()
        .map(|v| opts.lambda * (v * inv).max(1e-3))
        .collect();
    let mut s = vec![0.0; gg];
    for (a, &j) in group.iter().enumerate() {
        s[a * g + local(spec_perm[j])] = spec_sign[j];
    }

    // Hessian in z = [vec P⁺; vec P⁻] (upper triangle): [[H, −H], [−H, H]],
    // H = 2(I ⊗ C + diag(λ_a) ⊗ I).
    let h = |a: usize, b: usize, cc: usize| {
        2.0 * c[b * g + cc] + if b == cc { 2.0 * lam[a] } else { 0.0 }
    };
    let mut pt = Triplets::default();
    for a in 0..g {
        for b in 0..g {
            for cc in 0..g {
                let (u, v) = (a * g + b, a * g + cc);
                let hv = h(a, b, cc);
                if hv == 0.0 {
                    continue;
                }
                if u <= v {
                    pt.push(u, v, hv);
                    pt.push(gg + u, gg + v, hv);
                }
                pt.push(u, gg + v, -hv);
            }
        }
    }
    let p = pt.into_csc(2 * gg, 2 * gg);
    // Linear term: l = −2 vec(B) − 2λ_a vec(M_spec) on P⁺, −l on P⁻.
    let l: Vec<f64> = (0..gg)
        .map(|k| -2.0 * bm[k] - 2.0 * lam[k / g] * s[k])
        .collect();
    let q: Vec<f64> = l.iter().copied().chain(l.iter().map(|v| -v)).collect();

    // Equalities: row sums (g) and column sums but the last (g − 1, implied) of P⁺ + P⁻ are 1;
    // then −z + s = 0, s ≥ 0.
    let neq = 2 * g - 1;
    let mut at = Triplets::default();
    for a in 0..g {
        for b in 0..g {
            for off in [0, gg] {
                let var = off + a * g + b;
                at.push(a, var, 1.0);
                if b + 1 < g {
                    at.push(g + b, var, 1.0);
                }
            }
        }
    }
    for var in 0..2 * gg {
        at.push(neq + var, var, -1.0);
    }
    let am = at.into_csc(neq + 2 * gg, 2 * gg);
    let mut rhs = vec![0.0; neq + 2 * gg];
    rhs[..neq].iter_mut().for_each(|v| *v = 1.0);
    let cones: [SupportedConeT<f64>; 2] = [ZeroConeT(neq), NonnegativeConeT(2 * gg)];
    let settings = DefaultSettings {
        verbose: false,
        max_iter: opts.max_iter,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &am, &rhs, &cones, settings)
        .map_err(|e| format!("setup failed: {e}"))?;
    solver.solve();
    let status = solver.solution.status;
    if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return Err(format!("{status:?}"));
    }
    let z = &solver.solution.x;
    let m: Vec<f64> = (0..gg).map(|k| z[k] - z[gg + k]).collect();
    if m.iter().any(|v| !v.is_finite()) {
        return Err(format!("{status:?} but the solution is not finite"));
    }
    Ok(GroupSolution {
        m,
        objective: (solver.solution.obj_val + yy + lam.iter().sum::<f64>()) * scale,
        status,
    })
}

/// Minimum-cost assignment (Hungarian, O(n³)) on the `n × n` row-major `cost`: `col[row]`.
pub fn assignment(cost: &[f64], n: usize) -> Vec<usize> {
    const INF: f64 = f64::INFINITY;
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let (mut p, mut way) = (vec![0usize; n + 1], vec![0usize; n + 1]);
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![INF; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = INF;
            let mut j1 = 0;
            for j in 1..=n {
                if !used[j] {
                    let cur = cost[(i0 - 1) * n + j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut col = vec![0; n];
    for j in 1..=n {
        if p[j] > 0 {
            col[p[j] - 1] = j - 1;
        }
    }
    col
}

/// The QP groups of a spec's observation operator: each observation block together with the
/// blocks `M_s` maps it to (a block with its `to` partner; a joint-indexed block alone), and
/// the side one-hot pair; entries outside every block group with their `M_s` images. A group of
/// more than [`MAX_GROUP`] entries, all in plain (not joint-indexed) blocks, is split into one
/// group per in-block offset (see the module doc). Groups are disjoint, closed under
/// `obs_perm`, sorted by their first entry.
pub fn obs_groups(ops: &crate::Operators) -> Vec<Vec<usize>> {
    let d = ops.obs_dim;
    let mut parent: Vec<usize> = (0..d).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let union = |p: &mut Vec<usize>, a: usize, b: usize| {
        let (ra, rb) = (find(p, a), find(p, b));
        if ra != rb {
            p[ra.max(rb)] = ra.min(rb);
        }
    };
    for (&o, &n) in ops.block_offsets.iter().zip(&ops.block_dims) {
        for i in o + 1..(o + n).min(d) {
            union(&mut parent, o, i);
        }
    }
    for (i, &p) in ops.obs_perm.iter().enumerate() {
        if p < d {
            union(&mut parent, i, p);
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; d];
    for i in 0..d {
        let r = find(&mut parent, i);
        if slot[r] == usize::MAX {
            slot[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[slot[r]].push(i);
    }
    // in-block offset of each entry of a plain block
    let mut plain = vec![None; d];
    for (b, (&o, &n)) in ops.block_offsets.iter().zip(&ops.block_dims).enumerate() {
        if !ops.block_joint_indexed[b] {
            for (k, e) in plain[o..(o + n).min(d)].iter_mut().enumerate() {
                *e = Some(k);
            }
        }
    }
    let mut out = Vec::with_capacity(groups.len());
    for g in groups {
        if g.len() <= MAX_GROUP || g.iter().any(|&i| plain[i].is_none()) {
            out.push(g);
            continue;
        }
        let mut by_offset = std::collections::BTreeMap::<usize, Vec<usize>>::new();
        for &i in &g {
            by_offset
                .entry(plain[i].expect("checked"))
                .or_default()
                .push(i);
        }
        out.extend(by_offset.into_values());
    }
    out.sort_by_key(|g| g[0]);
    out
}

/// Readable names of the observation entries (`q[3] (left_knee)`, `f_L[2]`, `onehot[0]`), for
/// [`crate::paired_check`]'s `entry_names`.
pub fn obs_names(ops: &crate::Operators) -> Vec<String> {
    (0..ops.obs_dim).map(|i| ops.obs_name(i)).collect()
}
