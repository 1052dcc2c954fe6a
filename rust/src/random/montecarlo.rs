//! Monte Carlo campaigns of white-noise base excitation: each run generates its noise stream,
//! integrates the stick-slip isolator with the event-located integrator and accumulates the
//! Welch PSD and statistics of the absolute acceleration, all streaming in chunks of
//! [`CHUNK`] samples, so memory per run is O(nperseg + block), not O(duration). Runs are
//! independent and each is computed in one thread, so results do not depend on the thread
//! count or on how runs are grouped.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::noise::{NoiseSpec, NoiseStream};
use super::welch::Welch;
use crate::error::{invalid, QzsError, Result};
use crate::model::params::Isolator;
use crate::ode::dopri::{StepResult, EMPTY};
use crate::ode::model::{Mode, Model};
use crate::ode::{
    compute_lanes, Attempt, Excitation, InitialState, Integrator, Observer, Options, Segment,
};

/// Samples per integration chunk (the excitation is rebuilt every chunk).
pub const CHUNK: usize = 1 << 12;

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
    /// Net slip of the slider over the statistics window, w(last sample) - w(first sample)
    /// [m] (negative = sinking).
    pub drift: f64,
    /// Slider position w at the samples closest to 1/4, 1/2, 3/4 of the run and at its last
    /// sample [m] (from w = 0 at t = 0): the wander of the unrestrained slider.
    pub w_at: [f64; 4],
    /// Stick/slip events (switches and kept events) at or after the transient.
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
            return invalid("duration", self.duration, "duration * fs >= 2 samples [s]");
        }
        if !(self.transient.is_finite() && self.transient >= 0.0 && self.transient < self.duration)
        {
            return invalid("transient", self.transient, "0 <= transient < duration [s]");
        }
        let n_stat = n - self.first_stat_sample();
        if self.nperseg > n_stat {
            return invalid(
                "nperseg",
                self.nperseg as f64,
                "nperseg <= (duration - transient) * fs samples",
            );
        }
        Welch::new(self.nperseg, self.noverlap, self.noise.fs)?;
        // Each run is integrated in chunks, each checked on its own: refuse up front a run
        // that cannot finish within max_steps (a huge duration would otherwise run for days).
        crate::ode::driver::check_steps(
            &self.iso,
            self.duration,
            self.noise.fs,
            self.opts.max_steps as f64,
        )
        .map_err(|detail| QzsError::Integration {
            t: 0.0,
            h: 0.0,
            detail: format!("each run of this campaign: {detail}"),
        })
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
    /// Global sample indices of the quarter checkpoints; w at the first/last statistics
    /// sample and at the checkpoints.
    marks: [usize; 4],
    w_first: f64,
    w_last: f64,
    w_at: [f64; 4],
}

impl Sampler {
    /// Index k (0..4) of the quarter checkpoint at global sample `j`, if it is one.
    #[inline]
    fn checkpoint(&self, j: usize) -> Option<usize> {
        self.marks.iter().position(|&m| m == j)
    }
}

impl Observer for Sampler {
    #[inline(always)]
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        while self.next <= self.last {
            // Through i64: one instruction on x86-64, the same value below 2^63.
            let t = (self.next as i64) as f64 / self.fs;
            if t > seg.t1 * (1.0 + 1e-15) + 1e-300 {
                break;
            }
            let j = self.base + self.next;
            if j >= self.first_stat {
                let (u, acc) = seg.u_acc(t.min(seg.t1));
                self.welch.push(acc);
                self.n += 1;
                self.s_u2 += u * u;
                self.max_u = self.max_u.max(u.abs());
                self.slipping += (seg.mode != Mode::Stick) as u64;
                let w = match seg.mode {
                    Mode::Stick => seg.w,
                    _ => u - seg.s_frozen,
                };
                if self.n == 1 {
                    self.w_first = w;
                }
                self.w_last = w;
                if let Some(k) = self.checkpoint(j) {
                    self.w_at[k] = w;
                }
            } else if let Some(k) = self.checkpoint(j) {
                let (u, _) = seg.u_acc(t.min(seg.t1));
                self.w_at[k] = match seg.mode {
                    Mode::Stick => seg.w,
                    _ => u - seg.s_frozen,
                };
            }
            self.next += 1;
        }
        Ok(())
    }
}

