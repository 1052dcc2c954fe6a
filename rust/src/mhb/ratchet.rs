//! The steady ratchet by multi-harmonic balance: a branch problem of the continuation engine.
//!
//! With a static load `L` carried by the contact the element sticks while
//! `L - slip_force <= g(s) <= L + slip_force` (thresholds `s_dn < 0 < s_up` of the stretch), and
//! the mass obeys `m u'' + c u' + g(s) = -m z'' - dW` (`dW` the payload mismatch). There is no
//! spring in parallel with the contact, so a steady state need not be periodic in position: the
//! stretch `s = u - w` is T-periodic while `u = u_p + v t` drifts, the slider slipping by the
//! drift per cycle `delta = v T` every period. The mean of the mass equation is
//! `c v + mean g(s) + dW = 0`.
//!
//! # Unknowns, and why
//! `u` has no restoring force: adding a constant to `u` (and to `w`) changes nothing, so the
//! mean of `u_p` is not an unknown (it is fixed at 0; `x` is reported with zero mean). What
//! remains free is ONE scalar that says where the slider sits relative to the periodic part, and
//! it must cover two regimes continuously: stuck (`delta = 0`, `w` a constant anywhere in the
//! admissible interval `[r_lo, r_hi] = [max u_p - s_up, min u_p - s_dn]`, selected by the mean
//! equation) and ratcheting (`w` given by the march, `delta != 0` selected by the mean
//! equation). The unknown is the slider level `p` [m]:
//!
//! * `r_lo <= p <= r_hi`: stuck with `w = p`, `delta = 0`;
//! * `p > r_hi`: ratchet down, `delta = r_hi - p < 0`; `p < r_lo`: ratchet up, `delta = r_lo - p`;
//! * when the loop slips even without drift (`r_lo > r_hi`): `delta = (r_lo + r_hi)/2 - p`.
//!
//! This map is continuous (at `p = r_hi` the ratchet march starts at the minimum with
//! `w = min u - s_dn = r_hi`, the stuck state touching the threshold) and piecewise smooth;
//! the unknowns `y = (p, a_1, b_1, ..., a_H, b_H)` of the absolute periodic motion `x_p` give a
//! square system of 2H + 1 balance rows (mean, sin, cos). The Jacobian is exact: the march's
//! derivative at fixed `delta` plus its `delta`-derivative times `d delta/d(p, q)` (the extremes
//! of `u_p` move with the basis at their angles).
//!
//! # Corners
//! The residual is continuous where the slider level reaches an end of the stuck interval, its
//! Jacobian jumps there (the drift's column switches on). That corner is located exactly and
//! inserted as a branch point by the kink finder the multi-harmonic branch uses
//! (`mhb::continuation::Corners`): Newton on `[R; g] = 0` with the slip gap
//! `g = slip_margin / Z`, `slip_margin = max(r_lo - p, p - r_hi)` (positive while slipping) and
//! its exact gradient, then the one-sided tangents and Hill (stuck side on the fixed-drift
//! Jacobian with the mean, ratcheting side with the drift's damping) just off it. Where the loop
//! slips even without drift (`r_lo > r_hi`) the margin is at least `(r_lo - r_hi) / 2 > 0`:
//! there is no stuck side and no corner. The slip onset/end special points are these corners.
//!
//! # Stability
//! Stuck: Hill on the Jacobian at fixed drift with the mean (the motion is smooth there).
//! Slipping: the multipliers of the variational equation of the stick and slip phases along the
//! motion ([`crate::mhb::floquet`]), the translation of mass and slider left out. Hill's method
//! there (with the drift's damping of the mean velocity) took the stretch accumulated since the
//! last slip as periodic and misjudged bands of some branches: on a design of the tests a
//! period-doubling band (multiplier -1.24) came out stable and a stable band unstable.

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use crate::cont::{self, BranchProblem, RunBranch, Test};
use crate::error::{invalid, QzsError, Result};
use crate::mhb::aft::{extremes, Layout, Mhb, MhbEval};
use crate::mhb::continuation::{
    dense_branch_items, hill_on, Corners, Dense, MhbPoint, MhbSpecial, Scaled,
};
use crate::poll::Poll;

type Corr = crate::mhb::continuation::Corr<RatchetEval>;

/// The ratchet balance: the full harmonic set 0..=H with the thresholds of a static load.
#[derive(Debug, Clone)]
pub struct Ratchet {
    mhb: Mhb,
    /// Payload mismatch dW [N].
    dw: f64,
}

/// Residual and Jacobian at one point (physical units).
#[derive(Debug, Clone)]
pub struct RatchetEval {
    /// 2H + 1 rows [N].
    pub r: DVector<f64>,
    /// dR/d(p, a_1, b_1, ...) [N/m] with dR/domega as the last column.
    pub jac: DMatrix<f64>,
    /// The Jacobian at fixed drift on the full layout (mean column = translation), for Hill.
    pub hill: MhbEval,
    /// Drift per cycle [m] (negative: sinking).
    pub delta: f64,
    pub stuck: bool,
    /// Slip phases per period (0 when stuck) and their directions (`March::slip_code`).
    pub slip_phases: usize,
    pub slip_code: u64,
    /// max and min of the periodic part of u [m].
    pub u_max: f64,
    pub u_min: f64,
    /// max(r_lo - p, p - r_hi) [m]: the slider level outside the stuck interval (negative: stuck).
    pub slip_margin: f64,
    /// d(slip_margin)/d(p, a_1, b_1, ...) [-]: p enters with +-1, the extreme of u_p at the
    /// active end moves with the basis at its angle (a turning point: the angle drops out).
    pub dmargin: Vec<f64>,
}

