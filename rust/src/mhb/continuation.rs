//! n-dimensional pseudo-arc-length continuation of the multi-harmonic balance, in Rust.
//!
//! Scaled unknowns `y = (q / Z, omega / ws)`, `ws = (w_max - w_min) / 10`, residual scaled by
//! `kv Z` (as in the single-harmonic continuation). The unit tangent solves
//! `[J; t_prev] t = e_(n+1)`, which keeps `t . t_prev > 0`: the orientation is carried along the
//! branch through smooth folds and through the corners at the slip onset (no sign heuristics).
//! Step control: Newton iterations against a target and the angle between successive tangents
//! (a corner is passed by halving down to `4 ds_min`, where the angle test is waived).
//!
//! The branch starts at the single-harmonic solution of smallest amplitude at `w_min`
//! ([`crate::hb::Continuation::start`]) polished by Newton with H harmonics, and ends when it has
//! left the window for good (beyond `w_max`, omega increasing, stable, the relative motion
//! lagging the base by more than 134 degrees), or below `w_min` with omega decreasing, or at a
//! cap (points, omega_far, amplitude, step underflow), never by hanging.
//!
//! Special points (folds, slip onset/end, stability changes, peaks of the first-harmonic
//! transmissibilities) are refined by an Illinois iteration on the arc parameter of the
//! interval where their test function changes sign.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::{QzsError, Result};
use crate::hb::continuation::{Continuation as Hb1Continuation, SpecialKind, Status};
use crate::hb::Hb1;
use crate::mhb::aft::{half_peak_to_peak, Layout, Mhb, MhbEval};
use crate::model::params::Isolator;
use crate::poll::{self, Poll};

/// Newton convergence: last step (scaled, inf-norm, relative to max(1, |y|)) and scaled residual
/// |R| / (kv Z). 1e-9 is three orders below the AFT error at the default samples (~1e-6 kv Z)
/// and leaves room for the rounding of the march near non-smooth folds, where the augmented
/// Jacobian is ill-conditioned and Newton stalls at ~1e-9 (measured, slip force 2 N).
const TOL_STEP: f64 = 1e-10;
const TOL_RES: f64 = 1e-9;
const FAR_END_COS: f64 = -0.7;
const AMPLITUDE_CAP: f64 = 100.0;
/// |max Re| / omega at or below which a point is marginal (Hill eigenvalues of the linearised
/// 2(2H+1) problem are accurate to ~1e-12 relative; see the accuracy indicator).
pub const MARGINAL_TOL: f64 = 1e-9;

/// Options of the multi-harmonic continuation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MhbOptions {
    pub w_min: f64,
    pub w_max: f64,
    pub ds_initial: f64,
    pub ds_min: f64,
    pub ds_max: f64,
    pub max_angle: f64,
    pub max_points: usize,
    pub max_iter: usize,
    pub target_iter: usize,
    pub omega_far: f64,
    /// Hill stability per point (full harmonic set)?
    pub hill: bool,
    /// Refine special points?
    pub refine: bool,
}

impl MhbOptions {
    pub fn new(w_min: f64, w_max: f64) -> Self {
        MhbOptions {
            w_min,
            w_max,
            ds_initial: 0.02,
            ds_min: 1e-9,
            ds_max: 0.06,
            max_angle: 0.035,
            max_points: 20_000,
            max_iter: 12,
            target_iter: 4,
            omega_far: 50.0 * w_max,
            hill: true,
            refine: true,
        }
    }

    fn as_hb(&self) -> crate::hb::ContinuationOptions {
        crate::hb::ContinuationOptions {
            w_min: self.w_min,
            w_max: self.w_max,
            ds_initial: self.ds_initial,
            ds_min: self.ds_min,
            ds_max: self.ds_max,
            max_angle: self.max_angle,
            max_points: self.max_points,
            max_iter: self.max_iter,
            target_iter: self.target_iter,
            omega_far: self.omega_far,
            refine: self.refine,
        }
    }
}

/// One point of the branch.
#[derive(Debug, Clone)]
pub struct MhbPoint {
    /// Coefficients of x [m] (layout order) and omega [rad/s].
    pub q: Vec<f64>,
    pub omega: f64,
    /// Scaled unknowns and unit tangent.
    pub y: DVector<f64>,
    pub t: DVector<f64>,
    pub iterations: usize,
    /// The element never slips over the period.
    pub stuck: bool,
    /// (max u - min u)/2 [m].
    pub u_half_range: f64,
    /// Half peak-to-peak of x and of u [m].
    pub x_pp: f64,
    pub u_pp: f64,
    /// Hill: exponents [1/s] (largest Re first), max Re, accuracy indicator (NaN if not run).
    pub floquet: [Complex64; 2],
    pub max_re: f64,
    pub hill_accuracy: f64,
    /// Indicator of the exponent with the largest real part (the one deciding stability).
    pub hill_accuracy_dominant: f64,
    /// AFT sampling check: max |R| with 2N samples at this solution, over kv Z.
    pub aft_error: f64,
}

