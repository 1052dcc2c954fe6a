//! The QZS dry-friction element: a Jenkins element (spring in series with a Coulomb slider)
//! whose spring is the nonlinear QZS spring `g`.
//!
//! Under harmonic RELATIVE motion `u = U sin(psi)` (errata item 1 of the docs: the element sees U, not the
//! absolute amplitude) the steady loop is, with `d = g^-1(slip_force)` and `w0 = U - d`:
//!
//! * fully stuck iff `U <= d`: `F = g(U sin psi)`;
//! * otherwise stick on `[pi/2, psi1]` with `F = g(U sin psi - w0)`, negative slip on
//!   `[psi1, 3pi/2]` with `F = -slip_force`, and the mirror image on the other half period;
//!   `psi1 = 3pi/2 - 2 asin(sqrt(w0/U))` (errata item 5), `sin psi1 = 1 - 2d/U`.
//!
//! First-harmonic coefficients in the phase of `u`: `f_s = (1/pi) int F sin psi`,
//! `f_c = (1/pi) int F cos psi` over one period. Closed forms (derived in `docs` of
//! [`Element::fourier`]):
//!
//! * stuck: `f_s = (kv+kh) U - (4 kh L0 U / (3 pi a)) R_D(0, 1+q^2, 1)`, `q = U/a`, and
//!   `df_s/dU = (kv+kh) - (4 kh L0/(pi a)) (R_F - R_D/3)(0, 1+q^2, 1) / (1+q^2)`; for `q < 0.3` a
//!   power series in `q^2` about exact QZS instead (the closed form cancels there);
//! * stick-slip: `f_c = (4 slip_force / pi)(1 - d/U)` (errata item 7) and `f_s` from the
//!   Appendix of the paper rewritten in real form: with `beta = sqrt(d/w0)/S3`,
//!   `S3 = sqrt(d^2 + a^2)`, `P = U^2 - a^2 - w0^2`, `x = 1 - beta^2 (P - 2 i a U)`,
//!   `f_s = S1 + 2 kh L0/(pi U) B` with
//!   `B = beta^3 |P - 2iaU|^2 R_D(x, conj x, 1) / 3 - beta S3^2 - beta P R_F(x, conj x, 1)`,
//!   `S1 = (U (kh+kv)(cos psi1 + psi1 - pi/2) - 2 slip_force cos psi1) / pi`.
//!   Measured against 24-point composite Gauss-Legendre (itself checked against 30-digit mpmath
//!   in tests/): it loses 2e-11 relative at w0/d = 1e-4, 3e-12 at w0/d = 1e2, 1e-7 at w0/d = 1e4
//!   (Table 1 isolator), and 1e-9 everywhere for a slip force of 0.05 N, where the (kv+kh) and
//!   kh L0 parts cancel as in eq 22 at exact QZS. So the default ("analytic") evaluates the
//!   stick-slip f_s by quadrature on the stick arc [pi/2, psi1] (smooth there), and keeps the
//!   closed form as `FourierMethod::Closed`.
//!   The derivative `df_s/dU = (2/pi) int_{pi/2}^{psi1} k(s)(sin psi - 1) sin psi dpsi` (the
//!   end-point terms cancel) comes from the same quadrature.

use std::f64::consts::{FRAC_PI_2, PI};

use num_complex::Complex64;

use crate::error::{non_negative, QzsError, Result};
use crate::math::{carlson, gauss};
use crate::model::params::Isolator;

/// Below this U/a the stuck coefficients use the series about U = 0.
const Q_SERIES: f64 = 0.3;
/// Number of series terms: the n-th term is about (q^2)^n / (pi n); 0.09^17 < 1e-17.
const N_SERIES: usize = 18;
/// Gauss-Legendre order on a single smooth piece (stick arc short compared with a: d <= a/2)
/// and per piece of the graded composite rule. Chosen from a convergence study against a
/// 96-point rule (slip forces 0.05 N to 1e5 N, w0/d from 1e-9 to 1e5, stuck U/a from 0.3 to
/// 100): 20 points on one piece and 12 per graded piece give <= 2e-15 relative for f_s and
/// df_s/dU in every case; 16 on one piece gave 4e-14 at d/a = 0.19 as U -> d+.
pub(crate) const GL_SINGLE: usize = 20;
/// From U = 1.8 d on, the stick arc is integrated in t = sin(theta/2) (no trigonometry per
/// node; t <= 0.75 keeps the Jacobian (1 - t^2)^-1/2 well inside its region of analyticity).
const T_VARIABLE: f64 = 1.8;
pub(crate) const GL_PIECE: usize = 12;

