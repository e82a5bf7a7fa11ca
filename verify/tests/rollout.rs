//! Rollout audit: paired residual statistics and the two-sample test (issue #5).

mod common;

use common::{assert_contains, orders, rows, stores};
use faer::MatRef;
use verify::rollout::{
    paired_check, two_sample_check, OutlierRule, PairedInput, RolloutCheck, SplitMix64,
    TwoSampleInput, WORST_NAMED,
};
use verify::VerifyError;

/// The strict paired check of row-major `a`, `b` within `atol + rtol·|b|`.
fn paired(
    a: &[f64],
    b: &[f64],
    d: usize,
    atol: f64,
    rtol: f64,
    names: &[String],
) -> Result<RolloutCheck, VerifyError> {
    paired_check(&PairedInput {
        rtol,
        entry_names: names,
        ..PairedInput::new("x", rows(a, d), rows(b, d), atol)
    })
}

/// The two-sample test of row-major `x`, `y` at alpha 0.01.
fn two_sample(
    x: &[f64],
    y: &[f64],
    d: usize,
    permutations: usize,
    seed: u64,
    names: &[String],
) -> Result<RolloutCheck, VerifyError> {
    two_sample_check(&TwoSampleInput {
        permutations,
        seed,
        entry_names: names,
        ..TwoSampleInput::new("init", rows(x, d), rows(y, d))
    })
}

fn names(d: usize) -> Vec<String> {
    (0..d).map(|j| format!("q[{j}] (joint{j})")).collect()
}

/// a = 0; |a − b| per sample max: 0.1, 0.5, 0.2, 0.3; per entry max: 0.3, 0.5, 0.2.
fn sample() -> (Vec<f64>, Vec<f64>) {
    let a = vec![0.0; 12];
    #[rustfmt::skip]
    let b = vec![
        0.1, 0.0, 0.0,
        0.0, -0.5, 0.0,
        0.0, 0.0, 0.2,
        0.3, 0.0, 0.0,
    ];
    (a, b)
}

#[test]
fn paired_stats_match_hand_computed_values() {
    let (a, b) = sample();
    let n = names(3);
    let c = paired_check(&PairedInput {
        entry_names: &n,
        ..PairedInput::new("obs_mirror", rows(&a, 3), rows(&b, 3), 0.4)
    })
    .unwrap();
    let eps = 1e-15;
    assert!((c.max - 0.5).abs() < eps);
    assert!((c.mean - 0.275).abs() < eps);
    assert!(
        (c.p99 - 0.5).abs() < eps,
        "nearest rank of 4 samples: the largest"
    );
    assert_eq!(c.samples, 4);
    assert!((c.check.residual - 0.5).abs() < eps);
    assert_eq!(c.check.tolerance, 0.4);
    assert!(!c.passed());
    let ranked: Vec<&str> = c.worst.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(ranked, ["q[1] (joint1)", "q[0] (joint0)", "q[2] (joint2)"]);
    let vals: Vec<f64> = c.worst.iter().map(|w| w.1).collect();
    for (v, r) in vals.iter().zip([0.5, 0.3, 0.2]) {
        assert!((v - r).abs() < eps);
    }
    assert_contains(&c.check.detail, "q[1] (joint1): 0.500");
    assert_eq!(c.check.name, "obs_mirror");

    let ok = paired(&a, &b, 3, 0.5, 0.0, &names(3)).unwrap();
    assert!(ok.passed());
}

#[test]
fn p99_is_the_nearest_rank() {
    // 200 samples with per-sample errors 1..=200: p99 = the 198th value.
    let n = 200;
    let a = vec![0.0; n];
    let b: Vec<f64> = (1..=n).map(|i| i as f64).collect();
    let c = paired(&a, &b, 1, 1e9, 0.0, &[]).unwrap();
    assert_eq!(c.p99, 198.0);
    assert_eq!(c.max, 200.0);
    assert!((c.mean - 100.5).abs() < 1e-12);
    assert_eq!(c.worst, vec![("[0]".to_string(), 200.0)]);
}

