//! The DOP853 step path of [`Integrator::advance`]: DOP853 (8(5,3)) attempts on stretches that
//! certainly hold no event, with the dense-output stability cap; a step that may hold an event
//! is handed to the DOPRI5 path (`step5`) for a while.

use super::super::controller::Dop853Controller;
use super::super::dop853::{self, Dense8};
use super::super::dopri::State;
use super::super::excitation::{Excitation, Forcing};
use super::super::model::{Mode, Model};
use super::super::tableau8;
use super::contact::Mask;
use super::{Attempt, DenseRef, Integrator, Method, Observer};
use crate::error::Result;

/// The state of the DOP853 path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct HighOrder {
    /// Step-size control of the DOP853 steps (proposal, stability cap).
    pub(super) ctrl: Dop853Controller,
    /// DOP853 resumes at this time (DOPRI5 handles the steps before it).
    pub(super) dp5_until: f64,
    /// Consecutive DOP853 steps handed to DOPRI5 (the DOPRI5 stretch doubles with each).
    pub(super) handed_run: u32,
}

impl HighOrder {
    /// For the isolator of `model`.
    pub(super) fn new(model: &Model) -> Self {
        HighOrder {
            ctrl: Dop853Controller::new(model),
            dp5_until: f64::NEG_INFINITY,
            handed_run: 0,
        }
    }
}

impl Integrator {
    pub fn advance<O: Observer>(&mut self, t_stop: f64, obs: &mut O) -> Result<()> {
        let t_stop = self.start(t_stop)?;
        let mut a = Attempt::default();
        if self.uses_dop853() {
            loop {
                if self.t >= self.hi.dp5_until && self.mask == Mask::None {
                    // A priori stability cap (see `dop853::DENSE_RADIUS`): the stiffness over
                    // the previous DOP853 step's stretch range (which holds the current state),
                    // or at the current stretch after any other step; the step checks it
                    // again on its own range.
                    let s_now = (self.y[0] - self.w).abs();
                    let hp = self.hi.ctrl.propose(self.h, self.mode, s_now);
                    if !self.plan(t_stop, hp, &mut a)? {
                        break;
                    }
                    self.step8(&a, obs)?;
                } else {
                    self.hi.ctrl.forget_bound();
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

    /// One DOP853 attempt `a` (planned with the DOP853 proposal): rejected (smaller proposal),
    /// handed to DOPRI5 when its dense output may hold an event, or accepted as one segment.
    fn step8<O: Observer>(&mut self, a: &Attempt, obs: &mut O) -> Result<()> {
        let model = &self.model;
        let (mode, w, fo) = (a.mode, a.w, a.forcing);
        let (st, sa) = (model.stage(), model.slip_accel(mode));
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
            [y[1], st.accel(mode, sa, y[0], w, y[1], base[i])]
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
        if s.err.is_nan() || s.err > 1.0 {
            self.stats.rejected += 1;
            self.hi.ctrl.reject(h, s.err);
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
                let r = e0.sqrt()
                    + (fo.acc_bound(a.t0, h) + model.dw_m().abs())
                        * h
                        * std::f64::consts::FRAC_1_SQRT_2;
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
        // of the step (end points, and the Bernstein bounds of the dense output when computed,
        // which the event test below reuses). A step beyond it is done again at
        // h = DENSE_RADIUS / rho (its error estimate was fine, so no caution flag for the
        // controller).
        let b0 = match (&d8, self.mode) {
            (Some(d), Mode::Stick) => Some(d.bounds(0)),
            _ => None,
        };
        let k_m = match self.mode {
            Mode::Stick => {
                let w = self.w;
                let mut sm = (a.y0[0] - w).abs().max((s.y1[0] - w).abs());
                if let Some((lo, hi)) = b0 {
                    sm = sm.max((lo - w).abs()).max((hi - w).abs());
                }
                self.hi.ctrl.stiffness_bound(self.mode, sm)
            }
            _ => 0.0,
        };
        if self.hi.ctrl.beyond_cap(h, k_m) {
            self.stats.rejected += 1;
            return Ok(());
        }
        if check {
            let d = d8.as_ref().expect("dense output computed with friction");
            // The event test trusts the Bernstein bounds of this polynomial. After the cap
            // (h rho <= DENSE_RADIUS) the polynomial is within the step's own error of the
            // true solution: the dense output of the smooth part is of order 7 and the stiff
            // part is reproduced to 1 % of the stiff content the step carries (see
            // `dop853::DENSE_RADIUS`), which the error estimate bounds. So when these bounds
            // keep the polynomial off the threshold, a crossing of the true solution can only
            // be a grazing that passes the threshold by less than that error: the same
            // guarantee as DOPRI5's exhaustive location, which locates crossings of its own
            // quartic, itself within the step error of the true solution. Any step whose
            // bounds reach the threshold is handed to DOPRI5 below. (Tested by
            // `test_stick_slip_event_inside_long_dop853_steps`: peaks 1e-6..1e-3 above and
            // below the threshold inside DOP853 steps.)
            let bounds = |c: usize| match (c, b0) {
                (0, Some(b)) => b,
                _ => d.bounds(c),
            };
            if !self.quiet_within(bounds) {
                // May hold an event: DOPRI5 takes [t0, t0 + h] (and twice as long after each
                // further hand-over in a row, so that a contact hovering at the threshold
                // does not waste a DOP853 step every h), starting at a quarter of h.
                self.stats.handed += 1;
                self.hi.dp5_until = a.t0 + h * f64::from(1u32 << self.hi.handed_run.min(4));
                self.hi.handed_run += 1;
                self.h = self.ctrl.hand_over(h);
                return Ok(());
            }
        }
        self.hi.handed_run = 0;
        self.stats.accepted += 1;
        self.stats.high_order += 1;
        let dense8 = d8.unwrap_or(Dense8 {
            t0: a.t0,
            h,
            y0: a.y0,
            f: [[f64::NAN; 2]; 7],
        });
        self.commit_step(a, DenseRef::Dop853(&dense8), s.y1, s.k[12], obs)?;
        if let (Some((s1, c1)), false) = (end_phase, a.hits) {
            self.phase_rotations += 1;
            if self.phase_rotations < 256 {
                self.phase_at = Some((self.t, s1, c1));
            }
        }
        self.hi.ctrl.accept(h, s.err, a.hits, k_m);
        Ok(())
    }
}
