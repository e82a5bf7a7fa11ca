//! Bad input yields one line naming the file, the field and the problem; listed known
//! inconsistencies become warnings; specs that parse but are not symmetric fail named checks.

mod common;

use std::path::Path;

use common::{joint, obs, obs_joints};
use verify::VerifyError;

const TASK: &str = "[task]\nname = \"x\"\nmode = \"symmetric\"\ntotal_obs = 13\ntotal_act = 5\n\n";

fn joints() -> Vec<String> {
    vec![
        joint("left_hip", "L", -1, "right_hip"),
        joint("left_knee", "L", 1, "right_knee"),
        joint("right_hip", "R", -1, "left_hip"),
        joint("right_knee", "R", 1, "left_knee"),
        joint("waist", "L+R", -1, "waist"),
    ]
}

fn blocks() -> Vec<String> {
    vec![
        obs_joints("q", 5),
        obs("f_L", 3, "intrinsic", "[1]", Some("f_R")),
        obs("f_R", 3, "intrinsic", "[1]", Some("f_L")),
        obs("ball", 2, "extrinsic", "[0]", None),
    ]
}

fn render(task: &str, joints: &[String], blocks: &[String], extra: &str) -> String {
    format!(
        "{task}{}{}{extra}\n[train]\nclip = 0.2\n\n[env]\nepisode_length = 10\n",
        joints.concat(),
        blocks.concat()
    )
}

/// The base spec with joint row `k` replaced by `row`.
fn with_joint(k: usize, row: String) -> String {
    let mut j = joints();
    j[k] = row;
    render(TASK, &j, &blocks(), "")
}

/// The base spec with block `k` replaced by `row`.
fn with_block(k: usize, row: String) -> String {
    let mut b = blocks();
    b[k] = row;
    render(TASK, &joints(), &b, "")
}

/// The base spec with `from` replaced by `to` in joint row `k`.
fn edit_joint(k: usize, from: &str, to: &str) -> String {
    with_joint(k, joints()[k].replace(from, to))
}

/// The base spec with `from` replaced by `to` in block `k`.
fn edit_block(k: usize, from: &str, to: &str) -> String {
    with_block(k, blocks()[k].replace(from, to))
}

/// Writes the spec to a temp `tasks/x.toml` and returns (path, result).
fn load(text: &str) -> (String, Result<verify::Report, VerifyError>) {
    let path = common::write_spec("x.toml", text);
    let shown = path.display().to_string();
    (shown, verify::static_audit(&path))
}

/// Asserts that loading fails with exactly `<path>: <field>: <problem>`.
#[track_caller]
fn expect_error(text: &str, field: &str, problem: &str) {
    common::expect_spec_error("x.toml", text, field, problem);
}

#[test]
fn the_base_spec_is_valid() {
    let (_, r) = load(&render(TASK, &joints(), &blocks(), ""));
    let r = r.unwrap();
    assert!(r.passed(), "{r:#?}");
    assert!(r.warnings.is_empty());
}

#[test]
fn unknown_joint() {
    expect_error(
        &with_joint(3, joint("right_knee", "R", 1, "left_hipp")),
        "joints[3].to",
        "unknown joint 'left_hipp'",
    );
}

#[test]
fn flip_index_out_of_range() {
    expect_error(
        &with_block(2, obs("f_R", 3, "intrinsic", "[1, 4]", Some("f_L"))),
        "obs[2].flip",
        "index 4 out of range for dim 3",
    );
}

#[test]
fn joint_flip_not_unit() {
    expect_error(
        &with_joint(4, joint("waist", "L+R", 2, "waist")),
        "joints[4].flip",
        "must be 1 or -1, got 2",
    );
}

#[test]
fn duplicated_target() {
    expect_error(
        &with_joint(3, joint("right_knee", "R", 1, "left_hip")),
        "joints[3].to",
        "'left_hip' is already the target of joints[2]",
    );
}

#[test]
fn to_between_blocks_of_different_dim() {
    expect_error(
        &with_block(2, obs("f_R", 2, "intrinsic", "[1]", Some("f_L"))),
        "obs[1].to",
        "block 'f_R' has dim 2, 'f_L' has dim 3",
    );
}

#[test]
fn joint_indexed_dim_not_joint_count() {
    expect_error(
        &with_block(0, obs_joints("q", 4)),
        "obs[0].dim",
        "joint-indexed block has dim 4 but the joint list has 5 entries (not listed in known_inconsistencies)",
    );
}

