//! The single-harmonic balance as a branch problem of the continuation engine
//! ([`crate::cont`]), entirely in Rust.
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
//! `[R; U - d] = 0`, the problem's own constraint) and inserted into the branch by the engine's
//! kink hook; a non-smooth fold is a kink where the omega-components of the two one-sided
//! tangents have opposite signs.

use crate::cont::{
    self, BranchProblem, Constraint, Kink, RunBranch, Test, Vector, AMPLITUDE_CAP, FAR_END_COS,
    MARGINAL_TOL,
};
use crate::error::{positive, QzsError, Result};
use crate::hb::hill::{floquet, Floquet};
use crate::hb::residual::{Hb1, HbEval, Side};
use crate::poll::Poll;

pub use crate::cont::{ContinuationOptions, SpecialKind, Stats, Status};

/// Newton convergence: scaled residual |R| / (kv Z).
const TOL_RES: f64 = 1e-10;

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

/// The continued branch.
pub type Branch = cont::Branch<BranchPoint, SpecialPoint>;

/// One evaluation in scaled unknowns: the physical evaluation, scaled residual and Jacobian.
#[derive(Debug, Clone, Copy)]
pub struct HbScaled {
    pub phys: HbEval,
    pub r: [f64; 2],
    pub js: [[f64; 3]; 2],
}

/// Result of one corrector run.
pub type Corrected = cont::Corrected<[f64; 3], HbScaled>;

#[inline]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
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

fn side_of_slip(slip: bool) -> Side {
    if slip {
        Side::Slip
    } else {
        Side::Stuck
    }
}

/// The scaled single-harmonic problem: residual, Jacobian, tangent, start and kink location.
#[derive(Debug, Clone, Copy)]
pub struct Continuation {
    hb: Hb1,
    ws: f64,
    rs: f64,
}