/// Series coefficients 2 c_n c_{n+1} (c_n = binom(2n, n)/4^n), n = 1..=N_SERIES, for
/// (4/pi) int_0^{pi/2} sin^2 (1 - (1 + x sin^2)^-1/2) = sum (-1)^{n+1} SERIES[n-1] x^n.
const SERIES: [f64; N_SERIES] = series_coefficients();

const fn series_coefficients() -> [f64; N_SERIES] {
    let mut out = [0.0; N_SERIES];
    let mut cn = 1.0;
    let mut n = 1;
    while n <= N_SERIES {
        let nf = n as f64;
        cn *= (2.0 * nf - 1.0) / (2.0 * nf);
        let cn1 = cn * (2.0 * nf + 1.0) / (2.0 * nf + 2.0);
        out[n - 1] = 2.0 * cn * cn1;
        n += 1;
    }
    out
}

/// How to evaluate the Fourier coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FourierMethod {
    /// Closed forms (elliptic integrals) with series/quadrature where they lose digits.
    Analytic,
    /// Composite Gauss-Legendre quadrature on the smooth pieces of the loop.
    Quadrature,
    /// The paper's closed forms as printed (eq 22 and the Appendix, corrected as in the errata page of the docs), with
    /// no switching: for reference. They lose digits at small U/a near exact QZS (eq 22) and
    /// almost everywhere in stick-slip (up to 1e-8 relative for slip forces far from the
    /// spring's force scale kh L0, and as U -> d+).
    Closed,
}

/// First-harmonic coefficients of the element force in the phase of `u = U sin psi`, and their
/// derivatives with respect to U.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fourier {
    /// Sine coefficient f_s [N].
    pub fs: f64,
    /// Cosine coefficient f_c [N] (>= 0; zero when fully stuck).
    pub fc: f64,
    /// df_s/dU [N/m].
    pub dfs: f64,
    /// df_c/dU [N/m] (jumps from 0 to 4 slip_force/(pi d) at U = d).
    pub dfc: f64,
}

/// The friction element of one isolator, with its slip deflection precomputed.
#[derive(Debug, Clone, Copy)]
pub struct Element {
    iso: Isolator,
    /// Slip deflection d = g^-1(slip_force) [m]; infinite without friction.
    d: f64,
}

impl Element {
    /// Builds the element. Fails for invalid parameters, and for a bistable spring with finite
    /// slip force, where `d` is not unique.
    pub fn new(iso: &Isolator) -> Result<Self> {
        iso.validate()?;
        let d = slip_deflection(iso)?;
        Ok(Element { iso: *iso, d })
    }

    pub fn isolator(&self) -> &Isolator {
        &self.iso
    }

    /// Spring deflection at which the contact slips, d [m] (infinite without friction).
    pub fn slip_deflection(&self) -> f64 {
        self.d
    }

    /// Element force on the steady loop at phase `psi` of `u = U sin psi` [N].
    pub fn loop_force(&self, u: f64, psi: f64) -> f64 {
        if u <= self.d {
            return self.iso.spring_force(u * psi.sin());
        }
        let d = self.d;
        let psi1 = psi1_of(u, d);
        // Reduce to the half period starting at pi/2 (loop is odd: F(psi + pi) = -F(psi)).
        let mut p = (psi - FRAC_PI_2).rem_euclid(2.0 * PI) + FRAC_PI_2;
        let mut sign = 1.0;
        if p >= 1.5 * PI {
            p -= PI;
            sign = -1.0;
        }
        let f = if p <= psi1 {
            // s = U sin(p) - w0 = d - 2 U sin^2((p - pi/2)/2), without cancellation for U >> d
            let sh = (0.5 * (p - FRAC_PI_2)).sin();
            self.iso.spring_force(d - 2.0 * u * sh * sh)
        } else {
            -self.iso.slip_force
        };
        sign * f
    }

