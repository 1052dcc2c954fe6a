//! Many independent runs of one isolator, interleaved: each thread keeps up to K runs in
//! flight and computes their Dormand-Prince steps together ([`compute_lanes`]), which hides
//! the latency of one run's sequential stages. Every run takes exactly the steps it takes
//! alone, so each result is bit-for-bit that of [`super::simulate`] /
//! [`super::simulate_summary`] for the same excitation, whatever the lane and thread counts.

use rayon::prelude::*;

use super::dopri::EMPTY;
use super::driver::{compute_lanes, Attempt, InitialState, Integrator, Observer, Options, Polled};
use super::output::{Recorder, Summary, SummaryObserver, Trajectory};
use super::{check_run, default_fs_out, Excitation, Segment, Stats};
use crate::error::{QzsError, Result};
use crate::model::params::Isolator;

/// What a run of [`simulate_many`] keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Keep {
    /// The sampled trajectory (as [`super::simulate`]).
    Trajectory,
    /// Running statistics only (as [`super::simulate_summary`]): statistics window start
    /// t_stat [s] and the number of final periods for the first harmonic.
    Summary { t_stat: f64, harmonic_cycles: f64 },
}

/// The result of one run of [`simulate_many`].
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutput {
    Trajectory(Trajectory),
    Summary(Summary),
}

// Boxing the summary would put a pointer chase in every segment call; a few hundred bytes per
// run do not matter.
#[allow(clippy::large_enum_variant)]
enum Obs {
    Rec(Recorder),
    Sum(SummaryObserver),
}

impl Observer for Obs {
    #[inline]
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        match self {
            Obs::Rec(r) => r.segment(seg),
            Obs::Sum(s) => s.segment(seg),
        }
    }
}

/// Advances every (integrator, observer) pair of `runs` (at most K; all of the same model and
/// tolerances) to `t_stop`, computing their steps together. `check` is called about every
/// 0.2 s of wall time; its error stops all runs. An integration error is returned with the
/// index of its run.
pub fn advance_lanes<const K: usize, O: Observer>(
    runs: &mut [(Integrator, O)],
    t_stop: f64,
    check: &(dyn Fn() -> Result<()> + Sync),
) -> std::result::Result<(), (usize, QzsError)> {
    let n = runs.len();
    if n == 0 {
        return Ok(());
    }
    if n > K {
        let e = QzsError::InvalidParameter {
            name: "runs",
            value: n as f64,
            allowed: "at most K runs per call of advance_lanes",
        };
        return Err((0, e));
    }
    let model = *runs[0].0.model();
    let opts = *runs[0].0.options();
    for (i, (it, _)) in runs.iter().enumerate() {
        if it.model().iso != model.iso || it.options() != &opts {
            let e = QzsError::InvalidParameter {
                name: "runs",
                value: i as f64,
                allowed: "runs of one isolator with the same tolerances",
            };
            return Err((i, e));
        }
    }
    let mut stops = [0.0; K];
    for (l, (it, obs)) in runs.iter_mut().enumerate() {
        if it.uses_dop853() {
            // DOP853 steps are taken one run at a time (harmonic bases: no sample grid to
            // share), with the same check.
            let mut p = Polled::new(obs, crate::poll::INTERVAL, check);
            it.advance(t_stop, &mut p).map_err(|e| (l, e))?;
            stops[l] = f64::NEG_INFINITY;
        } else {
            stops[l] = it.start(t_stop).map_err(|e| (l, e))?;
        }
    }
    let mut att = [Attempt::default(); K];
    let mut active = [false; K];
    let mut out = [EMPTY; K];
    // The project's rate-limited check (read the clock only every 1024 batches).
    let mut call = || check();
    let mut poll = crate::poll::Poll::new(crate::poll::INTERVAL, &mut call);
    let mut count: u32 = 0;
    loop {
        let mut any = false;
        for (l, (it, _)) in runs.iter_mut().enumerate() {
            active[l] = it.begin(stops[l], &mut att[l]).map_err(|e| (l, e))?;
            any |= active[l];
        }
        if !any {
            return Ok(());
        }
        compute_lanes(&model, opts.rtol, opts.atol, &att, &mut out);
        for (l, (it, obs)) in runs.iter_mut().enumerate() {
            if active[l] {
                it.finish(&att[l], &out[l], obs).map_err(|e| (l, e))?;
            }
        }
        count = count.wrapping_add(1);
        if count & 0x3FF == 0 {
            poll.tick().map_err(|e| (0, e))?;
        }
    }
}