/// A special point.
#[derive(Debug, Clone)]
pub struct MhbSpecial {
    pub kind: SpecialKind,
    pub q: Vec<f64>,
    pub omega: f64,
    /// Index of the branch point just before it.
    pub index: usize,
    /// Located by refinement (false: the nearest branch point).
    pub refined: bool,
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MhbStats {
    pub steps_accepted: usize,
    pub steps_rejected: usize,
    pub newton_iterations: usize,
    pub evaluations: usize,
    pub refine_evaluations: usize,
}

/// The continued branch.
#[derive(Debug, Clone)]
pub struct MhbBranch {
    pub points: Vec<MhbPoint>,
    pub special: Vec<MhbSpecial>,
    pub status: Status,
    pub message: String,
    pub stats: MhbStats,
    pub omega_scale: f64,
    pub samples: usize,
}

struct Corr {
    y: DVector<f64>,
    iterations: usize,
    converged: bool,
    eval: Option<MhbEval>,
    js: DMatrix<f64>,
    residual: f64,
}

/// The scaled problem.
pub struct MhbContinuation {
    mhb: Mhb,
    /// The full-set problem for Hill (same samples), when the layout is odd-only.
    full: Option<Mhb>,
    /// The same layout with 2N samples (sampling check per point).
    fine: Mhb,
    ws: f64,
    rs: f64,
    evals: std::cell::Cell<usize>,
}

impl MhbContinuation {
    pub fn new(mhb: Mhb, omega_scale: f64) -> Result<Self> {
        if !(omega_scale.is_finite() && omega_scale > 0.0) {
            return Err(QzsError::InvalidParameter {
                name: "omega_scale",
                value: omega_scale,
                allowed: "0 < omega_scale < inf [rad/s]",
            });
        }
        let full = if mhb.layout().mean && mhb.layout().orders.len() == mhb.layout().max_order() {
            None
        } else {
            Some(Mhb::new(
                mhb.isolator(),
                mhb.z(),
                Layout::full(mhb.layout().max_order())?,
                mhb.samples(),
            )?)
        };
        let rs = mhb.isolator().kv * mhb.z();
        let fine = Mhb::new(
            mhb.isolator(),
            mhb.z(),
            mhb.layout().clone(),
            (2 * mhb.samples()).min(crate::mhb::aft::MAX_SAMPLES),
        )?;
        Ok(MhbContinuation {
            mhb,
            full,
            fine,
            ws: omega_scale,
            rs,
            evals: std::cell::Cell::new(0),
        })
    }

    pub fn mhb(&self) -> &Mhb {
        &self.mhb
    }

    fn n(&self) -> usize {
        self.mhb.len()
    }

    fn physical(&self, y: &DVector<f64>) -> (Vec<f64>, f64) {
        let n = self.n();
        let z = self.mhb.z();
        ((0..n).map(|i| y[i] * z).collect(), y[n] * self.ws)
    }

    fn eval(&self, y: &DVector<f64>) -> Result<(MhbEval, DVector<f64>, DMatrix<f64>)> {
        let n = self.n();
        let (q, w) = self.physical(y);
        let e = self.mhb.eval(&q, w)?;
        self.evals.set(self.evals.get() + 1);
        let z = self.mhb.z();
        let r = &e.r / self.rs;
        let mut js = e.jac.clone() * (z / self.rs);
        for i in 0..n {
            js[(i, n)] = e.jac[(i, n)] * self.ws / self.rs;
        }
        Ok((e, r, js))
    }

    /// Unit tangent with `t . t_prev > 0`.
    fn tangent(&self, js: &DMatrix<f64>, t_prev: &DVector<f64>) -> Option<DVector<f64>> {
        let n = self.n();
        let mut a = DMatrix::zeros(n + 1, n + 1);
        a.view_mut((0, 0), (n, n + 1)).copy_from(js);
        for j in 0..=n {
            a[(n, j)] = t_prev[j];
        }
        let mut b = DVector::zeros(n + 1);
        b[n] = 1.0;
        let t = a.lu().solve(&b)?;
        let nn = t.norm();
        if nn > 0.0 && nn.is_finite() {
            Some(t / nn)
        } else {
            None
        }
    }