#[test]
fn worst_names_at_most_five_entries() {
    let d = 8;
    let a = vec![0.0; d];
    let b: Vec<f64> = (0..d).map(|j| j as f64).collect();
    let c = paired(&a, &b, d, 0.0, 0.0, &names(d)).unwrap();
    assert_eq!(c.worst.len(), WORST_NAMED);
    assert_eq!(c.worst[0].0, "q[7] (joint7)");
    assert_eq!(c.worst[4].0, "q[3] (joint3)");
}

#[test]
fn relative_tolerance() {
    let b: Vec<f64> = (0..20).map(|i| 10.0 * (i as f64 - 10.0)).collect();
    let a: Vec<f64> = b.iter().map(|v| v * 1.01).collect();
    assert!(paired(&a, &b, 4, 1e-12, 0.02, &[]).unwrap().passed());
    let c = paired(&a, &b, 4, 1e-12, 0.005, &[]).unwrap();
    assert!(!c.passed());
    // Worst: |b| = 100 → excess 1.0 − 0.5 = 0.5.
    assert!(
        (c.check.residual - 0.5).abs() < 1e-9,
        "{}",
        c.check.residual
    );
}

#[test]
fn nan_fails_and_bad_shapes_are_errors() {
    let (mut a, b) = sample();
    a[4] = f64::NAN;
    let c = paired(&a, &b, 3, 1.0, 0.0, &names(3)).unwrap();
    assert!(!c.passed());
    assert_eq!(c.check.residual, f64::INFINITY);
    assert_eq!(c.worst[0].0, "q[1] (joint1)");
    assert!(matches!(
        paired(&a, &b[..9], 3, 1.0, 0.0, &[]),
        Err(VerifyError::Input(_))
    ));
    let none = MatRef::from_row_major_slice(&[], 4, 0);
    let e = paired_check(&PairedInput::new("x", none, none, 1.0)).unwrap_err();
    assert_eq!(e.to_string(), "a: d must be positive");
    let e = paired_check(&PairedInput::new("x", rows(&a, 3), rows(&b[..8], 2), 1.0)).unwrap_err();
    assert_eq!(e.to_string(), "b: 2 columns but a has 3");
    assert!(paired(&a, &b, 3, 1.0, 0.0, &names(2)).is_err());
    assert!(paired(&a, &b, 3, f64::NAN, 0.0, &[]).is_err());
    assert!(paired(&a, &b, 3, 1.0, -1e-3, &[]).is_err());
}

fn normal(rng: &mut SplitMix64, n: usize, d: usize, shift: &[f64]) -> Vec<f64> {
    (0..n * d).map(|k| rng.normal() + shift[k % d]).collect()
}

#[test]
fn two_sample_same_distribution_passes() {
    let d = 4;
    let mut rng = SplitMix64::new(7);
    let x = normal(&mut rng, 150, d, &[0.0; 4]);
    let y = normal(&mut rng, 120, d, &[0.0; 4]);
    let c = two_sample(&x, &y, d, 200, 0, &names(d)).unwrap();
    assert!(c.passed(), "{}", c.check.detail);
    let p = c.p_value.unwrap();
    assert!((0.01..=1.0).contains(&p));
    assert!(c.check.residual <= c.check.tolerance * 1.5);
    assert_eq!(c.samples, 270);
    // Deterministic for a fixed seed.
    let again = two_sample(&x, &y, d, 200, 0, &names(d)).unwrap();
    assert_eq!(c, again);
    // the same numbers whatever the memory order
    let en = names(d);
    let (sx, sy) = (stores(&x, 150, d), stores(&y, 120, d));
    for ((lx, vx), (ly, vy)) in orders(&sx, 150, d).into_iter().zip(orders(&sy, 120, d)) {
        let other = two_sample_check(&TwoSampleInput {
            entry_names: &en,
            ..TwoSampleInput::new("init", vx, vy)
        })
        .unwrap();
        assert_eq!(c, other, "{lx} / {ly}");
    }
}

