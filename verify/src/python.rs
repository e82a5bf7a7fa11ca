//! Python bindings (`symrl._verify`): conversion only, no logic.
//!
//! Every function builds the Rust API's input (a faer view of each sample array, read in place
//! where it is C or Fortran order; the input structs), forwards and converts the result; a
//! [`VerifyError`] becomes a `SpecError` (static checks; a spec or raw operator arrays rejected)
//! or, for the rollout functions' input and solver errors, a `VerifyError`; both are `ValueError`s
//! (`SpecError` subclasses `VerifyError`) carrying exactly the one-line Display message. A panic
//! inside any function becomes a `VerifyError` too ([`guard`]).

use std::borrow::Cow;
use std::cell::{Cell, RefCell};
use std::path::PathBuf;
use std::sync::Once;

use faer::{Mat, MatRef};
use numpy::ndarray::{Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike1, PyArrayLike2, PyReadonlyArray1};
use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{Check, Report, RolloutCheck, VerifyError, CHECK_NAMES, GROUP_CHECK_NAMES};

/// The Python exception types (a module of their own: `VerifyError` is also the Rust error).
mod exc {
    use pyo3::exceptions::PyValueError;
    pyo3::create_exception!(
        symrl._verify,
        VerifyError,
        PyValueError,
        "Input the verifier rejects (shapes, non-finite samples, groups) or a QP solver status other than \
         Solved/AlmostSolved; the message is one line."
    );
}
use exc::VerifyError as PyVerifyError;

pyo3::create_exception!(
    symrl._verify,
    SpecError,
    PyVerifyError,
    "A spec file (or raw operator arrays) the verifier rejects; the message is one line: `<file>: <field>: <problem>`."
);

/// For the static functions: every rejection is a `SpecError` (a spec, or raw operator arrays).
fn to_py_err(e: VerifyError) -> PyErr {
    match e {
        VerifyError::Internal(_) => PyVerifyError::new_err(e.to_string()),
        _ => SpecError::new_err(e.to_string()),
    }
}

/// For the rollout functions: spec errors stay `SpecError`, the rest are `VerifyError`.
fn to_py_err_rollout(e: VerifyError) -> PyErr {
    match e {
        VerifyError::Spec { .. } | VerifyError::Io { .. } => SpecError::new_err(e.to_string()),
        _ => PyVerifyError::new_err(e.to_string()),
    }
}

thread_local! {
    /// Set while an entry point's body runs under [`guard`].
    static GUARDED: Cell<bool> = const { Cell::new(false) };
    /// Where the last panic under [`guard`] happened, as ` (at <file>:<line>)`.
    static PANIC_AT: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Runs an entry point's body: a panic in it (a bug, an allocation that failed) becomes a
/// `VerifyError` with a one-line message, which `symrl audit` reports like any bad input, instead
/// of pyo3's `PanicException` (a `BaseException`: it passes `except Exception` and ends the CLI
/// with a traceback). Every `#[pyfunction]` of this module calls it around its whole body.
fn guard<T>(body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    let outer = GUARDED.with(|g| g.replace(true));
    PANIC_AT.with(|p| p.borrow_mut().take());
    let result = crate::error::catch_panic(body);
    GUARDED.with(|g| g.set(outer));
    result.unwrap_or_else(|e| {
        let at = PANIC_AT.with(|p| p.borrow_mut().take()).unwrap_or_default();
        Err(PyVerifyError::new_err(format!("{e}{at}")))
    })
}

/// Installs (once) a panic hook that, under [`guard`], records where the panic happened instead
/// of printing it (the exception carries the message); other panics go to the previous hook. The
/// hook is this extension's own (its Rust runtime is not shared with other modules).
fn quiet_guarded_panics() {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !GUARDED.with(Cell::get) {
                return previous(info);
            }
            // the last path components only: a dependency's path names the build machine's home
            let at = info.location().map(|l| {
                let parts: Vec<&str> = l.file().rsplit(['/', '\\']).take(4).collect();
                let file: Vec<&str> = parts.into_iter().rev().collect();
                format!(" (at {}:{})", file.join("/"), l.line())
            });
            PANIC_AT.with(|p| *p.borrow_mut() = at);
        }));
    });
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
    guard(|| {
        crate::static_audit(path)
            .map(|inner| PyReport { inner })
            .map_err(to_py_err)
    })
}

