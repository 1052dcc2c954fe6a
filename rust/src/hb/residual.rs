//! Residual of the single-harmonic balance and its analytic Jacobian.
//!
//! Absolute motion `x = Xs sin(wt) + Xc cos(wt)`, base `z = Z sin(wt)`, relative motion
//! `u = (Xs - Z) sin + Xc cos = U sin(wt + phi)` with `U cos(phi) = Xs - Z`, `U sin(phi) = Xc`.
//! With the element coefficients `f_s(U)`, `f_c(U)` in the phase of `u` (errata items 6 and 10 of the docs):
//!
//! ```text
//! F_sin = f_s cos(phi) - f_c sin(phi),   F_cos = f_c cos(phi) + f_s sin(phi)
//! R1 = -m w^2 Xs - c w Xc       + F_sin
//! R2 = -m w^2 Xc + c w (Xs - Z) + F_cos
//! ```
//!
//! (the sine and cosine projections of `m x'' + c u' + F(u)`). Writing `p = Xs - Z`, `q = Xc`,
//! `h_s = f_s/U`, `h_c = f_c/U`, `F_sin = h_s p - h_c q` and `F_cos = h_c p + h_s q`, so with
//! `e_s = f_s' - h_s`, `e_c = f_c' - h_c` and the unit vector `(cp, sq) = (p, q)/U`:
//!
//! ```text
//! dF_sin/dp = h_s + e_s cp^2 - e_c cp sq      dF_sin/dq = e_s cp sq - h_c - e_c sq^2
//! dF_cos/dp = h_c + e_c cp^2 + e_s cp sq      dF_cos/dq = e_c cp sq + h_s + e_s sq^2
//! ```
//!
//! No 0/0 at U = 0: there `h_s = f_s'(0) = k0`, `h_c = 0` (the element is stuck) and `e = 0`.

use std::f64::consts::PI;

use crate::error::{invalid, positive, Result};
use crate::math::dual::Scalar;
use crate::model::element::{Element, FourierMethod};
use crate::model::params::Isolator;

/// Which one-sided Jacobian to use at the slip kink U = d, where `df_c/dU` jumps from 0 to
/// `4 slip_force / (pi d)`. `Auto` takes the side of the actual U (U <= d: stuck).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Auto,
    Stuck,
    Slip,
}

/// Residual, Jacobian and element state at one point.
#[derive(Debug, Clone, Copy)]
pub struct HbEval {
    /// R = (R1, R2) [N].
    pub r: [f64; 2],
    /// dR/d(Xs, Xc, omega): rows R1, R2; columns [N/m, N/m, N s/rad].
    pub jac: [[f64; 3]; 2],
    /// Relative amplitude U [m].
    pub u: f64,
    /// (cos phi, sin phi) of the relative motion ((1, 0) at U = 0).
    pub dir: [f64; 2],
}

/// Single-harmonic balance of one isolator under one base amplitude.
#[derive(Debug, Clone, Copy)]
pub struct Hb1 {
    el: Element,
    iso: Isolator,
    z: f64,
    c: f64,
    d: f64,
}

impl Hb1 {
    /// Fails for invalid parameters, a bistable geometry with friction, or Z not in (0, inf).
    pub fn new(iso: &Isolator, z: f64) -> Result<Self> {
        positive("Z", z, "0 < Z < inf [m] (base amplitude)")?;
        let el = Element::new(iso)?;
        Ok(Hb1 {
            el,
            iso: *iso,
            z,
            c: iso.c(),
            d: el.slip_deflection(),
        })
    }

    crate::model::balance_accessors!();

    pub fn element(&self) -> &Element {
        &self.el
    }

    /// Relative amplitude U = |(Xs - Z, Xc)| [m].
    #[inline]
    pub fn rel_amplitude(&self, xs: f64, xc: f64) -> f64 {
        (xs - self.z).hypot(xc)
    }