#[test]
fn totals_that_do_not_add_up() {
    let task = TASK.replace("total_obs = 13", "total_obs = 14");
    expect_error(
        &render(&task, &joints(), &blocks(), ""),
        "task.total_obs",
        "printed 14 but the blocks sum to 13 (not listed in known_inconsistencies)",
    );
    let task = TASK.replace("total_act = 5", "total_act = 6");
    expect_error(
        &render(&task, &joints(), &blocks(), ""),
        "task.total_act",
        "printed 6 but the joint list has 5 entries (not listed in known_inconsistencies)",
    );
}

#[test]
fn malformed_toml_is_one_line() {
    let text = render(TASK, &joints(), &blocks(), "").replace("name = \"x\"", "name = \"x");
    let (path, r) = load(&text);
    let msg = r.unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("{path}: toml: line 2, column ")),
        "{msg}"
    );
    assert!(!msg.contains('\n'), "{msg:?}");
    let text = render(TASK, &joints(), &blocks(), "").replace("[[obs]]", "[[obs]");
    let (path, r) = load(&text);
    let msg = r.unwrap_err().to_string();
    assert!(msg.starts_with(&format!("{path}: toml: line ")), "{msg}");
    assert!(!msg.contains('\n'), "{msg:?}");
}

#[test]
fn missing_and_mistyped_fields() {
    expect_error(
        &edit_joint(1, "side = \"L\"\n", ""),
        "joints[1].side",
        "missing field",
    );

    expect_error(
        &edit_joint(0, "flip = -1", "flip = \"-1\""),
        "joints[0].flip",
        "expected an integer, got string \"-1\"",
    );

    expect_error(
        &edit_block(3, "dim = 2", "dim = 2.0"),
        "obs[3].dim",
        "expected an integer, got float 2",
    );

    expect_error(
        &edit_block(3, "dim = 2\n", ""),
        "obs[3].dim",
        "missing field",
    );

    expect_error(
        &edit_block(3, "flip = [0]", "flip = [\"x\"]"),
        "obs[3].flip",
        "entry 0: expected a non-negative integer, got string \"x\"",
    );

    expect_error(
        &edit_block(0, "joints = true", "joints = \"yes\""),
        "obs[0].joints",
        "expected a boolean, got string \"yes\"",
    );

    let task = TASK.replace("name = \"x\"\n", "");
    expect_error(
        &render(&task, &joints(), &blocks(), ""),
        "task.name",
        "missing field",
    );

    let task = TASK.replace("mode = \"symmetric\"\n", "");
    expect_error(
        &render(&task, &joints(), &blocks(), ""),
        "task.mode",
        "missing field",
    );

    expect_error(
        &render("", &joints(), &blocks(), ""),
        "task",
        "missing table [task]",
    );
    expect_error(
        &render(TASK, &[], &blocks(), ""),
        "joints",
        "missing: the spec lists no [[joints]] rows",
    );
    expect_error(
        &render(TASK, &joints(), &[], ""),
        "obs",
        "missing: the spec lists no [[obs]] rows",
    );
}

#[test]
fn bad_side_kind_and_mode_strings() {
    expect_error(
        &with_joint(1, joint("left_knee", "M", 1, "right_knee")),
        "joints[1].side",
        "unknown side 'M' (expected \"L\", \"R\" or \"L+R\")",
    );
    expect_error(
        &with_block(3, obs("ball", 2, "inner", "[0]", None)),
        "obs[3].kind",
        "unknown kind 'inner' (expected \"intrinsic\" or \"extrinsic\")",
    );
    let task = TASK.replace("\"symmetric\"", "\"mirror\"");
    expect_error(
        &render(&task, &joints(), &blocks(), ""),
        "task.mode",
        "unknown mode 'mirror' (expected \"symmetric\" or \"asymmetric\")",
    );
}

#[test]
fn duplicate_names() {
    expect_error(
        &with_joint(4, joint("left_hip", "L+R", -1, "left_hip")),
        "joints[4].name",
        "duplicate name 'left_hip' (also joints[0])",
    );
    expect_error(
        &with_block(3, obs("f_L", 2, "extrinsic", "[0]", None)),
        "obs[3].name",
        "duplicate name 'f_L' (also obs[1])",
    );
}

