//! The stick-slip oscillator in relative coordinates: m u'' + c u' + F = -m z''.

use crate::error::{QzsError, Result};
use crate::model::element::slip_deflection;
use crate::model::params::Isolator;

/// The stick-range polynomial of the spring force covers |s| <= STICK_MARGIN * d.
const STICK_MARGIN: f64 = 1.05;

/// Contact mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// w constant, F = g(u - w).
    Stick,
    /// F = +slip_force, w' = u' > 0, spring deflection frozen.
    SlipPos,
    /// F = -slip_force, w' = u' < 0, spring deflection frozen.
    SlipNeg,
}

impl Mode {
    /// +1 / -1 for slip, 0 for stick.
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            Mode::Stick => 0.0,
            Mode::SlipPos => 1.0,
            Mode::SlipNeg => -1.0,
        }
    }
}

/// Precomputed model constants (all SI).
#[derive(Debug, Clone, Copy)]
pub struct Model {
    pub iso: Isolator,
    pub m: f64,
    pub inv_m: f64,
    pub c: f64,
    pub sf: f64,
    k0: f64,
    kg: f64,
    a: f64,
    a2: f64,
    /// c/m, k0/m, (kh L0/a)/m, slip_force/m (for [`Model::stage_accel`]).
    c_m: f64,
    k0_m: f64,
    kg_m: f64,
    sf_m: f64,
    /// Slip deflection d = g^-1(slip_force) for a monotone spring (infinite without friction;
    /// NaN for a bistable spring with friction, where the threshold is located on g itself).
    pub d: f64,
    /// For a bistable spring: deflection s* > 0 where g' = 0 (g has a local max at -s* and a
    /// local min at +s*); NaN otherwise.
    pub s_star: f64,
    /// G(d)/m: specific spring energy at the slip deflection [J/kg] (infinite without
    /// friction, NaN for a bistable spring with friction).
    pub e_slip_m: f64,
    /// The stick-range form of g(s)/m used by [`Model::g_over_m`].
    poly: SpringPoly,
}

/// phi(x) = 1/(1 + x + sqrt(1 + x)) as an unevaluated sum hi + lo, to about 1e-30 relative
/// (for the interpolation nodes of [`SpringPoly`]; exact residuals by fused multiply-adds).
fn phi_dd(x: f64) -> (f64, f64) {
    // 1 + x = s + e exactly (Fast2Sum, 1 >= x >= 0).
    let s = 1.0 + x;
    let e = x - (s - 1.0);
    // sqrt(s + e) = r + rl: one Newton correction with the exact residual s - r^2.
    let r = s.sqrt();
    let rl = ((-r).mul_add(r, s) + e) / (2.0 * r);
    // den = (s + e) + (r + rl) = dh + dl.
    let dh = s + r;
    let dl = (s - dh + r) + e + rl;
    let (dh, dl) = (dh + dl, dl - ((dh + dl) - dh));
    // 1 / den = q + ql: one Newton correction with the exact residual 1 - q dh.
    let q = 1.0 / dh;
    let ql = ((-q).mul_add(dh, 1.0) - q * dl) * q;
    (q, ql)
}

/// Maximum number of coefficients of [`SpringPoly`].
const POLY_MAX: usize = 16;

