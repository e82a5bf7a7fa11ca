//! Several generators (docs/spec.md "Several generators", docs/methods.md "Groups of several
//! generators"): a toy K4 spec whose element operators, parts and merge weights are written out by
//! hand below, the group checks on it and on planted errors, and the reader's one-line errors.
//!
//! The toy: four one-joint limbs FL, FR, HL, HR (front/hind, left/right) and a yaw joint on both
//! planes. Under left-right the limbs swap sideways with F = -1 and yaw flips; under front-hind
//! they swap lengthwise with F = +1 and yaw flips. Blocks: q (joint-indexed, 5), v (3: left-right
//! flips its y, front-hind its x), front and hind (2 each: left-right flips y in place, front-hind
//! swaps them and flips x), h (4, flip_period 2, as v on each (x, y) pair), then the 4-entry
//! one-hot at offset 16.

mod common;

use common::{detail, failed, joint, obs, obs_joints, only_failure};
use faer::Mat;
use verify::{spec, Group, Operators, Report, CHECK_NAMES, GROUP_CHECK_NAMES};

/// The generator's joint rows, in an order other than the table's.
const FH_JOINTS: [&str; 5] = [
    "{ name = \"FL\", side = \"L\", flip = 1, to = \"HL\" }",
    "{ name = \"HL\", side = \"R\", flip = 1, to = \"FL\" }",
    "{ name = \"FR\", side = \"L\", flip = 1, to = \"HR\" }",
    "{ name = \"HR\", side = \"R\", flip = 1, to = \"FR\" }",
    "{ name = \"yaw\", side = \"L+R\", flip = -1, to = \"yaw\" }",
];

const FH_OBS: [&str; 4] = [
    "{ name = \"v\", flip = [0] }",
    "{ name = \"front\", flip = [0], to = \"hind\" }",
    "{ name = \"hind\", flip = [0], to = \"front\" }",
    "{ name = \"h\", flip = [0] }",
];

const TASK: &str = "[task]
name = \"k4\"
mode = \"symmetric\"
generator = \"left-right\"
group_order = 4
";

/// The toy's joint table and its joint-indexed block q.
fn joints_and_q() -> String {
    [
        joint("FL", "L", -1, "FR"),
        joint("FR", "R", -1, "FL"),
        joint("HL", "L", -1, "HR"),
        joint("HR", "R", -1, "HL"),
        joint("yaw", "L+R", -1, "yaw"),
        obs_joints("q", 5),
    ]
    .concat()
}

/// The toy's joint table and all its blocks.
fn table() -> String {
    [
        joints_and_q(),
        obs("v", 3, "intrinsic", "[1]", None),
        obs("front", 2, "extrinsic", "[1]", None),
        obs("hind", 2, "extrinsic", "[1]", None),
        obs("h", 4, "intrinsic", "[1]\nflip_period = 2", None),
    ]
    .concat()
}

/// One `[[generators]]` row.
fn generator(name: &str, joints: &[&str], obs: &[&str]) -> String {
    format!(
        "\n[[generators]]\nname = \"{name}\"\njoints = [\n  {}\n]\nobs = [\n  {}\n]\n",
        joints.join(",\n  "),
        obs.join(",\n  ")
    )
}

/// The toy with the front-hind generator's rows as given.
fn k4_with(joints: &[&str], obs: &[&str]) -> String {
    format!("{TASK}{}{}", table(), generator("front-hind", joints, obs))
}

fn k4() -> String {
    k4_with(&FH_JOINTS, &FH_OBS)
}

