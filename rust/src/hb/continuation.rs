//! Pseudo-arc-length continuation of the single-harmonic balance, entirely in Rust.
//!
//! Unknowns are scaled, `y = (Xs/Z, Xc/Z, omega/ws)` with `ws = (w_max - w_min)/10`, and the
//! residual is scaled by `kv Z`, so that all components are O(1). The tangent is the cross
//! product of the two rows of the scaled Jacobian: `det [J; t] = |t|^2 > 0`, so this orientation
//! is the same all along a smooth branch (through smooth folds) without any sign heuristics.
//!
//! At the slip kink U = d only `df_c/dU` jumps, so the Jacobians of the two sides differ by
//! `v (grad U)^T`; then `t . grad U = det [J; grad U]` is the SAME on both sides: the branch
//! crosses U = d with a consistent orientation, and the one-sided cross products give the
//! incoming and outgoing tangents of the corner. Kink points are located exactly (Newton on
//! `[R; U - d] = 0`) and inserted into the branch; a non-smooth fold is a kink where the
//! omega-components of the two one-sided tangents have opposite signs.
//!
//! Special points are refined on the branch by a safeguarded Illinois iteration on the
//! arc-length parameter of the interval in which a test function changes sign: folds
//! (omega-component of the tangent), stability changes (max Re of the Floquet exponents), peaks
//! of |X|/Z and U/Z (their derivative along the branch).

use crate::error::{QzsError, Result};
use crate::hb::hill::{floquet, Floquet, MARGINAL_TOL};
use crate::hb::residual::{Hb1, HbEval, Side};
use crate::poll::{self, Poll};

/// Newton convergence: last step (scaled, inf-norm, relative to max(1, |y|)).
const TOL_STEP: f64 = 1e-10;
/// Newton convergence: scaled residual |R| / (kv Z).
const TOL_RES: f64 = 1e-10;
/// The far end of the branch is taken as reached, beyond w_max with omega increasing, on a
/// stable point where the relative motion lags the base by more than acos(-0.7) = 134 degrees
/// (cos phi < -0.7: the post-resonance, inertia-dominated lower branch, on which U -> Z
/// monotonically as omega grows). The upper branch up to its fold stays near 90 degrees or
/// below; the middle branch, also post-resonance, is unstable.
const FAR_END_COS: f64 = -0.7;
/// Stop (status AmplitudeCap) when U exceeds this multiple of max(Z, a).
const AMPLITUDE_CAP: f64 = 100.0;

/// Options of the continuation (defaults from [`ContinuationOptions::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuationOptions {
    /// Frequency window [rad/s]; the branch starts at `w_min`.
    pub w_min: f64,
    pub w_max: f64,
    /// Initial, smallest and largest arc-length step in scaled units.
    pub ds_initial: f64,
    pub ds_min: f64,
    pub ds_max: f64,
    /// Largest accepted angle between successive tangents [rad] (not applied at kinks).
    pub max_angle: f64,
    /// Cap on the number of branch points.
    pub max_points: usize,
    /// Newton iterations per step: cap and target for the step-size control.
    pub max_iter: usize,
    pub target_iter: usize,
    /// Stop (status OmegaCap) when the branch goes beyond this frequency [rad/s].
    pub omega_far: f64,
    /// Refine special points (folds, stability changes, peaks)?
    pub refine: bool,
}

impl ContinuationOptions {
    pub fn new(w_min: f64, w_max: f64) -> Self {
        ContinuationOptions {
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
            refine: true,
        }
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, value: f64, allowed: &'static str| {
            Err(QzsError::InvalidParameter {
                name,
                value,
                allowed,
            })
        };
        if !(self.w_min.is_finite() && self.w_min > 0.0) {
            return bad("w_min", self.w_min, "0 < w_min < w_max < inf [rad/s]");
        }
        if !(self.w_max.is_finite() && self.w_max > self.w_min) {
            return bad("w_max", self.w_max, "0 < w_min < w_max < inf [rad/s]");
        }
        if !(self.ds_min > 0.0
            && self.ds_min <= self.ds_initial
            && self.ds_initial <= self.ds_max
            && self.ds_max.is_finite())
        {
            return bad(
                "ds_initial",
                self.ds_initial,
                "0 < ds_min <= ds_initial <= ds_max < inf (scaled arc length)",
            );
        }
        if !(self.max_angle > 0.0 && self.max_angle < 1.5) {
            return bad("max_angle", self.max_angle, "0 < max_angle < 1.5 [rad]");
        }
        if self.max_points < 2 {
            return bad("max_points", self.max_points as f64, "max_points >= 2");
        }
        if self.max_iter < 2 || self.target_iter < 1 || self.target_iter > self.max_iter {
            return bad(
                "max_iter",
                self.max_iter as f64,
                "2 <= max_iter, 1 <= target_iter <= max_iter",
            );
        }
        if self.omega_far.partial_cmp(&self.w_max) != Some(std::cmp::Ordering::Greater) {
            return bad("omega_far", self.omega_far, "omega_far > w_max [rad/s]");
        }
        Ok(())
    }
}

/// How the continuation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The branch left the window for good (post-resonance, beyond w_max), or went
    /// below w_min / 2.
    Complete,
    /// `max_points` reached.
    PointCap,
    /// The branch went beyond `omega_far`.
    OmegaCap,
    /// Newton failed even with the smallest step.
    StepUnderflow,
    /// The relative amplitude exceeded 100 max(Z, a) (unbounded undamped resonance).
    AmplitudeCap,
}

impl Status {
    pub fn name(&self) -> &'static str {
        match self {
            Status::Complete => "complete",
            Status::PointCap => "point_cap",
            Status::OmegaCap => "omega_cap",
            Status::StepUnderflow => "step_underflow",
            Status::AmplitudeCap => "amplitude_cap",
        }
    }
}

