//! Random base excitation: seeded band-limited Gaussian white noise generated as a stream, and
//! streaming Welch power-spectral-density accumulation. Both keep O(block) memory, so a run of
//! any duration costs the same memory.

pub mod montecarlo;
pub mod noise;
pub mod welch;

pub use noise::{NoiseSpec, NoiseStream};
pub use welch::Welch;
