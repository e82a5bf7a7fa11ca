//! Robot files (`robots/<robot>.toml` beside a spec): a spec that names its robot takes the
//! robot's joint table and, with `use`, its blocks, and reads as the spec written out whole; a
//! missing or inconsistent robot file, or a bad `use`, is one line naming the files and the field.
//! The fixtures are tests/data/robots/twin.toml and the two specs beside it (pytest reads them too).

mod common;

use std::path::{Path, PathBuf};

use verify::{spec, Operators};

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data")
}

const JOINTS: &str = "
[[joints]]
side = \"L+R\"
to = \"waist\"
flip = -1
name = \"waist\"
[[joints]]
side = \"L\"
to = \"r_hip\"
flip = 1
name = \"l_hip\"
[[joints]]
side = \"R\"
to = \"l_hip\"
flip = 1
name = \"r_hip\"
[[joints]]
side = \"L\"
to = \"r_knee\"
flip = -1
name = \"l_knee\"
[[joints]]
side = \"R\"
to = \"l_knee\"
flip = -1
name = \"r_knee\"
";

fn block(name: &str, dim: usize, kind: &str, rest: &str) -> String {
    format!("[[obs]]\nkind = \"{kind}\"\nname = \"{name}\"\ndim = {dim}\n{rest}\n")
}

/// twin-walk.toml written out by hand, without its robot.
fn walk_inline() -> String {
    let f = "flip = [1]\nflip_period = 3\n";
    [
        "[task]\nname = \"twin-walk\"\nmode = \"symmetric\"\ntotal_obs = 29\ntotal_act = 5\n"
            .to_owned(),
        JOINTS.to_owned(),
        block("q", 5, "intrinsic", "joints = true"),
        block("qdot", 5, "intrinsic", "joints = true"),
        block("omega", 3, "intrinsic", "flip = [0, 2]"),
        block("goal", 2, "extrinsic", "flip = [1]"),
        block("f_l", 6, "intrinsic", &format!("{f}to = \"f_r\"")),
        block("f_r", 6, "intrinsic", &format!("{f}to = \"f_l\"")),
        block("cmd_l", 1, "extrinsic", "to = \"cmd_r\""),
        block("cmd_r", 1, "extrinsic", "to = \"cmd_l\""),
    ]
    .concat()
}

/// twin-carry.toml written out by hand, without its robot.
fn carry_inline() -> String {
    let f = "flip = [1]\nflip_period = 3\n";
    [
        "[task]\nname = \"twin-carry\"\nmode = \"asymmetric\"\nside_onehot = false\ntotal_obs = 24\n"
            .to_owned(),
        JOINTS.to_owned(),
        block("box", 3, "extrinsic", "flip = [1]"),
        block("f_r", 6, "intrinsic", &format!("{f}to = \"f_l\"")),
        block("f_l", 6, "intrinsic", &format!("{f}to = \"f_r\"")),
        block("q", 5, "intrinsic", "joints = true"),
        block("a_prev", 5, "intrinsic", "joints = true"),
        "[[known_inconsistencies]]\nfield = \"task.total_obs\"\nprinted = 24\nused = 25\n\
         note = \"a printed total kept as printed\"\n"
            .to_owned(),
    ]
    .concat()
}

#[test]
fn a_robot_file_shared_by_two_specs_gives_the_inline_operators() {
    for (name, inline) in [("twin-walk", walk_inline()), ("twin-carry", carry_inline())] {
        let path = data().join(format!("{name}.toml"));
        let s = spec::load(&path).unwrap();
        let want = spec::parse(&inline, &path.display().to_string()).unwrap();
        assert_eq!(s.task.robot.as_deref(), Some("twin"));
        assert_eq!(
            s.robot_file,
            Some(data().join("robots/twin.toml").display().to_string())
        );
        assert_eq!(
            (want.task.robot.as_ref(), want.robot_file.as_ref()),
            (None, None)
        );
        assert_eq!(s.joints, want.joints, "{name}: joints");
        assert_eq!(s.obs, want.obs, "{name}: obs");
        assert_eq!(s.known_inconsistencies, want.known_inconsistencies);
        assert_eq!(s.warnings, want.warnings);
        let (o, w) = (Operators::from_spec(&s), Operators::from_spec(&want));
        assert_eq!(
            (
                &o.obs_perm,
                &o.obs_sign,
                &o.act_perm,
                &o.act_sign,
                &o.left,
                &o.right,
                o.onehot
            ),
            (
                &w.obs_perm,
                &w.obs_sign,
                &w.act_perm,
                &w.act_sign,
                &w.left,
                &w.right,
                w.onehot
            )
        );
        // pinned: the waist on the plane (F = -1, in both halves), hips swap, knees swap (F = -1)
        assert_eq!(o.act_perm, [0, 2, 1, 4, 3]);
        assert_eq!(o.act_sign, [-1.0, 1.0, 1.0, -1.0, -1.0]);
        assert_eq!(
            (o.left.as_slice(), o.right.as_slice()),
            ([0, 1, 3].as_slice(), [0, 2, 4].as_slice())
        );
        let at = |b: &str| o.block_offsets[o.block_names.iter().position(|n| n == b).unwrap()];
        let (fl, fr) = (at("f_l"), at("f_r"));
        assert_eq!(o.obs_perm[fl..fl + 6], (fr..fr + 6).collect::<Vec<_>>()[..]);
        assert_eq!(o.obs_sign[fl..fl + 6], [1.0, -1.0, 1.0, 1.0, -1.0, 1.0]);
        let q = at("q");
        assert_eq!(o.obs_perm[q..q + 5], [q, q + 2, q + 1, q + 4, q + 3]);
        let r = verify::static_audit(&path).unwrap();
        assert!(r.passed(), "{name}: {r:#?}");
    }
}

