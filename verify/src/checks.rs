//! Static checks of a task's operators: each reports its residual and the tolerance it used.
//!
//! Index checks count violations (tolerance 0); matrix checks compute dense residuals with faer
//! and use a dimension-scaled tolerance `n · ε · 8`. Every failing check names its worst entries.
//!
//! A spec with further generators ([`static_group_checks`]) gets the same checks for each of them,
//! named with the generator in brackets (`obs_involution[front-hind]`), and the checks of the
//! group ([`GROUP_CHECK_NAMES`]).

use std::collections::BTreeMap;

use faer::Mat;

use crate::error::VerifyError;
use crate::ops::{fmt_index, Group, Operators};
use crate::spec::Side;

/// How many offending entries a `detail` names before "and N more".
const MAX_NAMED: usize = 3;

/// The outcome of one check.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub name: String,
    /// The measured error (a count for index checks, a max-abs for matrix checks).
    pub residual: f64,
    /// The largest residual that passes.
    pub tolerance: f64,
    pub passed: bool,
    /// What was checked, or the worst offending entries.
    pub detail: String,
}

impl Check {
    fn new(name: &str, residual: f64, tolerance: f64, detail: String) -> Check {
        let residual = if residual.is_nan() {
            f64::INFINITY
        } else {
            residual
        };
        Check {
            name: name.to_owned(),
            residual,
            tolerance,
            passed: residual <= tolerance,
            detail,
        }
    }
}

/// All checks of one spec (or one set of raw arrays), plus the spec's warnings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    pub checks: Vec<Check>,
    /// Accepted known inconsistencies of the spec, one line each.
    pub warnings: Vec<String>,
}

impl Report {
    /// True when every check passed (warnings do not fail a report).
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }

    /// The check called `name`, if it ran.
    pub fn check(&self, name: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.name == name)
    }
}

/// The names of the checks [`static_checks`] runs, in order.
pub const CHECK_NAMES: [&str; 12] = [
    "obs_permutation",
    "act_permutation",
    "obs_signs",
    "act_signs",
    "obs_involution",
    "act_involution",
    "obs_orthogonal",
    "act_orthogonal",
    "split_inverse",
    "split_consistency",
    "split_sides",
    "onehot_swap",
];

/// The names of the checks of a group of several generators, after each generator's
/// [`CHECK_NAMES`] (`group_order` alone also runs for one generator whose spec declares
/// `task.group_order`).
pub const GROUP_CHECK_NAMES: [&str; 3] = ["generators_commute", "group_order", "parts_cover"];

/// Runs every static check of a spec's group: [`static_checks`] on the joint table's generator
/// (with [`CHECK_NAMES`]), then on each further generator (named `<check>[<generator>]`), then,
/// with more than one generator, [`GROUP_CHECK_NAMES`].
pub fn static_group_checks(group: &Group) -> Result<Report, VerifyError> {
    let mut report = static_checks(&group.generators[0])?;
    for (name, ops) in group.names.iter().zip(&group.generators).skip(1) {
        for mut c in static_checks(ops)?.checks {
            c.name = format!("{}[{name}]", c.name);
            report.checks.push(c);
        }
    }
    if group.generators.len() > 1 {
        report.checks.push(commute_check(group));
        report.checks.push(group_order_check(group));
        report.checks.push(parts_cover_check(group));
    } else if group.declared_order.is_some() {
        report.checks.push(group_order_check(group));
    }
    Ok(report)
}

/// Runs every static check on `ops`.
pub fn static_checks(ops: &Operators) -> Result<Report, VerifyError> {
    let obs = Which::Obs;
    let act = Which::Act;
    let m_s = ops.m_s();
    let m_a = ops.m_a();
    let checks = vec![
        permutation_check("obs_permutation", ops, obs),
        permutation_check("act_permutation", ops, act),
        sign_check("obs_signs", ops, obs),
        sign_check("act_signs", ops, act),
        involution_check("obs_involution", ops, obs, &m_s),
        involution_check("act_involution", ops, act, &m_a),
        orthogonal_check("obs_orthogonal", ops, obs, &m_s),
        orthogonal_check("act_orthogonal", ops, act, &m_a),
        split_inverse_check(ops),
        split_consistency_check(ops, &m_a),
        split_sides_check(ops),
        onehot_check(ops, &m_s),
    ];
    debug_assert!(checks.iter().map(|c| c.name.as_str()).eq(CHECK_NAMES));
    Ok(Report {
        checks,
        warnings: Vec::new(),
    })
}

/// Builds operators from raw arrays and runs [`static_checks`] on them.
pub fn check_arrays(
    obs_perm: &[i64],
    obs_sign: &[f64],
    act_perm: &[i64],
    act_sign: &[f64],
    left: &[i64],
    onehot: Option<(i64, i64)>,
) -> Result<Report, VerifyError> {
    let ops = Operators::from_arrays(obs_perm, obs_sign, act_perm, act_sign, left, onehot)?;
    static_checks(&ops)
}