/// One run in progress: its noise stream, the current chunk of excitation, the integrator
/// and the accumulators. Driven either alone ([`run`]) or interleaved with other runs
/// ([`run_chunk_lanes`]); both take exactly the same steps.
struct LaneRun {
    run: u64,
    seed: u64,
    fs: f64,
    n: usize,
    noise: NoiseStream,
    sampler: Sampler,
    /// Last sample of the current chunk (the first of the next).
    last: f64,
    it: Integrator,
    /// Global index of the current chunk's first sample.
    start: usize,
    /// End of the current chunk [s, chunk clock] (as returned by `Integrator::start`).
    t_end: f64,
    completed: bool,
    /// Events at or after the transient (the statistics window).
    events_stat: u64,
}

impl LaneRun {
    /// Sets up the run and its first chunk; `None` if the campaign was cancelled first.
    fn new(c: &Campaign, run: u64, cancel: &AtomicBool) -> Result<Option<LaneRun>> {
        let fs = c.noise.fs;
        let n = c.samples();
        let mut noise = NoiseStream::new(&c.noise, c.seed, run, None)?;
        let sampler = Sampler {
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
            marks: std::array::from_fn(|k| ((k + 1) * n).div_ceil(4).max(1) - 1),
            w_first: 0.0,
            w_last: 0.0,
            w_at: [0.0; 4],
        };
        if cancel.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let len = CHUNK.min(n - 1) + 1;
        let mut buf = vec![0.0; len];
        noise.fill(&mut buf);
        let last = buf[len - 1];
        let exc = Excitation::sampled(buf, fs)?;
        let it = Integrator::new(&c.iso, exc, c.opts, InitialState::default())?;
        let mut lr = LaneRun {
            run,
            seed: c.seed,
            fs,
            n,
            noise,
            sampler,
            last,
            it,
            start: 0,
            t_end: 0.0,
            completed: true,
            events_stat: 0,
        };
        lr.enter_chunk(len)?;
        Ok(Some(lr))
    }

    fn enter_chunk(&mut self, len: usize) -> Result<()> {
        self.sampler.base = self.start;
        self.sampler.next = if self.start == 0 { 0 } else { 1 };
        self.sampler.last = len - 1;
        self.t_end = (len - 1) as f64 / self.fs;
        self.t_end = self.it.start(self.t_end).map_err(|e| self.locate(e))?;
        Ok(())
    }

    /// Moves on to the next chunk once the current one is integrated; false when the run is
    /// over (finished, or cancelled: polled here, every chunk).
    fn next_chunk(&mut self, cancel: &AtomicBool) -> Result<bool> {
        let end = (self.start + CHUNK).min(self.n - 1);
        self.start = end;
        if self.start + 1 >= self.n {
            return Ok(false);
        }
        if cancel.load(Ordering::Relaxed) {
            self.completed = false;
            return Ok(false);
        }
        let end = (self.start + CHUNK).min(self.n - 1);
        let len = end - self.start + 1;
        // First sample of this chunk = last sample of the previous one; the previous chunk's
        // sample vector is reused (no allocation, no fresh pages per chunk).
        let mut acc = match self.it.take_excitation() {
            Excitation::Sampled(s) => s.into_samples(),
            Excitation::Harmonic { .. } => Vec::new(),
        };
        acc.resize(len, 0.0);
        acc[0] = self.last;
        self.noise.fill(&mut acc[1..len]);
        self.last = acc[len - 1];
        let exc = Excitation::sampled(acc, self.fs)?;
        self.it.restart_clock(exc);
        self.enter_chunk(len)?;
        Ok(true)
    }

