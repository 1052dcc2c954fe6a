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

/// A cancellation flag shared with running Monte Carlo chunks (set from Python on Ctrl-C).
#[pyclass(module = "qzsfric._core")]
pub(crate) struct CancelToken {
    flag: std::sync::Arc<std::sync::atomic::AtomicBool>,
    done: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

#[pymethods]
impl CancelToken {
    #[new]
    fn new() -> Self {
        CancelToken {
            flag: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
            done: std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0)),
        }
    }
    fn cancel(&self) {
        self.flag.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    /// Runs finished so far by the chunks this token was passed to.
    fn done(&self) -> usize {
        self.done.load(std::sync::atomic::Ordering::Relaxed)
    }
    fn is_cancelled(&self) -> bool {
        self.flag.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Per-run arrays of a chunk (see `RUN_FIELDS` in montecarlo.py).
type PerRun<'py> = (
    Arr<'py>,
    Arr<'py>,
    Arr<'py>,
    Arr<'py>,
    Arr<'py>,
    Arr<'py>,
    Arr<'py>,
    Arr<'py>,
);

/// Per-run slider outputs: (drift over the statistics window, w at 1/4, 1/2, 3/4 and end).
type PerRunSlip<'py> = (Arr<'py>, Arr<'py>, Arr<'py>, Arr<'py>, Arr<'py>);

/// (f, psd[runs, nf], segments, per-run arrays, completed, per-run slider outputs).
type McChunk<'py> = (
    Arr<'py>,
    Bound<'py, numpy::PyArray2<f64>>,
    Vec<usize>,
    PerRun<'py>,
    Vec<bool>,
    PerRunSlip<'py>,
);

/// Runs [start, stop) of a campaign: (f, psd[runs, nf], segments, per-run arrays, completed).
#[pyfunction]
#[pyo3(signature = (params, s0, f_lo, f_hi, fs, duration, seed, start, stop, nperseg, noverlap, rtol, atol, transient, threads, token=None, lanes=4))]
#[allow(clippy::too_many_arguments)]
fn mc_chunk<'py>(
    py: Python<'py>,
    params: super::Params,
    s0: f64,
    f_lo: f64,
    f_hi: f64,
    fs: f64,
    duration: f64,
    seed: u64,
    start: u64,
    stop: u64,
    nperseg: usize,
    noverlap: usize,
    rtol: f64,
    atol: f64,
    transient: f64,
    threads: usize,
    token: Option<PyRef<'py, CancelToken>>,
    lanes: usize,
) -> PyResult<McChunk<'py>> {
    use crate::random::montecarlo::{run_chunk_lanes, Campaign};
    let iso = super::isolator(params)?;
    let opts = crate::ode::Options {
        rtol,
        atol,
        ..Default::default()
    };
    let c = Campaign {
        iso,
        noise: NoiseSpec { s0, f_lo, f_hi, fs },
        duration,
        seed,
        nperseg,
        noverlap,
        transient,
        opts,
    };
    let (flag, done) = match token {
        Some(t) => (t.flag.clone(), t.done.clone()),
        None => (
            std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
            std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0)),
        ),
    };
    let runs = py
        .detach(|| run_chunk_lanes(&c, start, stop, threads, lanes, &flag, &done))
        .map_err(to_pyerr)?;
    let nf = nperseg / 2 + 1;
    let f: Vec<f64> = (0..nf).map(|k| k as f64 * fs / nperseg as f64).collect();
    let mut psd = Vec::with_capacity(runs.len() * nf);
    for r in &runs {
        psd.extend_from_slice(&r.psd);
    }
    let psd = numpy::ndarray::Array2::from_shape_vec((runs.len(), nf), psd)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let col = |g: &dyn Fn(&crate::random::montecarlo::RunStats) -> f64| -> Vec<f64> {
        runs.iter().map(g).collect()
    };
    let per: PerRun<'py> = (
        col(&|r| r.rms_acc).into_pyarray(py),
        col(&|r| r.mean_acc).into_pyarray(py),
        col(&|r| r.rms_u).into_pyarray(py),
        col(&|r| r.max_abs_u).into_pyarray(py),
        col(&|r| r.slip_fraction).into_pyarray(py),
        col(&|r| r.events as f64).into_pyarray(py),
        col(&|r| r.accepted as f64).into_pyarray(py),
        col(&|r| r.rejected as f64).into_pyarray(py),
    );
    Ok((
        f.into_pyarray(py),
        numpy::PyArray2::from_owned_array(py, psd),
        runs.iter().map(|r| r.segments).collect(),
        per,
        runs.iter().map(|r| r.completed).collect(),
        (
            col(&|r| r.drift).into_pyarray(py),
            col(&|r| r.w_at[0]).into_pyarray(py),
            col(&|r| r.w_at[1]).into_pyarray(py),
            col(&|r| r.w_at[2]).into_pyarray(py),
            col(&|r| r.w_at[3]).into_pyarray(py),
        ),
    ))
}

pub(crate) fn register_mc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CancelToken>()?;
    m.add_function(wrap_pyfunction!(mc_chunk, m)?)?;
    Ok(())
}