/// Which operator a check is about (observation M_s or action M_a).
#[derive(Clone, Copy)]
enum Which {
    Obs,
    Act,
}

impl Which {
    fn perm<'a>(&self, ops: &'a Operators) -> &'a [usize] {
        match self {
            Which::Obs => &ops.obs_perm,
            Which::Act => &ops.act_perm,
        }
    }

    fn sign<'a>(&self, ops: &'a Operators) -> &'a [f64] {
        match self {
            Which::Obs => &ops.obs_sign,
            Which::Act => &ops.act_sign,
        }
    }

    /// `"obs q[3] (left_knee)"` / `"joint left_knee"`.
    fn entry(&self, ops: &Operators, i: usize) -> String {
        match self {
            Which::Obs => format!("obs {}", ops.obs_name(i)),
            Which::Act => format!("joint {}", ops.joint_name(i)),
        }
    }

    /// Just the name, for the second mention in a sentence.
    fn bare(&self, ops: &Operators, i: usize) -> String {
        match self {
            Which::Obs => ops.obs_name(i),
            Which::Act => ops.joint_name(i),
        }
    }

    fn sign_label(&self) -> &'static str {
        match self {
            Which::Obs => "sign",
            Which::Act => "F",
        }
    }

    fn what(&self) -> &'static str {
        match self {
            Which::Obs => "M_s",
            Which::Act => "M_a",
        }
    }
}

fn tol(n: usize) -> f64 {
    n.max(1) as f64 * f64::EPSILON * 8.0
}

/// Joins up to [`MAX_NAMED`] items, then "and N more".
fn name_some(items: Vec<String>) -> String {
    let n = items.len();
    let mut s = items
        .into_iter()
        .take(MAX_NAMED)
        .collect::<Vec<_>>()
        .join("; ");
    if n > MAX_NAMED {
        s.push_str(&format!("; and {} more", n - MAX_NAMED));
    }
    s
}

/// Row indices of `m` whose max-abs exceeds `tol`, worst first (empty when `‖m‖_max ≤ tol`).
fn worst_rows(m: &Mat<f64>, tol: f64) -> Vec<usize> {
    if !exceeds(max_abs(m), tol) {
        return Vec::new();
    }
    let mut rows: Vec<(usize, f64)> = (0..m.nrows())
        .map(|i| {
            let r = (0..m.ncols()).map(|j| m[(i, j)].abs()).fold(0.0, nan_max);
            (i, r)
        })
        .filter(|&(_, r)| exceeds(r, tol))
        .collect();
    rows.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    rows.into_iter().map(|(i, _)| i).collect()
}

/// `r > tol`, with NaN counting as exceeding.
fn exceeds(r: f64, tol: f64) -> bool {
    r.is_nan() || r > tol
}

fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// `‖m‖_max` (faer); NaN if any entry is NaN.
fn max_abs(m: &Mat<f64>) -> f64 {
    let r = m.norm_max();
    if r.is_nan() {
        f64::NAN
    } else {
        r
    }
}

fn minus_identity(mut m: Mat<f64>) -> Mat<f64> {
    for i in 0..m.nrows().min(m.ncols()) {
        m[(i, i)] -= 1.0;
    }
    m
}

/// The check that the difference `d` of two matrices is zero within `t`: the residual is
/// `‖d‖_max`, the detail `holds` when it passes, else the rows over `t`, worst first, each named by
/// `row`.
fn difference_check(
    name: &str,
    d: &Mat<f64>,
    t: f64,
    holds: String,
    row: impl FnMut(usize) -> String,
) -> Check {
    let bad = worst_rows(d, t);
    let detail = if bad.is_empty() {
        holds
    } else {
        name_some(bad.into_iter().map(row).collect())
    };
    Check::new(name, max_abs(d), t, detail)
}

fn fmt_sign(s: f64) -> String {
    format!("{s}")
}

fn permutation_check(name: &str, ops: &Operators, side: Which) -> Check {
    let perm = side.perm(ops);
    let n = perm.len();
    let mut readers: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut problems = Vec::new();
    let mut count = 0usize;
    for (i, &p) in perm.iter().enumerate() {
        if p < n {
            readers[p].push(i);
        } else {
            count += 1;
            problems.push(format!(
                "{} reads index {} (out of range for dim {n})",
                side.entry(ops, i),
                fmt_index(p)
            ));
        }
    }
    // Duplicates first: they name the entries that read the wrong place.
    let mut missing = Vec::new();
    for (v, r) in readers.iter().enumerate() {
        match r.len() {
            0 => {
                count += 1;
                missing.push(format!("{} is read by no entry", side.entry(ops, v)));
            }
            1 => {}
            k => {
                count += k - 1;
                let who: Vec<String> = r.iter().map(|&i| side.bare(ops, i)).collect();
                problems.push(format!(
                    "{} is read by {k} entries ({})",
                    side.entry(ops, v),
                    who.join(", ")
                ));
            }
        }
    }
    problems.extend(missing);
    let detail = if count == 0 {
        format!("{n} entries, each read exactly once")
    } else {
        name_some(problems)
    };
    Check::new(name, count as f64, 0.0, detail)
}

