//! Analytic derivatives of the element's first-harmonic coefficients with respect to the
//! spring and contact parameters `(kv, kh, a, L0, slip_force)`, and their second derivatives
//! in U: what the implicit-function sensitivities of the design metrics need (see
//! `design::sens`).
//!
//! Spring partials at fixed stretch s (r = sqrt(s^2 + a^2)), with `k = dg/ds = kv + kh -
//! kh L0 a^2 / r^3`:
//!
//! ```text
//! g_kv = s      g_kh = (1 - L0/r) s      g_a = kh L0 a s / r^3      g_L0 = -kh s / r
//! k_kv = 1      k_kh = 1 - L0 a^2/r^3    k_a = -kh L0 a (2 s^2 - a^2) / r^5
//! k_L0 = -kh a^2 / r^3                   k_s = dk/ds = 3 kh L0 a^2 s / r^5
//! ```
//!
//! The slip deflection `g(d; p) = slip_force` gives `d_p = (F_p - g_p(d)) / k(d)` (`F_p` = 1 for
//! the slip force, 0 otherwise).
//!
//! * Stuck (U <= d, or no friction), `s = U sin psi`:
//!   `f_s,p = (4/pi) int_0^{pi/2} g_p(s) sin psi`, `(df_s/dU)_p = (4/pi) int k_p(s) sin^2 psi`,
//!   `d2f_s/dU2 = (4/pi) int k_s(s) sin^3 psi`; `f_c = 0` and `f_s` does not depend on the slip
//!   force.
//! * Stick-slip (U > d): on the stick arc `theta = psi - pi/2 in [0, theta1]`,
//!   `theta1 = 2 asin(sqrt(d/U))`, the stretch is `s = d - U (1 - cos theta)` and
//!   `f_s = (2/pi) [int_0^theta1 g(s) cos theta - slip_force cos psi1]`. Differentiating, the end
//!   point terms cancel because `g(s(theta1)) = g(-d) = -slip_force` for every parameter:
//!   `f_s,p = (2/pi) [int (g_p + k d_p) cos theta - F_p cos psi1]`. The U-derivative
//!   `df_s/dU = -(2/pi) int k (1 - cos theta) cos theta` keeps an end-point term when
//!   differentiated once more, `B = k(d) (-2d/U)(1 - 2d/U)` times `dtheta1`:
//!   `d2f_s/dU2 = (2/pi) [int k_s (1 - cos theta)^2 cos theta + B theta1_U]`,
//!   `(df_s/dU)_p = (2/pi) [-int (k_p + k_s d_p)(1 - cos theta) cos theta + B theta1_d d_p]`,
//!   `theta1_U = -sqrt(d) / (U sqrt(U - d))`, `theta1_d = 1 / sqrt(d (U - d))` (both infinite
//!   at the kink U = d+: the slip side's second derivatives blow up there, which is why the
//!   sensitivities at a kink use the stuck side). `f_c = (4 slip_force/pi)(1 - d/U)` is
//!   differentiated in closed form.
//!
//! The integrals use the element's own quadrature layout (the breakpoints graded towards
//! s = 0 and the Gauss-Legendre orders of [`crate::model::element`]); their integrands are
//! smooth on every piece, so they are accurate to rounding like the coefficients themselves.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::error::Result;
use crate::model::element::{self, psi1_of, Element, Fourier, FourierMethod};
use crate::model::params::Isolator;

/// Number of element parameters, in the order `kv, kh, a, L0, slip_force`.
pub const N_EP: usize = 5;

/// The element coefficients at U with their derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// Values and first U-derivatives (exactly what [`Element::fourier`] gives on that side).
    pub f: Fourier,
    /// d2 f_s / dU2 [N/m^2].
    pub d2fs: f64,
    /// d2 f_c / dU2 [N/m^2].
    pub d2fc: f64,
    /// d f_s / d p at fixed U, p = (kv, kh, a, L0, slip_force).
    pub fs_p: [f64; N_EP],
    /// d f_c / d p at fixed U.
    pub fc_p: [f64; N_EP],
    /// d (df_s/dU) / d p at fixed U.
    pub dfs_p: [f64; N_EP],
    /// d (df_c/dU) / d p at fixed U.
    pub dfc_p: [f64; N_EP],
}

