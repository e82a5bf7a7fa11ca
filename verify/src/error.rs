//! The one error type of the verifier.

use thiserror::Error;

/// Everything that can stop the verifier from producing a [`crate::Report`].
///
/// Each variant displays as exactly one line, so the CLI can print it as is.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum VerifyError {
    /// The spec file is malformed or inconsistent: `<file>: <field>: <problem>`.
    ///
    /// `field` is a path such as `task.mode`, `joints[3].to`, `obs[2].flip`,
    /// `known_inconsistencies[0]`, or `toml` for a parse error (rows are 0-based).
    #[error("{file}: {field}: {problem}")]
    Spec {
        file: String,
        field: String,
        problem: String,
    },
    /// The spec file could not be read.
    #[error("{file}: {msg}")]
    Io { file: String, msg: String },
    /// Raw operator arrays handed to [`crate::check_arrays`] do not fit together.
    #[error("{0}")]
    Input(String),
    /// The QP solver of [`crate::qp`] stopped without a usable solution: its status and where.
    #[error("QP solver: {0}")]
    Solver(String),
}

impl VerifyError {
    pub(crate) fn spec(file: &str, field: impl Into<String>, problem: impl Into<String>) -> Self {
        VerifyError::Spec {
            file: file.to_owned(),
            field: field.into(),
            problem: one_line(&problem.into()),
        }
    }
}

/// Collapses a possibly multi-line message into one line.
pub(crate) fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}
