//! Error types of the numerical core. No pyo3 here: [`QzsError::exception_kind`] names the
//! Python exception of each variant, and the bindings raise it in one place
//! (`impl From<QzsError> for PyErr` in `bindings`).

use thiserror::Error;

/// Every failure the core can report. Messages name the offending quantity, its value and what
/// to change, so that they can be shown to a user unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum QzsError {
    /// A parameter or argument outside its allowed range (non-finite, wrong sign, ...).
    #[error("{name} = {} is invalid: allowed range is {allowed}", num(*.value))]
    InvalidParameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },

    /// The spring is not monotone (negative stiffness at the origin), so the slip deflection
    /// `d = g^-1(slip_force)` is not unique and the function called assumes it is.
    #[error(
        "bistable geometry: stiffness at the origin kv + kh*(1 - L0/a) = {} N/m < 0, so the \
         spring force is not monotone and {what} is undefined; use slip_force = inf (no friction) \
         or a geometry with L0/a <= 1 + kv/kh",
        num(*.k0)
    )]
    Bistable { k0: f64, what: &'static str },

    /// An iterative method did not converge.
    #[error("{what} did not converge: {detail}")]
    NoConvergence { what: &'static str, detail: String },

    /// A Newton iteration of the harmonic balance failed; `hint` says what to change.
    #[error(
        "Newton iteration failed at omega = {} rad/s after {iterations} iterations \
         (residual norm {residual:e}): {hint}",
        num(*.omega)
    )]
    Newton {
        omega: f64,
        iterations: usize,
        residual: f64,
        hint: String,
    },

    /// A time integration failed (step-size underflow, Zeno-like event cascade, ...).
    #[error("time integration failed at t = {} s (step size {h:e} s): {detail}", num(*.t))]
    Integration { t: f64, h: f64, detail: String },

    /// Long work stopped because the caller asked (Ctrl-C / signal check returned an error).
    #[error("interrupted")]
    Interrupted,

    /// A failure of the machinery rather than of the numerics: a thread pool that could not
    /// be built, a worker thread that panicked, a poisoned lock. Not the caller's input.
    #[error("internal error in {what}: {detail}")]
    Internal { what: &'static str, detail: String },
}

/// The Python exception class each [`QzsError`] becomes (`bindings` raises it; the classes of
/// `qzsfric` are defined in `python/qzsfric/_errors.py`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExceptionKind {
    /// `ValueError`: the caller's input is out of range.
    ValueError,
    /// `qzsfric.ConvergenceError` (a `SolverError`).
    ConvergenceError,
    /// `qzsfric.IntegrationError` (a `SolverError`).
    IntegrationError,
    /// `qzsfric.InternalError` (a `RuntimeError`, not a `SolverError`).
    InternalError,
    /// `KeyboardInterrupt`.
    KeyboardInterrupt,
}

impl QzsError {
    /// Which Python exception this error is raised as.
    pub fn exception_kind(&self) -> ExceptionKind {
        match self {
            QzsError::InvalidParameter { .. } | QzsError::Bistable { .. } => {
                ExceptionKind::ValueError
            }
            QzsError::NoConvergence { .. } | QzsError::Newton { .. } => {
                ExceptionKind::ConvergenceError
            }
            QzsError::Integration { .. } => ExceptionKind::IntegrationError,
            QzsError::Internal { .. } => ExceptionKind::InternalError,
            QzsError::Interrupted => ExceptionKind::KeyboardInterrupt,
        }
    }
}

impl QzsError {
    /// A [`QzsError::Internal`] of `what`.
    pub fn internal(what: &'static str, detail: impl Into<String>) -> Self {
        QzsError::Internal {
            what,
            detail: detail.into(),
        }
    }
}

/// A number as every message prints it: shortest round-trip digits, in scientific form for
/// magnitudes below 1e-4 or from 1e16 on (as Python's `repr`), so that no message prints
/// hundreds of zeros.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

pub type Result<T> = std::result::Result<T, QzsError>;

/// `Err(QzsError::InvalidParameter)`: `name` = `value` is outside `allowed`.
pub fn invalid<T>(name: &'static str, value: f64, allowed: &'static str) -> Result<T> {
    Err(QzsError::InvalidParameter {
        name,
        value,
        allowed,
    })
}

/// `Ok(())` when `ok`, else [`invalid`].
pub fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        invalid(name, value, allowed)
    }
}

/// [`check`] of `0 < value < inf`.
pub fn positive(name: &'static str, value: f64, allowed: &'static str) -> Result<()> {
    check(name, value, value.is_finite() && value > 0.0, allowed)
}

/// [`check`] of `0 <= value < inf`.
pub fn non_negative(name: &'static str, value: f64, allowed: &'static str) -> Result<()> {
    check(name, value, value.is_finite() && value >= 0.0, allowed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(num(1e-200), "1e-200");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(50.0), "50");
        assert_eq!(num(-3.5e20), "-3.5e20");
        assert_eq!(num(f64::INFINITY), "inf");
        let e = QzsError::InvalidParameter {
            name: "Z",
            value: 1e-300,
            allowed: "0 < Z",
        };
        assert_eq!(
            e.to_string(),
            "Z = 1e-300 is invalid: allowed range is 0 < Z"
        );
    }

    #[test]
    fn every_variant_maps_to_the_exception_that_says_what_happened() {
        use ExceptionKind::*;
        let cases = [
            (
                QzsError::InvalidParameter {
                    name: "rtol",
                    value: 2.0,
                    allowed: "1e-14 <= rtol < 1",
                },
                ValueError,
            ),
            (
                QzsError::Bistable {
                    k0: -1.0,
                    what: "the slip deflection",
                },
                ValueError,
            ),
            (
                QzsError::NoConvergence {
                    what: "Hill's method",
                    detail: "Schur".into(),
                },
                ConvergenceError,
            ),
            (
                QzsError::Newton {
                    omega: 10.0,
                    iterations: 12,
                    residual: 1e-3,
                    hint: "smaller steps".into(),
                },
                ConvergenceError,
            ),
            (
                QzsError::Integration {
                    t: 1.0,
                    h: 1e-20,
                    detail: "step size underflow".into(),
                },
                IntegrationError,
            ),
            (
                QzsError::internal("thread pool", "could not spawn"),
                InternalError,
            ),
            (QzsError::Interrupted, KeyboardInterrupt),
        ];
        for (e, kind) in cases {
            assert_eq!(e.exception_kind(), kind, "{e}");
        }
        let e = QzsError::internal("simulate_many", "a worker thread panicked");
        assert_eq!(
            e.to_string(),
            "internal error in simulate_many: a worker thread panicked"
        );
    }
}