/// twin-walk.toml and its robot copied to a fresh folder, each edited.
fn twin(
    spec_edit: impl Fn(&str) -> String,
    robot_edit: impl Fn(&str) -> String,
) -> (PathBuf, PathBuf) {
    let walk = std::fs::read_to_string(data().join("twin-walk.toml")).unwrap();
    let robot = std::fs::read_to_string(data().join("robots/twin.toml")).unwrap();
    let path = common::write_spec("twin-walk.toml", &spec_edit(&walk));
    let robots = path.parent().unwrap().join("robots");
    std::fs::create_dir_all(&robots).unwrap();
    std::fs::write(robots.join("twin.toml"), robot_edit(&robot)).unwrap();
    (path, robots.join("twin.toml"))
}

fn same(s: &str) -> String {
    s.to_owned()
}

/// Loading fails with exactly `<spec or robot file>: <field>: <problem>` (`{robot}` in `problem`
/// stands for the robot file).
#[track_caller]
fn expect(paths: (PathBuf, PathBuf), robot_named: bool, field: &str, problem: &str) {
    let (path, robot) = paths;
    let err = verify::static_audit(&path).expect_err("should be rejected");
    let named = if robot_named { &robot } else { &path };
    let problem = problem
        .replace("{robot}", &robot.display().to_string())
        .replace("{robots}", &robot.parent().unwrap().display().to_string());
    common::assert_spec_error(&err, named, field, &problem);
}

/// An edit of twin-walk.toml or of its robot file, and the `(field, problem)` it is rejected with.
type Case = (fn(&str) -> String, &'static str, &'static str);

/// Each spec edit is rejected as `expect` says, naming the spec.
fn expect_spec_edits(cases: &[Case]) {
    for &(edit, field, problem) in cases {
        expect(twin(edit, same), false, field, problem);
    }
}

/// Each robot file edit is rejected as `expect` says, naming the robot file.
fn expect_robot_edits(cases: &[Case]) {
    for &(edit, field, problem) in cases {
        expect(twin(same, edit), true, field, problem);
    }
}

#[test]
fn a_missing_robot_file_names_the_spec_field_and_robot_file() {
    expect_spec_edits(&[
        (
            |s| s.replace("robot = \"twin\"", "robot = \"nope\""),
            "task.robot",
            "robot file {robots}/nope.toml not found; robots there: twin",
        ),
        (
            |s| s.replace("robot = \"twin\"", "robot = \"../twin\""),
            "task.robot",
            "'../twin' is not a robot name (letters, digits, '_', '-' and '.', not starting with '.': \
             the stem of robots/<name>.toml)",
        ),
    ]);
    let paths = twin(same, |r| r.replace("name = \"twin\"", "name = \"triplet\""));
    expect(
        paths,
        false,
        "task.robot",
        "{robot} is robot 'triplet' (its robot.name), not 'twin'",
    );
}

