//! The multi-harmonic balance as a branch problem of the continuation engine ([`crate::cont`]).
//!
//! Scaled unknowns `y = (q / Z, omega / ws)`, `ws = (w_max - w_min) / 10`, residual scaled by
//! `kv Z` (as in the single-harmonic continuation). The unit tangent solves
//! `[J; t_prev] t = e_(n+1)`, which keeps `t . t_prev > 0`: the orientation is carried along the
//! branch through smooth folds and through the corners at the slip onset (no sign heuristics).
//!
//! The corners at the slip onset/end are located exactly and inserted as branch points by the
//! engine's kink hooks, with one kink finder for both dense branches (this one and
//! [`crate::mhb::ratchet`]): a problem states its slip gap and the rest through `Corners`.
//!
//! The branch starts at the single-harmonic solution of smallest amplitude at `w_min`
//! ([`crate::hb::Continuation::start`]) polished by Newton with H harmonics.
//!
//! Special points (folds, stability changes, peaks of the first-harmonic transmissibilities)
//! are refined by the engine on the arc parameter of the interval where their test function
//! changes sign; the slip onset/end are the inserted corners.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::cont::{self, BranchProblem, Constraint, Kink, RunBranch, Test};
use crate::error::{invalid, QzsError, Result};
use crate::hb::continuation::Continuation as Hb1Continuation;
use crate::hb::Hb1;
use crate::mhb::aft::{extremes, Layout, Mhb, MhbEval};
use crate::model::params::Isolator;
use crate::poll::Poll;

pub use crate::cont::{SpecialKind, Status};

/// Newton convergence: scaled residual |R| / (kv Z). 1e-9 is three orders below the AFT error at
/// the default samples (~1e-6 kv Z) and leaves room for the rounding of the march near
/// non-smooth folds, where the augmented Jacobian is ill-conditioned and Newton stalls at ~1e-9
/// (measured, slip force 2 N).
const TOL_RES: f64 = 1e-9;

/// Options of the multi-harmonic continuation (the engine's; `hill` switches Hill per point).
pub type MhbOptions = cont::ContinuationOptions;
/// Counters.
pub type MhbStats = cont::Stats;

/// One point of a dense multi-harmonic branch; `X` is what a kind of branch adds (nothing on
/// the multi-harmonic branch, [`crate::mhb::ratchet::Drift`] on the ratchet branch).
#[derive(Debug, Clone)]
pub struct MhbPoint<X = ()> {
    /// Coefficients of x [m] (layout order) and omega [rad/s].
    pub q: Vec<f64>,
    pub omega: f64,
    /// Scaled unknowns and unit tangent.
    pub y: DVector<f64>,
    pub t: DVector<f64>,
    pub iterations: usize,
    /// The element never slips over the period.
    pub stuck: bool,
    /// Slip phases per period (0 when stuck).
    pub slip_phases: usize,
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
    /// AFT sampling check: max |R| with 2N samples at this solution, over kv Z (NaN when the
    /// check is off).
    pub aft_error: f64,
    /// What the kind of branch adds.
    pub extra: X,
    /// A corner at the slip onset/end (None elsewhere). The fields above describe the corner
    /// with its leaving tangent `t`, the Hill exponents of the arriving side, and `stuck` true
    /// (the element reaches the slip threshold without passing it), as the single-harmonic
    /// branch reports its kinks.
    pub corner: Option<Box<Corner>>,
    /// A corner that no kink hook locates: Some(true) when it was located at this point (by
    /// bisection on the slip phases per cycle), Some(false) when it was crossed right after this
    /// point without being located.
    pub crossed: Option<bool>,
}

/// What a corner point of the branch (the slip onset or end, inserted exactly where the half
/// range of u equals the slip threshold) adds: its arriving tangent and the leaving side's
/// stability.
#[derive(Debug, Clone)]
pub struct Corner {
    /// Unit tangent arriving at the corner (scaled unknowns).
    pub t_in: DVector<f64>,
    /// Largest real part of the Floquet exponents on the leaving side [1/s] (NaN if Hill is
    /// off).
    pub max_re_out: f64,
    /// True at a slip onset (the branch leaves into stick-slip), false at a slip end.
    pub onset: bool,
}

impl<X> MhbPoint<X> {
    /// The point of the corrected `c` with tangent `t`, coefficients `q` [m], `omega` [rad/s]
    /// and the march summary of `e`; Hill, the sampling check and the peak-to-peak signals are
    /// NaN until set.
    pub(crate) fn new<E>(
        c: &Corr<E>,
        t: DVector<f64>,
        q: Vec<f64>,
        omega: f64,
        e: &MhbEval,
        extra: X,
    ) -> Self {
        let nan = Complex64::new(f64::NAN, f64::NAN);
        MhbPoint {
            q,
            omega,
            y: c.y.clone(),
            t,
            iterations: c.iterations,
            stuck: e.stuck,
            slip_phases: e.slip_phases,
            u_half_range: 0.5 * (e.u_max - e.u_min),
            x_pp: f64::NAN,
            u_pp: f64::NAN,
            floquet: [nan, nan],
            max_re: f64::NAN,
            hill_accuracy: f64::NAN,
            hill_accuracy_dominant: f64::NAN,
            aft_error: f64::NAN,
            extra,
            corner: None,
            crossed: None,
        }
    }

