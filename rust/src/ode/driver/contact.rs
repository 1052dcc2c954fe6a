//! Stick/slip contact logic shared by both step paths: which event function is masked at a
//! restart, the quiet-step tests and exhaustive event detection on a DOPRI5 dense output, the
//! mode switches that put the state exactly on the switching manifold, and Zeno detection.

use super::super::dopri::{Dense, State};
use super::super::events::{add_level_crossings, first_crossing, monotone_breaks, MAX_BREAKS};
use super::super::model::Mode;
use super::{Attempt, DenseRef, EventRecord, Integrator, Observer};
use crate::error::{QzsError, Result};

/// Which event function is exactly zero at the current restart point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Mask {
    None,
    StickPos,
    StickNeg,
    Slip,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Event {
    /// g(u - w) reached the upper slip level L + slip_force (+1) or the lower L - slip_force (-1).
    Threshold(i8),
    /// u' reached zero in slip.
    VelocityZero,
}

/// Detects Zeno-like event cascades: `limit` consecutive events either without time progress
/// (spacing <= 1e-12 (1 + |t|) s) or each less than half as far from its predecessor as that
/// one was from its own (spacings shrinking geometrically towards an accumulation point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZenoGuard {
    limit: u32,
    last_t: f64,
    last_gap: f64,
    stalled: u32,
    shrinking: u32,
}

impl ZenoGuard {
    pub fn new(limit: u32) -> Self {
        ZenoGuard {
            limit: limit.max(1),
            last_t: f64::NEG_INFINITY,
            last_gap: f64::INFINITY,
            stalled: 0,
            shrinking: 0,
        }
    }

    /// Moves the time origin (the last event time shifts by dt).
    pub fn shift(&mut self, dt: f64) {
        self.last_t += dt;
    }

    /// Registers an event at t; returns the cascade length when it reaches the limit.
    pub fn event(&mut self, t: f64) -> Option<u32> {
        let gap = t - self.last_t;
        if gap <= 1e-12 * (1.0 + t.abs()) {
            self.stalled += 1;
        } else {
            self.stalled = 0;
        }
        if gap < 0.5 * self.last_gap {
            self.shrinking += 1;
        } else {
            self.shrinking = 0;
        }
        self.last_t = t;
        self.last_gap = gap;
        let n = self.stalled.max(self.shrinking);
        (n >= self.limit).then_some(n)
    }
}

impl Integrator {
    /// Slip in direction `sigma` (+1/-1) -> stick at the current state: the slip is frozen at
    /// w = u - s_frozen and the stick threshold on the side just left is masked (it is exactly
    /// zero here).
    pub(super) fn enter_stick(&mut self, sigma: f64) {
        self.w = self.y[0] - self.s_frozen;
        self.mode = Mode::Stick;
        self.mask_stick(sigma);
        self.stats.slip_to_stick += 1;
    }

    /// Masks the stick threshold on the side `sg`, on which the current state lies.
    fn mask_stick(&mut self, sg: f64) {
        self.mask = if sg > 0.0 {
            Mask::StickPos
        } else {
            Mask::StickNeg
        };
        self.mask_tol = self.threshold_tol();
    }

    /// The event `ev` located at theta of the accepted DOPRI5 step of attempt `a` (dense
    /// output `d`, end state `y1`): hands the segment up to the event to `obs`, checks for a
    /// Zeno cascade, puts the state on the event and restarts in the mode the contact takes
    /// there (logged with [`super::Options::log_events`]).
    pub(super) fn restart_at_event<O: Observer>(
        &mut self,
        a: &Attempt,
        d: &Dense,
        y1: State,
        theta: f64,
        ev: Event,
        obs: &mut O,
    ) -> Result<()> {
        let t1 = a.t1();
        let te = if theta >= 1.0 {
            t1
        } else {
            (self.t + theta * a.h).min(t1)
        };
        if te > self.t {
            self.emit(DenseRef::Dopri5(d), te, &a.forcing, None, obs)?;
        }
        // Zeno / zero-progress detection.
        if let Some(n) = self.zeno.event(te) {
            return Err(QzsError::Integration {
                t: te,
                h: a.h,
                detail: format!(
                    "Zeno-like cascade: {n} stick/slip events without time \
                     progress or with geometrically shrinking spacing (mode {:?}, \
                     u = {:e} m, u' = {:e} m/s); the contact chatters on the slip \
                     threshold, add viscous damping or smooth the excitation",
                    self.mode, self.y[0], self.y[1]
                ),
            });
        }
        self.t = te;
        self.y = if theta >= 1.0 { y1 } else { d.eval(theta) };
        let from = self.mode;
        match ev {
            Event::Threshold(sigma) => self.on_threshold(sigma)?,
            Event::VelocityZero => self.on_velocity_zero(),
        }
        if self.opts.log_events {
            self.log.push(EventRecord {
                t: te,
                u: self.y[0],
                v: self.y[1],
                from,
                to: self.mode,
            });
        }
        self.k1 = self.rhs_now();
        Ok(())
    }

