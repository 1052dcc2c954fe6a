//! Event-located stick-slip time integration (paper sections 3 and 5).
//!
//! Relative coordinates u = x - z: `m u'' + c u' + F = -m z''`, absolute acceleration
//! `x'' = -(c u' + F)/m`. Modes stick (w constant, F = g(u - w)) and slip+/slip- (|F| =
//! slip_force, spring deflection frozen, w' = u'). Switches (errata item 13 of the docs): stick -> slip when
//! |g(u - w)| reaches slip_force, located on g itself; slip -> stick when u' changes sign and the
//! stick force stays inside the friction cone. Dormand-Prince 5(4) with FSAL, dense output and
//! a PI controller ([`dopri`], [`controller`], [`tableau`]); every sign change of an event
//! function inside a step is found on the dense output ([`events`]); the restart puts the state
//! exactly on the switching manifold ([`driver`]).

pub mod controller;
pub mod dop853;
pub mod dopri;
pub mod driver;
pub mod events;
pub mod excitation;
pub mod many;
pub mod model;
pub mod output;
pub mod sweep;
pub mod tableau;
pub mod tableau8;

pub use driver::{
    compute_lanes, Attempt, EventRecord, InitialState, Integrator, Method, Observer, Options,
    Polled, Segment, Stats,
};
pub use excitation::Excitation;
pub use model::Mode;
pub use output::{Recorder, Summary, SummaryObserver, Trajectory};
pub use sweep::{stepped_sine, SweepHistory, SweepOptions, SweepResult, SweepStep};

use crate::error::{invalid, positive, Result};
use crate::model::params::Isolator;

/// Default output rate: the excitation's sample rate, or 64 points per period (harmonic).
pub fn default_fs_out(exc: &Excitation) -> f64 {
    match exc {
        Excitation::Harmonic { omega, .. } => 64.0 * omega / (2.0 * std::f64::consts::PI),
        Excitation::Sampled(s) => s.fs(),
    }
}

/// Validates t_end against the excitation and the output rate.
pub fn check_run(exc: &Excitation, t_end: f64, fs_out: f64) -> Result<()> {
    if !(t_end.is_finite() && t_end > 0.0 && t_end <= exc.t_max() * (1.0 + 1e-12)) {
        return invalid(
            "t_end",
            t_end,
            "0 < t_end <= duration of the excitation [s]",
        );
    }
    positive("fs_out", fs_out, "0 < fs_out < inf [Hz]")?;
    if t_end * fs_out > 1e9 {
        return invalid(
            "fs_out",
            fs_out,
            "t_end * fs_out <= 1e9 samples (fs_out defaults to the excitation's sample rate or 64 \
             points per period: pass a lower fs_out, or summary=True for long runs)",
        );
    }
    Ok(())
}

/// Validates the statistics window start and the first-harmonic cycle count of a summary.
pub fn check_summary(t_end: f64, t_stat: f64, harmonic_cycles: f64) -> Result<()> {
    if !(t_stat.is_finite() && t_stat >= 0.0 && t_stat <= t_end) {
        return invalid("t_stat", t_stat, "0 <= t_stat <= t_end [s]");
    }
    positive(
        "harmonic_cycles",
        harmonic_cycles,
        "0 < harmonic_cycles < inf",
    )?;
    Ok(())
}

/// Integrates from `init` (stuck) to `t_end`, sampling at `fs_out` (None: [`default_fs_out`]).
pub fn simulate(
    iso: &Isolator,
    exc: Excitation,
    t_end: f64,
    fs_out: Option<f64>,
    opts: Options,
    init: InitialState,
) -> Result<(Trajectory, Stats)> {
    let fs = fs_out.unwrap_or_else(|| default_fs_out(&exc));
    check_run(&exc, t_end, fs)?;
    let mut it = Integrator::new(iso, exc, opts, init)?;
    let mut rec = Recorder::new(fs, t_end);
    it.advance(t_end, &mut rec)?;
    Ok((rec.traj, *it.stats()))
}

/// Like [`simulate`] but keeps only running statistics: samples at `fs` in [t_stat, t_end],
/// first harmonic over the last `harmonic_cycles` periods (harmonic input), exact energy
/// integrals. Stores no history. Calls `check` every ~0.2 s of wall time (an error from it, e.g.
/// [`QzsError::Interrupted`], stops the run).
#[allow(clippy::too_many_arguments)]
pub fn simulate_summary<F: FnMut() -> Result<()>>(
    iso: &Isolator,
    exc: Excitation,
    t_end: f64,
    fs: Option<f64>,
    t_stat: f64,
    harmonic_cycles: f64,
    opts: Options,
    init: InitialState,
    mut check: F,
) -> Result<(Summary, Stats)> {
    let fs = fs.unwrap_or_else(|| default_fs_out(&exc));
    check_run(&exc, t_end, fs)?;
    check_summary(t_end, t_stat, harmonic_cycles)?;
    let mut obs = SummaryObserver::new(&exc, fs, t_stat, t_end, harmonic_cycles);
    let mut it = Integrator::new(iso, exc, opts, init)?;
    {
        let mut polled = Polled::new(&mut obs, std::time::Duration::from_millis(200), &mut check);
        it.advance(t_end, &mut polled)?;
    }
    Ok((obs.finish(), *it.stats()))
}

#[cfg(test)]
mod tests;
