//! Bindings of the time integration: simulate (samples or summary), many runs at once and the
//! stepped-sine sweep. Typed in: the isolator, the excitation (`HarmonicBase`/`SampledBase`)
//! and the run settings are read from the Python objects' attributes. Typed out: `#[pyclass]`
//! results whose getters return numpy arrays (built once, no copy per access).

use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

use super::{poll_signals, result_class, slice, PyParallel, POLL};
use crate::error::QzsError;
use crate::ode::many::{Keep, RunOutput};
use crate::ode::{self, Excitation, InitialState, Integrator, Method, Options};
use crate::Isolator;

/// A base excitation: a `HarmonicBase` (attributes `Z` [m], `omega` [rad/s]) or a
/// `SampledBase` (`acc` [m/s^2], a contiguous float64 array, at `fs` [Hz]).
#[derive(FromPyObject)]
pub(super) enum PyExcitation<'py> {
    Harmonic {
        #[pyo3(attribute("Z"))]
        z: f64,
        omega: f64,
    },
    Sampled {
        acc: PyReadonlyArray1<'py, f64>,
        fs: f64,
    },
}

impl PyExcitation<'_> {
    fn core(&self) -> PyResult<Excitation> {
        Ok(match self {
            PyExcitation::Harmonic { z, omega } => Excitation::harmonic(*z, *omega)?,
            PyExcitation::Sampled { acc, fs } => {
                Excitation::sampled(slice(acc, "acc")?.to_vec(), *fs)?
            }
        })
    }
}

/// The integrator settings (attributes; the Python front checks the numbers, `method` is
/// checked here, the one place: "auto", "dopri5" or "dop853" as the caller passed it).
#[derive(FromPyObject)]
struct PyOde<'py> {
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: u64,
    method: Bound<'py, PyAny>,
}

impl PyOde<'_> {
    fn core(&self, log_events: bool) -> PyResult<Options> {
        let method = super::choice(
            &self.method,
            "method",
            &[
                ("auto", Method::Auto),
                ("dopri5", Method::Dopri5),
                ("dop853", Method::Dop853),
            ],
            "'auto', 'dopri5', 'dop853'",
        )?;
        // the numbers are checked by the core (Integrator::new), after the Python front
        Ok(Options {
            rtol: self.rtol,
            atol: self.atol,
            max_step: self.max_step,
            max_steps: self.max_steps,
            log_events,
            method,
            ..Options::default()
        })
    }
}

/// One run's settings (attributes): end time t_end [s], output rate fs_out [Hz] (None: the
/// excitation's default), initial (u0 [m], v0 [m/s], w0 [m]), the integrator settings `ode`,
/// `log_events`, and the summary window (t_stat [s], harmonic_cycles) read by the summaries.
#[derive(FromPyObject)]
pub(super) struct PyRun<'py> {
    t_end: f64,
    fs_out: Option<f64>,
    initial: (f64, f64, f64),
    ode: PyOde<'py>,
    log_events: bool,
    t_stat: f64,
    harmonic_cycles: f64,
}

impl PyRun<'_> {
    fn init(&self) -> InitialState {
        InitialState {
            u: self.initial.0,
            v: self.initial.1,
            w: self.initial.2,
        }
    }
}

result_class! {
    /// Integrator counts of a run (or of a whole sweep).
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    Stats from &ode::Stats as s {
        accepted: u64,
        rejected: u64,
        rhs_evals: u64,
        stick_to_slip: u64,
        slip_to_stick: u64,
        kept: u64,
        events: u64 = s.events(),
        breaks: u64,
        slip_time: f64,
        high_order: u64,
        handed: u64,
    }
}

result_class! {
    /// Running statistics of a run without history (SI units; see `qzsfric.Summary`).
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    Summary from &ode::Summary as s {
        n: u64,
        mean_acc: f64,
        rms_acc: f64,
        mean_u: f64,
        rms_u: f64,
        max_abs_x: f64,
        max_abs_u: f64,
        max_abs_force: f64,
        x1: f64,
        u1: f64,
        slip_fraction: f64,
        work_in: f64,
        dissipated_viscous: f64,
        dissipated_friction: f64,
        energy_start: f64,
        energy_end: f64,
        drift: f64,
        drift_time: f64,
        mean_x: f64,
        static_work: f64,
    }
}