    /// Restart after |g(u - w)| reached slip_force with sign sigma: slip in that direction if
    /// the velocity (or, at zero velocity, the slip acceleration) points outward, otherwise the
    /// contact only grazed the threshold and stays stuck.
    pub(super) fn on_threshold(&mut self, sigma: i8) -> Result<()> {
        let sg = sigma as f64;
        let s = self.y[0] - self.w;
        let v = self.y[1];
        let k = self.model.iso.stiffness(s);
        if self.model.bistable() && k < 0.0 && v != 0.0 {
            return Err(self.error(format!(
                "the bistable spring reached the slip force at deflection {s:e} m, in its \
                 negative-stiffness range: a massless spring in series with a slider has no \
                 consistent motion there; use slip_force = inf or a larger slip force"
            )));
        }
        // The slip acceleration is looked at only when the velocity does not point outward.
        let outward = sg * v > 0.0;
        let accel = || {
            self.model
                .accel(0.0, self.model.slip_level(sg), self.exc.acc(self.t))
        };
        if outward || sg * accel() > 0.0 {
            if !outward {
                // Otherwise the slip starts at u' = 0 exactly (masked).
                self.y[1] = 0.0;
            }
            self.mode = if sigma > 0 {
                Mode::SlipPos
            } else {
                Mode::SlipNeg
            };
            self.s_frozen = self.threshold_deflection(s, sg);
            self.mask = if outward { Mask::None } else { Mask::Slip };
            self.stats.stick_to_slip += 1;
        } else {
            self.mask_stick(sg);
            self.stats.kept += 1;
        }
        Ok(())
    }

    /// Restart after u' reached zero in slip: the state is put exactly on u' = 0; the contact
    /// sticks if the stick acceleration (with F = g(s_frozen) = +-slip_force, on the boundary of
    /// the friction cone) moves the spring back inside the cone, otherwise u' only touched zero
    /// and the slip goes on. (A direct reversal slip+ -> slip- would need the stick force to
    /// leave the cone on the other side at once, impossible with a spring of finite stiffness:
    /// the force is continuous and equals +-slip_force here.)
    pub(super) fn on_velocity_zero(&mut self) {
        let sigma = self.mode.sign();
        self.y[1] = 0.0;
        let a = self
            .model
            .accel(0.0, self.model.g(self.s_frozen), self.exc.acc(self.t));
        if sigma * a <= 0.0 {
            self.enter_stick(sigma);
        } else {
            self.mask = Mask::Slip;
            self.stats.kept += 1;
        }
    }

    /// The deflection exactly on the threshold g(s) = sigma slip_force nearest to the located
    /// s: +-d for a monotone spring, Newton from s otherwise. The located state can be off the
    /// manifold by the rounding-level mask tolerance; freezing the exact deflection keeps that
    /// offset from propagating into the next restart (w moves by the same rounding amount).
    fn threshold_deflection(&self, s: f64, sg: f64) -> f64 {
        let m = &self.model;
        if !m.bistable() {
            return m.threshold_s(sg);
        }
        let mut x = s;
        for _ in 0..4 {
            let (g, k) = m.iso.force_and_stiffness(x);
            if k.abs() < 1e-12 * m.iso.kv {
                break;
            }
            let dx = (g - m.slip_level(sg)) / k;
            if !dx.is_finite() || dx.abs() > 1e-6 * (x.abs() + m.iso.a) {
                break;
            }
            x -= dx;
        }
        x
    }

    /// Rounding level of g(u - w) - slip_force at the current (stuck, on-threshold) state: the
    /// deflection s = u - w is a difference of numbers of size |u| + |w|, so it carries an
    /// error of a few ulps of that, times the stiffness, on top of a few ulps of slip_force.
    fn threshold_tol(&self) -> f64 {
        let s = self.y[0] - self.w;
        let k = self.model.iso.stiffness(s).abs();
        16.0 * f64::EPSILON * (self.model.f_scale + k * (self.y[0].abs() + self.w.abs() + s.abs()))
    }

