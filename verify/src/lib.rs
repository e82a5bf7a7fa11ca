//! `verify`: static checks of symrl's left–right symmetry specs (`tasks/*.toml`).
//!
//! A spec ([`spec`]) defines signed-permutation operators ([`ops`]): M_s on observations, M_a on
//! actions, the split into left/right halves and M̂_a (paper §2.2, §2.5). [`checks`] verifies
//! them numerically (involutions, orthogonality, eq. 3) and names the offending entries.
//!
//! ```no_run
//! let report = verify::static_audit("tasks/toy-reach.toml")?;
//! assert!(report.passed());
//! # Ok::<(), verify::VerifyError>(())
//! ```

pub mod checks;
pub mod error;
pub mod ops;
pub mod qp;
pub mod rollout;
pub mod spec;

#[cfg(feature = "python")]
mod python;

use std::path::Path;

pub use checks::{check_arrays, static_checks, Check, Report, CHECK_NAMES};
pub use error::VerifyError;
pub use ops::{DenseOperators, Operators};
pub use qp::{
    nearest_operator, obs_groups, obs_names, NearestOperator, NearestOperatorInput, QpOptions,
    MAX_GROUP, MAX_SOLVE_GROUP,
};
pub use rollout::{
    paired_check, two_sample_check, OutlierRule, PairedInput, RolloutCheck, TwoSampleInput,
    MAX_TWO_SAMPLE_CELLS,
};
pub use spec::Spec;

/// Loads the spec at `path`, builds its operators and runs every static check; the spec's
/// accepted known inconsistencies become the report's warnings.
pub fn static_audit(path: impl AsRef<Path>) -> Result<Report, VerifyError> {
    let spec = spec::load(path)?;
    let mut report = static_checks(&Operators::from_spec(&spec))?;
    report.warnings = spec.warnings;
    Ok(report)
}

/// Loads the spec at `path` and builds its operators.
pub fn operators(path: impl AsRef<Path>) -> Result<Operators, VerifyError> {
    Ok(Operators::from_spec(&spec::load(path)?))
}