#[test]
fn flip_or_to_on_a_joint_block() {
    let not_allowed = "not allowed on a joint-indexed block (it follows the joint table's F and P)";
    for (key, line) in [
        ("flip", "flip = [1]"),
        ("to", "to = \"f_L\""),
        ("flip_period", "flip_period = 5"),
    ] {
        expect_error(
            &edit_block(0, "joints = true\n", &format!("joints = true\n{line}\n")),
            &format!("obs[0].{key}"),
            not_allowed,
        );
    }
}

#[test]
fn flip_period_problems() {
    expect_error(
        &edit_block(1, "flip = [1]", "flip = [1]\nflip_period = 2"),
        "obs[1].flip_period",
        "dim 3 is not a multiple of flip_period 2",
    );
    expect_error(
        &edit_block(1, "flip = [1]", "flip = [3]\nflip_period = 3"),
        "obs[1].flip",
        "index 3 out of range for flip_period 3",
    );
    expect_error(
        &edit_block(1, "flip = [1]", "flip = [0]\nflip_period = 0"),
        "obs[1].flip_period",
        "must be at least 1, got 0",
    );
}

#[test]
fn duplicate_flip_index() {
    expect_error(
        &with_block(1, obs("f_L", 3, "intrinsic", "[1, 2, 1]", Some("f_R"))),
        "obs[1].flip",
        "index 1 listed twice",
    );
}

#[test]
fn flip_period_repeats_the_flips() {
    // 2 fingertips × 3 entries, entry 1 of each flips.
    let mut b = blocks();
    b[1] = obs("f_L", 6, "intrinsic", "[1]\nflip_period = 3", Some("f_R"));
    b[2] = obs("f_R", 6, "intrinsic", "[1]\nflip_period = 3", Some("f_L"));
    let task = TASK.replace("total_obs = 13", "total_obs = 19");
    let path = common::write_spec("x.toml", &render(&task, &joints(), &b, ""));
    let ops = verify::operators(&path).unwrap();
    let f_l: Vec<f64> = ops.obs_sign[5..11].to_vec();
    assert_eq!(f_l, [1.0, -1.0, 1.0, 1.0, -1.0, 1.0]);
    assert_eq!(ops.obs_perm[5..11], [11, 12, 13, 14, 15, 16]);
    assert!(verify::static_audit(&path).unwrap().passed());
}

#[test]
fn unknown_fields_in_rows_and_unknown_blocks() {
    expect_error(
        &edit_joint(2, "flip = -1", "flp = -1"),
        "joints[2].flp",
        "unknown field (expected one of: name, side, flip, to)",
    );
    expect_error(
        &edit_block(3, "flip = [0]", "flips = [0]"),
        "obs[3].flips",
        "unknown field (expected one of: name, dim, kind, joints, flip, flip_period, to)",
    );
    expect_error(
        &with_block(1, obs("f_L", 3, "intrinsic", "[1]", Some("f_X"))),
        "obs[1].to",
        "unknown block 'f_X'",
    );
}

#[test]
fn unknown_top_level_tables_are_ignored() {
    let extra = "[rollout]\nsteps = 3\n[train.extra]\nfoo = \"bar\"\n";
    let (_, r) = load(&render(TASK, &joints(), &blocks(), extra));
    assert!(r.unwrap().passed());
}

#[test]
fn listed_inconsistencies_become_warnings_and_use_the_used_value() {
    let mut b = blocks();
    b[0] = obs_joints("q", 4);
    let task = TASK.replace("total_obs = 13", "total_obs = 12");
    // Listed in another order than the warnings come out (total_act, blocks, total_obs).
    let known =
        "[[known_inconsistencies]]\nfield = \"task.total_obs\"\nprinted = 12\nused = 13\n\n\
         [[known_inconsistencies]]\nfield = \"obs.q.dim\"\nprinted = 4\nused = 5\n\
         note = \"Table 1 prints 4.\"\n\n";
    let text = render(&task, &joints(), &b, known);
    let (path, r) = load(&text);
    let r = r.unwrap();
    assert!(r.passed(), "{r:#?}");
    assert_eq!(
        r.warnings,
        [
            format!("{path}: obs.q.dim: printed 4, using 5 (Table 1 prints 4.)"),
            format!("{path}: task.total_obs: printed 12, using 13 (printed inconsistency)"),
        ]
    );
    let spec = verify::spec::load(Path::new(&path)).unwrap();
    assert_eq!((spec.obs[0].dim, spec.obs[0].printed_dim), (5, 4));
    assert_eq!(verify::Operators::from_spec(&spec).obs_dim, 15);
}