    /// Residual and Jacobian at (Xs, Xc, omega). `omega` must be finite and > 0.
    pub fn eval(&self, xs: f64, xc: f64, omega: f64, side: Side) -> Result<HbEval> {
        if !(omega.is_finite() && omega > 0.0 && xs.is_finite() && xc.is_finite()) {
            return invalid("omega", omega, "0 < omega < inf [rad/s] with finite Xs, Xc");
        }
        let (m, c, z) = (self.iso.m, self.c, self.z);
        let p = xs - z;
        let q = xc;
        let u = p.hypot(q);
        let (cp, sq) = if u > 0.0 { (p / u, q / u) } else { (1.0, 0.0) };
        let mut f = self.el.fourier(u, FourierMethod::Analytic)?;
        match side {
            Side::Auto => {}
            Side::Stuck => {
                f.dfc = 0.0;
                // at a kink point U = d up to rounding: the stuck side has f_c = 0 exactly
                // (keeps the undamped stuck Jacobian symmetric, so Hill gives Re = 0 exactly)
                if f.fc < 1e-12 * self.iso.slip_force {
                    f.fc = 0.0;
                }
            }
            Side::Slip => {
                if self.d.is_finite() && u > 0.0 {
                    f.dfc = 4.0 * self.iso.slip_force / PI * self.d / (u * u);
                }
            }
        }
        let (r, jac) = assemble(
            m,
            c,
            omega,
            xs,
            xc,
            p,
            u,
            cp,
            sq,
            [f.fs, f.fc, f.dfs, f.dfc],
        );
        Ok(HbEval {
            r,
            jac,
            u,
            dir: [cp, sq],
        })
    }
}

