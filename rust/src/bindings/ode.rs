//! Bindings of the time integration: simulate (samples or summary) and the stepped-sine sweep.
//! Thin wrappers: arguments in, `py.detach(|| core)`, dicts of numpy arrays out.

use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{isolator, poll_signals, slice, to_pyerr, Params, POLL};
use crate::error::QzsError;
use crate::ode::{
    self, Excitation, InitialState, Integrator, Method, Mode, Options, Stats, SweepOptions,
};

fn excitation(
    kind: &str,
    z: f64,
    omega: f64,
    acc: Option<PyReadonlyArray1<'_, f64>>,
    fs: f64,
) -> PyResult<Excitation> {
    match kind {
        "harmonic" => Excitation::harmonic(z, omega).map_err(to_pyerr),
        "sampled" => {
            let acc =
                acc.ok_or_else(|| PyValueError::new_err("acc is required for a sampled base"))?;
            let a = slice(&acc, "acc")?.to_vec();
            Excitation::sampled(a, fs).map_err(to_pyerr)
        }
        other => Err(PyValueError::new_err(format!(
            "kind = {other:?} is invalid: allowed values are \"harmonic\", \"sampled\""
        ))),
    }
}

fn options(
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: u64,
    log: bool,
    method: &str,
) -> PyResult<Options> {
    let method = match method {
        "auto" => Method::Auto,
        "dopri5" => Method::Dopri5,
        "dop853" => Method::Dop853,
        other => {
            return Err(PyValueError::new_err(format!(
                "method = {other:?} is invalid: allowed values are 'auto', 'dopri5', 'dop853'"
            )))
        }
    };
    let o = Options {
        rtol,
        atol,
        max_step,
        max_steps,
        log_events: log,
        method,
        ..Options::default()
    };
    o.validate().map_err(to_pyerr)?;
    Ok(o)
}

fn stats_dict<'py>(py: Python<'py>, s: &Stats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("accepted", s.accepted)?;
    d.set_item("rejected", s.rejected)?;
    d.set_item("rhs_evals", s.rhs_evals)?;
    d.set_item("stick_to_slip", s.stick_to_slip)?;
    d.set_item("slip_to_stick", s.slip_to_stick)?;
    d.set_item("kept", s.kept)?;
    d.set_item("events", s.events())?;
    d.set_item("breaks", s.breaks)?;
    d.set_item("slip_time", s.slip_time)?;
    d.set_item("high_order", s.high_order)?;
    d.set_item("handed", s.handed)?;
    Ok(d)
}

fn summary_dict<'py>(py: Python<'py>, s: &ode::Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n", s.n)?;
    d.set_item("mean_acc", s.mean_acc)?;
    d.set_item("rms_acc", s.rms_acc)?;
    d.set_item("mean_u", s.mean_u)?;
    d.set_item("rms_u", s.rms_u)?;
    d.set_item("max_abs_x", s.max_abs_x)?;
    d.set_item("max_abs_u", s.max_abs_u)?;
    d.set_item("max_abs_force", s.max_abs_force)?;
    d.set_item("x1", s.x1)?;
    d.set_item("u1", s.u1)?;
    d.set_item("slip_fraction", s.slip_fraction)?;
    d.set_item("work_in", s.work_in)?;
    d.set_item("dissipated_viscous", s.dissipated_viscous)?;
    d.set_item("dissipated_friction", s.dissipated_friction)?;
    d.set_item("energy_start", s.energy_start)?;
    d.set_item("energy_end", s.energy_end)?;
    d.set_item("drift", s.drift)?;
    d.set_item("drift_time", s.drift_time)?;
    d.set_item("mean_x", s.mean_x)?;
    d.set_item("static_work", s.static_work)?;
    Ok(d)
}

fn trajectory_dict(py: Python<'_>, tr: ode::Trajectory) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", tr.t.into_pyarray(py))?;
    d.set_item("x", tr.x.into_pyarray(py))?;
    d.set_item("u", tr.u.into_pyarray(py))?;
    d.set_item("v", tr.v.into_pyarray(py))?;
    d.set_item("w", tr.w.into_pyarray(py))?;
    d.set_item("force", tr.force.into_pyarray(py))?;
    d.set_item("acc", tr.acc.into_pyarray(py))?;
    d.set_item("slipping", tr.slipping.into_pyarray(py))?;
    Ok(d)
}

fn mode_code(m: Mode) -> i8 {
    match m {
        Mode::Stick => 0,
        Mode::SlipPos => 1,
        Mode::SlipNeg => -1,
    }
}

