//! What an [`Observer`] receives: one accepted (possibly event-truncated) step as a
//! [`Segment`] over the dense output of either method.

use super::super::dop853::Dense8;
use super::super::dopri::{Dense, State};
use super::super::excitation::{Excitation, Forcing};
use super::super::model::{Mode, Model};
use crate::error::Result;

/// Values at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub u: f64,
    pub v: f64,
    pub w: f64,
    pub force: f64,
    /// Absolute acceleration of the mass -(c u' + F)/m [m/s^2].
    pub acc: f64,
    pub slipping: bool,
}

/// One accepted (possibly event-truncated) step, handed to observers.
#[derive(Debug, Clone, Copy)]
pub struct Segment<'a> {
    pub dense: DenseRef<'a>,
    pub t0: f64,
    pub t1: f64,
    pub mode: Mode,
    /// Slip in stick [m].
    pub w: f64,
    /// Frozen spring deflection in slip [m].
    pub s_frozen: f64,
    pub model: &'a Model,
    pub exc: &'a Excitation,
    /// Base acceleration over this segment.
    pub forcing: &'a Forcing,
    /// When the segment is a whole step (not cut short by an event): its end state y1 and
    /// derivative f(t1, y1), exact rather than interpolated.
    pub end: Option<(State, State)>,
}

/// The dense output of the step a segment belongs to.
#[derive(Debug, Clone, Copy)]
pub enum DenseRef<'a> {
    Dopri5(&'a Dense),
    Dop853(&'a Dense8),
}

impl DenseRef<'_> {
    /// Component `c` at theta.
    #[inline]
    pub fn comp(&self, c: usize, th: f64) -> f64 {
        match self {
            DenseRef::Dopri5(d) => d.comp(c, th),
            DenseRef::Dop853(d) => d.comp(c, th),
        }
    }

    /// Both components at theta.
    #[inline]
    pub fn eval(&self, th: f64) -> State {
        match self {
            DenseRef::Dopri5(d) => d.eval(th),
            DenseRef::Dop853(d) => d.eval(th),
        }
    }

    /// theta of time t (not clamped).
    #[inline]
    pub fn theta(&self, t: f64) -> f64 {
        match self {
            DenseRef::Dopri5(d) => d.theta(t),
            DenseRef::Dop853(d) => d.theta(t),
        }
    }

    /// Both components at time t: `eval(theta(t))`, bit for bit (see [`Dense::eval_at`]).
    #[inline(always)]
    pub fn eval_at(&self, t: f64) -> State {
        match self {
            DenseRef::Dopri5(d) => d.eval_at(t),
            DenseRef::Dop853(d) => d.eval(d.theta(t)),
        }
    }
}

impl Segment<'_> {
    /// Base displacement z(t) for t in the segment [m] (harmonic: from the step's rotated phase,
    /// no libm call).
    #[inline(always)]
    pub fn base_disp(&self, t: f64) -> f64 {
        match *self.exc {
            Excitation::Harmonic { z, .. } => z * self.forcing.phase_sin_cos(t).0,
            Excitation::Sampled(_) => self.exc.disp(t),
        }
    }

    /// (u, absolute acceleration) at t in [t0, t1]: at t == t1 of a whole step from the step's
    /// end state and derivative (no interpolation, no spring-force evaluation; the
    /// acceleration to the rounding of the base acceleration), otherwise as [`Segment::sample`].
    #[inline]
    pub fn u_acc(&self, t: f64) -> (f64, f64) {
        match self.end {
            Some((y1, f1)) if t == self.t1 => (y1[0], f1[1] + self.forcing.acc(t)),
            _ => {
                let s = self.sample(t);
                (s.u, s.acc)
            }
        }
    }

    /// State and derived quantities at t in [t0, t1].
    #[inline(always)]
    pub fn sample(&self, t: f64) -> Sample {
        self.sample_of(self.dense.eval_at(t))
    }

    /// [`Segment::sample`] of the dense-output state `[u, v]` at some time of the segment.
    #[inline(always)]
    pub fn sample_of(&self, [u, v]: State) -> Sample {
        let (w, force) = match self.mode {
            // Clamped to the friction cone: stuck, |g(u - w)| <= slip_force holds for the
            // exact state, and u - w carries a rounding error of ulp(u), which exceeds the
            // cone by ulp(u)/d relative when the slip deflection d is only a few thousand
            // ulps of |u| (a tiny slip force on a drifting mass). No-op without friction.
            Mode::Stick => (
                self.w,
                self.model
                    .g(u - self.w)
                    .clamp(self.model.f_dn, self.model.f_up),
            ),
            m => (u - self.s_frozen, self.model.slip_level(m.sign())),
        };
        Sample {
            u,
            v,
            w,
            force,
            acc: -(self.model.c * v + force) * self.model.inv_m - self.model.dw_m(),
            slipping: self.mode != Mode::Stick,
        }
    }
}

/// Receives every accepted segment in time order.
pub trait Observer {
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()>;

    /// Whether the observer reads the dense output of the segments it is given now (false
    /// lets a DOP853 step of a frictionless model skip its three dense-output stages; a
    /// segment's `dense` must then not be read).
    fn needs_dense(&self) -> bool {
        true
    }
}

/// Wraps an observer and calls `check` about every `interval` of wall time (tested every 1024
/// segments, so the clock costs nothing measurable): the hook through which bindings poll for
/// Ctrl-C during long runs without putting any Python into the core.
pub struct Polled<'a, O, F> {
    inner: &'a mut O,
    check: F,
    interval: std::time::Duration,
    count: u32,
    last: std::time::Instant,
}

impl<'a, O: Observer, F: FnMut() -> Result<()>> Polled<'a, O, F> {
    pub fn new(inner: &'a mut O, interval: std::time::Duration, check: F) -> Self {
        Polled {
            inner,
            check,
            interval,
            count: 0,
            last: std::time::Instant::now(),
        }
    }
}

impl<O: Observer, F: FnMut() -> Result<()>> Observer for Polled<'_, O, F> {
    fn needs_dense(&self) -> bool {
        self.inner.needs_dense()
    }

    #[inline(always)]
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        self.inner.segment(seg)?;
        self.count = self.count.wrapping_add(1);
        if self.count & 0x3FF == 0 && self.last.elapsed() >= self.interval {
            self.last = std::time::Instant::now();
            (self.check)()?;
        }
        Ok(())
    }
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {
    fn segment(&mut self, _seg: &Segment<'_>) -> Result<()> {
        Ok(())
    }

    fn needs_dense(&self) -> bool {
        false
    }
}
