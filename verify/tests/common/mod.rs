//! Shared helpers for the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use faer::MatRef;
use verify::{Check, Report, VerifyError};

/// `<repo>/tasks`.
pub fn tasks_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tasks")
}

pub fn toy_reach() -> PathBuf {
    tasks_dir().join("toy-reach.toml")
}

/// Writes `text` to a fresh `<tmp>/symrl-verify-<pid>-<k>/tasks/<name>` and returns the path.
pub fn write_spec(name: &str, text: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir()
        .join(format!("symrl-verify-{}-{k}", std::process::id()))
        .join("tasks");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// One `[[joints]]` row of a spec.
pub fn joint(name: &str, side: &str, flip: i64, to: &str) -> String {
    format!("[[joints]]\nname = \"{name}\"\nside = \"{side}\"\nflip = {flip}\nto = \"{to}\"\n\n")
}

/// A joint-indexed `[[obs]]` block of a spec.
pub fn obs_joints(name: &str, dim: usize) -> String {
    format!("[[obs]]\nname = \"{name}\"\ndim = {dim}\nkind = \"intrinsic\"\njoints = true\n\n")
}

/// An `[[obs]]` block of a spec: `flip` is the value of its `flip` line (and any lines after it),
/// `to` its partner block.
pub fn obs(name: &str, dim: usize, kind: &str, flip: &str, to: Option<&str>) -> String {
    let to = to.map(|t| format!("to = \"{t}\"\n")).unwrap_or_default();
    format!("[[obs]]\nname = \"{name}\"\ndim = {dim}\nkind = \"{kind}\"\nflip = {flip}\n{to}\n")
}

/// Asserts that `err` is exactly the one-line spec error `<file>: <field>: <problem>`.
#[track_caller]
pub fn assert_spec_error(err: &VerifyError, file: &Path, field: &str, problem: &str) {
    let msg = err.to_string();
    assert_eq!(msg, format!("{}: {field}: {problem}", file.display()));
    assert!(!msg.contains('\n'), "not one line: {msg:?}");
    assert!(matches!(err, VerifyError::Spec { .. }));
}

/// Writes `text` as [`write_spec`] does and asserts that the static audit rejects it with exactly
/// `<path>: <field>: <problem>`.
#[track_caller]
pub fn expect_spec_error(name: &str, text: &str, field: &str, problem: &str) {
    let path = write_spec(name, text);
    let err = verify::static_audit(&path).expect_err("spec should be rejected");
    assert_spec_error(&err, &path, field, problem);
}

/// The names of the checks that failed.
pub fn failed(r: &Report) -> Vec<&str> {
    r.checks
        .iter()
        .filter(|c| !c.passed)
        .map(|c| c.name.as_str())
        .collect()
}

/// The detail of check `name`.
pub fn detail<'a>(r: &'a Report, name: &str) -> &'a str {
    &r.check(name)
        .unwrap_or_else(|| panic!("no check {name}"))
        .detail
}

/// Asserts that check `name` is the only one of `r` that fails, and returns it.
#[track_caller]
pub fn only_failure<'a>(r: &'a Report, name: &str) -> &'a Check {
    assert_eq!(failed(r), [name]);
    r.check(name).unwrap()
}

/// `|a - b|_max` of two vectors.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Asserts that `text` (a check's detail, a message) contains `part`.
#[track_caller]
pub fn assert_contains(text: &str, part: &str) {
    assert!(text.contains(part), "{part:?} not in: {text}");
}

/// `x` as `len / d` row-major samples of `d` entries.
pub fn rows(x: &[f64], d: usize) -> MatRef<'_, f64> {
    MatRef::from_row_major_slice(x, x.len() / d, d)
}

/// `n × d` views of one matrix in several memory orders: row-major, column-major, and rows of a
/// buffer twice as wide (neither order contiguous), all borrowing `store`.
pub fn orders<'a>(
    store: &'a [Vec<f64>; 3],
    n: usize,
    d: usize,
) -> [(&'static str, MatRef<'a, f64>); 3] {
    [
        ("row-major", MatRef::from_row_major_slice(&store[0], n, d)),
        (
            "column-major",
            MatRef::from_column_major_slice(&store[1], n, d),
        ),
        (
            "strided",
            MatRef::from_row_major_slice_with_stride(&store[2], n, d, 2 * d),
        ),
    ]
}

/// The row-major `x` (`n × d`) stored as [`orders`] reads it.
pub fn stores(x: &[f64], n: usize, d: usize) -> [Vec<f64>; 3] {
    let col: Vec<f64> = (0..d)
        .flat_map(|j| (0..n).map(move |i| (i, j)))
        .map(|(i, j)| x[i * d + j])
        .collect();
    let wide: Vec<f64> = (0..n)
        .flat_map(|i| x[i * d..(i + 1) * d].iter().chain(&x[i * d..(i + 1) * d]))
        .copied()
        .collect();
    [x.to_vec(), col, wide]
}
