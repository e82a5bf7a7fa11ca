//! `verify`: static checks of symrl's left–right symmetry specs (`tasks/*.toml`).
//!
//! A spec ([`spec`]) defines signed-permutation operators ([`ops`]): M_s on observations, M_a on
//! actions, the split into left/right halves and M̂_a (paper §2.2, §2.5). [`checks`] verifies
//! them numerically (involutions, orthogonality, eq. 3) and names the offending entries. A spec
//! with further generators defines a group ([`Group`]): each generator is checked alike, and the
//! group as a whole (the generators commute, the 2^k products are distinct, the parts cover every
//! joint).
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

pub use checks::{
    check_arrays, static_checks, static_group_checks, Check, Report, CHECK_NAMES, GROUP_CHECK_NAMES,
};
pub use error::VerifyError;
pub use ops::{DenseOperators, Element, Group, Operators, Parts};
pub use qp::{
    nearest_operator, obs_groups, obs_names, NearestOperator, NearestOperatorInput, QpOptions,
    MAX_GROUP, MAX_SOLVE_GROUP,
};
pub use rollout::{
    paired_check, two_sample_check, OutlierRule, PairedInput, RolloutCheck, TwoSampleInput,
    MAX_TWO_SAMPLE_CELLS,
};
pub use spec::Spec;

/// Loads the spec at `path`, builds its operators and runs every static check (of each generator
/// and, with several, of their group: [`static_group_checks`]); the spec's accepted known
/// inconsistencies become the report's warnings.
pub fn static_audit(path: impl AsRef<Path>) -> Result<Report, VerifyError> {
    let spec = spec::load(path)?;
    let mut report = static_group_checks(&Group::from_spec(&spec))?;
    report.warnings = spec.warnings;
    Ok(report)
}

/// Loads the spec at `path` and builds its operators (the joint table's mirror's).
pub fn operators(path: impl AsRef<Path>) -> Result<Operators, VerifyError> {
    Ok(Operators::from_spec(&spec::load(path)?))
}

/// Loads the spec at `path` and builds the group of its generators.
pub fn group(path: impl AsRef<Path>) -> Result<Group, VerifyError> {
    Ok(Group::from_spec(&spec::load(path)?))
}
