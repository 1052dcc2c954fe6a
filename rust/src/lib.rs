//! qzsfric: numerical core for quasi-zero-stiffness (QZS) vibration isolators with a Jenkins-type
//! dry-friction element whose spring is the nonlinear QZS spring.
//!
//! Pure Rust, no Python: `cargo test` and `cargo bench` run without an interpreter. The pyo3
//! bindings live in [`bindings`] behind the `python` cargo feature, which maturin enables.
//!
//! Notation (SI units throughout): `u = x - z` relative motion, `w` slip of the friction contact,
//! `s = u - w` deflection of the QZS spring, `g(s)` its force, `d = g^-1(slip_force)` the
//! deflection at which the contact slips.

pub mod alloc;
pub mod cont;
pub mod design;
pub mod error;
pub mod hb;
pub mod math;
pub mod mhb;
pub mod model;
pub mod ode;
pub mod poll;
pub mod random;
#[cfg(test)]
mod testing;

#[cfg(feature = "python")]
mod bindings;

/// The extension's allocator: see [`alloc`].
#[cfg(feature = "python")]
#[global_allocator]
static GLOBAL: alloc::Huge = alloc::Huge;

pub use error::{QzsError, Result};
pub use hb::{Branch, ContinuationOptions, Hb1};
pub use model::element::{Element, Fourier, FourierMethod};
pub use model::params::Isolator;
pub use poll::Poll;

/// A rayon pool of `threads` threads (0: all cores).
pub(crate) fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| QzsError::internal("thread pool", e.to_string()))
}