    /// First-harmonic coefficients and their U-derivatives. `u` is the relative amplitude U >= 0.
    pub fn fourier(&self, u: f64, method: FourierMethod) -> Result<Fourier> {
        non_negative("U", u, "0 <= U < inf [m] (relative amplitude)")?;
        Ok(if u <= self.d {
            let (fs, dfs) = match method {
                FourierMethod::Analytic => self.stuck_closed(u, Q_SERIES),
                FourierMethod::Closed => self.stuck_closed(u, 0.0),
                FourierMethod::Quadrature => self.stuck_quad(u),
            };
            Fourier {
                fs,
                fc: 0.0,
                dfs,
                dfc: 0.0,
            }
        } else {
            let sf = self.iso.slip_force;
            let d = self.d;
            let fc = 4.0 * sf / PI * ((u - d) / u);
            let dfc = 4.0 * sf / PI * d / (u * u);
            let (fs_q, dfs) = self.slip_quad(u);
            let fs = match method {
                FourierMethod::Closed => self.slip_closed_fs(u),
                _ => fs_q,
            };
            Fourier { fs, fc, dfs, dfc }
        })
    }

    /// Stuck f_s and df_s/dU: series for small U/a, Carlson closed form otherwise.
    fn stuck_closed(&self, u: f64, q_series: f64) -> (f64, f64) {
        let iso = &self.iso;
        let q = u / iso.a;
        let kg = iso.kg();
        if q < q_series {
            // (4/pi) int_0^{pi/2} sin^2 (1 - (1 + x sin^2)^-1/2) = 2 sum (-1)^{n+1} c_n c_{n+1} x^n,
            // c_n = binom(2n, n) / 4^n; derivative series has the extra factor (2n + 1).
            // Horner in -x from the highest term; S = x P(-x), T = x Q(-x).
            let x = q * q;
            let (mut p, mut t) = (0.0f64, 0.0f64);
            for n in (1..=N_SERIES).rev() {
                let c = SERIES[n - 1];
                p = p.mul_add(-x, c);
                t = t.mul_add(-x, (2 * n + 1) as f64 * c);
            }
            let k0 = iso.k0();
            (u * kg.mul_add(x * p, k0), kg.mul_add(x * t, k0))
        } else {
            let y = 1.0 + q * q;
            let rf = carlson::rf(0.0, y, 1.0);
            let rd = carlson::rd(0.0, y, 1.0);
            let kt = iso.kv + iso.kh;
            let fs = kt * u - 4.0 * kg * u / (3.0 * PI) * rd;
            let dfs = kt - 4.0 * kg / PI * (rf - rd / 3.0) / y;
            (fs, dfs)
        }
    }

    /// Stuck f_s = (4/pi) int_0^{pi/2} g(U sin psi) sin psi, df_s/dU = (4/pi) int k sin^2.
    fn stuck_quad(&self, u: f64) -> (f64, f64) {
        let iso = self.iso;
        let (mut fs, mut dfs) = (0.0, 0.0);
        stuck_arc(u, iso.a, |w, sn| {
            let (g, k) = iso.force_and_stiffness(u * sn);
            fs += w * g * sn;
            dfs += w * k * sn * sn;
        });
        (4.0 / PI * fs, 4.0 / PI * dfs)
    }

