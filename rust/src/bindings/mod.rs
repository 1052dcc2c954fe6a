//! pyo3 bindings: the `qzsfric._core` extension module. Thin wrappers only: extract arguments,
//! run the core with the GIL released where the work is long, convert results back. Every core
//! error becomes a Python exception through [`to_pyerr`]; nothing here panics.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::error::QzsError;
use crate::model::params::Isolator;

mod element;
mod hb;
mod mhb;
mod ode;
mod random;

pyo3::create_exception!(
    _core,
    SolverError,
    PyRuntimeError,
    "A numerical method failed (no convergence, step size underflow, ...)."
);

pyo3::create_exception!(
    _core,
    ConvergenceError,
    SolverError,
    "A Newton or other iteration did not converge; attributes omega [rad/s] (None if not \
     applicable), iterations, residual."
);
pyo3::create_exception!(
    _core,
    IntegrationError,
    SolverError,
    "A time integration failed (step-size underflow, Zeno-like event cascade, too stiff for \
     max_steps, ...); attributes t [s] and h [s], the last step size."
);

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
        QzsError::NoConvergence { .. } => Python::attach(|py| {
            let err = ConvergenceError::new_err(msg);
            let v = err.value(py);
            let _ = v.setattr("omega", py.None());
            let _ = v.setattr("iterations", py.None());
            let _ = v.setattr("residual", py.None());
            err
        }),
        QzsError::Newton {
            omega,
            iterations,
            residual,
            ..
        } => Python::attach(|py| {
            let err = ConvergenceError::new_err(msg);
            let v = err.value(py);
            let _ = v.setattr("omega", omega);
            let _ = v.setattr("iterations", iterations);
            let _ = v.setattr("residual", residual);
            err
        }),
        QzsError::Integration { t, h, .. } => Python::attach(|py| {
            let err = IntegrationError::new_err(msg);
            let v = err.value(py);
            let _ = v.setattr("t", t);
            let _ = v.setattr("h", h);
            err
        }),
        QzsError::Interrupted => {
            pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted by a signal")
        }
    }
}

/// Isolator parameters as passed from Python: (m, kv, kh, a, L0, slip_force, zeta).
pub(crate) type Params = (f64, f64, f64, f64, f64, f64, f64);

pub(crate) fn isolator(p: Params) -> PyResult<Isolator> {
    Isolator::new(p.0, p.1, p.2, p.3, p.4, p.5, p.6).map_err(to_pyerr)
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
    Ok(())
}