/// g(s)/m = s k0/m + s^3 Q(s^2) on |s| <= `s_lim` by a polynomial Q, without the square root
/// and the division of the closed form.
///
/// With x = s^2/a^2, s^3 / (r (r + a)) = (s^3/a^2) phi(x), phi(x) = 1/(1 + x + sqrt(1 + x)),
/// analytic for x > -1. On [0, X], X = s_lim^2/a^2 < 1, the Chebyshev coefficients of phi fall
/// like rho^-k with rho = t + sqrt(t^2 - 1), t = 1 + 2/X (about 120 for the paper's
/// isolator, d/a = 0.19), so a polynomial of degree 7 to 15 in s^2 reaches the rounding level.
/// Q is interpolated at 32 Chebyshev nodes, truncated at the smallest degree (7, 11 or 15)
/// whose discarded coefficients sum below half an ulp of phi(X), and written in monomials of s^2
/// (the terms fall geometrically, so the monomial form evaluates to a few ulps). Where no
/// degree up to 15 suffices (d close to a or beyond), or without a unique slip deflection
/// (no friction, bistable spring), `s2_lim` is -1 and the closed form is used everywhere.
#[derive(Debug, Clone, Copy)]
struct SpringPoly {
    /// s_lim^2 [m^2]; -1 when disabled.
    s2_lim: f64,
    /// Number of coefficients in use: 8, 12 or 16 (0 when disabled).
    n: usize,
    /// Q(s2) = sum_j q[j] s2^j [1/(m^2 s^2)]; zero beyond n.
    q: [f64; POLY_MAX],
}

impl SpringPoly {
    const DISABLED: SpringPoly = SpringPoly {
        s2_lim: -1.0,
        n: 0,
        q: [0.0; POLY_MAX],
    };

    /// The polynomial for g(s)/m on |s| <= s_lim of a spring with (kh L0/a)/m = `kg_m` and
    /// half-height `a` (disabled when s_lim is not a finite positive number).
    fn new(kg_m: f64, a: f64, s_lim: f64) -> SpringPoly {
        if !(s_lim.is_finite() && s_lim > 0.0 && s_lim < a && kg_m.is_finite()) {
            return SpringPoly::DISABLED;
        }
        let x_max = (s_lim / a) * (s_lim / a);
        let phi = |x: f64| 1.0 / (1.0 + x + (1.0 + x).sqrt());
        // Chebyshev interpolation at the N zeros of T_N on t in [-1, 1], x = (t + 1) X / 2.
        // phi at the nodes in double-double (see `phi_dd`), taken relative to a reference
        // value so that the coefficients carry the rounding of the small variation of phi
        // over [0, X] only, not that of its size.
        const N: usize = 32;
        let reference = phi(0.5 * x_max);
        let f: [f64; N] = std::array::from_fn(|k| {
            let t = (std::f64::consts::PI * (k as f64 + 0.5) / N as f64).cos();
            let (hi, lo) = phi_dd(0.5 * (t + 1.0) * x_max);
            (hi - reference) + lo
        });
        let mut c = [0.0; N];
        for (j, cj) in c.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (k, fk) in f.iter().enumerate() {
                let th = std::f64::consts::PI * j as f64 * (k as f64 + 0.5) / N as f64;
                acc += fk * th.cos();
            }
            *cj = acc * if j == 0 { 1.0 } else { 2.0 } / N as f64;
        }
        // Truncation after n coefficients: the tail sum_{k>=n} |c_k|, estimated from c_{n-4}
        // (well above the rounding noise of the interpolation, ~1e-17) and the geometric rate
        // rho of the branch point at x = -1 (the algebraic factor k^-3/2 of that singularity
        // only makes the true tail smaller).
        let t = 1.0 + 2.0 / x_max;
        let rho = t + (t * t - 1.0).sqrt();
        let tol = 0.5 * f64::EPSILON * phi(x_max);
        let tail = |n: usize| c[n - 4].abs() * rho.powi(-4) * rho / (rho - 1.0);
        let Some(n) = [8, 12, 16].into_iter().find(|&n| tail(n) <= tol) else {
            return SpringPoly::DISABLED;
        };
        // Shifted Chebyshev polynomials T_k(2y - 1), y = x / X, in monomials of y (integer
        // coefficients, exact in f64 up to degree 15): T_{k+1} = 2 (2y - 1) T_k - T_{k-1}.
        let mut d = [0.0; POLY_MAX];
        let mut t_prev = [0.0; POLY_MAX];
        let mut t_cur = [0.0; POLY_MAX];
        t_prev[0] = 1.0;
        t_cur[0] = -1.0;
        t_cur[1] = 2.0;
        d[0] = c[0];
        for j in 0..POLY_MAX {
            d[j] += c[1] * t_cur[j];
        }
        for ck in c.iter().take(n).skip(2) {
            let mut t_next = [0.0; POLY_MAX];
            for j in 0..POLY_MAX {
                let up = if j > 0 { t_cur[j - 1] } else { 0.0 };
                t_next[j] = 4.0 * up - 2.0 * t_cur[j] - t_prev[j];
            }
            for j in 0..POLY_MAX {
                d[j] += ck * t_next[j];
            }
            t_prev = t_cur;
            t_cur = t_next;
        }
        d[0] += reference;
        // Q(s2) = (kg_m / a^2) phi(s2 / a^2), phi(x) = sum_j d_j (x / X)^j: in powers of s2.
        let s2_lim = s_lim * s_lim;
        let mut q = [0.0; POLY_MAX];
        let mut scale = kg_m / (a * a);
        for j in 0..n {
            q[j] = d[j] * scale;
            scale /= s2_lim;
        }
        SpringPoly { s2_lim, n, q }
    }

    /// Q(s2) by Estrin's scheme (short dependency chains).
    #[inline(always)]
    fn eval(&self, x: f64) -> f64 {
        let q = &self.q;
        let x2 = x * x;
        let x4 = x2 * x2;
        let p = |i: usize| q[i] + q[i + 1] * x;
        let lo = (p(0) + p(2) * x2) + (p(4) + p(6) * x2) * x4;
        match self.n {
            8 => lo,
            12 => lo + ((p(8) + p(10) * x2) * x4) * x4,
            _ => lo + ((p(8) + p(10) * x2) + (p(12) + p(14) * x2) * x4) * (x4 * x4),
        }
    }
}

