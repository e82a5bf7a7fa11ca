//! The static checks fail where they must, with the residual and tolerance pinned to the values
//! worked out by hand: toy-reach's operators as literal arrays, each with one planted error.

mod common;

use common::failed;
use verify::{check_arrays, Operators, Report};

const OBS_PERM: [i64; 18] = [2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13, 17, 16];
const OBS_SIGN: [f64; 18] = [
    -1., -1., -1., -1., -1., -1., -1., -1., 1., -1., 1., -1., 1., -1., 1., -1., 1., 1.,
];
const ACT_PERM: [i64; 4] = [2, 3, 0, 1];
const ACT_SIGN: [f64; 4] = [-1.; 4];
const LEFT: [i64; 2] = [0, 1];
const ONEHOT: Option<(i64, i64)> = Some((16, 17));

/// `n · ε · 8`, the matrix checks' tolerance for dimension n.
fn tol(n: usize) -> f64 {
    n as f64 * f64::EPSILON * 8.0
}

fn report(
    obs_perm: &[i64],
    obs_sign: &[f64],
    act_perm: &[i64],
    act_sign: &[f64],
    left: &[i64],
) -> Report {
    check_arrays(obs_perm, obs_sign, act_perm, act_sign, left, ONEHOT).unwrap()
}

/// (residual, tolerance, passed) of check `name`.
fn outcome(r: &Report, name: &str) -> (f64, f64, bool) {
    let c = r.check(name).unwrap();
    (c.residual, c.tolerance, c.passed)
}

#[test]
fn the_literal_toy_reach_arrays_pass_with_zero_residuals() {
    let r = report(&OBS_PERM, &OBS_SIGN, &ACT_PERM, &ACT_SIGN, &LEFT);
    assert!(r.passed(), "{:?}", failed(&r));
    assert_eq!(outcome(&r, "obs_signs"), (0.0, tol(18), true));
    assert_eq!(outcome(&r, "act_signs"), (0.0, tol(4), true));
    assert_eq!(outcome(&r, "obs_orthogonal"), (0.0, tol(18), true));
    assert_eq!(outcome(&r, "act_orthogonal"), (0.0, tol(4), true));
    assert_eq!(outcome(&r, "split_inverse"), (0.0, tol(4), true));
    assert_eq!(outcome(&r, "onehot_swap"), (0.0, tol(18), true));
    assert_eq!(outcome(&r, "obs_permutation"), (0.0, 0.0, true));
}

#[test]
fn sign_check_fails_a_sign_off_by_more_than_its_tolerance() {
    // |F| = 1 + 1e-12: far below any physical meaning, far above n·ε·8 = 7.1e-15
    let mut sign = ACT_SIGN;
    sign[1] = -(1.0 + 1e-12);
    sign[3] = sign[1];
    let r = report(&OBS_PERM, &OBS_SIGN, &ACT_PERM, &sign, &LEFT);
    let (res, t, passed) = outcome(&r, "act_signs");
    assert!(!passed);
    assert_eq!(t, tol(4));
    assert!((res - 1e-12).abs() < 1e-15, "{res}");
    // within the tolerance: passes
    let mut sign = ACT_SIGN;
    sign[1] = -(1.0 + 2.0 * f64::EPSILON);
    sign[3] = sign[1];
    let r = report(&OBS_PERM, &OBS_SIGN, &ACT_PERM, &sign, &LEFT);
    assert!(r.check("act_signs").unwrap().passed);
    // an observation sign of 0.5: residual 0.5, and M_s is no longer orthogonal (Mᵀ M has 0.25)
    let mut obs_sign = OBS_SIGN;
    obs_sign[8] = 0.5;
    let r = report(&OBS_PERM, &obs_sign, &ACT_PERM, &ACT_SIGN, &LEFT);
    assert_eq!(outcome(&r, "obs_signs"), (0.5, tol(18), false));
    assert_eq!(outcome(&r, "obs_orthogonal"), (0.75, tol(18), false));
    assert!(r.check("obs_signs").unwrap().detail.contains("sign 0.5"));
}