    fn correct(
        &self,
        y0: &DVector<f64>,
        t: &DVector<f64>,
        y_pred: &DVector<f64>,
        max_iter: usize,
        poll: &mut Poll,
    ) -> Result<Corr> {
        let n = self.n();
        let mut y = y0.clone();
        let mut last = f64::INFINITY;
        let mut out = Corr {
            y: y.clone(),
            iterations: 0,
            converged: false,
            eval: None,
            js: DMatrix::zeros(n, n + 1),
            residual: f64::INFINITY,
        };
        for it in 0..=max_iter {
            poll.tick()?;
            let Ok((e, r, js)) = self.eval(&y) else {
                return Ok(out);
            };
            let g = t.dot(&(&y - y_pred));
            let rn = r.amax().max(g.abs());
            let done = it > 0 && last <= TOL_STEP * y.amax().max(1.0) && rn <= TOL_RES;
            out = Corr {
                y: y.clone(),
                iterations: it,
                converged: done,
                eval: Some(e),
                js: js.clone(),
                residual: rn,
            };
            if done || it == max_iter {
                return Ok(out);
            }
            let mut a = DMatrix::zeros(n + 1, n + 1);
            a.view_mut((0, 0), (n, n + 1)).copy_from(&js);
            for j in 0..=n {
                a[(n, j)] = t[j];
            }
            let mut b = DVector::zeros(n + 1);
            for i in 0..n {
                b[i] = -r[i];
            }
            b[n] = -g;
            let Some(dy) = a.lu().solve(&b) else {
                return Ok(out);
            };
            last = dy.amax();
            y += &dy;
            if !last.is_finite() || y[n] <= 0.0 {
                return Ok(out);
            }
        }
        Ok(out)
    }

    /// Damped Newton on R(q) = 0 at the fixed omega of `y0` (backtracking on |R|, at most 100
    /// iterations); returns the best iterate (the corrector then polishes and judges it).
    fn damped_start(&self, y0: DVector<f64>, poll: &mut Poll) -> Result<DVector<f64>> {
        let n = self.n();
        let mut y = y0;
        let Ok((_, mut r, mut js)) = self.eval(&y) else {
            return Ok(y);
        };
        for _ in 0..100 {
            let rn = r.amax();
            if rn <= TOL_RES {
                break;
            }
            let a = js.view((0, 0), (n, n)).into_owned();
            let Some(dq) = a.lu().solve(&(-&r)) else {
                break;
            };
            let mut lam = 1.0;
            let mut moved = false;
            for _ in 0..30 {
                poll.tick()?;
                let mut yt = y.clone();
                for i in 0..n {
                    yt[i] += lam * dq[i];
                }
                if let Ok((_, rt, jt)) = self.eval(&yt) {
                    if rt.amax() < rn {
                        y = yt;
                        r = rt;
                        js = jt;
                        moved = true;
                        break;
                    }
                }
                lam *= 0.5;
            }
            if !moved {
                break;
            }
        }
        Ok(y)
    }

    fn make_point(&self, c: &Corr, t: DVector<f64>, hill: bool) -> Result<MhbPoint> {
        let (q, w) = self.physical(&c.y);
        let e = c.eval.as_ref().ok_or_else(|| QzsError::NoConvergence {
            what: "corrector",
            detail: "no evaluation".into(),
        })?;
        let lay = self.mhb.layout();
        let uq = self.mhb.relative(&q);
        let ns = self.mhb.samples();
        let (floquet, max_re, acc) = if hill {
            let iso = self.mhb.isolator();
            let f = match &self.full {
                None => hill_on(lay, e, iso.m, self.mhb.c(), w, false)?,
                Some(full) => {
                    let qf = embed(lay, full.layout(), &q);
                    let ef = full.eval(&qf, w)?;
                    hill_on(full.layout(), &ef, iso.m, self.mhb.c(), w, !lay.mean)?
                }
            };
            (f.exponents, f.max_re, f.accuracies)
        } else {
            let nan = Complex64::new(f64::NAN, f64::NAN);
            ([nan, nan], f64::NAN, [f64::NAN; 2])
        };
        let aft_error = self.fine.eval(&q, w)?.r.amax() / self.rs;
        Ok(MhbPoint {
            aft_error,
            x_pp: half_peak_to_peak(lay, &q, ns),
            u_pp: half_peak_to_peak(lay, &uq, ns),
            q,
            omega: w,
            y: c.y.clone(),
            t,
            iterations: c.iterations,
            stuck: e.stuck,
            u_half_range: 0.5 * (e.u_max - e.u_min),
            floquet,
            max_re,
            hill_accuracy: acc[0].max(acc[1]),
            hill_accuracy_dominant: acc[0],
        })
    }

