//! Python bindings (`symrl._verify`): conversion only, no logic.
//!
//! Every function forwards to the Rust API and converts its result; a [`VerifyError`] becomes a
//! `SpecError` (a `ValueError`) carrying exactly its one-line Display message.

use std::borrow::Cow;
use std::path::PathBuf;

use faer::Mat;
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{Check, Report, VerifyError, CHECK_NAMES};

pyo3::create_exception!(
    symrl._verify,
    SpecError,
    PyValueError,
    "A spec file (or raw operator arrays) the verifier rejects; the message is one line: `<file>: <field>: <problem>`."
);

fn to_py_err(e: VerifyError) -> PyErr {
    SpecError::new_err(e.to_string())
}

/// One static check: `name`, `residual`, `tolerance`, `passed`, `detail`.
#[pyclass(name = "Check", module = "symrl._verify", frozen, get_all)]
#[derive(Clone)]
struct PyCheck {
    name: String,
    residual: f64,
    tolerance: f64,
    passed: bool,
    detail: String,
}

impl From<&Check> for PyCheck {
    fn from(c: &Check) -> Self {
        PyCheck {
            name: c.name.clone(),
            residual: c.residual,
            tolerance: c.tolerance,
            passed: c.passed,
            detail: c.detail.clone(),
        }
    }
}

#[pymethods]
impl PyCheck {
    fn __repr__(&self) -> String {
        format!(
            "Check(name={:?}, residual={:e}, tolerance={:e}, passed={}, detail={:?})",
            self.name,
            self.residual,
            self.tolerance,
            if self.passed { "True" } else { "False" },
            self.detail
        )
    }
}

/// The result of a static audit: `checks`, `warnings`, `passed`, `to_dict()`.
#[pyclass(name = "Report", module = "symrl._verify", frozen)]
struct PyReport {
    inner: Report,
}

#[pymethods]
impl PyReport {
    /// list[Check], in the order the checks ran.
    #[getter]
    fn checks(&self) -> Vec<PyCheck> {
        self.inner.checks.iter().map(PyCheck::from).collect()
    }

    /// list[str]: the spec's accepted known inconsistencies, one line each.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    /// bool: every check passed.
    #[getter]
    fn passed(&self) -> bool {
        self.inner.passed()
    }

    /// `{"passed": bool, "checks": [{"name", "residual", "tolerance", "passed", "detail"}], "warnings": [str]}`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let checks = PyList::empty(py);
        for c in &self.inner.checks {
            let d = PyDict::new(py);
            d.set_item("name", &c.name)?;
            d.set_item("residual", c.residual)?;
            d.set_item("tolerance", c.tolerance)?;
            d.set_item("passed", c.passed)?;
            d.set_item("detail", &c.detail)?;
            checks.append(d)?;
        }
        let out = PyDict::new(py);
        out.set_item("passed", self.inner.passed())?;
        out.set_item("checks", checks)?;
        out.set_item("warnings", self.inner.warnings.clone())?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        let failed: Vec<&str> = self
            .inner
            .checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.name.as_str())
            .collect();
        format!(
            "Report(passed={}, checks={}, failed={:?}, warnings={})",
            if self.inner.passed() { "True" } else { "False" },
            self.inner.checks.len(),
            failed,
            self.inner.warnings.len()
        )
    }
}

/// Loads the spec at `path` and runs every static check.
#[pyfunction]
fn static_audit(path: PathBuf) -> PyResult<PyReport> {
    crate::static_audit(path)
        .map(|inner| PyReport { inner })
        .map_err(to_py_err)
}

fn to_numpy<'py>(py: Python<'py>, m: &Mat<f64>) -> Bound<'py, numpy::PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// The dense operators of the spec at `path`: `{"M_s", "M_a", "M_split", "M_split_inv", "Mhat_a"}`
/// → float64 arrays.
#[pyfunction]
fn dense_operators<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let d = crate::operators(path).map_err(to_py_err)?.dense();
    let out = PyDict::new(py);
    out.set_item("M_s", to_numpy(py, &d.m_s))?;
    out.set_item("M_a", to_numpy(py, &d.m_a))?;
    out.set_item("M_split", to_numpy(py, &d.m_split))?;
    out.set_item("M_split_inv", to_numpy(py, &d.m_split_inv))?;
    out.set_item("Mhat_a", to_numpy(py, &d.mhat_a))?;
    Ok(out)
}

/// Borrows a contiguous array as a slice; only a strided view is copied.
fn slice<'a, T: numpy::Element + Copy>(a: &'a PyReadonlyArray1<'_, T>) -> Cow<'a, [T]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

/// Arrays of the requested dtype (int64 indices, float64 signs) are borrowed without a copy;
/// other array-likes (int32 arrays, float32 signs, lists) are converted by NumPy first.
type Indices<'py> = PyArrayLike1<'py, i64, AllowTypeChange>;
type Signs<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// Runs every static check on operators given as arrays: `obs_perm`, `act_perm`, `left`
/// (indices), `obs_sign`, `act_sign` (signs); `onehot` = `(i, j)` or None.
#[pyfunction]
#[pyo3(signature = (obs_perm, obs_sign, act_perm, act_sign, left, onehot=None))]
fn check_operators(
    obs_perm: Indices<'_>,
    obs_sign: Signs<'_>,
    act_perm: Indices<'_>,
    act_sign: Signs<'_>,
    left: Indices<'_>,
    onehot: Option<(i64, i64)>,
) -> PyResult<PyReport> {
    crate::check_arrays(
        &slice(&obs_perm),
        &slice(&obs_sign),
        &slice(&act_perm),
        &slice(&act_sign),
        &slice(&left),
        onehot,
    )
    .map(|inner| PyReport { inner })
    .map_err(to_py_err)
}

#[pymodule]
fn _verify(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SpecError", m.py().get_type::<SpecError>())?;
    m.add_class::<PyReport>()?;
    m.add_class::<PyCheck>()?;
    m.add_function(wrap_pyfunction!(static_audit, m)?)?;
    m.add_function(wrap_pyfunction!(dense_operators, m)?)?;
    m.add_function(wrap_pyfunction!(check_operators, m)?)?;
    m.add("CHECK_NAMES", CHECK_NAMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
