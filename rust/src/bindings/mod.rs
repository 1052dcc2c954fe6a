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

/// The one conversion from core errors to Python exceptions.
pub(crate) fn to_pyerr(e: QzsError) -> PyErr {
    match e {
        QzsError::InvalidParameter { .. } | QzsError::Bistable { .. } => {
            PyValueError::new_err(e.to_string())
        }
        QzsError::NoConvergence { .. } | QzsError::Newton { .. } | QzsError::Integration { .. } => {
            SolverError::new_err(e.to_string())
        }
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
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    element::register(m)?;
    random::register(m)?;
    random::register_mc(m)?;
    ode::register(m)?;
    hb::register(m)?;
    mhb::register(m)?;
    Ok(())
}