    /// cos of the phase of the first harmonic of u against the base.
    fn cos_phase(&self, p: &MhbPoint) -> f64 {
        let lay = self.mhb.layout();
        match lay.sin_index(1) {
            Some(i) => {
                let (a, b) = (p.q[i] - self.mhb.z(), p.q[i + 1]);
                let u = a.hypot(b);
                if u > 0.0 {
                    a / u
                } else {
                    1.0
                }
            }
            None => 1.0,
        }
    }

    /// Runs the whole continuation.
    pub fn run(mhb: Mhb, opt: &MhbOptions) -> Result<MhbBranch> {
        Self::run_polled(mhb, opt, &mut Poll::never())
    }

    /// [`run`](Self::run) calling `check` about every 0.2 s of wall time (between corrector
    /// iterations, points and refinement steps); an error from it (e.g.
    /// [`QzsError::Interrupted`]) aborts the run and is returned.
    pub fn run_with_check(
        mhb: Mhb,
        opt: &MhbOptions,
        check: &mut dyn FnMut() -> Result<()>,
    ) -> Result<MhbBranch> {
        Self::run_polled(mhb, opt, &mut Poll::new(poll::INTERVAL, check))
    }

    /// [`run`](Self::run) with a caller-made [`Poll`] (any interval).
    pub fn run_polled(mhb: Mhb, opt: &MhbOptions, poll: &mut Poll) -> Result<MhbBranch> {
        opt.as_hb().validate()?;
        let iso: Isolator = *mhb.isolator();
        let z = mhb.z();
        let samples = mhb.samples();
        let cont = MhbContinuation::new(mhb, (opt.w_max - opt.w_min) / 10.0)?;
        let n = cont.n();
        // start: single-harmonic smallest-amplitude solution at w_min, embedded
        let hb = Hb1::new(&iso, z)?;
        let x1 = Hb1Continuation::new(hb, cont.ws)?.start(opt.w_min)?;
        let lay = cont.mhb.layout().clone();
        let i1 = lay.sin_index(1).ok_or(QzsError::InvalidParameter {
            name: "harmonics",
            value: 0.0,
            allowed: "a layout containing the first harmonic",
        })?;
        let mut y0 = DVector::zeros(n + 1);
        y0[i1] = x1[0] / z;
        y0[i1 + 1] = x1[1] / z;
        y0[n] = opt.w_min / cont.ws;
        let mut e_w = DVector::zeros(n + 1);
        e_w[n] = 1.0;
        // damped Newton at fixed omega first (the single-harmonic guess can be far off when the
        // higher harmonics are large), then the corrector for the converged evaluation
        let y0 = cont.damped_start(y0, poll)?;
        let c0 = cont.correct(&y0, &e_w, &y0, 4 * opt.max_iter, poll)?;
        if !c0.converged {
            return Err(QzsError::Newton {
                omega: opt.w_min,
                iterations: c0.iterations,
                residual: c0.residual,
                hint: "the multi-harmonic start point (from the single-harmonic solution at \
                       w_min) does not converge; try a different w_min or more samples"
                    .into(),
            });
        }
        let t0 = cont.tangent(&c0.js, &e_w).ok_or_else(|| QzsError::Newton {
            omega: opt.w_min,
            iterations: c0.iterations,
            residual: c0.residual,
            hint: "singular Jacobian at the start point (a fold at w_min); move w_min".into(),
        })?;
        let first = cont.make_point(&c0, t0, opt.hill)?;
        let mut stats = MhbStats::default();
        // Every periodic solution at w_min is (to the harmonic truncation) one of the roots of the
        // single-harmonic amplitude equation; the branch has left the window below w_min for good
        // once it has crossed omega = w_min that often.
        let n_min = Hb1Continuation::new(hb, cont.ws)?
            .count_solutions(opt.w_min)?
            .max(1);
        let linear = iso.kh == 0.0 && !iso.has_friction();
        let mut crossings = 1usize;
        let (mut points, mut status, mut message) = cont.trace(
            first.clone(),
            opt,
            n_min,
            linear,
            &mut crossings,
            &mut stats,
            poll,
        )?;
        if crossings < n_min && !linear {
            // several solutions at w_min: the branch also continues to lower frequencies from the
            // start (through a jump-up fold below w_min and back): traced backwards, prepended
            let mut b = first;
            b.t = -b.t;
            let (back, st, msg) =
                cont.trace(b, opt, n_min, linear, &mut crossings, &mut stats, poll)?;
            let mut all: Vec<MhbPoint> = back[1..]
                .iter()
                .rev()
                .map(|p| {
                    let mut r = p.clone();
                    r.t = -r.t;
                    r
                })
                .collect();
            all.append(&mut points);
            points = all;
            if st != Status::Complete {
                status = st;
                message = format!("backwards from w_min: {msg}");
            } else if status == Status::Complete {
                message = format!("{message}; backwards from w_min: {msg}");
            }
        }
        stats.evaluations = cont.evals.get();
        let mut br = MhbBranch {
            points,
            special: Vec::new(),
            status,
            message,
            stats,
            omega_scale: cont.ws,
            samples,
        };
        cont.special_points(&mut br, opt, poll)?;
        br.stats.evaluations = cont.evals.get();
        Ok(br)
    }

