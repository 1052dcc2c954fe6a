//! The multi-harmonic balance as a branch problem of the continuation engine ([`crate::cont`]).
//!
//! Scaled unknowns `y = (q / Z, omega / ws)`, `ws = (w_max - w_min) / 10`, residual scaled by
//! `kv Z` (as in the single-harmonic continuation). The unit tangent solves
//! `[J; t_prev] t = e_(n+1)`, which keeps `t . t_prev > 0`: the orientation is carried along the
//! branch through smooth folds and through the corners at the slip onset (no sign heuristics).
//! A corner is passed by the engine's step control, halving down to `4 ds_min`, where the angle
//! test is waived.
//!
//! The branch starts at the single-harmonic solution of smallest amplitude at `w_min`
//! ([`crate::hb::Continuation::start`]) polished by Newton with H harmonics.
//!
//! Special points (folds, slip onset/end, stability changes, peaks of the first-harmonic
//! transmissibilities) are refined by the engine on the arc parameter of the interval where
//! their test function changes sign.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::cont::{self, BranchProblem, Constraint, RunBranch, Test};
use crate::error::{invalid, QzsError, Result};
use crate::hb::continuation::Continuation as Hb1Continuation;
use crate::hb::Hb1;
use crate::mhb::aft::{Layout, Mhb, MhbEval};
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
            u_half_range: 0.5 * (e.u_max - e.u_min),
            x_pp: f64::NAN,
            u_pp: f64::NAN,
            floquet: [nan, nan],
            max_re: f64::NAN,
            hill_accuracy: f64::NAN,
            hill_accuracy_dominant: f64::NAN,
            aft_error: f64::NAN,
            extra,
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
            &p.t
        }
        fn t_out<'a>(&self, p: &'a Self::Point) -> &'a DVector<f64> {
            &p.t
        }
        fn omega(&self, p: &Self::Point) -> f64 {
            p.omega
        }
        fn side(&self, _p: &Self::Point) {}
        fn reverse(&self, p: &Self::Point) -> Self::Point {
            let mut r = p.clone();
            r.t = -r.t;
            r
        }
        fn amplitude(&self, p: &Self::Point) -> f64 {
            p.u_half_range
        }
        fn amplitude_scale(&self) -> f64 {
            self.d.amp_scale
        }
        fn post_resonance(&self, q: &Self::Point) -> Result<bool> {
            let stable = !self.d.hill || q.max_re <= $crate::cont::MARGINAL_TOL * q.omega;
            Ok(stable && self.d.cos_phase(&q.q) < $crate::cont::FAR_END_COS)
        }
        fn underflow_hint(&self) -> &'static str {
            ", or try more samples"
        }
        fn amplitude_hint(&self) -> &'static str {
            " (unbounded resonance?); add damping or lower Z"
        }
        fn tests(&self) -> &'static [Test] {
            &[
                Test::Fold,
                Test::Stability,
                Test::PeakTAbs,
                Test::PeakTRel,
                Test::Slip,
            ]
        }
        fn first_harmonic(&self) -> usize {
            self.d.i1.unwrap_or(0)
        }
        /// Marginal counts as stable; an exponent passes exactly through 0 at a fold.
        fn stability_test(&self, p: &Self::Point, _out: bool) -> f64 {
            let r = p.max_re / p.omega;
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
    fn start(&self, opt: &MhbOptions, poll: &mut Poll) -> Result<(Corr<MhbEval>, ())> {
        // damped Newton: at most 100 iterations
        self.d
            .start(self, self.mhb.isolator(), 100, "multi-harmonic", opt, poll)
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
    fn slip_test(&self, p: &MhbPoint) -> f64 {
        let d = self.mhb.d();
        if d.is_finite() {
            p.u_half_range / self.mhb.z() - d / self.mhb.z()
        } else {
            -1.0
        }
    }
}

impl MhbContinuation {
    /// A branch point; `full`: with Hill (when on), the sampling check (when on) and the
    /// peak-to-peak signals, else without them (NaN).
    fn point(&self, c: &Corr<MhbEval>, t: DVector<f64>, full: bool) -> Result<MhbPoint> {
        let (q, w) = self.d.physical(&c.y);
        let e = Dense::phys(c)?;
        let lay = self.mhb.layout();
        let mut p = MhbPoint::new(c, t, q, w, e, ());
        if self.d.hill && full {
            let iso = self.mhb.isolator();
            p.set_hill(match &self.full {
                None => hill_on(lay, e, iso.m, self.mhb.c(), w, false)?,
                Some(full) => {
                    let qf = embed(lay, full.layout(), &p.q);
                    let ef = full.eval(&qf, w)?;
                    hill_on(full.layout(), &ef, iso.m, self.mhb.c(), w, !lay.mean)?
                }
            });
        }
        // residual only: the check needs no Jacobian
        if self.aft_check && full {
            p.aft_error = self.fine.residual(&p.q, w)?.amax() / self.d.rs;
        }
        if full {
            p.set_peak_to_peak(&self.mhb);
        }
        Ok(p)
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
    /// single-harmonic branch (whose kinks are located exactly on U = d) at H = 1: the same
    /// kinds with the same smoothness, in particular the non-smooth jump-down fold on the slip
    /// end at Zhat = 0.035 and 0.045 and the smooth one just before it at 0.055, at the same
    /// Omega to the AFT sampling error (256 samples: measured <= 7e-7 in Omega; bound 1e-5).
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
                assert!((a.2 - b.2).abs() < 1e-5, "Zhat {zhat}: {a:?} vs {b:?}");
            }
            let fold = hm.iter().find(|s| s.0 == "fold_jump_down").unwrap();
            assert_eq!(fold.1, !kink_fold, "Zhat {zhat}");
            if kink_fold {
                let end = hm.iter().find(|s| s.0 == "slip_end").unwrap();
                assert_eq!(fold.2, end.2);
            }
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