#[test]
fn two_sample_shifted_distribution_fails_and_names_the_entry() {
    let d = 4;
    let mut rng = SplitMix64::new(11);
    let x = normal(&mut rng, 150, d, &[0.0; 4]);
    let y = normal(&mut rng, 150, d, &[0.0, 0.0, 1.0, 0.0]);
    let c = two_sample(&x, &y, d, 200, 3, &names(d)).unwrap();
    assert!(!c.passed(), "{}", c.check.detail);
    assert_eq!(c.p_value, Some(1.0 / 201.0));
    assert!(c.check.residual > c.check.tolerance);
    assert_eq!(c.worst[0].0, "q[2] (joint2)");
    assert!(c.worst[0].1 > 0.7 && c.worst[1].1 < 0.4, "{:?}", c.worst);
    assert!(c.check.detail.contains("q[2] (joint2)"));
}

#[test]
fn two_sample_rejects_bad_input() {
    let x = vec![0.0, 1.0, 2.0, 3.0];
    assert!(two_sample(&x, &x, 2, 10, 0, &[]).is_ok());
    assert!(two_sample(&x, &x[..2], 2, 10, 0, &[]).is_err());
    let bad_alpha = TwoSampleInput {
        alpha: 1.5,
        ..TwoSampleInput::new("i", rows(&x, 2), rows(&x, 2))
    };
    assert!(two_sample_check(&bad_alpha).is_err());
    assert!(two_sample(&x, &x, 2, 0, 0, &[]).is_err());
    let bad = vec![0.0, f64::NAN, 2.0, 3.0];
    let e = two_sample(&x, &bad, 2, 10, 0, &[]).unwrap_err();
    assert_eq!(e.to_string(), "y[0, 1] is not finite");
    // sizes past the memory bound are input errors, found before anything is allocated
    for permutations in [usize::MAX, 1 << 62, verify::MAX_TWO_SAMPLE_CELLS] {
        let e = two_sample(&x, &x, 2, permutations, 0, &[]).unwrap_err();
        assert!(
            matches!(&e, VerifyError::Input(m) if m.contains("GiB, more than the 8 GiB")),
            "{e}"
        );
    }
}

#[test]
fn every_memory_order_gives_the_row_major_result() {
    // n = 130 samples × d = 70 entries: more than one 64 × 32 tile, chunks of 4 with a tail
    let (n, d) = (130, 70);
    let mut rng = SplitMix64::new(5);
    let b: Vec<f64> = (0..n * d).map(|_| rng.normal()).collect();
    let mut a: Vec<f64> = b.iter().map(|v| v + 1e-4 * rng.normal()).collect();
    a[3 * d + 69] += 0.7;
    a[129 * d + 1] = f64::NAN;
    let en = names(d);
    let input = |a, b, rule| PairedInput {
        rtol: 1e-3,
        entry_names: &en,
        rule,
        ..PairedInput::new("obs", a, b, 1e-3)
    };
    let tolerant = OutlierRule {
        max_rate: 0.05,
        alpha: 0.01,
    };
    let (ra, rb) = (rows(&a, d), rows(&b, d));
    let row = paired_check(&input(ra, rb, OutlierRule::STRICT)).unwrap();
    assert!(row.check.residual.is_infinite() && !row.passed());
    assert_eq!(row.worst[0].0, "q[1] (joint1)");
    assert_eq!(row.worst[1].0, "q[69] (joint69)");
    assert_eq!(row.samples, n);
    let row_tolerant = paired_check(&input(ra, rb, tolerant)).unwrap();
    assert!(row_tolerant.passed() && row_tolerant.over == 2 && row_tolerant.failing.is_empty());
    assert_eq!(
        row_tolerant
            .outliers
            .iter()
            .map(|o| (o.0, o.1))
            .collect::<Vec<_>>(),
        [(3, 69), (129, 1)]
    );
    let (sa, sb) = (stores(&a, n, d), stores(&b, n, d));
    for (la, va) in orders(&sa, n, d) {
        for (lb, vb) in orders(&sb, n, d) {
            let other = paired_check(&input(va, vb, OutlierRule::STRICT)).unwrap();
            assert_eq!(row, other, "{la} / {lb}");
            // the tolerant rule's second pass reads every order too
            let other = paired_check(&input(va, vb, tolerant)).unwrap();
            assert_eq!(row_tolerant, other, "{la} / {lb}");
        }
    }
}