impl Ratchet {
    /// `mhb` on the full layout (0..=H with the mean), `load` the static load L [N] in
    /// `[0, slip_force)`, `dw` the payload mismatch [N] (finite).
    pub fn new(mhb: Mhb, load: f64, dw: f64) -> Result<Self> {
        let lay = mhb.layout();
        if !(lay.mean && lay.orders.len() == lay.max_order()) {
            return invalid(
                "full_harmonics",
                0.0,
                "the ratchet balance needs the full harmonic set 0..=H",
            );
        }
        if !mhb.isolator().has_friction() {
            return invalid(
                "slip_force",
                mhb.isolator().slip_force,
                "0 < slip_force < inf [N] (the ratchet balance needs a friction contact)",
            );
        }
        if !dw.is_finite() {
            return invalid("payload_mismatch", dw, "-inf < payload_mismatch < inf [N]");
        }
        let mhb = mhb.with_static_load(load)?;
        Ok(Ratchet { mhb, dw })
    }

    pub fn mhb(&self) -> &Mhb {
        &self.mhb
    }
    pub fn dw(&self) -> f64 {
        self.dw
    }
    /// Number of unknowns (2H + 1).
    pub fn len(&self) -> usize {
        self.mhb.len()
    }
    pub fn is_empty(&self) -> bool {
        self.mhb.is_empty()
    }

    /// Full-layout coefficients of x_p (mean 0) from the unknowns `v = (p, a_1, b_1, ...)`.
    pub fn coefficients(&self, v: &[f64]) -> Vec<f64> {
        let mut q = v.to_vec();
        q[0] = 0.0;
        q
    }

    /// Residual and exact Jacobian at unknowns `v` [m] and `omega` [rad/s].
    pub fn eval(&self, v: &[f64], omega: f64) -> Result<RatchetEval> {
        let mhb = &self.mhb;
        let lay = mhb.layout();
        let nc = lay.len();
        if v.len() != nc {
            return invalid(
                "q",
                v.len() as f64,
                "len(q) = 2 H + 1 (slider level and the harmonics 1..=H)",
            );
        }
        if !(omega.is_finite() && omega > 0.0) || v.iter().any(|x| !x.is_finite()) {
            return invalid(
                "omega",
                omega,
                "0 < omega < inf [rad/s] with finite coefficients",
            );
        }
        let p = v[0];
        let q = self.coefficients(v);
        let uq = mhb.relative(&q);
        let thr = mhb.thresholds();
        let ((th_max, u_max), (th_min, u_min)) =
            extremes(lay, &uq, mhb.sample_values(&uq).as_slice());
        let (r_lo, r_hi) = (u_max - thr.s_up, u_min - thr.s_dn);
        let mut phi_max = vec![0.0; nc];
        let mut phi_min = vec![0.0; nc];
        lay.basis(th_max, &mut phi_max);
        lay.basis(th_min, &mut phi_min);
        // delta(p, q) and its gradient (over q's full layout; column 0 is p)
        let mut dd = vec![0.0; nc];
        let (delta, stuck) = if r_lo <= r_hi {
            if p > r_hi {
                dd.copy_from_slice(&phi_min);
                (r_hi - p, false)
            } else if p < r_lo {
                dd.copy_from_slice(&phi_max);
                (r_lo - p, false)
            } else {
                (0.0, true)
            }
        } else {
            for c in 0..nc {
                dd[c] = 0.5 * (phi_max[c] + phi_min[c]);
            }
            (0.5 * (r_lo + r_hi) - p, false)
        };
        dd[0] = -1.0; // d delta / dp (the mean of x_p is not an unknown)
        let slip_margin = (r_lo - p).max(p - r_hi);
        // its gradient: p - r_hi = p - min u_p + s_dn above the middle of the interval, else
        // r_lo - p = max u_p - s_up - p (column 0 is p: the mean of x_p is not an unknown)
        let dmargin: Vec<f64> = if p - r_hi >= r_lo - p {
            (0..nc)
                .map(|c| if c == 0 { 1.0 } else { -phi_min[c] })
                .collect()
        } else {
            (0..nc)
                .map(|c| if c == 0 { -1.0 } else { phi_max[c] })
                .collect()
        };
        let proj = mhb.projection();
        let (mut slip_phases, mut slip_code) = (0, 1);
        let (mut r, jfix, dr_dd) = if stuck {
            let phi = mhb.basis_samples();
            let ns = mhb.samples();
            let mut f = DVector::zeros(ns);
            let mut df = DMatrix::zeros(ns, nc);
            let us = phi * DVector::from_column_slice(&uq);
            let iso = mhb.isolator();
            for j in 0..ns {
                let (g, k) = iso.force_and_stiffness(us[j] - p);
                f[j] = g;
                for c in 0..nc {
                    df[(j, c)] = k * phi[(j, c)];
                }
                // column 0 of the fixed-drift Jacobian: the mean of u (= -dw/dp): k
            }
            let r = proj * f;
            let jfix = proj * df;
            (r, jfix, DVector::zeros(nc))
        } else {
            let mr = mhb.march_drift(&q, delta);
            let r = proj * DVector::from_vec(mr.f) + &mr.corr;
            let jfix = proj * mr.dfdq + &mr.dcorr;
            let dr_dd = proj * DVector::from_vec(mr.dfdd) + &mr.dcorr_dd;
            (slip_phases, slip_code) = (mr.slip_phases, mr.slip_code);
            (r, jfix, dr_dd)
        };
        // linear terms on the orders k >= 1 (as Mhb::eval), dR/domega in the last column
        let mut jf = DMatrix::zeros(nc, nc + 1);
        jf.view_mut((0, 0), (nc, nc)).copy_from(&jfix);
        mhb.add_linear(&q, omega, Some(&mut r), Some(&mut jf));
        // mean row: the drift velocity's viscous force and the payload mismatch
        let c = mhb.c();
        let tau = 1.0 / (2.0 * PI);
        r[0] += c * omega * delta * tau + self.dw;
        jf[(0, nc)] = c * delta * tau;
        let mut dr_dd = dr_dd;
        dr_dd[0] += c * omega * tau;
        // total Jacobian in (p, a_1, b_1, ...)
        let mut jac = DMatrix::zeros(nc, nc + 1);
        for i in 0..nc {
            for j in 1..nc {
                jac[(i, j)] = jf[(i, j)] + dr_dd[i] * dd[j];
            }
            jac[(i, 0)] = if stuck { -jf[(i, 0)] } else { dr_dd[i] * dd[0] };
            jac[(i, nc)] = jf[(i, nc)];
        }
        let mut hj = jf;
        hj.column_mut(nc).fill(0.0);
        let hill = MhbEval {
            r: r.clone(),
            jac: hj,
            stuck,
            slip_samples: 0,
            slip_phases,
            slip_code,
            u_max,
            u_min,
        };
        Ok(RatchetEval {
            r,
            jac,
            hill,
            delta,
            stuck,
            slip_phases,
            slip_code,
            u_max,
            u_min,
            slip_margin,
            dmargin,
        })
    }