    pub(crate) fn set_hill(&mut self, f: crate::mhb::hill::HillFloquet) {
        let acc = f.accuracies;
        self.floquet = f.exponents;
        self.max_re = f.max_re;
        self.hill_accuracy = acc[0].max(acc[1]);
        self.hill_accuracy_dominant = acc[0];
    }

    /// The half peak-to-peak of x and u, sampled on `m`'s grid.
    pub(crate) fn set_peak_to_peak(&mut self, m: &Mhb) {
        let uq = m.relative(&self.q);
        self.x_pp = m.half_peak_to_peak(&self.q);
        self.u_pp = m.half_peak_to_peak(&uq);
    }
}

/// A special point (of either dense branch).
#[derive(Debug, Clone)]
pub struct MhbSpecial {
    pub kind: SpecialKind,
    pub q: Vec<f64>,
    pub omega: f64,
    /// Index of the branch point just before it.
    pub index: usize,
    /// False where the branch has a corner there (a non-smooth fold at the slip onset).
    pub smooth: bool,
    /// Located by refinement (false: the nearest branch point).
    pub refined: bool,
}

impl MhbSpecial {
    pub(crate) fn of<X>(s: cont::SpecialPoint<MhbPoint<X>>) -> Self {
        MhbSpecial {
            kind: s.kind,
            q: s.point.q,
            omega: s.point.omega,
            index: s.index,
            smooth: s.smooth,
            refined: s.refined,
        }
    }
}

/// The continued branch.
pub type MhbBranch = cont::Branch<MhbPoint, MhbSpecial>;

/// One evaluation `phys` in scaled unknowns.
#[derive(Debug, Clone)]
pub struct Scaled<E> {
    pub phys: E,
    pub r: DVector<f64>,
    pub js: DMatrix<f64>,
}

/// One multi-harmonic evaluation in scaled unknowns.
pub type MhbScaled = Scaled<MhbEval>;

pub(crate) type Corr<E> = cont::Corrected<DVector<f64>, Scaled<E>>;

/// What the dense multi-harmonic branches (this one and the ratchet) share: the scaling
/// `y = (q / z, omega / ws)` with the residual over `rs = kv z`, the Newton tolerances, Hill per
/// point on or off, the index of the first harmonic's sine and the evaluation counter.
pub(crate) struct Dense {
    pub(crate) z: f64,
    pub(crate) n: usize,
    pub(crate) ws: f64,
    pub(crate) rs: f64,
    pub(crate) i1: Option<usize>,
    pub(crate) amp_scale: f64,
    pub(crate) hill: bool,
    pub(crate) tol_res: f64,
    pub(crate) tol_step: f64,
    pub(crate) evals: std::cell::Cell<usize>,
}

impl Dense {
    /// The scaling of `m` with `n` unknowns besides omega and `omega_scale` [rad/s].
    pub(crate) fn new(m: &Mhb, n: usize, omega_scale: f64) -> Result<Self> {
        if !(omega_scale.is_finite() && omega_scale > 0.0) {
            return invalid("omega_scale", omega_scale, "0 < omega_scale < inf [rad/s]");
        }
        Ok(Dense {
            z: m.z(),
            n,
            ws: omega_scale,
            rs: m.isolator().kv * m.z(),
            i1: m.layout().sin_index(1),
            amp_scale: m.z().max(m.isolator().a),
            hill: true,
            tol_res: TOL_RES,
            tol_step: cont::TOL_STEP,
            evals: std::cell::Cell::new(0),
        })
    }

    /// The physical unknowns [m] and omega [rad/s] of scaled `y`.
    pub(crate) fn physical(&self, y: &DVector<f64>) -> (Vec<f64>, f64) {
        (
            (0..self.n).map(|i| y[i] * self.z).collect(),
            y[self.n] * self.ws,
        )
    }

    /// Residual and Jacobian in scaled unknowns (counts one evaluation).
    pub(crate) fn scale(
        &self,
        r: &DVector<f64>,
        jac: &DMatrix<f64>,
    ) -> (DVector<f64>, DMatrix<f64>) {
        self.evals.set(self.evals.get() + 1);
        let n = self.n;
        let rs = r / self.rs;
        let mut js = jac.clone() * (self.z / self.rs);
        for i in 0..n {
            js[(i, n)] = jac[(i, n)] * self.ws / self.rs;
        }
        (rs, js)
    }