#[test]
fn bad_known_inconsistency_rows() {
    let mut b = blocks();
    b[0] = obs_joints("q", 4);
    let row = |field: &str, printed: i64, used: i64| {
        format!("[[known_inconsistencies]]\nfield = \"{field}\"\nprinted = {printed}\nused = {used}\nnote = \"n\"\n\n")
    };
    expect_error(
        &render(TASK, &joints(), &b, &row("obs.q.dim", 4, 6)),
        "known_inconsistencies[0].used",
        "6 but the joint list has 5 entries",
    );
    expect_error(
        &render(TASK, &joints(), &b, &row("obs.q.dim", 3, 5)),
        "known_inconsistencies[0].printed",
        "3 but obs[0].dim is 4",
    );
    expect_error(
        &render(TASK, &joints(), &b, &row("obs.qq.dim", 4, 5)),
        "known_inconsistencies[0].field",
        "unknown block 'qq' in 'obs.qq.dim'",
    );
    expect_error(
        &render(TASK, &joints(), &b, &row("task.name", 4, 5)),
        "known_inconsistencies[0].field",
        "unknown field 'task.name' (expected \"task.total_obs\", \"task.total_act\" or \"obs.<block>.dim\")",
    );
    expect_error(
        &render(TASK, &joints(), &blocks(), &row("task.total_act", 5, 5)),
        "known_inconsistencies[0]",
        "printed and used are both 5: nothing to reconcile",
    );
    let twice = format!("{}{}", row("obs.q.dim", 4, 5), row("obs.q.dim", 4, 5));
    expect_error(
        &render(TASK, &joints(), &b, &twice),
        "known_inconsistencies[1].field",
        "'obs.q.dim' is already listed in known_inconsistencies[0]",
    );
    expect_error(
        &render(TASK, &joints(), &blocks(), &row("obs.ball.dim", 2, 3)),
        "known_inconsistencies[0].field",
        "block 'ball' is not joint-indexed: only a joint-indexed block's dim can differ from the one used",
    );
    let task = TASK.replace("total_act = 5\n", "");
    expect_error(
        &render(&task, &joints(), &blocks(), &row("task.total_act", 4, 5)),
        "known_inconsistencies[0].field",
        "task.total_act is not given in [task]",
    );
    let task = TASK.replace("total_act = 5", "total_act = 4");
    expect_error(
        &render(&task, &joints(), &blocks(), &row("task.total_act", 4, 6)),
        "known_inconsistencies[0].used",
        "6 but the joint list has 5 entries",
    );
}

