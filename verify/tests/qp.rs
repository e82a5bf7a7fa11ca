//! Nearest symmetric operator by QP (issue #5): recovery of planted operators.

mod common;

use proptest::prelude::*;

use common::rows;
use faer::MatRef;
use verify::qp::{nearest_operator, NearestOperator, NearestOperatorInput, QpOptions};
use verify::rollout::SplitMix64;
use verify::{
    obs_groups, obs_names, spec, Operators, Spec, VerifyError, MAX_GROUP, MAX_SOLVE_GROUP,
};

/// [`nearest_operator`] on row-major samples with the default options.
fn fit(
    x: &[f64],
    y: &[f64],
    d: usize,
    spec_perm: &[usize],
    spec_sign: &[f64],
    groups: &[Vec<usize>],
) -> Result<NearestOperator, VerifyError> {
    nearest_operator(&NearestOperatorInput::new(
        rows(x, d),
        rows(y, d),
        spec_perm,
        spec_sign,
        groups,
    ))
}

/// `y_i = M x_i (+ noise)` with `(M x)_j = sign[j] x[perm[j]]`.
fn apply(
    x: &[f64],
    d: usize,
    perm: &[usize],
    sign: &[f64],
    noise: f64,
    rng: &mut SplitMix64,
) -> Vec<f64> {
    let n = x.len() / d;
    let mut y = vec![0.0; x.len()];
    for i in 0..n {
        for j in 0..d {
            y[i * d + j] = sign[j] * x[i * d + perm[j]] + noise * rng.normal();
        }
    }
    y
}

fn gaussian(rng: &mut SplitMix64, n: usize, d: usize) -> Vec<f64> {
    (0..n * d).map(|_| rng.normal()).collect()
}

/// d = 12: blocks A = 0..3 and B = 3..6 mirror each other, C = 6..12 maps to itself.
fn spec() -> (Vec<usize>, Vec<f64>, Vec<Vec<usize>>) {
    let perm = vec![3, 4, 5, 0, 1, 2, 6, 7, 8, 9, 10, 11];
    let sign = vec![1., -1., 1., 1., -1., 1., 1., -1., 1., 1., -1., 1.];
    let groups = vec![(0..6).collect(), (6..12).collect()];
    (perm, sign, groups)
}

#[test]
fn recovers_swapped_pairing_and_flipped_sign() {
    let (sp, ss, groups) = spec();
    // Truth: A[0] ↔ B[1] and A[1] ↔ B[0] (the spec pairs A[k] ↔ B[k]); C[2] (entry 8) flips.
    let mut tp = sp.clone();
    let mut ts = ss.clone();
    tp[0] = 4;
    tp[4] = 0;
    tp[1] = 3;
    tp[3] = 1;
    ts[0] = 1.0;
    ts[4] = 1.0;
    ts[1] = 1.0;
    ts[3] = 1.0;
    ts[8] = -1.0;
    let mut rng = SplitMix64::new(1);
    let (n, d) = (200, 12);
    let x = gaussian(&mut rng, n, d);
    let y = apply(&x, d, &tp, &ts, 1e-3, &mut rng);
    let r = fit(&x, &y, d, &sp, &ss, &groups).unwrap();
    assert_eq!(r.perm, tp);
    assert_eq!(r.sign, ts);
    assert!(r.status == "Solved" || r.status == "AlmostSolved");
    let idx: Vec<usize> = r.changed.iter().map(|c| c.0).collect();
    assert_eq!(idx, [0, 1, 3, 4, 8]);
    assert_eq!(r.changed[0], (0, 3, 1.0, 4, 1.0));
    assert_eq!(r.changed[1], (1, 4, -1.0, 3, 1.0));
    assert_eq!(r.changed[4], (8, 8, 1.0, 8, -1.0));
    assert!(r.residual_fit < 12.0 * 1e-6 * 2.0, "{}", r.residual_fit);
    assert!(r.residual_spec > 1.0, "{}", r.residual_spec);
    assert!(r.rounding_gap < 0.05, "{}", r.rounding_gap);
    assert!(r.objective >= 0.0 && r.objective < 0.05, "{}", r.objective);
}