    /// The converged start at w_min: the single-harmonic smallest-amplitude solution embedded
    /// as the first harmonic, damped Newton at fixed omega (at most `cap` iterations; the
    /// single-harmonic guess can be far off when the higher harmonics are large), then the
    /// corrector for the converged evaluation. `what` names the branch in the error.
    pub(crate) fn start<P, E>(
        &self,
        p: &P,
        iso: &Isolator,
        cap: usize,
        what: &str,
        opt: &cont::ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<(Corr<E>, ())>
    where
        P: BranchProblem<V = DVector<f64>, Eval = Scaled<E>, Side = ()>,
    {
        let (z, n) = (self.z, self.n);
        let hb = Hb1::new(iso, z)?;
        let x1 = Hb1Continuation::new(hb, self.ws)?.start(opt.w_min)?;
        let i1 = self.i1.ok_or(QzsError::InvalidParameter {
            name: "harmonics",
            value: 0.0,
            allowed: "a layout containing the first harmonic",
        })?;
        let mut y0 = DVector::zeros(n + 1);
        y0[i1] = x1[0] / z;
        y0[i1 + 1] = x1[1] / z;
        y0[n] = opt.w_min / self.ws;
        self.start_from(p, y0, cap, what, opt, poll)
    }

    /// `first` (a start) unless it failed to converge on a layout `lay` of more than one order;
    /// then the start from `below(lower)`, the same balance's start without the highest order
    /// (itself falling back in turn), embedded into `lay` and corrected; `first` again when
    /// that fails too. Near a superharmonic resonance the single-harmonic guess can lie outside
    /// Newton's basin of the full balance while the balance one order down still converges
    /// from it, and its solution is close to the full one.
    pub(crate) fn or_from_below<P, E>(
        &self,
        p: &P,
        first: Result<(Corr<E>, ())>,
        below: impl FnOnce(Layout, &mut Poll) -> Result<(Corr<E>, ())>,
        (lay, cap, what): (&Layout, usize, &str),
        opt: &cont::ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<(Corr<E>, ())>
    where
        P: BranchProblem<V = DVector<f64>, Eval = Scaled<E>, Side = ()>,
    {
        if !matches!(first, Err(QzsError::Newton { .. })) || lay.orders.len() < 2 {
            return first;
        }
        let lower = Layout {
            orders: lay.orders[..lay.orders.len() - 1].to_vec(),
            mean: lay.mean,
        };
        let c = match below(lower.clone(), poll) {
            Ok((c, ())) => c,
            Err(QzsError::Newton { .. }) => return first,
            Err(e) => return Err(e), // cancelled, or an error that is not about convergence
        };
        let mut y0 = embed(&lower, lay, &c.y.as_slice()[..lower.len()]);
        y0.push(c.y[lower.len()]);
        self.start_from(p, DVector::from_vec(y0), cap, what, opt, poll)
            .or(first)
    }

    /// [`Dense::start`] from the scaled guess `y0` (at omega = w_min).
    pub(crate) fn start_from<P, E>(
        &self,
        p: &P,
        y0: DVector<f64>,
        cap: usize,
        what: &str,
        opt: &cont::ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<(Corr<E>, ())>
    where
        P: BranchProblem<V = DVector<f64>, Eval = Scaled<E>, Side = ()>,
    {
        let n = self.n;
        let mut e_w = DVector::zeros(n + 1);
        e_w[n] = 1.0;
        let y0 = cont::damped_newton(y0, cap, TOL_RES, poll, |y| {
            p.eval(y, ()).map(|e| (e.r, e.js))
        })?;
        let c0 = cont::correct(
            p,
            y0.clone(),
            Constraint::Arc {
                t: &e_w,
                y_pred: &y0,
            },
            (),
            4 * opt.max_iter,
            poll,
        )?;
        if !c0.converged {
            return Err(QzsError::Newton {
                omega: opt.w_min,
                iterations: c0.iterations,
                residual: c0.residual,
                hint: format!(
                    "the {what} start point (from the single-harmonic solution at w_min) does \
                     not converge; try a different w_min or more samples"
                ),
            });
        }
        Ok((c0, ()))
    }

    /// Every periodic solution at w_min is (to the harmonic truncation) one of the roots of the
    /// single-harmonic amplitude equation.
    pub(crate) fn solutions_at_start(
        &self,
        iso: &Isolator,
        opt: &cont::ContinuationOptions,
    ) -> Result<usize> {
        Hb1Continuation::new(Hb1::new(iso, self.z)?, self.ws)?.count_solutions(opt.w_min)
    }

    /// The physical evaluation kept by the corrector.
    pub(crate) fn phys<E>(c: &Corr<E>) -> Result<&E> {
        c.eval
            .as_ref()
            .map(|e| &e.phys)
            .ok_or_else(|| QzsError::NoConvergence {
                what: "corrector",
                detail: "no evaluation".into(),
            })
    }

    /// cos of the phase of the first harmonic of u against the base.
    pub(crate) fn cos_phase(&self, q: &[f64]) -> f64 {
        match self.i1 {
            Some(i) => {
                let (a, b) = (q[i] - self.z, q[i + 1]);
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
}

/// The [`BranchProblem`] items both dense branches share, for an implementor with a field
/// `d: Dense` whose `Point` is an [`MhbPoint`] and whose `Eval` a [`Scaled`].
macro_rules! dense_branch_items {
    () => {
        type V = DVector<f64>;
        type Side = ();

        fn omega_scale(&self) -> f64 {
            self.d.ws
        }
        fn tol_res(&self) -> f64 {
            self.d.tol_res
        }
        fn tol_step(&self) -> f64 {
            self.d.tol_step
        }
        fn residual_norm(&self, e: &Self::Eval) -> f64 {
            e.r.amax()
        }
        fn newton_step(&self, e: &Self::Eval, row: &DVector<f64>, g: f64) -> Option<DVector<f64>> {
            $crate::cont::dense_step(&e.js, &e.r, row, g)
        }
        fn tangent(&self, e: &Self::Eval, t_prev: &DVector<f64>, _o: f64) -> Option<DVector<f64>> {
            $crate::cont::dense_tangent(&e.js, t_prev)
        }
        fn evaluations(&self) -> usize {
            self.d.evals.get()
        }
        fn y<'a>(&self, p: &'a Self::Point) -> &'a DVector<f64> {
            &p.y
        }
        fn t_in<'a>(&self, p: &'a Self::Point) -> &'a DVector<f64> {
            p.corner.as_ref().map_or(&p.t, |c| &c.t_in)
        }
        fn t_out<'a>(&self, p: &'a Self::Point) -> &'a DVector<f64> {
            &p.t
        }
        fn omega(&self, p: &Self::Point) -> f64 {
            p.omega
        }
        fn side(&self, _p: &Self::Point) {}
        fn mark_crossed(&self, p: &mut Self::Point, located: bool) {
            p.crossed = Some(located);
        }
        fn crossed_at(&self, p: &Self::Point) -> Option<bool> {
            p.crossed
        }
        fn regime(&self, e: &Self::Eval) -> Option<u64> {
            Some(e.phys.slip_code)
        }
        /// At a corner the sides swap: the arriving tangent and exponent become the leaving
        /// ones (the exponents kept in full are the arriving side's), and an onset becomes an
        /// end.
        fn reverse(&self, p: &Self::Point) -> Self::Point {
            let mut r = p.clone();
            r.t = -&p.t;
            if let (Some(c), Some(rc)) = (&p.corner, r.corner.as_mut()) {
                r.t = -&c.t_in;
                rc.t_in = -&p.t;
                (r.max_re, rc.max_re_out) = (c.max_re_out, p.max_re);
                rc.onset = !c.onset;
            }
            r
        }
        fn amplitude(&self, p: &Self::Point) -> f64 {
            p.u_half_range
        }
        fn amplitude_scale(&self) -> f64 {
            self.d.amp_scale
        }
        fn post_resonance(&self, q: &Self::Point) -> Result<bool> {
            let max_re = q.corner.as_ref().map_or(q.max_re, |c| c.max_re_out);
            let stable = !self.d.hill || max_re <= $crate::cont::MARGINAL_TOL * q.omega;
            Ok(stable && self.d.cos_phase(&q.q) < $crate::cont::FAR_END_COS)
        }
        fn underflow_hint(&self) -> &'static str {
            ", or try more samples"
        }
        fn amplitude_hint(&self) -> &'static str {
            " (unbounded resonance?); add damping or lower Z"
        }
        fn kink_kind(&self, p: &Self::Point) -> Option<bool> {
            p.corner.as_ref().map(|c| c.onset)
        }
        fn kink_before(
            &self,
            p: &Self::Point,
            pred: &DVector<f64>,
            ds: f64,
            _orient: f64,
            opt: &$crate::cont::ContinuationOptions,
            poll: &mut $crate::poll::Poll,
        ) -> Result<$crate::cont::Kink<Self::Point>> {
            $crate::mhb::continuation::corner_before(self, p, pred, ds, opt, poll)
        }
        fn kink_after(
            &self,
            p: &Self::Point,
            c: &$crate::cont::CorrectedOf<Self>,
            _orient: f64,
            opt: &$crate::cont::ContinuationOptions,
            poll: &mut $crate::poll::Poll,
        ) -> Result<$crate::cont::Kink<Self::Point>> {
            $crate::mhb::continuation::corner_after(self, p, c, opt, poll)
        }
        fn first_harmonic(&self) -> usize {
            self.d.i1.unwrap_or(0)
        }
        /// Marginal counts as stable; an exponent passes exactly through 0 at a fold.
        fn stability_test(&self, p: &Self::Point, out: bool) -> f64 {
            let max_re = match (&p.corner, out) {
                (Some(c), true) => c.max_re_out,
                _ => p.max_re,
            };
            let r = max_re / p.omega;
            if r.is_nan() {
                -1.0
            } else {
                r - $crate::cont::MARGINAL_TOL
            }
        }
    };
}
pub(crate) use dense_branch_items;

