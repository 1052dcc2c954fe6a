//! Stepped-sine sweep (paper section 3): omega stepped through a list, each step an integer
//! number of forcing cycles, the state carried over and the base motion phase-continuous.
//!
//! Each step starts at base phase 0 (mod 2 pi) because every step lasts whole cycles, so
//! z = Z sin(omega_k (t - t_k)) is continuous across steps. The base VELOCITY jumps by
//! Z (omega_k - omega_{k-1}) at a step; the mass keeps its absolute displacement and velocity
//! (it has inertia), so the relative velocity u' = x' - z' jumps by the opposite amount and the
//! contact mode is re-selected consistently.

use std::f64::consts::PI;

use super::driver::{InitialState, Integrator, Observer, Options, Segment, Stats};
use super::excitation::Excitation;
use super::model::Mode;
use super::output::FirstHarmonic;
use crate::error::{check, positive, Result};
use crate::model::params::Isolator;

/// Sweep options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepOptions {
    /// Cycles per step before recording.
    pub settle_cycles: u32,
    /// Cycles recorded per step (the measures below are taken over these).
    pub record_cycles: u32,
    /// Samples per cycle for max|x| and the half peak-to-peak (parabolic refinement at the peak).
    pub samples_per_cycle: u32,
    /// Repeat the record window until the first harmonic changes by less than `conv_tol`
    /// (relative) between two windows, at most `max_cycles` cycles per step in all.
    pub until_converged: bool,
    pub conv_tol: f64,
    pub max_cycles: u32,
    /// Time history samples per cycle over the whole sweep (0: none).
    pub history_per_cycle: u32,
    pub ode: Options,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            settle_cycles: 10,
            record_cycles: 5,
            samples_per_cycle: 64,
            until_converged: false,
            conv_tol: 1e-4,
            max_cycles: 2000,
            history_per_cycle: 0,
            ode: Options::default(),
        }
    }
}

/// Per-step results.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SweepStep {
    pub omega: f64,
    /// max |x| over the record window (the paper's measure) [m].
    pub x_max: f64,
    /// max |u| [m].
    pub u_max: f64,
    /// First-harmonic amplitude |X1| of the absolute motion [m].
    pub x1: f64,
    /// First-harmonic amplitude |U1| of the relative motion [m].
    pub u1: f64,
    /// (max x - min x) / 2 [m].
    pub x_half_pp: f64,
    /// Mean of x over the record window (the slider's permanent offset shows here) [m].
    pub x_mean: f64,
    /// Net slip of the slider per cycle over the (last) record window [m/cycle]: the payload's
    /// drift per cycle when it ratchets (negative = sinking).
    pub drift_per_cycle: f64,
    /// Whether the contact slipped during the record window.
    pub slipped: bool,
    /// Cycles integrated at this step.
    pub cycles: u32,
    /// Stick/slip events during the step.
    pub events: u64,
}

/// Time history of the sweep (for the friction-force history, paper Fig 6).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepHistory {
    pub t: Vec<f64>,
    pub omega: Vec<f64>,
    pub u: Vec<f64>,
    pub x: Vec<f64>,
    pub w: Vec<f64>,
    pub force: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepResult {
    pub steps: Vec<SweepStep>,
    pub history: SweepHistory,
    pub stats: Stats,
}

/// Observer of one window of whole cycles starting at base phase 0 at t_a.
#[derive(Default)]
struct Window<'h> {
    omega: f64,
    z: f64,
    t_a: f64,
    dt: f64,
    n: usize,
    next: usize,
    xs: Vec<f64>,
    us: Vec<f64>,
    harm: FirstHarmonic,
    slipped: bool,
    record: bool,
    hist: Option<&'h mut SweepHistory>,
    hist_dt: f64,
    hist_next: usize,
    hist_n: usize,
}

impl Observer for Window<'_> {
    fn needs_dense(&self) -> bool {
        self.record || self.hist.is_some()
    }

    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        let (t0, t1) = (seg.t0, seg.t1);
        if self.record {
            if seg.mode != Mode::Stick {
                self.slipped = true;
            }
            // The phase of the forcing: t_ref = t_a, phase 0.
            self.harm.add(seg, t0, t1, self.z);
            while self.next < self.n {
                let t = self.t_a + self.next as f64 * self.dt;
                if t > t1 {
                    break;
                }
                let u = seg.dense.comp(0, seg.dense.theta(t));
                let z = seg.base_disp(t);
                self.xs.push(u + z);
                self.us.push(u);
                self.next += 1;
            }
        }
        if let Some(h) = self.hist.as_mut() {
            while self.hist_next < self.hist_n {
                let t = self.t_a + self.hist_next as f64 * self.hist_dt;
                if t > t1 {
                    break;
                }
                let s = seg.sample(t);
                let z = seg.base_disp(t);
                h.t.push(t);
                h.omega.push(self.omega);
                h.u.push(s.u);
                h.x.push(s.u + z);
                h.w.push(s.w);
                h.force.push(s.force);
                self.hist_next += 1;
            }
        }
        Ok(())
    }
}