    /// Stick-slip f_s and df_s/dU by composite Gauss-Legendre on the stick arc [pi/2, psi1].
    ///
    /// Parametrised by theta = psi - pi/2 in [0, theta1], theta1 = 2 asin(sqrt(d/U)), with the
    /// spring deflection written as s = d - 2 U sin^2(theta/2): the textbook U sin(psi) - w0
    /// cancels for U >> d (U and w0 nearly equal) and would lose log10(U/d) digits.
    fn slip_quad(&self, u: f64) -> (f64, f64) {
        let iso = self.iso;
        let d = self.d;
        let w0 = u - d;
        // theta1 = psi1 - pi/2 from the well-conditioned form (asin near 1 would cost digits as
        // U -> d+, and an error in theta1 would not cancel against the exact cos(psi1) below).
        let theta1 = psi1_of(u, d) - FRAC_PI_2;
        let cos1 = -2.0 * (w0 * d).sqrt() / u;
        let (mut i1, mut di) = (0.0, 0.0);
        if u >= T_VARIABLE * d {
            // t = sin(theta/2) in [0, sqrt(d/U)]: s = d - 2 U t^2, sin(psi) = 1 - 2 t^2,
            // dtheta = 2 dt / sqrt(1 - t^2). No trigonometry per node; the factor
            // (1 - t^2)^-1/2 is analytic on the interval since t <= 0.75 here.
            let t_of = |s: f64| ((d - s) / (2.0 * u)).max(0.0).sqrt();
            stick_pieces(d, iso.a, (d / u).sqrt(), t_of, |r, c, h| {
                for (xi, wi) in r.x.iter().zip(&r.w) {
                    let t = c + h * xi;
                    let t2 = t * t;
                    let one_minus_sin = 2.0 * t2;
                    let sn = 1.0 - one_minus_sin;
                    let wj = wi * h * 2.0 / (1.0 - t2).sqrt();
                    let (g, k) = iso.force_and_stiffness(d - u * one_minus_sin);
                    i1 += wj * g * sn;
                    di -= wj * k * one_minus_sin * sn;
                }
            });
            let fs = 2.0 / PI * (i1 - iso.slip_force * cos1);
            return (fs, 2.0 / PI * di);
        }
        stick_pieces(
            d,
            iso.a,
            theta1,
            |s| theta_of(u, d, s),
            |r, c, h| {
                // Nodes come in pairs c +- h x_i: sin/cos of (c +- h x_i)/2 from one sin_cos of
                // h x_i / 2 and the angle-addition formulas (halves the trigonometry).
                let (sc, cc) = (0.5 * c).sin_cos();
                let mut node = |sh: f64, ch: f64, wi: f64| {
                    let one_minus_sin = 2.0 * sh * sh; // 1 - sin(psi)
                    let sn = (ch - sh) * (ch + sh); // sin(psi) = cos(theta)
                    let (g, k) = iso.force_and_stiffness(d - u * one_minus_sin);
                    i1 += wi * g * sn;
                    di -= wi * k * one_minus_sin * sn;
                };
                let n = r.x.len();
                for i in n / 2..n {
                    let (sx, cx) = (0.5 * h * r.x[i]).sin_cos();
                    let wi = r.w[i] * h;
                    node(sc * cx + cc * sx, cc * cx - sc * sx, wi);
                    if 2 * i + 1 != n {
                        node(sc * cx - cc * sx, cc * cx + sc * sx, wi);
                    }
                }
            },
        );
        let fs = 2.0 / PI * (i1 - iso.slip_force * cos1);
        (fs, 2.0 / PI * di)
    }

    /// Stick-slip f_s from the real form of the paper's Appendix (see module docs).
    fn slip_closed_fs(&self, u: f64) -> f64 {
        let iso = &self.iso;
        let (a, d, sf) = (iso.a, self.d, iso.slip_force);
        let w0 = u - d;
        let psi1 = 1.5 * PI - 2.0 * (w0 / u).sqrt().asin();
        let cos1 = -2.0 * (w0 * d).sqrt() / u;
        let s1 = (u * (iso.kh + iso.kv) * (cos1 + psi1 - FRAC_PI_2) - 2.0 * sf * cos1) / PI;
        let s3sq = d * d + a * a;
        let beta = (d / w0).sqrt() / s3sq.sqrt();
        let p = u * u - a * a - w0 * w0;
        let b2 = beta * beta;
        let x = Complex64::new(1.0 - b2 * p, 2.0 * b2 * a * u);
        let (rf, rd) = carlson::rf_rd_conj(x, 1.0);
        let abs_a2 = p * p + 4.0 * a * a * u * u;
        let bracket = -beta * s3sq - beta * p * rf + beta * b2 * abs_a2 * rd / 3.0;
        s1 + 2.0 * iso.kh * iso.l0 / (PI * u) * bracket
    }
}