impl Model {
    pub fn new(iso: &Isolator) -> Result<Self> {
        iso.validate()?;
        let bistable = iso.is_bistable();
        let d = if bistable && iso.has_friction() {
            f64::NAN
        } else {
            slip_deflection(iso)?
        };
        let s_star = if bistable {
            // (s^2 + a^2)^(3/2) = kh L0 a^2 / (kv + kh).
            let r = (iso.kh * iso.l0 * iso.a * iso.a / (iso.kv + iso.kh)).cbrt();
            (r * r - iso.a * iso.a).max(0.0).sqrt()
        } else {
            f64::NAN
        };
        if !(d.is_nan() || d > 0.0) {
            return Err(QzsError::InvalidParameter {
                name: "slip_force",
                value: iso.slip_force,
                allowed: "a slip force whose slip deflection g^-1(slip_force) is > 0",
            });
        }
        let mut m = Model {
            iso: *iso,
            m: iso.m,
            inv_m: 1.0 / iso.m,
            c: iso.c(),
            sf: iso.slip_force,
            k0: iso.k0(),
            kg: iso.kg(),
            a: iso.a,
            a2: iso.a * iso.a,
            c_m: iso.c() / iso.m,
            k0_m: iso.k0() / iso.m,
            kg_m: iso.kg() / iso.m,
            sf_m: iso.slip_force / iso.m,
            d,
            s_star,
            e_slip_m: f64::INFINITY,
            poly: SpringPoly::DISABLED,
        };
        if m.has_friction() && d.is_finite() {
            // Stick keeps |s| <= d; the margin covers the stages of a step that crosses it.
            m.poly = SpringPoly::new(m.kg_m, iso.a, STICK_MARGIN * d);
        }
        if m.has_friction() {
            m.e_slip_m = m.energy(d) / iso.m;
        }
        Ok(m)
    }

    #[inline]
    pub fn has_friction(&self) -> bool {
        self.sf.is_finite()
    }

    #[inline]
    pub fn bistable(&self) -> bool {
        self.s_star.is_finite()
    }