    /// The slip margin [m] at unknowns `v` [m] from the extremes of u_p over the samples (no
    /// march: a cheap trigger for the corner search).
    pub(crate) fn sampled_margin(&self, v: &[f64]) -> f64 {
        let mhb = &self.mhb;
        let s = mhb.sample_values(&mhb.relative(&self.coefficients(v)));
        let thr = mhb.thresholds();
        let (r_lo, r_hi) = (s.max() - thr.s_up, s.min() - thr.s_dn);
        (r_lo - v[0]).max(v[0] - r_hi)
    }
}

/// What a point of the ratchet branch adds to the multi-harmonic point.
#[derive(Debug, Clone)]
pub struct Drift {
    /// Slider level p [m].
    pub level: f64,
    /// Drift per cycle [m] (0 where stuck, negative = sinking).
    pub delta: f64,
    slip_margin: f64,
}

/// One point of the ratchet branch: `q` the full-layout coefficients of x_p [m] (mean 0).
pub type RatchetPoint = MhbPoint<Drift>;

/// A special point of the ratchet branch.
pub type RatchetSpecial = MhbSpecial;

pub type RatchetBranch = cont::Branch<RatchetPoint, RatchetSpecial>;

/// A scaled evaluation.
pub type RatchetScaled = Scaled<RatchetEval>;

/// The scaled ratchet problem: `y = (v / Z, omega / ws)`, residual over kv Z.
pub struct RatchetContinuation {
    pr: Ratchet,
    fine: Ratchet,
    d: Dense,
    /// May the start fall back on a continuation from a lower frequency (not inside one)?
    from_lower: bool,
}

impl RatchetContinuation {
    pub fn new(pr: Ratchet, omega_scale: f64) -> Result<Self> {
        let m = pr.mhb();
        let d = Dense::new(m, pr.len(), omega_scale)?;
        let load = 0.5 * (m.thresholds().f_up + m.thresholds().f_dn);
        let fine = Ratchet::new(m.doubled()?, load, pr.dw())?;
        Ok(RatchetContinuation {
            pr,
            fine,
            d,
            from_lower: true,
        })
    }

    /// The start at w_min by continuation from below, when Newton does not converge there from
    /// the single-harmonic guess nor from fewer orders: the branch of the same balance from
    /// w_min (1 - delta) (delta = 2, 5, 10 %; no Hill, no refinement) up to its first crossing
    /// of w_min (the lower branch, as the single-harmonic start's smallest amplitude), and the
    /// start corrected at w_min from the branch interpolated there. None when no such branch
    /// reaches w_min.
    fn start_from_lower(
        &self,
        opt: &cont::ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<Option<(Corr, ())>> {
        let w = opt.w_min;
        for delta in [0.02, 0.05, 0.1] {
            // the omega scale of a run over the window (the state's scale is Z's, shared)
            let mut inner = RatchetContinuation::new(self.pr.clone(), 0.1 * delta * w)?;
            inner.from_lower = false;
            let lo = cont::ContinuationOptions {
                w_min: w * (1.0 - delta),
                w_max: w,
                hill: false,
                refine: false,
                max_points: opt.max_points.min(400),
                ..*opt
            };
            let b = match cont::run_polled(&inner, &lo, poll) {
                Ok(b) => b,
                Err(QzsError::Newton { .. }) => continue,
                Err(e) => return Err(e),
            };
            let Some(k) = b
                .points
                .windows(2)
                .position(|q| q[0].omega < w && q[1].omega >= w)
            else {
                continue;
            };
            let (a, c) = (&b.points[k], &b.points[k + 1]);
            let f = (w - a.omega) / (c.omega - a.omega);
            let mut y0 = &a.y + (&c.y - &a.y) * f;
            let n = y0.len() - 1;
            y0[n] = w / self.d.ws;
            match self.d.start_from(self, y0, 200, "ratchet", opt, poll) {
                Ok(r) => return Ok(Some(r)),
                Err(QzsError::Newton { .. }) => continue,
                Err(e) => return Err(e),
            }
        }
        Ok(None)
    }
}

impl RunBranch for RatchetContinuation {
    type Model = Ratchet;
    type Special = RatchetSpecial;
    fn build(pr: Ratchet, omega_scale: f64, opt: &cont::ContinuationOptions) -> Result<Self> {
        let mut prob = RatchetContinuation::new(pr, omega_scale)?;
        prob.d.hill = opt.hill;
        Ok(prob)
    }
    fn special(s: cont::SpecialPoint<RatchetPoint>) -> RatchetSpecial {
        MhbSpecial::of(s)
    }
}

impl BranchProblem for RatchetContinuation {
    type Eval = RatchetScaled;
    type Point = RatchetPoint;
    dense_branch_items!();