fn sign_check(name: &str, ops: &Operators, side: Which) -> Check {
    let sign = side.sign(ops);
    let n = sign.len();
    let t = tol(n);
    let dev: Vec<f64> = sign.iter().map(|s| (s.abs() - 1.0).abs()).collect();
    let residual = dev.iter().copied().fold(0.0, nan_max);
    let mut bad: Vec<usize> = (0..n).filter(|&i| exceeds(dev[i], t)).collect();
    bad.sort_by(|&a, &b| dev[b].total_cmp(&dev[a]).then(a.cmp(&b)));
    let detail = if bad.is_empty() {
        format!("{n} signs, all ±1")
    } else {
        name_some(
            bad.iter()
                .map(|&i| {
                    format!(
                        "{}: {} {}",
                        side.entry(ops, i),
                        side.sign_label(),
                        fmt_sign(sign[i])
                    )
                })
                .collect(),
        )
    };
    Check::new(name, residual, t, detail)
}

/// Why row `i` of M² is not row `i` of the identity, from the index arrays.
fn involution_reason(ops: &Operators, side: Which, i: usize) -> String {
    let (perm, sign) = (side.perm(ops), side.sign(ops));
    let n = perm.len();
    let sl = side.sign_label();
    let p = perm[i];
    if p >= n {
        return format!(
            "{} reads index {} (out of range)",
            side.entry(ops, i),
            fmt_index(p)
        );
    }
    let q = perm[p];
    if q != i {
        let back = if q < n {
            side.bare(ops, q)
        } else {
            format!("index {}", fmt_index(q))
        };
        return format!(
            "{} maps to {}, but {} maps to {} (not back)",
            side.entry(ops, i),
            side.bare(ops, p),
            side.bare(ops, p),
            back
        );
    }
    if p == i {
        return format!(
            "{} maps to itself with {sl}={} (squares to {})",
            side.entry(ops, i),
            fmt_sign(sign[i]),
            fmt_sign(sign[i] * sign[i])
        );
    }
    format!(
        "{}: {sl}={} but partner {} has {sl}={}",
        side.entry(ops, i),
        fmt_sign(sign[i]),
        side.bare(ops, p),
        fmt_sign(sign[p])
    )
}

fn involution_check(name: &str, ops: &Operators, side: Which, m: &Mat<f64>) -> Check {
    let n = m.nrows();
    difference_check(
        name,
        &minus_identity(m * m),
        tol(n),
        format!("{}² = I ({n} × {n})", side.what()),
        |i| involution_reason(ops, side, i),
    )
}