/// Column-major views (numpy's Fortran arrays, read in place) and rows of a wider buffer give
/// the row-major result, to the bit.
#[test]
fn every_memory_order_gives_the_row_major_result() {
    let (sp, ss, groups) = spec();
    let mut ts = ss.clone();
    ts[8] = -1.0;
    let (n, d) = (150, 12);
    let mut rng = SplitMix64::new(9);
    let x = gaussian(&mut rng, n, d);
    let y = apply(&x, d, &sp, &ts, 1e-3, &mut rng);
    let row = fit(&x, &y, d, &sp, &ss, &groups).unwrap();
    assert_eq!(row.sign, ts);
    let (sx, sy) = (common::stores(&x, n, d), common::stores(&y, n, d));
    let (ox, oy) = (common::orders(&sx, n, d), common::orders(&sy, n, d));
    // (x, y): both column-major, row- and column-major, strided and row-major
    for ((lx, vx), (ly, vy)) in [(ox[1], oy[1]), (ox[0], oy[1]), (ox[2], oy[0])] {
        let other = nearest_operator(&NearestOperatorInput::new(vx, vy, &sp, &ss, &groups));
        assert_eq!(other.unwrap(), row, "{lx} / {ly}");
    }
}

#[test]
fn spec_data_return_the_spec_unchanged() {
    let (sp, ss, groups) = spec();
    let mut rng = SplitMix64::new(2);
    let (n, d) = (200, 12);
    let x = gaussian(&mut rng, n, d);
    let y = apply(&x, d, &sp, &ss, 0.0, &mut rng);
    let r = fit(&x, &y, d, &sp, &ss, &groups).unwrap();
    assert_eq!(r.perm, sp);
    assert_eq!(r.sign, ss);
    assert!(r.changed.is_empty());
    assert_eq!(r.residual_spec, 0.0);
    assert_eq!(r.residual_fit, 0.0);
    // Tolerance scaled by the problem size (2 g² variables, interior point to ~1e-8).
    assert!(r.objective.abs() < 1e-6 * 72.0, "{}", r.objective);
}

#[test]
fn entries_outside_groups_keep_the_spec() {
    let (sp, ss, _) = spec();
    let mut rng = SplitMix64::new(3);
    let x = gaussian(&mut rng, 100, 12);
    let mut ts = ss.clone();
    ts[8] = -1.0;
    let y = apply(&x, 12, &sp, &ts, 0.0, &mut rng);
    let r = fit(&x, &y, 12, &sp, &ss, &[(0..6).collect()]).unwrap();
    assert_eq!(r.sign, ss, "entry 8 is in no group");
    assert!(r.changed.is_empty());
    assert!(r.residual_fit > 1.0);
}

#[test]
fn non_finite_input_is_an_error() {
    let (sp, ss, groups) = spec();
    let mut rng = SplitMix64::new(4);
    let mut x = gaussian(&mut rng, 50, 12);
    let y = x.clone();
    x[17] = f64::NAN;
    let e = fit(&x, &y, 12, &sp, &ss, &groups).unwrap_err();
    assert_eq!(e, VerifyError::Input("x[1, 5] is not finite".into()));
    x[17] = f64::INFINITY;
    assert!(fit(&x, &y, 12, &sp, &ss, &groups).is_err());
}

#[test]
fn solver_status_is_checked() {
    let (sp, ss, groups) = spec();
    let mut rng = SplitMix64::new(5);
    let x = gaussian(&mut rng, 50, 12);
    let y = apply(&x, 12, &sp, &ss, 0.1, &mut rng);
    let opts = QpOptions {
        max_iter: 1,
        ..QpOptions::default()
    };
    let problem = NearestOperatorInput {
        options: opts,
        ..NearestOperatorInput::new(rows(&x, 12), rows(&y, 12), &sp, &ss, &groups)
    };
    let e = nearest_operator(&problem).unwrap_err();
    match e {
        VerifyError::Solver(s) => assert!(s.contains("MaxIterations"), "{s}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_groups_are_errors() {
    let (sp, ss, _) = spec();
    let x = vec![0.5; 24];
    // Not closed under the spec: 0 maps to 3.
    let e = fit(&x, &x, 12, &sp, &ss, &[vec![0, 1, 2]]).unwrap_err();
    assert!(e.to_string().contains("outside the group"), "{e}");
    let e = fit(&x, &x, 12, &sp, &ss, &[vec![6, 7], vec![7, 6]]).unwrap_err();
    assert!(e.to_string().contains("already in groups[0]"), "{e}");
    assert!(fit(&x, &x, 12, &sp[..11], &ss, &[]).is_err());
    let none = MatRef::from_row_major_slice(&[], 2, 0);
    let e = nearest_operator(&NearestOperatorInput::new(none, none, &[], &[], &[])).unwrap_err();
    assert_eq!(e.to_string(), "x: d must be positive");
    let e = fit(&x, &x[..12], 12, &sp, &ss, &[]).unwrap_err();
    assert_eq!(e.to_string(), "y: 1 × 12 samples but x has 2 × 12");
}

/// A group over [`MAX_SOLVE_GROUP`] entries is an input error before its QP (~2g³ Hessian
/// entries) is built.
#[test]
fn oversized_groups_are_errors() {
    let d = MAX_SOLVE_GROUP + 1;
    let x = vec![0.5; 2 * d];
    let id: Vec<usize> = (0..d).collect();
    let e = fit(&x, &x, d, &id, &vec![1.0; d], std::slice::from_ref(&id)).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "groups[0] has {d} entries, more than the {MAX_SOLVE_GROUP} one QP may take (its solve \
             grows as ~g⁴): split it"
        )
    );
}