    fn eval(&self, y: &DVector<f64>, _side: ()) -> Result<RatchetScaled> {
        let (v, w) = self.d.physical(y);
        let e = self.pr.eval(&v, w)?;
        let (r, js) = self.d.scale(&e.r, &e.jac);
        Ok(Scaled { phys: e, r, js })
    }
    fn start(&self, opt: &cont::ContinuationOptions, poll: &mut Poll) -> Result<(Corr, ())> {
        // damped Newton: at most 200 iterations
        let (m, what) = (self.pr.mhb(), "ratchet");
        let first = self.d.start(self, m.isolator(), 200, what, opt, poll);
        let load = 0.5 * (m.thresholds().f_up + m.thresholds().f_dn);
        let below = |lower: Layout, poll: &mut Poll| {
            Mhb::new(m.isolator(), m.z(), lower, m.samples())
                .and_then(|mb| Ratchet::new(mb, load, self.pr.dw()))
                .and_then(|pr| RatchetContinuation::new(pr, self.d.ws))
                .and_then(|mut c| {
                    c.from_lower = false; // the full balance falls back on it, once
                    c.start(opt, poll)
                })
        };
        let r = self
            .d
            .or_from_below(self, first, below, (m.layout(), 200, what), opt, poll);
        if !(self.from_lower && matches!(r, Err(QzsError::Newton { .. }))) {
            return r;
        }
        self.start_from_lower(opt, poll)?.map_or(r, Ok)
    }
    fn solutions_at_start(&self, opt: &cont::ContinuationOptions) -> Result<usize> {
        self.d.solutions_at_start(self.pr.mhb().isolator(), opt)
    }
    fn linear(&self) -> bool {
        false
    }

    fn make_point(&self, c: &Corr, t: DVector<f64>, _side: ()) -> Result<RatchetPoint> {
        self.point(c, t, true)
    }
    /// The slip onset and end are corners inserted by the kink hooks, not a test function.
    fn tests(&self) -> &'static [Test] {
        &[Test::Fold, Test::Stability, Test::PeakTAbs, Test::PeakTRel]
    }
    /// The corner's equation: the slip margin vanishes, `g = slip_margin / Z` (positive while
    /// the element slips), with its exact gradient in the scaled unknowns (`Z` cancels; omega
    /// does not enter).
    fn constraint(&self, _y: &DVector<f64>, e: &RatchetScaled) -> (f64, DVector<f64>) {
        let e = &e.phys;
        let n = self.pr.len();
        let mut row = DVector::zeros(n + 1);
        for (i, d) in e.dmargin.iter().enumerate() {
            row[i] = *d;
        }
        (e.slip_margin / self.pr.mhb().z(), row)
    }
}

impl RatchetContinuation {
    /// A branch point; `full`: with Hill (when on), the sampling check and the peak-to-peak
    /// signals, else without them (NaN).
    fn point(&self, c: &Corr, t: DVector<f64>, full: bool) -> Result<RatchetPoint> {
        let (v, w) = self.d.physical(&c.y);
        let e = Dense::phys(c)?;
        let drift = Drift {
            level: v[0],
            delta: e.delta,
            slip_margin: e.slip_margin,
        };
        let mut p = MhbPoint::new(c, t, self.pr.coefficients(&v), w, &e.hill, drift);
        if self.d.hill && full {
            p.set_hill(self.hill(&v, w, e)?);
        }
        if full {
            self.check_and_signals(&mut p)?;
        }
        Ok(p)
    }

    /// The Floquet exponents of an evaluation at unknowns `v` [m] and `w` [rad/s]: stuck, Hill
    /// on the fixed-drift Jacobian with the mean (the motion is smooth there); slipping, the
    /// multipliers of the variational equation of the stick and slip phases along the motion
    /// ([`crate::mhb::floquet`]; Hill's periodic ansatz misjudges them on this branch, see
    /// [`monodromy_exponents`]).
    fn hill(&self, v: &[f64], w: f64, e: &RatchetEval) -> Result<crate::mhb::hill::HillFloquet> {
        let m = self.pr.mhb();
        let iso = m.isolator();
        if e.stuck {
            hill_on(m.layout(), &e.hill, iso.m, m.c(), w, false)
        } else {
            let q = self.pr.coefficients(v);
            monodromy_exponents(m, &q, (e.delta, v[0]), w)
        }
    }

