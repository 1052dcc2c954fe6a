//! Special functions and quadrature rules used by the element and the solvers.

pub mod carlson;
pub mod dual;
pub mod gauss;
pub mod root;
