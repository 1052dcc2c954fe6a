//! Monte Carlo campaigns of white-noise base excitation: each run generates its noise stream,
//! integrates the stick-slip isolator with the event-located integrator and accumulates the
//! Welch PSD and statistics of the absolute acceleration, all streaming in chunks of
//! [`CHUNK`] samples, so memory per run is O(nperseg + block), not O(duration). Runs are
//! independent and each is computed in one thread, so results do not depend on the thread
//! count or on how runs are grouped.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::noise::{NoiseSpec, NoiseStream};
use super::welch::Welch;
use crate::error::{QzsError, Result};
use crate::model::params::Isolator;
use crate::ode::{Excitation, InitialState, Integrator, Observer, Options, Segment};

/// Samples per integration chunk (the excitation is rebuilt every chunk).
pub const CHUNK: usize = 1 << 16;

/// One campaign's settings (everything but the run index).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Campaign {
    pub iso: Isolator,
    pub noise: NoiseSpec,
    /// Length of each run [s]; the run has round(duration fs) samples at t = k/fs.
    pub duration: f64,
    pub seed: u64,
    pub nperseg: usize,
    pub noverlap: usize,
    /// Samples with t < transient are integrated but not used for statistics [s].
    pub transient: f64,
    pub opts: Options,
}

/// Results of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStats {
    pub run: u64,
    /// Welch PSD of the absolute acceleration [(m/s^2)^2/Hz].
    pub psd: Vec<f64>,
    pub segments: usize,
    pub rms_acc: f64,
    pub mean_acc: f64,
    pub rms_u: f64,
    pub max_abs_u: f64,
    /// Fraction of the statistics window spent slipping (from the output samples).
    pub slip_fraction: f64,
    pub events: u64,
    pub accepted: u64,
    pub rejected: u64,
    /// False when the run was cancelled before its end (its statistics are then partial).
    pub completed: bool,
}

impl Campaign {
    pub fn validate(&self) -> Result<()> {
        self.iso.validate()?;
        self.noise.validate()?;
        self.opts.validate()?;
        let n = self.samples();
        if !(self.duration.is_finite() && self.duration > 0.0) || n < 2 {
            return Err(QzsError::InvalidParameter {
                name: "duration",
                value: self.duration,
                allowed: "duration * fs >= 2 samples [s]",
            });
        }
        if !(self.transient.is_finite() && self.transient >= 0.0 && self.transient < self.duration)
        {
            return Err(QzsError::InvalidParameter {
                name: "transient",
                value: self.transient,
                allowed: "0 <= transient < duration [s]",
            });
        }
        let n_stat = n - self.first_stat_sample();
        if self.nperseg > n_stat {
            return Err(QzsError::InvalidParameter {
                name: "nperseg",
                value: self.nperseg as f64,
                allowed: "nperseg <= (duration - transient) * fs samples",
            });
        }
        Welch::new(self.nperseg, self.noverlap, self.noise.fs).map(|_| ())
    }

    /// Number of samples of a run.
    pub fn samples(&self) -> usize {
        (self.duration * self.noise.fs).round() as usize
    }

    fn first_stat_sample(&self) -> usize {
        (self.transient * self.noise.fs).ceil() as usize
    }
}

/// Samples the dense output at t = j / fs and feeds the accumulators.
struct Sampler {
    fs: f64,
    /// Next local sample index of the current chunk, last one to take in it.
    next: usize,
    last: usize,
    /// Global index of local sample 0 of the current chunk.
    base: usize,
    first_stat: usize,
    welch: Welch,
    n: u64,
    s_u2: f64,
    max_u: f64,
    slipping: u64,
}

impl Observer for Sampler {
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        while self.next <= self.last {
            let t = self.next as f64 / self.fs;
            if t > seg.t1 * (1.0 + 1e-15) + 1e-300 {
                break;
            }
            if self.base + self.next >= self.first_stat {
                let s = seg.sample(t.min(seg.t1));
                self.welch.push(s.acc);
                self.n += 1;
                self.s_u2 += s.u * s.u;
                self.max_u = self.max_u.max(s.u.abs());
                self.slipping += s.slipping as u64;
            }
            self.next += 1;
        }
        Ok(())
    }
}

