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

use crate::cont::{
    self, dense_step, dense_tangent, BranchProblem, Constraint, RunBranch, Test, FAR_END_COS,
    MARGINAL_TOL,
};
use crate::error::{QzsError, Result};
use crate::hb::continuation::Continuation as Hb1Continuation;
use crate::hb::Hb1;
use crate::mhb::aft::{half_peak_to_peak, Layout, Mhb, MhbEval};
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
    /// AFT sampling check: max |R| with 2N samples at this solution, over kv Z (NaN when the
    /// check is off).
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
    /// False where the branch has a corner there (a non-smooth fold at the slip onset).
    pub smooth: bool,
    /// Located by refinement (false: the nearest branch point).
    pub refined: bool,
}

/// The continued branch.
pub type MhbBranch = cont::Branch<MhbPoint, MhbSpecial>;

/// One evaluation in scaled unknowns.
#[derive(Debug, Clone)]
pub struct MhbScaled {
    pub phys: MhbEval,
    pub r: DVector<f64>,
    pub js: DMatrix<f64>,
}

type Corr = cont::Corrected<DVector<f64>, MhbScaled>;

/// The scaled problem.
pub struct MhbContinuation {
    mhb: Mhb,
    /// The full-set problem for Hill (same samples), when the layout is odd-only.
    full: Option<Mhb>,
    /// The same layout with 2N samples (sampling check per point).
    fine: Mhb,
    ws: f64,
    rs: f64,
    /// Hill stability per point?
    hill: bool,
    /// AFT sampling check per point?
    aft_check: bool,
    /// Newton tolerances of the corrector (residual, step).
    tol_res: f64,
    tol_step: f64,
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
            hill: true,
            aft_check: true,
            tol_res: TOL_RES,
            tol_step: cont::TOL_STEP,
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

    fn eval_scaled(&self, y: &DVector<f64>) -> Result<MhbScaled> {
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
        Ok(MhbScaled { phys: e, r, js })
    }

