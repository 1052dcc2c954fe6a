//! Multi-harmonic balance of the base-excited isolator with the nonlinear-spring
//! Jenkins element:
//!
//! * [`aft`]: residual and exact Jacobian for H harmonics by the alternating frequency-time
//!   scheme (exact march of the element between samples, derivative of the march itself);
//! * [`hill`]: Hill's method for H harmonics (quadratic eigenproblem on the full harmonic set,
//!   linearised), Floquet exponents by the smallest |Im| with an accuracy indicator;
//! * [`floquet`]: Floquet multipliers of an orbit from the variational equation of the
//!   element's stick and slip phases along it (a check of Hill at stick-slip points);
//! * [`continuation`]: n-dimensional pseudo-arc-length continuation of the whole branch;
//! * [`ratchet`]: the steady ratchet under a static load (drift per cycle as an unknown), a
//!   branch problem of the same engine.
//!
//! The single-harmonic closed-form path ([`crate::hb`]) is untouched; with H = 1 this module
//! reproduces it to the AFT sampling error.

pub mod aft;
pub mod continuation;
pub mod floquet;
pub mod hill;
pub mod ratchet;

pub use aft::{default_samples, half_peak_to_peak, Layout, Mhb, MhbEval};
pub use continuation::{MhbBranch, MhbOptions, MhbPoint};
pub use hill::{hill_floquet, HillFloquet};
