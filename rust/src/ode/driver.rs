//! The stick-slip driver: one accept/reject loop around [`dopri::step`], event location on each
//! accepted step, a consistent restart exactly on the switching manifold, and Zeno detection.

use super::controller::{spectral_radius, stability_cap, within_radius, PiController};
use super::dop853::{self, Dense8};
use super::dopri::{self, Dense, State};
use super::events::{add_level_crossings, first_crossing, monotone_breaks, MAX_BREAKS};
use super::excitation::{sin_cos_short, sin_cos_small, Excitation, Forcing};
use super::model::{Mode, Model};
use super::tableau::{MIN_FACTOR, SAFETY};
use super::tableau8;
use crate::error::{QzsError, Result};
use crate::model::params::Isolator;

/// Error level below which the PI factor is certainly >= 1 (see `advance`).
const PI_NO_SHRINK: f64 = 0.06;

/// Integration options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Relative tolerance of the local error estimate.
    pub rtol: f64,
    /// Absolute tolerance (applied to u [m] and u' [m/s] alike).
    pub atol: f64,
    /// Largest step [s].
    pub max_step: f64,
    /// Largest number of attempted steps per `advance` call sequence (bounds every loop).
    pub max_steps: u64,
    /// Number of consecutive events without time progress (spacing below 1e-12 (1 + |t|) s)
    /// after which the run stops with a Zeno error.
    pub zeno_limit: u32,
    /// Keep a log of every event (time, state, modes) in [`Integrator::events`].
    pub log_events: bool,
    /// Integration method (see [`Method`]).
    pub method: Method,
}

/// Which Runge-Kutta pair integrates the smooth stretches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// DOP853 for a harmonic base (smooth forcing: about a quarter of the DOPRI5 steps at rtol
    /// 1e-8), DOPRI5 for a sampled one (steps end on every sample anyway, the kinks of the
    /// first-order hold cap the order).
    #[default]
    Auto,
    /// Dormand-Prince 5(4) throughout.
    Dopri5,
    /// DOP853 (8(5,3)) wherever its step certainly holds no event (Bernstein bounds of its
    /// degree-7 dense output); a step that may hold one is done again by DOPRI5, whose event
    /// location is exhaustive, and DOP853 resumes after it.
    Dop853,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rtol: 1e-8,
            atol: 1e-12,
            max_step: f64::INFINITY,
            max_steps: 2_000_000_000,
            zeno_limit: 64,
            log_events: false,
            method: Method::Auto,
        }
    }
}

impl Options {
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value, allowed| {
            Err(QzsError::InvalidParameter {
                name,
                value,
                allowed,
            })
        };
        if !(self.rtol.is_finite() && self.rtol >= 1e-14 && self.rtol < 1.0) {
            return bad("rtol", self.rtol, "1e-14 <= rtol < 1");
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return bad("atol", self.atol, "0 < atol < inf [m, m/s]");
        }
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return bad("max_step", self.max_step, "0 < max_step <= inf [s]");
        }
        Ok(())
    }
}

/// Per-run counts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    pub accepted: u64,
    pub rejected: u64,
    pub rhs_evals: u64,
    /// Stick -> slip switches.
    pub stick_to_slip: u64,
    /// Slip -> stick switches.
    pub slip_to_stick: u64,
    /// Events after which the mode was kept (grazing the slip threshold, or u' touching zero
    /// and turning back): located, restarted, no switch.
    pub kept: u64,
    /// Steps that ended on a sample time of the excitation (kinks of the first-order hold).
    pub breaks: u64,
    /// Total time spent slipping [s].
    pub slip_time: f64,
    /// Accepted DOP853 steps (included in `accepted`).
    pub high_order: u64,
    /// DOP853 steps handed to DOPRI5 because they might hold an event (not in `accepted`).
    pub handed: u64,
}

impl Stats {
    pub fn events(&self) -> u64 {
        self.stick_to_slip + self.slip_to_stick + self.kept
    }
}

/// Which event function is exactly zero at the current restart point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mask {
    None,
    StickPos,
    StickNeg,
    Slip,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Event {
    /// g(u - w) reached +slip_force (+1) or -slip_force (-1).
    Threshold(i8),
    /// u' reached zero in slip.
    VelocityZero,
}

/// One located event (logged with [`Options::log_events`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventRecord {
    pub t: f64,
    /// State after the restart (u' snapped to 0 at a slip -> stick switch).
    pub u: f64,
    pub v: f64,
    pub from: Mode,
    pub to: Mode,
}