/// `(g_p, k_p, k_s)` at stretch `s`: the partial derivatives of the spring force g and of its
/// stiffness k with respect to `(kv, kh, a, L0)` at fixed s, and dk/ds (see the module doc).
pub fn spring_partials(iso: &Isolator, s: f64) -> ([f64; 4], [f64; 4], f64) {
    let (kh, a, l0) = (iso.kh, iso.a, iso.l0);
    let r2 = s.mul_add(s, a * a);
    let r = r2.sqrt();
    let r3 = r2 * r;
    let r5 = r3 * r2;
    let gp = [s, (1.0 - l0 / r) * s, kh * l0 * a * s / r3, -kh * s / r];
    let kp = [
        1.0,
        1.0 - l0 * a * a / r3,
        -kh * l0 * a * (2.0 * s * s - a * a) / r5,
        -kh * a * a / r3,
    ];
    (gp, kp, 3.0 * kh * l0 * a * a * s / r5)
}

/// d d / d p of the slip deflection, p = (kv, kh, a, L0, slip_force) (zeros without friction).
pub fn slip_deflection_gradient(iso: &Isolator, d: f64) -> [f64; N_EP] {
    if !d.is_finite() {
        return [0.0; N_EP];
    }
    let (_, kd) = iso.force_and_stiffness(d);
    let (gp, _, _) = spring_partials(iso, d);
    [-gp[0] / kd, -gp[1] / kd, -gp[2] / kd, -gp[3] / kd, 1.0 / kd]
}

/// `sum_nodes w f(s, sin psi)` over psi in [0, pi/2], s = U sin psi, on the pieces of the
/// element's stuck quadrature.
fn stuck_arc<const K: usize>(u: f64, a: f64, mut f: impl FnMut(f64, f64) -> [f64; K]) -> [f64; K] {
    let mut out = [0.0; K];
    if u <= 0.0 {
        return out;
    }
    element::stuck_arc(u, a, |w, sn| {
        let v = f(u * sn, sn);
        for k in 0..K {
            out[k] += w * v[k];
        }
    });
    out
}

/// `sum_nodes w f(s, 1 - cos theta, cos theta)` over the stick arc theta in [0, theta1],
/// s = d - U (1 - cos theta), on the pieces of the element's stick-slip quadrature.
fn stick_arc<const K: usize>(
    u: f64,
    d: f64,
    a: f64,
    mut f: impl FnMut(f64, f64, f64) -> [f64; K],
) -> [f64; K] {
    let mut out = [0.0; K];
    let theta1 = psi1_of(u, d) - FRAC_PI_2;
    let theta_of = |s: f64| element::theta_of(u, d, s);
    element::stick_pieces(d, a, theta1, theta_of, |r, c, h| {
        for (xi, wi) in r.x.iter().zip(&r.w) {
            let sh = (0.5 * (c + h * xi)).sin();
            let om = 2.0 * sh * sh;
            let v = f(d - u * om, om, 1.0 - om);
            for k in 0..K {
                out[k] += wi * h * v[k];
            }
        }
    });
    out
}

