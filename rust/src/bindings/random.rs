//! Bindings of the noise generator and the streaming Welch estimator.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::{slice, to_pyerr};
use crate::random::noise::{generate, NoiseSpec};
use crate::random::Welch;

/// n_samples of band-limited Gaussian noise for run `run` of a campaign seeded with `seed`.
#[pyfunction]
#[pyo3(signature = (s0, f_lo, f_hi, fs, n_samples, seed, run, block=None))]
#[allow(clippy::too_many_arguments)]
fn white_noise<'py>(
    py: Python<'py>,
    s0: f64,
    f_lo: f64,
    f_hi: f64,
    fs: f64,
    n_samples: usize,
    seed: u64,
    run: u64,
    block: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let spec = NoiseSpec { s0, f_lo, f_hi, fs };
    let x = py
        .detach(|| generate(&spec, seed, run, n_samples, block))
        .map_err(to_pyerr)?;
    Ok(x.into_pyarray(py))
}

/// Exact per-sample variance of the generator for these settings.
#[pyfunction]
#[pyo3(signature = (s0, f_lo, f_hi, fs, block=None))]
fn white_noise_variance(
    s0: f64,
    f_lo: f64,
    f_hi: f64,
    fs: f64,
    block: Option<usize>,
) -> PyResult<f64> {
    let spec = NoiseSpec { s0, f_lo, f_hi, fs };
    let s = crate::random::NoiseStream::new(&spec, 0, 0, block).map_err(to_pyerr)?;
    Ok(s.variance())
}

type Arr<'py> = Bound<'py, PyArray1<f64>>;

/// Welch PSD (Hann, constant detrend, one-sided density): (f, S, segments).
#[pyfunction]
fn welch<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    fs: f64,
    nperseg: usize,
    noverlap: usize,
) -> PyResult<(Arr<'py>, Arr<'py>, usize)> {
    let xs = slice(&x, "x")?;
    let mut w = Welch::new(nperseg, noverlap, fs).map_err(to_pyerr)?;
    py.detach(|| w.extend(xs));
    Ok((
        w.frequencies().into_pyarray(py),
        w.psd().into_pyarray(py),
        w.segments(),
    ))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(white_noise, m)?)?;
    m.add_function(wrap_pyfunction!(white_noise_variance, m)?)?;
    m.add_function(wrap_pyfunction!(welch, m)?)?;
    Ok(())
}