/// Initial state: relative displacement u [m], velocity u' [m/s], slip w [m].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InitialState {
    pub u: f64,
    pub v: f64,
    pub w: f64,
}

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
}

impl Segment<'_> {
    /// Base displacement z(t) for t in the segment [m] (harmonic: from the step's rotated phase,
    /// no libm call).
    #[inline]
    pub fn base_disp(&self, t: f64) -> f64 {
        match *self.exc {
            Excitation::Harmonic { z, .. } => z * self.forcing.phase_sin_cos(t).0,
            Excitation::Sampled(_) => self.exc.vel_disp(t).1,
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
    #[inline]
    pub fn sample(&self, t: f64) -> Sample {
        let [u, v] = self.dense.eval(self.dense.theta(t));
        let (w, force) = match self.mode {
            // Clamped to the friction cone: stuck, |g(u - w)| <= slip_force holds for the
            // exact state, and u - w carries a rounding error of ulp(u), which exceeds the
            // cone by ulp(u)/d relative when the slip deflection d is only a few thousand
            // ulps of |u| (a tiny slip force on a drifting mass). No-op without friction.
            Mode::Stick => (
                self.w,
                self.model
                    .g(u - self.w)
                    .clamp(-self.model.sf, self.model.sf),
            ),
            m => (u - self.s_frozen, m.sign() * self.model.sf),
        };
        Sample {
            u,
            v,
            w,
            force,
            acc: -(self.model.c * v + force) * self.model.inv_m,
            slipping: self.mode != Mode::Stick,
        }
    }
}

/// One planned step attempt of an [`Integrator`] (see [`Integrator::begin`]): where it starts,
/// its size and the right-hand side it integrates.
#[derive(Debug, Clone, Copy)]
pub struct Attempt {
    pub t0: f64,
    pub y0: State,
    /// f(t0, y0) (FSAL).
    pub k1: State,
    pub h: f64,
    hits: bool,
    brk: f64,
    t_stop: f64,
    /// Base acceleration over the step.
    pub forcing: Forcing,
    /// Contact mode over the step; `w` is the slip in stick.
    pub mode: Mode,
    pub w: f64,
}

impl Default for Attempt {
    fn default() -> Self {
        Attempt {
            t0: 0.0,
            y0: [0.0; 2],
            k1: [0.0; 2],
            h: 0.0,
            hits: false,
            brk: 0.0,
            t_stop: 0.0,
            forcing: Forcing::Linear {
                t0: 0.0,
                a0: 0.0,
                slope: 0.0,
            },
            mode: Mode::Stick,
            w: 0.0,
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

    #[inline]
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

/// Event-located Dormand-Prince integrator of the stick-slip isolator.
#[derive(Debug, Clone)]
pub struct Integrator {
    model: Model,
    exc: Excitation,
    opts: Options,
    t: f64,
    y: State,
    mode: Mode,
    w: f64,
    s_frozen: f64,
    k1: State,
    h: f64,
    ctrl: PiController,
    mask: Mask,
    /// Rounding level of the masked event function (see [`Integrator::threshold_tol`]).
    mask_tol: f64,
    stats: Stats,
    zeno: ZenoGuard,
    steps: u64,
    log: Vec<EventRecord>,
    /// DOP853 step proposal [s] (NaN: not yet known).
    h8: f64,
    /// DOP853 resumes at this time (DOPRI5 handles the steps before it).
    dp5_until: f64,
    /// Consecutive DOP853 steps handed to DOPRI5 (the DOPRI5 stretch doubles with each).
    handed_run: u32,
    /// The last DOP853 attempt was rejected (no growth on the next).
    rejected8: bool,
    /// (t, sin, cos) of the harmonic phase at t, kept for the next attempt from t: a retry
    /// after a rejection, or the step after an accepted DOP853 step (whose end phase is
    /// rotated from its start by a series accurate to an ulp; `phase_rotations` in a row at
    /// most, then the phase is computed afresh).
    phase_at: Option<(f64, f64, f64)>,
    phase_rotations: u32,
    /// c/(2m) [1/s], |k(0)|/m [1/s^2], k(0) [N/m] and kh L0/a [N/m] (for the spectral radius
    /// bound of DOP853 steps).
    c_2m: f64,
    k0_abs_m: f64,
    k0: f64,
    kg: f64,
    /// Bound of |k|/m over the last accepted DOP853 step (its stretch range, end included:
    /// it covers the current state) [1/s^2]; NaN after any other step or a state change.
    k8_prev: f64,
}

impl Integrator {
    /// A stuck start at t = 0 (u, u', w given; the mode is chosen consistently: a state beyond
    /// the slip threshold is refused).
    pub fn new(iso: &Isolator, exc: Excitation, opts: Options, init: InitialState) -> Result<Self> {
        opts.validate()?;
        let model = Model::new(iso)?;
        for (name, v) in [("u0", init.u), ("v0", init.v), ("w0", init.w)] {
            if !v.is_finite() {
                return Err(QzsError::InvalidParameter {
                    name,
                    value: v,
                    allowed: "finite initial state",
                });
            }
        }
        let mut it = Integrator {
            model,
            exc,
            opts,
            t: 0.0,
            y: [init.u, init.v],
            mode: Mode::Stick,
            w: if model.has_friction() { init.w } else { 0.0 },
            s_frozen: 0.0,
            k1: [0.0; 2],
            h: 0.0,
            ctrl: PiController::default(),
            mask: Mask::None,
            mask_tol: 0.0,
            stats: Stats::default(),
            zeno: ZenoGuard::new(opts.zeno_limit),
            steps: 0,
            log: Vec::new(),
            h8: f64::NAN,
            dp5_until: f64::NEG_INFINITY,
            handed_run: 0,
            rejected8: false,
            phase_at: None,
            phase_rotations: 0,
            c_2m: 0.5 * iso.c() / iso.m,
            k0_abs_m: iso.k0().abs() / iso.m,
            k0: iso.k0(),
            kg: iso.kg(),
            k8_prev: f64::NAN,
        };
        if model.has_friction() {
            let f = model.g(init.u - it.w);
            if f.abs() > model.sf * (1.0 + 1e-12) {
                return Err(QzsError::InvalidParameter {
                    name: "u0 - w0",
                    value: init.u - it.w,
                    allowed: "a spring deflection with |g(u0 - w0)| <= slip_force",
                });
            }
            if f.abs() >= model.sf {
                // Start on the threshold: decide the mode as after a threshold event.
                let sigma = if f > 0.0 { 1 } else { -1 };
                it.on_threshold(sigma)?;
            }
        }
        it.k1 = it.rhs_now();
        it.h = it.initial_step();
        Ok(it)
    }

    pub fn t(&self) -> f64 {
        self.t
    }
    pub fn state(&self) -> State {
        self.y
    }
    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn options(&self) -> &Options {
        &self.opts
    }
    pub fn model(&self) -> &Model {
        &self.model
    }
    pub fn excitation(&self) -> &Excitation {
        &self.exc
    }
    pub fn stats(&self) -> &Stats {
        &self.stats
    }
    /// Logged events (empty unless [`Options::log_events`]).
    pub fn events(&self) -> &[EventRecord] {
        &self.log
    }
    /// Current slip w [m].
    pub fn w(&self) -> f64 {
        match self.mode {
            Mode::Stick => self.w,
            _ => self.y[0] - self.s_frozen,
        }
    }

    /// Slip in direction `sigma` (+1/-1) -> stick at the current state: the slip is frozen at
    /// w = u - s_frozen and the stick threshold on the side just left is masked (it is exactly
    /// zero here).
    fn enter_stick(&mut self, sigma: f64) {
        self.w = self.y[0] - self.s_frozen;
        self.mode = Mode::Stick;
        self.mask = if sigma > 0.0 {
            Mask::StickPos
        } else {
            Mask::StickNeg
        };
        self.mask_tol = self.threshold_tol();
        self.stats.slip_to_stick += 1;
    }

    /// Replaces the excitation from the current time on (state kept).
    pub fn set_excitation(&mut self, exc: Excitation) {
        self.exc = exc;
        self.k8_prev = f64::NAN;
        self.phase_at = None;
        self.k1 = self.rhs_now();
        self.ctrl.reset();
    }

    /// The excitation, replaced by a placeholder (call [`Integrator::restart_clock`] before
    /// advancing again): lets a stream reuse a chunk's sample buffer for the next chunk.
    pub fn take_excitation(&mut self) -> Excitation {
        std::mem::replace(
            &mut self.exc,
            Excitation::Harmonic {
                z: 0.0,
                omega: 1.0,
                t_ref: 0.0,
                phase: 0.0,
            },
        )
    }

    /// Restarts the clock at t = 0 with a new excitation, keeping state, mode and step size.
    /// The model is autonomous apart from the excitation, so a long sampled record can be
    /// streamed chunk by chunk (each chunk's first sample equal to the previous chunk's last,
    /// so the first-order hold stays continuous) in O(chunk) memory.
    pub fn restart_clock(&mut self, exc: Excitation) {
        self.zeno.shift(-self.t);
        self.dp5_until -= self.t;
        self.t = 0.0;
        self.exc = exc;
        self.phase_at = None;
        self.k1 = self.rhs_now();
    }

    /// Sets the relative velocity (e.g. to keep the mass's absolute velocity continuous when
    /// the base velocity jumps) and re-selects a consistent mode.
    pub fn set_velocity(&mut self, v: f64) -> Result<()> {
        if !v.is_finite() {
            return Err(QzsError::InvalidParameter {
                name: "v",
                value: v,
                allowed: "finite velocity",
            });
        }
        self.y[1] = v;
        self.k8_prev = f64::NAN;
        match self.mode {
            Mode::Stick => {}
            m => {
                let sigma = m.sign();
                if sigma * v <= 0.0 {
                    // The slip would reverse: stop slipping (as at a velocity zero, with v
                    // kept), unless v is exactly zero and the slip acceleration points outward.
                    let a =
                        self.model
                            .accel(0.0, self.model.g(self.s_frozen), self.exc.acc(self.t));
                    if v == 0.0 && sigma * a > 0.0 {
                        self.mask = Mask::Slip;
                    } else {
                        self.enter_stick(sigma);
                    }
                }
            }
        }
        self.k1 = self.rhs_now();
        self.ctrl.reset();
        Ok(())
    }

    #[inline]
    fn rhs_now(&mut self) -> State {
        self.stats.rhs_evals += 1;
        let base = self.exc.acc(self.t);
        [
            self.y[1],
            self.model
                .stage_accel(self.mode, self.y[0], self.w, self.y[1], base),
        ]
    }

    /// Hairer-Norsett-Wanner / scipy starting step.
    fn initial_step(&mut self) -> f64 {
        let (rtol, atol) = (self.opts.rtol, self.opts.atol);
        let y0 = self.y;
        let f0 = self.k1;
        let norm = |v: [f64; 2]| {
            let s0 = v[0] / (atol + y0[0].abs() * rtol);
            let s1 = v[1] / (atol + y0[1].abs() * rtol);
            (0.5 * (s0 * s0 + s1 * s1)).sqrt()
        };
        let d0 = norm(y0);
        let d1 = norm(f0);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let y1 = [y0[0] + h0 * f0[0], y0[1] + h0 * f0[1]];
        let base = self.exc.acc(self.t + h0);
        let f1 = [
            y1[1],
            self.model
                .stage_accel(self.mode, y1[0], self.w, y1[1], base),
        ];
        self.stats.rhs_evals += 1;
        let d2 = norm([f1[0] - f0[0], f1[1] - f0[1]]) / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(0.2)
        };
        (100.0 * h0).min(h1).min(self.opts.max_step)
    }

    /// Integrates to `t_stop`, handing every accepted segment to `obs`.
    /// Refuses up front a span that cannot be integrated within `max_steps`: an explicit
    /// method needs h |lambda| <~ 3.3 for stability, with |lambda| up to c/m or sqrt(k/m), and at
    /// least one step per excitation sample. Without this a stiff request (e.g. zeta = 1e12)
    /// would run for hours before hitting `max_steps`.
    fn check_work(&self, t_stop: f64) -> Result<()> {
        let span = (t_stop - self.t).max(0.0);
        let fs = match &self.exc {
            Excitation::Sampled(smp) => smp.fs(),
            Excitation::Harmonic { .. } => 0.0,
        };
        let left = self.opts.max_steps.saturating_sub(self.steps) as f64;
        check_steps(&self.model.iso, span, fs, left).map_err(|detail| QzsError::Integration {
            t: self.t,
            h: self.h,
            detail,
        })
    }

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
                    // A priori stability cap (see `dop853::DENSE_RADIUS`): the stiffness over
                    // the previous DOP853 step's stretch range (which holds the current state),
                    // or at the current stretch after any other step; the step checks it
                    // again on its own range.
                    let k_m = if self.k8_prev.is_nan() {
                        self.k8_m((self.y[0] - self.w).abs())
                    } else {
                        self.k8_prev
                    };
                    let hp = stability_cap(self.h8, self.c_2m, k_m, dop853::DENSE_RADIUS);
                    if !self.plan(t_stop, hp, &mut a)? {
                        break;
                    }
                    self.step8(&a, obs)?;
                } else {
                    self.k8_prev = f64::NAN;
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

    /// Upper bound of |k|/m over a step in the current mode on which the spring stretch stays
    /// within |u - w| <= s_max, for the spectral radius bound [`spectral_radius`](c/(2m), k/m)
    /// of the local Jacobian: in stick k = g'(u - w), and g'(s) = k(0) + (kh L0/a) f(|s|) with f
    /// increasing, so max |k| over |s| <= s_max is max(|k(0)|, |k(s_max)|) for a monotone and a
    /// bistable spring alike; in slip the spring force is constant (k = 0, rho = c/m).
    #[inline]
    fn k8_m(&self, s_max: f64) -> f64 {
        match self.mode {
            Mode::Stick => {
                // Isolator::stiffness with k(0) and kh L0/a precomputed, no mul_add (a library
                // call without a target FMA; this is on the path of every step).
                let a = self.model.iso.a;
                let s2 = s_max * s_max;
                let r = (s2 + a * a).sqrt();
                let k = self.k0 + self.kg * s2 * (r * r + r * a + a * a) / ((r + a) * r * r * r);
                (k.abs() * self.model.inv_m).max(self.k0_abs_m)
            }
            _ => 0.0,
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
        let l2 = super::controller::fast_log2(s.err.max(1e-30));
        if s.err.is_nan() || s.err > 1.0 {
            self.stats.rejected += 1;
            let fac = if s.err.is_finite() {
                (dop853::SAFETY * super::controller::fast_exp2(-l2 / dop853::ERROR_ORDER))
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
                self.k8_m(sm)
            }
            _ => 0.0,
        };
        if !within_radius(h, self.c_2m, k_m, dop853::DENSE_RADIUS * (1.0 + 1e-9)) {
            self.stats.rejected += 1;
            self.h8 = dop853::DENSE_RADIUS / spectral_radius(self.c_2m, k_m);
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
                self.dp5_until = a.t0 + h * f64::from(1u32 << self.handed_run.min(4));
                self.handed_run += 1;
                self.h = 0.25 * h;
                self.ctrl.reset();
                return Ok(());
            }
        }
        self.handed_run = 0;
        self.k8_prev = k_m;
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
        let mut fac = (dop853::SAFETY * super::controller::fast_exp2(-l2 / dop853::ERROR_ORDER))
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

    /// Validates `t_stop` for an advance and checks the work it needs (see `check_work`);
    /// returns it clipped to the excitation's end. Drive the steps with [`Integrator::begin`],
    /// [`Integrator::compute`] (or a batched [`dopri::step_lanes`]) and
    /// [`Integrator::finish`]: that is [`Integrator::advance`] taken apart, so that independent
    /// integrators can compute their steps together.
    pub fn start(&self, t_stop: f64) -> Result<f64> {
        if !(t_stop.is_finite()) || t_stop > self.exc.t_max() * (1.0 + 1e-12) {
            return Err(QzsError::InvalidParameter {
                name: "t_end",
                value: t_stop,
                allowed: "finite and not beyond the last sample of the excitation [s]",
            });
        }
        let t_stop = t_stop.min(self.exc.t_max());
        self.check_work(t_stop)?;
        Ok(t_stop)
    }

    /// Plans the next step attempt towards `t_stop` (as returned by [`Integrator::start`]) in
    /// `a`; false (and `a` untouched) when t_stop is reached.
    #[inline(always)]
    pub fn begin(&mut self, t_stop: f64, a: &mut Attempt) -> Result<bool> {
        self.plan(t_stop, self.h, a)
    }

    /// [`Integrator::begin`] with the step proposal `h_prop`.
    #[inline(always)]
    fn plan(&mut self, t_stop: f64, h_prop: f64, a: &mut Attempt) -> Result<bool> {
        if self.t >= t_stop {
            return Ok(false);
        }
        self.steps += 1;
        if self.steps > self.opts.max_steps {
            return Err(QzsError::Integration {
                t: self.t,
                h: self.h,
                detail: format!(
                    "max_steps = {} reached; raise max_steps or loosen rtol",
                    self.opts.max_steps
                ),
            });
        }
        let brk = self.exc.next_break(self.t).min(t_stop);
        let mut h = h_prop.min(self.opts.max_step);
        let mut hits = false;
        if self.t + h >= brk {
            h = brk - self.t;
            hits = true;
        }
        let h_min = 16.0 * f64::EPSILON * self.t.abs().max(1e-3);
        if (h.is_nan() || h <= h_min) && !hits {
            return Err(QzsError::Integration {
                t: self.t,
                h,
                detail: "step size underflow: the solution is not resolvable at this \
                         tolerance (check the excitation and parameters, or loosen rtol)"
                    .into(),
            });
        }
        let sc = match self.phase_at {
            Some((t, s, c)) if t == self.t => Some((s, c)),
            _ => None,
        };
        let forcing = self.exc.forcing_with(self.t, h, sc);
        if let Forcing::Harmonic { s0, c0, .. } = forcing {
            if sc.is_none() {
                self.phase_at = Some((self.t, s0, c0));
                self.phase_rotations = 0;
            }
        }
        *a = Attempt {
            t0: self.t,
            y0: self.y,
            k1: self.k1,
            h,
            hits,
            brk,
            t_stop,
            forcing,
            mode: self.mode,
            w: self.w,
        };
        Ok(true)
    }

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
        let (h, hits, brk, t_stop) = (a.h, a.hits, a.brk, a.t_stop);
        let fo = &a.forcing;
        self.stats.rhs_evals += 6;
        if r.err.is_nan() || r.err > 1.0 {
            self.stats.rejected += 1;
            let fac = if r.err.is_finite() {
                (SAFETY * r.err.powf(-0.2)).max(MIN_FACTOR)
            } else {
                MIN_FACTOR
            };
            self.h = h * fac;
            self.ctrl.rejected();
            return Ok(());
        }
        self.stats.accepted += 1;
        let t1 = if hits { brk } else { self.t + h };
        let ev = if self.quiet(&r.dense) {
            None
        } else {
            self.detect(&r.dense)?
        };
        match ev {
            None => {
                let seg = self.segment(&r.dense, self.t, t1, fo, Some(r));
                obs.segment(&seg)?;
                if self.mode != Mode::Stick {
                    self.stats.slip_time += t1 - self.t;
                }
                if hits && brk < t_stop {
                    self.stats.breaks += 1;
                }
                self.t = t1;
                self.y = r.y1;
                self.k1 = r.k7;
                self.mask = self.mask_after_step();
                // A step shortened to land on a break does not shrink the next one. When
                // err <= PI_NO_SHRINK the controller factor is >= 1 whatever its memory
                // (SAFETY err^-0.17 err_prev^0.04 >= 0.9 * 1.61 * 1e-4^0.04 >= 1), so the
                // kept proposal self.h >= h is already the answer up to growth that the
                // next break would clip anyway: skip the controller (it sits on the
                // critical path of the next step).
                if hits && r.err <= PI_NO_SHRINK {
                    self.ctrl.accepted_unchanged();
                } else {
                    let hn = self.ctrl.accept(h, r.err);
                    self.h = if hits { hn.max(self.h) } else { hn };
                }
            }
            Some((theta, ev)) => {
                let te = if theta >= 1.0 {
                    t1
                } else {
                    (self.t + theta * h).min(t1)
                };
                if te > self.t {
                    let seg = self.segment(&r.dense, self.t, te, fo, None);
                    obs.segment(&seg)?;
                    if self.mode != Mode::Stick {
                        self.stats.slip_time += te - self.t;
                    }
                }
                // Zeno / zero-progress detection.
                if let Some(n) = self.zeno.event(te) {
                    return Err(QzsError::Integration {
                        t: te,
                        h,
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
                self.y = if theta >= 1.0 {
                    r.y1
                } else {
                    r.dense.eval(theta)
                };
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
                self.ctrl.reset();
                // Keep h: the truncated step was accepted at its full length.
                self.h = h;
            }
        }
        Ok(())
    }

    fn segment<'a>(
        &'a self,
        dense: &'a Dense,
        t0: f64,
        t1: f64,
        forcing: &'a Forcing,
        step: Option<&'a dopri::StepResult>,
    ) -> Segment<'a> {
        Segment {
            dense: DenseRef::Dopri5(dense),
            forcing,
            t0,
            t1,
            mode: self.mode,
            w: self.w,
            s_frozen: self.s_frozen,
            model: &self.model,
            exc: &self.exc,
            end: step.map(|r| (r.y1, r.k7)),
        }
    }

    /// Restart after |g(u - w)| reached slip_force with sign sigma: slip in that direction if
    /// the velocity (or, at zero velocity, the slip acceleration) points outward, otherwise the
    /// contact only grazed the threshold and stays stuck.
    fn on_threshold(&mut self, sigma: i8) -> Result<()> {
        let sg = sigma as f64;
        let s = self.y[0] - self.w;
        let v = self.y[1];
        let k = self.model.iso.stiffness(s);
        if self.model.bistable() && k < 0.0 && v != 0.0 {
            return Err(QzsError::Integration {
                t: self.t,
                h: self.h,
                detail: format!(
                    "the bistable spring reached the slip force at deflection {s:e} m, in its \
                         negative-stiffness range: a massless spring in series with a slider has \
                         no consistent motion there; use slip_force = inf or a larger slip force"
                ),
            });
        }
        if sg * v > 0.0 {
            self.mode = if sigma > 0 {
                Mode::SlipPos
            } else {
                Mode::SlipNeg
            };
            self.s_frozen = self.threshold_deflection(s, sg);
            self.mask = Mask::None;
            self.stats.stick_to_slip += 1;
            return Ok(());
        }
        let a = self
            .model
            .accel(0.0, sg * self.model.sf, self.exc.acc(self.t));
        if sg * a > 0.0 {
            self.y[1] = 0.0;
            self.mode = if sigma > 0 {
                Mode::SlipPos
            } else {
                Mode::SlipNeg
            };
            self.s_frozen = self.threshold_deflection(s, sg);
            self.mask = Mask::Slip;
            self.stats.stick_to_slip += 1;
        } else {
            self.mask = if sigma > 0 {
                Mask::StickPos
            } else {
                Mask::StickNeg
            };
            self.mask_tol = self.threshold_tol();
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
    fn on_velocity_zero(&mut self) {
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
            return sg * m.d;
        }
        let mut x = s;
        for _ in 0..4 {
            let (g, k) = m.iso.force_and_stiffness(x);
            if k.abs() < 1e-12 * m.iso.kv {
                break;
            }
            let dx = (g - sg * m.sf) / k;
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
        16.0 * f64::EPSILON * (self.model.sf + k * (self.y[0].abs() + self.w.abs() + s.abs()))
    }

    /// The mask survives a step only while the state stays on its manifold within the
    /// rounding level (an equilibrium exactly on the slip threshold); otherwise it is cleared.
    fn mask_after_step(&self) -> Mask {
        let m = &self.model;
        let tol = self.mask_tol;
        match self.mask {
            Mask::None => Mask::None,
            Mask::StickPos if m.g(self.y[0] - self.w) - m.sf >= -tol => Mask::StickPos,
            Mask::StickNeg if -m.g(self.y[0] - self.w) - m.sf >= -tol => Mask::StickNeg,
            Mask::Slip if self.mode.sign() * self.y[1] <= 1e-3 * self.opts.atol => Mask::Slip,
            _ => Mask::None,
        }
    }

    /// True when the step certainly holds no event: no mask, and the Bernstein bounds of the
    /// quartic keep the spring deflection inside (-d, d) (stick; monotone spring) or the
    /// velocity away from zero (slip). The common case, kept inline; [`Integrator::detect`]
    /// does the rest (and repeats this test).
    #[inline(always)]
    fn quiet(&self, d: &Dense) -> bool {
        self.quiet_within(|c| d.bounds(c))
    }

    /// [`Integrator::quiet`] for a dense output whose component bounds `bounds` gives.
    #[inline(always)]
    fn quiet_within<B: Fn(usize) -> (f64, f64)>(&self, bounds: B) -> bool {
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
                hi - self.w < m.d && lo - self.w > -m.d
            }
            Mode::SlipPos => bounds(1).0 > 0.0,
            Mode::SlipNeg => bounds(1).1 < 0.0,
        }
    }

    /// First event in the step, as (theta, event).
    #[inline(never)]
    fn detect(&self, d: &Dense) -> Result<Option<(f64, Event)>> {
        let m = &self.model;
        if !m.has_friction() {
            return Ok(None);
        }
        let mut br = [0.0; MAX_BREAKS];
        match self.mode {
            Mode::Stick => {
                let w = self.w;
                let (lo, hi) = d.bounds(0);
                if self.mask == Mask::None {
                    let quiet = if m.bistable() {
                        let (gmn, gmx) = m.g_range(lo - w, hi - w);
                        gmx < m.sf && gmn > -m.sf
                    } else {
                        hi - w < m.d && lo - w > -m.d
                    };
                    if quiet {
                        return Ok(None);
                    }
                }
                let mut n = monotone_breaks(d, 0, &mut br);
                if m.bistable() {
                    n = add_level_crossings(d, 0, w + m.s_star, &mut br, n);
                    n = add_level_crossings(d, 0, w - m.s_star, &mut br, n);
                }
                let br = &br[..n];
                let tol = self.mask_tol;
                let lp = if self.mask == Mask::StickPos {
                    tol
                } else {
                    0.0
                };
                let ln = if self.mask == Mask::StickNeg {
                    tol
                } else {
                    0.0
                };
                let gp = first_crossing(|th| m.g(d.comp(0, th) - w) - m.sf, br, lp);
                let gn = first_crossing(|th| -m.g(d.comp(0, th) - w) - m.sf, br, ln);
                Ok(match (gp, gn) {
                    (Some(a), Some(b)) if b < a => Some((b, Event::Threshold(-1))),
                    (Some(a), _) => Some((a, Event::Threshold(1))),
                    (None, Some(b)) => Some((b, Event::Threshold(-1))),
                    (None, None) => None,
                })
            }
            mode => {
                let sigma = mode.sign();
                let (lo, hi) = d.bounds(1);
                if self.mask == Mask::None
                    && ((sigma > 0.0 && lo > 0.0) || (sigma < 0.0 && hi < 0.0))
                {
                    return Ok(None);
                }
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

/// The Dormand-Prince step of an attempt of an integrator of `model`.
#[inline(always)]
fn compute_one(model: &Model, rtol: f64, atol: f64, a: &Attempt) -> dopri::StepResult {
    let model = *model;
    let (mode, w, h) = (a.mode, a.w, a.h);
    // One monomorphised step per forcing kind keeps each right-hand side small enough
    // to be inlined into the stages.
    match a.forcing {
        Forcing::Linear { t0, a0, slope } => {
            let mut f = |t: f64, y: &State| -> State {
                [
                    y[1],
                    model.stage_accel(mode, y[0], w, y[1], a0 + slope * (t - t0)),
                ]
            };
            dopri::step(&mut f, a.t0, &a.y0, &a.k1, h, rtol, atol)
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
                harmonic_step(model, a, rtol, atol, rot, sin_cos_short)
            } else {
                harmonic_step(model, a, rtol, atol, rot, sin_cos_small)
            }
        }
        fo @ Forcing::Harmonic { .. } => {
            let mut f = |t: f64, y: &State| -> State {
                [y[1], model.stage_accel(mode, y[0], w, y[1], fo.acc(t))]
            };
            dopri::step(&mut f, a.t0, &a.y0, &a.k1, h, rtol, atol)
        }
    }
}

/// The step of an attempt under harmonic forcing -zw2 sin(phase), the phase rotated from the
/// step start by `series` (monomorphised per series, so each stage inlines it).
#[inline(always)]
fn harmonic_step<S: Fn(f64) -> (f64, f64)>(
    model: Model,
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
            model.stage_accel(mode, y[0], w, y[1], -zw2 * (s0 * cd + c0 * sd)),
        ]
    };
    dopri::step(&mut f, a.t0, &a.y0, &a.k1, a.h, rtol, atol)
}

/// Right-hand side of K lanes with sampled (linear) forcing.
struct LinearLanes<const K: usize> {
    m: Model,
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
            let lin = -(a0 + slope * (t[l] - t0)) - self.c_m * v;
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
        m: *model,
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

/// Lower bound on the steps needed to integrate `span` seconds of the isolator with an
/// excitation sampled at `fs` (0: harmonic): an explicit method needs h |lambda| <~ 3.3 for
/// stability, with |lambda| up to c/m or sqrt(k/m), and at least one step per sample. Err with
/// an explanation when it exceeds `budget` steps.
pub fn check_steps(
    iso: &Isolator,
    span: f64,
    fs: f64,
    budget: f64,
) -> std::result::Result<(), String> {
    let kmax = (iso.kv + iso.kh).max(iso.k0().abs());
    let (cm, wk) = (iso.c() / iso.m, (kmax / iso.m).sqrt());
    let est = (span * cm.max(wk) / 3.3).max(span * fs);
    if est > budget {
        return Err(format!(
            "about {est:.3e} steps are needed for {span:.6e} s (c/m = {cm:.3e} 1/s, \
             sqrt(k/m) = {wk:.3e} 1/s: explicit steps must stay below ~3.3 m/c and \
             ~3.3 sqrt(m/k); one step at least per sample at fs = {fs:.6e} Hz), more than \
             the {budget:.3e} left of max_steps; shorten the duration, reduce zeta or the \
             stiffness, or raise max_steps"
        ));
    }
    Ok(())
}
