//! Rollout audit (issue #5): residual statistics of paired samples and a two-sample test of the
//! initial-state distribution.
//!
//! Samples are row-major `N × d` slices (`N` samples of `d` entries). Each function returns a
//! [`RolloutCheck`]: the usual [`Check`] (residual, tolerance, passed, detail) plus summary
//! statistics and the worst entries by name.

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
}

impl RolloutCheck {
    pub fn passed(&self) -> bool {
        self.check.passed
    }
}

/// Nearest-rank quantile of `v` (sorted in place); 0 for an empty slice.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

fn entry_name(names: &[String], j: usize) -> String {
    names.get(j).cloned().unwrap_or_else(|| format!("[{j}]"))
}

/// Checks the shapes of an `N × d` sample and returns `N`.
fn rows(what: &str, x: &[f64], d: usize) -> Result<usize, VerifyError> {
    if d == 0 {
        return Err(VerifyError::Input(format!("{what}: d must be positive")));
    }
    if x.len() % d != 0 {
        return Err(VerifyError::Input(format!(
            "{what}: length {} is not a multiple of d = {d}",
            x.len()
        )));
    }
    Ok(x.len() / d)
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

/// Residual statistics of paired samples `a`, `b` (`N × d`, row-major), e.g. `M_s s_t` against
/// the mirrored rollout's `s'_t`.
///
/// Per entry the error is `e = |a − b| − rtol·|b|` (NaN counts as +inf); the check passes when
/// every `e ≤ atol`, i.e. `|a − b| ≤ atol + rtol·|b|`: residual = max e, tolerance = `atol`.
/// `max`/`mean`/`p99` summarise the per-sample max of `e` over entries; `worst` ranks entries by
/// their max of `e` over samples and the detail names the top [`WORST_NAMED`], e.g.
/// `q[3] (left_knee): 4.1e-1`. `entry_names` is empty (entries named `[j]`) or has `d` names.
pub fn paired_check(
    name: &str,
    a: &[f64],
    b: &[f64],
    d: usize,
    atol: f64,
    rtol: f64,
    entry_names: &[String],
) -> Result<RolloutCheck, VerifyError> {
    let n = rows("a", a, d)?;
    if b.len() != a.len() {
        return Err(VerifyError::Input(format!(
            "b: length {} but a has length {}",
            b.len(),
            a.len()
        )));
    }
    check_names(entry_names, d)?;
    if !(atol >= 0.0) || !(rtol >= 0.0) {
        return Err(VerifyError::Input(format!(
            "tolerances must be non-negative, got atol = {atol}, rtol = {rtol}"
        )));
    }
    let mut per_sample = vec![f64::NEG_INFINITY; n];
    let mut per_entry = vec![f64::NEG_INFINITY; d];
    for i in 0..n {
        for j in 0..d {
            let (x, y) = (a[i * d + j], b[i * d + j]);
            let mut e = (x - y).abs() - rtol * y.abs();
            if e.is_nan() {
                e = f64::INFINITY;
            }
            per_sample[i] = per_sample[i].max(e);
            per_entry[j] = per_entry[j].max(e);
        }
    }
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
    let passed = residual <= atol;
    let tol_text = if rtol > 0.0 {
        format!("|a-b| <= {atol:e} + {rtol:e}·|b|")
    } else {
        format!("|a-b| <= {atol:e}")
    };
    let detail = format!(
        "{n} samples × {d} entries, {tol_text}; per-sample max: mean {mean:.3e}, p99 {p99:.3e}, max {max:.3e}; worst: {}",
        fmt_worst(&worst)
    );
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
    })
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

/// Energy distance of the labelling `in_x` of the pooled distance matrix `dist` (`t × t`):
/// `2 E‖X − Y‖ − E‖X − X'‖ − E‖Y − Y'‖` (V-statistic).
fn energy(dist: &[f64], t: usize, in_x: &[bool], n: usize, m: usize, total: f64) -> f64 {
    let (mut sxx, mut syy) = (0.0, 0.0);
    for i in 0..t {
        let row = &dist[i * t..(i + 1) * t];
        let (mut rx, mut ry) = (0.0, 0.0);
        for j in 0..t {
            if in_x[j] {
                rx += row[j];
            } else {
                ry += row[j];
            }
        }
        if in_x[i] {
            sxx += rx;
        } else {
            syy += ry;
        }
    }
    let sxy = (total - sxx - syy) / 2.0;
    let (n, m) = (n as f64, m as f64);
    2.0 * sxy / (n * m) - sxx / (n * n) - syy / (m * m)
}

