//! Rollout audit (issue #5): residual statistics of paired samples and a two-sample test of the
//! initial-state distribution.
//!
//! Samples are `N × d` faer views ([`MatRef`]: `N` samples of `d` entries, any strides, so numpy's
//! C and Fortran arrays are read in place). Each check takes its inputs as one struct with a
//! `validate()` ([`PairedInput`], [`TwoSampleInput`]) and returns a [`RolloutCheck`]: the usual
//! [`Check`] (residual, tolerance, passed, detail) plus summary statistics and the worst entries
//! by name.

use faer::{Mat, MatMut, MatRef};

use crate::checks::Check;
use crate::error::VerifyError;

/// How many entries `worst` and `detail` name.
pub const WORST_NAMED: usize = 5;

/// A check on sampled data: the static [`Check`] fields plus statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutCheck {
    /// name, residual, tolerance, passed, detail (as for the static checks).
    pub check: Check,
    /// [`paired_check`]: max over samples of the per-sample max |a − b|;
    /// [`two_sample_check`]: max over entries of the standardised mean difference.
    pub max: f64,
    /// Mean of the same per-sample (per-entry for the two-sample test) values.
    pub mean: f64,
    /// 99th percentile (nearest rank) of the same values.
    pub p99: f64,
    /// The worst entries, worst first: (entry name, per-entry max |a − b| (minus `rtol·|b|`), or
    /// standardised mean difference), at most [`WORST_NAMED`].
    pub worst: Vec<(String, f64)>,
    /// Number of samples (`N`; `N + M` for the two-sample test).
    pub samples: usize,
    /// The permutation p-value ([`two_sample_check`] only).
    pub p_value: Option<f64>,
    /// [`paired_check`]: samples with an entry over tolerance.
    pub over: usize,
    /// [`paired_check`]: the most samples over tolerance the check tolerates ([`OutlierRule`]).
    pub allowed: usize,
    /// [`paired_check`]: every failing entry, worst first: `(entry index, max e, samples over)`.
    /// An entry fails when it is over tolerance on more than `allowed` samples; when the check
    /// fails with no such entry (its excess spread over many entries), every entry over
    /// tolerance on some sample fails.
    pub failing: Vec<(usize, f64, usize)>,
    /// [`paired_check`]: the tolerated excesses, by sample: `(sample, entry index, e)` for each
    /// entry over tolerance that is not failing.
    pub outliers: Vec<(usize, usize, f64)>,
}

/// How many samples over tolerance [`paired_check`] tolerates: rare outliers (a contact
/// that opens in one of a pair of float32 simulations and not in the other) must not turn a
/// verdict with the sample count. The check fails when a one-sided binomial test rejects "at most
/// a fraction `max_rate` of states is over tolerance" at level `alpha`: with `k` of `N` samples
/// over, it fails when `k > allowed(N)`, the smallest `m` with `P(X > m) ≤ alpha`,
/// `X ~ Binomial(N, max_rate)`. A spec whose true outlier rate is at most `max_rate` fails with
/// probability at most `alpha`, at every `N`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutlierRule {
    /// ε, in [0, 1): the largest tolerated fraction of states over tolerance (0: none).
    pub max_rate: f64,
    /// The test's level, in (0, 1).
    pub alpha: f64,
}

impl OutlierRule {
    /// No sample over tolerance is tolerated.
    pub const STRICT: OutlierRule = OutlierRule {
        max_rate: 0.0,
        alpha: 0.01,
    };

    /// The most samples over tolerance of `n` that pass.
    pub fn allowed(&self, n: usize) -> usize {
        if self.max_rate <= 0.0 {
            return 0;
        }
        // log pmf of Binomial(n, ε), summed upwards until the upper tail is at most alpha
        let (eps, nf) = (self.max_rate, n as f64);
        let ratio = (eps / (1.0 - eps)).ln();
        let mut lp = nf * (1.0 - eps).ln();
        let mut cdf = lp.exp();
        let mut m = 0;
        while m < n && 1.0 - cdf > self.alpha {
            lp += ((nf - m as f64) / (m as f64 + 1.0)).ln() + ratio;
            cdf += lp.exp();
            m += 1;
        }
        m
    }

    fn validate(&self) -> Result<(), VerifyError> {
        if !((0.0..1.0).contains(&self.max_rate) && self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(VerifyError::Input(format!(
                "outlier rule: max_rate must lie in [0, 1) and alpha in (0, 1), got {} and {}",
                self.max_rate, self.alpha
            )));
        }
        Ok(())
    }
}