result_class! {
    /// A sampled time history: t [s], x, u [m], v [m/s], w [m], force [N], acc [m/s^2], slipping.
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    Trajectory from struct ode::Trajectory {
        t: f64,
        x: f64,
        u: f64,
        v: f64,
        w: f64,
        force: f64,
        acc: f64,
        slipping: bool,
    }
}

result_class! {
    /// The located events of a run: t [s], state u [m], v [m/s] after the restart, from_mode and
    /// to_mode (0 stick, +1 slip forward, -1 slip backward).
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    Events() from [ode::EventRecord] as r {
        t: f64,
        u: f64,
        v: f64,
        from_mode: i8 = r.from.sign() as i8,
        to_mode: i8 = r.to.sign() as i8,
    }
}

/// Samples at fs_out from the dense output: (trajectory, stats, events).
#[pyfunction]
pub(super) fn simulate(
    py: Python<'_>,
    iso: Isolator,
    exc: PyExcitation<'_>,
    run: PyRun<'_>,
) -> PyResult<(Trajectory, Stats, Events)> {
    let exc = exc.core()?;
    let opts = run.ode.core(run.log_events)?;
    let (t_end, init) = (run.t_end, run.init());
    let fs_o = run.fs_out.unwrap_or_else(|| ode::default_fs_out(&exc));
    let (tr, st, ev) = py.detach(move || -> Result<_, QzsError> {
        let mut it = Integrator::new(&iso, exc, opts, init)?;
        ode::check_run(it.excitation(), t_end, fs_o)?;
        let mut rec = ode::Recorder::new(fs_o, t_end);
        {
            let mut polled = ode::Polled::new(&mut rec, POLL, poll_signals);
            it.advance(t_end, &mut polled)?;
        }
        Ok((rec.traj, *it.stats(), it.events().to_vec()))
    })?;
    let events = Events::new(py, &ev);
    Ok((Trajectory::new(py, tr), Stats::from(&st), events))
}

/// Running statistics only (no history) over [run.t_stat, run.t_end]: (summary, stats).
#[pyfunction]
pub(super) fn simulate_summary(
    py: Python<'_>,
    iso: Isolator,
    exc: PyExcitation<'_>,
    run: PyRun<'_>,
) -> PyResult<(Summary, Stats)> {
    let exc = exc.core()?;
    let opts = run.ode.core(false)?;
    let init = run.init();
    let (s, st) = py.detach(move || {
        ode::simulate_summary(
            &iso,
            exc,
            run.t_end,
            run.fs_out,
            run.t_stat,
            run.harmonic_cycles,
            opts,
            init,
            poll_signals,
        )
    })?;
    Ok((Summary::from(&s), Stats::from(&st)))
}

/// The stepped-sine protocol (attributes): cycles per step, recording, convergence and
/// history settings, and the integrator settings `ode`.
#[derive(FromPyObject)]
pub(super) struct PySweep<'py> {
    settle_cycles: u32,
    record_cycles: u32,
    samples_per_cycle: u32,
    until_converged: bool,
    conv_tol: f64,
    max_cycles: u32,
    history_per_cycle: u32,
    ode: PyOde<'py>,
}

result_class! {
    /// Per-step results of a sweep: omega [rad/s], x_max, u_max, x1, u1, x_half_pp, x_mean [m],
    /// drift_per_cycle [m/cycle],
    /// cycles and events (float arrays), slipped.
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    SweepSteps() from [ode::SweepStep] as s {
        omega: f64,
        x_max: f64,
        u_max: f64,
        x1: f64,
        u1: f64,
        x_half_pp: f64,
        x_mean: f64,
        drift_per_cycle: f64,
        cycles: f64 = s.cycles as f64,
        events: f64 = s.events as f64,
        slipped: bool,
    }
}

