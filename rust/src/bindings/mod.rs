//! pyo3 bindings: the `qzsfric._core` extension module. Thin wrappers only: extract typed
//! arguments (`#[derive(FromPyObject)]` structs read from the Python objects' attributes, or
//! `#[pyclass]` values), run the core with the GIL released where the work is long, return
//! `#[pyclass]` results whose getters hand out numpy arrays. Every core error becomes a Python
//! exception through the one `impl From<QzsError> for PyErr` below; nothing here panics.

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use crate::error::{ExceptionKind, QzsError};
use crate::model::params::Isolator;

mod design;
mod element;
mod hb;
mod mhb;
mod ode;
mod random;

// The typed errors are Python classes of `qzsfric` (python/qzsfric/_errors.py), raised from
// here: so they report their module as `qzsfric` and pickle to themselves with their
// attributes (a failure in a process-pool or Dask worker comes back as itself).
pyo3::import_exception!(qzsfric._errors, SolverError);
pyo3::import_exception!(qzsfric._errors, ConvergenceError);
pyo3::import_exception!(qzsfric._errors, IntegrationError);
pyo3::import_exception!(qzsfric._errors, InternalError);

/// How often long runs poll for Ctrl-C (wall time); the continuations use the same interval
/// ([`crate::poll::INTERVAL`]).
pub(crate) const POLL: std::time::Duration = crate::poll::INTERVAL;

/// Re-acquires the GIL briefly and runs Python's signal handlers (KeyboardInterrupt -> stop).
/// Passed as the check of every long core loop that runs with the GIL released.
pub(crate) fn poll_signals() -> Result<(), QzsError> {
    Python::attach(|py| py.check_signals()).map_err(|_| QzsError::Interrupted)
}

/// The one conversion from core errors to Python exceptions (the class is
/// [`QzsError::exception_kind`]). Solver errors carry their context as attributes as well as
/// in the message.
impl From<QzsError> for PyErr {
    fn from(e: QzsError) -> PyErr {
        let msg = e.to_string();
        match (e.exception_kind(), e) {
            (ExceptionKind::ValueError, _) => PyValueError::new_err(msg),
            (
                ExceptionKind::ConvergenceError,
                QzsError::Newton {
                    omega,
                    iterations,
                    residual,
                    ..
                },
            ) => ConvergenceError::new_err((msg, Some(omega), Some(iterations), Some(residual))),
            (ExceptionKind::ConvergenceError, _) => {
                ConvergenceError::new_err((msg, None::<f64>, None::<usize>, None::<f64>))
            }
            (ExceptionKind::IntegrationError, QzsError::Integration { t, h, .. }) => {
                IntegrationError::new_err((msg, Some(t), Some(h)))
            }
            (ExceptionKind::IntegrationError, _) => {
                IntegrationError::new_err((msg, None::<f64>, None::<f64>))
            }
            (ExceptionKind::InternalError, _) => InternalError::new_err(msg),
            (ExceptionKind::KeyboardInterrupt, _) => {
                pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted by a signal")
            }
        }
    }
}

/// The isolator parameters, read from the attributes of a `qzsfric.Isolator` (or any object
/// with these attributes; SI units). A binding takes the validated core [`Isolator`] as its
/// argument: it is read as this and checked by [`PyIsolator::core`].
#[derive(FromPyObject)]
pub(crate) struct PyIsolator {
    m: f64,
    kv: f64,
    kh: f64,
    a: f64,
    #[pyo3(attribute("L0"))]
    l0: f64,
    slip_force: f64,
    zeta: f64,
    static_load: f64,
    payload_mismatch: f64,
}

impl PyIsolator {
    /// The core isolator (validated there: the messages name the parameter and its range).
    pub(crate) fn core(&self) -> PyResult<Isolator> {
        Ok(Isolator::new(
            self.m,
            self.kv,
            self.kh,
            self.a,
            self.l0,
            self.slip_force,
            self.zeta,
            self.static_load,
            self.payload_mismatch,
        )?)
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Isolator {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        obj.extract::<PyIsolator>()?.core()
    }
}

/// How many runs go on at once (attributes): `threads` (0: all cores) and `lanes` runs
/// interleaved per thread (1, 2, 4 or 8).
#[derive(FromPyObject)]
pub(crate) struct PyParallel {
    threads: usize,
    lanes: usize,
}

/// A cancellation flag and a counter of finished work (Monte Carlo runs, design-map entries),
/// shared with a running `mc_chunk` or `design_map` (set from Python on Ctrl-C).
#[pyclass(module = "qzsfric._core")]
pub(crate) struct CancelToken {
    flag: Arc<AtomicBool>,
    done: Arc<AtomicUsize>,
}

#[pymethods]
impl CancelToken {
    #[new]
    fn new() -> Self {
        CancelToken {
            flag: Arc::new(AtomicBool::new(false)),
            done: Arc::new(AtomicUsize::new(0)),
        }
    }
    /// Stops the work (the call then raises KeyboardInterrupt or reports unfinished runs).
    fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }
    /// Work finished so far by the calls this token was passed to.
    fn done(&self) -> usize {
        self.done.load(Ordering::Relaxed)
    }
    fn is_cancelled(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }
}