fn to_numpy<'py>(py: Python<'py>, m: &Mat<f64>) -> Bound<'py, numpy::PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// `[|G|, d, d]` float64: the dense matrix of each element's signed permutation (`perm`, `sign`).
fn stack_numpy<'py>(
    py: Python<'py>,
    ops: &[(&[usize], &[f64])],
) -> Bound<'py, numpy::PyArray3<f64>> {
    let d = ops.first().map_or(0, |(p, _)| p.len());
    let mut m = Array3::<f64>::zeros((ops.len(), d, d));
    for (b, (perm, sign)) in ops.iter().enumerate() {
        for (i, (&p, &s)) in perm.iter().zip(sign.iter()).enumerate() {
            if p < d {
                m[(b, i, p)] = s;
            }
        }
    }
    m.into_pyarray(py)
}

/// The dense operators of the spec at `path`: `{"M_s", "M_a", "M_split", "M_split_inv", "Mhat_a"}`
/// (the joint table's mirror) → float64 arrays, and the group of its generators: `"G_M_s"`
/// `[|G|, obs_dim, obs_dim]`, `"G_M_a"` `[|G|, n, n]` (element order), `"parts"` int64 `[|G|, h]`,
/// `"part_sign"` float64 `[|G|, h]`, `"merge_weight"` float64 `[n]`, `"generators"` (list of str,
/// the joint table's first).
#[pyfunction]
fn dense_operators<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let group = crate::group(path).map_err(to_py_err)?;
        let d = group.generators[0].dense();
        let out = PyDict::new(py);
        out.set_item("M_s", to_numpy(py, &d.m_s))?;
        out.set_item("M_a", to_numpy(py, &d.m_a))?;
        out.set_item("M_split", to_numpy(py, &d.m_split))?;
        out.set_item("M_split_inv", to_numpy(py, &d.m_split_inv))?;
        out.set_item("Mhat_a", to_numpy(py, &d.mhat_a))?;
        let elements = group.elements();
        let obs: Vec<(&[usize], &[f64])> = elements
            .iter()
            .map(|e| (e.obs_perm.as_slice(), e.obs_sign.as_slice()))
            .collect();
        let act: Vec<(&[usize], &[f64])> = elements
            .iter()
            .map(|e| (e.act_perm.as_slice(), e.act_sign.as_slice()))
            .collect();
        out.set_item("G_M_s", stack_numpy(py, &obs))?;
        out.set_item("G_M_a", stack_numpy(py, &act))?;
        let parts = group.parts();
        let h = group.base_joints().len();
        let idx = Array2::from_shape_fn((group.order(), h), |(b, k)| parts.idx[b][k] as i64);
        let sign = Array2::from_shape_fn((group.order(), h), |(b, k)| parts.sign[b][k]);
        out.set_item("parts", idx.into_pyarray(py))?;
        out.set_item("part_sign", sign.into_pyarray(py))?;
        out.set_item("merge_weight", group.merge_weight().into_pyarray(py))?;
        out.set_item("generators", group.names.clone())?;
        Ok(out)
    })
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
/// (indices), `obs_sign`, `act_sign` (signs); `onehot` = the one-hot's entries (`(i, j)`, or the
/// |G| entries of a group) or None; the operator maps one-hot entry `b` to `b xor onehot_bit`.
#[pyfunction]
#[pyo3(signature = (obs_perm, obs_sign, act_perm, act_sign, left, onehot=None, onehot_bit=1))]
#[allow(clippy::too_many_arguments)]
fn check_operators(
    obs_perm: Indices<'_>,
    obs_sign: Signs<'_>,
    act_perm: Indices<'_>,
    act_sign: Signs<'_>,
    left: Indices<'_>,
    onehot: Option<Vec<i64>>,
    onehot_bit: usize,
) -> PyResult<PyReport> {
    guard(|| {
        crate::Operators::from_arrays_with_onehot(
            &slice(&obs_perm),
            &slice(&obs_sign),
            &slice(&act_perm),
            &slice(&act_sign),
            &slice(&left),
            onehot.as_deref().unwrap_or(&[]),
            onehot_bit,
        )
        .and_then(|ops| crate::static_checks(&ops))
        .map(|inner| PyReport { inner })
        .map_err(to_py_err)
    })
}