/// Writes the spec and runs the static audit.
fn audit(text: &str) -> Report {
    let path = common::write_spec("k4.toml", text);
    verify::static_audit(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn group(text: &str) -> Group {
    let path = common::write_spec("k4.toml", text);
    verify::group(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// `M[i, perm[i]] = sign[i]`, written here independently of the crate.
fn matrix(perm: &[usize], sign: &[f64]) -> Mat<f64> {
    let n = perm.len();
    Mat::from_fn(n, n, |i, j| if perm[i] == j { sign[i] } else { 0.0 })
}

/// The toy's elements worked out by hand: (obs_perm, obs_sign, act_perm, act_sign) for
/// e, left-right, front-hind and left-right·front-hind.
#[allow(clippy::type_complexity)]
fn by_hand() -> [(Vec<usize>, Vec<f64>, Vec<usize>, Vec<f64>); 4] {
    let cat = |parts: &[&[usize]]| parts.concat();
    let sig = |parts: &[&[f64]]| parts.concat();
    [
        // e
        (
            (0..20).collect(),
            vec![1.0; 20],
            (0..5).collect(),
            vec![1.0; 5],
        ),
        // left-right: limbs swap sideways (F = -1), yaw flips; v, front, hind, h flip y in place;
        // the one-hot entry b goes to b xor 1
        (
            cat(&[
                &[1, 0, 3, 2, 4],
                &[5, 6, 7],
                &[8, 9],
                &[10, 11],
                &[12, 13, 14, 15],
                &[17, 16, 19, 18],
            ]),
            sig(&[
                &[-1.0; 5],
                &[1.0, -1.0, 1.0],
                &[1.0, -1.0],
                &[1.0, -1.0],
                &[1.0, -1.0, 1.0, -1.0],
                &[1.0; 4],
            ]),
            vec![1, 0, 3, 2, 4],
            vec![-1.0; 5],
        ),
        // front-hind: FL <-> HL, FR <-> HR (F = +1), yaw flips; v and h flip x; front <-> hind
        // flipping x; b goes to b xor 2
        (
            cat(&[
                &[2, 3, 0, 1, 4],
                &[5, 6, 7],
                &[10, 11],
                &[8, 9],
                &[12, 13, 14, 15],
                &[18, 19, 16, 17],
            ]),
            sig(&[
                &[1.0, 1.0, 1.0, 1.0, -1.0],
                &[-1.0, 1.0, 1.0],
                &[-1.0, 1.0],
                &[-1.0, 1.0],
                &[-1.0, 1.0, -1.0, 1.0],
                &[1.0; 4],
            ]),
            vec![2, 3, 0, 1, 4],
            vec![1.0, 1.0, 1.0, 1.0, -1.0],
        ),
        // both: FL <-> HR, FR <-> HL with F = -1 · +1, yaw with -1 · -1; v and h flip x and y;
        // front <-> hind flipping both; b goes to b xor 3
        (
            cat(&[
                &[3, 2, 1, 0, 4],
                &[5, 6, 7],
                &[10, 11],
                &[8, 9],
                &[12, 13, 14, 15],
                &[19, 18, 17, 16],
            ]),
            sig(&[
                &[-1.0, -1.0, -1.0, -1.0, 1.0],
                &[-1.0, -1.0, 1.0],
                &[-1.0, -1.0],
                &[-1.0, -1.0],
                &[-1.0; 4],
                &[1.0; 4],
            ]),
            vec![3, 2, 1, 0, 4],
            vec![-1.0, -1.0, -1.0, -1.0, 1.0],
        ),
    ]
}

#[test]
fn the_k4_elements_are_the_ones_worked_out_by_hand() {
    let g = group(&k4());
    assert_eq!(g.names, ["left-right", "front-hind"]);
    assert_eq!((g.order(), g.declared_order), (4, Some(4)));
    for (b, (obs_perm, obs_sign, act_perm, act_sign)) in by_hand().iter().enumerate() {
        let e = g.element(b);
        assert_eq!(e.m_s(), matrix(obs_perm, obs_sign), "M_s of element {b}");
        assert_eq!(e.m_a(), matrix(act_perm, act_sign), "M_a of element {b}");
        assert_eq!(
            (&e.obs_perm, &e.obs_sign, &e.act_perm, &e.act_sign),
            (obs_perm, obs_sign, act_perm, act_sign),
            "element {b}"
        );
    }
    // element 1 is the joint table's mirror, and element 2 the generator's own operators
    let ops = &g.generators[0];
    assert_eq!(
        (&ops.obs_perm, &ops.act_perm),
        (&by_hand()[1].0, &by_hand()[1].2)
    );
    assert_eq!(
        (&g.generators[1].obs_sign, &g.generators[1].act_sign),
        (&by_hand()[2].1, &by_hand()[2].3)
    );
    assert_eq!(
        (0..4).map(|b| g.element_name(b)).collect::<Vec<_>>(),
        ["e", "left-right", "front-hind", "left-right·front-hind"]
    );
    // the one-hot has |G| entries, named by element
    assert_eq!(ops.obs_dim, 20);
    assert_eq!(ops.onehot_entries, [16, 17, 18, 19]);
    assert_eq!(ops.onehot, Some((16, 17)));
    assert_eq!(g.generators[1].onehot, Some((16, 18)));
    let names: Vec<String> = (15..20).map(|i| ops.obs_name(i)).collect();
    assert_eq!(
        names,
        ["h[3]", "onehot[0]", "onehot[1]", "onehot[2]", "onehot[3]"]
    );
    assert_eq!(
        verify::obs_names(ops)[16..],
        ["onehot[0]", "onehot[1]", "onehot[2]", "onehot[3]"]
    );
    // generator 1's sides are its own, in joint-table order
    use verify::spec::Side::{L, LR, R};
    assert_eq!(g.generators[1].joint_sides, [L, L, R, R, LR]);
    assert_eq!(g.generators[1].left, [0, 1, 4]);
}

#[test]
fn the_k4_parts_and_merge_weights_are_the_ones_worked_out_by_hand() {
    let g = group(&k4());
    // FL and yaw are L or L+R under both generators
    assert_eq!(g.base_joints(), [0, 4]);
    let parts = g.parts();
    assert_eq!(parts.idx, [[0, 4], [1, 4], [2, 4], [3, 4]]);
    assert_eq!(
        parts.sign,
        [[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]]
    );
    // yaw is placed by all four elements: the mean of its four copies
    assert_eq!(g.merge_weight(), [1.0, 1.0, 1.0, 1.0, 0.25]);
}

#[test]
fn the_k4_spec_passes_every_check_of_both_generators_and_the_group() {
    let r = audit(&k4());
    let names: Vec<&str> = r.checks.iter().map(|c| c.name.as_str()).collect();
    let mut want: Vec<String> = CHECK_NAMES.iter().map(|n| n.to_string()).collect();
    want.extend(CHECK_NAMES.iter().map(|n| format!("{n}[front-hind]")));
    want.extend(GROUP_CHECK_NAMES.iter().map(|n| n.to_string()));
    assert_eq!(names, want);
    assert!(r.passed(), "{:?}", failed(&r));
    assert_eq!(
        detail(&r, "generators_commute"),
        "1 pair of generators commutes: M_s (20 × 20), M_a (5 × 5)"
    );
    assert_eq!(
        detail(&r, "group_order"),
        "|G| = 4: the 4 products of 2 generators are distinct (declared 4)"
    );
    assert_eq!(
        detail(&r, "parts_cover"),
        "h = 2 base joints × 4 elements place every one of the 5 joints"
    );
    assert_eq!(
        detail(&r, "onehot_swap"),
        "M_s maps onehot[b] to onehot[b xor 1] for each of the 4 entries"
    );
    assert_eq!(
        detail(&r, "onehot_swap[front-hind]"),
        "M_s maps onehot[b] to onehot[b xor 2] for each of the 4 entries"
    );
    assert_eq!(
        detail(&r, "split_sides[front-hind]"),
        "h = 3 (2 L/R pairs + 1 L+R joints)"
    );
}

/// Each generator an involution on its own, but FL and HL flip under front-hind while FR and HR do
/// not: left-right then front-hind takes FL to -HR, the other order to +HR.
#[test]
fn generators_that_do_not_commute_fail_generators_commute_naming_them() {
    let mut joints = FH_JOINTS;
    joints[0] = "{ name = \"FL\", side = \"L\", flip = -1, to = \"HL\" }";
    joints[1] = "{ name = \"HL\", side = \"R\", flip = -1, to = \"FL\" }";
    let text = k4_with(&joints, &FH_OBS);
    let r = audit(&text);
    let c = only_failure(&r, "generators_commute");
    // element 3 is left-right · front-hind (front-hind applied first), by hand: FL reads
    // F_lr[FL] · F_fh[FR] · a[HR] = -a[HR], FR reads F_lr[FR] · F_fh[FL] · a[HL] = +a[HL], ...
    let e = group(&text).element(3);
    assert_eq!(
        (e.act_perm, e.act_sign),
        (vec![3, 2, 1, 0, 4], vec![-1.0, 1.0, -1.0, 1.0, 1.0])
    );
    assert_eq!(c.residual, 2.0);
    assert_eq!(
        c.detail,
        "left-right and front-hind do not commute: joint FL: left-right·front-hind gives -HR, \
         front-hind·left-right gives +HR (4 of 5 joints and 4 of 20 observation entries differ)"
    );
}

/// Only an observation block breaks commutation: the entry is named by block. Left-right flips
/// front's y but hind's x (each in place, an involution), front-hind swaps them flipping y (an
/// involution too): front[0] then reads +hind[0] in one order and -hind[0] in the other.
#[test]
fn generators_commute_names_an_observation_entry_when_the_joints_commute() {
    let mut obs = FH_OBS;
    obs[1] = "{ name = \"front\", flip = [1], to = \"hind\" }";
    obs[2] = "{ name = \"hind\", flip = [1], to = \"front\" }";
    let text = k4_with(&FH_JOINTS, &obs).replace(
        "name = \"hind\"\ndim = 2\nkind = \"extrinsic\"\nflip = [1]",
        "name = \"hind\"\ndim = 2\nkind = \"extrinsic\"\nflip = [0]",
    );
    let r = audit(&text);
    assert_eq!(
        only_failure(&r, "generators_commute").detail,
        "left-right and front-hind do not commute: obs front[0]: left-right·front-hind gives \
         +hind[0], front-hind·left-right gives -hind[0] (0 of 5 joints and 4 of 20 observation \
         entries differ)"
    );
}

#[test]
fn a_declared_group_order_that_is_not_2_to_the_k_fails_group_order() {
    let r = audit(&k4().replace("group_order = 4", "group_order = 8"));
    let c = only_failure(&r, "group_order");
    assert_eq!((c.residual, c.tolerance), (1.0, 0.0));
    assert_eq!(
        c.detail,
        "declared group_order 8, actual 4 (2^2 for 2 generators)"
    );
    // without a declared order the products alone are checked
    let r = audit(&k4().replace("group_order = 4\n", ""));
    assert!(r.passed(), "{:?}", failed(&r));
    assert_eq!(
        detail(&r, "group_order"),
        "|G| = 4: the 4 products of 2 generators are distinct (none declared)"
    );
}

/// A second generator equal to the first makes only two distinct elements (on everything but the
/// one-hot, which tells every element apart by construction).
#[test]
fn a_generator_equal_to_the_first_fails_group_order_naming_the_coinciding_elements() {
    let joints = [
        "{ name = \"FL\", side = \"L\", flip = -1, to = \"FR\" }",
        "{ name = \"FR\", side = \"R\", flip = -1, to = \"FL\" }",
        "{ name = \"HL\", side = \"L\", flip = -1, to = \"HR\" }",
        "{ name = \"HR\", side = \"R\", flip = -1, to = \"HL\" }",
        "{ name = \"yaw\", side = \"L+R\", flip = -1, to = \"yaw\" }",
    ];
    let obs = [
        "{ name = \"v\", flip = [1] }",
        "{ name = \"front\", flip = [1] }",
        "{ name = \"hind\", flip = [1] }",
        "{ name = \"h\", flip = [1] }",
    ];
    let text = format!("{TASK}{}{}", table(), generator("copy", &joints, &obs));
    let r = audit(&text);
    let c = only_failure(&r, "group_order");
    assert_eq!(c.residual, 2.0);
    assert_eq!(
        c.detail,
        "only 2 of the 4 products are distinct (the one-hot aside): elements left-right and copy \
         coincide; elements e and left-right·copy coincide"
    );
}

/// A wrong sign on one side of a pair in the second generator: that generator's own checks fail,
/// named with it, and the joint table's pass.
#[test]
fn a_wrong_sign_in_the_second_generator_fails_its_own_checks() {
    let mut obs = FH_OBS;
    obs[2] = "{ name = \"hind\", to = \"front\" }";
    let r = audit(&k4_with(&FH_JOINTS, &obs));
    assert_eq!(
        only_failure(&r, "obs_involution[front-hind]").detail,
        "obs front[0]: sign=-1 but partner hind[0] has sign=1; obs hind[0]: sign=1 but partner \
         front[0] has sign=-1"
    );

    let mut joints = FH_JOINTS;
    joints[1] = "{ name = \"HL\", side = \"R\", flip = -1, to = \"FL\" }";
    let r = audit(&k4_with(&joints, &FH_OBS));
    let fails = failed(&r);
    assert!(fails.contains(&"act_involution[front-hind]"), "{fails:?}");
    assert!(
        fails.contains(&"split_consistency[front-hind]"),
        "{fails:?}"
    );
    // the joint table's checks do not fail
    assert!(
        fails
            .iter()
            .all(|n| n.ends_with("[front-hind]") || GROUP_CHECK_NAMES.contains(n)),
        "{fails:?}"
    );
    assert_eq!(
        detail(&r, "act_involution[front-hind]"),
        "joint FL: F=1 but partner HL has F=-1; joint HL: F=-1 but partner FL has F=1"
    );
    assert_eq!(
        detail(&r, "split_consistency[front-hind]"),
        "joint HL: F=-1 but partner FL has F=1"
    );
}

/// Sides of the second generator that leave only yaw as a base joint: no part places a limb.
#[test]
fn base_joints_that_do_not_cover_the_joints_fail_parts_cover() {
    let joints = [
        "{ name = \"FL\", side = \"R\", flip = 1, to = \"HL\" }",
        "{ name = \"HL\", side = \"R\", flip = 1, to = \"FL\" }",
        "{ name = \"FR\", side = \"L\", flip = 1, to = \"HR\" }",
        "{ name = \"HR\", side = \"L\", flip = 1, to = \"FR\" }",
        "{ name = \"yaw\", side = \"L+R\", flip = -1, to = \"yaw\" }",
    ];
    let r = audit(&k4_with(&joints, &FH_OBS));
    let c = r.check("parts_cover").unwrap();
    assert!(!c.passed);
    assert_eq!(c.residual, 4.0);
    assert_eq!(
        c.detail,
        "4 of the 5 joints placed by no part: FL, FR, HL and 1 more (base joints: yaw)"
    );
    assert!(failed(&r).contains(&"split_sides[front-hind]"));
    let g = group(&k4_with(&joints, &FH_OBS));
    assert_eq!(g.parts().idx, [[4], [4], [4], [4]]);
    // joints no part places keep weight 1
    assert_eq!(g.merge_weight(), [1.0, 1.0, 1.0, 1.0, 0.25]);
}

/// A spec of one generator: G = {e, g}, its parts are the halves, and a declared order is checked.
#[test]
fn one_generator_is_the_group_of_two_with_the_halves_as_parts() {
    let g = verify::group(common::toy_reach()).unwrap();
    let ops = Operators::from_spec(&spec::load(common::toy_reach()).unwrap());
    assert_eq!(g.names, ["mirror"]);
    assert_eq!(g.order(), 2);
    assert_eq!(g.generators, [ops.clone()]);
    let e = g.element(1);
    assert_eq!((&e.obs_perm, &e.obs_sign), (&ops.obs_perm, &ops.obs_sign));
    assert_eq!((&e.act_perm, &e.act_sign), (&ops.act_perm, &ops.act_sign));
    assert_eq!(g.element(0).m_s(), Mat::<f64>::identity(18, 18));
    let parts = g.parts();
    assert_eq!(parts.idx, [ops.left.clone(), ops.right.clone()]);
    assert_eq!(parts.sign, [vec![1.0; 2], ops.half_sign.clone()]);
    assert_eq!(g.merge_weight(), [1.0; 4]);

    let text = std::fs::read_to_string(common::toy_reach()).unwrap();
    let declared = |order: usize| {
        let text = text.replacen("[task]\n", &format!("[task]\ngroup_order = {order}\n"), 1);
        assert!(text.contains("group_order"), "no [task] line in toy-reach");
        let dir = common::write_spec("toy-reach.toml", "")
            .parent()
            .unwrap()
            .to_owned();
        copy_robots(&dir);
        let path = dir.join("toy-reach.toml");
        std::fs::write(&path, text).unwrap();
        verify::static_audit(&path).unwrap()
    };
    let r = declared(4);
    let names: Vec<&str> = r.checks.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names[..CHECK_NAMES.len()], CHECK_NAMES);
    assert_eq!(names[CHECK_NAMES.len()..], ["group_order"]);
    assert_eq!(
        only_failure(&r, "group_order").detail,
        "declared group_order 4, actual 2 (2^1 for 1 generator)"
    );
    let r = declared(2);
    assert!(r.passed(), "{:?}", failed(&r));
    assert_eq!(
        detail(&r, "group_order"),
        "|G| = 2: the 2 products of 1 generator are distinct (declared 2)"
    );
}

/// The robot files beside the shipped specs, copied next to a spec written elsewhere.
fn copy_robots(dir: &std::path::Path) {
    let src = common::tasks_dir().join("robots");
    std::fs::create_dir_all(dir.join("robots")).unwrap();
    for entry in std::fs::read_dir(src).unwrap() {
        let p = entry.unwrap().path();
        std::fs::copy(&p, dir.join("robots").join(p.file_name().unwrap())).unwrap();
    }
}

/// For every shipped spec of one generator the group's parts are its halves and the merge weights
/// are M_split⁻¹'s.
#[test]
fn shipped_specs_of_one_generator_have_their_halves_as_parts() {
    let tasks = common::tasks_dir();
    let mut checked = 0;
    for dir in [tasks.clone(), tasks.join("paper")] {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let s = spec::load(&path).unwrap();
            let g = Group::from_spec(&s);
            if !s.generators.is_empty() {
                assert_eq!(g.order(), 1 << (1 + s.generators.len()));
                continue;
            }
            let ops = &g.generators[0];
            let parts = g.parts();
            assert_eq!(
                parts.idx,
                [ops.left.clone(), ops.right.clone()],
                "{}",
                path.display()
            );
            let ones = vec![1.0; ops.half_dim()];
            assert_eq!(
                parts.sign,
                [ones, ops.half_sign.clone()],
                "{}",
                path.display()
            );
            // M_split⁻¹[j, c] is the joint's weight on each of its copies
            let inv = ops.m_split_inv();
            let w = g.merge_weight();
            for j in 0..ops.act_dim {
                for c in 0..2 * ops.half_dim() {
                    assert!(
                        inv[(j, c)] == 0.0 || inv[(j, c)] == w[j],
                        "{}",
                        path.display()
                    );
                }
            }
            checked += 1;
        }
    }
    assert!(checked >= 20, "{checked} specs");
}

// --- the reader's errors ------------------------------------------------------------------------

/// Asserts that the spec is rejected with exactly `<path>: <field>: <problem>`.
#[track_caller]
fn expect_error(text: &str, field: &str, problem: &str) {
    common::expect_spec_error("k4.toml", text, field, problem);
}

fn with_joint(k: usize, row: &str) -> String {
    let mut joints = FH_JOINTS;
    joints[k] = row;
    k4_with(&joints, &FH_OBS)
}

fn with_obs(k: usize, row: &str) -> String {
    let mut obs = FH_OBS;
    obs[k] = row;
    k4_with(&FH_JOINTS, &obs)
}

#[test]
fn task_generator_and_group_order_are_checked() {
    expect_error(
        &k4().replace("generator = \"left-right\"", "generator = \"\""),
        "task.generator",
        "must not be empty",
    );
    expect_error(
        &k4().replace("generator = \"left-right\"", "generator = 2"),
        "task.generator",
        "expected a string, got integer 2",
    );
    expect_error(
        &k4().replace("group_order = 4", "group_order = 0"),
        "task.group_order",
        "must be at least 1, got 0",
    );
    // without task.generator the joint table's mirror is "mirror"
    let text = k4().replace("generator = \"left-right\"\n", "");
    assert_eq!(group(&text).names, ["mirror", "front-hind"]);
    expect_error(
        &text.replace("name = \"front-hind\"", "name = \"mirror\""),
        "generators[0].name",
        "'mirror' is the name of the joint table's own generator (task.generator)",
    );
}

#[test]
fn generator_rows_are_checked_field_by_field() {
    expect_error(
        &k4().replace("name = \"front-hind\"", "name = \"left-right\""),
        "generators[0].name",
        "'left-right' is the name of the joint table's own generator (task.generator)",
    );
    expect_error(
        &format!("{}{}", k4(), generator("front-hind", &FH_JOINTS, &FH_OBS)),
        "generators[1].name",
        "duplicate name 'front-hind' (also generators[0])",
    );
    expect_error(
        &k4().replace("name = \"front-hind\"", "name = \"\""),
        "generators[0].name",
        "must not be empty",
    );
    expect_error(
        &k4().replace("name = \"front-hind\"\n", ""),
        "generators[0].name",
        "missing field",
    );
    expect_error(
        &k4().replace("name = \"front-hind\"", "name = \"front-hind\"\nplane = 2"),
        "generators[0].plane",
        "unknown field (expected one of: name, joints, obs)",
    );
    let no_joints = format!(
        "{TASK}{}\n[[generators]]\nname = \"front-hind\"\nobs = []\n",
        table()
    );
    expect_error(&no_joints, "generators[0].joints", "missing field");
    expect_error(
        &no_joints.replace("obs = []", "joints = 3"),
        "generators[0].joints",
        "expected a list of tables, got integer 3",
    );
    expect_error(
        &with_joint(1, "\"HL\""),
        "generators[0].joints[1]",
        "expected a table, got string \"HL\"",
    );
    expect_error(
        &k4_with(&FH_JOINTS, &["{ name = \"v\", flip = [0] }", "7"]),
        "generators[0].obs[1]",
        "expected a table, got integer 7",
    );
    expect_error(
        &format!(
            "{TASK}{}\n[[generators]]\nname = \"front-hind\"\njoints = [\n  {}\n]\nobs = 1\n",
            table(),
            FH_JOINTS.join(",\n  ")
        ),
        "generators[0].obs",
        "expected a list of tables, got integer 1",
    );
    expect_error(
        &format!("generators = 3\n{TASK}{}", table()),
        "generators",
        "expected an array of tables ([[generators]]), got integer 3",
    );
}

#[test]
fn generator_joint_rows_list_every_joint_once() {
    expect_error(
        &with_joint(2, "{ name = \"FX\", side = \"L\", flip = 1, to = \"HR\" }"),
        "generators[0].joints[2].name",
        "unknown joint 'FX'",
    );
    expect_error(
        &with_joint(2, "{ name = \"FL\", side = \"L\", flip = 1, to = \"HR\" }"),
        "generators[0].joints[2].name",
        "joint 'FL' is already listed in generators[0].joints[0]",
    );
    expect_error(
        &k4_with(&FH_JOINTS[..4], &FH_OBS),
        "generators[0].joints",
        "joint 'yaw' is not listed (each joint of the table once)",
    );
    expect_error(
        &with_joint(0, "{ name = \"FL\", side = \"M\", flip = 1, to = \"HL\" }"),
        "generators[0].joints[0].side",
        "unknown side 'M' (expected \"L\", \"R\" or \"L+R\")",
    );
    expect_error(
        &with_joint(0, "{ name = \"FL\", side = \"L\", flip = 0, to = \"HL\" }"),
        "generators[0].joints[0].flip",
        "must be 1 or -1, got 0",
    );
    expect_error(
        &with_joint(0, "{ name = \"FL\", side = \"L\", flip = 1, to = \"HX\" }"),
        "generators[0].joints[0].to",
        "unknown joint 'HX'",
    );
    expect_error(
        &with_joint(2, "{ name = \"FR\", side = \"L\", flip = 1, to = \"HL\" }"),
        "generators[0].joints[2].to",
        "'HL' is already the target of generators[0].joints[0]",
    );
    expect_error(
        &with_joint(0, "{ name = \"FL\", side = \"L\", flip = 1 }"),
        "generators[0].joints[0].to",
        "missing field",
    );
    expect_error(
        &with_joint(
            0,
            "{ name = \"FL\", side = \"L\", flip = 1, to = \"HL\", dim = 1 }",
        ),
        "generators[0].joints[0].dim",
        "unknown field (expected one of: name, side, flip, to)",
    );
}

#[test]
fn generator_obs_rows_list_every_block_that_is_not_joint_indexed_once() {
    expect_error(
        &k4_with(
            &FH_JOINTS,
            &[
                FH_OBS[0],
                FH_OBS[1],
                FH_OBS[2],
                FH_OBS[3],
                "{ name = \"q\" }",
            ],
        ),
        "generators[0].obs[4].name",
        "block 'q' is joint-indexed: it follows the generator's joint rows and is not listed",
    );
    expect_error(
        &with_obs(0, "{ name = \"w\", flip = [0] }"),
        "generators[0].obs[0].name",
        "unknown block 'w'",
    );
    expect_error(
        &with_obs(3, "{ name = \"v\", flip = [0] }"),
        "generators[0].obs[3].name",
        "block 'v' is already listed in generators[0].obs[0]",
    );
    expect_error(
        &k4_with(&FH_JOINTS, &FH_OBS[..3]),
        "generators[0].obs",
        "block 'h' is not listed (each block that is not joint-indexed once)",
    );
    expect_error(
        &with_obs(0, "{ name = \"v\", flip = [3] }"),
        "generators[0].obs[0].flip",
        "index 3 out of range for dim 3",
    );
    expect_error(
        &with_obs(3, "{ name = \"h\", flip = [2] }"),
        "generators[0].obs[3].flip",
        "index 2 out of range for flip_period 2",
    );
    expect_error(
        &with_obs(0, "{ name = \"v\", flip = [0, 0] }"),
        "generators[0].obs[0].flip",
        "index 0 listed twice",
    );
    expect_error(
        &with_obs(0, "{ name = \"v\", flip = [-1] }"),
        "generators[0].obs[0].flip",
        "index -1 (entry 0) is negative",
    );
    expect_error(
        &with_obs(1, "{ name = \"front\", flip = [0], to = \"back\" }"),
        "generators[0].obs[1].to",
        "unknown block 'back'",
    );
    expect_error(
        &with_obs(0, "{ name = \"v\", flip = [0], to = \"q\" }"),
        "generators[0].obs[0].to",
        "block 'q' is joint-indexed (it maps by the generator's joint rows, to itself)",
    );
    expect_error(
        &with_obs(0, "{ name = \"v\", flip = [0], to = \"front\" }"),
        "generators[0].obs[0].to",
        "block 'front' has dim 2, 'v' has dim 3",
    );
    expect_error(
        &with_obs(2, "{ name = \"hind\", flip = [0] }"),
        "generators[0].obs[2].to",
        "'hind' is already the target of generators[0].obs[1]",
    );
    expect_error(
        &with_obs(0, "{ name = \"v\", flip = [0], dim = 3 }"),
        "generators[0].obs[0].dim",
        "unknown field (expected one of: name, flip, to)",
    );
    // flip defaults to [] and obs to an empty list: a spec whose blocks are all joint-indexed
    let all_joints = format!(
        "{TASK}{}\n[[generators]]\nname = \"front-hind\"\njoints = [\n  {}\n]\n",
        joints_and_q(),
        FH_JOINTS.join(",\n  ")
    );
    let r = audit(&all_joints);
    assert!(r.passed(), "{:?}", failed(&r));
    let g = group(&with_obs(0, "{ name = \"v\" }"));
    assert_eq!(g.generators[1].obs_sign[5..8], [1.0; 3]);
}

#[test]
fn generators_need_symmetric_mode_their_own_joint_table_and_a_bounded_group() {
    expect_error(
        &k4().replace("mode = \"symmetric\"", "mode = \"asymmetric\""),
        "generators",
        "mode = \"asymmetric\" (eq. 9) allows one generator only, and the spec declares \
         [[generators]]",
    );
    expect_error(
        &k4().replace(
            "group_order = 4\n",
            "group_order = 4\nrobot = \"toy-arms\"\n",
        ),
        "generators",
        "a spec with generators lists its own joint table; this one names robot 'toy-arms' \
         (task.robot)",
    );
    let rows: String = ["a", "b", "c", "d"]
        .iter()
        .map(|n| generator(n, &FH_JOINTS, &FH_OBS))
        .collect();
    expect_error(
        &format!("{TASK}{}{rows}", table()),
        "generators",
        "4 rows, more than the 3 a spec may list (|G| at most 16)",
    );
    // the one-hot's |G| entries count toward the observation's bound
    let big = "[[obs]]\nname = \"big\"\ndim = 4085\nkind = \"intrinsic\"\n";
    let table = joints_and_q();
    let obs = ["{ name = \"big\" }"];
    let text = format!(
        "{TASK}{table}\n{big}{}{}",
        generator("front-hind", &FH_JOINTS, &obs),
        generator("up-down", &FH_JOINTS, &obs)
    );
    let path = common::write_spec("k4.toml", &text);
    let err = spec::load(&path).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}: generators: the one-hot's 8 entries bring the observation to 4098 entries, more \
             than the 4096 a spec may have",
            path.display()
        )
    );
    let text = format!(
        "{TASK}{table}\n{big}{}",
        generator("front-hind", &FH_JOINTS, &obs)
    );
    let s = spec::load(common::write_spec("k4.toml", &text)).unwrap();
    assert_eq!(Operators::from_spec(&s).obs_dim, 4094);
}

