//! The stick-slip driver: the [`Integrator`] and its shared state, planning and restarts.
//! Each method's step path is its own room: `step5` (DOPRI5: the step-by-step interface,
//! batched lanes, exhaustive event location) and `step8` (DOP853 on event-free stretches,
//! handing suspect steps to DOPRI5); `contact` holds the stick/slip event logic (masks,
//! event detection on the dense output, restarts exactly on the switching manifold, Zeno
//! detection) and `segment` what observers receive.

mod contact;
mod segment;
mod step5;
mod step8;

pub use contact::ZenoGuard;
pub use segment::{DenseRef, NoObserver, Observer, Polled, Sample, Segment};
pub use step5::compute_lanes;

use super::controller::{initial_step, PiController};
use super::dopri::State;
use super::excitation::{Excitation, Forcing};
use super::model::{Mode, Model};
use crate::error::{invalid, positive, QzsError, Result};
use crate::model::params::Isolator;
use contact::Mask;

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
        if !(self.rtol.is_finite() && self.rtol >= 1e-14 && self.rtol < 1.0) {
            return invalid("rtol", self.rtol, "1e-14 <= rtol < 1");
        }
        positive("atol", self.atol, "0 < atol < inf [m, m/s]")?;
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return invalid("max_step", self.max_step, "0 < max_step <= inf [s]");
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

/// One planned step attempt of an [`Integrator`] (see [`Integrator::begin`]): where it starts,
/// its size and the right-hand side it integrates.
#[derive(Debug, Clone, Copy, Default)]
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