/// A check on sampled data: the `Check` fields plus `max`, `mean`, `p99`, `worst`
/// (list of `(entry name, value)`, worst first), `samples`, `p_value` (two-sample test, else None),
/// and for the paired check `over`, `allowed`, `failing` (list of `(entry index, max excess,
/// samples over)`, worst first) and `outliers` (list of `(sample, entry index, excess)`).
#[pyclass(name = "RolloutCheck", module = "symrl._verify", frozen)]
struct PyRolloutCheck {
    inner: RolloutCheck,
}

/// The `#[pymethods]` of [`PyRolloutCheck`]: a getter for each `name: type = field` of `inner`
/// (a clone), `to_dict()` (with the doc comments before `to_dict`) of the same keys and values in
/// the same order, and the methods after them.
macro_rules! rollout_check_methods {
    (
        getters { $($name:ident: $ret:ty = $($field:ident).+,)* }
        $(#[doc = $doc:tt])* to_dict;
        methods { $($methods:tt)* }
    ) => {
        #[pymethods]
        impl PyRolloutCheck {
            $(
                #[getter]
                fn $name(&self) -> $ret {
                    Clone::clone(&self.inner.$($field).+)
                }
            )*

            $(#[doc = $doc])*
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                $(d.set_item(stringify!($name), &self.inner.$($field).+)?;)*
                Ok(d)
            }

            $($methods)*
        }
    };
}

rollout_check_methods! {
    getters {
        name: String = check.name,
        residual: f64 = check.residual,
        tolerance: f64 = check.tolerance,
        passed: bool = check.passed,
        detail: String = check.detail,
        max: f64 = max,
        mean: f64 = mean,
        p99: f64 = p99,
        worst: Vec<(String, f64)> = worst,
        samples: usize = samples,
        p_value: Option<f64> = p_value,
        over: usize = over,
        allowed: usize = allowed,
        failing: Vec<(usize, f64, usize)> = failing,
        outliers: Vec<(usize, usize, f64)> = outliers,
    }
    /// `{"name", "residual", "tolerance", "passed", "detail", "max", "mean", "p99", "worst",
    /// "samples", "p_value", "over", "allowed", "failing", "outliers"}`.
    to_dict;
    methods {
        /// The plain `Check` (name, residual, tolerance, passed, detail).
        #[getter]
        fn check(&self) -> PyCheck {
            PyCheck::from(&self.inner.check)
        }

        fn __repr__(&self) -> String {
            let c = &self.inner.check;
            format!(
                "RolloutCheck(name={:?}, residual={:e}, tolerance={:e}, passed={}, max={:e}, mean={:e}, \
                 p99={:e}, worst={:?})",
                c.name,
                c.residual,
                c.tolerance,
                if c.passed { "True" } else { "False" },
                self.inner.max,
                self.inner.mean,
                self.inner.p99,
                self.inner.worst
            )
        }
    }
}

type Samples<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;

/// A 2-D array's data, borrowed in its own memory order (C or Fortran, as numpy's `x[:, perm]`
/// returns) or, for any other strides, copied once to C order; [`Stored::view`] is the faer view
/// the Rust API reads.
struct Stored<'a> {
    data: Cow<'a, [f64]>,
    shape: (usize, usize),
    col_major: bool,
}

impl<'a> Stored<'a> {
    fn new(a: &'a Samples<'_>) -> Self {
        let shape = a.as_array().dim();
        let (data, col_major) = match (
            a.as_array().to_slice(),
            a.as_array().reversed_axes().to_slice(),
        ) {
            (Some(s), _) => (Cow::Borrowed(s), false),
            (None, Some(t)) => (Cow::Borrowed(t), true),
            (None, None) => (Cow::Owned(a.as_array().iter().copied().collect()), false),
        };
        Stored {
            data,
            shape,
            col_major,
        }
    }