/// Integrates the whole cycles of the settling (`record` false) or record window of `so` from
/// t_w (base phase 0 there) and returns the window data; the history goes to `hist` when
/// `so.history_per_cycle > 0`.
fn run_window<'h>(
    it: &mut Integrator,
    so: &SweepOptions,
    omega: f64,
    z: f64,
    t_w: f64,
    record: bool,
    hist: &'h mut SweepHistory,
) -> Result<Window<'h>> {
    let ncyc = if record {
        so.record_cycles
    } else {
        so.settle_cycles
    };
    let (n_per, hist_per_cycle) = (so.samples_per_cycle as usize, so.history_per_cycle);
    let hist = (hist_per_cycle > 0).then_some(hist);
    let per = 2.0 * PI / omega;
    let t_end = t_w + ncyc as f64 * per;
    let n = if record { ncyc as usize * n_per } else { 0 };
    let mut w = Window {
        omega,
        z,
        t_a: t_w,
        dt: per / n_per as f64,
        n,
        xs: Vec::with_capacity(n),
        us: Vec::with_capacity(n),
        record,
        hist_n: if hist.is_some() {
            (ncyc * hist_per_cycle) as usize
        } else {
            0
        },
        hist,
        hist_dt: per / hist_per_cycle.max(1) as f64,
        ..Window::default()
    };
    it.advance(t_end, &mut w)?;
    Ok(w)
}

/// max |x| of periodic samples with a parabolic refinement through the largest sample and its
/// neighbours (error O(dt^4) instead of O(dt^2) for a smooth peak).
fn refined_max(xs: &[f64], sign: f64) -> f64 {
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    let mut j = 0;
    for i in 1..n {
        if sign * xs[i] > sign * xs[j] {
            j = i;
        }
    }
    let y1 = sign * xs[j];
    if n < 3 {
        return y1;
    }
    let y0 = sign * xs[(j + n - 1) % n];
    let y2 = sign * xs[(j + 1) % n];
    let den = y0 - 2.0 * y1 + y2;
    if den < 0.0 {
        let p = 0.5 * (y0 - y2) / den;
        if p.abs() <= 1.0 {
            return y1 - 0.25 * (y0 - y2) * p;
        }
    }
    y1
}

/// Runs the sweep from rest (stuck, no slip offset). `interrupt` is polled once per step.
pub fn stepped_sine<I: FnMut() -> Result<()>>(
    iso: &Isolator,
    z: f64,
    omegas: &[f64],
    so: &SweepOptions,
    mut interrupt: I,
) -> Result<SweepResult> {
    positive("Z", z, "0 < Z < inf [m]")?;
    check(
        "len(omegas)",
        omegas.len() as f64,
        !omegas.is_empty(),
        "at least one frequency",
    )?;
    for &w in omegas {
        positive("omega", w, "0 < omega < inf [rad/s]")?;
    }
    check(
        "record_cycles",
        so.record_cycles as f64,
        so.record_cycles >= 1,
        "record_cycles >= 1",
    )?;
    check(
        "samples_per_cycle",
        so.samples_per_cycle as f64,
        so.samples_per_cycle >= 8,
        "samples_per_cycle >= 8",
    )?;
    positive("conv_tol", so.conv_tol, "0 < conv_tol < inf")?;
    let exc0 = Excitation::harmonic(z, omegas[0])?;
    let mut it = Integrator::new(iso, exc0, so.ode, InitialState::default())?;
    let mut res = SweepResult::default();
    for (k, &omega) in omegas.iter().enumerate() {
        interrupt()?;
        let t_a = it.t();
        let per = 2.0 * PI / omega;
        if k > 0 {
            // Base phase is 0 here (whole cycles); x' continuous: u' += z'_old - z'_new.
            let (zv_old, _) = it.excitation().vel_disp(t_a);
            it.set_excitation(Excitation::Harmonic {
                z,
                omega,
                t_ref: t_a,
                phase: 0.0,
            });
            let v = it.state()[1] + zv_old - z * omega;
            it.set_velocity(v)?;
        }
        let ev0 = it.stats().events();
        let mut cycles_done: u32 = 0;
        let mut prev_x1 = f64::NAN;
        let mut step = SweepStep {
            omega,
            ..SweepStep::default()
        };
        if so.settle_cycles > 0 {
            run_window(&mut it, so, omega, z, t_a, false, &mut res.history)?;
            cycles_done += so.settle_cycles;
        }
        loop {
            let t_w = t_a + cycles_done as f64 * per;
            let w_start = it.w();
            let w = run_window(&mut it, so, omega, z, t_w, true, &mut res.history)?;
            cycles_done += so.record_cycles;
            let len = so.record_cycles as f64 * per;
            (step.x1, step.u1) = w.harm.amplitudes(len);
            let xmax = refined_max(&w.xs, 1.0);
            let xmin = -refined_max(&w.xs, -1.0);
            step.x_max = xmax.max(-xmin);
            step.u_max = refined_max(&w.us, 1.0).max(refined_max(&w.us, -1.0));
            step.x_half_pp = 0.5 * (xmax - xmin);
            step.x_mean = w.xs.iter().sum::<f64>() / w.xs.len().max(1) as f64;
            step.slipped = w.slipped;
            step.drift_per_cycle = (it.w() - w_start) / so.record_cycles as f64;
            let converged = (step.x1 - prev_x1).abs() <= so.conv_tol * step.x1.abs();
            prev_x1 = step.x1;
            if !so.until_converged
                || converged
                || cycles_done + so.record_cycles > so.max_cycles.max(so.record_cycles)
            {
                break;
            }
        }
        step.cycles = cycles_done;
        step.events = it.stats().events() - ev0;
        res.steps.push(step);
    }
    res.stats = *it.stats();
    Ok(res)
}