/// The tolerated count against scipy's `binom.ppf(0.99, n, 0.01)` (the smallest m with
/// P(X ≤ m) ≥ 0.99): 1, 2, 3, 7, 31, 1074 for n = 8, 16, 64, 256, 2000, 100000.
#[test]
fn outlier_rule_allows_the_binomial_quantile() {
    let rule = OutlierRule {
        max_rate: 0.01,
        alpha: 0.01,
    };
    for (n, m) in [
        (8, 1),
        (16, 2),
        (64, 3),
        (256, 7),
        (2000, 31),
        (100_000, 1074),
    ] {
        assert_eq!(rule.allowed(n), m, "n = {n}");
    }
    assert_eq!(OutlierRule::STRICT.allowed(2000), 0);
    assert_eq!(rule.allowed(0), 0);
}

/// 100 samples × 3 entries: entry 0 over tolerance on every sample, entry 2 on sample 41 only.
#[test]
fn failing_entries_and_outliers() {
    let (n, d) = (100, 3);
    let rule = OutlierRule {
        max_rate: 0.01,
        alpha: 0.01,
    };
    let a = vec![0.0; n * d];
    let mut b = vec![0.0; n * d];
    b[41 * d + 2] = 0.9;
    let en = names(d);
    let check = |b: &[f64], rule| {
        paired_check(&PairedInput {
            entry_names: &en,
            rule,
            ..PairedInput::new("dyn", rows(&a, d), rows(b, d), 0.1)
        })
        .unwrap()
    };
    // the outlier alone: tolerated (allowed(100) = 4), reported with its sample
    let c = check(&b, rule);
    assert!(c.passed() && c.over == 1 && c.allowed == 4 && c.failing.is_empty());
    assert_eq!(c.outliers.len(), 1);
    assert_eq!((c.outliers[0].0, c.outliers[0].1), (41, 2));
    assert!((c.outliers[0].2 - 0.9).abs() < 1e-12);
    assert_contains(&c.check.detail, "outliers: sample 41 q[2] (joint2): 0.900");
    // the strict rule fails on it, naming the entry
    let s = check(&b, OutlierRule::STRICT);
    assert!(!s.passed() && s.outliers.is_empty());
    assert_eq!(s.failing.len(), 1);
    assert_eq!((s.failing[0].0, s.failing[0].2), (2, 1));
    // a systematic error on entry 0 fails; entry 2 stays an outlier
    for i in 0..n {
        b[i * d] = 0.3 + 0.001 * i as f64;
    }
    let c = check(&b, rule);
    assert!(!c.passed() && c.over == n);
    assert_eq!(c.failing.len(), 1);
    assert_eq!((c.failing[0].0, c.failing[0].2), (0, n));
    assert!((c.failing[0].1 - 0.399).abs() < 1e-12);
    assert_eq!(
        c.outliers.iter().map(|o| (o.0, o.1)).collect::<Vec<_>>(),
        [(41, 2)]
    );
    // an excess spread thinly over many entries: each over on few samples, all of them failing
    let mut b = vec![0.0; n * d];
    for i in 0..12 {
        b[i * d + i % 3] = 0.5;
    }
    let c = check(&b, rule);
    assert!(!c.passed() && c.over == 12);
    assert_eq!(
        c.failing.iter().map(|f| (f.0, f.2)).collect::<Vec<_>>(),
        [(0, 4), (1, 4), (2, 4)]
    );
    assert!(c.outliers.is_empty());
}