    /// Follows the branch from `first` along `first.t` until it leaves the window for good or
    /// a cap is hit.
    #[allow(clippy::too_many_arguments)]
    fn trace(
        &self,
        first: MhbPoint,
        opt: &MhbOptions,
        n_min: usize,
        linear: bool,
        crossings: &mut usize,
        stats: &mut MhbStats,
        poll: &mut Poll,
    ) -> Result<(Vec<MhbPoint>, Status, String)> {
        let cont = self;
        let n = cont.n();
        let z = cont.mhb.z();
        let iso = *cont.mhb.isolator();
        let mut points = vec![first];
        let mut ds = opt.ds_initial;
        let mut status = Status::PointCap;
        let mut message = format!(
            "stopped after max_points = {} points before the branch left the window; raise \
             max_points",
            opt.max_points
        );
        let mut guard = 0usize;
        while points.len() < opt.max_points {
            guard += 1;
            if guard > 20 * opt.max_points {
                break;
            }
            let p = points.last().expect("non-empty").clone();
            let pred = &p.y + &p.t * ds;
            let c = cont.correct(&pred, &p.t, &pred, opt.max_iter, poll)?;
            stats.newton_iterations += c.iterations;
            let tn = if c.converged {
                cont.tangent(&c.js, &p.t)
            } else {
                None
            };
            let mut ok = false;
            if let Some(tn) = tn {
                let ang = tn.dot(&p.t).clamp(-1.0, 1.0).acos();
                if ang <= opt.max_angle || ds <= 4.0 * opt.ds_min {
                    let fi = (opt.target_iter as f64 / c.iterations.max(1) as f64).clamp(0.5, 2.0);
                    let fa = if ang > 0.0 {
                        (0.8 * opt.max_angle / ang).clamp(0.5, 2.0)
                    } else {
                        2.0
                    };
                    points.push(cont.make_point(&c, tn, opt.hill)?);
                    stats.steps_accepted += 1;
                    let yw = [opt.w_min / cont.ws, opt.w_max / cont.ws];
                    let dist = (yw[0] - p.y[n]).max(p.y[n] - yw[1]).max(0.0);
                    let amp = (0..n).map(|i| p.y[i].abs()).fold(0.0, f64::max);
                    let ds_cap = opt.ds_max * (amp / 10.0).max(1.0) * (1.0 + dist);
                    ds = (ds * fi.min(fa)).min(ds_cap);
                    ok = true;
                }
            }
            if !ok {
                stats.steps_rejected += 1;
                ds *= 0.5;
                if ds < opt.ds_min {
                    status = Status::StepUnderflow;
                    message = format!(
                        "Newton failed with the smallest step ds = {:e} at omega = {} rad/s \
                         (residual {:e}); the branch may end at a singular point, or try more \
                         samples",
                        opt.ds_min, p.omega, c.residual
                    );
                    break;
                }
                continue;
            }
            let q = points.last().expect("non-empty");
            let pq = &points[points.len() - 2];
            if (pq.omega - opt.w_min) * (q.omega - opt.w_min) < 0.0 {
                *crossings += 1;
            }
            if q.omega > opt.omega_far {
                status = Status::OmegaCap;
                message = format!(
                    "the branch went beyond omega_far = {} rad/s without returning; raise \
                     omega_far to follow it further",
                    opt.omega_far
                );
                break;
            }
            if q.u_half_range > AMPLITUDE_CAP * z.max(iso.a) {
                status = Status::AmplitudeCap;
                message = format!(
                    "the relative amplitude exceeds {AMPLITUDE_CAP} max(Z, a) at omega = {} \
                     rad/s (unbounded resonance?); add damping or lower Z",
                    q.omega
                );
                break;
            }
            let stable = !opt.hill || q.max_re <= MARGINAL_TOL * q.omega;
            if q.omega > opt.w_max && q.t[n] > 0.0 && stable && cont.cos_phase(q) < FAR_END_COS {
                status = Status::Complete;
                message = "the branch left the window for good (beyond w_max on the \
                           post-resonance branch)"
                    .into();
                break;
            }
            if q.omega < 1e-3 * opt.w_min {
                status = Status::Complete;
                message =
                    "the branch left the window towards omega -> 0 (below w_min / 1000)".into();
                break;
            }
            if q.omega < opt.w_min && q.t[n] < 0.0 && (linear || *crossings >= n_min) {
                status = Status::Complete;
                message = format!(
                    "the branch left the window for good (below w_min after passing all {n_min} \
                     solution(s) at w_min)"
                );
                break;
            }
        }
        Ok((points, status, message))
    }

