//! The DOP853 step path of [`Integrator::advance`]: DOP853 (8(5,3)) attempts on stretches that
//! certainly hold no event, with the dense-output stability cap; a step that may hold an event
//! is handed to the DOPRI5 path ([`super::step5`]) for a while.

use super::super::controller::{spectral_radius, stability_cap};
use super::super::dop853::{self, Dense8};
use super::super::dopri::State;
use super::super::excitation::{Excitation, Forcing};
use super::super::model::Mode;
use super::super::tableau8;
use super::contact::Mask;
use super::{Attempt, DenseRef, Integrator, Method, Observer, Segment};
use crate::error::Result;

impl Integrator {
    pub fn advance<O: Observer>(&mut self, t_stop: f64, obs: &mut O) -> Result<()> {
        let t_stop = self.start(t_stop)?;
        let mut a = Attempt::default();
        if self.uses_dop853() {
            loop {
                if self.t >= self.dp5_until && self.mask == Mask::None {
                    if self.h8.is_nan() {
                        // First DOP853 step: four DOPRI5 steps' worth. (Set once: a proposal
                        // that later shrinks to zero must end in the step-size underflow
                        // error, not be reset.)
                        self.h8 = 4.0 * self.h;
                    }
                    // A priori stability cap (see `dop853::DENSE_RADIUS`): the spring stretch
                    // now and over the previous DOP853 step; the accepted step checks it again
                    // on its own range.
                    let s_now = match self.mode {
                        Mode::Stick => (self.y[0] - self.w).abs().max(self.s_prev8),
                        _ => 0.0,
                    };
                    let hp = stability_cap(self.h8, self.rho8(s_now), dop853::DENSE_RADIUS);
                    if !self.plan(t_stop, hp, &mut a)? {
                        break;
                    }
                    self.step8(&a, obs)?;
                } else {
                    self.s_prev8 = 0.0;
                    if !self.begin(t_stop, &mut a)? {
                        break;
                    }
                    let r = self.compute(&a);
                    self.finish(&a, &r, obs)?;
                }
            }
            return Ok(());
        }
        while self.begin(t_stop, &mut a)? {
            let r = self.compute(&a);
            self.finish(&a, &r, obs)?;
        }
        Ok(())
    }

    /// Whether [`Integrator::advance`] takes DOP853 steps (see [`Method`]); the step-by-step
    /// interface ([`Integrator::begin`] ...) always takes DOPRI5 steps.
    pub fn uses_dop853(&self) -> bool {
        match self.opts.method {
            Method::Dopri5 => false,
            Method::Dop853 => true,
            Method::Auto => matches!(self.exc, Excitation::Harmonic { .. }),
        }
    }

    /// Upper bound of the spectral radius of the local Jacobian over a step in the current mode
    /// on which the spring stretch stays within |u - w| <= s_max (see
    /// [`spectral_radius`]): in stick k = g'(u - w), and g'(s) = k(0) + (kh L0/a) f(|s|) with
    /// f increasing, so max |k| over |s| <= s_max is max(|k(0)|, |k(s_max)|) for a monotone and
    /// a bistable spring alike; in slip the spring force is constant and rho = c/m.
    #[inline]
    fn rho8(&self, s_max: f64) -> f64 {
        let m = &self.model;
        let c_2m = 0.5 * m.c * m.inv_m;
        match self.mode {
            Mode::Stick => {
                let k_m = (m.iso.stiffness(s_max).abs() * m.inv_m).max(self.k0_abs_m);
                spectral_radius(c_2m, k_m)
            }
            _ => spectral_radius(c_2m, 0.0),
        }
    }