/// The scaled problem.
pub struct MhbContinuation {
    mhb: Mhb,
    /// The full-set problem for Hill (same samples), when the layout is odd-only.
    full: Option<Mhb>,
    /// The same layout with 2N samples (sampling check per point).
    fine: Mhb,
    d: Dense,
    /// AFT sampling check per point?
    aft_check: bool,
}

impl MhbContinuation {
    pub fn new(mhb: Mhb, omega_scale: f64) -> Result<Self> {
        let d = Dense::new(&mhb, mhb.len(), omega_scale)?;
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
        let fine = mhb.doubled()?;
        Ok(MhbContinuation {
            mhb,
            full,
            fine,
            d,
            aft_check: true,
        })
    }

    pub fn mhb(&self) -> &Mhb {
        &self.mhb
    }
}

impl RunBranch for MhbContinuation {
    type Model = Mhb;
    type Special = MhbSpecial;
    fn build(mhb: Mhb, omega_scale: f64, opt: &MhbOptions) -> Result<Self> {
        let mut prob = MhbContinuation::new(mhb, omega_scale)?;
        prob.d.hill = opt.hill;
        prob.aft_check = opt.aft_check;
        prob.d.tol_res = opt.tol_res.unwrap_or(TOL_RES);
        prob.d.tol_step = opt.tol_step;
        Ok(prob)
    }
    fn special(s: cont::SpecialPoint<MhbPoint>) -> MhbSpecial {
        MhbSpecial::of(s)
    }
}

