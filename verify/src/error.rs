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
    /// A panic caught by [`catch_panic`] (a bug in the verifier, or an allocation that failed):
    /// its message, on one line.
    #[error("internal error in the verifier: {0}")]
    Internal(String),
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

/// Runs `f`; a panic inside it becomes [`VerifyError::Internal`] with the panic's message instead
/// of unwinding further (what the Python bindings wrap around every entry point). `f`'s captures
/// are not used after a panic, so unwind safety is asserted.
pub fn catch_panic<T>(f: impl FnOnce() -> T) -> Result<T, VerifyError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        let msg = match (
            payload.downcast_ref::<&str>(),
            payload.downcast_ref::<String>(),
        ) {
            (Some(s), _) => s.to_string(),
            (None, Some(s)) => s.clone(),
            (None, None) => "a panic without a message".to_owned(),
        };
        VerifyError::Internal(one_line(&msg))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_an_internal_error() {
        let v: Vec<usize> = Vec::new();
        let r = catch_panic(|| v[usize::from(v.is_empty())]);
        assert_eq!(
            r,
            Err(VerifyError::Internal(
                "index out of bounds: the len is 0 but the index is 1".into()
            ))
        );
        let r = catch_panic(|| -> usize { panic!("two\nlines {}", 2) });
        assert_eq!(
            r.unwrap_err().to_string(),
            "internal error in the verifier: two; lines 2"
        );
        assert_eq!(catch_panic(|| 7), Ok(7));
    }
}
