//! Unit tests on the shipped toy task (`tasks/toy-reach.toml`).

mod common;

use verify::spec::{self, Kind, Mode, Side};
use verify::{Operators, CHECK_NAMES};

fn ops() -> Operators {
    Operators::from_spec(&spec::load(common::toy_reach()).unwrap())
}

#[test]
fn parses_the_table() {
    let s = spec::load(common::toy_reach()).unwrap();
    assert_eq!(s.task.name, "toy-reach");
    assert_eq!(s.task.mode, Mode::Symmetric);
    assert!(s.task.side_onehot);
    assert_eq!(s.task.total_obs, Some(16));
    assert_eq!(s.task.total_act, Some(4));
    let names: Vec<&str> = s.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "left_shoulder",
            "left_elbow",
            "right_shoulder",
            "right_elbow"
        ]
    );
    assert_eq!(
        s.joints.iter().map(|j| j.to).collect::<Vec<_>>(),
        [2, 3, 0, 1]
    );
    assert!(s.joints.iter().all(|j| j.flip == -1));
    assert_eq!(s.joints[0].side, Side::L);
    assert_eq!(s.joints[3].side, Side::R);
    let blocks: Vec<(&str, usize, bool)> = s
        .obs
        .iter()
        .map(|b| (b.name.as_str(), b.dim, b.joints))
        .collect();
    assert_eq!(
        blocks,
        [
            ("q", 4, true),
            ("qdot", 4, true),
            ("target_l", 2, false),
            ("target_r", 2, false),
            ("tip_l", 2, false),
            ("tip_r", 2, false)
        ]
    );
    assert_eq!(s.obs[2].kind, Kind::Extrinsic);
    assert_eq!(s.obs[2].flip, [1]);
    assert_eq!(s.obs[2].to, Some(3));
    assert!(s.warnings.is_empty());
}

#[test]
fn index_arrays_follow_the_doc() {
    let o = ops();
    assert_eq!(o.act_dim, 4);
    assert_eq!(o.act_perm, [2, 3, 0, 1]);
    assert_eq!(o.act_sign, [-1.0; 4]);
    assert_eq!(o.left, [0, 1]);
    assert_eq!(o.right, [2, 3]);
    assert_eq!(o.half_sign, [-1.0, -1.0]);
    // q (0..4), qdot (4..8), target_l (8..10), target_r (10..12), tip_l, tip_r, one-hot (16, 17).
    assert_eq!(o.obs_dim, 18);
    assert_eq!(o.onehot, Some((16, 17)));
    assert_eq!(
        o.obs_perm,
        [2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13, 17, 16]
    );
    let mut sign = vec![-1.0; 8];
    sign.extend([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, 1.0]);
    assert_eq!(o.obs_sign, sign);
    assert_eq!(o.block_offsets, [0, 4, 8, 10, 12, 14]);
}

#[test]
fn dense_matrices_match_the_index_arrays() {
    let o = ops();
    let d = o.dense();
    assert_eq!((d.m_s.nrows(), d.m_s.ncols()), (18, 18));
    assert_eq!((d.m_a.nrows(), d.m_a.ncols()), (4, 4));
    assert_eq!((d.m_split.nrows(), d.m_split.ncols()), (4, 4));
    assert_eq!((d.m_split_inv.nrows(), d.m_split_inv.ncols()), (4, 4));
    assert_eq!((d.mhat_a.nrows(), d.mhat_a.ncols()), (2, 2));
    for i in 0..18 {
        for j in 0..18 {
            let want = if o.obs_perm[i] == j {
                o.obs_sign[i]
            } else {
                0.0
            };
            assert_eq!(d.m_s[(i, j)], want, "M_s[{i}, {j}]");
        }
    }
    // Split rows: left (0, 1) then right (2, 3).
    for (r, c) in [(0, 0), (1, 1), (2, 2), (3, 3)] {
        assert_eq!(d.m_split[(r, c)], 1.0);
    }
    assert_eq!(d.mhat_a[(0, 0)], -1.0);
    assert_eq!(d.mhat_a[(0, 1)], 0.0);
    // Mirroring a vector with the gather equals the matrix product.
    let s: Vec<f64> = (0..18).map(|i| i as f64 * 0.5 - 3.0).collect();
    let via_mat: Vec<f64> = (0..18)
        .map(|i| (0..18).map(|j| d.m_s[(i, j)] * s[j]).sum())
        .collect();
    assert_eq!(o.mirror_obs(&s), via_mat);
}

#[test]
fn all_static_checks_pass() {
    let r = verify::static_audit(common::toy_reach()).unwrap();
    let names: Vec<&str> = r.checks.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, CHECK_NAMES);
    for c in &r.checks {
        assert!(
            c.passed,
            "{}: residual {} > {} ({})",
            c.name, c.residual, c.tolerance, c.detail
        );
        assert!(c.residual.is_finite() && c.tolerance >= 0.0);
    }
    assert!(r.passed());
    assert!(r.warnings.is_empty());
}