result_class! {
    /// Time history over a sweep: t [s], omega [rad/s], u, x, w [m], force [N].
    #[pyclass(module = "qzsfric._core", frozen, get_all)]
    SweepHistory from struct ode::SweepHistory {
        t: f64,
        omega: f64,
        u: f64,
        x: f64,
        w: f64,
        force: f64,
    }
}

/// Stepped-sine sweep at base amplitude z [m] over omegas [rad/s]; polls for Ctrl-C once per
/// frequency step: (steps, stats, history).
#[pyfunction]
pub(super) fn stepped_sine(
    py: Python<'_>,
    iso: Isolator,
    z: f64,
    omegas: PyReadonlyArray1<'_, f64>,
    sweep: PySweep<'_>,
) -> PyResult<(SweepSteps, Stats, SweepHistory)> {
    let om = slice(&omegas, "omegas")?.to_vec();
    let so = ode::SweepOptions {
        settle_cycles: sweep.settle_cycles,
        record_cycles: sweep.record_cycles,
        samples_per_cycle: sweep.samples_per_cycle,
        until_converged: sweep.until_converged,
        conv_tol: sweep.conv_tol,
        max_cycles: sweep.max_cycles,
        history_per_cycle: sweep.history_per_cycle,
        ode: sweep.ode.core(false)?,
    };
    let r = py.detach(move || ode::stepped_sine(&iso, z, &om, &so, poll_signals))?;
    let steps = SweepSteps::new(py, &r.steps);
    Ok((
        steps,
        Stats::from(&r.stats),
        SweepHistory::new(py, r.history),
    ))
}

/// Many runs of one isolator, interleaved: a list of (Trajectory, or Summary with
/// `summary=True`, Stats), each bit-for-bit as from `simulate` / `simulate_summary`. The
/// calling thread polls for Ctrl-C every 50 ms while the runs go on.
#[pyfunction]
pub(super) fn simulate_many(
    py: Python<'_>,
    iso: Isolator,
    excs: Vec<PyExcitation<'_>>,
    run: PyRun<'_>,
    summary: bool,
    parallel: PyParallel,
) -> PyResult<Vec<(Py<PyAny>, Stats)>> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let excs = excs
        .iter()
        .map(PyExcitation::core)
        .collect::<PyResult<Vec<_>>>()?;
    let opts = run.ode.core(false)?;
    let init = run.init();
    let keep = if summary {
        Keep::Summary {
            t_stat: run.t_stat,
            harmonic_cycles: run.harmonic_cycles,
        }
    } else {
        Keep::Trajectory
    };
    let (t_end, fs_out) = (run.t_end, run.fs_out);
    let PyParallel { threads, lanes } = parallel;
    let stop = AtomicBool::new(false);
    let check = || crate::poll::cancelled(&stop);
    let runs = py.detach(|| {
        std::thread::scope(|sc| {
            let h = std::thread::Builder::new()
                .spawn_scoped(sc, || {
                    ode::many::simulate_many(
                        &iso, excs, t_end, fs_out, keep, opts, init, threads, lanes, &check,
                    )
                })
                .map_err(|e| {
                    let detail = format!("could not start the thread that runs them: {e}");
                    QzsError::internal("simulate_many", detail)
                })?;
            while !h.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if poll_signals().is_err() {
                    stop.store(true, Ordering::Relaxed);
                }
            }
            let panicked = || QzsError::internal("simulate_many", "a worker thread panicked");
            h.join().unwrap_or_else(|_| Err(panicked()))
        })
    })?;
    runs.into_iter()
        .map(|(out, st)| {
            let d = match out {
                RunOutput::Trajectory(tr) => Py::new(py, Trajectory::new(py, tr))?.into_any(),
                RunOutput::Summary(s) => Py::new(py, Summary::from(&s))?.into_any(),
            };
            Ok((d, Stats::from(&st)))
        })
        .collect()
}