/// Random group sizes, and a random signed permutation within each group.
fn planted() -> impl Strategy<Value = (Vec<usize>, Vec<usize>, Vec<f64>, u64)> {
    prop::collection::vec(1usize..=5, 1..=3).prop_flat_map(|sizes| {
        let d: usize = sizes.iter().sum();
        let perms: Vec<_> = sizes
            .iter()
            .map(|&g| Just((0..g).collect::<Vec<usize>>()).prop_shuffle())
            .collect();
        (
            Just(sizes),
            perms,
            prop::collection::vec(prop::bool::ANY, d),
            any::<u64>(),
        )
            .prop_map(|(sizes, perms, flips, seed)| {
                let mut perm = Vec::new();
                let mut off = 0;
                for (g, p) in sizes.iter().zip(perms) {
                    perm.extend(p.into_iter().map(|k| off + k));
                    off += g;
                }
                let sign = flips.iter().map(|&f| if f { -1.0 } else { 1.0 }).collect();
                (sizes, perm, sign, seed)
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn recovers_random_signed_permutations((sizes, perm, sign, seed) in planted()) {
        let d = perm.len();
        let mut groups = Vec::new();
        let mut off = 0;
        for g in &sizes {
            groups.push((off..off + g).collect::<Vec<usize>>());
            off += g;
        }
        let mut rng = SplitMix64::new(seed);
        let x = gaussian(&mut rng, 60, d);
        let y = apply(&x, d, &perm, &sign, 0.0, &mut rng);
        let id: Vec<usize> = (0..d).collect();
        let r = fit(&x, &y, d, &id, &vec![1.0; d], &groups).unwrap();
        prop_assert_eq!(&r.perm, &perm);
        prop_assert_eq!(&r.sign, &sign);
        prop_assert!(r.residual_fit == 0.0);
    }
}

#[test]
fn toy_reach_groups_and_a_planted_spec_error() {
    let ops = Operators::from_spec(&spec::load(common::toy_reach()).unwrap());
    let groups = obs_groups(&ops);
    let expect: Vec<Vec<usize>> = vec![
        (0..4).collect(),
        (4..8).collect(),
        (8..12).collect(),
        (12..16).collect(),
        vec![16, 17],
    ];
    assert_eq!(groups, expect);
    // The real mirror flips tip_l[0] ↔ tip_r[0] differently than the spec says (entries 12, 14).
    let d = ops.obs_dim;
    let mut tp = ops.obs_perm.clone();
    let mut ts = ops.obs_sign.clone();
    ts[12] = -ts[12];
    ts[14] = -ts[14];
    tp.swap(0, 1); // q: left_shoulder ↔ left_elbow targets swapped (rows 0, 1)
    let mut rng = SplitMix64::new(9);
    let x = gaussian(&mut rng, 200, d);
    let y = apply(&x, d, &tp, &ts, 1e-4, &mut rng);
    let r = fit(&x, &y, d, &ops.obs_perm, &ops.obs_sign, &groups).unwrap();
    assert_eq!(r.perm, tp);
    assert_eq!(r.sign, ts);
    let names = obs_names(&ops);
    let changed: Vec<&str> = r.changed.iter().map(|c| names[c.0].as_str()).collect();
    assert_eq!(
        changed,
        [
            "q[0] (left_shoulder)",
            "q[1] (left_elbow)",
            "tip_l[0]",
            "tip_r[0]"
        ]
    );
}

#[test]
fn shipped_specs_give_closed_groups_and_recover_their_operator() {
    let mut paths: Vec<_> = std::fs::read_dir(common::tasks_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    for path in paths {
        let Ok(s) = spec::load(&path) else { continue };
        let ops = Operators::from_spec(&s);
        let groups = obs_groups(&ops);
        let largest = groups.iter().map(Vec::len).max().unwrap_or(0);
        if largest > 64 {
            eprintln!("{}: largest group {largest}, skipped", path.display());
            continue;
        }
        let d = ops.obs_dim;
        let mut rng = SplitMix64::new(d as u64);
        let x = gaussian(&mut rng, 3 * largest.max(8), d);
        let y = apply(&x, d, &ops.obs_perm, &ops.obs_sign, 0.0, &mut rng);
        let r = fit(&x, &y, d, &ops.obs_perm, &ops.obs_sign, &groups)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(r.changed.is_empty(), "{}: {:?}", path.display(), r.changed);
        eprintln!(
            "{}: d = {d}, {} groups, largest {largest}",
            path.display(),
            groups.len()
        );
    }
}

/// A 110-dimensional observation: a 5-joint `q` block, two 50-entry plain blocks `f_L` ↔ `f_R`
/// (one 100-entry group, above `MAX_GROUP`) and a 5-entry block `w` mapping to itself.
fn wide_spec() -> Spec {
    let mut t =
        String::from("[task]\nname = \"wide\"\nmode = \"symmetric\"\nside_onehot = false\n");
    // joints: l0, l1 (L) ↔ r0, r1 (R), and the waist (L+R)
    for (name, side, to) in [
        ("l0", "L", "r0"),
        ("l1", "L", "r1"),
        ("r0", "R", "l0"),
        ("r1", "R", "l1"),
        ("waist", "L+R", "waist"),
    ] {
        t +=
            &format!("[[joints]]\nname = \"{name}\"\nside = \"{side}\"\nflip = 1\nto = \"{to}\"\n");
    }
    t += "[[obs]]\nname = \"q\"\ndim = 5\nkind = \"intrinsic\"\njoints = true\n";
    t += "[[obs]]\nname = \"f_L\"\ndim = 50\nkind = \"intrinsic\"\nflip = [1, 7]\nto = \"f_R\"\n";
    t += "[[obs]]\nname = \"f_R\"\ndim = 50\nkind = \"intrinsic\"\nflip = [1, 7]\nto = \"f_L\"\n";
    t += "[[obs]]\nname = \"w\"\ndim = 5\nkind = \"intrinsic\"\nflip = [0]\n";
    spec::parse(&t, "wide.toml").unwrap()
}

#[test]
fn a_group_over_max_group_is_split_by_offset_and_still_recovers_the_spec_rows() {
    let ops = Operators::from_spec(&wide_spec());
    let d = ops.obs_dim;
    assert_eq!(d, 110);
    let groups = obs_groups(&ops);
    // q alone (joint-indexed, 5), 50 groups {f_L[i], f_R[i]}, w (5)
    assert_eq!(groups.len(), 1 + 50 + 1);
    assert_eq!(groups[0], (0..5).collect::<Vec<_>>());
    assert_eq!(groups[1], vec![5, 55]);
    assert_eq!(groups[50], vec![54, 104]);
    assert_eq!(groups[51], (105..110).collect::<Vec<_>>());
    assert!(groups.iter().all(|g| g.len() <= MAX_GROUP));
    // planted: f_L[3] ↔ f_R[3] flip (a `flip` row), and q's l0 ↔ r1 (a joint `to` row)
    let (mut tp, mut ts) = (ops.obs_perm.clone(), ops.obs_sign.clone());
    ts[5 + 3] = -ts[5 + 3];
    ts[55 + 3] = -ts[55 + 3];
    tp[0] = 3;
    tp[3] = 0;
    tp[1] = 2;
    tp[2] = 1;
    let mut rng = SplitMix64::new(3);
    let x = gaussian(&mut rng, 400, d);
    let y = apply(&x, d, &tp, &ts, 1e-3, &mut rng);
    let r = fit(&x, &y, d, &ops.obs_perm, &ops.obs_sign, &groups).unwrap();
    assert_eq!(r.perm, tp);
    assert_eq!(r.sign, ts);
}

/// A mirror pair that moves little next to large entries of its group (a hip angle of ~0.03 rad
/// beside joint speeds of ~1): the spec's wrong sign on the small pair is corrected. The pull
/// towards the spec is relative to each row's E[y²]; with one λ = 1e-3 for all rows (before issue
/// #47) the data's gain, 4·0.03² ≈ 0.004, did not beat the pull, 2λ(2² − 1 − 1) = 0.004.
#[test]
fn a_wrong_sign_on_an_entry_of_small_spread_is_corrected() {
    let (sp, mut ss, groups) = spec();
    let mut rng = SplitMix64::new(3);
    let (n, d) = (256, 12);
    let mut x = gaussian(&mut rng, n, d);
    for i in 0..n {
        x[i * d] *= 0.03; // A[0] and its partner B[0]
        x[i * d + 3] *= 0.03;
    }
    let y = apply(&x, d, &sp, &ss, 0.0, &mut rng);
    ss[0] = -1.0; // the spec's error: A[0] ↔ B[0] with F = -1
    ss[3] = -1.0;
    let r = fit(&x, &y, d, &sp, &ss, &groups).unwrap();
    assert_eq!(r.perm, sp);
    assert_eq!((r.sign[0], r.sign[3]), (1.0, 1.0));
    assert_eq!(r.changed.iter().map(|c| c.0).collect::<Vec<_>>(), [0, 3]);
    assert_eq!(r.residual_fit, 0.0);
}