/// Samples at fs_out from the dense output; returns (arrays, stats, events).
#[pyfunction]
#[pyo3(signature = (params, kind, z, omega, acc, fs, t_end, fs_out, rtol, atol, max_step, max_steps, u0, v0, w0, log_events, method="auto"))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    params: Params,
    kind: &str,
    z: f64,
    omega: f64,
    acc: Option<PyReadonlyArray1<'py, f64>>,
    fs: f64,
    t_end: f64,
    fs_out: Option<f64>,
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: u64,
    u0: f64,
    v0: f64,
    w0: f64,
    log_events: bool,
    method: &str,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let iso = isolator(params)?;
    let exc = excitation(kind, z, omega, acc, fs)?;
    let opts = options(rtol, atol, max_step, max_steps, log_events, method)?;
    let init = InitialState {
        u: u0,
        v: v0,
        w: w0,
    };
    let fs_o = fs_out.unwrap_or_else(|| ode::default_fs_out(&exc));
    let res = py.detach(move || -> Result<_, QzsError> {
        let mut it = Integrator::new(&iso, exc, opts, init)?;
        ode::check_run(it.excitation(), t_end, fs_o)?;
        let mut rec = ode::Recorder::new(fs_o, t_end);
        {
            let mut polled = ode::Polled::new(&mut rec, POLL, poll_signals);
            it.advance(t_end, &mut polled)?;
        }
        Ok((rec.traj, *it.stats(), it.events().to_vec()))
    });
    let (tr, st, ev) = res.map_err(to_pyerr)?;
    let d = trajectory_dict(py, tr)?;
    let e = PyDict::new(py);
    e.set_item(
        "t",
        ev.iter().map(|r| r.t).collect::<Vec<_>>().into_pyarray(py),
    )?;
    e.set_item(
        "u",
        ev.iter().map(|r| r.u).collect::<Vec<_>>().into_pyarray(py),
    )?;
    e.set_item(
        "v",
        ev.iter().map(|r| r.v).collect::<Vec<_>>().into_pyarray(py),
    )?;
    e.set_item(
        "from_mode",
        ev.iter()
            .map(|r| mode_code(r.from))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    e.set_item(
        "to_mode",
        ev.iter()
            .map(|r| mode_code(r.to))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    Ok((d, stats_dict(py, &st)?, e))
}

/// Running statistics only (no history).
#[pyfunction]
#[pyo3(signature = (params, kind, z, omega, acc, fs, t_end, fs_out, t_stat, harmonic_cycles, rtol, atol, max_step, max_steps, u0, v0, w0, method="auto"))]
#[allow(clippy::too_many_arguments)]
fn simulate_summary<'py>(
    py: Python<'py>,
    params: Params,
    kind: &str,
    z: f64,
    omega: f64,
    acc: Option<PyReadonlyArray1<'py, f64>>,
    fs: f64,
    t_end: f64,
    fs_out: Option<f64>,
    t_stat: f64,
    harmonic_cycles: f64,
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: u64,
    u0: f64,
    v0: f64,
    w0: f64,
    method: &str,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let iso = isolator(params)?;
    let exc = excitation(kind, z, omega, acc, fs)?;
    let opts = options(rtol, atol, max_step, max_steps, false, method)?;
    let init = InitialState {
        u: u0,
        v: v0,
        w: w0,
    };
    let (s, st) = py
        .detach(move || {
            ode::simulate_summary_polled(
                &iso,
                exc,
                t_end,
                fs_out,
                t_stat,
                harmonic_cycles,
                opts,
                init,
                poll_signals,
            )
        })
        .map_err(to_pyerr)?;
    Ok((summary_dict(py, &s)?, stats_dict(py, &st)?))
}

/// Stepped-sine sweep; polls for Ctrl-C once per frequency step.
#[pyfunction]
#[pyo3(signature = (params, z, omegas, settle_cycles, record_cycles, samples_per_cycle, until_converged, conv_tol, max_cycles, history_per_cycle, rtol, atol, max_step, max_steps, method="auto"))]
#[allow(clippy::too_many_arguments)]
fn stepped_sine<'py>(
    py: Python<'py>,
    params: Params,
    z: f64,
    omegas: PyReadonlyArray1<'py, f64>,
    settle_cycles: u32,
    record_cycles: u32,
    samples_per_cycle: u32,
    until_converged: bool,
    conv_tol: f64,
    max_cycles: u32,
    history_per_cycle: u32,
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: u64,
    method: &str,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let iso = isolator(params)?;
    let om = slice(&omegas, "omegas")?.to_vec();
    let so = SweepOptions {
        settle_cycles,
        record_cycles,
        samples_per_cycle,
        until_converged,
        conv_tol,
        max_cycles,
        history_per_cycle,
        ode: options(rtol, atol, max_step, max_steps, false, method)?,
    };
    let r = py
        .detach(move || ode::stepped_sine(&iso, z, &om, &so, poll_signals))
        .map_err(to_pyerr)?;
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&ode::SweepStep) -> f64| r.steps.iter().map(f).collect::<Vec<f64>>();
    d.set_item("omega", col(&|s| s.omega).into_pyarray(py))?;
    d.set_item("x_max", col(&|s| s.x_max).into_pyarray(py))?;
    d.set_item("u_max", col(&|s| s.u_max).into_pyarray(py))?;
    d.set_item("x1", col(&|s| s.x1).into_pyarray(py))?;
    d.set_item("u1", col(&|s| s.u1).into_pyarray(py))?;
    d.set_item("x_half_pp", col(&|s| s.x_half_pp).into_pyarray(py))?;
    d.set_item("x_mean", col(&|s| s.x_mean).into_pyarray(py))?;
    d.set_item(
        "drift_per_cycle",
        col(&|s| s.drift_per_cycle).into_pyarray(py),
    )?;
    d.set_item("cycles", col(&|s| s.cycles as f64).into_pyarray(py))?;
    d.set_item("events", col(&|s| s.events as f64).into_pyarray(py))?;
    d.set_item(
        "slipped",
        r.steps
            .iter()
            .map(|s| s.slipped)
            .collect::<Vec<bool>>()
            .into_pyarray(py),
    )?;
    let h = PyDict::new(py);
    let hist = r.history;
    h.set_item("t", hist.t.into_pyarray(py))?;
    h.set_item("omega", hist.omega.into_pyarray(py))?;
    h.set_item("u", hist.u.into_pyarray(py))?;
    h.set_item("x", hist.x.into_pyarray(py))?;
    h.set_item("w", hist.w.into_pyarray(py))?;
    h.set_item("force", hist.force.into_pyarray(py))?;
    Ok((d, stats_dict(py, &r.stats)?, h))
}