    fn special_points(&self, br: &mut MhbBranch, opt: &MhbOptions, poll: &mut Poll) -> Result<()> {
        let n = self.n();
        let lay = self.mhb.layout().clone();
        let Some(i1) = lay.sin_index(1) else {
            return Ok(());
        };
        let d = self.mhb.d();
        let zd = if d.is_finite() {
            d / self.mhb.z()
        } else {
            f64::INFINITY
        };
        // test functions of (point); sign changes mark special points
        type Test<'a> = Box<dyn Fn(&MhbPoint) -> f64 + 'a>;
        let tests: Vec<(Test, u8)> = vec![
            (Box::new(move |p: &MhbPoint| p.t[n]), 0),
            (
                // marginal counts as stable; an exponent passes exactly through 0 at a fold
                Box::new(move |p: &MhbPoint| {
                    let r = p.max_re / p.omega;
                    if r.is_nan() {
                        -1.0
                    } else {
                        r - MARGINAL_TOL
                    }
                }),
                1,
            ),
            (
                Box::new(move |p: &MhbPoint| p.y[i1] * p.t[i1] + p.y[i1 + 1] * p.t[i1 + 1]),
                2,
            ),
            (
                Box::new(move |p: &MhbPoint| (p.y[i1] - 1.0) * p.t[i1] + p.y[i1 + 1] * p.t[i1 + 1]),
                3,
            ),
            (
                Box::new(move |p: &MhbPoint| {
                    if zd.is_finite() {
                        p.u_half_range / self.mhb.z() - zd
                    } else {
                        -1.0
                    }
                }),
                4,
            ),
        ];
        let kind = |tag: u8, before: f64| match (tag, before > 0.0) {
            (0, true) => SpecialKind::FoldJumpDown,
            (0, false) => SpecialKind::FoldJumpUp,
            (1, true) => SpecialKind::StabilityGain,
            (1, false) => SpecialKind::StabilityLoss,
            (2, _) => SpecialKind::PeakTAbs,
            (3, _) => SpecialKind::PeakTRel,
            (_, true) => SpecialKind::SlipEnd,
            (_, false) => SpecialKind::SlipOnset,
        };
        let mut out = Vec::new();
        let pts = &br.points;
        for i in 0..pts.len().saturating_sub(1) {
            let (p, q) = (&pts[i], &pts[i + 1]);
            for (f, tag) in &tests {
                let (a, b) = (f(p), f(q));
                let max_only = *tag == 2 || *tag == 3;
                if a * b < 0.0 && (!max_only || a > 0.0) {
                    let refined = if opt.refine {
                        self.refine(p, q, f.as_ref(), a, b, opt, &mut br.stats, poll)?
                    } else {
                        None
                    };
                    let (qq, w, ok) = match refined {
                        Some((qq, w)) => (qq, w, true),
                        None => (q.q.clone(), q.omega, false),
                    };
                    out.push(MhbSpecial {
                        kind: kind(*tag, a),
                        q: qq,
                        omega: w,
                        index: i,
                        refined: ok,
                    });
                }
            }
        }
        br.special = out;
        Ok(())
    }