    /// Integration errors carry the campaign time and the run.
    fn locate(&self, e: QzsError) -> QzsError {
        match e {
            QzsError::Integration { t, h, detail } => QzsError::Integration {
                t: t + self.start as f64 / self.fs,
                h,
                detail: format!("run {} of seed {}: {detail}", self.run, self.seed),
            },
            other => other,
        }
    }

    /// Next step attempt of the run into `a`, moving through chunks; false when the run is
    /// over.
    #[inline(never)]
    fn begin(&mut self, cancel: &AtomicBool, a: &mut Attempt) -> Result<bool> {
        loop {
            match self.it.begin(self.t_end, a) {
                Ok(true) => return Ok(true),
                Ok(false) => {
                    if !self.next_chunk(cancel)? {
                        return Ok(false);
                    }
                }
                Err(e) => return Err(self.locate(e)),
            }
        }
    }

    #[inline(never)]
    fn finish(&mut self, a: &Attempt, r: &StepResult) -> Result<()> {
        let before = self.it.stats().events();
        self.it
            .finish(a, r, &mut self.sampler)
            .map_err(|e| self.locate(e))?;
        let after = self.it.stats().events();
        // A located event ends the step and restarts there, so the integrator's time is the
        // event time (chunk clock): count it when it lies in the statistics window.
        if after > before
            && self.it.t() * self.fs + self.start as f64 >= self.sampler.first_stat as f64
        {
            self.events_stat += after - before;
        }
        Ok(())
    }

    fn stats(self) -> RunStats {
        let stats = *self.it.stats();
        let (_, mean_acc, rms_acc) = self.sampler.welch.moments();
        let nn = self.sampler.n.max(1) as f64;
        RunStats {
            run: self.run,
            psd: self.sampler.welch.psd(),
            segments: self.sampler.welch.segments(),
            rms_acc,
            mean_acc,
            rms_u: (self.sampler.s_u2 / nn).sqrt(),
            max_abs_u: self.sampler.max_u,
            slip_fraction: self.sampler.slipping as f64 / nn,
            drift: if self.sampler.n > 0 {
                self.sampler.w_last - self.sampler.w_first
            } else {
                0.0
            },
            w_at: self.sampler.w_at,
            events: self.events_stat,
            accepted: stats.accepted,
            rejected: stats.rejected,
            completed: self.completed,
        }
    }
}

/// Statistics of a run cancelled before it started.
fn cancelled(c: &Campaign, run: u64) -> Result<RunStats> {
    let w = Welch::new(c.nperseg, c.noverlap, c.noise.fs)?;
    let (_, mean_acc, rms_acc) = w.moments();
    Ok(RunStats {
        run,
        psd: w.psd(),
        segments: 0,
        rms_acc,
        mean_acc,
        rms_u: 0.0,
        max_abs_u: 0.0,
        slip_fraction: 0.0,
        drift: f64::NAN,
        w_at: [f64::NAN; 4],
        events: 0,
        accepted: 0,
        rejected: 0,
        completed: false,
    })
}

/// Runs one member of the campaign, alone. `cancel` is polled every chunk (~13 s simulated at
/// 5 kHz, a few ms of wall time).
pub fn run(c: &Campaign, run: u64, cancel: &AtomicBool) -> Result<RunStats> {
    c.validate()?;
    let Some(mut lr) = LaneRun::new(c, run, cancel)? else {
        return cancelled(c, run);
    };
    let mut a = Attempt::default();
    while lr.begin(cancel, &mut a)? {
        let r = lr.it.compute(&a);
        lr.finish(&a, &r)?;
    }
    Ok(lr.stats())
}

/// Runs interleaved per thread by default ([`run_chunk_lanes`]).
pub const DEFAULT_LANES: usize = 4;