    /// Damped Newton on R(q) = 0 at the fixed omega of `y0` (backtracking on |R|, at most 100
    /// iterations); returns the best iterate (the corrector then polishes and judges it).
    fn damped_start(&self, y0: DVector<f64>, poll: &mut Poll) -> Result<DVector<f64>> {
        cont::damped_newton(y0, 100, TOL_RES, poll, |y| {
            self.eval_scaled(y).map(|e| (e.r, e.js))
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
}

impl RunBranch for MhbContinuation {
    type Model = Mhb;
    type Special = MhbSpecial;
    fn build(mhb: Mhb, omega_scale: f64, opt: &MhbOptions) -> Result<Self> {
        let mut prob = MhbContinuation::new(mhb, omega_scale)?;
        prob.hill = opt.hill;
        prob.aft_check = opt.aft_check;
        prob.tol_res = opt.tol_res.unwrap_or(TOL_RES);
        prob.tol_step = opt.tol_step;
        Ok(prob)
    }
    fn special(s: cont::SpecialPoint<MhbPoint>) -> MhbSpecial {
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

impl BranchProblem for MhbContinuation {
    type V = DVector<f64>;
    type Eval = MhbScaled;
    type Point = MhbPoint;
    type Side = ();

    fn omega_scale(&self) -> f64 {
        self.ws
    }
    fn tol_res(&self) -> f64 {
        self.tol_res
    }
    fn tol_step(&self) -> f64 {
        self.tol_step
    }
    fn eval(&self, y: &DVector<f64>, _side: ()) -> Result<MhbScaled> {
        self.eval_scaled(y)
    }
    fn residual_norm(&self, e: &MhbScaled) -> f64 {
        e.r.amax()
    }
    fn newton_step(&self, e: &MhbScaled, row: &DVector<f64>, g: f64) -> Option<DVector<f64>> {
        dense_step(&e.js, &e.r, row, g)
    }
    fn tangent(&self, e: &MhbScaled, t_prev: &DVector<f64>, _orient: f64) -> Option<DVector<f64>> {
        dense_tangent(&e.js, t_prev)
    }
    fn evaluations(&self) -> usize {
        self.evals.get()
    }

    fn start(&self, opt: &MhbOptions, poll: &mut Poll) -> Result<(Corr, ())> {
        let iso: Isolator = *self.mhb.isolator();
        let z = self.mhb.z();
        let n = self.n();
        // start: single-harmonic smallest-amplitude solution at w_min, embedded
        let hb = Hb1::new(&iso, z)?;
        let x1 = Hb1Continuation::new(hb, self.ws)?.start(opt.w_min)?;
        let i1 = self
            .mhb
            .layout()
            .sin_index(1)
            .ok_or(QzsError::InvalidParameter {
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
        // damped Newton at fixed omega first (the single-harmonic guess can be far off when the
        // higher harmonics are large), then the corrector for the converged evaluation
        let y0 = self.damped_start(y0, poll)?;
        let c0 = cont::correct(
            self,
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
                hint: "the multi-harmonic start point (from the single-harmonic solution at \
                       w_min) does not converge; try a different w_min or more samples"
                    .into(),
            });
        }
        Ok((c0, ()))
    }
    /// Every periodic solution at w_min is (to the harmonic truncation) one of the roots of the
    /// single-harmonic amplitude equation.
    fn solutions_at_start(&self, opt: &MhbOptions) -> Result<usize> {
        let hb = Hb1::new(self.mhb.isolator(), self.mhb.z())?;
        Hb1Continuation::new(hb, self.ws)?.count_solutions(opt.w_min)
    }
    fn linear(&self) -> bool {
        let iso = self.mhb.isolator();
        iso.kh == 0.0 && !iso.has_friction()
    }

    fn make_point(&self, c: &Corr, t: DVector<f64>, _side: ()) -> Result<MhbPoint> {
        self.point(c, t, true)
    }
    /// The refinement's test functions read y, t, u_half_range and (stability) the Hill
    /// exponents; the special point keeps q and omega: Hill only for the stability test, no
    /// sampling check or peak-to-peak signals (NaN).
    fn make_probe(&self, c: &Corr, t: DVector<f64>, _side: (), test: Test) -> Result<MhbPoint> {
        let mut p = self.point(c, t, test == Test::Stability)?;
        if test != Test::Stability {
            p.max_re = f64::NAN;
        }
        Ok(p)
    }
    fn y<'a>(&self, p: &'a MhbPoint) -> &'a DVector<f64> {
        &p.y
    }
    fn t_in<'a>(&self, p: &'a MhbPoint) -> &'a DVector<f64> {
        &p.t
    }
    fn t_out<'a>(&self, p: &'a MhbPoint) -> &'a DVector<f64> {
        &p.t
    }
    fn omega(&self, p: &MhbPoint) -> f64 {
        p.omega
    }
    fn side(&self, _p: &MhbPoint) {}
    fn reverse(&self, p: &MhbPoint) -> MhbPoint {
        let mut r = p.clone();
        r.t = -r.t;
        r
    }
    fn amplitude(&self, p: &MhbPoint) -> f64 {
        p.u_half_range
    }
    fn amplitude_scale(&self) -> f64 {
        self.mhb.z().max(self.mhb.isolator().a)
    }
    fn post_resonance(&self, q: &MhbPoint) -> Result<bool> {
        let stable = !self.hill || q.max_re <= MARGINAL_TOL * q.omega;
        Ok(stable && self.cos_phase(q) < FAR_END_COS)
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
        self.mhb.layout().sin_index(1).unwrap_or(0)
    }
    /// Marginal counts as stable; an exponent passes exactly through 0 at a fold.
    fn stability_test(&self, p: &MhbPoint, _out: bool) -> f64 {
        let r = p.max_re / p.omega;
        if r.is_nan() {
            -1.0
        } else {
            r - MARGINAL_TOL
        }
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
    fn point(&self, c: &Corr, t: DVector<f64>, full: bool) -> Result<MhbPoint> {
        let (q, w) = self.physical(&c.y);
        let e = &c
            .eval
            .as_ref()
            .ok_or_else(|| QzsError::NoConvergence {
                what: "corrector",
                detail: "no evaluation".into(),
            })?
            .phys;
        let lay = self.mhb.layout();
        let uq = self.mhb.relative(&q);
        let ns = self.mhb.samples();
        let (floquet, max_re, acc) = if self.hill && full {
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
        // residual only: the check needs no Jacobian
        let aft_error = if self.aft_check && full {
            self.fine.residual(&q, w)?.amax() / self.rs
        } else {
            f64::NAN
        };
        let pp = |v: &[f64]| {
            if full {
                half_peak_to_peak(lay, v, ns)
            } else {
                f64::NAN
            }
        };
        Ok(MhbPoint {
            aft_error,
            x_pp: pp(&q),
            u_pp: pp(&uq),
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