impl Continuation {
    /// `omega_scale` [rad/s] is the unit of the third scaled unknown.
    pub fn new(hb: Hb1, omega_scale: f64) -> Result<Self> {
        positive("omega_scale", omega_scale, "0 < omega_scale < inf [rad/s]")?;
        let rs = hb.isolator().kv * hb.z();
        Ok(Continuation {
            hb,
            ws: omega_scale,
            rs,
        })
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

    fn eval_scaled(&self, y: &[f64; 3], side: Side) -> Result<HbScaled> {
        let x = self.physical(y);
        let e = self.hb.eval(x[0], x[1], x[2], side)?;
        let z = self.hb.z();
        let (cz, cw) = (z / self.rs, self.ws / self.rs);
        let r = [e.r[0] / self.rs, e.r[1] / self.rs];
        let js = [
            [e.jac[0][0] * cz, e.jac[0][1] * cz, e.jac[0][2] * cw],
            [e.jac[1][0] * cz, e.jac[1][1] * cz, e.jac[1][2] * cw],
        ];
        Ok(HbScaled { phys: e, r, js })
    }

    /// Unit tangent from scaled Jacobian rows with orientation `orient` (+-1; None at a
    /// singular point).
    pub fn tangent_oriented(&self, js: &[[f64; 3]; 2], orient: f64) -> Option<[f64; 3]> {
        let t = cross(&js[0], &js[1]);
        let n = t.dot(&t).sqrt();
        if n > 0.0 && n.is_finite() {
            Some([orient * t[0] / n, orient * t[1] / n, orient * t[2] / n])
        } else {
            None
        }
    }

    /// Newton corrector for `[R(y); t . (y - y_pred)] = 0` (pseudo-arc-length) from `y_pred`,
    /// Jacobian of the given side.
    pub fn correct(&self, y_pred: [f64; 3], t: [f64; 3], side: Side, max_iter: usize) -> Corrected {
        let arc = Constraint::Arc {
            t: &t,
            y_pred: &y_pred,
        };
        cont::correct(self, y_pred, arc, side, max_iter, &mut Poll::never())
            .expect("a poll that never checks cannot fail")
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
        let (iso, z) = (hb.isolator(), hb.z());
        let eq = self.amplitude_equation(w);
        let h = |u: f64| -> Result<f64> { Ok(eq(u)?.2) };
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
        let (a, b, _) = eq(u0)?;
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

    /// The amplitude equation at `w` [rad/s] (see [`Continuation::start`]): U -> (A, B, the
    /// scaled `(A^2 + B^2)/(m w^2 Z)^2 - 1`).
    fn amplitude_equation(&self, w: f64) -> impl Fn(f64) -> Result<(f64, f64, f64)> + '_ {
        let hb = &self.hb;
        let mw2 = hb.isolator().m * w * w;
        let (cw, f0) = (hb.c() * w, mw2 * hb.z());
        move |u: f64| {
            let f = hb.element().fourier(u, crate::FourierMethod::Analytic)?;
            let (a, b) = (f.fs - mw2 * u, cw * u + f.fc);
            Ok((a, b, (a / f0).powi(2) + (b / f0).powi(2) - 1.0))
        }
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
        let (iso, z) = (hb.isolator(), hb.z());
        let eq = self.amplitude_equation(w);
        let h = |u: f64| -> Result<f64> { Ok(eq(u)?.2) };
        // B >= c w U, so every root has U <= m w Z / c (with viscous damping)
        let (cw, f0) = (hb.c() * w, iso.m * w * w * z);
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

    fn side_of(&self, u: f64) -> bool {
        u > self.hb.d()
    }

    #[allow(clippy::too_many_arguments)]
    fn point(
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
        let e = c.eval.expect("converged corrector has an evaluation").phys;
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

    /// Tangent and physical Jacobian at `y` on a given side (for kinks).
    fn side_tangent(
        &self,
        y: &[f64; 3],
        side: Side,
        orient: f64,
    ) -> Option<([f64; 3], [[f64; 3]; 2])> {
        let e = self.eval_scaled(y, side).ok()?;
        Some((self.tangent_oriented(&e.js, orient)?, e.phys.jac))
    }

    /// Tries to locate the kink on the piece leaving `p` (side of `p`), starting from `guess`.
    fn find_kink(
        &self,
        p: &BranchPoint,
        guess: [f64; 3],
        orient: f64,
        max_iter: usize,
        poll: &mut Poll,
    ) -> Result<Kink<BranchPoint>> {
        let side_in = side_of_slip(p.slip);
        let side_out = side_of_slip(!p.slip);
        let c = cont::correct(
            self,
            guess,
            Constraint::Problem,
            side_in,
            2 * max_iter,
            poll,
        )?;
        if !c.converged {
            return Ok(Kink::Failed);
        }
        let ahead = p.t_out.dot(&c.y.minus(&p.y));
        if ahead <= 0.0 {
            return Ok(Kink::Failed);
        }
        let Some((t_in, j_in)) = self.side_tangent(&c.y, side_in, orient) else {
            return Ok(Kink::Failed);
        };
        let Some((t_out, j_out)) = self.side_tangent(&c.y, side_out, orient) else {
            return Ok(Kink::Failed);
        };
        // the branch must arrive smoothly from p (no jump to another branch)
        if t_in.dot(&p.t_out) < 0.5 {
            return Ok(Kink::Failed);
        }
        // ... and reach the kink first: where U touches d nearly tangentially (a stick-slip
        // stretch only just opening), Newton from an interpolated guess can land on the far
        // crossing (the slip end for an onset), skipping the whole stretch; the branch half
        // way there is then already past d. The step is halved and the search repeated.
        let chord = c.y.minus(&p.y);
        let mid = p.y.axpy(0.5, &chord);
        let m = cont::correct(
            self,
            mid,
            Constraint::Arc {
                t: &chord,
                y_pred: &mid,
            },
            side_in,
            max_iter,
            poll,
        )?;
        if let (true, Some(e)) = (m.converged, m.eval.as_ref()) {
            if self.side_of(e.phys.u) != p.slip {
                return Ok(Kink::Failed);
            }
        }
        Ok(Kink::Found(
            self.point(&c, t_in, t_out, j_in, j_out, true, !p.slip),
        ))
    }
}

impl RunBranch for Continuation {
    type Model = Hb1;
    type Special = SpecialPoint;
    fn build(hb: Hb1, omega_scale: f64, _opt: &ContinuationOptions) -> Result<Self> {
        Continuation::new(hb, omega_scale)
    }
    fn special(s: cont::SpecialPoint<BranchPoint>) -> SpecialPoint {
        let p = s.point;
        SpecialPoint {
            kind: s.kind,
            xs: p.xs,
            xc: p.xc,
            omega: p.omega,
            u: p.u,
            index: s.index,
            smooth: s.smooth,
            refined: s.refined,
        }
    }
}

impl BranchProblem for Continuation {
    type V = [f64; 3];
    type Eval = HbScaled;
    type Point = BranchPoint;
    type Side = Side;

    fn omega_scale(&self) -> f64 {
        self.ws
    }
    fn tol_res(&self) -> f64 {
        TOL_RES
    }
    fn eval(&self, y: &[f64; 3], side: Side) -> Result<HbScaled> {
        self.eval_scaled(y, side)
    }
    fn residual_norm(&self, e: &HbScaled) -> f64 {
        e.r[0].abs().max(e.r[1].abs())
    }
    fn newton_step(&self, e: &HbScaled, row: &[f64; 3], g: f64) -> Option<[f64; 3]> {
        solve3([e.js[0], e.js[1], *row], [-e.r[0], -e.r[1], -g])
    }
    fn tangent(&self, e: &HbScaled, _t_prev: &[f64; 3], orient: f64) -> Option<[f64; 3]> {
        self.tangent_oriented(&e.js, orient)
    }
    /// The slip kink `(U - d)/Z = 0`.
    fn constraint(&self, _y: &[f64; 3], e: &HbScaled) -> (f64, [f64; 3]) {
        (
            (e.phys.u - self.hb.d()) / self.hb.z(),
            [e.phys.dir[0], e.phys.dir[1], 0.0],
        )
    }

    fn start(&self, opt: &ContinuationOptions, _poll: &mut Poll) -> Result<(Corrected, Side)> {
        let x0 = Continuation::start(self, opt.w_min)?;
        let y0 = self.scaled(&[x0[0], x0[1], opt.w_min]);
        let side0 = side_of_slip(self.side_of(self.hb.rel_amplitude(x0[0], x0[1])));
        let c0 = self.correct(y0, [0.0, 0.0, 1.0], side0, opt.max_iter);
        if !c0.converged {
            return Err(QzsError::Newton {
                omega: opt.w_min,
                iterations: c0.iterations,
                residual: c0.residual,
                hint: "the start point does not converge; try a different w_min".into(),
            });
        }
        Ok((c0, side0))
    }
    fn solutions_at_start(&self, opt: &ContinuationOptions) -> Result<usize> {
        self.count_solutions(opt.w_min)
    }
    fn linear(&self) -> bool {
        let iso = self.hb.isolator();
        iso.kh == 0.0 && !iso.has_friction()
    }
    /// Each side is evaluated by its own formula (stick or slip), and the kink hooks place
    /// every corner of this branch.
    fn crosses_corners(&self) -> bool {
        false
    }

    fn make_point(&self, c: &Corrected, t: [f64; 3], side: Side) -> Result<BranchPoint> {
        let jac = c.eval.expect("converged").phys.jac;
        Ok(self.point(c, t, t, jac, jac, false, side == Side::Slip))
    }
    fn y<'a>(&self, p: &'a BranchPoint) -> &'a [f64; 3] {
        &p.y
    }
    fn t_in<'a>(&self, p: &'a BranchPoint) -> &'a [f64; 3] {
        &p.t_in
    }
    fn t_out<'a>(&self, p: &'a BranchPoint) -> &'a [f64; 3] {
        &p.t_out
    }
    fn omega(&self, p: &BranchPoint) -> f64 {
        p.omega
    }
    fn side(&self, p: &BranchPoint) -> Side {
        side_of_slip(p.slip)
    }
    /// `slip` of a plain point is its own side; of a kink, the side leaving it.
    fn reverse(&self, q: &BranchPoint) -> BranchPoint {
        let mut r = *q;
        r.t_in = q.t_out.neg();
        r.t_out = q.t_in.neg();
        r.jac_in = q.jac_out;
        r.jac_out = q.jac_in;
        r.floquet_in = q.floquet_out;
        r.floquet_out = q.floquet_in;
        if q.kink {
            r.slip = !q.slip;
        }
        r
    }
    fn amplitude(&self, p: &BranchPoint) -> f64 {
        p.u
    }
    fn amplitude_scale(&self) -> f64 {
        self.hb.z().max(self.hb.isolator().a)
    }
    fn post_resonance(&self, q: &BranchPoint) -> Result<bool> {
        Ok(q.floquet_out.max_re <= MARGINAL_TOL * q.omega
            && (self.linear() || self.cos_phase(q)? < FAR_END_COS))
    }
    fn amplitude_hint(&self) -> &'static str {
        ": the response grows without bound along the backbone (no viscous damping and no \
         friction dissipation there?); add damping or lower Z"
    }

    fn kink_before(
        &self,
        p: &BranchPoint,
        pred: &[f64; 3],
        ds: f64,
        orient: f64,
        opt: &ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<Kink<BranchPoint>> {
        let d = self.hb.d();
        if !d.is_finite() {
            return Ok(Kink::None);
        }
        let xp = self.physical(pred);
        let up = self.hb.rel_amplitude(xp[0], xp[1]);
        if self.side_of(up) == p.slip {
            return Ok(Kink::None);
        }
        let frac = ((d - p.u) / (up - p.u)).clamp(0.0, 1.0);
        let guess = p.y.axpy(frac * ds, &p.t_out);
        self.find_kink(p, guess, orient, opt.max_iter, poll)
    }

    fn kink_after(
        &self,
        p: &BranchPoint,
        c: &Corrected,
        orient: f64,
        opt: &ContinuationOptions,
        poll: &mut Poll,
    ) -> Result<Kink<BranchPoint>> {
        let d = self.hb.d();
        let u = c.eval.expect("converged").phys.u;
        if !d.is_finite() || self.side_of(u) == p.slip {
            return Ok(Kink::None);
        }
        let frac = ((d - p.u) / (u - p.u)).clamp(0.0, 1.0);
        let guess = p.y.axpy(frac, &c.y.minus(&p.y));
        self.find_kink(p, guess, orient, opt.max_iter, poll)
    }
    fn kink_kind(&self, p: &BranchPoint) -> Option<bool> {
        p.kink.then_some(p.slip)
    }

    fn tests(&self) -> &'static [Test] {
        &[Test::Fold, Test::Stability, Test::PeakTAbs, Test::PeakTRel]
    }
    fn first_harmonic(&self) -> usize {
        0
    }
    fn stability_test(&self, p: &BranchPoint, out: bool) -> f64 {
        let f = if out { &p.floquet_out } else { &p.floquet_in };
        let r = f.max_re / p.omega;
        if r.abs() <= MARGINAL_TOL {
            0.0
        } else {
            r
        }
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

    #[test]
    fn check_error_aborts_the_run() {
        let iso = Isolator::paper();
        let wn = iso.omega_n();
        let hb = Hb1::new(&iso, 0.055 * iso.a).unwrap();
        let opt = ContinuationOptions::new(0.02 * wn, 0.6 * wn);
        cont::check_error_aborts_the_run::<Continuation>(|| hb, &opt);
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
        let b = run(iso.frictionless(), 0.055, 0.02, 0.6);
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
