//! The DOPRI5 step path: one Dormand-Prince 5(4) attempt per call ([`Integrator::compute`],
//! or K attempts of independent integrators together with [`compute_lanes`]) and its
//! acceptance with exhaustive event location ([`Integrator::finish`]).

use super::super::dopri::{self, State};
use super::super::excitation::{sin_cos_short, sin_cos_small, Forcing};
use super::super::model::{Mode, Model, Stage};
use super::{Attempt, DenseRef, Integrator, Observer};
use crate::error::Result;

impl Integrator {
    /// The Dormand-Prince step of an attempt.
    #[inline]
    pub fn compute(&self, a: &Attempt) -> dopri::StepResult {
        compute_one(&self.model, self.opts.rtol, self.opts.atol, a)
    }

    /// Accepts or rejects the computed step `r` of attempt `a` (from [`Integrator::begin`] on
    /// this integrator, with no other call in between), locates events in it, hands the
    /// accepted segments to `obs` and restarts after an event.
    #[inline(always)]
    pub fn finish<O: Observer>(
        &mut self,
        a: &Attempt,
        r: &dopri::StepResult,
        obs: &mut O,
    ) -> Result<()> {
        self.stats.rhs_evals += 6;
        if r.err.is_nan() || r.err > 1.0 {
            self.stats.rejected += 1;
            self.h = self.ctrl.reject(a.h, r.err);
            return Ok(());
        }
        self.stats.accepted += 1;
        let ev = if self.quiet(&r.dense) {
            None
        } else {
            self.detect(&r.dense)?
        };
        match ev {
            None => {
                self.commit_step(a, DenseRef::Dopri5(&r.dense), r.y1, r.k7, obs)?;
                self.h = self.ctrl.next(a.h, r.err, a.hits, self.h);
            }
            Some((theta, ev)) => {
                self.restart_at_event(a, &r.dense, r.y1, theta, ev, obs)?;
                self.h = self.ctrl.restart(a.h);
            }
        }
        Ok(())
    }
}

/// The Dormand-Prince step of an attempt of an integrator of `model`.
#[inline(always)]
fn compute_one(model: &Model, rtol: f64, atol: f64, a: &Attempt) -> dopri::StepResult {
    // The stage constants only: a copy of the whole model is a memcpy call per step.
    let (st, sa) = (model.stage(), model.slip_accel(a.mode));
    let (mode, w, h) = (a.mode, a.w, a.h);
    // One monomorphised step per forcing kind keeps each right-hand side small enough
    // to be inlined into the stages.
    match a.forcing {
        // The mode is fixed over the step: one step per mode, so that no stage branches on it
        // (and a slip step has no spring force at all).
        Forcing::Linear { t0, a0, slope } => {
            if mode == Mode::Stick {
                let mut f = |t: f64, y: &State| -> State {
                    [y[1], st.stick_accel(y[0], w, y[1], a0 + slope * (t - t0))]
                };
                dopri::step(&mut f, a.t0, &a.y0, &a.k1, h, rtol, atol)
            } else {
                let mut f = |t: f64, y: &State| -> State {
                    [y[1], st.slip_accel(sa, y[1], a0 + slope * (t - t0))]
                };
                dopri::step(&mut f, a.t0, &a.y0, &a.k1, h, rtol, atol)
            }
        }
        Forcing::Harmonic {
            zw2,
            omega,
            t0,
            s0,
            c0,
            small: true,
            short,
            ..
        } => {
            // Stage times lie in [t0, t0 + h] and omega h <= SMALL_PHASE (SHORT_PHASE for
            // the shorter series): the phase rotated from the step start.
            let rot = (zw2, omega, t0, s0, c0);
            if short {
                harmonic_step((st, sa), a, rtol, atol, rot, sin_cos_short)
            } else {
                harmonic_step((st, sa), a, rtol, atol, rot, sin_cos_small)
            }
        }
        fo @ Forcing::Harmonic { .. } => {
            let mut f = |t: f64, y: &State| -> State {
                [y[1], st.accel(mode, sa, y[0], w, y[1], fo.acc(t))]
            };
            dopri::step(&mut f, a.t0, &a.y0, &a.k1, h, rtol, atol)
        }
    }
}