#[test]
fn orthogonal_check_fails_an_entry_read_twice() {
    // joint 0 reads joint 2 and so does joint 1: column 2 of M_a has two entries, column 3 none
    let perm = [2, 2, 0, 1];
    let r = report(&OBS_PERM, &OBS_SIGN, &perm, &ACT_SIGN, &LEFT);
    assert_eq!(outcome(&r, "act_orthogonal"), (1.0, tol(4), false));
    assert_eq!(outcome(&r, "act_permutation"), (2.0, 0.0, false));
    let detail = &r.check("act_orthogonal").unwrap().detail;
    assert!(detail.contains("is read by 2 entries"), "{detail}");
    assert!(detail.contains("is read by no entry"), "{detail}");
}

#[test]
fn onehot_swap_fails_a_one_hot_that_maps_to_itself() {
    let mut perm = OBS_PERM;
    perm[16] = 16;
    perm[17] = 17;
    let r = report(&perm, &OBS_SIGN, &ACT_PERM, &ACT_SIGN, &LEFT);
    assert_eq!(outcome(&r, "onehot_swap"), (1.0, tol(18), false));
    assert!(r
        .check("onehot_swap")
        .unwrap()
        .detail
        .contains("does not map"));
    // a swap with a flipped sign: M_s e_16 = -e_17, residual 2
    let mut sign = OBS_SIGN;
    sign[17] = -1.0;
    let r = report(&OBS_PERM, &sign, &ACT_PERM, &ACT_SIGN, &LEFT);
    assert_eq!(outcome(&r, "onehot_swap"), (2.0, tol(18), false));
    // the other checks still pass for a consistent flipped pair
    sign[16] = -1.0;
    let r = report(&OBS_PERM, &sign, &ACT_PERM, &ACT_SIGN, &LEFT);
    assert_eq!(failed(&r), ["onehot_swap"]);
}

#[test]
fn split_inverse_fails_a_joint_in_neither_half() {
    // left = [0]: left_elbow and its partner right_elbow are in neither half
    let r = report(&OBS_PERM, &OBS_SIGN, &ACT_PERM, &ACT_SIGN, &[0]);
    assert_eq!(outcome(&r, "split_inverse"), (1.0, tol(4), false));
    let detail = &r.check("split_inverse").unwrap().detail;
    assert!(detail.contains("is in neither half"), "{detail}");
    // a joint in the left half twice: its two copies average back to it, so only the sides check fails
    let r = report(&OBS_PERM, &OBS_SIGN, &ACT_PERM, &ACT_SIGN, &[0, 1, 1]);
    assert!(r.check("split_inverse").unwrap().passed);
    assert!(!r.check("split_sides").unwrap().passed);
}

#[test]
fn dense_operators_and_mirrors_equal_the_literal_arrays() {
    let ops =
        Operators::from_arrays(&OBS_PERM, &OBS_SIGN, &ACT_PERM, &ACT_SIGN, &LEFT, ONEHOT).unwrap();
    let x: Vec<f64> = (0..18).map(|i| i as f64 + 1.0).collect();
    let expected: Vec<f64> = (0..18)
        .map(|i| OBS_SIGN[i] * x[OBS_PERM[i] as usize])
        .collect();
    assert_eq!(ops.mirror_obs(&x), expected);
    assert_eq!(
        ops.mirror_act(&[1.0, 2.0, 3.0, 4.0]),
        [-3.0, -4.0, -1.0, -2.0]
    );
    let m_split = ops.m_split();
    let m_inv = ops.m_split_inv();
    for k in 0..2 {
        for j in 0..4 {
            let l = if j == k { 1.0 } else { 0.0 };
            let r = if j == k + 2 { 1.0 } else { 0.0 };
            assert_eq!(m_split[(k, j)], l);
            assert_eq!(m_split[(k + 2, j)], r);
            assert_eq!(m_inv[(j, k)], l);
            assert_eq!(m_inv[(j, k + 2)], r);
        }
    }
    let mhat = ops.mhat_a();
    assert_eq!(
        (mhat[(0, 0)], mhat[(1, 1)], mhat[(0, 1)]),
        (-1.0, -1.0, 0.0)
    );
    let m_a = ops.m_a();
    assert_eq!(
        (m_a[(0, 2)], m_a[(2, 0)], m_a[(1, 3)], m_a[(0, 0)]),
        (-1.0, -1.0, -1.0, 0.0)
    );
}