/// Runs `start..stop` on `threads` threads (0: all cores), results in run order
/// ([`run_chunk_lanes`] with [`DEFAULT_LANES`]).
pub fn run_chunk(
    c: &Campaign,
    start: u64,
    stop: u64,
    threads: usize,
    cancel: &AtomicBool,
) -> Result<Vec<RunStats>> {
    let done = AtomicUsize::new(0);
    run_chunk_lanes(c, start, stop, threads, DEFAULT_LANES, cancel, &done)
}

/// Runs `start..stop` on `threads` threads (0: all cores), results in run order, counting
/// finished runs in `done` as they finish (for progress bars), with `lanes` runs interleaved
/// on each thread (1, 2, 4 or 8; 1 is one run at a time). Each thread keeps `lanes` runs in
/// flight and computes their Dormand-Prince steps together ([`crate::ode::compute_lanes`]):
/// the stages of one run form a chain of dependent square roots and divisions, and
/// independent runs fill the latency. Each run takes exactly the steps it takes alone, so the
/// results are bit-for-bit those of [`run`] whatever `lanes` and `threads` are.
pub fn run_chunk_lanes(
    c: &Campaign,
    start: u64,
    stop: u64,
    threads: usize,
    lanes: usize,
    cancel: &AtomicBool,
    done: &AtomicUsize,
) -> Result<Vec<RunStats>> {
    c.validate()?;
    if stop < start {
        return invalid("stop", stop as f64, "stop >= start");
    }
    let pool = crate::thread_pool(threads)?;
    let total = (stop - start) as usize;
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let results: Vec<Mutex<Option<RunStats>>> = (0..total).map(|_| Mutex::new(None)).collect();
    let workers = pool.current_num_threads().min(total).max(1);
    let q = Queue {
        c,
        start,
        total,
        next: &next,
        failed: &failed,
        cancel,
        done,
        results: &results,
    };
    crate::ode::many::check_lanes(lanes)?;
    let (group, k) = crate::ode::many::lane_plan(lanes, total, workers);
    pool.install(|| {
        (0..workers)
            .into_par_iter()
            .map(|_| match k {
                1 => worker::<1>(&q, group),
                2 => worker::<2>(&q, group),
                4 => worker::<4>(&q, group),
                _ => worker::<8>(&q, group),
            })
            .collect::<Result<Vec<()>>>()
    })?;
    results
        .into_iter()
        .map(|m| {
            m.into_inner().ok().flatten().ok_or(QzsError::internal(
                "Monte Carlo chunk",
                "a run produced no result (a worker panicked or its lock was poisoned)",
            ))
        })
        .collect()
}

/// Work shared by the threads of a chunk: runs are handed out in order from `next`.
struct Queue<'a> {
    c: &'a Campaign,
    start: u64,
    total: usize,
    next: &'a AtomicUsize,
    failed: &'a AtomicBool,
    cancel: &'a AtomicBool,
    done: &'a AtomicUsize,
    results: &'a [Mutex<Option<RunStats>>],
}

impl Queue<'_> {
    /// Starts the next run of the chunk (cancelled ones are recorded at once); `None` when
    /// none is left.
    fn take(&self) -> Result<Option<(usize, LaneRun)>> {
        loop {
            if self.failed.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            if i >= self.total {
                return Ok(None);
            }
            let run = self.start + i as u64;
            match LaneRun::new(self.c, run, self.cancel)? {
                Some(lr) => return Ok(Some((i, lr))),
                None => self.store(i, cancelled(self.c, run)?),
            }
        }
    }

    fn store(&self, i: usize, r: RunStats) {
        if let Ok(mut slot) = self.results[i].lock() {
            *slot = Some(r);
        }
        self.done.fetch_add(1, Ordering::Relaxed);
    }
}

/// One thread's loop: keeps up to `group` (<= K) runs in flight, plans one attempt for each,
/// computes the K steps together and hands each result back to its run.
fn worker<const K: usize>(q: &Queue<'_>, group: usize) -> Result<()> {
    let out = worker_inner::<K>(q, group);
    if out.is_err() {
        q.failed.store(true, Ordering::Relaxed);
    }
    out
}