#[test]
fn an_unknown_or_repeated_block_is_the_use_rows_error() {
    expect_spec_edits(&[
        (
            |s| s.replace("use = \"omega\"", "use = \"omega2\""),
            "obs[2].use",
            "no block 'omega2' in {robot} (its blocks: q, qdot, omega, f_l, f_r, a_prev)",
        ),
        (
            |s| s.replace("use = \"qdot\"", "use = \"q\""),
            "obs[1].use",
            "block 'q' of {robot} is already obs[0]",
        ),
        (
            |s| s.replace("use = \"omega\"", "use = \"omega\"\ndim = 3"),
            "obs[2].dim",
            "not allowed beside use (the row is the robot's block, as the robot file defines it)",
        ),
        (
            |s| s.replace("[[obs]]\nuse = \"f_r\"\n", ""),
            "obs[4].use",
            "block 'f_l' of {robot} maps to 'f_r', which the spec does not take (add an [[obs]] row \
             use = 'f_r')",
        ),
        (
            |s| s.replace("name = \"goal\"", "name = \"a_prev\""),
            "obs[3].name",
            "'a_prev' is a block of {robot}: take it with use = 'a_prev', or name this one otherwise",
        ),
        (
            |s| s.replace("robot = \"twin\"\n", "") + JOINTS,
            "obs[0].use",
            "the spec names no robot (task.robot) to take block 'q' from",
        ),
    ]);
}

#[test]
fn a_spec_that_names_a_robot_and_lists_joints_names_both_files() {
    expect_spec_edits(&[(
        |s| format!("{s}{JOINTS}"),
        "joints",
        "the joint table is the robot's, in {robot}: a spec that names a robot (task.robot) lists \
         no [[joints]]",
    )]);
}

#[test]
fn a_malformed_robot_file_names_the_robot_file_and_its_field() {
    expect_robot_edits(&[
        (
            |r| r.replace("flip = 1\nto = \"r_hip\"", "flip = 2\nto = \"r_hip\""),
            "joints[1].flip",
            "must be 1 or -1, got 2",
        ),
        (
            |r| r.replace("[robot]\n", "[model]\n"),
            "model",
            "unknown table; a robot file holds [robot], [[joints]] and [[obs]]",
        ),
        (
            |r| r.split("[robot]").next().unwrap().to_owned() + &r[r.find("[[joints]]").unwrap()..],
            "robot",
            "missing table [robot]",
        ),
        (
            |r| r.replace("to = \"f_l\"", "to = \"q\""),
            "obs[4].to",
            "block 'q' has dim 5, 'f_r' has dim 6",
        ),
        (
            |r| r.replacen("dim = 5\nkind = \"intrinsic\"", "dim = 4\nkind = \"intrinsic\"", 1),
            "obs[0].dim",
            "joint-indexed block has dim 4 but the joint list has 5 entries (a robot file lists no \
             known_inconsistencies)",
        ),
    ]);
    let (path, robot) = twin(same, |r| r.replacen("[[obs]]", "[[obs]", 1));
    let msg = verify::static_audit(&path).unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("{}: toml: line ", robot.display())),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
    // a robot file read as a spec
    let robot = data().join("robots/twin.toml");
    let msg = verify::static_audit(&robot).unwrap_err().to_string();
    assert_eq!(
        msg,
        format!(
            "{}: task: missing: this is a robot file ([robot]), which a spec names in task.robot",
            robot.display()
        )
    );
}

#[test]
fn robot_files_resolve_beside_the_spec_text_file_name() {
    // `parse` finds the robot beside the file it is told the text is from
    let walk = std::fs::read_to_string(data().join("twin-walk.toml")).unwrap();
    let here = data().join("twin-walk.toml").display().to_string();
    assert!(spec::parse(&walk, &here).is_ok());
    let e = spec::parse(&walk, "elsewhere/twin-walk.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "elsewhere/twin-walk.toml: task.robot: robot file elsewhere/robots/twin.toml not found"
    );
    assert_eq!(
        spec::robot_file(Path::new("tasks/a1-locomotion.toml"), "a1"),
        Path::new("tasks/robots/a1.toml")
    );
}

#[test]
fn every_shipped_robot_file_is_shared_by_two_or_more_specs() {
    let tasks = common::tasks_dir();
    let mut users: std::collections::BTreeMap<String, usize> = Default::default();
    for dir in [tasks.clone(), tasks.join("paper")] {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let s = spec::load(&p).unwrap();
                assert!(
                    s.robot_file.is_none() || dir == tasks,
                    "{}: a paper spec names no robot",
                    p.display()
                );
                if let Some(f) = s.robot_file {
                    *users.entry(f).or_default() += 1;
                }
            }
        }
    }
    let mut robots: Vec<String> = std::fs::read_dir(tasks.join("robots"))
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        .collect();
    robots.sort();
    assert_eq!(users.keys().cloned().collect::<Vec<_>>(), robots);
    assert!(users.values().all(|&n| n >= 2), "{users:?}");
}