    /// Illinois iteration on the arc parameter between p and q.
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &self,
        p: &MhbPoint,
        q: &MhbPoint,
        f: &dyn Fn(&MhbPoint) -> f64,
        fa: f64,
        fb: f64,
        opt: &MhbOptions,
        stats: &mut MhbStats,
        poll: &mut Poll,
    ) -> Result<Option<(Vec<f64>, f64)>> {
        let t = &p.t;
        let dq = &q.y - &p.y;
        let s_end = t.dot(&dq);
        if s_end <= 0.0 {
            return Ok(None);
        }
        // Ok(None): no converged point at s (the refinement gives up, as before)
        let mut at = |s: f64| -> Result<Option<(f64, Vec<f64>, f64)>> {
            let guess = &p.y + &dq * (s / s_end);
            let pred = &p.y + t * s;
            let c = self.correct(&guess, t, &pred, 20, poll)?;
            if !c.converged {
                return Ok(None);
            }
            let Some(tn) = self.tangent(&c.js, t) else {
                return Ok(None);
            };
            let Ok(pt) = self.make_point(&c, tn, opt.hill) else {
                return Ok(None);
            };
            Ok(Some((f(&pt), pt.q.clone(), pt.omega)))
        };
        let (mut s0, mut f0, mut s1, mut f1) = (0.0, fa, s_end, fb);
        let mut best = None;
        let mut wprev = 2.0 * s_end;
        for _ in 0..60 {
            let w = (s1 - s0).abs();
            let mut s = s1 - f1 * (s1 - s0) / (f1 - f0);
            if !(s > s0.min(s1) && s < s0.max(s1)) || w > 0.5 * wprev {
                s = 0.5 * (s0 + s1);
            }
            wprev = w;
            let Some((fs, qq, om)) = at(s)? else {
                return Ok(None);
            };
            stats.refine_evaluations += 1;
            best = Some((qq, om));
            if fs == 0.0 {
                break;
            }
            if fs * f1 < 0.0 {
                s0 = s1;
                f0 = f1;
            } else {
                f0 *= 0.5;
            }
            s1 = s;
            f1 = fs;
            if (s1 - s0).abs() <= 1e-11 * s_end.max(1.0) {
                break;
            }
        }
        Ok(best)
    }
}

/// Hill on the evaluation `e` of `layout`. In stick-slip the mean offset of the slider is free
/// (a neutral drift: the true mean column of dR/dq vanishes, and the AFT residual carries a
/// gauge row instead); the mean coordinate is then slaved and contributes only the exponents
/// {0, -c/m} of the drift, so Hill runs on the orders k >= 1 without the mean.
///
/// `symmetric`: the solution has odd harmonics only (it came from the odd layout). Then the
/// full-set Jacobian is block diagonal between the odd orders and the even orders with the mean
/// (half-period symmetry, exact up to rounding on an even number of samples), and the two
/// blocks are solved separately: the union of their spectra is the spectrum, at a quarter of
/// the cost of the whole (2(2H+1))^3 Schur form.
fn hill_on(
    layout: &Layout,
    e: &MhbEval,
    m: f64,
    c: f64,
    w: f64,
    symmetric: bool,
) -> Result<crate::mhb::hill::HillFloquet> {
    use crate::mhb::hill::{hill_spectrum, select_exponents};
    let keep_mean = layout.mean && e.stuck;
    // index lists of the blocks
    let mut blocks: Vec<(Layout, Vec<usize>)> = Vec::new();
    let off = layout.offset();
    let split = |pred: &dyn Fn(usize) -> bool, mean: bool| -> (Layout, Vec<usize>) {
        let mut idx = Vec::new();
        let mut orders = Vec::new();
        if mean {
            idx.push(0);
        }
        for (i, &k) in layout.orders.iter().enumerate() {
            if pred(k) {
                orders.push(k);
                idx.push(off + 2 * i);
                idx.push(off + 2 * i + 1);
            }
        }
        (Layout { orders, mean }, idx)
    };
    if symmetric {
        blocks.push(split(&|k| k % 2 == 1, false));
        blocks.push(split(&|k| k % 2 == 0, keep_mean));
    } else {
        blocks.push(split(&|_| true, keep_mean));
    }
    let mut mu = Vec::new();
    for (lay, idx) in blocks {
        if idx.is_empty() {
            continue;
        }
        let nb = idx.len();
        let sub = DMatrix::from_fn(nb, nb, |i, j| e.jac[(idx[i], idx[j])]);
        mu.extend(hill_spectrum(&lay, &sub, m, c, w)?);
    }
    Ok(select_exponents(&mu, w))
}