impl Attempt {
    /// End of the step: the break it was shortened to land on, or t0 + h.
    #[inline(always)]
    fn t1(&self) -> f64 {
        if self.hits {
            self.brk
        } else {
            self.t0 + self.h
        }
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
    /// The DOP853 path's state (see `step8`).
    hi: step8::HighOrder,
    /// (t, sin, cos) of the harmonic phase at t, kept for the next attempt from t: a retry
    /// after a rejection, or the step after an accepted DOP853 step (whose end phase is
    /// rotated from its start by a series accurate to an ulp; `phase_rotations` in a row at
    /// most, then the phase is computed afresh).
    phase_at: Option<(f64, f64, f64)>,
    phase_rotations: u32,
}

impl Integrator {
    /// A stuck start at t = 0 (u, u', w given; the mode is chosen consistently: a state beyond
    /// the slip threshold is refused).
    pub fn new(iso: &Isolator, exc: Excitation, opts: Options, init: InitialState) -> Result<Self> {
        opts.validate()?;
        let model = Model::new(iso)?;
        for (name, v) in [("u0", init.u), ("v0", init.v), ("w0", init.w)] {
            if !v.is_finite() {
                return invalid(name, v, "finite initial state");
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
            hi: step8::HighOrder::new(&model),
            phase_at: None,
            phase_rotations: 0,
        };
        if model.has_friction() && !model.iso.is_symmetric() {
            // Static load: with static_load >= slip_force (the payload slides; always so at
            // rest) an initial stretch outside [s_dn, s_up] snaps the massless slider onto the
            // threshold passed; below the slip force such a start is refused, as without a load
            // (beyond the threshold by rounding, 1e-12 of the force scale, it is snapped). Then
            // the mode is decided as after a threshold event.
            let f = model.g(init.u - it.w);
            let sigma = if f >= model.f_up {
                1
            } else if f <= model.f_dn {
                -1
            } else {
                0
            };
            if sigma != 0 {
                let sg = sigma as f64;
                let level = model.slip_level(sg);
                if f != level {
                    let beyond = (f - level).abs() > 1e-12 * model.f_scale;
                    if model.bistable() || (beyond && model.iso.static_load < model.sf) {
                        const ALLOWED: &str = "a spring deflection with static_load - \
                            slip_force <= g(u0 - w0) <= static_load + slip_force";
                        return invalid("u0 - w0", init.u - it.w, ALLOWED);
                    }
                    it.w = init.u - model.threshold_s(sg);
                }
                it.on_threshold(sigma)?;
            }
        } else if model.has_friction() {
            let f = model.g(init.u - it.w);
            if f.abs() > model.sf * (1.0 + 1e-12) {
                return invalid(
                    "u0 - w0",
                    init.u - it.w,
                    "a spring deflection with |g(u0 - w0)| <= slip_force",
                );
            }
            if f.abs() >= model.sf {
                // Start on the threshold: decide the mode as after a threshold event.
                let sigma = if f > 0.0 { 1 } else { -1 };
                it.on_threshold(sigma)?;
            }
        }
        it.k1 = it.rhs_now();
        let (y0, f0, o) = (it.y, it.k1, it.opts);
        it.h = initial_step(y0, f0, o.rtol, o.atol, o.max_step, |h0, y1| {
            it.rhs(it.t + h0, y1)
        });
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

    /// Replaces the excitation from the current time on (state kept).
    pub fn set_excitation(&mut self, exc: Excitation) {
        self.exc = exc;
        self.hi.ctrl.forget_bound();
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
        self.hi.dp5_until -= self.t;
        self.t = 0.0;
        self.exc = exc;
        self.phase_at = None;
        self.k1 = self.rhs_now();
    }

    /// Sets the relative velocity (e.g. to keep the mass's absolute velocity continuous when
    /// the base velocity jumps) and re-selects a consistent mode.
    pub fn set_velocity(&mut self, v: f64) -> Result<()> {
        if !v.is_finite() {
            return invalid("v", v, "finite velocity");
        }
        self.y[1] = v;
        self.hi.ctrl.forget_bound();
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

    /// f(t, y) in the current mode (counted).
    #[inline]
    fn rhs(&mut self, t: f64, y: State) -> State {
        self.stats.rhs_evals += 1;
        let base = self.exc.acc(t);
        [
            y[1],
            self.model.stage_accel(self.mode, y[0], self.w, y[1], base),
        ]
    }

    /// f at the current state.
    #[inline]
    fn rhs_now(&mut self) -> State {
        self.rhs(self.t, self.y)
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
        check_steps(&self.model.iso, span, fs, left).map_err(|detail| self.error(detail))
    }

    /// An integration error at the current time and step size.
    fn error(&self, detail: String) -> QzsError {
        QzsError::Integration {
            t: self.t,
            h: self.h,
            detail,
        }
    }

    /// Validates `t_stop` for an advance and checks the work it needs (see `check_work`);
    /// returns it clipped to the excitation's end. Drive the steps with [`Integrator::begin`],
    /// [`Integrator::compute`] (or a batched [`dopri::step_lanes`]) and
    /// [`Integrator::finish`]: that is [`Integrator::advance`] taken apart, so that independent
    /// integrators can compute their steps together.
    pub fn start(&self, t_stop: f64) -> Result<f64> {
        if !(t_stop.is_finite()) || t_stop > self.exc.t_max() * (1.0 + 1e-12) {
            return invalid(
                "t_end",
                t_stop,
                "finite and not beyond the last sample of the excitation [s]",
            );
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
            return Err(self.error(format!(
                "max_steps = {} reached; raise max_steps or loosen rtol",
                self.opts.max_steps
            )));
        }
        let planned = self.exc.sampled_plan(self.t);
        let brk = match planned {
            Some((b, _)) => b,
            None => self.exc.next_break(self.t),
        }
        .min(t_stop);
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
        let forcing = match planned {
            Some((_, f)) => f,
            None => {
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
                forcing
            }
        };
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

    /// The accepted step of attempt `a`, whole (no event in it), of either method: handed to
    /// `obs` as one segment over `dense` with the exact end state `y1` and derivative
    /// `f1 = f(t1, y1)`, and the integrator moved to its end.
    #[inline(always)]
    fn commit_step<O: Observer>(
        &mut self,
        a: &Attempt,
        dense: DenseRef<'_>,
        y1: State,
        f1: State,
        obs: &mut O,
    ) -> Result<()> {
        let t1 = a.t1();
        self.emit(dense, t1, &a.forcing, Some((y1, f1)), obs)?;
        if a.hits && a.brk < a.t_stop {
            self.stats.breaks += 1;
        }
        self.t = t1;
        self.y = y1;
        self.k1 = f1;
        self.mask = self.mask_after_step();
        Ok(())
    }

    /// Hands the segment [t, t1] of the current step (dense output `dense`, base acceleration
    /// `forcing`; `end` the exact end state and derivative when it is the whole step) to `obs`
    /// and counts its slip time.
    #[inline(always)]
    fn emit<O: Observer>(
        &mut self,
        dense: DenseRef<'_>,
        t1: f64,
        forcing: &Forcing,
        end: Option<(State, State)>,
        obs: &mut O,
    ) -> Result<()> {
        let seg = Segment {
            dense,
            forcing,
            t0: self.t,
            t1,
            mode: self.mode,
            w: self.w,
            s_frozen: self.s_frozen,
            model: &self.model,
            exc: &self.exc,
            end,
        };
        obs.segment(&seg)?;
        if self.mode != Mode::Stick {
            self.stats.slip_time += t1 - self.t;
        }
        Ok(())
    }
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