impl RolloutCheck {
    pub fn passed(&self) -> bool {
        self.check.passed
    }
}

/// Nearest-rank quantile of `v` (reordered in place: a selection, not a sort); 0 for an empty slice.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    *v.select_nth_unstable_by(k - 1, |a, b| a.total_cmp(b)).1
}

fn entry_name(names: &[String], j: usize) -> String {
    names.get(j).cloned().unwrap_or_else(|| format!("[{j}]"))
}

fn check_names(names: &[String], d: usize) -> Result<(), VerifyError> {
    if !names.is_empty() && names.len() != d {
        return Err(VerifyError::Input(format!(
            "entry_names: {} names for d = {d} entries",
            names.len()
        )));
    }
    Ok(())
}

/// The number of entries `d` two named sample matrices share: positive, and the second's as the
/// first's.
fn common_width(
    (an, a): (&str, MatRef<'_, f64>),
    (bn, b): (&str, MatRef<'_, f64>),
) -> Result<usize, VerifyError> {
    let (d, db) = (a.ncols(), b.ncols());
    if d == 0 {
        return Err(VerifyError::Input(format!("{an}: d must be positive")));
    }
    if db != d {
        return Err(VerifyError::Input(format!(
            "{bn}: {db} columns but {an} has {d}"
        )));
    }
    Ok(d)
}

/// Ranks entries by `score` (descending, NaN as +inf) and keeps the top [`WORST_NAMED`].
fn rank(score: &[f64], names: &[String]) -> Vec<(String, f64)> {
    let mut idx: Vec<usize> = (0..score.len()).collect();
    let key = |j: usize| {
        if score[j].is_nan() {
            f64::INFINITY
        } else {
            score[j]
        }
    };
    idx.sort_by(|&i, &j| key(j).total_cmp(&key(i)).then(i.cmp(&j)));
    idx.into_iter()
        .take(WORST_NAMED)
        .map(|j| (entry_name(names, j), key(j)))
        .collect()
}

/// Three significant digits: `0.410`, `12.3`, `4.10e-7`.
pub(crate) fn fmt_val(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else if (1e-3..1e4).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

fn fmt_worst(worst: &[(String, f64)]) -> String {
    worst
        .iter()
        .map(|(n, v)| format!("{n}: {}", fmt_val(*v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The inputs of [`paired_check`]: two `N × d` sample matrices and what they must agree to.
///
/// `a` and `b` are faer views of any strides, so numpy's C and Fortran arrays are read in place
/// (`MatRef::from_row_major_slice`, `MatRef::from_column_major_slice`). [`PairedInput::new`] sets
/// the strict defaults; override fields with struct update syntax:
/// `PairedInput { rtol: 1e-3, entry_names: &names, ..PairedInput::new("obs", a, b, 1e-3) }`.
#[derive(Debug, Clone, Copy)]
pub struct PairedInput<'a> {
    /// The check's name in the report.
    pub name: &'a str,
    /// `N × d` samples, e.g. `M_s s_t`.
    pub a: MatRef<'a, f64>,
    /// `N × d` samples, e.g. the mirrored rollout's `s'_t`; the relative tolerance scales `|b|`.
    pub b: MatRef<'a, f64>,
    /// Absolute tolerance (≥ 0): the check's `tolerance`.
    pub atol: f64,
    /// Relative tolerance (≥ 0) on `|b|`; 0 by default.
    pub rtol: f64,
    /// Empty (entries named `[j]`, the default) or `d` names.
    pub entry_names: &'a [String],
    /// How many samples over tolerance pass; [`OutlierRule::STRICT`] (none) by default.
    pub rule: OutlierRule,
}

impl<'a> PairedInput<'a> {
    /// `a` against `b` within `atol`: no relative tolerance, no names, the strict rule.
    pub fn new(name: &'a str, a: MatRef<'a, f64>, b: MatRef<'a, f64>, atol: f64) -> Self {
        PairedInput {
            name,
            a,
            b,
            atol,
            rtol: 0.0,
            entry_names: &[],
            rule: OutlierRule::STRICT,
        }
    }

    /// Shapes (`b` as `a`, `d > 0`), names, tolerances and the outlier rule.
    pub fn validate(&self) -> Result<(), VerifyError> {
        self.rule.validate()?;
        let d = common_width(("a", self.a), ("b", self.b))?;
        let (n, nb) = (self.a.nrows(), self.b.nrows());
        if nb != n {
            return Err(VerifyError::Input(format!("b: {nb} samples but a has {n}")));
        }
        check_names(self.entry_names, d)?;
        let non_negative = 0.0..=f64::INFINITY;
        if !non_negative.contains(&self.atol) || !non_negative.contains(&self.rtol) {
            return Err(VerifyError::Input(format!(
                "tolerances must be non-negative, got atol = {}, rtol = {}",
                self.atol, self.rtol
            )));
        }
        Ok(())
    }
}

/// `e = |x − y| − rtol·|y|`, NaN counted as +inf.
#[inline(always)]
fn excess(x: f64, y: f64, rtol: f64) -> f64 {
    let e = (x - y).abs() - rtol * y.abs();
    if e.is_nan() {
        f64::INFINITY
    } else {
        e
    }
}

/// A branch-free max (the compiler turns it into a select).
#[inline(always)]
fn mx(m: f64, e: f64) -> f64 {
    if e > m {
        e
    } else {
        m
    }
}

/// The excess over one pair of lines `ra`, `rb` (as long as `pos`): the max at each position is
/// folded into `pos`, the line's max returned. Read along memory in 4 lanes of selects, which the
/// compiler vectorises; a function of its own, so that its slices are known not to overlap.
#[inline(never)]
fn fold_line(ra: &[f64], rb: &[f64], pos: &mut [f64], rtol: f64) -> f64 {
    let inner = pos.len();
    let (ra, rb) = (&ra[..inner], &rb[..inner]);
    let mut acc = [f64::NEG_INFINITY; 4];
    let (ca, cb, cp) = (
        ra.chunks_exact(4),
        rb.chunks_exact(4),
        pos.chunks_exact_mut(4),
    );
    let (ta, tb) = (ca.remainder(), cb.remainder());
    for ((xa, xb), p) in ca.zip(cb).zip(cp) {
        for l in 0..4 {
            let e = excess(xa[l], xb[l], rtol);
            acc[l] = mx(acc[l], e);
            p[l] = mx(p[l], e);
        }
    }
    let tail = inner - ta.len();
    for (l, (&x, &y)) in ta.iter().zip(tb).enumerate() {
        let e = excess(x, y, rtol);
        acc[0] = mx(acc[0], e);
        pos[tail + l] = mx(pos[tail + l], e);
    }
    acc.iter().copied().fold(f64::NEG_INFINITY, mx)
}

/// [`fold_line`] over `line_max.len()` pairs of lines `line(k)`, folding line `k`'s max into
/// `line_max[k]`.
fn fold_lines<'s>(
    line_max: &mut [f64],
    pos: &mut [f64],
    rtol: f64,
    line: impl Fn(usize) -> (&'s [f64], &'s [f64]),
) {
    for (k, lm) in line_max.iter_mut().enumerate() {
        let (ra, rb) = line(k);
        *lm = mx(*lm, fold_line(ra, rb, pos, rtol));
    }
}

/// The per-sample and per-entry max of `e = |a − b| − rtol·|b|` (NaN → +inf). Two views of one
/// order (both rows or both columns contiguous) are read line by line along memory; other
/// strides (one C and one Fortran array) are copied in `H × W` tiles into column-major buffers
/// (in L1) by faer, then read the same way: a transposition, ~4x the time of one order.
fn max_errors(a: MatRef<'_, f64>, b: MatRef<'_, f64>, rtol: f64) -> (Vec<f64>, Vec<f64>) {
    let (n, d) = a.shape();
    let mut per_sample = vec![f64::NEG_INFINITY; n];
    let mut per_entry = vec![f64::NEG_INFINITY; d];
    if let (Some(a), Some(b)) = (a.try_as_row_major(), b.try_as_row_major()) {
        fold_lines(&mut per_sample, &mut per_entry, rtol, |i| {
            (a.row(i).as_slice(), b.row(i).as_slice())
        });
    } else if let (Some(a), Some(b)) = (a.try_as_col_major(), b.try_as_col_major()) {
        fold_lines(&mut per_entry, &mut per_sample, rtol, |j| {
            (a.col(j).as_slice(), b.col(j).as_slice())
        });
    } else {
        // Column stripes outer: a column-major view is then read as W sequential streams.
        const H: usize = 64;
        const W: usize = 32;
        let (mut ta, mut tb) = (vec![0.0; H * W], vec![0.0; H * W]);
        for j0 in (0..d).step_by(W) {
            let w = (j0 + W).min(d) - j0;
            for i0 in (0..n).step_by(H) {
                let h = (i0 + H).min(n) - i0;
                for (t, x) in [(&mut ta, a), (&mut tb, b)] {
                    MatMut::from_column_major_slice_mut(t, H, W)
                        .submatrix_mut(0, 0, h, w)
                        .copy_from(x.submatrix(i0, j0, h, w));
                }
                fold_lines(
                    &mut per_entry[j0..j0 + w],
                    &mut per_sample[i0..i0 + h],
                    rtol,
                    |tj| (&ta[tj * H..tj * H + h], &tb[tj * H..tj * H + h]),
                );
            }
        }
    }
    (per_sample, per_entry)
}

/// Residual statistics of paired samples, e.g. `M_s s_t` against the mirrored rollout's `s'_t`.
///
/// Per entry the error is `e = |a − b| − rtol·|b|` (NaN counts as +inf); a sample is over
/// tolerance when some `e > atol`, i.e. `|a − b| > atol + rtol·|b|`, and the check passes when at
/// most `rule.allowed(N)` samples are (none under [`OutlierRule::STRICT`]). Residual = max e,
/// tolerance = `atol`. `max`/`mean`/`p99` summarise the per-sample max of `e` over entries;
/// `worst` ranks entries by their max of `e` over samples and the detail names the top
/// [`WORST_NAMED`], e.g. `q[3] (left_knee): 4.1e-1`; `failing` lists every failing entry.
/// The result does not depend on the views' memory order.
pub fn paired_check(input: &PairedInput<'_>) -> Result<RolloutCheck, VerifyError> {
    input.validate()?;
    let &PairedInput {
        name,
        a,
        b,
        atol,
        rtol,
        entry_names,
        rule,
    } = input;
    let (n, d) = a.shape();
    let (per_sample, per_entry) = max_errors(a, b, rtol);
    let residual = match n {
        0 => 0.0,
        _ => per_sample.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    };
    let max = residual;
    let mean = if n == 0 {
        0.0
    } else {
        per_sample.iter().sum::<f64>() / n as f64
    };
    let p99 = quantile(&mut per_sample.clone(), 0.99);
    let worst = if n == 0 {
        Vec::new()
    } else {
        rank(&per_entry, entry_names)
    };
    let over_samples: Vec<usize> = (0..n).filter(|&i| per_sample[i] > atol).collect();
    let allowed = rule.allowed(n);
    let passed = over_samples.len() <= allowed;
    let (failing, outliers) = over_entries(input, &over_samples, allowed, passed);
    let tol_text = if rtol > 0.0 {
        format!("|a-b| <= {atol:e} + {rtol:e}·|b|")
    } else {
        format!("|a-b| <= {atol:e}")
    };
    let named = |v: &[(usize, f64, usize)]| {
        v.iter()
            .map(|&(j, e, k)| {
                format!(
                    "{} ({k} samples): {}",
                    entry_name(entry_names, j),
                    fmt_val(e)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut detail = format!(
        "{n} samples × {d} entries, {tol_text}; {} samples over tolerance, {allowed} tolerated \
         (rate {}, alpha {}); per-sample max: mean {mean:.3e}, p99 {p99:.3e}, max {max:.3e}; \
         worst: {}",
        over_samples.len(),
        rule.max_rate,
        rule.alpha,
        fmt_worst(&worst)
    );
    if !failing.is_empty() {
        detail += &format!("; failing: {}", named(&failing));
    }
    if !outliers.is_empty() {
        let o: Vec<String> = outliers
            .iter()
            .map(|&(i, j, e)| format!("sample {i} {}: {}", entry_name(entry_names, j), fmt_val(e)))
            .collect();
        detail += &format!("; outliers: {}", o.join(", "));
    }
    Ok(RolloutCheck {
        check: Check {
            name: name.to_owned(),
            residual,
            tolerance: atol,
            passed,
            detail,
        },
        max,
        mean,
        p99,
        worst,
        samples: n,
        p_value: None,
        over: over_samples.len(),
        allowed,
        failing,
        outliers,
    })
}

/// [`RolloutCheck::failing`]: `(entry index, max e, samples over)`, worst first.
type Failing = Vec<(usize, f64, usize)>;
/// [`RolloutCheck::outliers`]: `(sample, entry index, e)`.
type Outliers = Vec<(usize, usize, f64)>;

/// The failing entries and the outliers of [`paired_check`] (see [`RolloutCheck`]), from the
/// samples over tolerance `over` (a second pass over those samples only).
fn over_entries(
    input: &PairedInput<'_>,
    over: &[usize],
    allowed: usize,
    passed: bool,
) -> (Failing, Outliers) {
    let (a, b, atol, rtol) = (input.a, input.b, input.atol, input.rtol);
    let d = a.ncols();
    let mut count = vec![0usize; d];
    let mut worst = vec![f64::NEG_INFINITY; d];
    let mut hits = Vec::new();
    for &i in over {
        for j in 0..d {
            let e = excess(a[(i, j)], b[(i, j)], rtol);
            if e > atol {
                count[j] += 1;
                worst[j] = worst[j].max(e);
                hits.push((i, j, e));
            }
        }
    }
    let mut fails: Vec<bool> = count.iter().map(|&k| k > allowed).collect();
    if !passed && !fails.contains(&true) {
        fails = count.iter().map(|&k| k > 0).collect();
    }
    let mut failing: Vec<(usize, f64, usize)> = (0..d)
        .filter(|&j| fails[j])
        .map(|j| (j, worst[j], count[j]))
        .collect();
    failing.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    let outliers = hits.into_iter().filter(|&(_, j, _)| !fails[j]).collect();
    (failing, outliers)
}

/// splitmix64: a small deterministic generator for the permutation test.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (Lemire's multiply-shift; bias < n / 2⁶⁴).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = 1.0 - self.uniform();
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i + 1);
            v.swap(i, j);
        }
    }
}

/// `Σ_j (a_j − b_j)²`, in 4 lanes so that the compiler vectorises it.
fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    let mut acc = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            let e = x[k] - y[k];
            acc[k] += e * e;
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

/// Energy distance `2 E‖X − Y‖ − E‖X − X'‖ − E‖Y − Y'‖` (V-statistic) of each labelling (a
/// column of the 0/1 matrix `lab`, `t × L`, 1 = in X) of the pooled distance matrix `dist`
/// (`t × t`, row-major): the sums over X × X and Y × Y from `D · lab` (faer's matrix product).
fn energies(dist: &[f64], t: usize, lab: &Mat<f64>, n: usize, m: usize) -> Vec<f64> {
    let dm = MatRef::from_row_major_slice(dist, t, t);
    let dl = dm * lab; // dl[i, k] = Σ_{j ∈ X_k} D[i, j]
    let row: Vec<f64> = dist
        .chunks_exact(t.max(1))
        .map(|r| r.iter().sum())
        .collect();
    let total: f64 = row.iter().sum();
    let (n, m) = (n as f64, m as f64);
    (0..lab.ncols())
        .map(|k| {
            let (mut sxx, mut syy) = (0.0, 0.0);
            for (i, &ri) in row.iter().enumerate() {
                if lab[(i, k)] > 0.5 {
                    sxx += dl[(i, k)];
                } else {
                    syy += ri - dl[(i, k)];
                }
            }
            let sxy = (total - sxx - syy) / 2.0;
            2.0 * sxy / (n * m) - sxx / (n * n) - syy / (m * m)
        })
        .collect()
}

/// Most `f64` cells [`two_sample_check`] may allocate, `2³⁰` (8 GiB): the `(N + M)²` distance
/// matrix, the `(N + M) × (permutations + 1)` labellings and their product, the standardised
/// samples. Checked before anything is allocated.
pub const MAX_TWO_SAMPLE_CELLS: usize = 1 << 30;

/// The inputs of [`two_sample_check`]: two samples of one dimension and the test's settings.
///
/// `x` and `y` are faer views of any strides, as for [`PairedInput`]. [`TwoSampleInput::new`]
/// sets the defaults (alpha 0.01, 200 permutations, seed 0, entries named `[j]`).
#[derive(Debug, Clone, Copy)]
pub struct TwoSampleInput<'a> {
    /// The check's name in the report.
    pub name: &'a str,
    /// `N × d` samples, e.g. the initial states `s_0`.
    pub x: MatRef<'a, f64>,
    /// `M × d` samples, e.g. the mirrors `M_s s_0` of other initial states.
    pub y: MatRef<'a, f64>,
    /// The test's level, in (0, 1): passes when p ≥ alpha.
    pub alpha: f64,
    /// Random relabellings of the pooled sample (≥ 1).
    pub permutations: usize,
    /// splitmix64 seed of the relabellings.
    pub seed: u64,
    /// Empty (entries named `[j]`) or `d` names.
    pub entry_names: &'a [String],
}

impl<'a> TwoSampleInput<'a> {
    /// `x` against `y` at alpha 0.01, 200 permutations, seed 0, no names.
    pub fn new(name: &'a str, x: MatRef<'a, f64>, y: MatRef<'a, f64>) -> Self {
        TwoSampleInput {
            name,
            x,
            y,
            alpha: 0.01,
            permutations: 200,
            seed: 0,
            entry_names: &[],
        }
    }

    /// Shapes (one `d > 0`, at least 2 samples each), names, alpha, the permutation count, the
    /// memory bound [`MAX_TWO_SAMPLE_CELLS`] and finite samples.
    pub fn validate(&self) -> Result<(), VerifyError> {
        let d = common_width(("x", self.x), ("y", self.y))?;
        let (n, m) = (self.x.nrows(), self.y.nrows());
        check_names(self.entry_names, d)?;
        if n < 2 || m < 2 {
            return Err(VerifyError::Input(format!(
                "two-sample test needs at least 2 samples each, got {n} and {m}"
            )));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(VerifyError::Input(format!(
                "alpha must lie in (0, 1), got {}",
                self.alpha
            )));
        }
        if self.permutations == 0 {
            return Err(VerifyError::Input("permutations must be positive".into()));
        }
        // in u128: no product of these usizes overflows it
        let (t, cols) = ((n + m) as u128, self.permutations as u128 + 1);
        let cells = t * t + 2 * t * cols + t * d as u128;
        if cells > MAX_TWO_SAMPLE_CELLS as u128 {
            return Err(VerifyError::Input(format!(
                "two-sample test of {n} + {m} samples × {d} entries with {} permutations needs {:.1} GiB, \
                 more than the {} GiB it may use: take fewer samples or permutations",
                self.permutations,
                cells as f64 * 8.0 / (1u64 << 30) as f64,
                (MAX_TWO_SAMPLE_CELLS * 8) >> 30
            )));
        }
        for (w, s) in [("x", self.x), ("y", self.y)] {
            if let Some((i, j)) = first_non_finite(s) {
                return Err(VerifyError::Input(format!("{w}[{i}, {j}] is not finite")));
            }
        }
        Ok(())
    }
}

/// The first entry of `x` (in row-major order) that is not finite; the scan for one reads `x`
/// along its memory order.
pub(crate) fn first_non_finite(x: MatRef<'_, f64>) -> Option<(usize, usize)> {
    let finite = |s: &[f64]| s.iter().all(|v| v.is_finite());
    let all = if let Some(r) = x.try_as_row_major() {
        (0..x.nrows()).all(|i| finite(r.row(i).as_slice()))
    } else if let Some(c) = x.try_as_col_major() {
        (0..x.ncols()).all(|j| finite(c.col(j).as_slice()))
    } else {
        x.is_all_finite()
    };
    if all {
        return None;
    }
    (0..x.nrows())
        .flat_map(|i| (0..x.ncols()).map(move |j| (i, j)))
        .find(|&(i, j)| !x[(i, j)].is_finite())
}

/// Two-sample test that `input.x` (`N × d`) and `input.y` (`M × d`) come from one distribution,
/// e.g. the initial states `s_0` against their mirrors `M_s s_0`.
///
/// Entries are standardised by the pooled sample's standard deviation (constant entries are
/// left as they are), then the energy distance E of the two samples is compared with its
/// distribution under `permutations` random relabellings of the pooled sample (splitmix64 from
/// `seed`): p = (1 + #{E_perm ≥ E}) / (1 + permutations); passed = p ≥ `alpha`.
/// Residual = E, tolerance = the (1 − alpha) quantile of E_perm. `worst` names the entries whose
/// means differ most in units of the pooled-within standard deviation
/// √((var_x + var_y)/2); `max`/`mean`/`p99` summarise that difference over entries.
///
/// Cost: O((N + M)² d) for the distance matrix, O((N + M)²) memory and time per permutation
/// (bounded by [`MAX_TWO_SAMPLE_CELLS`]).
pub fn two_sample_check(input: &TwoSampleInput<'_>) -> Result<RolloutCheck, VerifyError> {
    input.validate()?;
    let &TwoSampleInput {
        name,
        x,
        y,
        alpha,
        permutations,
        seed,
        entry_names,
    } = input;
    let ((n, d), m) = (x.shape(), y.nrows());
    let t = n + m;
    let pooled = |i: usize, j: usize| if i < n { x[(i, j)] } else { y[(i - n, j)] };

    // Per-entry moments.
    let mut scale = vec![1.0; d];
    let mut diff = vec![0.0; d];
    for j in 0..d {
        let mx = (0..n).map(|i| x[(i, j)]).sum::<f64>() / n as f64;
        let my = (0..m).map(|i| y[(i, j)]).sum::<f64>() / m as f64;
        let vx = (0..n).map(|i| (x[(i, j)] - mx).powi(2)).sum::<f64>() / (n - 1) as f64;
        let vy = (0..m).map(|i| (y[(i, j)] - my).powi(2)).sum::<f64>() / (m - 1) as f64;
        let mp = (0..t).map(|i| pooled(i, j)).sum::<f64>() / t as f64;
        let vp = (0..t).map(|i| (pooled(i, j) - mp).powi(2)).sum::<f64>() / (t - 1) as f64;
        if vp > 0.0 {
            scale[j] = 1.0 / vp.sqrt();
        }
        let sw = ((vx + vy) / 2.0).sqrt();
        let delta = (mx - my).abs();
        diff[j] = if sw > 0.0 {
            delta / sw
        } else if delta > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
    }

    // Standardised pooled samples, row-major, then the exact pairwise distances.
    let z: Vec<f64> = (0..t * d)
        .map(|k| pooled(k / d, k % d) * scale[k % d])
        .collect();
    let mut dist = Vec::new();
    dist.try_reserve_exact(t * t).map_err(|_| {
        VerifyError::Input(format!(
            "two-sample test: no memory for the {t} × {t} distance matrix"
        ))
    })?;
    dist.resize(t * t, 0.0);
    for i in 0..t {
        let zi = &z[i * d..(i + 1) * d];
        for k in i + 1..t {
            let s = sq_dist(zi, &z[k * d..(k + 1) * d]).sqrt();
            dist[i * t + k] = s;
            dist[k * t + i] = s;
        }
    }
    // The observed labelling and `permutations` shuffles of it (each shuffling the previous one)
    // as the columns of a 0/1 matrix L: every labelling's energy comes from D L, one product.
    let cols = permutations + 1;
    let mut labels: Vec<bool> = (0..t).map(|i| i < n).collect();
    let mut rng = SplitMix64::new(seed);
    let mut lab = Mat::<f64>::zeros(t, cols);
    for k in 0..cols {
        if k > 0 {
            rng.shuffle(&mut labels);
        }
        for (i, &in_x) in labels.iter().enumerate() {
            lab[(i, k)] = if in_x { 1.0 } else { 0.0 };
        }
    }
    let energies = energies(&dist, t, &lab, n, m);
    let observed = energies[0];
    let mut null = energies[1..].to_vec();
    // Ties within rounding of the observed value count as "at least as large".
    let eps = 1e-12 * observed.abs().max(1.0);
    let exceed = null.iter().filter(|&&e| e >= observed - eps).count();
    let p = (1 + exceed) as f64 / (1 + permutations) as f64;
    let tolerance = quantile(&mut null, 1.0 - alpha);
    let passed = p >= alpha;

    let worst = rank(&diff, entry_names);
    let max = diff.iter().copied().fold(0.0, f64::max);
    let mean = diff.iter().sum::<f64>() / d as f64;
    let p99 = quantile(&mut diff.clone(), 0.99);
    let detail = format!(
        "energy distance {observed:.3e} of {n} vs {m} samples × {d} entries (standardised), \
         p = {p:.4} over {permutations} permutations (alpha {alpha}); largest mean differences \
         (in sd): {}",
        fmt_worst(&worst)
    );
    Ok(RolloutCheck {
        check: Check {
            name: name.to_owned(),
            residual: observed,
            tolerance,
            passed,
            detail,
        },
        max,
        mean,
        p99,
        worst,
        samples: t,
        p_value: Some(p),
        over: 0,
        allowed: 0,
        failing: Vec::new(),
        outliers: Vec::new(),
    })
}
