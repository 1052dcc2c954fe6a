//! Single-harmonic balance of the base-excited isolator
//! `m x'' + c (x' - z') + F(x - z) = 0`, `z = Z sin(omega t)`:
//!
//! * [`residual`]: the residual R(Xs, Xc, omega) and its analytic Jacobian;
//! * [`hill`]: Hill's method (eqs 31-36, errata item 12 of the docs) for the Floquet exponents;
//! * [`continuation`]: pseudo-arc-length Newton corrector and the whole continuation loop with
//!   kink (U = d) handling and refinement of special points, so that a full frequency response
//!   runs without returning to Python.

pub mod continuation;
pub mod hill;
pub mod residual;

pub use continuation::{
    Branch, BranchPoint, Continuation, ContinuationOptions, Corrected, SpecialKind, SpecialPoint,
    Status,
};
pub use hill::{floquet, Floquet};
pub use residual::{Hb1, HbEval, Side};