/// The step of an attempt under harmonic forcing -zw2 sin(phase), the phase rotated from the
/// step start by `series` (monomorphised per series, so each stage inlines it).
#[inline(always)]
fn harmonic_step<S: Fn(f64) -> (f64, f64)>(
    (st, sa): (Stage, f64),
    a: &Attempt,
    rtol: f64,
    atol: f64,
    (zw2, omega, t0, s0, c0): (f64, f64, f64, f64, f64),
    series: S,
) -> dopri::StepResult {
    let (mode, w) = (a.mode, a.w);
    let mut f = |t: f64, y: &State| -> State {
        let (sd, cd) = series(omega * (t - t0));
        [
            y[1],
            st.accel(mode, sa, y[0], w, y[1], -zw2 * (s0 * cd + c0 * sd)),
        ]
    };
    dopri::step(&mut f, a.t0, &a.y0, &a.k1, a.h, rtol, atol)
}

/// Right-hand side of K lanes with sampled (linear) forcing.
struct LinearLanes<const K: usize> {
    m: Stage,
    stick: [bool; K],
    slip_accel: [f64; K],
    c_m: f64,
    w: [f64; K],
    lin: [(f64, f64, f64); K],
}

impl<const K: usize> dopri::LaneRhs<K> for LinearLanes<K> {
    #[inline(always)]
    fn eval(&mut self, t: &[f64; K], y: &dopri::Lanes<K>) -> dopri::Lanes<K> {
        let mut out = [[0.0; K]; 2];
        for l in 0..K {
            // Model::stage_accel with the mode as a select (both branches computed).
            let (u, v) = (y[0][l], y[1][l]);
            let (t0, a0, slope) = self.lin[l];
            let lin = -(a0 + slope * (t[l] - t0)) - self.c_m * v - self.m.dw_m();
            let stick = lin - self.m.g_over_m(u - self.w[l]);
            let slip = lin - self.slip_accel[l];
            out[0][l] = v;
            out[1][l] = if self.stick[l] { stick } else { slip };
        }
        out
    }
}

/// The steps of K attempts of integrators that share `model`, `rtol` and `atol` (e.g. the runs
/// of a Monte Carlo campaign), computed together with [`dopri::step_lanes`] when all of them
/// have a sampled (linear) forcing, one by one otherwise, into `out`. Each result is
/// bit-for-bit what [`Integrator::compute`] gives for that attempt alone.
#[inline(always)]
pub fn compute_lanes<const K: usize>(
    model: &Model,
    rtol: f64,
    atol: f64,
    a: &[Attempt; K],
    out: &mut [dopri::StepResult; K],
) {
    #[cfg(target_arch = "x86_64")]
    if K >= 4 && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { compute_lanes_avx2(model, rtol, atol, a, out) };
        return;
    }
    compute_lanes_generic(model, rtol, atol, a, out);
}

/// [`compute_lanes_generic`] compiled for AVX2, so that four lanes fill one 256-bit register.
/// Every operation is the same IEEE operation (no FMA contraction: Rust never fuses a
/// multiply and an add by itself), so the results are bit-for-bit those of the baseline code.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2")]
unsafe fn compute_lanes_avx2<const K: usize>(
    model: &Model,
    rtol: f64,
    atol: f64,
    a: &[Attempt; K],
    out: &mut [dopri::StepResult; K],
) {
    compute_lanes_generic(model, rtol, atol, a, out);
}

#[inline(always)]
fn compute_lanes_generic<const K: usize>(
    model: &Model,
    rtol: f64,
    atol: f64,
    a: &[Attempt; K],
    out: &mut [dopri::StepResult; K],
) {
    let mut lin = [(0.0, 0.0, 0.0); K];
    for (l, at) in a.iter().enumerate() {
        match at.forcing {
            Forcing::Linear { t0, a0, slope } => lin[l] = (t0, a0, slope),
            _ => {
                for (o, at) in out.iter_mut().zip(a) {
                    *o = compute_one(model, rtol, atol, at);
                }
                return;
            }
        }
    }
    let mut f = LinearLanes {
        m: model.stage(),
        stick: std::array::from_fn(|l| a[l].mode == Mode::Stick),
        slip_accel: std::array::from_fn(|l| model.slip_accel(a[l].mode)),
        c_m: model.c_m(),
        w: std::array::from_fn(|l| a[l].w),
        lin,
    };
    let t0: [f64; K] = std::array::from_fn(|l| a[l].t0);
    let h: [f64; K] = std::array::from_fn(|l| a[l].h);
    let y0: dopri::Lanes<K> = [
        std::array::from_fn(|l| a[l].y0[0]),
        std::array::from_fn(|l| a[l].y0[1]),
    ];
    let k1: dopri::Lanes<K> = [
        std::array::from_fn(|l| a[l].k1[0]),
        std::array::from_fn(|l| a[l].k1[1]),
    ];
    dopri::step_lanes(&mut f, &t0, &y0, &k1, &h, rtol, atol, out);
}