impl BranchProblem for MhbContinuation {
    type Eval = MhbScaled;
    type Point = MhbPoint;
    dense_branch_items!();

    fn eval(&self, y: &DVector<f64>, _side: ()) -> Result<MhbScaled> {
        let (q, w) = self.d.physical(y);
        let e = self.mhb.eval(&q, w)?;
        let (r, js) = self.d.scale(&e.r, &e.jac);
        Ok(Scaled { phys: e, r, js })
    }
    /// From the single-harmonic solution (damped Newton: at most 100 iterations); where that
    /// fails, from the start of the balance without the highest order (recursively), whose
    /// solution is nearer when a higher harmonic is near its own resonance (a superharmonic
    /// resonance at w_min).
    fn start(&self, opt: &MhbOptions, poll: &mut Poll) -> Result<(Corr<MhbEval>, ())> {
        let what = "multi-harmonic";
        let first = self
            .d
            .start(self, self.mhb.isolator(), 100, what, opt, poll);
        let m = &self.mhb;
        let below = |lower: Layout, poll: &mut Poll| {
            Mhb::new(m.isolator(), m.z(), lower, m.samples())
                .and_then(|mb| MhbContinuation::new(mb, self.d.ws))
                .and_then(|c| c.start(opt, poll))
        };
        self.d
            .or_from_below(self, first, below, (m.layout(), 100, what), opt, poll)
    }
    fn solutions_at_start(&self, opt: &MhbOptions) -> Result<usize> {
        self.d.solutions_at_start(self.mhb.isolator(), opt)
    }
    fn linear(&self) -> bool {
        let iso = self.mhb.isolator();
        iso.kh == 0.0 && !iso.has_friction()
    }

    fn make_point(&self, c: &Corr<MhbEval>, t: DVector<f64>, _side: ()) -> Result<MhbPoint> {
        self.point(c, t, true)
    }
    /// The refinement's test functions read y, t, u_half_range and (stability) the Hill
    /// exponents; the special point keeps q and omega: Hill only for the stability test, no
    /// sampling check or peak-to-peak signals (NaN).
    fn make_probe(
        &self,
        c: &Corr<MhbEval>,
        t: DVector<f64>,
        _side: (),
        test: Test,
    ) -> Result<MhbPoint> {
        let mut p = self.point(c, t, test == Test::Stability)?;
        if test != Test::Stability {
            p.max_re = f64::NAN;
        }
        Ok(p)
    }
    /// The slip onset and end are corners inserted by the kink hooks, not a test function.
    fn tests(&self) -> &'static [Test] {
        &[Test::Fold, Test::Stability, Test::PeakTAbs, Test::PeakTRel]
    }
    /// The corner's equation: the half range of u equals the slip threshold,
    /// `g = ((u_max - u_min) - (s_up - s_dn)) / (2 Z)`, with its gradient
    /// `(phi(theta_max) - phi(theta_min)) / 2` in the scaled coefficients (the extremes are
    /// turning points of u, so their angles drop out of the derivative).
    fn constraint(&self, y: &DVector<f64>, e: &MhbScaled) -> (f64, DVector<f64>) {
        let (lay, n) = (self.mhb.layout(), self.mhb.len());
        let uq = self.mhb.relative(&self.d.physical(y).0);
        let ((th_max, _), (th_min, _)) = extremes(lay, &uq, self.mhb.sample_values(&uq).as_slice());
        let e = &e.phys;
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        lay.basis(th_max, &mut a);
        lay.basis(th_min, &mut b);
        let mut row = DVector::zeros(n + 1);
        for i in 0..n {
            row[i] = 0.5 * (a[i] - b[i]);
        }
        (self.slip_gap(e.u_max - e.u_min), row)
    }
}

/// Does the branch leave `p` on the stuck side (a plain point: is it stuck)?
pub(crate) fn leaves_stuck<X>(p: &MhbPoint<X>) -> bool {
    p.corner.as_ref().map_or(p.stuck, |c| !c.onset)
}

/// How far into each side of a corner its one-sided evaluations are taken: the slip gap
/// `g` (scaled by Z) there is -+ this. The slip-side Jacobian varies like the length of the
/// slip arcs, ~sqrt(g): 1e-12 leaves ~1e-6 in the corner's leaving tangent and exponents, far
/// above the rounding of g (~1e-16).
const CORNER_SIDE_GAP: f64 = 1e-12;