/// Many runs of one isolator, interleaved (`lanes` per thread, `threads` threads): a list of
/// (trajectory or summary dict, stats dict), each bit-for-bit as from `simulate` /
/// `simulate_summary`. The calling thread polls for Ctrl-C every 50 ms while the runs go on.
#[pyfunction]
#[pyo3(signature = (params, kinds, zs, omegas, accs, fss, t_end, fs_out, summary, t_stat, harmonic_cycles, rtol, atol, max_step, max_steps, u0, v0, w0, threads, lanes, method="auto"))]
#[allow(clippy::too_many_arguments)]
fn simulate_many<'py>(
    py: Python<'py>,
    params: Params,
    kinds: Vec<String>,
    zs: Vec<f64>,
    omegas: Vec<f64>,
    accs: Vec<Option<PyReadonlyArray1<'py, f64>>>,
    fss: Vec<f64>,
    t_end: f64,
    fs_out: Option<f64>,
    summary: bool,
    t_stat: f64,
    harmonic_cycles: f64,
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps: u64,
    u0: f64,
    v0: f64,
    w0: f64,
    threads: usize,
    lanes: usize,
    method: &str,
) -> PyResult<Vec<(Bound<'py, PyDict>, Bound<'py, PyDict>)>> {
    use crate::ode::many::{Keep, RunOutput};
    use std::sync::atomic::{AtomicBool, Ordering};
    let n = kinds.len();
    if zs.len() != n || omegas.len() != n || accs.len() != n || fss.len() != n {
        return Err(PyValueError::new_err(
            "kinds, zs, omegas, accs and fss must have the same length",
        ));
    }
    let iso = isolator(params)?;
    let mut excs = Vec::with_capacity(n);
    for (i, acc) in accs.into_iter().enumerate() {
        excs.push(excitation(&kinds[i], zs[i], omegas[i], acc, fss[i])?);
    }
    let opts = options(rtol, atol, max_step, max_steps, false, method)?;
    let init = InitialState {
        u: u0,
        v: v0,
        w: w0,
    };
    let keep = if summary {
        Keep::Summary {
            t_stat,
            harmonic_cycles,
        }
    } else {
        Keep::Trajectory
    };
    let stop = AtomicBool::new(false);
    let check = || {
        if stop.load(Ordering::Relaxed) {
            Err(QzsError::Interrupted)
        } else {
            Ok(())
        }
    };
    let res = py.detach(|| {
        std::thread::scope(|sc| {
            let h = sc.spawn(|| {
                ode::many::simulate_many(
                    &iso, excs, t_end, fs_out, keep, opts, init, threads, lanes, &check,
                )
            });
            while !h.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if poll_signals().is_err() {
                    stop.store(true, Ordering::Relaxed);
                }
            }
            h.join().unwrap_or_else(|_| {
                Err(QzsError::NoConvergence {
                    what: "simulate_many",
                    detail: "a worker thread panicked".into(),
                })
            })
        })
    });
    let runs = res.map_err(to_pyerr)?;
    runs.into_iter()
        .map(|(out, st)| {
            let d = match out {
                RunOutput::Trajectory(tr) => trajectory_dict(py, tr)?,
                RunOutput::Summary(s) => summary_dict(py, &s)?,
            };
            Ok((d, stats_dict(py, &st)?))
        })
        .collect()
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_summary, m)?)?;
    m.add_function(wrap_pyfunction!(stepped_sine, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    Ok(())
}