/// Coefficients on layout `from` copied into layout `to` (missing orders zero).
pub fn embed(from: &Layout, to: &Layout, q: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; to.len()];
    if from.mean && to.mean {
        out[0] = q[0];
    }
    for (i, &k) in from.orders.iter().enumerate() {
        if let Some(j) = to.sin_index(k) {
            out[j] = q[from.offset() + 2 * i];
            out[j + 1] = q[from.offset() + 2 * i + 1];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hb::{Continuation, ContinuationOptions};
    use crate::mhb::aft::default_samples;

    /// A check that fails on its `n`-th call stops the run with that error, after exactly `n`
    /// calls; a check that always passes leaves the branch unchanged.
    #[test]
    fn check_error_aborts_the_run() {
        use crate::poll::Poll;
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let z = 0.055 * iso.a;
        let mk = || Mhb::new(&iso, z, Layout::odd(3).unwrap(), default_samples(3)).unwrap();
        let opt = MhbOptions::new(0.02 * wn, 0.6 * wn);
        let plain = MhbContinuation::run(mk(), &opt).unwrap();
        let mut calls = 0usize;
        let mut ok = || {
            calls += 1;
            Ok(())
        };
        let polled = MhbContinuation::run_polled(
            mk(),
            &opt,
            &mut Poll::new(std::time::Duration::ZERO, &mut ok),
        )
        .unwrap();
        assert_eq!(polled.points.len(), plain.points.len());
        assert_eq!(polled.special.len(), plain.special.len());
        assert_eq!(polled.stats, plain.stats);
        // at least once per corrector iteration
        assert!(calls >= plain.stats.newton_iterations, "{calls}");
        for n in [1, 5, calls / 2, calls] {
            let mut k = 0usize;
            let mut stop = || {
                k += 1;
                if k >= n {
                    Err(QzsError::Interrupted)
                } else {
                    Ok(())
                }
            };
            let r = MhbContinuation::run_polled(
                mk(),
                &opt,
                &mut Poll::new(std::time::Duration::ZERO, &mut stop),
            );
            assert!(matches!(r, Err(QzsError::Interrupted)), "n = {n}: {r:?}");
            assert_eq!(k, n);
        }
        // the 0.2 s entry point: a short run never reaches the first check
        let mut never = || Err(QzsError::Interrupted);
        let t = std::time::Instant::now();
        let r = MhbContinuation::run_with_check(mk(), &opt, &mut never);
        if t.elapsed() < crate::poll::INTERVAL {
            assert!(r.is_ok());
        }
    }

    #[test]
    fn table1_branch_h1_matches_closed_form_and_h7_close() {
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let z = 0.055 * iso.a;
        let hb = Hb1::new(&iso, z).unwrap();
        let b1 = Continuation::run(hb, &ContinuationOptions::new(0.02 * wn, 0.6 * wn)).unwrap();
        let folds1: Vec<f64> = b1
            .special
            .iter()
            .filter(|s| matches!(s.kind, SpecialKind::FoldJumpDown | SpecialKind::FoldJumpUp))
            .map(|s| s.omega / wn)
            .collect();
        for h in [1, 7] {
            let t = std::time::Instant::now();
            let mhb = Mhb::new(&iso, z, Layout::odd(h).unwrap(), default_samples(h)).unwrap();
            let br = MhbContinuation::run(mhb, &MhbOptions::new(0.02 * wn, 0.6 * wn)).unwrap();
            let folds: Vec<f64> = br
                .special
                .iter()
                .filter(|s| matches!(s.kind, SpecialKind::FoldJumpDown | SpecialKind::FoldJumpUp))
                .map(|s| s.omega / wn)
                .collect();
            eprintln!(
                "H={h}: {} points {:?} {:?} {:.1} ms folds {folds:?} (H1 closed form {folds1:?})",
                br.points.len(),
                br.status,
                br.stats,
                t.elapsed().as_secs_f64() * 1e3
            );
            for s in &br.special {
                eprintln!(
                    "  {:?} Omega={:.8} refined={}",
                    s.kind,
                    s.omega / wn,
                    s.refined
                );
            }
            assert_eq!(br.status, Status::Complete, "{}", br.message);
            assert_eq!(folds.len(), folds1.len());
            if h == 1 {
                for (a, b) in folds.iter().zip(&folds1) {
                    // AFT with 256 samples: force error ~5e-5 slip_force -> fold shift ~1e-5
                    assert!((a - b).abs() < 2e-4, "{a} vs {b}");
                }
            }
        }
    }
}
