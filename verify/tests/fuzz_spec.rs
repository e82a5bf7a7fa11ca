//! Fuzzing the spec reader: arbitrary bytes, arbitrary TOML built from the spec's own vocabulary,
//! and shipped specs (read where they are, so that their robot files resolve) and robot files with
//! one value or line mutated. Whatever the input, `spec::parse_bytes` returns
//! a `Result` (never a panic, never an allocation sized by the input beyond the reader's bounds);
//! an accepted spec builds operators and runs every static check without a panic.
//!
//! Case counts: `SYMRL_FUZZ_CASES` per property (default 3,500; four properties, 14,000 cases, ~2 s
//! in CI's release build). The longer run of docs/spec.md:
//! `SYMRL_FUZZ_CASES=250000 cargo test --release -p verify --test fuzz_spec`.
//! Inputs that once crashed the reader are kept in `tests/fuzz_regressions/` and read by
//! `regression_files_are_rejected_cleanly`.

use std::path::PathBuf;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use verify::{spec, static_checks, Operators};

/// Accepted specs up to this observation size also run every static check.
const CHECKED_DIM: usize = 64;

fn cases() -> u32 {
    std::env::var("SYMRL_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3_500)
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// The whole pipeline a user's spec goes through: read, build, check.
fn read_and_check(bytes: &[u8]) -> Result<(), TestCaseError> {
    read_and_check_as(bytes, "fuzz.toml")
}

/// As [`read_and_check`], the bytes read as the spec `file` (its robot files beside it).
fn read_and_check_as(bytes: &[u8], file: &str) -> Result<(), TestCaseError> {
    match spec::parse_bytes(bytes, file) {
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(!msg.contains('\n'), "a multi-line message: {msg:?}");
            let robots = spec::robot_file(file, "")
                .parent()
                .unwrap()
                .display()
                .to_string();
            prop_assert!(
                msg.starts_with(&format!("{file}: ")) || msg.starts_with(&robots),
                "a message naming neither the file nor a robot file: {msg:?}"
            );
        }
        Ok(s) => {
            let ops = Operators::from_spec(&s);
            prop_assert!(ops.obs_dim <= spec::MAX_OBS_DIM && ops.act_dim <= spec::MAX_JOINTS);
            // The dense checks cost O(obs_dim³): the paper-sized specs (up to 462 entries) are
            // checked whole by shipped_specs.rs, the fuzzer checks the small ones.
            if ops.obs_dim <= CHECKED_DIM {
                let report = static_checks(&ops);
                prop_assert!(report.is_ok() || report.is_err());
            }
        }
    }
    Ok(())
}

fn shipped() -> Vec<(PathBuf, String)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tasks");
    let mut out = Vec::new();
    for dir in [root.clone(), root.join("paper")] {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let text = std::fs::read_to_string(&p).unwrap();
                out.push((p, text));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn arbitrary_bytes_give_a_result() {
    runner()
        .run(&prop::collection::vec(any::<u8>(), 0..512), |b| {
            read_and_check(&b)
        })
        .unwrap();
}

// --- arbitrary TOML over the spec's vocabulary ------------------------------------------------------

const KEYS: &[&str] = &[
    "task",
    "joints",
    "obs",
    "known_inconsistencies",
    "name",
    "mode",
    "side_onehot",
    "total_obs",
    "total_act",
    "side",
    "flip",
    "to",
    "dim",
    "kind",
    "joints",
    "flip_period",
    "field",
    "printed",
    "used",
    "note",
    "train",
    "env",
    "robot",
    "use",
    "x",
];
const WORDS: &[&str] = &[
    "symmetric",
    "asymmetric",
    "L",
    "R",
    "L+R",
    "intrinsic",
    "extrinsic",
    "a",
    "b",
    "c",
    "q",
    "obs.q.dim",
    "task.total_obs",
    "task.total_act",
    "",
    "\u{00e9}",
];

fn int() -> impl Strategy<Value = i64> {
    prop_oneof![
        -3i64..8,
        Just(i64::MAX),
        Just(i64::MIN),
        Just(1_000_000_000_000),
        Just(4095),
        Just(4096),
        Just(1 << 32),
        any::<i64>(),
    ]
}

fn leaf() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        int().prop_map(toml::Value::Integer),
        prop::sample::select(WORDS).prop_map(|w| toml::Value::String(w.to_owned())),
        any::<bool>().prop_map(toml::Value::Boolean),
        prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(0.5), Just(-1.0)]
            .prop_map(toml::Value::Float),
    ]
}

fn value() -> impl Strategy<Value = toml::Value> {
    leaf().prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(toml::Value::Array),
            prop::collection::btree_map(prop::sample::select(KEYS), inner, 0..6).prop_map(|m| {
                toml::Value::Table(m.into_iter().map(|(k, v)| (k.to_owned(), v)).collect())
            }),
        ]
    })
}