/// A spec without [[generators]] that leaves generators = [] means what it meant before.
#[test]
fn an_empty_generator_list_is_one_generator() {
    let text =
        format!("generators = []\n{TASK}{}", table()).replace("group_order = 4", "group_order = 2");
    let r = audit(&text);
    assert!(r.passed(), "{:?}", failed(&r));
    let g = group(&text);
    assert_eq!((g.order(), g.generators[0].obs_dim), (2, 18));
}

/// Raw arrays with a one-hot of |G| = 4 entries: generator `i` maps entry b to b xor 2^i.
#[test]
fn raw_arrays_take_a_one_hot_of_four_entries() {
    let raw = |perm: &[i64], onehot: &[i64], bit: usize| {
        Operators::from_arrays_with_onehot(perm, &[1.0; 4], &[0], &[1.0], &[0], onehot, bit)
    };
    let ops = raw(&[2, 3, 0, 1], &[0, 1, 2, 3], 2).unwrap();
    assert_eq!(
        (ops.onehot, ops.obs_name(2)),
        (Some((0, 2)), "s[2] (onehot[2])".to_owned())
    );
    let r = verify::static_checks(&ops).unwrap();
    assert!(r.passed(), "{:?}", failed(&r));
    assert_eq!(
        detail(&r, "onehot_swap"),
        "M_s maps onehot[b] to onehot[b xor 2] for each of the 4 entries"
    );
    // the same permutation is not the joint table's mirror (b xor 1)
    let r = verify::static_checks(&raw(&[2, 3, 0, 1], &[0, 1, 2, 3], 1).unwrap()).unwrap();
    let c = only_failure(&r, "onehot_swap");
    assert_eq!(c.residual, 1.0);
    assert_eq!(
        c.detail,
        "M_s does not map s[0] (onehot[0]) to s[1] (onehot[1]) (entry s[1] (onehot[1]) reads s[3] \
         (onehot[3]) with sign 1); M_s does not map s[1] (onehot[1]) to s[0] (onehot[0]) (entry s[0] \
         (onehot[0]) reads s[2] (onehot[2]) with sign 1); M_s does not map s[2] (onehot[2]) to s[3] \
         (onehot[3]) (entry s[3] (onehot[3]) reads s[1] (onehot[1]) with sign 1); and 1 more"
    );
    let err =
        |perm: &[i64], onehot: &[i64], bit: usize| raw(perm, onehot, bit).unwrap_err().to_string();
    assert_eq!(
        err(&[0, 1, 2, 3], &[0, 1, 2], 1),
        "onehot has 3 entries; a one-hot has 2, or |G| = 2^k for k generators"
    );
    assert_eq!(
        err(&[0, 1, 2, 3], &[0, 1, 2, 3], 4),
        "onehot_bit = 4 is not a power of two below the one-hot's 4 entries"
    );
    assert_eq!(
        err(&[0, 1, 2, 3], &[0, 1, 0, 3], 1),
        "onehot[2] = 0 names the same entry as onehot[0]"
    );
    assert_eq!(
        err(&[0, 1, 2, 3], &[0, 1, 2, 9], 1),
        "onehot[3] = 9 is out of range for obs_dim 4"
    );
    assert_eq!(
        err(&[0, 1, 2, 3], &[3, 3], 1),
        "onehot = (3, 3) names the same entry twice"
    );
}