/// Two-sample test that `x` (`N × d`) and `y` (`M × d`) come from one distribution, e.g. the
/// initial states `s_0` against their mirrors `M_s s_0`.
///
/// Entries are standardised by the pooled sample's standard deviation (constant entries are
/// left as they are), then the energy distance E of the two samples is compared with its
/// distribution under `permutations` random relabellings of the pooled sample (splitmix64 from
/// `seed`): p = (1 + #{E_perm ≥ E}) / (1 + permutations); passed = p ≥ `alpha`.
/// Residual = E, tolerance = the (1 − alpha) quantile of E_perm. `worst` names the entries whose
/// means differ most in units of the pooled-within standard deviation
/// √((var_x + var_y)/2); `max`/`mean`/`p99` summarise that difference over entries.
///
/// Cost: O((N + M)² d) for the distance matrix, O((N + M)²) memory and time per permutation.
#[allow(clippy::too_many_arguments)]
pub fn two_sample_check(
    name: &str,
    x: &[f64],
    y: &[f64],
    d: usize,
    alpha: f64,
    permutations: usize,
    seed: u64,
    entry_names: &[String],
) -> Result<RolloutCheck, VerifyError> {
    let n = rows("x", x, d)?;
    let m = rows("y", y, d)?;
    check_names(entry_names, d)?;
    if n < 2 || m < 2 {
        return Err(VerifyError::Input(format!(
            "two-sample test needs at least 2 samples each, got {n} and {m}"
        )));
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(VerifyError::Input(format!(
            "alpha must lie in (0, 1), got {alpha}"
        )));
    }
    if permutations == 0 {
        return Err(VerifyError::Input("permutations must be positive".into()));
    }
    if let Some(k) = x.iter().chain(y).position(|v| !v.is_finite()) {
        let (w, k) = if k < x.len() {
            ("x", k)
        } else {
            ("y", k - x.len())
        };
        return Err(VerifyError::Input(format!(
            "{w}[{}, {}] is not finite",
            k / d,
            k % d
        )));
    }
    let t = n + m;
    let pooled = |i: usize, j: usize| {
        if i < n {
            x[i * d + j]
        } else {
            y[(i - n) * d + j]
        }
    };

    // Per-entry moments.
    let mut scale = vec![1.0; d];
    let mut diff = vec![0.0; d];
    for j in 0..d {
        let mx = (0..n).map(|i| x[i * d + j]).sum::<f64>() / n as f64;
        let my = (0..m).map(|i| y[i * d + j]).sum::<f64>() / m as f64;
        let vx = (0..n).map(|i| (x[i * d + j] - mx).powi(2)).sum::<f64>() / (n - 1) as f64;
        let vy = (0..m).map(|i| (y[i * d + j] - my).powi(2)).sum::<f64>() / (m - 1) as f64;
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

    let mut dist = vec![0.0; t * t];
    for i in 0..t {
        for k in i + 1..t {
            let s: f64 = (0..d)
                .map(|j| ((pooled(i, j) - pooled(k, j)) * scale[j]).powi(2))
                .sum();
            let s = s.sqrt();
            dist[i * t + k] = s;
            dist[k * t + i] = s;
        }
    }
    let total: f64 = dist.iter().sum();
    let mut labels: Vec<bool> = (0..t).map(|i| i < n).collect();
    let observed = energy(&dist, t, &labels, n, m, total);
    let mut rng = SplitMix64::new(seed);
    let mut null = Vec::with_capacity(permutations);
    for _ in 0..permutations {
        rng.shuffle(&mut labels);
        null.push(energy(&dist, t, &labels, n, m, total));
    }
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
    })
}