/// The residual `R` and its Jacobian `dR/d(Xs, Xc, omega)` from the element coefficients
/// `f = (f_s, f_c, df_s/dU, df_c/dU)` at `U = |(p, Xc)|`, `p = Xs - Z`, `(cp, sq) = (p, Xc)/U`
/// (see the module doc). Generic over the scalar: [`Hb1::eval`] runs it on `f64`, the design
/// sensitivities on dual numbers (whose coefficients carry their parameter derivatives), so
/// the derivatives of the Jacobian come from this same arithmetic.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn assemble<T: Scalar>(
    m: T,
    c: T,
    omega: T,
    xs: T,
    xc: T,
    p: T,
    u: T,
    cp: T,
    sq: T,
    f: [T; 4],
) -> ([T; 2], [[T; 3]; 2]) {
    let [fs, fc, dfs, dfc] = f;
    let zero = T::cst(0.0);
    let (hs, hc) = if u.val() > 0.0 {
        (fs / u, fc / u)
    } else {
        (dfs, zero)
    };
    let (es, ec) = if u.val() > 0.0 {
        (dfs - hs, dfc - hc)
    } else {
        (zero, zero)
    };
    let f_sin = fs * cp - fc * sq;
    let f_cos = fc * cp + fs * sq;
    let cs = cp * sq;
    let dfsin_dp = hs + es * cp * cp - ec * cs;
    let dfsin_dq = es * cs - hc - ec * sq * sq;
    let dfcos_dp = hc + ec * cp * cp + es * cs;
    let dfcos_dq = ec * cs + hs + es * sq * sq;
    let mw2 = m * omega * omega;
    let cw = c * omega;
    let neg2 = T::cst(-2.0);
    let r = [-mw2 * xs - cw * xc + f_sin, -mw2 * xc + cw * p + f_cos];
    let jac = [
        [
            -mw2 + dfsin_dp,
            -cw + dfsin_dq,
            neg2 * m * omega * xs - c * xc,
        ],
        [
            cw + dfcos_dp,
            -mw2 + dfcos_dq,
            neg2 * m * omega * xc + c * p,
        ],
    ];
    (r, jac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::assert_jacobian;
    use std::f64::consts::PI;

    /// Time-domain projection of m x'' + c (x' - z') + F(u) onto sin and cos of wt, F from the
    /// steady loop of the element (independent of the Fourier formulas).
    fn projected(hb: &Hb1, xs: f64, xc: f64, w: f64) -> [f64; 2] {
        let iso = hb.isolator();
        let (m, c, z) = (iso.m, hb.c(), hb.z());
        let p = xs - z;
        let u = p.hypot(xc);
        let phi = xc.atan2(p);
        let n = 20000;
        let (mut r1, mut r2) = (0.0, 0.0);
        for i in 0..n {
            // midpoint rule: spectrally accurate for smooth periodic integrands; the loop has
            // slope jumps, so the error is O(1/n^2) ~ 1e-8 relative.
            let th = 2.0 * PI * (i as f64 + 0.5) / n as f64;
            let (s, co) = th.sin_cos();
            let x2 = -w * w * (xs * s + xc * co);
            let du = w * (p * co - xc * s);
            let f = hb.element().loop_force(u, th + phi);
            let e = m * x2 + c * du + f;
            r1 += e * s;
            r2 += e * co;
        }
        [r1 * 2.0 / n as f64, r2 * 2.0 / n as f64]
    }

    #[test]
    fn residual_matches_time_domain_projection() {
        let iso = Isolator::paper();
        let a = iso.a;
        let hb = Hb1::new(&iso, 0.055 * a).unwrap();
        let d = hb.d();
        let wn = iso.omega_n();
        // stuck (U < d) and stick-slip (U > d) points, arbitrary phases
        for &(xs, xc, w) in &[
            (hb.z() + 0.3 * d, 0.2 * d, 0.15 * wn),
            (hb.z() - 0.5 * d, 0.4 * d, 0.3 * wn),
            (hb.z() + 1.5 * d, -0.9 * d, 0.17 * wn),
            (hb.z() - 2.0 * d, 3.0 * d, 0.05 * wn),
        ] {
            let e = hb.eval(xs, xc, w, Side::Auto).unwrap();
            let t = projected(&hb, xs, xc, w);
            let scale = iso.kv * hb.z();
            for (i, (ri, ti)) in e.r.iter().zip(t.iter()).enumerate() {
                // midpoint rule on a loop with slope jumps: O(1/n^2) ~ 1e-8; 1e-6 leaves room.
                assert!(
                    (ri - ti).abs() < 1e-6 * scale,
                    "R{} {} vs {} at U/d={}",
                    i + 1,
                    ri,
                    ti,
                    e.u / d
                );
            }
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        for iso in [
            Isolator::paper(),
            Isolator::paper().frictionless(),
            Isolator {
                kh: 0.0,
                slip_force: f64::INFINITY,
                ..Isolator::paper()
            },
        ] {
            let hb = Hb1::new(&iso, 0.045 * iso.a).unwrap();
            let d = if hb.d().is_finite() { hb.d() } else { 0.01 };
            let wn = iso.omega_n();
            for &(du, dv, w) in &[
                (0.3, 0.2, 0.15),
                (-0.5, 0.4, 0.3),
                (1.5, -0.9, 0.17),
                (-2.0, 3.0, 0.05),
                (1e-9, 0.0, 0.1),
            ] {
                let (xs, xc, w) = (hb.z() + du * d, dv * d, w * wn);
                let e = hb.eval(xs, xc, w, Side::Auto).unwrap();
                let x = [xs, xc, w];
                let h = |j| 1e-6 * if j < 2 { d } else { wn };
                let r = |x: &[f64]| hb.eval(x[0], x[1], x[2], Side::Auto).unwrap().r.to_vec();
                // central differences: truncation O(h^2) ~ 1e-12 relative, rounding eps |R| / h
                // ~ 1e-10 relative to the Jacobian scale kv.
                let what = format!("U/d = {}", e.u / d);
                let jac = |i: usize, j: usize| e.jac[i][j];
                assert_jacobian(&x, h, r, jac, (iso.kv, 1e-6), &what);
            }
        }
    }

    #[test]
    fn zero_relative_amplitude_is_finite() {
        let iso = Isolator::paper();
        let hb = Hb1::new(&iso, 0.01).unwrap();
        let e = hb.eval(0.01, 0.0, 30.0, Side::Auto).unwrap();
        assert!(e.jac.iter().flatten().all(|v| v.is_finite()));
        assert_eq!(e.u, 0.0);
    }
}