    /// Spring force g(s) = s (k0 + (kh L0/a) s^2 / (r (r + a))), r = sqrt(s^2 + a^2): one square
    /// root and one division, exact in relative terms at small s even at exact QZS.
    #[inline]
    pub fn g(&self, s: f64) -> f64 {
        let s2 = s * s;
        let r = (s2 + self.a2).sqrt();
        s * (self.k0 + self.kg * s2 / (r * (r + self.a)))
    }

    /// Stored spring energy G(s) = int_0^s g = (s^2/2) (k0 + (kh L0/a) s^2 / (r + a)^2).
    #[inline]
    pub fn energy(&self, s: f64) -> f64 {
        let s2 = s * s;
        let r = (s2 + self.a2).sqrt();
        let rpa = r + self.a;
        0.5 * s2 * (self.k0 + self.kg * s2 / (rpa * rpa))
    }

    /// Range (min, max) of g over [lo, hi]: end points plus the interior extrema +-s* of a
    /// bistable spring.
    pub fn g_range(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (ga, gb) = (self.g(lo), self.g(hi));
        let (mut mn, mut mx) = (ga.min(gb), ga.max(gb));
        if self.bistable() {
            for s in [-self.s_star, self.s_star] {
                if s > lo && s < hi {
                    let gs = self.g(s);
                    mn = mn.min(gs);
                    mx = mx.max(gs);
                }
            }
        }
        (mn, mx)
    }

    /// Element force in a mode: stick g(u - w); slip +-slip_force.
    #[inline]
    pub fn force(&self, mode: Mode, u: f64, w: f64) -> f64 {
        match mode {
            Mode::Stick => self.g(u - w),
            Mode::SlipPos => self.sf,
            Mode::SlipNeg => -self.sf,
        }
    }

    /// u'' in `mode` at (u, u' = v) with slip w and base acceleration `base`: the right-hand
    /// side of every integration stage. Arranged for latency, since one run's stages form a
    /// dependency chain through it: 1/m is folded into the constants, the viscous and base
    /// terms are formed while the spring force is still being computed, and the spring force
    /// enters last, g(s)/m = s k0/m + (kg/m) s^3 / (r (r + a)) (the form of [`Model::g`]).
    #[inline(always)]
    pub fn stage_accel(&self, mode: Mode, u: f64, w: f64, v: f64, base: f64) -> f64 {
        let lin = -base - self.c_m * v;
        match mode {
            Mode::Stick => lin - self.g_over_m(u - w),
            m => lin - m.sign() * self.sf_m,
        }
    }

    /// g(s) / m, as used by [`Model::stage_accel`]: inside the stick range |s| <= 1.05 d
    /// (monotone spring with friction, d < a) by the odd polynomial s k0/m + s^3 Q(s^2)
    /// (within a few ulps of the closed form, see [`SpringPoly`]), elsewhere by
    /// [`Model::g_over_m_closed`].
    #[inline(always)]
    pub fn g_over_m(&self, s: f64) -> f64 {
        let s2 = s * s;
        if s2 <= self.poly.s2_lim {
            s * self.k0_m + (s * s2) * self.poly.eval(s2)
        } else {
            self.g_over_m_closed(s)
        }
    }

    /// g(s) / m by the closed form s k0/m + (kg/m) s^3 / (r (r + a)), r = sqrt(s^2 + a^2).
    #[inline(always)]
    pub fn g_over_m_closed(&self, s: f64) -> f64 {
        let s2 = s * s;
        let r = (s2 + self.a2).sqrt();
        s * self.k0_m + (self.kg_m * s * s2) / (r * (r + self.a))
    }

    /// Upper end of the range of |s| where [`Model::g_over_m`] uses the polynomial [m]
    /// (NaN when it does not).
    pub fn poly_range(&self) -> f64 {
        if self.poly.s2_lim > 0.0 {
            self.poly.s2_lim.sqrt()
        } else {
            f64::NAN
        }
    }