    /// The sampling check (2N samples) and the peak-to-peak signals.
    fn check_and_signals(&self, p: &mut RatchetPoint) -> Result<()> {
        let (v, _) = self.d.physical(&p.y);
        p.aft_error = self.fine.eval(&v, p.omega)?.r.amax() / self.d.rs;
        p.set_peak_to_peak(self.pr.mhb());
        Ok(())
    }
}

/// The one kink finder of the dense branches on the slip margin: a corner where the slider
/// level reaches an end of the stuck interval. Where the loop slips even without drift
/// (`r_lo > r_hi`) the margin is at least `(r_lo - r_hi) / 2 > 0`: no stuck side, no corner.
impl Corners<RatchetEval, Drift> for RatchetContinuation {
    fn dense(&self) -> &Dense {
        &self.d
    }
    fn has_corners(&self) -> bool {
        true // the ratchet balance always has a friction contact
    }
    fn point_gap(&self, p: &RatchetPoint) -> f64 {
        p.extra.slip_margin / self.pr.mhb().z()
    }
    fn eval_gap(&self, e: &RatchetEval) -> f64 {
        e.slip_margin / self.pr.mhb().z()
    }
    fn predicted_gap(&self, y: &DVector<f64>) -> f64 {
        let (v, _) = self.d.physical(y);
        self.pr.sampled_margin(&v) / self.pr.mhb().z()
    }
    /// The margin moves with p (+-1) and with one extreme of u_p, by at most
    /// sqrt(orders) |dq|_2 (Cauchy-Schwarz over the orders): at most sqrt(orders + 1) per unit
    /// scaled step.
    fn gap_rate(&self) -> f64 {
        (self.pr.mhb().layout().orders.len() as f64 + 1.0).sqrt()
    }
    fn stuck(&self, e: &RatchetEval) -> bool {
        e.stuck
    }
    fn bare_point(&self, c: &Corr, t: DVector<f64>) -> Result<RatchetPoint> {
        self.point(c, t, false)
    }
    fn side_hill(
        &self,
        y: &DVector<f64>,
        e: &RatchetEval,
    ) -> Result<crate::mhb::hill::HillFloquet> {
        let (v, w) = self.d.physical(y);
        self.hill(&v, w, e)
    }
    fn finish(&self, k: &mut RatchetPoint) -> Result<()> {
        self.check_and_signals(k)
    }
}

/// Grid intervals per period of the variational equation on the ratchet branch: RK4's error
/// falls like steps^-4 (the switches are located inside the intervals); at 1024 the
/// multipliers are within 1e-9 of those at 32768 on the designs of the tests.
pub(crate) const MONODROMY_STEPS: usize = 1024;