    fn view(&self) -> MatRef<'_, f64> {
        let (n, d) = self.shape;
        if self.col_major {
            MatRef::from_column_major_slice(&self.data, n, d)
        } else {
            MatRef::from_row_major_slice(&self.data, n, d)
        }
    }
}

/// Keyword options of an entry point that has more than pyo3's positional list should carry:
/// each known key once, an unknown one a `TypeError` as Python words it.
fn option<'py, T: FromPyObjectOwned<'py>>(
    func: &str,
    options: Option<&Bound<'py, PyDict>>,
    known: &[&str],
    key: &str,
    default: T,
) -> PyResult<T> {
    let Some(options) = options else {
        return Ok(default);
    };
    for k in options.keys() {
        let k: String = k.extract()?;
        if !known.contains(&k.as_str()) {
            return Err(PyTypeError::new_err(format!(
                "{func}() got an unexpected keyword argument '{k}'"
            )));
        }
    }
    match options.get_item(key)? {
        Some(v) => v.extract().map_err(Into::into),
        None => Ok(default),
    }
}

/// Residual statistics of paired samples `a`, `b` (`[N, d]` float64): passes when
/// `|a − b| ≤ tol + rtol·|b|` on every sample but the few that `OutlierRule { max_rate, alpha }`
/// tolerates (none with the default `max_rate = 0`); `entry_names`: None or `d` names. Keyword
/// only: `rtol=0.0`, `max_rate=0.0`, `alpha=0.01`.
#[pyfunction]
#[pyo3(
    signature = (name, a, b, tol, entry_names=None, **options),
    text_signature = "(name, a, b, tol, entry_names=None, *, rtol=0.0, max_rate=0.0, alpha=0.01)"
)]
fn paired_check(
    name: &str,
    a: Samples<'_>,
    b: Samples<'_>,
    tol: f64,
    entry_names: Option<Vec<String>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyRolloutCheck> {
    guard(|| {
        const KNOWN: [&str; 3] = ["rtol", "max_rate", "alpha"];
        let opt = |key, default| option("paired_check", options, &KNOWN, key, default);
        let (a, b) = (Stored::new(&a), Stored::new(&b));
        let names = entry_names.unwrap_or_default();
        let input = crate::PairedInput {
            rtol: opt("rtol", 0.0)?,
            entry_names: &names,
            rule: crate::OutlierRule {
                max_rate: opt("max_rate", 0.0)?,
                alpha: opt("alpha", 0.01)?,
            },
            ..crate::PairedInput::new(name, a.view(), b.view(), tol)
        };
        crate::paired_check(&input)
            .map(|inner| PyRolloutCheck { inner })
            .map_err(to_py_err_rollout)
    })
}

/// Energy-distance permutation test that `x` (`[N, d]`) and `y` (`[M, d]`) share one
/// distribution; passes when the p-value ≥ `alpha`.
#[pyfunction]
#[pyo3(signature = (name, x, y, alpha=0.01, permutations=200, seed=0, entry_names=None))]
fn two_sample_check(
    name: &str,
    x: Samples<'_>,
    y: Samples<'_>,
    alpha: f64,
    permutations: usize,
    seed: u64,
    entry_names: Option<Vec<String>>,
) -> PyResult<PyRolloutCheck> {
    guard(|| {
        let (x, y) = (Stored::new(&x), Stored::new(&y));
        let names = entry_names.unwrap_or_default();
        let input = crate::TwoSampleInput {
            alpha,
            permutations,
            seed,
            entry_names: &names,
            ..crate::TwoSampleInput::new(name, x.view(), y.view())
        };
        crate::two_sample_check(&input)
            .map(|inner| PyRolloutCheck { inner })
            .map_err(to_py_err_rollout)
    })
}

/// The signed permutation nearest to the data `y ≈ M x` (`[N, d]`), group by group, from the
/// spec's `spec_perm` (int indices) and `spec_sign` (±1). Returns `{"perm": int64 array,
/// "sign": float64 array, "status": str, "objective", "residual_spec", "residual_fit",
/// "rounding_gap": float, "changed": [(index, spec_perm, spec_sign, new_perm, new_sign)]}`.
#[pyfunction]
#[pyo3(signature = (x, y, spec_perm, spec_sign, groups, lam=1e-3, max_iter=200))]
fn nearest_operator<'py>(
    x: Samples<'py>,
    y: Samples<'py>,
    spec_perm: Indices<'_>,
    spec_sign: Signs<'_>,
    groups: Vec<Vec<i64>>,
    lam: f64,
    max_iter: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let py = x.py();
    guard(|| {
        let (xs, ys) = (Stored::new(&x), Stored::new(&y));
        let index = |v: i64| usize::try_from(v).unwrap_or(usize::MAX);
        let perm: Vec<usize> = slice(&spec_perm).iter().map(|&v| index(v)).collect();
        let groups: Vec<Vec<usize>> = groups
            .into_iter()
            .map(|g| g.into_iter().map(index).collect())
            .collect();
        let sign = slice(&spec_sign);
        let problem = crate::NearestOperatorInput {
            options: crate::QpOptions {
                lambda: lam,
                max_iter,
            },
            ..crate::NearestOperatorInput::new(xs.view(), ys.view(), &perm, &sign, &groups)
        };
        let r = crate::nearest_operator(&problem).map_err(to_py_err_rollout)?;
        let out = PyDict::new(py);
        let perm: Vec<i64> = r.perm.iter().map(|&p| p as i64).collect();
        out.set_item("perm", perm.into_pyarray(py))?;
        out.set_item("sign", r.sign.clone().into_pyarray(py))?;
        out.set_item("status", &r.status)?;
        out.set_item("objective", r.objective)?;
        out.set_item("residual_spec", r.residual_spec)?;
        out.set_item("residual_fit", r.residual_fit)?;
        out.set_item("rounding_gap", r.rounding_gap)?;
        out.set_item("changed", r.changed.clone())?;
        Ok(out)
    })
}