/// Kind of a special point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpecialKind {
    /// d omega/ds changes from + to - (a local maximum of omega along the branch): an upward
    /// sweep loses the branch and jumps (down, for the hardening QZS spring).
    FoldJumpDown,
    /// d omega/ds changes from - to + (a local minimum of omega): a downward sweep jumps up.
    FoldJumpUp,
    /// U = d with the branch going from stuck to stick-slip.
    SlipOnset,
    /// U = d with the branch going from stick-slip to stuck.
    SlipEnd,
    StabilityLoss,
    StabilityGain,
    /// Local maximum of |X|/Z along the branch.
    PeakTAbs,
    /// Local maximum of U/Z along the branch.
    PeakTRel,
}

impl SpecialKind {
    pub fn name(&self) -> &'static str {
        match self {
            SpecialKind::FoldJumpDown => "fold_jump_down",
            SpecialKind::FoldJumpUp => "fold_jump_up",
            SpecialKind::SlipOnset => "slip_onset",
            SpecialKind::SlipEnd => "slip_end",
            SpecialKind::StabilityLoss => "stability_loss",
            SpecialKind::StabilityGain => "stability_gain",
            SpecialKind::PeakTAbs => "peak_T_abs",
            SpecialKind::PeakTRel => "peak_T_rel",
        }
    }
}

/// One point of the branch.
#[derive(Debug, Clone, Copy)]
pub struct BranchPoint {
    /// Xs, Xc [m], omega [rad/s], U [m].
    pub xs: f64,
    pub xc: f64,
    pub omega: f64,
    pub u: f64,
    /// Scaled unknowns.
    pub y: [f64; 3],
    /// Unit tangents (scaled) arriving and leaving; equal except at kinks.
    pub t_in: [f64; 3],
    pub t_out: [f64; 3],
    /// Physical Jacobians dR/d(Xs, Xc, omega) of the arriving and leaving sides.
    pub jac_in: [[f64; 3]; 2],
    pub jac_out: [[f64; 3]; 2],
    /// True for a point inserted exactly at the slip kink U = d.
    pub kink: bool,
    /// Side of the branch leaving this point: stick-slip (U > d)?
    pub slip: bool,
    /// Newton iterations of the corrector.
    pub iterations: usize,
    /// Hill's method on the arriving (in) and leaving (out) sides.
    pub floquet_in: Floquet,
    pub floquet_out: Floquet,
}

/// A refined special point.
#[derive(Debug, Clone, Copy)]
pub struct SpecialPoint {
    pub kind: SpecialKind,
    pub xs: f64,
    pub xc: f64,
    pub omega: f64,
    pub u: f64,
    /// Index of the branch point at or just before this one.
    pub index: usize,
    /// False when the point sits on a kink (non-smooth fold, peak or stability change).
    pub smooth: bool,
    /// True when located exactly (kinks) or by the refinement; false when refinement was off
    /// or failed and the point is the branch point just after the sign change.
    pub refined: bool,
}

/// Counters of the work done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub steps_accepted: usize,
    pub steps_rejected: usize,
    pub newton_iterations: usize,
    pub refine_evaluations: usize,
}

/// The continued branch.
#[derive(Debug, Clone)]
pub struct Branch {
    pub points: Vec<BranchPoint>,
    pub special: Vec<SpecialPoint>,
    pub status: Status,
    pub message: String,
    pub stats: Stats,
    /// Scale of omega in the scaled unknowns [rad/s].
    pub omega_scale: f64,
}

/// Result of one corrector run.
#[derive(Debug, Clone, Copy)]
pub struct Corrected {
    pub y: [f64; 3],
    pub iterations: usize,
    pub converged: bool,
    /// Evaluation at `y` (physical residual and Jacobian).
    pub eval: Option<HbEval>,
    /// Scaled Jacobian rows at `y`.
    pub jac_scaled: [[f64; 3]; 2],
    /// max-norm of the scaled augmented residual at `y`.
    pub residual: f64,
}

/// The additional equation of the corrector.
#[derive(Debug, Clone, Copy)]
pub enum Constraint {
    /// Pseudo-arc-length: `t . (y - y_pred) = 0`.
    Arc { t: [f64; 3], y_pred: [f64; 3] },
    /// Slip kink: `(U - d)/Z = 0`.
    Kink,
}

#[inline]
fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn inf_norm(a: &[f64; 3]) -> f64 {
    a[0].abs().max(a[1].abs()).max(a[2].abs())
}

/// Solves the 3x3 system A x = b by Gaussian elimination with partial pivoting.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    let scale = a.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    for k in 0..3 {
        let p = (k..3).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
        if a[p][k].abs() <= 1e-15 * scale {
            return None;
        }
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..3 {
            let f = a[i][k] / a[k][k];
            let rk = a[k];
            for (aij, akj) in a[i].iter_mut().zip(rk.iter()).skip(k) {
                *aij -= f * akj;
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; 3];
    for k in (0..3).rev() {
        let mut s = b[k];
        for j in k + 1..3 {
            s -= a[k][j] * x[j];
        }
        x[k] = s / a[k][k];
    }
    Some(x)
}

/// The scaled problem: residual, Jacobian, tangent and corrector.
#[derive(Debug, Clone, Copy)]
pub struct Continuation {
    hb: Hb1,
    ws: f64,
    rs: f64,
    orient: f64,
}