/// psi1 = 3pi/2 - 2 asin(sqrt(w0/U)) = pi/2 + 2 asin(sqrt(d/U)), whichever argument is smaller
/// (asin is ill-conditioned near 1).
pub(crate) fn psi1_of(u: f64, d: f64) -> f64 {
    let w0 = u - d;
    if w0 < d {
        1.5 * PI - 2.0 * (w0 / u).sqrt().asin()
    } else {
        FRAC_PI_2 + 2.0 * (d / u).sqrt().asin()
    }
}

/// The Gauss-Legendre rule on each of the `nb - 1` pieces between `nb` breakpoints.
fn piece_rule(nb: usize) -> &'static gauss::Rule {
    gauss::rule(if nb == 2 { GL_SINGLE } else { GL_PIECE })
}

/// Calls `f(w, sin psi)` at the nodes (weights `w`) of the stuck quadrature over psi in
/// [0, pi/2], s = U sin psi: psi = asin(s/U) of the [`breakpoints`] of s in [0, U].
pub(crate) fn stuck_arc(u: f64, a: f64, mut f: impl FnMut(f64, f64)) {
    let mut br = [0.0f64; 80];
    let nb = breakpoints(0.0, u, a, &mut br);
    let r = piece_rule(nb);
    for i in 0..nb - 1 {
        let p0 = (br[i] / u).min(1.0).asin();
        let p1 = if i + 2 == nb {
            FRAC_PI_2
        } else {
            (br[i + 1] / u).min(1.0).asin()
        };
        let (c, h) = (0.5 * (p1 + p0), 0.5 * (p1 - p0));
        for (xi, wi) in r.x.iter().zip(&r.w) {
            f(wi * h, (c + h * xi).sin());
        }
    }
}

/// theta = psi - pi/2 on the stick arc at the spring stretch s = d - U (1 - cos theta).
pub(crate) fn theta_of(u: f64, d: f64, s: f64) -> f64 {
    2.0 * ((d - s) / (2.0 * u)).clamp(0.0, 1.0).sqrt().asin()
}

/// Calls `piece(rule, c, h)` for the pieces [c - h, c + h] of the stick-slip quadrature in a
/// variable x = `of(s)` of the stretch, from x = 0 at s = d to `end` at s = -d (the
/// well-conditioned value of `of(-d)`): the [`breakpoints`] of s in [-d, d], graded towards
/// s = 0 where g has its nearest complex singularities s = +-i a.
pub(crate) fn stick_pieces(
    d: f64,
    a: f64,
    end: f64,
    of: impl Fn(f64) -> f64,
    mut piece: impl FnMut(&gauss::Rule, f64, f64),
) {
    let mut br = [0.0f64; 80];
    let nb = breakpoints(-d, d, a, &mut br);
    let r = piece_rule(nb);
    for j in 0..nb - 1 {
        // br ascending in s; x ascending as s descends.
        let x0 = if j == 0 { 0.0 } else { of(br[nb - 1 - j]) };
        let x1 = if j + 2 == nb { end } else { of(br[nb - 2 - j]) };
        piece(r, 0.5 * (x1 + x0), 0.5 * (x1 - x0));
    }
}