/// The QP groups of the spec at `path` (each block with its `to` partner, joint-indexed blocks
/// alone, the one-hot pair; a plain-block group over `MAX_GROUP` entries split by in-block
/// offset): list[list[int]] for `nearest_operator`.
#[pyfunction]
fn obs_groups(path: PathBuf) -> PyResult<Vec<Vec<usize>>> {
    guard(|| {
        Ok(crate::obs_groups(
            &crate::operators(path).map_err(to_py_err)?,
        ))
    })
}

/// Readable names of the observation entries of the spec at `path` (`q[3] (left_knee)`, ...).
#[pyfunction]
fn obs_names(path: PathBuf) -> PyResult<Vec<String>> {
    guard(|| {
        Ok(crate::obs_names(
            &crate::operators(path).map_err(to_py_err)?,
        ))
    })
}

#[pymodule]
fn _verify(m: &Bound<'_, PyModule>) -> PyResult<()> {
    quiet_guarded_panics();
    m.add("SpecError", m.py().get_type::<SpecError>())?;
    m.add("VerifyError", m.py().get_type::<PyVerifyError>())?;
    m.add_class::<PyRolloutCheck>()?;
    m.add_function(wrap_pyfunction!(paired_check, m)?)?;
    m.add_function(wrap_pyfunction!(two_sample_check, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_operator, m)?)?;
    m.add_function(wrap_pyfunction!(obs_groups, m)?)?;
    m.add_function(wrap_pyfunction!(obs_names, m)?)?;
    m.add_class::<PyReport>()?;
    m.add_class::<PyCheck>()?;
    m.add_function(wrap_pyfunction!(static_audit, m)?)?;
    m.add_function(wrap_pyfunction!(dense_operators, m)?)?;
    m.add_function(wrap_pyfunction!(check_operators, m)?)?;
    m.add("CHECK_NAMES", CHECK_NAMES.to_vec())?;
    m.add("GROUP_CHECK_NAMES", GROUP_CHECK_NAMES.to_vec())?;
    m.add("MAX_GROUP", crate::MAX_GROUP)?;
    m.add("MAX_SOLVE_GROUP", crate::MAX_SOLVE_GROUP)?;
    m.add("MAX_TWO_SAMPLE_CELLS", crate::MAX_TWO_SAMPLE_CELLS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
