//! Error types of the numerical core. No pyo3 here: the bindings map each variant to a Python
//! exception in one place (`bindings::to_pyerr`).

use thiserror::Error;

/// Every failure the core can report. Messages name the offending quantity, its value and what
/// to change, so that they can be shown to a user unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum QzsError {
    /// A parameter or argument outside its allowed range (non-finite, wrong sign, ...).
    #[error("{name} = {value} is invalid: allowed range is {allowed}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },

    /// The spring is not monotone (negative stiffness at the origin), so the slip deflection
    /// `d = g^-1(slip_force)` is not unique and the function called assumes it is.
    #[error(
        "bistable geometry: stiffness at the origin kv + kh*(1 - L0/a) = {k0} N/m < 0, so the \
         spring force is not monotone and {what} is undefined; use slip_force = inf (no friction) \
         or a geometry with L0/a <= 1 + kv/kh"
    )]
    Bistable { k0: f64, what: &'static str },

    /// An iterative method did not converge.
    #[error("{what} did not converge: {detail}")]
    NoConvergence { what: &'static str, detail: String },

    /// A Newton iteration of the harmonic balance failed; `hint` says what to change.
    #[error(
        "Newton iteration failed at omega = {omega} rad/s after {iterations} iterations \
         (residual norm {residual:e}): {hint}"
    )]
    Newton {
        omega: f64,
        iterations: usize,
        residual: f64,
        hint: String,
    },

    /// A time integration failed (step-size underflow, Zeno-like event cascade, ...).
    #[error("time integration failed at t = {t} s (step size {h:e} s): {detail}")]
    Integration { t: f64, h: f64, detail: String },

    /// Long work stopped because the caller asked (Ctrl-C / signal check returned an error).
    #[error("interrupted")]
    Interrupted,
}

pub type Result<T> = std::result::Result<T, QzsError>;