/// What a dense branch with slip corners supplies to the one kink finder of both dense
/// branches ([`corner_before`], [`corner_after`], [`find_kink`]; the problem's
/// [`BranchProblem::constraint`] is the slip gap `g` (scaled by Z, positive while slipping) with
/// its gradient row in the scaled unknowns): the gap of a branch point, of an evaluation and
/// (cheaply, a trigger) at a predictor, the bound on its change per unit step, the stuck flag
/// of an evaluation, how a point is built and Hill on either side.
pub(crate) trait Corners<E, X>:
    BranchProblem<V = DVector<f64>, Eval = Scaled<E>, Point = MhbPoint<X>, Side = ()>
{
    /// The shared scaling and switches.
    fn dense(&self) -> &Dense;
    /// Can the branch have a corner at all (a finite slip threshold)?
    fn has_corners(&self) -> bool;
    /// The slip gap of a branch point (of its arriving side at a corner: ~0 there).
    fn point_gap(&self, p: &MhbPoint<X>) -> f64;
    /// The slip gap of an evaluation.
    fn eval_gap(&self, e: &E) -> f64;
    /// The slip gap at the scaled predictor `y` from the samples (a trigger and a first guess:
    /// a crossing it misses by the sampling of the extremes is caught after the corrector).
    fn predicted_gap(&self, y: &DVector<f64>) -> f64;
    /// `L` with `|g(y + ds t) - g(y)| <= L ds` to first order for a unit `t`.
    fn gap_rate(&self) -> f64;
    /// Is the element stuck at this evaluation (the gap <= 0, up to the flag's own rounding)?
    fn stuck(&self, e: &E) -> bool;
    /// The point of `c` with leaving tangent `t`, without Hill, sampling check or signals.
    fn bare_point(&self, c: &Corr<E>, t: DVector<f64>) -> Result<MhbPoint<X>>;
    /// Hill at the scaled `y` with its evaluation `e` (one side of a corner).
    fn side_hill(&self, y: &DVector<f64>, e: &E) -> Result<crate::mhb::hill::HillFloquet>;
    /// The sampling check (when on) and the peak-to-peak signals of a corner point.
    fn finish(&self, k: &mut MhbPoint<X>) -> Result<()>;
}

/// Kink hook before the corrector: a corner ahead within the step `ds` from `p` along `t_out`
/// when the gap could reach zero over it and the predictor is on the other side.
pub(crate) fn corner_before<E, X, P: Corners<E, X>>(
    prob: &P,
    p: &MhbPoint<X>,
    pred: &DVector<f64>,
    ds: f64,
    opt: &cont::ContinuationOptions,
    poll: &mut Poll,
) -> Result<Kink<MhbPoint<X>>>
where
    X: Clone,
    E: Clone,
{
    if !prob.has_corners() {
        return Ok(Kink::None);
    }
    let gp = prob.point_gap(p);
    if gp.abs() > prob.gap_rate() * ds {
        return Ok(Kink::None);
    }
    let g = prob.predicted_gap(pred);
    if (g > 0.0) != leaves_stuck(p) {
        return Ok(Kink::None);
    }
    let frac = (gp / (gp - g)).clamp(0.0, 1.0);
    find_kink(prob, p, &p.y + &p.t * (frac * ds), opt.max_iter, poll)
}

/// Kink hook after a converged corrector run `c` from `p` that landed on the other side.
pub(crate) fn corner_after<E, X, P: Corners<E, X>>(
    prob: &P,
    p: &MhbPoint<X>,
    c: &Corr<E>,
    opt: &cont::ContinuationOptions,
    poll: &mut Poll,
) -> Result<Kink<MhbPoint<X>>>
where
    X: Clone,
    E: Clone,
{
    let e = Dense::phys(c)?;
    if !prob.has_corners() || prob.stuck(e) == leaves_stuck(p) {
        return Ok(Kink::None);
    }
    let (gp, g) = (prob.point_gap(p), prob.eval_gap(e));
    let frac = (gp / (gp - g)).clamp(0.0, 1.0);
    let guess = &p.y + (&c.y - &p.y) * frac;
    find_kink(prob, p, guess, opt.max_iter, poll)
}

/// The corner of the branch between `p` and the next point, from `guess`: the corrector on
/// `[R; g] = 0` (g the slip gap, [`BranchProblem::constraint`]), then both one-sided tangents
/// and Hill from evaluations just off it on either side. Failed (the step is halved) when the
/// corrector fails, the corner is not ahead of `p` or the branch does not arrive smoothly from
/// `p`; None when it is `p` itself (a corner just inserted).
pub(crate) fn find_kink<E, X, P: Corners<E, X>>(
    prob: &P,
    p: &MhbPoint<X>,
    guess: DVector<f64>,
    max_iter: usize,
    poll: &mut Poll,
) -> Result<Kink<MhbPoint<X>>>
where
    X: Clone,
    E: Clone,
{
    let c = cont::correct(prob, guess, Constraint::Problem, (), 2 * max_iter, poll)?;
    if !c.converged {
        return Ok(Kink::Failed);
    }
    let step = &c.y - &p.y;
    if p.corner.is_some() && step.amax() <= cont::CORNER_TOL {
        return Ok(Kink::None);
    }
    if p.t.dot(&step) <= 0.0 {
        return Ok(Kink::Failed);
    }
    let (g, row) = prob.constraint(&c.y, c.eval.as_ref().expect("converged"));
    let rr = row.norm_squared();
    // one-sided evaluation at slip gap `target`, its tangent oriented like `t_prev`
    let side = |target: f64, t_prev: &DVector<f64>| -> Result<Option<_>> {
        let y = &c.y + &row * ((target - g) / rr);
        let e = prob.eval(&y, ())?;
        if prob.stuck(&e.phys) != (target < 0.0) {
            return Ok(None);
        }
        Ok(cont::dense_tangent(&e.js, t_prev).map(|t| (y, e, t)))
    };
    let arrives_stuck = leaves_stuck(p);
    let gap_in = if arrives_stuck { -1.0 } else { 1.0 } * CORNER_SIDE_GAP;
    let Some((y_in, e_in, t_in)) = side(gap_in, &p.t)? else {
        return Ok(Kink::Failed);
    };
    // the branch must arrive smoothly from p (no jump to another branch)
    if t_in.dot(&p.t) < 0.5 {
        return Ok(Kink::Failed);
    }
    let Some((y_out, e_out, t_out)) = side(-gap_in, &t_in)? else {
        return Ok(Kink::Failed);
    };
    let mut k = prob.bare_point(&c, t_out)?;
    k.stuck = true;
    let mut max_re_out = f64::NAN;
    if prob.dense().hill {
        k.set_hill(prob.side_hill(&y_in, &e_in.phys)?);
        max_re_out = prob.side_hill(&y_out, &e_out.phys)?.max_re;
    }
    prob.finish(&mut k)?;
    k.corner = Some(Box::new(Corner {
        t_in,
        max_re_out,
        onset: arrives_stuck,
    }));
    Ok(Kink::Found(k))
}