fn orthogonal_check(name: &str, ops: &Operators, side: Which, m: &Mat<f64>) -> Check {
    let n = m.nrows();
    let (perm, sign) = (side.perm(ops), side.sign(ops));
    difference_check(
        name,
        &minus_identity(m.transpose() * m),
        tol(n),
        format!("{}ᵀ{} = I ({n} × {n})", side.what(), side.what()),
        |c| {
            let readers: Vec<usize> = (0..n).filter(|&r| perm[r] == c).collect();
            match readers.as_slice() {
                [] => format!("{} is read by no entry", side.entry(ops, c)),
                [r] => format!(
                    "{} is read by {} with {}={}",
                    side.entry(ops, c),
                    side.bare(ops, *r),
                    side.sign_label(),
                    fmt_sign(sign[*r])
                ),
                rs => format!(
                    "{} is read by {} entries ({})",
                    side.entry(ops, c),
                    rs.len(),
                    rs.iter()
                        .map(|&r| side.bare(ops, r))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
        },
    )
}

/// `M_split⁻¹ · M_split = I`: every joint is recovered from its copies in the two halves.
fn split_inverse_check(ops: &Operators) -> Check {
    let n = ops.act_dim;
    difference_check(
        "split_inverse",
        &minus_identity(ops.m_split_inv() * ops.m_split()),
        tol(n.max(2 * ops.half_dim())),
        format!("M_split⁻¹ · M_split = I (n = {n}, h = {})", ops.half_dim()),
        |j| format!("joint {} is in neither half", ops.joint_name(j)),
    )
}

/// Renders one row of a matrix over the joints as `-left_knee + 0.5·torso`.
fn render_row(ops: &Operators, m: &Mat<f64>, i: usize) -> String {
    render_row_by(|j| ops.joint_name(j), m, i)
}

/// Renders row `i` of `m` with column `j` named `name(j)`.
fn render_row_by(name: impl Fn(usize) -> String, m: &Mat<f64>, i: usize) -> String {
    let mut terms = Vec::new();
    for j in 0..m.ncols() {
        let c = m[(i, j)];
        if c == 0.0 {
            continue;
        }
        let name = name(j);
        let term = if c == 1.0 {
            format!("+{name}")
        } else if c == -1.0 {
            format!("-{name}")
        } else {
            format!("{c:+}·{name}")
        };
        terms.push(term);
    }
    if terms.is_empty() {
        "0".into()
    } else {
        terms.join(" ")
    }
}

/// eq. 3: `M_a = M_split⁻¹ · [[0, M̂_a⁻¹], [M̂_a, 0]] · M_split`, row blocks (left, right).
fn split_consistency_check(ops: &Operators, m_a: &Mat<f64>) -> Check {
    let h = ops.half_dim();
    let n = ops.act_dim;
    let t = tol(n.max(2 * h));
    let mut swap = Mat::<f64>::zeros(2 * h, 2 * h);
    for k in 0..h {
        swap[(k, h + k)] = 1.0 / ops.half_sign[k]; // M̂_a⁻¹ (diagonal)
        swap[(h + k, k)] = ops.half_sign[k]; // M̂_a
    }
    let rebuilt = ops.m_split_inv() * (&swap * ops.m_split());
    let (perm, sign) = (&ops.act_perm, &ops.act_sign);
    difference_check(
        "split_consistency",
        &(m_a - &rebuilt),
        t,
        format!("M_a = M_split⁻¹ · swap(M̂_a⁻¹, M̂_a) · M_split (n = {n}, h = {h})"),
        |j| {
            let p = perm[j];
            if p < n && p != j && perm[p] == j && sign[p] != sign[j] {
                format!(
                    "joint {}: F={} but partner {} has F={}",
                    ops.joint_name(j),
                    fmt_sign(sign[j]),
                    ops.joint_name(p),
                    fmt_sign(sign[p])
                )
            } else {
                format!(
                    "joint {}: M_a gives {} but the split gives {}",
                    ops.joint_name(j),
                    render_row(ops, m_a, j),
                    render_row(ops, &rebuilt, j)
                )
            }
        },
    )
}

/// The halves match the side labels: `left` is the L ∪ L+R joints in table order, each L joint's
/// partner is an R joint, each L+R joint is its own partner, and `right` is exactly R ∪ L+R.
fn split_sides_check(ops: &Operators) -> Check {
    let n = ops.act_dim;
    let sides = &ops.joint_sides;
    let mut problems = Vec::new();
    let mut count = 0usize;
    let jn = |j: usize| ops.joint_name(j);

    // left: the L and L+R joints, in table order.
    let expected_left: Vec<usize> = (0..n).filter(|&j| sides[j] != Side::R).collect();
    if ops.left != expected_left {
        for (pos, &l) in ops.left.iter().enumerate() {
            if pos > 0 && l <= ops.left[pos - 1] {
                count += 1;
                problems.push(format!(
                    "left[{pos}] = {} is not in joint-table order",
                    jn(l)
                ));
            }
        }
        for &j in &expected_left {
            if !ops.left.contains(&j) {
                count += 1;
                problems.push(format!(
                    "joint {} ({}) is missing from the left half",
                    jn(j),
                    sides[j]
                ));
            }
        }
    }

    let mut in_right: BTreeMap<usize, usize> = BTreeMap::new();
    for (k, (&l, &r)) in ops.left.iter().zip(&ops.right).enumerate() {
        if r >= n {
            count += 1;
            problems.push(format!("right[{k}] (partner of {}) is out of range", jn(l)));
            continue;
        }
        *in_right.entry(r).or_default() += 1;
        match sides[l] {
            Side::LR if r != l => {
                count += 1;
                problems.push(format!(
                    "L+R joint {} maps to {}, not to itself",
                    jn(l),
                    jn(r)
                ));
            }
            Side::L if sides[r] != Side::R => {
                count += 1;
                problems.push(format!(
                    "L joint {} has partner {} with side {}, not R",
                    jn(l),
                    jn(r),
                    sides[r]
                ));
            }
            _ => {}
        }
    }
    for (&r, &times) in &in_right {
        if times > 1 {
            count += times - 1;
            problems.push(format!(
                "joint {} appears {times} times in the right half",
                jn(r)
            ));
        }
    }
    for (j, &side) in sides.iter().enumerate() {
        if side != Side::L && !in_right.contains_key(&j) {
            count += 1;
            problems.push(format!(
                "{side} joint {} is missing from the right half",
                jn(j)
            ));
        }
    }
    let n_l = sides.iter().filter(|&&s| s == Side::L).count();
    let n_r = sides.iter().filter(|&&s| s == Side::R).count();
    if n_l != n_r {
        count += n_l.abs_diff(n_r);
        problems.push(format!("{n_l} L joints but {n_r} R joints"));
    }
    let n_lr = n - n_l - n_r;
    let detail = if count == 0 {
        format!(
            "h = {} ({n_l} L/R pairs + {n_lr} L+R joints)",
            ops.half_dim()
        )
    } else {
        name_some(problems)
    };
    Check::new("split_sides", count as f64, 0.0, detail)
}

/// M_s maps the one-hot as its generator does: with two entries it swaps the pair (`M_s e_i = e_j`,
/// `M_s e_j = e_i`); with |G| entries, generator `g_i` maps entry `b` to entry `b xor 2^i`.
fn onehot_check(ops: &Operators, m_s: &Mat<f64>) -> Check {
    let n = ops.obs_dim;
    let t = tol(n);
    let entries = &ops.onehot_entries;
    if entries.is_empty() {
        return Check::new(
            "onehot_swap",
            0.0,
            t,
            "no one-hot (side_onehot = false): skipped".into(),
        );
    }
    let e = |k: usize| Mat::<f64>::from_fn(n, 1, |r, _| if r == k { 1.0 } else { 0.0 });
    let bit = ops.onehot_bit;
    let mut residual = 0.0;
    let mut problems = Vec::new();
    for (b, &from) in entries.iter().enumerate() {
        let Some(&to) = entries.get(b ^ bit) else {
            continue; // a bit past the one-hot: raw arrays have two entries and bit 1
        };
        let r = max_abs(&(m_s * e(from) - e(to)));
        residual = nan_max(residual, r);
        if exceeds(r, t) {
            problems.push(format!(
                "M_s does not map {} to {} (entry {} reads {} with sign {})",
                ops.obs_name(from),
                ops.obs_name(to),
                ops.obs_name(to),
                if ops.obs_perm[to] < n {
                    ops.obs_name(ops.obs_perm[to])
                } else {
                    "out of range".into()
                },
                fmt_sign(ops.obs_sign[to])
            ));
        }
    }
    let detail = if !problems.is_empty() {
        name_some(problems)
    } else if entries.len() == 2 {
        format!(
            "M_s swaps {} ↔ {}",
            ops.obs_name(entries[0]),
            ops.obs_name(entries[1])
        )
    } else {
        format!(
            "M_s maps onehot[b] to onehot[b xor {bit}] for each of the {} entries",
            entries.len()
        )
    };
    Check::new("onehot_swap", residual, t, detail)
}

/// Every pair of generators commutes on observations and on actions: the residual is the largest
/// `‖M(g_i) M(g_j) − M(g_j) M(g_i)‖_max` over the pairs and both operators. A failing detail names
/// the first pair that does not commute and its first differing entry (a joint before an
/// observation entry), with both products' rows.
fn commute_check(group: &Group) -> Check {
    let g = &group.generators;
    let g0 = &g[0];
    let t = tol(g0.obs_dim.max(g0.act_dim));
    let dense: Vec<(Mat<f64>, Mat<f64>)> = g.iter().map(|o| (o.m_s(), o.m_a())).collect();
    let mut residual = 0.0;
    let mut first: Option<String> = None; // the first pair that does not commute
    let mut failing = 0usize;
    let mut pairs = 0usize;
    for i in 0..g.len() {
        for j in i + 1..g.len() {
            pairs += 1;
            let (a_s, a_a) = &dense[i];
            let (b_s, b_a) = &dense[j];
            let (ab_s, ba_s) = (a_s * b_s, b_s * a_s);
            let (ab_a, ba_a) = (a_a * b_a, b_a * a_a);
            let (d_s, d_a) = (&ab_s - &ba_s, &ab_a - &ba_a);
            residual = nan_max(residual, nan_max(max_abs(&d_s), max_abs(&d_a)));
            let rows_over = |d: &Mat<f64>| {
                (0..d.nrows())
                    .filter(|&r| (0..d.ncols()).any(|c| exceeds(d[(r, c)].abs(), t)))
                    .collect::<Vec<_>>()
            };
            let (bad_s, bad_a) = (rows_over(&d_s), rows_over(&d_a));
            if bad_s.is_empty() && bad_a.is_empty() {
                continue;
            }
            failing += 1;
            if first.is_some() {
                continue;
            }
            let (a, b) = (&group.names[i], &group.names[j]);
            let entry = match bad_a.first() {
                Some(&r) => format!(
                    "joint {}: {a}·{b} gives {}, {b}·{a} gives {}",
                    g0.joint_name(r),
                    render_row_by(|c| g0.joint_name(c), &ab_a, r),
                    render_row_by(|c| g0.joint_name(c), &ba_a, r)
                ),
                None => {
                    let r = bad_s[0];
                    format!(
                        "obs {}: {a}·{b} gives {}, {b}·{a} gives {}",
                        g0.obs_name(r),
                        render_row_by(|c| g0.obs_name(c), &ab_s, r),
                        render_row_by(|c| g0.obs_name(c), &ba_s, r)
                    )
                }
            };
            first = Some(format!(
                "{a} and {b} do not commute: {entry} ({} of {} joints and {} of {} observation \
                 entries differ)",
                bad_a.len(),
                g0.act_dim,
                bad_s.len(),
                g0.obs_dim
            ));
        }
    }
    let detail = match (first, failing) {
        (None, _) => format!(
            "{pairs} pair{} of generators commute{}: M_s ({d} × {d}), M_a ({n} × {n})",
            if pairs == 1 { "" } else { "s" },
            if pairs == 1 { "s" } else { "" },
            d = g0.obs_dim,
            n = g0.act_dim
        ),
        (Some(first), 1) => first,
        (Some(first), 2) => format!("{first}; and 1 more pair"),
        (Some(first), k) => format!("{first}; and {} more pairs", k - 1),
    };
    Check::new("generators_commute", residual, t, detail)
}

/// The 2^k products of the k generators are pairwise distinct signed permutations (observations
/// and actions together; the one-hot, which tells every element apart by construction, left out),
/// and `task.group_order`, where declared, is 2^k. The residual counts the products that repeat an
/// earlier one, plus 1 for a declared order other than 2^k.
fn group_order_check(group: &Group) -> Check {
    let k = group.generators.len();
    let order = group.order();
    let elements = group.elements();
    let onehot = &group.generators[0].onehot_entries;
    let same = |a: &crate::ops::Element, b: &crate::ops::Element| {
        a.act_perm == b.act_perm
            && a.act_sign == b.act_sign
            && (0..a.obs_perm.len())
                .filter(|i| !onehot.contains(i))
                .all(|i| a.obs_perm[i] == b.obs_perm[i] && a.obs_sign[i] == b.obs_sign[i])
    };
    let mut repeats = Vec::new(); // (b, the first c < b equal to it)
    for b in 1..order {
        if let Some(c) = (0..b).find(|&c| same(&elements[c], &elements[b])) {
            repeats.push((b, c));
        }
    }
    let distinct = order - repeats.len();
    let wrong_declared = group.declared_order.filter(|&d| d != order);
    let mut problems = Vec::new();
    if let Some(d) = wrong_declared {
        problems.push(format!(
            "declared group_order {d}, actual {order} (2^{k} for {k} generator{})",
            if k == 1 { "" } else { "s" }
        ));
    }
    if !repeats.is_empty() {
        let named: Vec<String> = repeats
            .iter()
            .map(|&(b, c)| {
                format!(
                    "elements {} and {} coincide",
                    group.element_name(c),
                    group.element_name(b)
                )
            })
            .collect();
        problems.push(format!(
            "only {distinct} of the {order} products are distinct (the one-hot aside): {}",
            name_some(named)
        ));
    }
    let detail = if problems.is_empty() {
        let declared = match group.declared_order {
            Some(d) => format!("declared {d}"),
            None => "none declared".to_owned(),
        };
        format!(
            "|G| = {order}: the {order} products of {k} generator{} are distinct ({declared})",
            if k == 1 { "" } else { "s" }
        )
    } else {
        problems.join("; ")
    };
    let residual = repeats.len() + usize::from(wrong_declared.is_some());
    Check::new("group_order", residual as f64, 0.0, detail)
}

/// Every joint is placed by at least one part (some element's image of a base joint); the residual
/// is the number of joints no part places.
fn parts_cover_check(group: &Group) -> Check {
    let g0 = &group.generators[0];
    let n = g0.act_dim;
    let base = group.base_joints();
    let mut placed = vec![false; n];
    for row in group.parts().idx {
        for j in row {
            if j < n {
                placed[j] = true;
            }
        }
    }
    let missing: Vec<usize> = (0..n).filter(|&j| !placed[j]).collect();
    // up to MAX_NAMED joints by name, then "and N more"
    let joint_names = |joints: &[usize]| {
        let mut s = joints
            .iter()
            .take(MAX_NAMED)
            .map(|&j| g0.joint_name(j))
            .collect::<Vec<_>>()
            .join(", ");
        if joints.len() > MAX_NAMED {
            s.push_str(&format!(" and {} more", joints.len() - MAX_NAMED));
        }
        s
    };
    let detail = if missing.is_empty() {
        format!(
            "h = {} base joints × {} elements place every one of the {n} joints",
            base.len(),
            group.order()
        )
    } else {
        let names = joint_names(&missing);
        let base = if base.is_empty() {
            "no joint is L or L+R under every generator".to_owned()
        } else {
            format!("base joints: {}", joint_names(&base))
        };
        format!(
            "{} of the {n} joints placed by no part: {names} ({base})",
            missing.len()
        )
    };
    Check::new("parts_cover", missing.len() as f64, 0.0, detail)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Raw-array operators with a one-entry observation: only the joints matter here.
    fn joints(act_perm: &[i64], act_sign: &[f64], left: &[i64]) -> Operators {
        Operators::from_arrays(&[0], &[1.0], act_perm, act_sign, left, None).unwrap()
    }

    #[test]
    fn name_some_names_three_then_counts_the_rest() {
        let items = |k: usize| (0..k).map(|i| format!("e{i}")).collect::<Vec<_>>();
        assert_eq!(name_some(items(3)), "e0; e1; e2");
        assert_eq!(name_some(items(4)), "e0; e1; e2; and 1 more");
        assert_eq!(name_some(items(0)), "");
    }

    #[test]
    fn exceeds_is_strict_and_nan_exceeds_and_nan_max_keeps_a_nan() {
        assert!(!exceeds(0.5, 0.5) && exceeds(0.5 + 1e-12, 0.5) && exceeds(f64::NAN, 1.0));
        assert!(nan_max(f64::NAN, 1.0).is_nan() && nan_max(1.0, f64::NAN).is_nan());
        assert_eq!(nan_max(-1.0, 2.0), 2.0);
    }

    /// split_sides on raw arrays (their sides follow from `left` and the partners: a left joint is
    /// L+R when its own partner, else L; the others R), one residual per problem, worked out by hand.
    #[test]
    fn split_sides_counts_each_problem() {
        let sides = |act_perm: &[i64], left: &[i64]| {
            let n = act_perm.len();
            let ops = joints(act_perm, &vec![1.0; n], left);
            let c = split_sides_check(&ops);
            assert!(!c.passed && c.tolerance == 0.0);
            (c.residual, c.detail)
        };
        // a partner out of range (1), so the R joint a[1] is in no right half (1)
        let (r, d) = sides(&[7, 0], &[0]);
        assert_eq!(r, 2.0);
        assert!(
            d.contains("right[0] (partner of a[0]) is out of range"),
            "{d}"
        );
        assert!(
            d.contains("R joint a[1] is missing from the right half"),
            "{d}"
        );
        // two L joints share the partner a[2] (1), and two L against one R (1)
        let (r, d) = sides(&[2, 2, 0], &[0, 1]);
        assert_eq!(r, 2.0);
        assert!(
            d.contains("joint a[2] appears 2 times in the right half"),
            "{d}"
        );
        assert!(d.contains("2 L joints but 1 R joints"), "{d}");
        // left out of order (1), both partners L, not R (2), two L against none R (2)
        let (r, d) = sides(&[1, 0], &[1, 0]);
        assert_eq!(r, 5.0);
        assert!(
            d.contains("left[1] = a[0] is not in joint-table order"),
            "{d}"
        );
    }

    /// A valid split with an L+R joint (a[1] its own partner; h = 2 > n / 2): split_sides' count of
    /// each kind, and split_inverse's tolerance at the larger of n and 2h.
    #[test]
    fn a_split_with_an_lr_joint_names_its_kinds_and_tolerance() {
        let ops = joints(&[2, 1, 0], &[1.0; 3], &[0, 1]);
        let c = split_sides_check(&ops);
        assert!(c.passed && c.residual == 0.0, "{c:?}");
        assert_eq!(c.detail, "h = 2 (1 L/R pairs + 1 L+R joints)");
        let c = split_inverse_check(&ops);
        assert!(c.passed && c.tolerance == tol(4), "{c:?}");
    }

    /// Two L+R joints and a pair (n = 4, h = 3): split_consistency's tolerance is at 2h = 6, and the
    /// orthogonality checks name their matrix.
    #[test]
    fn split_consistency_tolerance_at_2h_and_orthogonal_details() {
        let ops = joints(&[3, 1, 2, 0], &[1.0; 4], &[0, 1, 2]);
        let c = split_consistency_check(&ops, &ops.m_a());
        assert!(c.passed && c.tolerance == tol(6), "{c:?}");
        let c = split_inverse_check(&ops);
        assert!(c.passed && c.tolerance == tol(6), "{c:?}");
        let c = orthogonal_check("act_orthogonal", &ops, Which::Act, &ops.m_a());
        assert_eq!(c.detail, "M_aᵀM_a = I (4 × 4)");
        let c = orthogonal_check("obs_orthogonal", &ops, Which::Obs, &ops.m_s());
        assert_eq!(c.detail, "M_sᵀM_s = I (1 × 1)");
    }

    #[test]
    fn involution_reason_names_a_partner_out_of_range_by_index() {
        let ops = joints(&[1, 2], &[1.0; 2], &[0]);
        let why = involution_reason(&ops, Which::Act, 0);
        assert!(
            why.ends_with("but a[1] maps to index 2 (not back)"),
            "{why}"
        );
    }

    /// split_consistency names a pair's differing F only for a true pair (partners of each other);
    /// other rows compare M_a's row with the split's.
    #[test]
    fn split_consistency_tells_a_sign_mismatch_from_a_wrong_partner() {
        let detail = |act_perm: &[i64], act_sign: &[f64]| {
            let ops = joints(act_perm, act_sign, &[0]);
            let c = split_consistency_check(&ops, &ops.m_a());
            assert!(!c.passed);
            c.detail
        };
        assert_eq!(
            detail(&[1, 0], &[1.0, -1.0]),
            "joint a[1]: F=-1 but partner a[0] has F=1"
        );
        // a three-cycle: a[1]'s partner a[2] is not partnered back, though their F differ
        assert_eq!(
            detail(&[1, 2, 0], &[1.0, -1.0, 1.0]),
            "joint a[1]: M_a gives -a[2] but the split gives +a[0]; joint a[2]: M_a gives +a[0] but the split gives 0"
        );
        // a sign of 2 (act_signs fails it): M̂_a⁻¹ holds 1/2, so row 0 is off by 2 - 1/2
        let ops = joints(&[1, 0], &[2.0, 2.0], &[0]);
        assert_eq!(split_consistency_check(&ops, &ops.m_a()).residual, 1.5);
        // a partner one past the end
        assert_eq!(
            detail(&[1, 2], &[1.0, 1.0]),
            "joint a[1]: M_a gives 0 but the split gives +a[0]"
        );
    }

    /// A partner exactly one past the end is out of range (the boundary of the range test), and the
    /// joint nobody reads is named as missing.
    #[test]
    fn permutation_check_reports_a_partner_at_index_n() {
        let c = permutation_check(
            "act_permutation",
            &joints(&[2, 0], &[1.0; 2], &[0]),
            Which::Act,
        );
        assert!(!c.passed && c.residual == 2.0, "{c:?}");
        assert!(
            c.detail
                .contains("joint a[0] reads index 2 (out of range for dim 2)"),
            "{}",
            c.detail
        );
    }

    /// Only the entry that breaks the order is named: left = [0, 2, 1] has a[1] after a[2], not a[2]
    /// after a[0]. Every joint is its own partner, so the order is the only problem.
    #[test]
    fn split_sides_names_only_the_out_of_order_entry() {
        let c = split_sides_check(&joints(&[0, 1, 2], &[1.0; 3], &[0, 2, 1]));
        assert_eq!(c.residual, 1.0, "{c:?}");
        assert_eq!(c.detail, "left[2] = a[1] is not in joint-table order");
    }

    /// Declared sides (as a spec gives them) that the halves do not follow: an L+R joint left out of
    /// `left`, and an L+R joint whose partner is another joint.
    #[test]
    fn split_sides_checks_the_halves_against_declared_sides() {
        // a[1] is declared L+R but only a[0] is in the left half: missing from both halves
        let mut ops = joints(&[0, 1], &[1.0; 2], &[0]);
        ops.joint_sides[1] = Side::LR;
        let c = split_sides_check(&ops);
        assert_eq!(c.residual, 2.0, "{c:?}");
        assert_eq!(
            c.detail,
            "joint a[1] (L+R) is missing from the left half; L+R joint a[1] is missing from the right half"
        );
        // a[0] is declared L+R but partnered with a[1], so a[0] is in no right half, and a[1] is R
        // with no L against it
        let mut ops = joints(&[1, 0], &[1.0; 2], &[0]);
        ops.joint_sides[0] = Side::LR;
        let c = split_sides_check(&ops);
        assert_eq!(c.residual, 3.0, "{c:?}");
        assert_eq!(
            c.detail,
            "L+R joint a[0] maps to a[1], not to itself; L+R joint a[0] is missing from the right half; \
             0 L joints but 1 R joints"
        );
    }

    #[test]
    fn render_row_writes_the_nonzero_coefficients_by_joint() {
        let ops = joints(&[1, 0, 2, 3], &[1.0; 4], &[0, 2, 3]);
        let m = Mat::<f64>::from_fn(2, 4, |i, j| [[0.0, 1.0, -1.0, 0.5], [0.0; 4]][i][j]);
        assert_eq!(render_row(&ops, &m, 0), "+a[1] -a[2] +0.5·a[3]");
        assert_eq!(render_row(&ops, &m, 1), "0");
    }
}