    /// The mask survives a step only while the state stays on its manifold within the
    /// rounding level (an equilibrium exactly on the slip threshold); otherwise it is cleared.
    #[inline]
    pub(super) fn mask_after_step(&self) -> Mask {
        let m = &self.model;
        let tol = self.mask_tol;
        match self.mask {
            Mask::None => Mask::None,
            Mask::StickPos if m.g(self.y[0] - self.w) - m.f_up >= -tol => Mask::StickPos,
            Mask::StickNeg if m.f_dn - m.g(self.y[0] - self.w) >= -tol => Mask::StickNeg,
            Mask::Slip if self.mode.sign() * self.y[1] <= 1e-3 * self.opts.atol => Mask::Slip,
            _ => Mask::None,
        }
    }

    /// True when the step certainly holds no event: no mask, and the Bernstein bounds of the
    /// quartic keep the spring deflection inside (-d, d) (stick; monotone spring) or the
    /// velocity away from zero (slip). The common case, kept inline; [`Integrator::detect`]
    /// does the rest.
    #[inline(always)]
    pub(super) fn quiet(&self, d: &Dense) -> bool {
        self.quiet_within(|c| d.bounds(c))
    }

    /// [`Integrator::quiet`] for a dense output whose component bounds `bounds` gives.
    #[inline(always)]
    pub(super) fn quiet_within<B: Fn(usize) -> (f64, f64)>(&self, bounds: B) -> bool {
        let m = &self.model;
        if !m.has_friction() {
            return true;
        }
        if self.mask != Mask::None {
            return false;
        }
        match self.mode {
            Mode::Stick => {
                if m.bistable() {
                    return false;
                }
                let (lo, hi) = bounds(0);
                hi - self.w < m.s_up && lo - self.w > m.s_dn
            }
            Mode::SlipPos => bounds(1).0 > 0.0,
            Mode::SlipNeg => bounds(1).1 < 0.0,
        }
    }

    /// First event in the step, as (theta, event), for a step that is not
    /// [`Integrator::quiet`] (so with friction).
    #[inline(never)]
    pub(super) fn detect(&self, d: &Dense) -> Result<Option<(f64, Event)>> {
        let m = &self.model;
        let mut br = [0.0; MAX_BREAKS];
        match self.mode {
            Mode::Stick => {
                let w = self.w;
                if self.mask == Mask::None && m.bistable() {
                    // The quiet test of a bistable spring, on g itself.
                    let (lo, hi) = d.bounds(0);
                    let (gmn, gmx) = m.g_range(lo - w, hi - w);
                    if gmx < m.f_up && gmn > m.f_dn {
                        return Ok(None);
                    }
                }
                let mut n = monotone_breaks(d, 0, &mut br);
                if m.bistable() {
                    n = add_level_crossings(d, 0, w + m.s_star, &mut br, n);
                    n = add_level_crossings(d, 0, w - m.s_star, &mut br, n);
                }
                let br = &br[..n];
                // The rounding-level start of the masked side (see `first_crossing`).
                let level = |side| {
                    if self.mask == side {
                        self.mask_tol
                    } else {
                        0.0
                    }
                };
                let (lp, ln) = (level(Mask::StickPos), level(Mask::StickNeg));
                let gp = first_crossing(|th| m.g(d.comp(0, th) - w) - m.f_up, br, lp);
                let gn = first_crossing(|th| m.f_dn - m.g(d.comp(0, th) - w), br, ln);
                Ok(match (gp, gn) {
                    (Some(a), Some(b)) if b < a => Some((b, Event::Threshold(-1))),
                    (Some(a), _) => Some((a, Event::Threshold(1))),
                    (None, Some(b)) => Some((b, Event::Threshold(-1))),
                    (None, None) => None,
                })
            }
            mode => {
                let sigma = mode.sign();
                let n = monotone_breaks(d, 1, &mut br);
                // Velocity noise level after a restart at u' = 0.
                let lv = if self.mask == Mask::Slip {
                    1e-3 * self.opts.atol
                } else {
                    0.0
                };
                let r = first_crossing(|th| -sigma * d.comp(1, th), &br[..n], lv);
                Ok(r.map(|th| (th, Event::VelocityZero)))
            }
        }
    }
}