fn row(keys: &'static [&'static str]) -> impl Strategy<Value = toml::Value> {
    prop::collection::btree_map(
        prop::sample::select(keys),
        prop_oneof![4 => leaf(), 1 => value()],
        0..7,
    )
    .prop_map(|m| toml::Value::Table(m.into_iter().map(|(k, v)| (k.to_owned(), v)).collect()))
}

/// A document whose top level has the spec's tables with rows of (mostly) the right keys and
/// arbitrary values, so that the fuzzer gets past the TOML syntax into the field checks.
fn document() -> impl Strategy<Value = String> {
    let task = row(&[
        "name",
        "mode",
        "side_onehot",
        "total_obs",
        "total_act",
        "description",
        "x",
    ]);
    let joints = prop::collection::vec(row(&["name", "side", "flip", "to", "x"]), 0..6);
    let obs = prop::collection::vec(
        row(&[
            "name",
            "dim",
            "kind",
            "joints",
            "flip",
            "flip_period",
            "to",
            "x",
        ]),
        0..6,
    );
    let known = prop::collection::vec(row(&["field", "printed", "used", "note"]), 0..3);
    let extra = prop::collection::btree_map(prop::sample::select(KEYS), value(), 0..3);
    (task, joints, obs, known, extra).prop_map(|(task, joints, obs, known, extra)| {
        let mut t = toml::Table::new();
        for (k, v) in extra {
            t.insert(k.to_owned(), v);
        }
        t.insert("task".into(), task);
        t.insert("joints".into(), toml::Value::Array(joints));
        t.insert("obs".into(), toml::Value::Array(obs));
        if !known.is_empty() {
            t.insert("known_inconsistencies".into(), toml::Value::Array(known));
        }
        toml::to_string(&t).unwrap_or_default()
    })
}

#[test]
fn arbitrary_toml_gives_a_result() {
    runner()
        .run(&document(), |doc| read_and_check(doc.as_bytes()))
        .unwrap();
}

// --- shipped specs, mutated -------------------------------------------------------------------------

/// Replaces the `which`-th number in `text` by `with`.
fn replace_number(text: &str, which: usize, with: &str) -> String {
    let b = text.as_bytes();
    let mut starts = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric()) {
            let s = i;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            starts.push((s, i));
        } else {
            i += 1;
        }
    }
    if starts.is_empty() {
        return text.to_owned();
    }
    let (s, e) = starts[which % starts.len()];
    format!("{}{with}{}", &text[..s], &text[e..])
}

#[test]
fn shipped_specs_with_a_number_replaced_give_a_result() {
    let specs = shipped();
    let with = prop_oneof![
        Just("0".to_owned()),
        Just("-1".to_owned()),
        Just("4097".to_owned()),
        Just("1000000000000".to_owned()),
        Just("9223372036854775807".to_owned()),
        Just("99999999999999999999".to_owned()),
        Just("nan".to_owned()),
        (0i64..70).prop_map(|i| i.to_string()),
    ];
    let strategy = (0..specs.len(), any::<usize>(), with);
    runner()
        .run(&strategy, |(k, which, with)| {
            let file = specs[k].0.display().to_string();
            read_and_check_as(replace_number(&specs[k].1, which, &with).as_bytes(), &file)
        })
        .unwrap();
}

#[test]
fn shipped_specs_with_a_line_dropped_or_doubled_give_a_result() {
    let specs = shipped();
    let strategy = (
        0..specs.len(),
        any::<usize>(),
        any::<bool>(),
        any::<usize>(),
    );
    runner()
        .run(&strategy, |(k, line, double, byte)| {
            let mut lines: Vec<&str> = specs[k].1.lines().collect();
            let i = line % lines.len();
            if double {
                lines.insert(i, lines[i]);
            } else {
                lines.remove(i);
            }
            let mut bytes = lines.join("\n").into_bytes();
            if byte % 7 == 0 && !bytes.is_empty() {
                let j = byte % bytes.len();
                bytes[j] ^= 0x80; // often no longer UTF-8
            }
            read_and_check_as(&bytes, &specs[k].0.display().to_string())
        })
        .unwrap();
}