impl Corners<MhbEval, ()> for MhbContinuation {
    fn dense(&self) -> &Dense {
        &self.d
    }
    fn has_corners(&self) -> bool {
        self.mhb.thresholds().s_up.is_finite()
    }
    fn point_gap(&self, p: &MhbPoint) -> f64 {
        self.slip_gap(2.0 * p.u_half_range)
    }
    fn eval_gap(&self, e: &MhbEval) -> f64 {
        self.slip_gap(e.u_max - e.u_min)
    }
    fn predicted_gap(&self, y: &DVector<f64>) -> f64 {
        let (q, _) = self.d.physical(y);
        let v = self.mhb.sample_values(&self.mhb.relative(&q));
        self.slip_gap(v.max() - v.min())
    }
    /// The half range of u moves by at most max|du| <= sqrt(orders) |dq|_2 over the step
    /// (Cauchy-Schwarz over the orders; the mean does not move it), and |dq| <= Z ds.
    fn gap_rate(&self) -> f64 {
        (self.mhb.layout().orders.len() as f64).sqrt()
    }
    fn stuck(&self, e: &MhbEval) -> bool {
        e.stuck
    }
    fn bare_point(&self, c: &Corr<MhbEval>, t: DVector<f64>) -> Result<MhbPoint> {
        self.point(c, t, false)
    }
    fn side_hill(&self, y: &DVector<f64>, e: &MhbEval) -> Result<crate::mhb::hill::HillFloquet> {
        let (q, w) = self.d.physical(y);
        self.hill(&q, w, e)
    }
    fn finish(&self, k: &mut MhbPoint) -> Result<()> {
        self.check_and_signals(k)
    }
}

impl MhbContinuation {
    /// `(u_max - u_min) - (s_up - s_dn)` over 2 Z: positive where the element slips.
    fn slip_gap(&self, range: f64) -> f64 {
        let thr = self.mhb.thresholds();
        0.5 * (range - (thr.s_up - thr.s_dn)) / self.mhb.z()
    }

    /// Hill at coefficients `q` [m], `w` [rad/s] with the evaluation `e` there.
    fn hill(&self, q: &[f64], w: f64, e: &MhbEval) -> Result<crate::mhb::hill::HillFloquet> {
        let lay = self.mhb.layout();
        let iso = self.mhb.isolator();
        match &self.full {
            None => hill_on(lay, e, iso.m, self.mhb.c(), w, false),
            Some(full) => {
                let qf = embed(lay, full.layout(), q);
                let ef = full.eval(&qf, w)?;
                hill_on(full.layout(), &ef, iso.m, self.mhb.c(), w, !lay.mean)
            }
        }
    }

    /// A branch point; `full`: with Hill (when on), the sampling check (when on) and the
    /// peak-to-peak signals, else without them (NaN).
    fn point(&self, c: &Corr<MhbEval>, t: DVector<f64>, full: bool) -> Result<MhbPoint> {
        let (q, w) = self.d.physical(&c.y);
        let e = Dense::phys(c)?;
        let mut p = MhbPoint::new(c, t, q, w, e, ());
        if self.d.hill && full {
            p.set_hill(self.hill(&p.q, w, e)?);
        }
        if full {
            self.check_and_signals(&mut p)?;
        }
        Ok(p)
    }