    /// c / m [1/s].
    #[inline(always)]
    pub fn c_m(&self) -> f64 {
        self.c_m
    }

    /// Slip force / m with the sign of a slip mode (+-slip_force/m; NaN for stick).
    #[inline(always)]
    pub fn slip_accel(&self, mode: Mode) -> f64 {
        mode.sign() * self.sf_m
    }

    /// u'' for a given element force and base acceleration.
    #[inline]
    pub fn accel(&self, v: f64, force: f64, base_acc: f64) -> f64 {
        -base_acc - (self.c * v + force) * self.inv_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g_and_energy_match_the_isolator_and_a_quadrature() {
        let iso = Isolator {
            kv: 1.1e4,
            ..Isolator::paper()
        };
        let m = Model::new(&iso).unwrap();
        for &s in &[-0.3, -0.01, 1e-6, 0.05, 0.2] {
            assert!((m.g(s) - iso.spring_force(s)).abs() <= 1e-14 * iso.spring_force(s).abs());
            // Simpson with 2000 panels: error ~ (s/2000)^4 g''''/180, negligible here.
            let n = 2000;
            let h = s / n as f64;
            let mut q = iso.spring_force(0.0) + iso.spring_force(s);
            for i in 1..n {
                q += if i % 2 == 1 { 4.0 } else { 2.0 } * iso.spring_force(i as f64 * h);
            }
            q *= h / 3.0;
            assert!(
                (m.energy(s) - q).abs() <= 1e-12 * q.abs(),
                "s={s} {} {q}",
                m.energy(s)
            );
        }
        // Bistable: g'(+-s*) = 0.
        let b = Model::new(&Isolator {
            l0: 0.2,
            slip_force: f64::INFINITY,
            ..Isolator::paper()
        })
        .unwrap();
        assert!(b.iso.stiffness(b.s_star).abs() < 1e-9 * b.iso.kv);
        let (mn, mx) = b.g_range(-0.1, 0.1);
        assert!(mx >= b.g(-b.s_star) && mn <= b.g(b.s_star));
    }

    /// Double-double product (a + al) * b.
    fn dd_mul(a: f64, al: f64, b: f64) -> (f64, f64) {
        let p = a * b;
        (p, a.mul_add(b, -p) + al * b)
    }

    /// g(s)/m = s k0/m + (kg/m) (s^3/a^2) phi(s^2/a^2) in double-double arithmetic (to ~1e-30
    /// relative; phi by `phi_dd`, the argument's rounding, ~1e-17 relative, changes phi by
    /// less than 1e-18 relative): an independent reference for both forms of `g_over_m`.
    fn g_over_m_dd(m: &Model, s: f64) -> f64 {
        let a = m.a;
        let (a2, a2l) = dd_mul(a, 0.0, a);
        let (s2, s2l) = dd_mul(s, 0.0, s);
        let (ph, pl) = phi_dd(s2 / a2);
        let (s3, s3l) = dd_mul(s2, s2l, s);
        // (s^3 / a^2): q = s3 / a2, corrected once.
        let q = s3 / a2;
        let ql = ((-q).mul_add(a2, s3) + s3l - q * a2l) / a2;
        let (t, tl) = dd_mul(q, ql, m.kg_m);
        let (u, ul) = (t * ph, t.mul_add(ph, -(t * ph)) + tl * ph + t * pl);
        let (v, vl) = dd_mul(s, 0.0, m.k0_m);
        let hi = u + v;
        let bv = hi - u;
        let err = (u - (hi - bv)) + (v - bv);
        hi + (err + ul + vl)
    }

    /// Max |g_over_m - reference| in units of eps |reference| over n points of [-lim, lim]
    /// (both ends included) and the range ends +-d themselves, for the polynomial
    /// (`g_over_m`) and for the closed form.
    fn max_ulps(m: &Model, lim: f64, n: usize) -> (f64, f64, f64) {
        let (mut worst, mut poly_ref, mut closed_ref): (f64, f64, f64) = (0.0, 0.0, 0.0);
        let mut check = |s: f64| {
            let (p, c, r) = (m.g_over_m(s), m.g_over_m_closed(s), g_over_m_dd(m, s));
            if c != 0.0 {
                worst = worst.max((p - c).abs() / (f64::EPSILON * c.abs()));
                poly_ref = poly_ref.max((p - r).abs() / (f64::EPSILON * r.abs()));
                closed_ref = closed_ref.max((c - r).abs() / (f64::EPSILON * r.abs()));
            } else {
                assert_eq!(p, 0.0);
            }
        };
        for i in 0..=n {
            check(-lim + 2.0 * lim * i as f64 / n as f64);
        }
        for s in [m.d, -m.d, lim, -lim, 1e-300, -1e-12, 1e-6 * m.d] {
            check(s);
        }
        (worst, poly_ref, closed_ref)
    }

    #[test]
    fn stick_range_polynomial_matches_the_closed_form_to_a_few_ulps() {
        // The stage force inside |s| <= 1.05 d comes from the polynomial; it must agree with
        // the closed form everywhere there to the closed form's own rounding level (a few
        // ulps: sqrt, division and three roundings each side). Measured max: see the assert
        // message; bound 4 ulps.
        let cases = [
            Isolator::paper(),
            Isolator {
                kv: 2.2e4,
                ..Isolator::paper()
            },
            Isolator {
                slip_force: 40.0,
                ..Isolator::paper()
            },
            Isolator {
                slip_force: 0.1,
                ..Isolator::paper()
            },
            Isolator {
                kh: 0.0,
                ..Isolator::paper()
            },
            Isolator {
                m: 3.0,
                kv: 5e4,
                kh: 3e4,
                a: 0.05,
                l0: 0.1,
                slip_force: 25.0,
                zeta: 0.05,
            },
        ];
        for iso in cases {
            let m = Model::new(&iso).unwrap();
            let lim = m.poly_range();
            assert!(
                lim.is_finite() && (lim - 1.05 * m.d).abs() <= 1e-15 * m.d,
                "poly range {lim} for d = {} ({iso:?})",
                m.d
            );
            let (u, p, c) = max_ulps(&m, lim, 100_000);
            assert!(
                u <= 4.0 && p <= 3.0,
                "{u} ulps from the closed form, {p} (closed form: {c}) from the double-double \
                 reference ({iso:?}, d/a = {})",
                m.d / iso.a
            );
            // Just outside the range the closed form is used: bit-for-bit.
            for s in [lim * (1.0 + 1e-15), -lim * 1.2, 3.0 * iso.a] {
                assert_eq!(m.g_over_m(s), m.g_over_m_closed(s));
            }
            eprintln!(
                "d/a = {:.3}: {} coefficients, max {u:.2} ulps from the closed form; from the \
                 double-double reference: polynomial {p:.2}, closed form {c:.2}",
                m.d / iso.a,
                m.poly.n
            );
        }
        // Where no polynomial reaches the rounding level (d close to a), without friction and
        // for a bistable spring, the closed form is used everywhere.
        for iso in [
            Isolator {
                slip_force: 2000.0,
                ..Isolator::paper()
            },
            Isolator {
                slip_force: f64::INFINITY,
                ..Isolator::paper()
            },
            Isolator {
                l0: 0.2,
                slip_force: f64::INFINITY,
                ..Isolator::paper()
            },
        ] {
            let m = Model::new(&iso).unwrap();
            assert!(m.poly_range().is_nan(), "{iso:?}: {}", m.poly_range());
            for i in 0..=1000 {
                let s = -0.3 + 0.6 * i as f64 / 1000.0;
                assert_eq!(m.g_over_m(s), m.g_over_m_closed(s));
            }
        }
    }
}