/// A shipped robot file with a number replaced, read through a shipped spec that names it, both
/// copied to a folder of their own.
#[test]
fn shipped_robot_files_with_a_number_replaced_give_a_result() {
    let mut pairs: Vec<(PathBuf, PathBuf)> = Vec::new(); // (robot file, a spec naming it)
    for (path, _) in shipped() {
        if let Ok(spec::Spec {
            robot_file: Some(r),
            ..
        }) = spec::load(&path)
        {
            if !pairs.iter().any(|(q, _)| q.as_os_str() == r.as_str()) {
                pairs.push((PathBuf::from(r), path));
            }
        }
    }
    assert!(
        pairs.len() >= 2,
        "the shipped specs name {} robots",
        pairs.len()
    );
    let dir = std::env::temp_dir().join(format!("symrl-verify-robot-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("robots")).unwrap();
    let with = prop_oneof![
        Just("0".to_owned()),
        Just("-1".to_owned()),
        Just("2".to_owned()),
        Just("4097".to_owned()),
        Just("99999999999999999999".to_owned()),
        (0i64..70).prop_map(|i| i.to_string()),
    ];
    runner()
        .run(
            &(0..pairs.len(), any::<usize>(), with),
            |(k, which, with)| {
                let (robot, spec_path) = &pairs[k];
                let text = std::fs::read_to_string(robot).unwrap();
                let file = dir.join(spec_path.file_name().unwrap());
                std::fs::write(
                    dir.join("robots").join(robot.file_name().unwrap()),
                    replace_number(&text, which, &with),
                )
                .unwrap();
                let spec_text = std::fs::read(spec_path).unwrap();
                read_and_check_as(&spec_text, &file.display().to_string())
            },
        )
        .unwrap();
}

// --- kept regressions ------------------------------------------------------------------------------

#[test]
fn regression_files_are_rejected_cleanly() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let err = spec::load(&p).expect_err(&format!("{} was accepted", p.display()));
        let msg = err.to_string();
        assert!(
            !msg.contains('\n') && msg.starts_with(&p.display().to_string()),
            "{msg}"
        );
        n += 1;
    }
    assert!(n >= 5, "only {n} regression files");
}

/// Inputs too large to keep as files, generated: 60k observation blocks (200k blocks once made faer
/// panic allocating 320 GB; 200k no longer fit the file bound), 2,000 joints, joint-indexed blocks
/// whose used dims exceed the bound, 4 MiB of spaces.
#[test]
fn oversized_specs_are_rejected_before_allocating() {
    let head = "[task]\nname = \"t\"\nmode = \"symmetric\"\n\
                [[joints]]\nname = \"j\"\nside = \"L+R\"\nflip = 1\nto = \"j\"\n";
    let mut text = head.to_owned();
    for i in 0..60_000 {
        text.push_str(&format!(
            "[[obs]]\nname = \"b{i}\"\ndim = 1\nkind = \"intrinsic\"\n"
        ));
    }
    let e = spec::parse(&text, "many.toml").unwrap_err().to_string();
    assert!(e.starts_with("many.toml: obs[4094].dim: "), "{e}");
    let mut text = "[task]\nname = \"t\"\nmode = \"symmetric\"\n".to_owned();
    for i in 0..2000 {
        text.push_str(&format!(
            "[[joints]]\nname = \"j{i}\"\nside = \"L+R\"\nflip = 1\nto = \"j{i}\"\n"
        ));
    }
    text.push_str("[[obs]]\nname = \"q\"\ndim = 1\nkind = \"intrinsic\"\n");
    let e = spec::parse(&text, "joints.toml").unwrap_err().to_string();
    assert!(e.starts_with("joints.toml: joints: 2000 rows"), "{e}");
    // printed dims within the bound, but each joint-indexed block's used dim is the joint count:
    // 5 blocks of 1,024 entries (4,000 of them once reached 4M entries, a 128 TB dense M_s)
    let mut text = "[task]\nname = \"t\"\nmode = \"symmetric\"\nside_onehot = false\n".to_owned();
    for i in 0..spec::MAX_JOINTS {
        text.push_str(&format!(
            "[[joints]]\nname = \"j{i}\"\nside = \"L+R\"\nflip = 1\nto = \"j{i}\"\n"
        ));
    }
    for b in 0..5 {
        text.push_str(&format!(
            "[[obs]]\nname = \"q{b}\"\ndim = 1\nkind = \"intrinsic\"\njoints = true\n"
        ));
    }
    for b in 0..5 {
        text.push_str(&format!(
            "[[known_inconsistencies]]\nfield = \"obs.q{b}.dim\"\nprinted = 1\nused = 1024\n"
        ));
    }
    let e = spec::parse(&text, "used.toml").unwrap_err().to_string();
    assert_eq!(
        e,
        "used.toml: known_inconsistencies[0].used: the used dims bring the observation to 5120 \
         entries, more than the 4094 a spec may have"
    );
    let big = vec![b' '; (spec::MAX_FILE_BYTES + 1) as usize];
    assert!(spec::parse_bytes(&big, "big.toml")
        .unwrap_err()
        .to_string()
        .starts_with("big.toml: file: "));
}