impl Continuation {
    /// `omega_scale` [rad/s] is the unit of the third scaled unknown.
    pub fn new(hb: Hb1, omega_scale: f64) -> Result<Self> {
        if !(omega_scale.is_finite() && omega_scale > 0.0) {
            return Err(QzsError::InvalidParameter {
                name: "omega_scale",
                value: omega_scale,
                allowed: "0 < omega_scale < inf [rad/s]",
            });
        }
        let rs = hb.isolator().kv * hb.z();
        Ok(Continuation {
            hb,
            ws: omega_scale,
            rs,
            orient: 1.0,
        })
    }

    pub fn hb(&self) -> &Hb1 {
        &self.hb
    }

    /// Physical (Xs, Xc, omega) of scaled unknowns.
    #[inline]
    pub fn physical(&self, y: &[f64; 3]) -> [f64; 3] {
        let z = self.hb.z();
        [y[0] * z, y[1] * z, y[2] * self.ws]
    }

    /// Scaled unknowns of physical (Xs, Xc, omega).
    #[inline]
    pub fn scaled(&self, x: &[f64; 3]) -> [f64; 3] {
        let z = self.hb.z();
        [x[0] / z, x[1] / z, x[2] / self.ws]
    }

    fn eval(&self, y: &[f64; 3], side: Side) -> Result<(HbEval, [f64; 2], [[f64; 3]; 2])> {
        let x = self.physical(y);
        let e = self.hb.eval(x[0], x[1], x[2], side)?;
        let z = self.hb.z();
        let (cz, cw) = (z / self.rs, self.ws / self.rs);
        let r = [e.r[0] / self.rs, e.r[1] / self.rs];
        let j = [
            [e.jac[0][0] * cz, e.jac[0][1] * cz, e.jac[0][2] * cw],
            [e.jac[1][0] * cz, e.jac[1][1] * cz, e.jac[1][2] * cw],
        ];
        Ok((e, r, j))
    }

    /// Oriented unit tangent from scaled Jacobian rows (None at a singular point).
    pub fn tangent(&self, js: &[[f64; 3]; 2]) -> Option<[f64; 3]> {
        let t = cross(&js[0], &js[1]);
        let n = dot(&t, &t).sqrt();
        if n > 0.0 && n.is_finite() {
            Some([
                self.orient * t[0] / n,
                self.orient * t[1] / n,
                self.orient * t[2] / n,
            ])
        } else {
            None
        }
    }

    /// Newton corrector for `[R(y); constraint] = 0` from `y0`, Jacobian of the given side.
    pub fn correct(
        &self,
        y0: [f64; 3],
        constraint: Constraint,
        side: Side,
        max_iter: usize,
    ) -> Corrected {
        let mut y = y0;
        let mut last = f64::INFINITY;
        let mut out = Corrected {
            y,
            iterations: 0,
            converged: false,
            eval: None,
            jac_scaled: [[0.0; 3]; 2],
            residual: f64::INFINITY,
        };
        let d = self.hb.d();
        for it in 0..=max_iter {
            let Ok((e, r, js)) = self.eval(&y, side) else {
                return out;
            };
            let (g, row) = match constraint {
                Constraint::Arc { t, y_pred } => (
                    dot(&t, &[y[0] - y_pred[0], y[1] - y_pred[1], y[2] - y_pred[2]]),
                    t,
                ),
                Constraint::Kink => ((e.u - d) / self.hb.z(), [e.dir[0], e.dir[1], 0.0]),
            };
            let rn = r[0].abs().max(r[1].abs()).max(g.abs());
            out = Corrected {
                y,
                iterations: it,
                converged: false,
                eval: Some(e),
                jac_scaled: js,
                residual: rn,
            };
            if it > 0 && last <= TOL_STEP * inf_norm(&y).max(1.0) && rn <= TOL_RES {
                out.converged = true;
                return out;
            }
            if it == max_iter {
                break;
            }
            let Some(dy) = solve3([js[0], js[1], row], [-r[0], -r[1], -g]) else {
                return out;
            };
            for k in 0..3 {
                y[k] += dy[k];
            }
            last = inf_norm(&dy);
            if !last.is_finite() || y[2] <= 0.0 {
                return out;
            }
        }
        out
    }