/// Floquet exponents `ln(mu) / T` [1/s] (largest real part first) of the orbit with coefficients
/// `q` [m], (drift per cycle, slider level) [m] and `w` [rad/s] from the multipliers of the
/// variational equation of its stick and slip phases ([`crate::mhb::floquet`]). Each slip phase
/// makes one multiplier 0 (to rounding): its exponent is `ln |mu| / T`, at most
/// `ln(f64::MIN_POSITIVE) / T = -708 / T` (a fast decay, never the dominant one).
/// Hill's method on the balance's Jacobian takes the stretch accumulated since the last slip as
/// periodic; on this branch that can turn a multiplier of -1.24 (period doubling) into one of
/// modulus 0.91 (measured), so slipping points take these. No accuracy indicator (NaN).
pub(crate) fn monodromy_exponents(
    m: &Mhb,
    q: &[f64],
    orbit: (f64, f64),
    w: f64,
) -> Result<crate::mhb::hill::HillFloquet> {
    let mu = crate::mhb::floquet::monodromy_multipliers(m, q, orbit, w, MONODROMY_STEPS)?;
    let t = 2.0 * PI / w;
    let exponents =
        mu.map(|z| num_complex::Complex64::new(z.norm().max(f64::MIN_POSITIVE).ln(), z.arg()) / t);
    Ok(crate::mhb::hill::HillFloquet {
        exponents,
        max_re: exponents[0].re,
        accuracy: f64::NAN,
        accuracies: [f64::NAN; 2],
        spectrum: exponents.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cont::{Constraint, SpecialKind};
    use crate::mhb::aft::{default_samples, fine_march};
    use crate::model::params::Isolator;
    use crate::testing::assert_jacobian;

    fn problem(load: f64, dw: f64, h: usize) -> Ratchet {
        let iso = Isolator::paper();
        let z = 0.03 * iso.a;
        let mhb = Mhb::new(&iso, z, Layout::full(h).unwrap(), default_samples(h)).unwrap();
        Ratchet::new(mhb, load, dw).unwrap()
    }

    /// The ratchet continuation runs through the one engine entry point of [`RunBranch`]: a
    /// check that never fails leaves the branch unchanged, one that fails aborts it.
    #[test]
    fn check_error_aborts_the_run() {
        let wn = Isolator::paper().omega_n();
        let opt = cont::ContinuationOptions::new(0.02 * wn, 0.6 * wn);
        cont::check_error_aborts_the_run::<RatchetContinuation>(|| problem(9.81, 0.3, 3), &opt);
    }

    /// The exact Jacobian against central differences in every regime: stuck, ratchet down
    /// (p > r_hi), ratchet up (p < r_lo), and slipping without drift.
    #[test]
    fn jacobian_matches_central_differences() {
        for (load, level, u1) in [
            (9.81, 0.0, 0.002),
            (9.81, 0.004, 0.006),
            (9.81, -0.03, 0.006),
            (0.0, 0.001, 0.03),
            (5.0, 0.002, 0.02),
        ] {
            let pr = problem(load, 0.3, 4);
            let n = pr.len();
            let mut v = vec![0.0; n];
            v[0] = level;
            for k in 1..=4 {
                let a = u1 / (k * k) as f64;
                v[2 * k - 1] = a * (0.7 + 0.2 * (k as f64).cos());
                v[2 * k] = a * 0.6 * (1.3 + k as f64).sin();
            }
            v[1] += pr.mhb().z();
            let w = 0.2 * Isolator::paper().omega_n();
            let e = pr.eval(&v, w).unwrap();
            eprintln!(
                "L={load} p={level}: delta={:.3e} stuck={}",
                e.delta, e.stuck
            );
            let x: Vec<f64> = v.iter().copied().chain([w]).collect();
            let h = |j| if j < n { 1e-8 } else { 1e-6 * w };
            let r = |x: &[f64]| pr.eval(&x[..n], x[n]).unwrap().r.as_slice().to_vec();
            // piecewise smooth: exact to O(h^2) away from switches; rounding eps |R| / h ~ 1e-7
            // relative to kv
            let what = format!("L={load} p={level} delta={} stuck={}", e.delta, e.stuck);
            let jac = |i: usize, j: usize| e.jac[(i, j)];
            assert_jacobian(&x, h, r, jac, (2e4, 1e-5), &what);
            // the slip margin's gradient (the corner's constraint row), piecewise smooth in the
            // same way: entries O(1), rounding eps |u| / h ~ 1e-10, truncation O(h^2)
            let m = |x: &[f64]| vec![pr.eval(&x[..n], x[n]).unwrap().slip_margin];
            let dm = |_: usize, j: usize| if j < n { e.dmargin[j] } else { 0.0 };
            assert_jacobian(&x, h, m, dm, (1.0, 1e-6), &format!("margin, {what}"));
        }
    }

    /// The corners that the kink hooks insert on the ratchet branch (Table 1 with a 5 N load,
    /// Z = 0.05 a, H = 5: a slip onset into the ratchet and a slip end back to stuck) against
    /// the branch itself and against single-frequency solves: the slip margin vanishes and the
    /// residual is converged there, each one-sided tangent is the limit of the secants to points
    /// corrected at a short arc distance on its side, and the corner's omega is where the
    /// fixed-omega solutions switch between stuck and ratcheting.
    #[test]
    fn corners_on_the_slip_margin_with_the_tangents_and_omega_of_the_branch() {
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let z = 0.05 * iso.a;
        let h = 5;
        let mhb = Mhb::new(&iso, z, Layout::full(h).unwrap(), default_samples(h)).unwrap();
        let pr = Ratchet::new(mhb, 5.0, 0.0).unwrap();
        let opt = cont::ContinuationOptions::new(0.02 * wn, 0.6 * wn);
        let prob = RatchetContinuation::build(pr, (opt.w_max - opt.w_min) / 10.0, &opt).unwrap();
        let br = cont::run_polled(&prob, &opt, &mut Poll::never()).unwrap();
        assert_eq!(br.status, cont::Status::Complete, "{}", br.message);
        let corners: Vec<&RatchetPoint> = br.points.iter().filter(|p| p.corner.is_some()).collect();
        let kinds: Vec<_> = br
            .special
            .iter()
            .filter(|s| matches!(s.kind, SpecialKind::SlipOnset | SpecialKind::SlipEnd))
            .map(|s| (s.kind, s.point.omega / wn))
            .collect();
        eprintln!("{} points, corners at {kinds:?}", br.points.len());
        assert!(corners.len() >= 2, "{}", corners.len());
        assert_eq!(kinds.len(), corners.len());
        let mut e_w = DVector::zeros(prob.pr.len() + 1);
        e_w[prob.pr.len()] = 1.0;
        for p in corners {
            let c = p.corner.as_ref().unwrap();
            assert!(p.stuck);
            // the corner's own Newton solves g = slip_margin / Z = 0 (quadratically, from a
            // residual of 1e-9): measured 1.9e-16 and 3.7e-16 Z, the rounding of the margin's
            // terms (|p|, |u_p| up to ~10 Z); 1e-12 Z leaves room for other machines
            assert!(
                p.extra.slip_margin.abs() <= 1e-12 * z,
                "margin {:e}",
                p.extra.slip_margin
            );
            let e = prob.eval(&p.y, ()).unwrap();
            eprintln!(
                "margin {:.2e} Z, scaled residual {:.2e}",
                p.extra.slip_margin / z,
                e.r.amax()
            );
            // converged to the corrector's tolerance on the scaled residual (measured 1.7e-17)
            assert!(e.r.amax() <= prob.d.tol_res, "{:e}", e.r.amax());
            // |secant - tangent| at arc distance h on the side of t (sign -1: arriving)
            let secant = |t: &DVector<f64>, sign: f64, h: f64| {
                crate::testing::corner_secant_error(&prob, &p.y, t, sign, h)
            };
            let angle = c.t_in.dot(&p.t).clamp(-1.0, 1.0).acos();
            eprintln!(
                "omega/wn {:.10} onset {}: angle {angle:.3e} rad",
                p.omega / wn,
                c.onset
            );
            // the arriving side is the stuck one at an onset, the leaving side at an end
            for (t, sign, stuck_side) in [(&c.t_in, -1.0, c.onset), (&p.t, 1.0, !c.onset)] {
                let (e6, e8) = (secant(t, sign, 1e-6), secant(t, sign, 1e-8));
                eprintln!(
                    "  {} side: secant errors {e6:.2e} {e8:.2e} at 1e-6, 1e-8",
                    if stuck_side { "stuck" } else { "ratchet" }
                );
                if stuck_side {
                    // smooth: O(h) curvature plus the rounding of the corrected points
                    // (~1e-15 / h); measured 2.6e-9 and 1.3e-8 at 1e-6 (2e-7 at 1e-8: the
                    // rounding), far below the angle between the sides (1.3 and 1.1 rad)
                    assert!(e6 < 1e-7, "{e6:e}");
                } else {
                    // the slip arcs grow like sqrt of the distance, so does the secant error
                    // (measured 5.7e-6 / 6.7e-7 and 1.8e-5 / 1.5e-6 at 1e-6 / 1e-8: ratios of
                    // 8.4 and 12, sqrt(100) = 10); an error
                    // of the tangent itself would show as a floor (a ratio towards 1)
                    assert!(e8 < 1e-5 && e6 / e8 > 5.0, "{e6:e} {e8:e}");
                }
            }
            // stuck or ratcheting at fixed omega, Newton from the corner (fixed omega: the
            // arc constraint along e_w)
            let stuck_at = |w: f64| -> bool {
                let mut y = p.y.clone();
                y[prob.pr.len()] = w / prob.d.ws;
                let cc = cont::correct(
                    &prob,
                    y.clone(),
                    Constraint::Arc {
                        t: &e_w,
                        y_pred: &y,
                    },
                    (),
                    30,
                    &mut Poll::never(),
                )
                .unwrap();
                assert!(cc.converged, "omega {w}");
                cc.eval.unwrap().phys.slip_margin <= 0.0
            };
            // the stuck side is where the arriving (onset) or leaving (end) tangent points
            let t_stuck = if c.onset {
                -c.t_in[prob.pr.len()]
            } else {
                p.t[prob.pr.len()]
            };
            let dw = 1e-4 * p.omega * t_stuck.signum();
            // asymmetric, so that no midpoint falls on the corner itself
            let (mut ws_, mut wr) = (p.omega + dw, p.omega - 1.7 * dw);
            assert!(stuck_at(ws_) && !stuck_at(wr));
            // bisection down to a bracket of 1e-13 omega (32 halvings of 2.7e-4): the switch of
            // the fixed-omega solutions lies in the bracket, its midpoint within 5e-14 of it
            while (ws_ - wr).abs() > 1e-13 * p.omega {
                let mid = 0.5 * (ws_ + wr);
                if stuck_at(mid) {
                    ws_ = mid;
                } else {
                    wr = mid;
                }
            }
            let rel = (0.5 * (ws_ + wr) - p.omega).abs() / p.omega;
            eprintln!("  bisection: relative difference in omega {rel:.2e}");
            // the corner inside the final bracket (measured 2.2e-14 at both corners: where
            // 10/27 of the first bracket falls in the last one; the corrector's omega error
            // ~1e-15 adds nothing visible)
            assert!(rel <= 1e-13, "{rel:e}");
        }
    }

    /// A corner that no kink hook locates: a design carrying the payload (slip force 23.3 N)
    /// at Zhat 0.0366, H = 5, where a second (upward) slip per cycle begins near Omega 0.3613.
    /// The leaving piece turns back by more than 90 degrees in the scaled unknowns, so the
    /// corrector along the arriving tangent alternates between the pieces at every step (the
    /// branch used to end there with step_underflow). The engine crosses it along the null
    /// direction of the Jacobian just beyond: the branch completes, exactly one pair of
    /// consecutive points has tangents more than 90 degrees apart, at that Omega, and the first
    /// of them is the one `corner` special point, located by bisection on the slip phases per
    /// cycle.
    #[test]
    fn a_corner_without_a_kink_hook_is_crossed() {
        let iso = Isolator::new(
            1.0, 39482.29, 2432.27, 0.08, 0.13293, 23.3, 0.00295, 9.81, 0.0,
        )
        .unwrap();
        let wn = iso.omega_n();
        let h = 5;
        let mhb = Mhb::new(
            &iso,
            0.0366 * iso.a,
            Layout::full(h).unwrap(),
            default_samples(h),
        )
        .unwrap();
        let pr = Ratchet::new(mhb, 9.81, 0.0).unwrap();
        let opt = cont::ContinuationOptions::new(0.05 * wn, 3.0 * wn);
        let prob = RatchetContinuation::build(pr, (opt.w_max - opt.w_min) / 10.0, &opt).unwrap();
        let br = cont::run_polled(&prob, &opt, &mut Poll::never()).unwrap();
        assert_eq!(br.status, cont::Status::Complete, "{}", br.message);
        let turns: Vec<f64> = br
            .points
            .windows(2)
            .filter(|q| q[0].t.dot(&q[1].t) < 0.0)
            .map(|q| q[1].omega / wn)
            .collect();
        eprintln!("{} points, turns at Omega {turns:?}", br.points.len());
        assert_eq!(turns.len(), 1, "{turns:?}");
        assert!((turns[0] - 0.3613).abs() < 1e-3, "{turns:?}");
        // reported as the one corner special point, at the point before the turn
        let corners: Vec<_> = br
            .special
            .iter()
            .filter(|s| s.kind == SpecialKind::Corner)
            .collect();
        assert_eq!(corners.len(), 1);
        let i = corners[0].index;
        // located by bisection on the slip phases per cycle: refined, not smooth
        assert!(!corners[0].smooth && corners[0].refined);
        assert!(br.points[i].t.dot(&br.points[i + 1].t) < 0.0);
        // Independent check (the return mapping on a fine grid, its turning points refined):
        // at the located corner a turning point of u that ends no slip reaches a threshold,
        // i.e. a new slip phase begins there; before it, that extreme stays inside the band.
        let m = prob.pr.mhb();
        let per = (1 << 17) / m.samples();
        let margin = |p: &RatchetPoint| stick_extreme_margin(m, &p.q, p.extra.delta, per);
        let (at, before) = (margin(&br.points[i]), margin(&br.points[i - 1]));
        let scale = m.thresholds().s_up - m.thresholds().s_dn;
        eprintln!("stick-extreme margin at the corner {at:.3e} m, before {before:.3e} m, band {scale:.3e} m");
        // measured: 4.2e-16 m at the corner, 3.7e-14 m at the point before (2.3e-11 scaled
        // away); the bisection's 1e-12 (scaled) is 1.6e-15 m of margin here: bound 1e-14 m
        assert!(at.abs() < 1e-14, "{at}");
        assert!(before > 0.0, "{before}");
    }

    /// The smallest distance [m] of the spring stretch from the threshold it approaches at a
    /// turning point of u that ends no slip (an extreme of a stick phase), by the return
    /// mapping on a grid of `per` points per sample over the last of 6 periods from w = 0, for
    /// the coefficients `q` of x [m] and the drift `delta` [m] per period. Every turning point
    /// found on the grid is refined by Newton on u' = 0 (to rounding), and a slip that ends at
    /// one leaves the slider at the refined extreme minus the threshold, so the result carries
    /// no grid error. Negative when such an extreme lies beyond its threshold.
    fn stick_extreme_margin(mhb: &Mhb, q: &[f64], delta: f64, per: usize) -> f64 {
        let thr = mhb.thresholds();
        let uq = mhb.relative(q);
        let lay = mhb.layout();
        let fine = mhb.samples() * per;
        let dr = delta / (2.0 * PI);
        let u_at = |th: f64| lay.eval3(&uq, th).0 + dr * th;
        let turn = |k: usize| {
            let mut th = 2.0 * PI * k as f64 / fine as f64;
            for _ in 0..8 {
                let (_, d1, d2) = lay.eval3(&uq, th);
                th -= (d1 + dr) / d2;
            }
            u_at(th)
        };
        let grid = |k: usize| u_at(2.0 * PI * k as f64 / fine as f64);
        let (mut w, mut slipped, mut best) = (0.0, false, f64::INFINITY);
        let (mut prev, mut cur) = (grid(0), grid(1));
        for k in 1..6 * fine {
            let next = grid(k + 1);
            let sv = cur - w;
            if sv > thr.s_up {
                (w, slipped) = (cur - thr.s_up, true);
            } else if sv < thr.s_dn {
                (w, slipped) = (cur - thr.s_dn, true);
            }
            if (cur - prev) * (next - cur) <= 0.0 {
                let (ut, max) = (turn(k), cur > prev);
                if slipped {
                    w = ut - if max { thr.s_up } else { thr.s_dn };
                } else if k >= 5 * fine {
                    let sv = ut - w;
                    best = best.min(if max { thr.s_up - sv } else { sv - thr.s_dn });
                }
                slipped = false;
            }
            (prev, cur) = (cur, next);
        }
        best
    }

    /// The drifting march against a brute-force return mapping of the drifting input on a fine
    /// grid, marched over 8 periods from w = 0 (the state forgets its start once it has slipped
    /// across the band): forces at the coarse samples of the last period.
    #[test]
    fn drift_march_matches_fine_return_mapping() {
        for (load, delta, u1) in [
            (9.81, -0.004, 0.004),
            (9.81, 0.01, 0.01),
            (3.0, -0.02, 0.03),
        ] {
            let pr = problem(load, 0.0, 5);
            let mhb = pr.mhb();
            let lay = mhb.layout();
            let thr = mhb.thresholds();
            let mut q = vec![0.0; lay.len()];
            for k in 1..=5 {
                let a = u1 / (k * k) as f64;
                q[2 * k - 1] = a * (0.6 + 0.3 * (k as f64).cos());
                q[2 * k] = a * 0.8 * (1.1 * k as f64).sin();
            }
            q[1] += mhb.z();
            let mr = mhb.march_drift(&q, delta);
            let (out, phases) = fine_march(mhb, &q, delta, (thr.s_dn, thr.s_up), 2048, 8);
            eprintln!("L={load} delta={delta}: {} slip phases", mr.slip_phases);
            assert_eq!(mr.slip_phases, phases);
            let mut worst = 0.0f64;
            for (a, b) in mr.f.iter().zip(&out) {
                worst = worst.max((a - b).abs());
            }
            eprintln!("L={load} delta={delta}: max |F - F_fine| = {worst:.2e} N");
            // the fine march misses turning points by O(h_fine^2) in u (k h^2 u ~ 1e-8 N);
            // measured 2e-12 .. 1.3e-8 N: bound 1e-6 N
            assert!(worst < 1e-6, "{worst}");
        }
    }
}