impl CancelToken {
    /// The flag and counter of `token`, or fresh ones when the caller passed none.
    pub(crate) fn shared(token: Option<PyRef<'_, Self>>) -> (Arc<AtomicBool>, Arc<AtomicUsize>) {
        let t = token.map_or_else(Self::new, |t| CancelToken {
            flag: t.flag.clone(),
            done: t.done.clone(),
        });
        (t.flag, t.done)
    }
}

/// One of a fixed set of names, as the caller passed it (`obj`), or the one-line ValueError
/// users see: "{param} = {repr(obj)} is invalid: allowed values are {shown}".
pub(crate) fn choice<T: Copy>(
    obj: &Bound<'_, PyAny>,
    param: &str,
    options: &[(&str, T)],
    shown: &str,
) -> PyResult<T> {
    if let Ok(name) = obj.extract::<&str>() {
        if let Some((_, v)) = options.iter().find(|(n, _)| *n == name) {
            return Ok(*v);
        }
    }
    Err(PyValueError::new_err(format!(
        "{param} = {} is invalid: allowed values are {shown}",
        obj.repr()?
    )))
}

/// A 1-d and a 2-d float array handed to Python.
pub(crate) type Arr1<'py> = Bound<'py, PyArray1<f64>>;
pub(crate) type Arr2<'py> = Bound<'py, numpy::PyArray2<f64>>;
/// A complex number as Python receives it, (re, im).
pub(crate) type C = (f64, f64);

/// The complex `z` as a [`C`].
pub(crate) fn pair(z: &num_complex::Complex64) -> C {
    (z.re, z.im)
}

/// The vector `v` as a numpy array (moved, not copied).
pub(crate) fn array<T: numpy::Element>(py: Python<'_>, v: Vec<T>) -> Py<PyArray1<T>> {
    v.into_pyarray(py).unbind()
}

/// The column `f` of the rows `p` as a numpy array.
pub(crate) fn column<P, T: numpy::Element>(
    py: Python<'_>,
    p: &[P],
    f: impl Fn(&P) -> T,
) -> Py<PyArray1<T>> {
    array(py, p.iter().map(f).collect())
}

