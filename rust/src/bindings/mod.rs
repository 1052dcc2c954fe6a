//! pyo3 bindings: the `qzsfric._core` extension module. Thin wrappers only: extract arguments,
//! run the core with the GIL released where the work is long, convert results back. Every core
//! error becomes a Python exception through [`to_pyerr`]; nothing here panics.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::error::QzsError;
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

/// How often long runs poll for Ctrl-C (wall time); the continuations use the same interval
/// ([`crate::poll::INTERVAL`]).
pub(crate) const POLL: std::time::Duration = crate::poll::INTERVAL;

/// Re-acquires the GIL briefly and runs Python's signal handlers (KeyboardInterrupt -> stop).
/// Passed as the check of every long core loop that runs with the GIL released.
pub(crate) fn poll_signals() -> Result<(), QzsError> {
    Python::attach(|py| py.check_signals()).map_err(|_| QzsError::Interrupted)
}

/// The one conversion from core errors to Python exceptions. Solver errors carry their context
/// as attributes as well as in the message.
pub(crate) fn to_pyerr(e: QzsError) -> PyErr {
    let msg = e.to_string();
    match e {
        QzsError::InvalidParameter { .. } | QzsError::Bistable { .. } => PyValueError::new_err(msg),
        QzsError::NoConvergence { .. } => {
            ConvergenceError::new_err((msg, None::<f64>, None::<usize>, None::<f64>))
        }
        QzsError::Newton {
            omega,
            iterations,
            residual,
            ..
        } => ConvergenceError::new_err((msg, omega, iterations, residual)),
        QzsError::Integration { t, h, .. } => IntegrationError::new_err((msg, t, h)),
        QzsError::Interrupted => {
            pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted by a signal")
        }
    }
}

/// Isolator parameters as passed from Python:
/// (m, kv, kh, a, L0, slip_force, zeta, static_load, payload_mismatch).
pub(crate) type Params = (f64, f64, f64, f64, f64, f64, f64, f64, f64);

pub(crate) fn isolator(p: Params) -> PyResult<Isolator> {
    Isolator::new(p.0, p.1, p.2, p.3, p.4, p.5, p.6)
        .and_then(|iso| iso.with_static(p.7, p.8))
        .map_err(to_pyerr)
}

/// A contiguous f64 slice from a numpy array, or a ValueError naming the argument.
pub(crate) fn slice<'a>(
    arr: &'a numpy::PyReadonlyArray1<'_, f64>,
    name: &str,
) -> PyResult<&'a [f64]> {
    arr.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name} must be a contiguous float64 array")))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    m.add("ConvergenceError", m.py().get_type::<ConvergenceError>())?;
    m.add("IntegrationError", m.py().get_type::<IntegrationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    element::register(m)?;
    random::register(m)?;
    random::register_mc(m)?;
    ode::register(m)?;
    hb::register(m)?;
    mhb::register(m)?;
    design::register(m)?;
    Ok(())
}