/// Runs one member of the campaign. `cancel` is polled every chunk (~13 s simulated at 5 kHz,
/// a few ms of wall time).
pub fn run(c: &Campaign, run: u64, cancel: &AtomicBool) -> Result<RunStats> {
    c.validate()?;
    let fs = c.noise.fs;
    let n = c.samples();
    let mut noise = NoiseStream::new(&c.noise, c.seed, run, None)?;
    let mut sampler = Sampler {
        fs,
        next: 0,
        last: 0,
        base: 0,
        first_stat: c.first_stat_sample(),
        welch: Welch::new(c.nperseg, c.noverlap, fs)?,
        n: 0,
        s_u2: 0.0,
        max_u: 0.0,
        slipping: 0,
    };
    let mut buf = vec![0.0; CHUNK.min(n) + 1];
    let mut it: Option<Integrator> = None;
    let mut start = 0usize; // global index of the chunk's first sample
    let mut completed = true;
    while start + 1 < n {
        if cancel.load(Ordering::Relaxed) {
            completed = false;
            break;
        }
        let end = (start + CHUNK).min(n - 1); // global index of the chunk's last sample
        let len = end - start + 1;
        if start == 0 {
            noise.fill(&mut buf[..len]);
        } else {
            // first sample of this chunk = last sample of the previous one
            let prev_last = buf[CHUNK];
            buf[0] = prev_last;
            noise.fill(&mut buf[1..len]);
        }
        let exc = Excitation::sampled(buf[..len].to_vec(), fs)?;
        match it.as_mut() {
            None => {
                it = Some(Integrator::new(
                    &c.iso,
                    exc,
                    c.opts,
                    InitialState::default(),
                )?)
            }
            Some(i) => i.restart_clock(exc),
        }
        sampler.base = start;
        sampler.next = if start == 0 { 0 } else { 1 };
        sampler.last = len - 1;
        let integ = it.as_mut().ok_or(QzsError::NoConvergence {
            what: "Monte Carlo run",
            detail: "integrator missing".into(),
        })?;
        let t_end = (len - 1) as f64 / fs;
        integ.advance(t_end, &mut sampler).map_err(|e| match e {
            QzsError::Integration { t, h, detail } => QzsError::Integration {
                t: t + start as f64 / fs,
                h,
                detail: format!("run {run} of seed {}: {detail}", c.seed),
            },
            other => other,
        })?;
        start = end;
    }
    let stats = it.as_ref().map(|i| *i.stats()).unwrap_or_default();
    let (_, mean_acc, rms_acc) = sampler.welch.moments();
    let nn = sampler.n.max(1) as f64;
    Ok(RunStats {
        run,
        psd: sampler.welch.psd(),
        segments: sampler.welch.segments(),
        rms_acc,
        mean_acc,
        rms_u: (sampler.s_u2 / nn).sqrt(),
        max_abs_u: sampler.max_u,
        slip_fraction: sampler.slipping as f64 / nn,
        events: stats.events(),
        accepted: stats.accepted,
        rejected: stats.rejected,
        completed,
    })
}

/// Runs `start..stop` on `threads` threads (0: all cores), results in run order.
pub fn run_chunk(
    c: &Campaign,
    start: u64,
    stop: u64,
    threads: usize,
    cancel: &AtomicBool,
) -> Result<Vec<RunStats>> {
    c.validate()?;
    if stop < start {
        return Err(QzsError::InvalidParameter {
            name: "stop",
            value: stop as f64,
            allowed: "stop >= start",
        });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| QzsError::NoConvergence {
            what: "thread pool",
            detail: e.to_string(),
        })?;
    pool.install(|| {
        (start..stop)
            .into_par_iter()
            .map(|r| run(c, r, cancel))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn campaign(iso: Isolator, duration: f64) -> Campaign {
        Campaign {
            iso,
            noise: NoiseSpec {
                s0: 9.81 * 9.81 * 0.1,
                f_lo: 1.0,
                f_hi: 500.0,
                fs: 5000.0,
            },
            duration,
            seed: 3,
            nperseg: 4096,
            noverlap: 2048,
            transient: 0.0,
            opts: Options::default(),
        }
    }

    #[test]
    fn streamed_run_equals_whole_record_simulation() {
        // The chunked run must reproduce one integration over the whole record (2.5 chunks).
        let c = campaign(Isolator::paper(), 33.0);
        let never = AtomicBool::new(false);
        let r = run(&c, 1, &never).unwrap();
        let acc = super::super::noise::generate(&c.noise, c.seed, 1, c.samples(), None).unwrap();
        let exc = Excitation::sampled(acc, 5000.0).unwrap();
        let t_end = (c.samples() - 1) as f64 / 5000.0;
        let (traj, stats) = crate::ode::simulate(
            &c.iso,
            exc,
            t_end,
            Some(5000.0),
            c.opts,
            InitialState::default(),
        )
        .unwrap();
        let mut w = Welch::new(4096, 2048, 5000.0).unwrap();
        w.extend(&traj.acc);
        let p = w.psd();
        let pmax = p.iter().cloned().fold(0.0, f64::max);
        // Restarting the clock changes step sequences slightly (rounding of t), so agreement
        // is to the integration tolerance, not bitwise.
        for (a, b) in r.psd.iter().zip(&p) {
            assert!((a - b).abs() <= 1e-5 * pmax, "{a} {b}");
        }
        assert_eq!(traj.acc.len(), c.samples());
        let rel = (r.events as f64 - stats.events() as f64).abs() / stats.events().max(1) as f64;
        assert!(rel < 0.01, "events {} vs {}", r.events, stats.events());
        assert!(r.completed && r.segments == w.segments());
    }

    #[test]
    fn independent_of_thread_count() {
        let c = campaign(Isolator::paper(), 2.0);
        let never = AtomicBool::new(false);
        let a = run_chunk(&c, 0, 4, 1, &never).unwrap();
        let b = run_chunk(&c, 0, 4, 2, &never).unwrap();
        let single: Vec<RunStats> = (0..4).map(|r| run(&c, r, &never).unwrap()).collect();
        assert_eq!(a, b);
        assert_eq!(a, single);
    }

    #[test]
    fn cancel_stops_early() {
        let c = campaign(Isolator::paper(), 100.0);
        let stop = AtomicBool::new(true);
        let r = run(&c, 0, &stop).unwrap();
        assert!(!r.completed);
    }
}