/// Breakpoints on [lo, hi] (lo <= 0 <= hi... or lo = 0) for integrating a function of s whose
/// nearest singularities are at s = +-i a: nothing inside when the interval is short compared
/// with a; otherwise 0 and the graded points +-a/2 * 2^k. Returns the count; ascending order.
pub(crate) fn breakpoints(lo: f64, hi: f64, a: f64, out: &mut [f64; 80]) -> usize {
    let mut n = 0;
    out[n] = lo;
    n += 1;
    let half = 0.5 * (hi - lo);
    if half > 0.5 * a {
        // negative side (lo < 0 only for the symmetric stick arc)
        if lo < 0.0 {
            let mut tmp = [0.0f64; 38];
            let mut m = 0;
            let mut s = 0.5 * a;
            while s < -lo && m < tmp.len() {
                tmp[m] = -s;
                m += 1;
                s *= 2.0;
            }
            for k in (0..m).rev() {
                out[n] = tmp[k];
                n += 1;
            }
            out[n] = 0.0;
            n += 1;
        }
        let mut s = 0.5 * a;
        while s < hi && n < 78 {
            out[n] = s;
            n += 1;
            s *= 2.0;
        }
    }
    out[n] = hi;
    n + 1
}

/// Slip deflection d: the root of g(d) = slip_force ([`spring_inverse`]; infinite without
/// friction).
pub fn slip_deflection(iso: &Isolator) -> Result<f64> {
    let what = "the slip deflection d = g^-1(slip_force)";
    spring_inverse(iso, iso.slip_force, what)
}

/// The spring stretch s with g(s) = f [N] for a monotone spring (g is odd: the sign of f
/// carries over); +-inf for an infinite f.
pub fn spring_inverse(iso: &Isolator, f: f64, what: &'static str) -> Result<f64> {
    if f.is_infinite() {
        return Ok(f);
    }
    if f == 0.0 {
        return Ok(0.0);
    }
    if iso.is_bistable() {
        return Err(QzsError::Bistable { k0: iso.k0(), what });
    }
    let s = positive_inverse(iso, f.abs())?;
    Ok(if f < 0.0 { -s } else { s })
}

/// Slip thresholds of the contact in spring stretch, (s_dn, s_up) [m]:
/// `g(s_dn) = static_load - slip_force`, `g(s_up) = static_load + slip_force`. Exactly
/// (-d, d) without static load; (-inf, inf) without friction.
pub fn slip_thresholds(iso: &Isolator) -> Result<(f64, f64)> {
    if !iso.has_friction() {
        return Ok((f64::NEG_INFINITY, f64::INFINITY));
    }
    if iso.is_symmetric() {
        let d = slip_deflection(iso)?;
        return Ok((-d, d));
    }
    let (lo, hi) = iso.force_thresholds();
    let what = "the slip thresholds g^-1(static_load -+ slip_force)";
    Ok((
        spring_inverse(iso, lo, what)?,
        spring_inverse(iso, hi, what)?,
    ))
}

/// Spring stretch at rest [m]: `g(s_rest) = -payload_mismatch` (0 at the design payload).
pub fn rest_point(iso: &Isolator) -> Result<f64> {
    spring_inverse(
        iso,
        -iso.payload_mismatch,
        "the rest point g^-1(-payload_mismatch)",
    )
}

