//! Bindings of the noise generator and the streaming Welch estimator.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::{array, result_class, slice, Arr1};
use crate::random::noise::{generate, NoiseSpec};
use crate::random::Welch;

/// The generator's settings: one-sided PSD s0 inside the band [(m/s^2)^2/Hz], band edges
/// f_lo, f_hi [Hz], sample rate fs [Hz] (checked when noise is generated).
#[pyclass(module = "qzsfric._core", name = "NoiseSpec", frozen, get_all)]
pub(crate) struct PyNoiseSpec {
    s0: f64,
    f_lo: f64,
    f_hi: f64,
    fs: f64,
}

#[pymethods]
impl PyNoiseSpec {
    #[new]
    fn new(s0: f64, f_lo: f64, f_hi: f64, fs: f64) -> Self {
        PyNoiseSpec { s0, f_lo, f_hi, fs }
    }

    /// Exact per-sample variance of the generator for these settings [(m/s^2)^2].
    #[pyo3(signature = (block=None))]
    fn variance(&self, block: Option<usize>) -> PyResult<f64> {
        Ok(crate::random::NoiseStream::new(&self.core(), 0, 0, block)?.variance())
    }
}

impl PyNoiseSpec {
    fn core(&self) -> NoiseSpec {
        NoiseSpec {
            s0: self.s0,
            f_lo: self.f_lo,
            f_hi: self.f_hi,
            fs: self.fs,
        }
    }
}

/// n_samples of band-limited Gaussian noise for run `run` of a campaign seeded with `seed`.
#[pyfunction]
#[pyo3(signature = (spec, n_samples, seed, run, block=None))]
pub(super) fn white_noise<'py>(
    py: Python<'py>,
    spec: PyRef<'_, PyNoiseSpec>,
    n_samples: usize,
    seed: u64,
    run: u64,
    block: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let spec = spec.core();
    let x = py.detach(|| generate(&spec, seed, run, n_samples, block))?;
    Ok(x.into_pyarray(py))
}

/// Welch PSD (Hann, constant detrend, one-sided density): (f, S, segments).
#[pyfunction]
pub(super) fn welch<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    fs: f64,
    nperseg: usize,
    noverlap: usize,
) -> PyResult<(Arr1<'py>, Arr1<'py>, usize)> {
    let xs = slice(&x, "x")?;
    let mut w = Welch::new(nperseg, noverlap, fs)?;
    py.detach(|| w.extend(xs));
    Ok((
        w.frequencies().into_pyarray(py),
        w.psd().into_pyarray(py),
        w.segments(),
    ))
}

/// A Monte Carlo campaign's settings (the attributes of montecarlo.py's `_Config`): noise
/// `S0` [(m/s^2)^2/Hz] in `band` (f_lo, f_hi) [Hz] at `fs` [Hz] for `duration` [s], `seed`,
/// Welch `nperseg`/`noverlap`, tolerances `rtol`/`atol`, `transient` [s] left out of the
/// statistics.
#[derive(FromPyObject)]
pub(super) struct PyCampaign {
    #[pyo3(attribute("S0"))]
    s0: f64,
    band: (f64, f64),
    duration: f64,
    fs: f64,
    seed: u64,
    nperseg: usize,
    noverlap: usize,
    rtol: f64,
    atol: f64,
    transient: f64,
}

result_class! {
    /// Runs [start, stop) of a campaign: Welch frequencies f [Hz], per-run PSDs psd[runs, nf]
    /// [(m/s^2)^2/Hz], segments, completed, and per-run statistics (float arrays).
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    McChunk(f: Py<PyArray1<f64>>, psd: Py<numpy::PyArray2<f64>>)
        from [crate::random::montecarlo::RunStats] as r {
        segments: i64 = r.segments as i64,
        completed: bool,
        rms_acc: f64,
        mean_acc: f64,
        rms_u: f64,
        max_abs_u: f64,
        slip_fraction: f64,
        events: f64 = r.events as f64,
        accepted_steps: f64 = r.accepted as f64,
        rejected_steps: f64 = r.rejected as f64,
        /// Net slip of the slider over the statistics window [m], and w at the samples nearest
        /// 1/4, 1/2, 3/4 of the run and at its last sample [m].
        drift: f64,
        w_q1: f64 = r.w_at[0],
        w_q2: f64 = r.w_at[1],
        w_q3: f64 = r.w_at[2],
        w_end: f64 = r.w_at[3],
    }
}

/// Runs `runs` = [start, stop) of a campaign on `parallel.threads` threads (0: all cores),
/// `parallel.lanes` runs interleaved per thread; `token` cancels and counts finished runs.
#[pyfunction]
#[pyo3(signature = (iso, campaign, runs, parallel, token=None))]
pub(super) fn mc_chunk(
    py: Python<'_>,
    iso: crate::Isolator,
    campaign: PyCampaign,
    runs: (u64, u64),
    parallel: super::PyParallel,
    token: Option<PyRef<'_, super::CancelToken>>,
) -> PyResult<McChunk> {
    use crate::random::montecarlo::{run_chunk_lanes, Campaign};
    let (fs, nperseg) = (campaign.fs, campaign.nperseg);
    let c = Campaign {
        iso,
        noise: NoiseSpec {
            s0: campaign.s0,
            f_lo: campaign.band.0,
            f_hi: campaign.band.1,
            fs,
        },
        duration: campaign.duration,
        seed: campaign.seed,
        nperseg,
        noverlap: campaign.noverlap,
        transient: campaign.transient,
        opts: crate::ode::Options {
            rtol: campaign.rtol,
            atol: campaign.atol,
            ..Default::default()
        },
    };
    let (flag, done) = super::CancelToken::shared(token);
    let (start, stop) = runs;
    let super::PyParallel { threads, lanes } = parallel;
    let runs = py.detach(|| run_chunk_lanes(&c, start, stop, threads, lanes, &flag, &done))?;
    let nf = nperseg / 2 + 1;
    let f: Vec<f64> = (0..nf).map(|k| k as f64 * fs / nperseg as f64).collect();
    let mut psd = Vec::with_capacity(runs.len() * nf);
    for r in &runs {
        psd.extend_from_slice(&r.psd);
    }
    let psd = super::mhb::array2(py, (runs.len(), nf), psd)?.unbind();
    Ok(McChunk::new(py, &runs, array(py, f), psd))
}