    /// The sampling check (when on; the residual alone, no Jacobian) and the peak-to-peak
    /// signals of a full point.
    fn check_and_signals(&self, p: &mut MhbPoint) -> Result<()> {
        if self.aft_check {
            p.aft_error = self.fine.residual(&p.q, p.omega)?.amax() / self.d.rs;
        }
        p.set_peak_to_peak(&self.mhb);
        Ok(())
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
pub(crate) fn hill_on(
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

    #[test]
    fn check_error_aborts_the_run() {
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let z = 0.055 * iso.a;
        let mk = || Mhb::new(&iso, z, Layout::odd(3).unwrap(), default_samples(3)).unwrap();
        let opt = MhbOptions::new(0.02 * wn, 0.6 * wn);
        cont::check_error_aborts_the_run::<MhbContinuation>(mk, &opt);
    }

    /// The slip-kink special points of the multi-harmonic branch against the closed-form
    /// single-harmonic branch (both insert their corners exactly on U = d) at H = 1: the same
    /// kinds with the same smoothness, in particular the non-smooth jump-down fold on the slip
    /// end at Zhat = 0.035 and 0.045 and the smooth one just before it at 0.055; the corners at
    /// the same Omega to rounding, the smooth fold to the AFT sampling error.
    #[test]
    fn h1_slip_kinks_and_non_smooth_folds_match_closed_form() {
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let slipfold = |k: SpecialKind| {
            matches!(
                k,
                SpecialKind::FoldJumpDown
                    | SpecialKind::FoldJumpUp
                    | SpecialKind::SlipOnset
                    | SpecialKind::SlipEnd
            )
        };
        for (zhat, kink_fold) in [(0.035, true), (0.045, true), (0.055, false)] {
            let z = zhat * iso.a;
            let opt = MhbOptions::new(0.02 * wn, 0.4 * wn);
            let b1 = Continuation::run(Hb1::new(&iso, z).unwrap(), &opt).unwrap();
            let mhb = Mhb::new(&iso, z, Layout::odd(1).unwrap(), default_samples(1)).unwrap();
            let bm = MhbContinuation::run(mhb, &opt).unwrap();
            let mut h1: Vec<_> = b1
                .special
                .iter()
                .filter(|s| slipfold(s.kind))
                .map(|s| (s.kind.name(), s.smooth, s.omega / wn))
                .collect();
            let mut hm: Vec<_> = bm
                .special
                .iter()
                .filter(|s| slipfold(s.kind))
                .map(|s| (s.kind.name(), s.smooth, s.omega / wn))
                .collect();
            // order within one interval differs (the kink comes first in the closed form)
            h1.sort_by(|a, b| a.0.cmp(b.0));
            hm.sort_by(|a, b| a.0.cmp(b.0));
            eprintln!("Zhat {zhat}: closed form {h1:?}\n  AFT {hm:?}");
            assert_eq!(h1.len(), hm.len());
            for (a, b) in h1.iter().zip(&hm) {
                assert_eq!((a.0, a.1), (b.0, b.1), "Zhat {zhat}");
                // a corner is inserted where U = d exactly: there the element reaches d without
                // slipping, the force is the spring's alone and the AFT has no sampling error
                // (measured <= 6e-17 in Omega); elsewhere the AFT error of the slip (<= 1.7e-7)
                let tol = if a.1 { 1e-5 } else { 1e-12 };
                assert!((a.2 - b.2).abs() < tol, "Zhat {zhat}: {a:?} vs {b:?}");
            }
            let fold = hm.iter().find(|s| s.0 == "fold_jump_down").unwrap();
            assert_eq!(fold.1, !kink_fold, "Zhat {zhat}");
            if kink_fold {
                let end = hm.iter().find(|s| s.0 == "slip_end").unwrap();
                assert_eq!(fold.2, end.2);
            }
        }
    }

    /// The corners that the kink hooks insert on an H = 7 branch (the linear-spring Jenkins
    /// element, Z = 0.8 mm: one slip onset) against the branch itself: the half range of u
    /// equals d there, each one-sided tangent is the limit of the secants to points corrected
    /// at a short arc distance on its side, and the two differ by a genuine angle (measured
    /// 0.71 rad).
    #[test]
    fn corner_is_on_the_slip_threshold_with_the_one_sided_tangents_of_the_branch() {
        let iso = Isolator {
            kh: 0.0,
            ..Isolator::paper()
        };
        let wn = iso.omega_n();
        let mhb = Mhb::new(&iso, 0.8e-3, Layout::odd(7).unwrap(), default_samples(7)).unwrap();
        let d = mhb.d();
        let opt = MhbOptions::new(0.5 * wn, 2.0 * wn);
        let prob = MhbContinuation::build(mhb, (opt.w_max - opt.w_min) / 10.0, &opt).unwrap();
        let br = cont::run_polled(&prob, &opt, &mut Poll::never()).unwrap();
        let corners: Vec<&MhbPoint> = br.points.iter().filter(|p| p.corner.is_some()).collect();
        assert_eq!(corners.len(), 1);
        let p = corners[0];
        let c = p.corner.as_ref().unwrap();
        assert!(c.onset && p.stuck);
        assert!(
            (p.u_half_range - d).abs() <= 1e-12 * d,
            "{} {d}",
            p.u_half_range
        );
        let angle = c.t_in.dot(&p.t).clamp(-1.0, 1.0).acos();
        eprintln!("angle between the one-sided tangents {angle} rad");
        assert!(angle > 0.3);
        // |secant - tangent| at arc distance h on the side of t (sign -1: arriving)
        let secant_error = |t: &DVector<f64>, sign: f64, h: f64| {
            crate::testing::corner_secant_error(&prob, &p.y, t, sign, h)
        };
        // stick side: the branch is smooth, the secant error O(h) (measured 1.3e-7 at 1e-6)
        let e_in = secant_error(&c.t_in, -1.0, 1e-6);
        // slip side: the slip arcs grow like sqrt of the distance, so does the secant error
        // (measured 5.5e-5 and 5.1e-6 at 1e-6 and 1e-8: a ratio of 10.8, sqrt(100) = 10); an
        // error of the tangent itself would show as a floor (a ratio towards 1)
        let (e6, e8) = (secant_error(&p.t, 1.0, 1e-6), secant_error(&p.t, 1.0, 1e-8));
        eprintln!("secant errors: arriving {e_in:e}, leaving {e6:e} {e8:e}");
        assert!(e_in < 1e-6);
        assert!(e8 < 1e-5 && e6 / e8 > 5.0);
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