/// The `lanes` argument of [`simulate_many`] and of the Monte Carlo chunks: 1, 2, 4 or 8.
pub fn check_lanes(lanes: usize) -> Result<()> {
    crate::error::check(
        "lanes",
        lanes as f64,
        [1, 2, 4, 8].contains(&lanes),
        "1, 2, 4 or 8 runs interleaved per thread",
    )
}

/// How `runs` runs are spread over `threads` threads with at most `lanes` (1, 2, 4 or 8)
/// interleaved per thread: `(group, k)`, at most `group` runs in flight per thread, computed as
/// `k` lanes (the power of two >= group; spare lanes idle). `group` is `lanes` unless there are
/// too few runs to give every thread that many: then ceil(runs / threads), so that 4 runs on 2
/// threads go 2 and 2 rather than all 4 to one thread. Each run's result does not depend on
/// it (bit for bit).
pub fn lane_plan(lanes: usize, runs: usize, threads: usize) -> (usize, usize) {
    let group = lanes.min(runs.div_ceil(threads.max(1))).max(1);
    (group, group.next_power_of_two())
}

/// Integrates the isolator from `init` to `t_end` under each excitation of `excs`, `lanes` runs
/// interleaved per thread (1, 2, 4 or 8) on `threads` threads (0: all cores); `fs_out` as for
/// [`super::simulate`] (None: each excitation's default). Results in the order of `excs`.
/// `check` is polled about every 0.2 s by every thread (an error from it stops the runs).
#[allow(clippy::too_many_arguments)]
pub fn simulate_many(
    iso: &Isolator,
    excs: Vec<Excitation>,
    t_end: f64,
    fs_out: Option<f64>,
    keep: Keep,
    opts: Options,
    init: InitialState,
    threads: usize,
    lanes: usize,
    check: &(dyn Fn() -> Result<()> + Sync),
) -> Result<Vec<(RunOutput, Stats)>> {
    check_lanes(lanes)?;
    if let Keep::Summary {
        t_stat,
        harmonic_cycles,
    } = keep
    {
        super::check_summary(t_end, t_stat, harmonic_cycles)?;
    }
    let mut runs = Vec::with_capacity(excs.len());
    for exc in excs {
        let fs = fs_out.unwrap_or_else(|| default_fs_out(&exc));
        check_run(&exc, t_end, fs)?;
        let obs = match keep {
            Keep::Trajectory => Obs::Rec(Recorder::new(fs, t_end)),
            Keep::Summary {
                t_stat,
                harmonic_cycles,
            } => Obs::Sum(SummaryObserver::new(
                &exc,
                fs,
                t_stat,
                t_end,
                harmonic_cycles,
            )),
        };
        runs.push((Integrator::new(iso, exc, opts, init)?, obs));
    }
    let pool = crate::thread_pool(threads)?;
    let (group_len, k) = lane_plan(lanes, runs.len(), pool.current_num_threads());
    pool.install(|| {
        runs.par_chunks_mut(group_len)
            .enumerate()
            .try_for_each(|(g, group)| {
                let r = match k {
                    1 => advance_lanes::<1, Obs>(group, t_end, check),
                    2 => advance_lanes::<2, Obs>(group, t_end, check),
                    4 => advance_lanes::<4, Obs>(group, t_end, check),
                    _ => advance_lanes::<8, Obs>(group, t_end, check),
                };
                r.map_err(|(l, e)| match e {
                    QzsError::Integration { t, h, detail } => QzsError::Integration {
                        t,
                        h,
                        detail: format!("run {}: {detail}", g * group_len + l),
                    },
                    other => other,
                })
            })
    })?;
    Ok(runs
        .into_iter()
        .map(|(it, obs)| {
            let st = *it.stats();
            let out = match obs {
                Obs::Rec(r) => RunOutput::Trajectory(r.traj),
                Obs::Sum(s) => RunOutput::Summary(s.finish()),
            };
            (out, st)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::super::{simulate, simulate_summary};
    use super::*;
    use crate::random::noise::{generate, NoiseSpec};

    #[test]
    fn few_runs_are_spread_over_the_threads() {
        // (lanes, runs, threads) -> (runs in flight per thread, lanes computed)
        for (args, want) in [
            ((4, 16, 2), (4, 4)),
            ((4, 8, 2), (4, 4)),
            ((4, 6, 2), (3, 4)),
            ((4, 4, 2), (2, 2)),
            ((4, 3, 2), (2, 2)),
            ((4, 1, 2), (1, 1)),
            ((8, 9, 2), (5, 8)),
            ((1, 16, 2), (1, 1)),
            ((4, 4, 1), (4, 4)),
            ((4, 0, 2), (1, 1)),
        ] {
            assert_eq!(lane_plan(args.0, args.1, args.2), want, "{args:?}");
        }
    }

    #[test]
    fn interleaved_runs_are_bit_for_bit_the_runs_alone() {
        // Five sampled records (not a multiple of the lane count) and a harmonic one, with and
        // without friction: every lane and thread count reproduces simulate / simulate_summary.
        let spec = NoiseSpec {
            s0: 0.1 * 9.81 * 9.81,
            f_lo: 1.0,
            f_hi: 500.0,
            fs: 5000.0,
        };
        let mut excs: Vec<Excitation> = (0..5)
            .map(|i| Excitation::sampled(generate(&spec, 9, i, 10_001, None).unwrap(), 5000.0))
            .collect::<Result<_>>()
            .unwrap();
        excs.push(Excitation::harmonic(0.055 * 0.1, 20.0).unwrap());
        let never = || Ok(());
        for iso in [
            Isolator::paper(),
            Isolator {
                slip_force: f64::INFINITY,
                ..Isolator::paper()
            },
        ] {
            let opts = Options::default();
            let init = InitialState::default();
            let alone: Vec<(Trajectory, Stats)> = excs
                .iter()
                .map(|e| simulate(&iso, e.clone(), 2.0, None, opts, init).unwrap())
                .collect();
            let sums: Vec<(Summary, Stats)> = excs
                .iter()
                .map(|e| {
                    simulate_summary(&iso, e.clone(), 2.0, None, 0.5, 3.0, opts, init, never)
                        .unwrap()
                })
                .collect();
            if iso.has_friction() {
                assert!(alone[..5].iter().all(|(_, s)| s.events() > 0), "no slip");
            }
            for (lanes, threads) in [(1, 1), (2, 2), (4, 1), (4, 2), (8, 1)] {
                let many = |keep| {
                    let e = excs.clone();
                    simulate_many(&iso, e, 2.0, None, keep, opts, init, threads, lanes, &never)
                        .unwrap()
                };
                let got = many(Keep::Trajectory);
                for ((out, st), (tr, st0)) in got.iter().zip(&alone) {
                    assert_eq!(out, &RunOutput::Trajectory(tr.clone()), "lanes {lanes}");
                    assert_eq!(st, st0);
                }
                let keep = Keep::Summary {
                    t_stat: 0.5,
                    harmonic_cycles: 3.0,
                };
                let got = many(keep);
                // Debug text compares bit patterns, NaN included (no first harmonic of a
                // sampled base).
                for ((out, _), (s, _)) in got.iter().zip(&sums) {
                    let want = RunOutput::Summary(*s);
                    assert_eq!(format!("{out:?}"), format!("{want:?}"), "lanes {lanes}");
                }
            }
        }
        // Errors name the run; a failing check stops everything.
        let fails = |excs, t_end, fs, lanes, check: &(dyn Fn() -> Result<()> + Sync)| {
            let (opts, init) = (Options::default(), InitialState::default());
            let (iso, keep) = (Isolator::paper(), Keep::Trajectory);
            simulate_many(&iso, excs, t_end, fs, keep, opts, init, 1, lanes, check).unwrap_err()
        };
        let e = fails(excs.clone(), 2.0, None, 3, &never);
        assert!(e.to_string().contains("lanes"), "{e}");
        let long: Vec<Excitation> = (0..2)
            .map(|i| Excitation::sampled(generate(&spec, 9, i, 2_000_001, None).unwrap(), 5000.0))
            .collect::<Result<_>>()
            .unwrap();
        let t0 = std::time::Instant::now();
        let stop = || Err(QzsError::Interrupted);
        let e = fails(long, 400.0, Some(10.0), 2, &stop);
        assert!(matches!(e, QzsError::Interrupted), "{e}");
        assert!(t0.elapsed().as_secs_f64() < 5.0);
    }
}
