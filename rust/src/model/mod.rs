//! Physical model: isolator parameters, the QZS spring and the QZS dry-friction element.

pub mod asymmetric;
pub mod element;
pub mod jet;
pub mod params;