/// A `#[pyclass]` (its attributes given) of the fields Python reads, and how it is made from
/// the core's results. Each field `$f` is the expression after `=` (of the core value or row
/// named after `as`) or else the core's field of the same name:
///
/// * `Name from &Core as s`: `From<&Core>`, each field copied;
/// * `Name(extra...) from [Row] as r`: `new(py, rows, extra...)` takes the fields in parentheses
///   as they are and makes each column `$f` a numpy array of element type `$t` over the rows;
/// * `Name from struct Core`: `new(py, core)` moves each vector field into a numpy array.
macro_rules! result_class {
    (@field $s:ident $f:ident) => {
        $s.$f
    };
    (@field $s:ident $f:ident $e:expr) => {
        $e
    };
    ($(#[$m:meta])* $name:ident from &$core:ty as $s:ident { $($f:ident: $t:ty $(= $e:expr)?,)* }) => {
        $(#[$m])*
        pub(crate) struct $name {
            $($f: $t,)*
        }

        impl From<&$core> for $name {
            fn from($s: &$core) -> Self {
                $name {
                    $($f: result_class!(@field $s $f $($e)?),)*
                }
            }
        }
    };
    (
        $(#[$m:meta])* $name:ident $(<$g:ident>)? ($($x:ident: $xt:ty),*) from [$row:ty] as $r:ident {
            $($(#[$fm:meta])* $f:ident: $t:ty $(= $e:expr)?,)*
        }
    ) => {
        $(#[$m])*
        pub(crate) struct $name {
            $($x: $xt,)*
            $($(#[$fm])* $f: pyo3::Py<numpy::PyArray1<$t>>,)*
        }

        impl $name {
            fn new $(<$g>)? (py: pyo3::Python<'_>, rows: &[$row], $($x: $xt),*) -> Self {
                $name {
                    $($x,)*
                    $($f: $crate::bindings::column(py, rows, |$r: &$row| {
                        result_class!(@field $r $f $($e)?)
                    }),)*
                }
            }
        }
    };
    ($(#[$m:meta])* $name:ident from struct $core:ty { $($f:ident: $t:ty,)* }) => {
        $(#[$m])*
        pub(crate) struct $name {
            $($f: pyo3::Py<numpy::PyArray1<$t>>,)*
        }

        impl $name {
            fn new(py: pyo3::Python<'_>, core: $core) -> Self {
                $name {
                    $($f: $crate::bindings::array(py, core.$f),)*
                }
            }
        }
    };
}
pub(crate) use result_class;

/// A contiguous slice from a numpy array, or a ValueError naming the argument and its dtype.
pub(crate) fn slice<'a, T: numpy::Element>(
    arr: &'a numpy::PyReadonlyArray1<'_, T>,
    name: &str,
) -> PyResult<&'a [T]> {
    arr.as_slice().map_err(|_| {
        let dtype = numpy::PyUntypedArrayMethods::dtype(&**arr);
        PyValueError::new_err(format!("{name} must be a contiguous {dtype} array"))
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    m.add("ConvergenceError", m.py().get_type::<ConvergenceError>())?;
    m.add("IntegrationError", m.py().get_type::<IntegrationError>())?;
    m.add("InternalError", m.py().get_type::<InternalError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<CancelToken>()?;
    m.add_function(wrap_pyfunction!(element::spring_force, m)?)?;
    m.add_function(wrap_pyfunction!(element::stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(element::slip_deflection, m)?)?;
    m.add_function(wrap_pyfunction!(element::slip_thresholds, m)?)?;
    m.add_function(wrap_pyfunction!(element::rest_point, m)?)?;
    m.add_function(wrap_pyfunction!(element::fourier_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(element::loop_force, m)?)?;
    m.add_function(wrap_pyfunction!(element::element_harmonics, m)?)?;
    m.add_function(wrap_pyfunction!(element::loop_force_static, m)?)?;
    m.add_function(wrap_pyfunction!(element::fourier_jet, m)?)?;
    m.add_function(wrap_pyfunction!(random::white_noise, m)?)?;
    m.add_class::<random::PyNoiseSpec>()?;
    m.add_function(wrap_pyfunction!(random::welch, m)?)?;
    m.add_class::<random::McChunk>()?;
    m.add_function(wrap_pyfunction!(random::mc_chunk, m)?)?;
    m.add_class::<ode::Stats>()?;
    m.add_class::<ode::Summary>()?;
    m.add_class::<ode::Trajectory>()?;
    m.add_class::<ode::Events>()?;
    m.add_class::<ode::SweepSteps>()?;
    m.add_class::<ode::SweepHistory>()?;
    m.add_function(wrap_pyfunction!(ode::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(ode::simulate_summary, m)?)?;
    m.add_function(wrap_pyfunction!(ode::stepped_sine, m)?)?;
    m.add_function(wrap_pyfunction!(ode::simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(hb::hb_residual, m)?)?;
    m.add_function(wrap_pyfunction!(hb::hb_correct, m)?)?;
    m.add_function(wrap_pyfunction!(hb::floquet_exponents, m)?)?;
    m.add_function(wrap_pyfunction!(hb::hb_continue, m)?)?;
    m.add_class::<hb::BranchColumns>()?;
    m.add_class::<hb::HbBranch>()?;
    m.add_function(wrap_pyfunction!(mhb::mhb_residual, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::mhb_march, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::mhb_monodromy, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::mhb_sampling_error, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::mhb_hill, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::mhb_continue, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::ratchet_continue, m)?)?;
    m.add_function(wrap_pyfunction!(mhb::mhb_default_samples, m)?)?;
    m.add_class::<mhb::MhbBranch>()?;
    m.add_function(wrap_pyfunction!(design::design_map, m)?)?;
    m.add_function(wrap_pyfunction!(design::branch_metrics, m)?)?;
    m.add("DESIGN_METRICS", crate::design::METRIC_NAMES.to_vec())?;
    m.add("DESIGN_PARAMS", crate::design::PARAM_NAMES.to_vec())?;
    Ok(())
}