/// The root s > 0 of g(s) = f for f > 0 finite and a monotone spring (Newton from the right
/// on the convex, increasing g, which converges monotonically).
fn positive_inverse(iso: &Isolator, f: f64) -> Result<f64> {
    let sf = f;
    let k0 = iso.k0();
    // Upper bounds: g(s) >= (kv+kh) s - kh L0; g(s) >= k0 s; for s <= a,
    // g(s) >= kh L0 s^3 / ((2 + sqrt 2) a^3).
    let mut s = (sf + iso.kh * iso.l0) / (iso.kv + iso.kh);
    if k0 > 0.0 {
        s = s.min(sf / k0);
    }
    if iso.kg() > 0.0 {
        // (x 1.001: margin for a k0 of a few ulp below zero, see `bistable_tolerance`)
        let sc = 1.001 * ((2.0 + 2f64.sqrt()) * iso.a.powi(3) * sf / (iso.kh * iso.l0)).cbrt();
        if sc <= iso.a {
            s = s.min(sc);
        }
    }
    for _ in 0..200 {
        let (g, k) = iso.force_and_stiffness(s);
        let step = (g - sf) / k;
        let next = s - step;
        if next >= s || next.is_nan() || step <= 4.0 * f64::EPSILON * s {
            // One final step when it still moves left (quadratic convergence done).
            return Ok(if next > 0.0 && next < s { next } else { s });
        }
        s = next;
    }
    Err(QzsError::NoConvergence {
        what: "slip deflection Newton iteration",
        detail: format!("spring force = {sf}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{paper_with_slip, stiff};

    fn el(iso: Isolator) -> Element {
        Element::new(&iso).unwrap()
    }

    #[test]
    fn slip_deflection_solves_g_equals_slip_force() {
        for sf in [1e-6, 0.1, 10.0, 50.0, 1e3, 1e6] {
            let e = el(paper_with_slip(sf));
            let d = e.slip_deflection();
            let g = e.isolator().spring_force(d);
            assert!((g - sf).abs() <= 4e-16 * sf * 4.0, "sf={sf} g={g}");
        }
        let e = el(Isolator::paper().frictionless());
        assert!(e.slip_deflection().is_infinite());
    }

    #[test]
    fn bistable_with_friction_is_refused_clearly() {
        let iso = Isolator {
            l0: 0.2,
            ..Isolator::paper()
        };
        let err = Element::new(&iso).unwrap_err();
        assert!(err.to_string().contains("bistable"), "{err}");
        assert!(Element::new(&iso.frictionless()).is_ok());
    }

    #[test]
    fn analytic_matches_quadrature_everywhere() {
        let geoms = [
            Isolator::paper(),
            paper_with_slip(50.0),
            paper_with_slip(0.05),
            paper_with_slip(2000.0),
            stiff(),
            Isolator {
                kh: 0.0,
                slip_force: 10.0,
                ..Isolator::paper()
            },
        ];
        for iso in geoms {
            let e = el(iso);
            let mut u = 1e-6 * iso.a;
            while u < 100.0 * iso.a {
                let fa = e.fourier(u, FourierMethod::Analytic).unwrap();
                let fq = e.fourier(u, FourierMethod::Quadrature).unwrap();
                let scale = fa.fs.abs().max(1e-300);
                assert!(
                    (fa.fs - fq.fs).abs() <= 2e-13 * scale,
                    "{iso:?} U={u} {} {}",
                    fa.fs,
                    fq.fs
                );
                let ds = fa.dfs.abs().max(iso.kv * 1e-3);
                assert!(
                    (fa.dfs - fq.dfs).abs() <= 2e-12 * ds,
                    "{iso:?} U={u} {} {}",
                    fa.dfs,
                    fq.dfs
                );
                u *= 1.07;
            }
        }
    }

    #[test]
    fn loop_is_continuous_and_bounded() {
        let e = el(Isolator::paper());
        let u = 3.0 * e.slip_deflection();
        let n = 20000;
        let mut prev = e.loop_force(u, 0.0);
        for i in 1..=n {
            let psi = 2.0 * PI * i as f64 / n as f64;
            let f = e.loop_force(u, psi);
            assert!(f.abs() <= 10.0 * (1.0 + 1e-14));
            assert!((f - prev).abs() < 0.05, "jump at psi={psi}");
            prev = f;
        }
    }
}

#[cfg(test)]
mod qzs_edge {
    use super::*;

    #[test]
    fn qzs_set_from_the_formula_is_not_refused() {
        // L0 = a (1 + kv/kh) in floating point gives k0 = -1.4e-14 N/m here (found by
        // hypothesis); that is QZS, and the element must work and agree with exact QZS.
        let iso = Isolator {
            kv: 100.0,
            kh: 186.71875,
            a: 1.0,
            l0: 1.0 * (1.0 + 100.0 / 186.71875),
            slip_force: 100.0,
            ..Isolator::paper()
        };
        assert!(iso.k0() < 0.0 && !iso.is_bistable());
        let e = Element::new(&iso).unwrap();
        let d = e.slip_deflection();
        assert!((iso.spring_force(d) - 100.0).abs() < 1e-12);
        let f = e.fourier(2.0 * d, FourierMethod::Analytic).unwrap();
        assert!(f.fs.is_finite() && f.fc > 0.0);
    }
}