#[test]
fn names_entries() {
    let o = ops();
    assert_eq!(o.obs_name(3), "q[3] (right_elbow)");
    assert_eq!(o.obs_name(5), "qdot[1] (left_elbow)");
    assert_eq!(o.obs_name(9), "target_l[1]");
    assert_eq!(o.obs_name(15), "tip_r[1]");
    assert_eq!(o.obs_name(16), "onehot[0]");
    assert_eq!(o.obs_name(17), "onehot[1]");
    assert_eq!(o.joint_name(2), "right_shoulder");
}

/// A central joint (L+R, the waist) beside two mirrored pairs: the spec pytest reads too.
const CENTRAL: &str = include_str!("../../tests/data/central.toml");

#[test]
fn split_inverse_takes_the_mean_of_virtual_copies() {
    let o = Operators::from_spec(&spec::parse(CENTRAL, "central.toml").unwrap());
    // joints: waist, l_hip, r_hip, l_knee, r_knee; A_l = (waist, l_hip, l_knee)
    assert_eq!(o.left, [0, 1, 3]);
    assert_eq!(o.right, [0, 2, 4]);
    let inv = o.m_split_inv();
    let h = 3;
    assert_eq!(inv[(0, 0)], 0.5);
    assert_eq!(inv[(0, h)], 0.5);
    assert_eq!(inv[(1, 1)], 1.0);
    assert_eq!(inv[(2, h + 1)], 1.0);
    assert_eq!(inv[(3, 2)], 1.0);
    assert_eq!(inv[(4, h + 2)], 1.0);
    assert_eq!(o.onehot, Some((10, 11)));
    assert_eq!(o.obs_dim, 12);
    let r = verify::static_checks(&o).unwrap();
    assert!(r.passed(), "{r:#?}");
    assert!(!r.check("onehot_swap").unwrap().detail.contains("skipped"));

    // without the side one-hot its check is skipped
    let text = CENTRAL.replace(
        "mode = \"symmetric\"",
        "mode = \"symmetric\"\nside_onehot = false",
    );
    let o = Operators::from_spec(&spec::parse(&text, "central.toml").unwrap());
    assert_eq!(o.onehot, None);
    assert_eq!(o.obs_dim, 10);
    let r = verify::static_checks(&o).unwrap();
    assert!(r.passed(), "{r:#?}");
    assert!(r.check("onehot_swap").unwrap().detail.contains("skipped"));
}

#[test]
fn raw_arrays_of_toy_reach_pass_and_bad_lengths_are_input_errors() {
    let o = ops();
    let i64s = |v: &[usize]| v.iter().map(|&x| x as i64).collect::<Vec<_>>();
    let r = verify::check_arrays(
        &i64s(&o.obs_perm),
        &o.obs_sign,
        &i64s(&o.act_perm),
        &o.act_sign,
        &i64s(&o.left),
        Some((16, 17)),
    )
    .unwrap();
    assert!(r.passed(), "{r:#?}");
    let e = verify::check_arrays(&[0, 1], &[1.0], &[0], &[1.0], &[0], None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "obs_sign has length 1 but obs_perm has length 2"
    );
    let e = verify::check_arrays(&[0], &[1.0], &[0], &[1.0], &[3], None).unwrap_err();
    assert_eq!(e.to_string(), "left[0] = 3 is out of range for act_dim 1");
    let e = verify::check_arrays(&[0], &[1.0], &[0], &[1.0], &[0], Some((0, 1))).unwrap_err();
    assert_eq!(e.to_string(), "onehot[1] = 1 is out of range for obs_dim 1");
    // sizes past a spec's bounds are rejected before the dense checks allocate obs_dim²
    // (200,000 entries once made faer panic allocating 320 GB)
    let (n, k) = (200_000, verify::spec::MAX_JOINTS + 1);
    let big: Vec<i64> = (0..n as i64).collect();
    let e = verify::check_arrays(&big, &vec![1.0; n], &[0], &[1.0], &[0], None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "obs_perm has 200000 entries, more than the 4096 an observation may have"
    );
    let joints: Vec<i64> = (0..k as i64).collect();
    let e = verify::check_arrays(&[0], &[1.0], &joints, &vec![1.0; k], &[0], None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "act_perm has 1025 entries, more than the 1024 joints a spec may list"
    );
}

#[test]
fn raw_arrays_report_named_failures() {
    // 2 joints that are a pair, but the right one has the wrong F.
    let r = verify::check_arrays(&[1, 0], &[1.0, 1.0], &[1, 0], &[-1.0, 1.0], &[0], None).unwrap();
    let inv = r.check("act_involution").unwrap();
    assert!(!inv.passed);
    assert_eq!(inv.residual, 2.0);
    common::assert_contains(&inv.detail, "joint a[0]: F=-1 but partner a[1] has F=1");
    let split = r.check("split_consistency").unwrap();
    assert!(!split.passed);
    common::assert_contains(&split.detail, "joint a[1]: F=1 but partner a[0] has F=-1");
    // A negative index is "out of range", not a crash.
    let r = verify::check_arrays(&[-1, 0], &[1.0, 1.0], &[0], &[1.0], &[0], None).unwrap();
    let p = r.check("obs_permutation").unwrap();
    assert_eq!(p.residual, 2.0); // s[0] reads <negative>; s[1] is read by no entry
    common::assert_contains(&p.detail, "obs s[0] reads index <negative>");
}