    /// One DOP853 attempt `a` (planned with the DOP853 proposal): rejected (smaller proposal),
    /// handed to DOPRI5 when its dense output may hold an event, or accepted as one segment.
    fn step8<O: Observer>(&mut self, a: &Attempt, obs: &mut O) -> Result<()> {
        let model = self.model;
        let (mode, w, fo) = (a.mode, a.w, a.forcing);
        let h = a.h;
        let mut end_phase = None;
        // Base acceleration at the stages: harmonic through the oscillator stages of the
        // tableau (see `dop853::oscillator_stages`), exact at both ends; sampled exactly.
        let base: [f64; 16] = match fo {
            Forcing::Harmonic {
                zw2,
                omega,
                t0,
                s0,
                c0,
                ..
            } if t0 == a.t0 => {
                let (s1, c1) = fo.phase_sin_cos(a.t0 + h);
                end_phase = Some((s1, c1));
                dop853::oscillator_stages(s0, c0, omega * h, s1, c1).map(|s| -zw2 * s)
            }
            _ => std::array::from_fn(|i| fo.acc(a.t0 + tableau8::C[i] * h)),
        };
        let mut f = |i: usize, _t: f64, y: &State| -> State {
            [y[1], model.stage_accel(mode, y[0], w, y[1], base[i])]
        };
        let mut s = dop853::step(
            &mut f,
            a.t0,
            &a.y0,
            &a.k1,
            h,
            self.opts.rtol,
            self.opts.atol,
        );
        self.stats.rhs_evals += 12;
        let l2 = super::super::controller::fast_log2(s.err.max(1e-30));
        if s.err.is_nan() || s.err > 1.0 {
            self.stats.rejected += 1;
            let fac = if s.err.is_finite() {
                (dop853::SAFETY * super::super::controller::fast_exp2(-l2 / dop853::ERROR_ORDER))
                    .max(dop853::MIN_FACTOR)
            } else {
                dop853::MIN_FACTOR
            };
            self.h8 = h * fac;
            self.rejected8 = true;
            return Ok(());
        }
        // Stuck far from the threshold by an energy bound, no dense output needed for the
        // event test: with E = u'^2/2 + G(u - w)/m, dE/dt = -(c/m) u'^2 - u' z'' <=
        // sqrt(2 E) max|z''|, so sqrt(E) grows by at most max|z''| h / sqrt(2) over the step,
        // and G(u - w)/m <= E keeps |u - w| below d while E < G(d)/m (G even and increasing
        // in |s| for a monotone spring). That holds for the exact solution; the 10 % margin
        // in sqrt(E) covers the step's own error by orders of magnitude at rtol <= 1e-4 (at
        // looser tolerances the dense output decides).
        let friction = model.has_friction();
        let far = friction
            && self.mode == Mode::Stick
            && !model.bistable()
            && self.opts.rtol <= 1e-4
            && {
                let (s0, v0) = (a.y0[0] - self.w, a.y0[1]);
                let e0 = 0.5 * v0 * v0 + model.energy(s0) * model.inv_m;
                let r = e0.sqrt() + fo.acc_bound(a.t0, h) * h * std::f64::consts::FRAC_1_SQRT_2;
                r * r <= 0.81 * model.e_slip_m
            };
        let check = friction && !far;
        let d8 = if check || obs.needs_dense() {
            self.stats.rhs_evals += 3;
            Some(s.dense(&mut f))
        } else {
            None
        };
        // A posteriori stability cap: h rho <= DENSE_RADIUS with rho from the largest stretch
        // of the step (end points, and the Bernstein bounds of the dense output when computed).
        // A step beyond it is done again at h = DENSE_RADIUS / rho (its error estimate was
        // fine, so no caution flag for the controller).
        let s_max = match self.mode {
            Mode::Stick => {
                let w = self.w;
                let mut sm = (a.y0[0] - w).abs().max((s.y1[0] - w).abs());
                if let Some(d) = d8.as_ref() {
                    let (lo, hi) = d.bounds(0);
                    sm = sm.max((lo - w).abs()).max((hi - w).abs());
                }
                sm
            }
            _ => 0.0,
        };
        let rho = self.rho8(s_max);
        if h * rho > dop853::DENSE_RADIUS * (1.0 + 1e-9) {
            self.stats.rejected += 1;
            self.h8 = dop853::DENSE_RADIUS / rho;
            return Ok(());
        }
        if check {
            let d = d8.as_ref().expect("dense output computed with friction");
            // The event test trusts the Bernstein bounds of this polynomial. After the cap
            // (h rho <= DENSE_RADIUS) the polynomial is within the step's own error of the
            // true solution: the dense output of the smooth part is of order 7 and the stiff
            // part is reproduced to 1 % of the stiff content the step carries (see
            // `dop853::DENSE_RADIUS`), which the error estimate bounds. A crossing of the
            // threshold that these bounds exclude is therefore a grazing within that error of
            // the threshold: the same guarantee as DOPRI5's exhaustive location on its own
            // quartic, whose step error is the same tolerance. Anything closer is handed to
            // DOPRI5 below.
            if !self.quiet_within(|c| d.bounds(c)) {
                // May hold an event: DOPRI5 takes [t0, t0 + h] (and twice as long after each
                // further hand-over in a row, so that a contact hovering at the threshold
                // does not waste a DOP853 step every h), starting at a quarter of h.
                self.stats.handed += 1;
                self.dp5_until = a.t0 + h * f64::from(1u32 << self.handed_run.min(4));
                self.handed_run += 1;
                self.h = 0.25 * h;
                self.ctrl.reset();
                return Ok(());
            }
        }
        self.handed_run = 0;
        self.s_prev8 = s_max;
        self.stats.accepted += 1;
        self.stats.high_order += 1;
        let t1 = if a.hits { a.brk } else { self.t + h };
        let dense8 = d8.unwrap_or(Dense8 {
            t0: a.t0,
            h,
            y0: a.y0,
            f: [[f64::NAN; 2]; 7],
        });
        let seg = Segment {
            dense: DenseRef::Dop853(&dense8),
            forcing: &fo,
            t0: self.t,
            t1,
            mode: self.mode,
            w: self.w,
            s_frozen: self.s_frozen,
            model: &self.model,
            exc: &self.exc,
            end: Some((s.y1, s.k[12])),
        };
        obs.segment(&seg)?;
        if self.mode != Mode::Stick {
            self.stats.slip_time += t1 - self.t;
        }
        if a.hits && a.brk < a.t_stop {
            self.stats.breaks += 1;
        }
        self.t = t1;
        self.y = s.y1;
        self.k1 = s.k[12];
        if let (Some((s1, c1)), false) = (end_phase, a.hits) {
            self.phase_rotations += 1;
            if self.phase_rotations < 256 {
                self.phase_at = Some((t1, s1, c1));
            }
        }
        let mut fac = (dop853::SAFETY
            * super::super::controller::fast_exp2(-l2 / dop853::ERROR_ORDER))
        .clamp(dop853::MIN_FACTOR, dop853::MAX_FACTOR);
        if self.rejected8 {
            fac = fac.min(1.0);
        }
        self.rejected8 = false;
        let hn = h * fac;
        // A step shortened to land on a break does not shrink the proposal.
        self.h8 = if a.hits { hn.max(self.h8) } else { hn };
        Ok(())
    }
}