impl Element {
    /// The coefficients at `u` with their parameter derivatives and second U-derivatives. With
    /// `stuck` the stuck side (the frictionless element's coefficients, used on the slip kink
    /// U = d); otherwise the side of the actual U, as [`Element::fourier`] (analytic) chooses.
    pub fn jet(&self, u: f64, stuck: bool) -> Result<Jet> {
        let iso = *self.isolator();
        let d = self.slip_deflection();
        if stuck || u <= d {
            let free = Element::new(&iso.frictionless())?;
            let f = free.fourier(u, FourierMethod::Analytic)?;
            // g_p sin psi, k_p sin^2 psi (p = kv, kh, a, L0), k_s sin^3 psi
            let v = stuck_arc::<9>(u, iso.a, |s, sn| {
                let (gp, kp, ks) = spring_partials(&iso, s);
                let s2 = sn * sn;
                std::array::from_fn(|j| match j {
                    0..4 => gp[j] * sn,
                    4..8 => kp[j - 4] * s2,
                    _ => ks * s2 * sn,
                })
            });
            let c = 4.0 / PI;
            return Ok(Jet {
                f,
                d2fs: c * v[8],
                d2fc: 0.0,
                fs_p: [c * v[0], c * v[1], c * v[2], c * v[3], 0.0],
                fc_p: [0.0; N_EP],
                dfs_p: [c * v[4], c * v[5], c * v[6], c * v[7], 0.0],
                dfc_p: [0.0; N_EP],
            });
        }
        let f = self.fourier(u, FourierMethod::Analytic)?;
        let sf = iso.slip_force;
        let w0 = u - d;
        let dp = slip_deflection_gradient(&iso, d);
        let (_, kd) = iso.force_and_stiffness(d);
        // g_p cos, k cos, k_p (1 - cos) cos (p = kv, kh, a, L0), k_s (1 - cos) cos and
        // k_s (1 - cos)^2 cos of theta
        let v = stick_arc::<11>(u, d, iso.a, |s, om, ct| {
            let (gp, kp, ks) = spring_partials(&iso, s);
            let (_, k) = iso.force_and_stiffness(s);
            let oc = om * ct;
            std::array::from_fn(|j| match j {
                0..4 => gp[j] * ct,
                4 => k * ct,
                5..9 => kp[j - 5] * oc,
                9 => ks * oc,
                _ => ks * om * oc,
            })
        });
        let c = 2.0 / PI;
        let cos1 = -2.0 * (w0 * d).sqrt() / u;
        let b = kd * (-2.0 * d / u) * (1.0 - 2.0 * d / u);
        let th_u = -d.sqrt() / (u * w0.sqrt());
        let th_d = 1.0 / (d * w0).sqrt();
        let mut jet = Jet {
            f,
            d2fs: c * (v[10] + b * th_u),
            d2fc: -8.0 * sf * d / (PI * u * u * u),
            fs_p: [0.0; N_EP],
            fc_p: [0.0; N_EP],
            dfs_p: [0.0; N_EP],
            dfc_p: [0.0; N_EP],
        };
        for j in 0..N_EP {
            let fp = if j == 4 { 1.0 } else { 0.0 };
            let (igp, ikp) = if j < 4 { (v[j], v[5 + j]) } else { (0.0, 0.0) };
            jet.fs_p[j] = c * (igp + v[4] * dp[j] - fp * cos1);
            jet.dfs_p[j] = c * (-(ikp + v[9] * dp[j]) + b * th_d * dp[j]);
            jet.fc_p[j] = 4.0 / PI * (fp * (w0 / u) - sf * dp[j] / u);
            jet.dfc_p[j] = 4.0 / PI * (fp * d + sf * dp[j]) / (u * u);
        }
        Ok(jet)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Five-point central difference of `f` at `x` with step `h`.
    fn d5(x: f64, h: f64, f: impl Fn(f64) -> f64) -> f64 {
        (f(x - 2.0 * h) - 8.0 * f(x - h) + 8.0 * f(x + h) - f(x + 2.0 * h)) / (12.0 * h)
    }

    fn with(iso: &Isolator, j: usize, v: f64) -> Isolator {
        let mut o = *iso;
        match j {
            0 => o.kv = v,
            1 => o.kh = v,
            2 => o.a = v,
            3 => o.l0 = v,
            _ => o.slip_force = v,
        }
        o
    }

    fn get(iso: &Isolator, j: usize) -> f64 {
        [iso.kv, iso.kh, iso.a, iso.l0, iso.slip_force][j]
    }

    /// Checks every jet entry against five-point differences of the analytic coefficients
    /// (steps 1e-4 relative, 1e-5 within 0.1 d above the kink: truncation ~ (step/scale)^4,
    /// rounding 1e-15 / step <= 1e-10).
    fn check(iso: Isolator, u: f64, stuck: bool, tol: f64) {
        let el = Element::new(&iso).unwrap();
        let jet = el.jet(u, stuck).unwrap();
        let coef = |iso: &Isolator, u: f64| -> [f64; 4] {
            let e = if stuck {
                Element::new(&iso.frictionless())
            } else {
                Element::new(iso)
            }
            .unwrap();
            let f = e.fourier(u, FourierMethod::Analytic).unwrap();
            [f.fs, f.fc, f.dfs, f.dfc]
        };
        let f0 = coef(&iso, u);
        let fscale = f0[0].abs().max(f0[1].abs()).max(1e-300);
        let kscale = f0[2].abs().max(f0[3].abs()).max(iso.kv * 1e-3);
        // near the kink the slip side is a function of sqrt(U - d): steps shrink with U - d
        // (measured at U = 1.02 d, d f_s / d kv: 1e-3 -> 5e-3, 1e-4 -> 1.7e-7, 1e-5 -> 1.4e-11)
        let near = !stuck && u > el.slip_deflection() && u < 1.1 * el.slip_deflection();
        let rel = if near { 1e-5 } else { 1e-4 };
        // second U-derivatives
        let hu = rel * u;
        for (i, an) in [(2, jet.d2fs), (3, jet.d2fc)] {
            let fd = d5(u, hu, |x| coef(&iso, x)[i]);
            assert!(
                (fd - an).abs() <= tol * (kscale / u).max(an.abs()),
                "d2 f[{i}]: {an} vs {fd} (U={u}, stuck={stuck}, {iso:?})"
            );
        }
        for j in 0..N_EP {
            let p = get(&iso, j);
            if !p.is_finite() || (stuck && j == 4) {
                continue;
            }
            let hp = rel * p;
            for (i, an) in [
                (0, jet.fs_p[j]),
                (1, jet.fc_p[j]),
                (2, jet.dfs_p[j]),
                (3, jet.dfc_p[j]),
            ] {
                let fd = d5(p, hp, |v| coef(&with(&iso, j, v), u)[i]);
                let sc = if i < 2 { fscale } else { kscale } / p;
                assert!(
                    (fd - an).abs() <= tol * sc.max(an.abs()),
                    "d f[{i}] / d p[{j}]: {an} vs {fd} (U={u}, stuck={stuck}, {iso:?})"
                );
            }
        }
    }

    #[test]
    fn jets_match_five_point_differences() {
        // slightly stiffer than exact QZS so that every parameter can be perturbed both ways
        let iso = Isolator {
            kh: 1.975e4,
            ..Isolator::paper()
        };
        let d = Element::new(&iso).unwrap().slip_deflection();
        // (0.99 d: the parameter steps must not move the kink across U)
        for u in [0.05 * d, 0.7 * d, 0.99 * d] {
            check(iso, u, false, 1e-8);
        }
        // the stuck side at and past the kink
        check(iso, d, true, 1e-8);
        check(iso, 1.3 * d, true, 1e-8);
        // stick-slip: near the kink, moderate, on the plateau (U >> d)
        for u in [1.02 * d, 1.5 * d, 3.0 * d, 40.0 * d, 2.0 * iso.a] {
            check(iso, u, false, 1e-8);
        }
        // exact QZS: the frictionless (stuck-side) element accepts the bistable side of a
        // perturbation, so the stuck jets can be differenced both ways there
        let qzs = Isolator::paper();
        let dq = Element::new(&qzs).unwrap().slip_deflection();
        for u in [1e-3 * qzs.a, 0.3 * dq, dq] {
            check(qzs, u, true, 1e-8);
        }
        // a large slip force (d > a/2: graded pieces) and a stiff, non-QZS spring
        let big = Isolator {
            slip_force: 2000.0,
            ..iso
        };
        let db = Element::new(&big).unwrap().slip_deflection();
        check(big, 0.8 * db, false, 1e-8);
        check(big, 1.7 * db, false, 1e-8);
        let stiff = crate::testing::stiff();
        let ds = Element::new(&stiff).unwrap().slip_deflection();
        check(stiff, 0.5 * ds, false, 1e-8);
        check(stiff, 4.0 * ds, false, 1e-8);
    }

    #[test]
    fn slip_deflection_gradient_matches_differences() {
        let iso = Isolator {
            kh: 1.975e4,
            ..Isolator::paper()
        };
        let d = Element::new(&iso).unwrap().slip_deflection();
        let g = slip_deflection_gradient(&iso, d);
        for (j, gj) in g.iter().enumerate() {
            let p = get(&iso, j);
            let fd = d5(p, 1e-4 * p, |v| {
                Element::new(&with(&iso, j, v)).unwrap().slip_deflection()
            });
            // d is exact to a few ulp: truncation and rounding both below 1e-10 of d/p
            assert!((fd - gj).abs() <= 1e-9 * (d / p), "{j}: {gj} vs {fd}");
        }
    }
}