fn worker_inner<const K: usize>(q: &Queue<'_>, group: usize) -> Result<()> {
    let c = q.c;
    // The model every run of the campaign builds for itself (same parameters, same values).
    let model = Model::new(&c.iso)?;
    let mut lanes: [Option<(usize, LaneRun)>; K] = std::array::from_fn(|_| None);
    // Lanes past `group` stay empty (a lane whose run ends takes the next one, an empty lane
    // never does), so that a small chunk is shared by all the threads.
    for slot in lanes.iter_mut().take(group) {
        *slot = q.take()?;
    }
    // Idle lanes keep their last attempt, computed again and discarded.
    let mut batch = [Attempt::default(); K];
    let mut active = [false; K];
    let mut out = [EMPTY; K];
    loop {
        if q.failed.load(Ordering::Relaxed) {
            return Ok(());
        }
        for l in 0..K {
            active[l] = false;
            while let Some((i, lr)) = lanes[l].as_mut() {
                if lr.begin(q.cancel, &mut batch[l])? {
                    active[l] = true;
                    break;
                }
                let i = *i;
                if let Some((_, lr)) = lanes[l].take() {
                    q.store(i, lr.stats());
                }
                lanes[l] = q.take()?;
            }
        }
        if !active.iter().any(|&x| x) {
            return Ok(());
        }
        compute_lanes(&model, c.opts.rtol, c.opts.atol, &batch, &mut out);
        for l in 0..K {
            if let (true, Some((_, lr))) = (active[l], lanes[l].as_mut()) {
                lr.finish(&batch[l], &out[l])?;
            }
        }
    }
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
    fn interleaved_runs_are_bit_for_bit_the_runs_alone() {
        // 5 runs (not a multiple of the lane count) over several chunks, with and without
        // friction, with a transient: every lane count and thread count gives exactly the
        // results of each run integrated alone.
        let never = AtomicBool::new(false);
        for iso in [Isolator::paper(), Isolator::paper().frictionless()] {
            let mut c = campaign(iso, 3.7);
            c.transient = 0.5;
            let single: Vec<RunStats> = (0..5).map(|r| run(&c, r, &never).unwrap()).collect();
            if iso.has_friction() {
                assert!(
                    single.iter().all(|r| r.events > 0),
                    "no slip: test is vacuous"
                );
            }
            for lanes in [1, 2, 4, 8] {
                for threads in [1, 2] {
                    let done = AtomicUsize::new(0);
                    let got = run_chunk_lanes(&c, 0, 5, threads, lanes, &never, &done).unwrap();
                    assert_eq!(got, single, "lanes {lanes} threads {threads}");
                    assert_eq!(done.load(Ordering::Relaxed), 5);
                }
            }
        }
        let done = AtomicUsize::new(0);
        let c = campaign(Isolator::paper(), 1.0);
        let e = run_chunk_lanes(&c, 0, 2, 1, 3, &never, &done).unwrap_err();
        assert!(e.to_string().contains("lanes"), "{e}");
    }

    #[test]
    fn cancelled_chunk_reports_unfinished_runs() {
        let c = campaign(Isolator::paper(), 10.0);
        let stop = AtomicBool::new(true);
        let r = run_chunk(&c, 0, 6, 2, &stop).unwrap();
        assert_eq!(r.len(), 6);
        assert!(r.iter().all(|s| !s.completed && s.accepted == 0));
        assert_eq!(
            r.iter().map(|s| s.run).collect::<Vec<_>>(),
            (0..6).collect::<Vec<_>>()
        );
    }

    #[test]
    fn cancel_stops_early() {
        let c = campaign(Isolator::paper(), 100.0);
        let stop = AtomicBool::new(true);
        let r = run(&c, 0, &stop).unwrap();
        assert!(!r.completed);
    }
}