    /// A genuine solution at frequency `w` [rad/s], the one of smallest relative amplitude.
    ///
    /// Eliminating the phase from the residual (`A = f_s - m w^2 U`, `B = c w U + f_c`:
    /// `R1 = -m w^2 Z + A cos phi - B sin phi`, `R2 = A sin phi + B cos phi`) leaves the scalar
    /// amplitude equation `A^2 + B^2 = (m w^2 Z)^2`, whose smallest root is bracketed on a
    /// geometric grid and bisected; then `cos phi = A/(m w^2 Z)`, `sin phi = -B/(m w^2 Z)` and a
    /// damped Newton polish on the full residual.
    pub fn start(&self, w: f64) -> Result<[f64; 2]> {
        let hb = &self.hb;
        let iso = hb.isolator();
        let z = hb.z();
        let mw2 = iso.m * w * w;
        let cw = hb.c() * w;
        let el = hb.element();
        let ab = |u: f64| -> Result<(f64, f64)> {
            let f = el.fourier(u, crate::model::element::FourierMethod::Analytic)?;
            Ok((f.fs - mw2 * u, cw * u + f.fc))
        };
        let f0 = mw2 * z;
        // scaled amplitude equation: (A^2 + B^2)/(m w^2 Z)^2 - 1
        let h = |u: f64| -> Result<f64> {
            let (a, b) = ab(u)?;
            Ok((a / f0).powi(2) + (b / f0).powi(2) - 1.0)
        };
        let mut amp = None;
        // Geometric scan from 1e-6 Z (kept positive: 1e-6 Z underflows to 0 for a denormal Z,
        // which made this loop endless) with a hard cap on the number of probes.
        let (mut lo, mut u) = (0.0, (1e-6 * z).max(f64::MIN_POSITIVE));
        let mut probes = 0;
        while u < 1e6 * z.max(iso.a) && probes < 10_000 {
            probes += 1;
            if h(u)? > 0.0 {
                let mut hi = u;
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if h(mid)? > 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                    if hi - lo <= 1e-15 * hi {
                        break;
                    }
                }
                amp = Some(0.5 * (lo + hi));
                break;
            }
            lo = u;
            u *= 1.2;
        }
        let u0 = amp.unwrap_or(0.0);
        let (a, b) = ab(u0)?;
        let n = a.hypot(b);
        let (cphi, sphi) = if n > 0.0 { (a / n, -b / n) } else { (1.0, 0.0) };
        let mut x = [z + u0 * cphi, u0 * sphi];
        let norm = |r: &[f64; 2]| r[0].hypot(r[1]);
        let mut e = hb.eval(x[0], x[1], w, Side::Auto)?;
        let mut it = 0;
        loop {
            let j = e.jac;
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            let dx = [
                -(j[1][1] * e.r[0] - j[0][1] * e.r[1]) / det,
                -(-j[1][0] * e.r[0] + j[0][0] * e.r[1]) / det,
            ];
            if !(dx[0].is_finite() && dx[1].is_finite()) {
                break;
            }
            let mut lam = 1.0;
            let r0 = norm(&e.r);
            let mut accepted = false;
            for _ in 0..40 {
                let xn = [x[0] + lam * dx[0], x[1] + lam * dx[1]];
                let en = hb.eval(xn[0], xn[1], w, Side::Auto)?;
                if norm(&en.r) < r0 || lam < 1e-10 {
                    x = xn;
                    e = en;
                    accepted = true;
                    break;
                }
                lam *= 0.5;
            }
            it += 1;
            let step = dx[0].abs().max(dx[1].abs()) * lam;
            if accepted && step <= 1e-13 * z.max(x[0].abs()).max(x[1].abs()) {
                return Ok(x);
            }
            if !accepted || it >= 100 {
                break;
            }
        }
        Err(QzsError::Newton {
            omega: w,
            iterations: it,
            residual: norm(&e.r),
            hint: "no periodic solution found at the low end of the window; try a different \
                   w_min or a smaller Z"
                .into(),
        })
    }

    fn side_of(&self, u: f64) -> bool {
        u > self.hb.d()
    }

    #[allow(clippy::too_many_arguments)]
    fn make_point(
        &self,
        c: &Corrected,
        t_in: [f64; 3],
        t_out: [f64; 3],
        jac_in: [[f64; 3]; 2],
        jac_out: [[f64; 3]; 2],
        kink: bool,
        slip: bool,
    ) -> BranchPoint {
        let x = self.physical(&c.y);
        let e = c.eval.expect("converged corrector has an evaluation");
        let (m, cc) = (self.hb.isolator().m, self.hb.c());
        let jx = |j: &[[f64; 3]; 2]| [[j[0][0], j[0][1]], [j[1][0], j[1][1]]];
        let fin = floquet(m, cc, x[2], jx(&jac_in));
        let fout = if kink {
            floquet(m, cc, x[2], jx(&jac_out))
        } else {
            fin
        };
        BranchPoint {
            xs: x[0],
            xc: x[1],
            omega: x[2],
            u: e.u,
            y: c.y,
            t_in,
            t_out,
            jac_in,
            jac_out,
            kink,
            slip,
            iterations: c.iterations,
            floquet_in: fin,
            floquet_out: fout,
        }
    }

    /// Corrected point with tangent and physical Jacobian on a given side (for kinks).
    fn side_tangent(&self, y: &[f64; 3], side: Side) -> Option<([f64; 3], [[f64; 3]; 2])> {
        let (e, _, js) = self.eval(y, side).ok()?;
        Some((self.tangent(&js)?, e.jac))
    }

    /// Tries to locate the kink on the piece leaving `p` (side of `p`), starting from `guess`.
    fn find_kink(&self, p: &BranchPoint, guess: [f64; 3], max_iter: usize) -> Option<BranchPoint> {
        let side_in = if p.slip { Side::Slip } else { Side::Stuck };
        let side_out = if p.slip { Side::Stuck } else { Side::Slip };
        let c = self.correct(guess, Constraint::Kink, side_in, 2 * max_iter);
        if !c.converged {
            return None;
        }
        let ahead = dot(
            &p.t_out,
            &[c.y[0] - p.y[0], c.y[1] - p.y[1], c.y[2] - p.y[2]],
        );
        if ahead <= 0.0 {
            return None;
        }
        let (t_in, j_in) = self.side_tangent(&c.y, side_in)?;
        let (t_out, j_out) = self.side_tangent(&c.y, side_out)?;
        // the branch must arrive smoothly from p (no jump to another branch)
        if dot(&t_in, &p.t_out) < 0.5 {
            return None;
        }
        Some(self.make_point(&c, t_in, t_out, j_in, j_out, true, !p.slip))
    }

    /// Runs the whole continuation.
    pub fn run(hb: Hb1, opt: &ContinuationOptions) -> Result<Branch> {
        Self::run_polled(hb, opt, &mut Poll::never())
    }

    /// [`run`](Self::run) calling `check` about every 0.2 s of wall time (between points and
    /// in the special-point pass); an error from it (e.g. [`QzsError::Interrupted`]) aborts the
    /// run and is returned. A point costs microseconds: this matters only for huge
    /// `max_points`.
    pub fn run_with_check(
        hb: Hb1,
        opt: &ContinuationOptions,
        check: &mut dyn FnMut() -> Result<()>,
    ) -> Result<Branch> {
        Self::run_polled(hb, opt, &mut Poll::new(poll::INTERVAL, check))
    }

    /// [`run`](Self::run) with a caller-made [`Poll`] (any interval).
    pub fn run_polled(hb: Hb1, opt: &ContinuationOptions, poll: &mut Poll) -> Result<Branch> {
        opt.validate()?;
        let mut cont = Continuation::new(hb, (opt.w_max - opt.w_min) / 10.0)?;
        let x0 = cont.start(opt.w_min)?;
        let y0 = cont.scaled(&[x0[0], x0[1], opt.w_min]);
        let side0 = if cont.side_of(hb.rel_amplitude(x0[0], x0[1])) {
            Side::Slip
        } else {
            Side::Stuck
        };
        let c0 = cont.correct(
            y0,
            Constraint::Arc {
                t: [0.0, 0.0, 1.0],
                y_pred: y0,
            },
            side0,
            opt.max_iter,
        );
        if !c0.converged {
            return Err(QzsError::Newton {
                omega: opt.w_min,
                iterations: c0.iterations,
                residual: c0.residual,
                hint: "the start point does not converge; try a different w_min".into(),
            });
        }
        let mut t0 = cont
            .tangent(&c0.jac_scaled)
            .ok_or_else(|| QzsError::Newton {
                omega: opt.w_min,
                iterations: c0.iterations,
                residual: c0.residual,
                hint: "singular Jacobian at the start point (a fold at w_min); move w_min".into(),
            })?;
        if t0[2] < 0.0 {
            cont.orient = -1.0;
            t0 = [-t0[0], -t0[1], -t0[2]];
        }
        let e0 = c0.eval.expect("converged");
        let slip0 = side0 == Side::Slip;
        let first = cont.make_point(&c0, t0, t0, e0.jac, e0.jac, false, slip0);
        let mut stats = Stats::default();
        // Every periodic solution at w_min is a root of the amplitude equation; the branch has
        // left the window below w_min for good once it has crossed omega = w_min that often.
        let n_min = cont.count_solutions(opt.w_min)?.max(1);
        let mut crossings = 1usize; // the start point
        let (mut points, mut status, mut message) =
            cont.trace(first, opt, n_min, &mut crossings, &mut stats, poll)?;
        // With several solutions at w_min the branch also continues to lower frequencies from
        // the start (e.g. to a jump-up fold below w_min and back along the middle and upper
        // branches): traced backwards and prepended.
        if crossings < n_min {
            let fwd = cont.orient;
            cont.orient = -fwd;
            let rev = |t: [f64; 3]| [-t[0], -t[1], -t[2]];
            let mut b = first;
            b.t_in = rev(first.t_out);
            b.t_out = rev(first.t_in);
            // one point budget for the whole branch
            let ob = ContinuationOptions {
                max_points: (opt.max_points + 1).saturating_sub(points.len()).max(2),
                ..*opt
            };
            let res = cont.trace(b, &ob, n_min, &mut crossings, &mut stats, poll);
            cont.orient = fwd;
            let (back, st, msg) = res?;
            let mut all: Vec<BranchPoint> = back[1..]
                .iter()
                .rev()
                .map(|q| {
                    let mut r = *q;
                    r.t_in = rev(q.t_out);
                    r.t_out = rev(q.t_in);
                    r.jac_in = q.jac_out;
                    r.jac_out = q.jac_in;
                    r.floquet_in = q.floquet_out;
                    r.floquet_out = q.floquet_in;
                    if q.kink {
                        r.slip = !q.slip;
                    }
                    r
                })
                .collect();
            // `slip` of a plain point is its own side; of a kink, the side leaving it
            all.append(&mut points);
            points = all;
            if st == Status::PointCap {
                status = st;
                message = format!(
                    "stopped after max_points = {} points (forward and backwards from w_min) \
                     before the branch left the window; raise max_points",
                    opt.max_points
                );
            } else if st != Status::Complete {
                status = st;
                message = format!("backwards from w_min: {msg}");
            } else if status == Status::Complete {
                message = format!("{message}; backwards from w_min: {msg}");
            }
        }
        let mut branch = Branch {
            points,
            special: Vec::new(),
            status,
            message,
            stats,
            omega_scale: cont.ws,
        };
        cont.special_points(&mut branch, opt.refine, poll)?;
        Ok(branch)
    }

    /// Follows the branch from `first` along `first.t_out` until it leaves the window for
    /// good (beyond w_max on the post-resonance branch, or below w_min on the in-phase
    /// low-frequency branch) or a cap is hit.
    fn trace(
        &self,
        first: BranchPoint,
        opt: &ContinuationOptions,
        n_min: usize,
        crossings: &mut usize,
        stats: &mut Stats,
        poll: &mut Poll,
    ) -> Result<(Vec<BranchPoint>, Status, String)> {
        let cont = self;
        let hb = self.hb;
        let iso = *hb.isolator();
        let linear = iso.kh == 0.0 && !iso.has_friction();
        let d = hb.d();
        let friction = d.is_finite();
        let mut points = vec![first];
        let mut ds = opt.ds_initial;
        let mut status = Status::PointCap;
        let mut message = format!(
            "stopped after max_points = {} points before the branch left the window; raise \
             max_points",
            opt.max_points
        );
        while points.len() < opt.max_points {
            poll.tick()?;
            let p = *points.last().expect("non-empty");
            let t = p.t_out;
            let pred = [p.y[0] + ds * t[0], p.y[1] + ds * t[1], p.y[2] + ds * t[2]];
            let side = if p.slip { Side::Slip } else { Side::Stuck };
            // Anticipated kink crossing: locate the kink first.
            if friction {
                let xp = cont.physical(&pred);
                let up = hb.rel_amplitude(xp[0], xp[1]);
                if cont.side_of(up) != p.slip {
                    let frac = ((d - p.u) / (up - p.u)).clamp(0.0, 1.0);
                    let guess = [
                        p.y[0] + frac * ds * t[0],
                        p.y[1] + frac * ds * t[1],
                        p.y[2] + frac * ds * t[2],
                    ];
                    if let Some(k) = cont.find_kink(&p, guess, opt.max_iter) {
                        stats.steps_accepted += 1;
                        points.push(k);
                        continue;
                    }
                    stats.steps_rejected += 1;
                    ds *= 0.5;
                    if ds < opt.ds_min {
                        status = Status::StepUnderflow;
                        message = format!(
                            "could not locate the slip kink U = d near omega = {} rad/s",
                            p.omega
                        );
                        break;
                    }
                    continue;
                }
            }
            let c = cont.correct(
                pred,
                Constraint::Arc { t, y_pred: pred },
                side,
                opt.max_iter,
            );
            stats.newton_iterations += c.iterations;
            let accepted = c.converged && {
                let e = c.eval.expect("converged");
                if friction && cont.side_of(e.u) != p.slip {
                    // crossed the kink without the predictor noticing: locate it between
                    let frac = ((d - p.u) / (e.u - p.u)).clamp(0.0, 1.0);
                    let guess = [
                        p.y[0] + frac * (c.y[0] - p.y[0]),
                        p.y[1] + frac * (c.y[1] - p.y[1]),
                        p.y[2] + frac * (c.y[2] - p.y[2]),
                    ];
                    if let Some(k) = cont.find_kink(&p, guess, opt.max_iter) {
                        stats.steps_accepted += 1;
                        points.push(k);
                    } else {
                        stats.steps_rejected += 1;
                        ds *= 0.5;
                    }
                    if ds < opt.ds_min {
                        status = Status::StepUnderflow;
                        message = format!(
                            "could not locate the slip kink U = d near omega = {} rad/s",
                            p.omega
                        );
                        break;
                    }
                    continue;
                }
                true
            };
            let tn = if accepted {
                cont.tangent(&c.jac_scaled)
            } else {
                None
            };
            let ok = match tn {
                Some(tn) => {
                    let ang = dot(&tn, &t).clamp(-1.0, 1.0).acos();
                    if ang <= opt.max_angle || ds <= 4.0 * opt.ds_min {
                        let e = c.eval.expect("converged");
                        points.push(cont.make_point(&c, tn, tn, e.jac, e.jac, false, p.slip));
                        stats.steps_accepted += 1;
                        let fi =
                            (opt.target_iter as f64 / c.iterations.max(1) as f64).clamp(0.5, 2.0);
                        let fa = if ang > 0.0 {
                            (0.8 * opt.max_angle / ang).clamp(0.5, 2.0)
                        } else {
                            2.0
                        };
                        // relative resolution for large responses: the cap grows with |X|/Z;
                        // outside the window it grows with the (scaled) distance from it
                        let yw = [opt.w_min / cont.ws, opt.w_max / cont.ws];
                        let dist = (yw[0] - p.y[2]).max(p.y[2] - yw[1]).max(0.0);
                        let ds_cap = opt.ds_max
                            * (p.y[0].abs().max(p.y[1].abs()) / 10.0).max(1.0)
                            * (1.0 + dist);
                        ds = (ds * fi.min(fa)).min(ds_cap);
                        true
                    } else {
                        false
                    }
                }
                None => false,
            };
            if !ok {
                stats.steps_rejected += 1;
                ds *= 0.5;
                if ds < opt.ds_min {
                    status = Status::StepUnderflow;
                    message = format!(
                        "Newton failed with the smallest step ds = {:e} at omega = {} rad/s \
                         (residual {:e}); the branch may end at a singular point",
                        opt.ds_min, p.omega, c.residual
                    );
                    break;
                }
                continue;
            }
            // termination
            let q = *points.last().expect("non-empty");
            let pq = points[points.len() - 2];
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
            if q.omega < 1e-3 * opt.w_min {
                status = Status::Complete;
                message =
                    "the branch left the window towards omega -> 0 (below w_min / 1000)".into();
                break;
            }
            if q.u > AMPLITUDE_CAP * hb.z().max(iso.a) {
                status = Status::AmplitudeCap;
                message = format!(
                    "the relative amplitude exceeds {AMPLITUDE_CAP} max(Z, a) at omega = {} rad/s: \
                     the response grows without bound along the backbone (no viscous damping and \
                     no friction dissipation there?); add damping or lower Z",
                    q.omega
                );
                break;
            }
            // t_out is the direction of travel (reversed orientation when tracing backwards)
            // (the unstable middle branch is also post-resonance: require stability)
            if q.omega > opt.w_max
                && q.t_out[2] > 0.0
                && q.floquet_out.max_re <= MARGINAL_TOL * q.omega
                && (linear || cont.cos_phase(&q)? < FAR_END_COS)
            {
                status = Status::Complete;
                message = "the branch left the window for good (beyond w_max on the \
                           post-resonance branch)"
                    .into();
                break;
            }
            if q.omega < opt.w_min && q.t_out[2] < 0.0 && (linear || *crossings >= n_min) {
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

    /// cos of the phase of the relative motion against the base, (f_s - m w^2 U)/(m w^2 Z).
    fn cos_phase(&self, p: &BranchPoint) -> Result<f64> {
        let f = self
            .hb
            .element()
            .fourier(p.u, crate::FourierMethod::Analytic)?;
        let mw2 = self.hb.isolator().m * p.omega * p.omega;
        Ok((f.fs - mw2 * p.u) / (mw2 * self.hb.z()))
    }

    /// Number of periodic solutions at frequency `w`: sign changes of the amplitude equation
    /// `(A^2 + B^2)/(m w^2 Z)^2 - 1` (see [`Continuation::start`]) on a geometric grid of U
    /// (ratio 1.05) from 1e-6 Z to the amplitude cap, or to 1.1 m w Z / c (no root lies beyond,
    /// since B >= c w U). Each root is exactly one solution (the phase follows from U). Roots
    /// closer than 5 % in U (a fold at w itself) may be missed.
    pub fn count_solutions(&self, w: f64) -> Result<usize> {
        let hb = &self.hb;
        let iso = hb.isolator();
        let z = hb.z();
        let mw2 = iso.m * w * w;
        let cw = hb.c() * w;
        let f0 = mw2 * z;
        let el = hb.element();
        let h = |u: f64| -> Result<f64> {
            let f = el.fourier(u, crate::model::element::FourierMethod::Analytic)?;
            Ok(((f.fs - mw2 * u) / f0).powi(2) + ((cw * u + f.fc) / f0).powi(2) - 1.0)
        };
        // B >= c w U, so every root has U <= m w Z / c (with viscous damping)
        let mut u_max = AMPLITUDE_CAP * z.max(iso.a);
        if cw > 0.0 {
            u_max = u_max.min(1.1 * f0 / cw);
        }
        let mut n = 0;
        let mut u = (1e-6 * z).max(f64::MIN_POSITIVE);
        let mut prev = h(u)?;
        let mut probes = 0;
        while u < u_max && probes < 20_000 {
            probes += 1;
            u *= 1.05;
            let v = h(u)?;
            if v * prev < 0.0 {
                n += 1;
            }
            prev = v;
        }
        Ok(n)
    }

    /// Detects and refines the special points of a branch.
    fn special_points(&self, br: &mut Branch, refine: bool, poll: &mut Poll) -> Result<()> {
        type Test = fn(&[f64; 3], &[f64; 3], &Floquet, f64) -> f64;
        let fold: Test = |_, t, _, _| t[2];
        let peak_abs: Test = |y, t, _, _| y[0] * t[0] + y[1] * t[1];
        let peak_rel: Test = |y, t, _, _| (y[0] - 1.0) * t[0] + y[1] * t[1];
        let stab: Test = |_, _, f, w| {
            let r = f.max_re / w;
            if r.abs() <= MARGINAL_TOL {
                0.0
            } else {
                r
            }
        };
        let tests: [(Test, bool); 4] = [
            (fold, false),
            (stab, false),
            (peak_abs, true),
            (peak_rel, true),
        ];
        let kinds = |ti: usize, before: f64| -> SpecialKind {
            match (ti, before > 0.0) {
                (0, true) => SpecialKind::FoldJumpDown,
                (0, false) => SpecialKind::FoldJumpUp,
                (1, true) => SpecialKind::StabilityGain,
                (1, false) => SpecialKind::StabilityLoss,
                (2, _) => SpecialKind::PeakTAbs,
                _ => SpecialKind::PeakTRel,
            }
        };
        let pts = br.points.clone();
        let mut out = Vec::new();
        for (i, p) in pts.iter().enumerate() {
            poll.tick()?;
            if p.kink {
                out.push(SpecialPoint {
                    kind: if p.slip {
                        SpecialKind::SlipOnset
                    } else {
                        SpecialKind::SlipEnd
                    },
                    xs: p.xs,
                    xc: p.xc,
                    omega: p.omega,
                    u: p.u,
                    index: i,
                    smooth: false,
                    refined: true,
                });
                for (ti, (f, max_only)) in tests.iter().enumerate() {
                    let a = f(&p.y, &p.t_in, &p.floquet_in, p.omega);
                    let b = f(&p.y, &p.t_out, &p.floquet_out, p.omega);
                    if a * b < 0.0 && (!max_only || a > 0.0) {
                        out.push(SpecialPoint {
                            kind: kinds(ti, a),
                            xs: p.xs,
                            xc: p.xc,
                            omega: p.omega,
                            u: p.u,
                            index: i,
                            smooth: false,
                            refined: true,
                        });
                    }
                }
            }
            let Some(q) = pts.get(i + 1) else { break };
            for (ti, (f, max_only)) in tests.iter().enumerate() {
                let a = f(&p.y, &p.t_out, &p.floquet_out, p.omega);
                let b = f(&q.y, &q.t_in, &q.floquet_in, q.omega);
                if a * b < 0.0 && (!max_only || a > 0.0) {
                    let found = if refine {
                        self.refine(p, q, *f, a, b, &mut br.stats)
                    } else {
                        None
                    };
                    let refined = found.is_some();
                    let (x, u) = found.unwrap_or(([q.xs, q.xc, q.omega], q.u));
                    out.push(SpecialPoint {
                        kind: kinds(ti, a),
                        xs: x[0],
                        xc: x[1],
                        omega: x[2],
                        u,
                        index: i,
                        smooth: true,
                        refined,
                    });
                }
            }
        }
        br.special = out;
        Ok(())
    }

    /// Safeguarded Illinois iteration on the arc parameter of the interval (p, q).
    fn refine(
        &self,
        p: &BranchPoint,
        q: &BranchPoint,
        f: fn(&[f64; 3], &[f64; 3], &Floquet, f64) -> f64,
        fa: f64,
        fb: f64,
        stats: &mut Stats,
    ) -> Option<([f64; 3], f64)> {
        let t = p.t_out;
        let dq = [q.y[0] - p.y[0], q.y[1] - p.y[1], q.y[2] - p.y[2]];
        let s_end = dot(&t, &dq);
        if s_end <= 0.0 {
            return None;
        }
        let side = if p.slip { Side::Slip } else { Side::Stuck };
        let (m, c) = (self.hb.isolator().m, self.hb.c());
        let at = |s: f64| -> Option<(f64, [f64; 3], f64)> {
            let fr = s / s_end;
            let guess = [
                p.y[0] + fr * dq[0],
                p.y[1] + fr * dq[1],
                p.y[2] + fr * dq[2],
            ];
            let pred = [p.y[0] + s * t[0], p.y[1] + s * t[1], p.y[2] + s * t[2]];
            let cr = self.correct(guess, Constraint::Arc { t, y_pred: pred }, side, 20);
            if !cr.converged {
                return None;
            }
            let e = cr.eval?;
            let tn = self.tangent(&cr.jac_scaled)?;
            let x = self.physical(&cr.y);
            let fl = floquet(
                m,
                c,
                x[2],
                [[e.jac[0][0], e.jac[0][1]], [e.jac[1][0], e.jac[1][1]]],
            );
            Some((f(&cr.y, &tn, &fl, x[2]), x, e.u))
        };
        let (mut s0, mut f0, mut s1, mut f1) = (0.0, fa, s_end, fb);
        let mut best: Option<([f64; 3], f64)> = None;
        let mut width_prev = [2.0 * s_end, 2.0 * s_end];
        for _ in 0..100 {
            let w = (s1 - s0).abs();
            let mut s = s1 - f1 * (s1 - s0) / (f1 - f0);
            let lo = s0.min(s1);
            let hi = s0.max(s1);
            if !(s > lo && s < hi) || w > 0.5 * width_prev[0] {
                s = 0.5 * (s0 + s1);
            }
            width_prev = [width_prev[1], w];
            let (fs, x, u) = at(s)?;
            stats.refine_evaluations += 1;
            best = Some((x, u));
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
            // 1e-11 scaled arc length: below 1e-11 omega_scale/omega_n in Omega.
            if (s1 - s0).abs() <= 1e-11 * s_end.max(1.0) {
                break;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Isolator;

    fn hb_d(iso: &Isolator) -> f64 {
        Hb1::new(iso, 1e-3).unwrap().d()
    }

    fn run(iso: Isolator, zhat: f64, wmin: f64, wmax: f64) -> Branch {
        let wn = iso.omega_n();
        let hb = Hb1::new(&iso, zhat * iso.a).unwrap();
        Continuation::run(hb, &ContinuationOptions::new(wmin * wn, wmax * wn)).unwrap()
    }

    /// A check that fails on its `n`-th call stops the run with that error; one that always
    /// passes leaves the branch unchanged.
    #[test]
    fn check_error_aborts_the_run() {
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let hb = Hb1::new(&iso, 0.055 * iso.a).unwrap();
        let opt = ContinuationOptions::new(0.02 * wn, 0.6 * wn);
        let plain = Continuation::run(hb, &opt).unwrap();
        let mut calls = 0usize;
        let mut ok = || {
            calls += 1;
            Ok(())
        };
        let polled =
            Continuation::run_polled(hb, &opt, &mut Poll::new(std::time::Duration::ZERO, &mut ok))
                .unwrap();
        assert_eq!(polled.points.len(), plain.points.len());
        assert_eq!(polled.special.len(), plain.special.len());
        assert!(calls >= plain.points.len(), "{calls}");
        for n in [1, calls / 2, calls] {
            let mut k = 0usize;
            let mut stop = || {
                k += 1;
                if k >= n {
                    Err(QzsError::Interrupted)
                } else {
                    Ok(())
                }
            };
            let r = Continuation::run_polled(
                hb,
                &opt,
                &mut Poll::new(std::time::Duration::ZERO, &mut stop),
            );
            assert!(matches!(r, Err(QzsError::Interrupted)), "n = {n}: {r:?}");
            assert_eq!(k, n);
        }
    }

    #[test]
    fn paper_branches_have_one_of_each_fold_and_slip_point() {
        let iso = Isolator::paper();
        for zhat in [0.035, 0.045, 0.055, 0.065] {
            let b = run(iso, zhat, 0.02, 0.6);
            let wn = iso.omega_n();
            eprintln!(
                "zhat {zhat}: {} points, status {:?} {:?}, last Omega {}",
                b.points.len(),
                b.status,
                b.stats,
                b.points.last().unwrap().omega / wn
            );
            for s in &b.special {
                eprintln!(
                    "  {:?} Omega={:.10} T_abs={:.5} smooth={}",
                    s.kind,
                    s.omega / wn,
                    s.xs.hypot(s.xc) / (zhat * iso.a),
                    s.smooth
                );
            }
            assert_eq!(b.status, Status::Complete);
            let count = |k: SpecialKind| b.special.iter().filter(|s| s.kind == k).count();
            assert_eq!(count(SpecialKind::FoldJumpDown), 1);
            assert_eq!(count(SpecialKind::FoldJumpUp), 1);
            assert_eq!(count(SpecialKind::SlipOnset), 1);
            assert_eq!(count(SpecialKind::SlipEnd), 1);
            // every kink point sits on U = d
            for p in b.points.iter().filter(|p| p.kink) {
                assert!((p.u - hb_d(&iso)).abs() < 1e-11 * hb_d(&iso));
            }
        }
        let b = run(
            Isolator {
                slip_force: f64::INFINITY,
                ..iso
            },
            0.055,
            0.02,
            0.6,
        );
        eprintln!(
            "frictionless: {} points {:?} last {}",
            b.points.len(),
            b.status,
            b.points.last().unwrap().omega / iso.omega_n()
        );
        for s in &b.special {
            eprintln!("  {:?} Omega={:.10}", s.kind, s.omega / iso.omega_n());
        }
    }
}