#[test]
fn unreadable_file_is_an_io_error() {
    let path = common::tasks_dir().join("no-such-task.toml");
    let err = verify::static_audit(&path).unwrap_err();
    assert!(matches!(err, VerifyError::Io { .. }));
    let msg = err.to_string();
    assert!(
        msg.starts_with(&format!("{}: cannot read: ", path.display())),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
}

// ---- specs that parse but are not symmetric: the checks fail and name the entries ----

fn failing(text: &str) -> verify::Report {
    let (_, r) = load(text);
    let r = r.unwrap();
    assert!(!r.passed());
    r
}

#[test]
fn partner_with_a_different_flip() {
    let r = failing(&with_joint(3, joint("right_knee", "R", -1, "left_knee")));
    let c = r.check("act_involution").unwrap();
    assert!(!c.passed && c.residual == 2.0);
    common::assert_contains(
        &c.detail,
        "joint left_knee: F=1 but partner right_knee has F=-1",
    );
    let c = r.check("split_consistency").unwrap();
    assert_eq!(
        c.detail,
        "joint right_knee: F=-1 but partner left_knee has F=1"
    );
    let c = r.check("obs_involution").unwrap();
    common::assert_contains(
        &c.detail,
        "obs q[1] (left_knee): sign=1 but partner q[3] (right_knee) has sign=-1",
    );
    for name in [
        "act_permutation",
        "act_orthogonal",
        "split_sides",
        "split_inverse",
    ] {
        assert!(r.check(name).unwrap().passed, "{name}");
    }
}

#[test]
fn non_mutual_to() {
    // A 4-cycle: every target is distinct (P is a permutation) but P² ≠ I.
    let j = vec![
        joint("left_hip", "L", 1, "right_hip"),
        joint("left_knee", "L", 1, "right_knee"),
        joint("right_hip", "R", 1, "left_knee"),
        joint("right_knee", "R", 1, "left_hip"),
        joint("waist", "L+R", -1, "waist"),
    ];
    let r = failing(&render(TASK, &j, &blocks(), ""));
    let c = r.check("act_involution").unwrap();
    assert!(!c.passed);
    common::assert_contains(
        &c.detail,
        "joint left_hip maps to right_hip, but right_hip maps to left_knee (not back)",
    );
    assert!(r.check("act_permutation").unwrap().passed);
    assert!(!r.check("split_consistency").unwrap().passed);
}

#[test]
fn blocks_with_different_flips() {
    let r = failing(&with_block(
        2,
        obs("f_R", 3, "intrinsic", "[2]", Some("f_L")),
    ));
    let c = r.check("obs_involution").unwrap();
    assert_eq!(c.residual, 2.0);
    assert!(
        c.detail
            .starts_with("obs f_L[1]: sign=-1 but partner f_R[1] has sign=1"),
        "{}",
        c.detail
    );
    assert!(r.check("act_involution").unwrap().passed);
}

#[test]
fn one_way_block_to() {
    // f_L -> f_R but f_R (no `to`) maps to itself: f_R is the target of two blocks.
    expect_error(
        &with_block(2, obs("f_R", 3, "intrinsic", "[1]", None)),
        "obs[2].to",
        "'f_R' is already the target of obs[1]",
    );
    // The same operator handed over as arrays is caught by the checks, naming the entries.
    let perm = [2, 3, 0, 1, 4, 8, 9, 10, 8, 9, 10, 11, 12];
    let sign = [1.0; 13];
    let r = verify::check_arrays(&perm, &sign, &[0], &[1.0], &[0], None).unwrap();
    let c = r.check("obs_permutation").unwrap();
    assert_eq!(c.residual, 6.0); // 3 read twice + 3 never read
    assert!(
        c.detail
            .starts_with("obs s[8] is read by 2 entries (s[5], s[8])"),
        "{}",
        c.detail
    );
    assert!(c.detail.ends_with("; and 3 more"), "{}", c.detail);
}

#[test]
fn wrong_side_labels() {
    let j = vec![
        joint("left_hip", "L", -1, "right_hip"),
        joint("left_knee", "L", 1, "right_knee"),
        joint("right_hip", "L", -1, "left_hip"),
        joint("right_knee", "R", 1, "left_knee"),
        joint("waist", "L+R", -1, "waist"),
    ];
    let r = failing(&render(TASK, &j, &blocks(), ""));
    let c = r.check("split_sides").unwrap();
    assert!(!c.passed);
    common::assert_contains(
        &c.detail,
        "L joint left_hip has partner right_hip with side L, not R",
    );
    common::assert_contains(&c.detail, "3 L joints but 1 R joints");
    // Involutions are fine: only the side labels are wrong.
    assert!(r.check("act_involution").unwrap().passed);
}

#[test]
fn central_joint_mapping_elsewhere() {
    let j = vec![
        joint("left_hip", "L", -1, "right_hip"),
        joint("left_knee", "L+R", 1, "right_knee"),
        joint("right_hip", "R", -1, "left_hip"),
        joint("right_knee", "R", 1, "left_knee"),
        joint("waist", "L+R", -1, "waist"),
    ];
    let r = failing(&render(TASK, &j, &blocks(), ""));
    let c = r.check("split_sides").unwrap();
    common::assert_contains(
        &c.detail,
        "L+R joint left_knee maps to right_knee, not to itself",
    );
}

#[test]
fn asymmetric_mode_keeps_extrinsic_blocks_in_place() {
    let task = TASK.replace("\"symmetric\"", "\"asymmetric\"");
    let mut b = blocks();
    b[1] = obs("obj_a", 3, "extrinsic", "[1]", Some("obj_b"));
    b[2] = obs("obj_b", 3, "extrinsic", "[1]", Some("obj_a"));
    let path = common::write_spec("x.toml", &render(&task, &joints(), &b, ""));
    let ops = verify::operators(&path).unwrap();
    assert_eq!(ops.obs_perm[5..11], [5, 6, 7, 8, 9, 10]);
    assert_eq!(ops.obs_sign[5..11], [1.0, -1.0, 1.0, 1.0, -1.0, 1.0]);
    assert_eq!(ops.obs_perm[0..5], [2, 3, 0, 1, 4]); // joint-indexed blocks still permute
    assert!(verify::static_audit(&path).unwrap().passed());
}
