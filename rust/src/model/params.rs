//! Isolator parameters (Table 1 of the paper) and the QZS spring force `g(s)` and stiffness.

use crate::error::{check, non_negative, positive, Result};

/// Parameters of the QZS dry-friction isolator, SI units.
///
/// * `m` mass [kg], `kv` vertical spring stiffness [N/m], `kh` horizontal (pre-compressed)
///   spring stiffness [N/m], `a` horizontal spring length at equilibrium [m], `l0` its free
///   length [m], `slip_force` slip force muN of the friction contact [N] (`f64::INFINITY`: no
///   friction), `zeta` viscous damping ratio c / (2 sqrt(kv m)) [-].
/// * `static_load` L [N]: the static force the contact carries at rest (the design payload's
///   weight through the spring's preload; 0 = the paper's model). The contact sticks while
///   `L - slip_force <= g(s) <= L + slip_force`.
/// * `payload_mismatch` dW [N]: actual payload weight minus the design weight; it acts as the
///   constant force `-dW` on the mass in relative coordinates, so the rest point is
///   `g(s_rest) = -dW`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Isolator {
    pub m: f64,
    pub kv: f64,
    pub kh: f64,
    pub a: f64,
    pub l0: f64,
    pub slip_force: f64,
    pub zeta: f64,
    pub static_load: f64,
    pub payload_mismatch: f64,
}

/// Smallest slip force accepted [N] (exclusive): below it the slip deflection is a few ulps
/// of any motion, so a run can only end in a Zeno cascade of rounding-level stick/slip events.
pub const MIN_SLIP_FORCE: f64 = 1e-100;

impl Isolator {
    /// Validated constructor: the isolator carrying the static load `static_load` [N] through
    /// the contact, with a payload `payload_mismatch` [N] heavier than the design (both 0 for
    /// the paper's model).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        m: f64,
        kv: f64,
        kh: f64,
        a: f64,
        l0: f64,
        slip_force: f64,
        zeta: f64,
        static_load: f64,
        payload_mismatch: f64,
    ) -> Result<Self> {
        let iso = Isolator {
            m,
            kv,
            kh,
            a,
            l0,
            slip_force,
            zeta,
            static_load,
            payload_mismatch,
        };
        iso.validate()?;
        Ok(iso)
    }

    /// Slip thresholds of the contact in force, (L - slip_force, L + slip_force) [N]: the
    /// contact sticks while the spring force lies between them.
    #[inline]
    pub fn force_thresholds(&self) -> (f64, f64) {
        (
            self.static_load - self.slip_force,
            self.static_load + self.slip_force,
        )
    }

    /// True when the contact thresholds are the paper's symmetric +-slip_force (no static load).
    #[inline]
    pub fn is_symmetric(&self) -> bool {
        self.static_load == 0.0
    }

    /// Table 1 of the paper: m = 1 kg, kv = kh = 2e4 N/m, a = 0.08 m, L0 = 0.16 m, slip force
    /// 10 N, zeta = 0.015 (exact QZS: kv + kh (1 - L0/a) = 0).
    pub fn paper() -> Self {
        Isolator {
            m: 1.0,
            kv: 2e4,
            kh: 2e4,
            a: 0.08,
            l0: 0.16,
            slip_force: 10.0,
            zeta: 0.015,
            static_load: 0.0,
            payload_mismatch: 0.0,
        }
    }

    /// The same isolator without friction (an infinite slip force).
    pub fn frictionless(&self) -> Isolator {
        Isolator {
            slip_force: f64::INFINITY,
            ..*self
        }
    }

    /// Checks every parameter; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        let fin = |v: f64| v.is_finite();
        positive("m", self.m, "0 < m < inf [kg]")?;
        positive("kv", self.kv, "0 < kv < inf [N/m]")?;
        non_negative("kh", self.kh, "0 <= kh < inf [N/m]")?;
        positive("a", self.a, "0 < a < inf [m]")?;
        non_negative("L0", self.l0, "0 <= L0 < inf [m]")?;
        check(
            "slip_force",
            self.slip_force,
            !self.slip_force.is_nan() && self.slip_force > MIN_SLIP_FORCE,
            "1e-100 < slip_force <= inf [N] (inf: no friction; smaller slip forces, subnormal \
             ones included, can only end in a Zeno cascade of stick/slip events)",
        )?;
        non_negative("zeta", self.zeta, "0 <= zeta < inf [-]")?;
        non_negative(
            "static_load",
            self.static_load,
            "0 <= static_load < inf [N]",
        )?;
        check(
            "payload_mismatch",
            self.payload_mismatch,
            fin(self.payload_mismatch),
            "-inf < payload_mismatch < inf [N]",
        )?;
        Ok(())
    }

    /// Viscous damping coefficient c = 2 zeta sqrt(kv m) [N s/m].
    pub fn c(&self) -> f64 {
        2.0 * self.zeta * (self.kv * self.m).sqrt()
    }

    /// omega_n = sqrt(kv/m) [rad/s] (the paper's normalisation, eq 39).
    pub fn omega_n(&self) -> f64 {
        (self.kv / self.m).sqrt()
    }

    /// Stiffness at the origin k0 = kv + kh (1 - L0/a) [N/m]; zero at exact QZS, negative for a
    /// bistable geometry.
    ///
    /// Near QZS this is a difference of nearly equal numbers, so it is evaluated in double-double
    /// arithmetic (error-free transformations with FMA): correctly rounded up to a few ulp of k0
    /// itself rather than of kv, so that g and d keep full relative accuracy close to QZS too.
    #[inline]
    pub fn k0(&self) -> f64 {
        let (kv, kh, a, l0) = (self.kv, self.kh, self.a, self.l0);
        // L0/a = q + ql exactly to double-double.
        let q = l0 / a;
        let ql = (-q).mul_add(a, l0) / a;
        // kh * (q + ql) = p + pl
        let p = kh * q;
        let pl = kh.mul_add(q, -p) + kh * ql;
        // (kv + kh) = s + sl (two-sum)
        let s = kv + kh;
        let bb = s - kv;
        let sl = (kv - (s - bb)) + (kh - bb);
        // (s - p) two-sum, then add the low parts.
        let t = s - p;
        let bb = t - s;
        let tl = (s - (t - bb)) + (-p - bb);
        t + (tl + sl - pl)
    }

    /// kh L0 / a [N/m]: the scale of the geometric (horizontal-spring) part of the stiffness.
    #[inline]
    pub fn kg(&self) -> f64 {
        self.kh * self.l0 / self.a
    }

    /// Stiffness at the origin below which the geometry counts as bistable: -64 eps (kv + kh).
    /// A user who sets L0 = a (1 + kv/kh) gets k0 of a few ulp of kv + kh, of either sign; such
    /// a spring is QZS for every purpose (its negative-stiffness region, if any, is narrower than
    /// 1e-6 a and its force there below 1e-20 (kv + kh) a), so it is not refused.
    pub fn bistable_tolerance(&self) -> f64 {
        64.0 * f64::EPSILON * (self.kv + self.kh)
    }

    /// True when the spring force is not monotone (negative stiffness at the origin beyond
    /// rounding, see [`Isolator::bistable_tolerance`]).
    pub fn is_bistable(&self) -> bool {
        self.k0() < -self.bistable_tolerance()
    }

    /// True when the friction contact can slip (finite slip force).
    pub fn has_friction(&self) -> bool {
        self.slip_force.is_finite()
    }

    /// QZS spring force g(s) = (kv + kh (1 - L0/sqrt(s^2 + a^2))) s [N].
    ///
    /// Written as `s (k0 + (kh L0/a) s^2 / (r (r + a)))`, r = sqrt(s^2 + a^2), which is exact in
    /// relative terms for small `s` even at exact QZS (k0 = 0), where the textbook form cancels.
    #[inline]
    pub fn spring_force(&self, s: f64) -> f64 {
        let a = self.a;
        let r = s.mul_add(s, a * a).sqrt();
        s * (self.k0() + self.kg() * s * s / (r * (r + a)))
    }

    /// Tangent stiffness k(s) = dg/ds = kv + kh (1 - L0 a^2 / (s^2 + a^2)^(3/2)) [N/m]
    /// (eq 6 of the paper has the exponent 3/4 by a typo; errata item 2 of the docs).
    ///
    /// Written as `k0 + (kh L0/a) s^2 (r^2 + r a + a^2) / ((r + a) r^3)`, exact for small `s`.
    #[inline]
    pub fn stiffness(&self, s: f64) -> f64 {
        let a = self.a;
        let r = s.mul_add(s, a * a).sqrt();
        let s2 = s * s;
        self.k0() + self.kg() * s2 * (r * r + r * a + a * a) / ((r + a) * r * r * r)
    }

    /// Force and stiffness together (shares the square root).
    #[inline]
    pub fn force_and_stiffness(&self, s: f64) -> (f64, f64) {
        let a = self.a;
        let s2 = s * s;
        let r = s2.mul_add(1.0, a * a).sqrt();
        let k0 = self.k0();
        let kg = self.kg();
        // t = s^2 / (r (r + a)) = 1 - a/r; (r^2 + r a + a^2)/r^2 = 1 + (a/r)(1 + a/r).
        let t = s2 / (r * (r + a));
        let ar = 1.0 - t;
        let g = s * kg.mul_add(t, k0);
        let k = (kg * t).mul_add(ar.mul_add(ar, 1.0 + ar), k0);
        (g, k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::QzsError;

    #[test]
    fn validation_names_the_parameter() {
        let e = Isolator::new(0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0).unwrap_err();
        assert!(e.to_string().starts_with("m = 0 is invalid"), "{e}");
        let e = Isolator::new(1.0, 1.0, 1.0, 1.0, 1.0, f64::NAN, 0.0, 0.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("slip_force"), "{e}");
        assert!(Isolator::new(1.0, 1.0, 0.0, 1.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0).is_ok());
    }

    #[test]
    fn spring_matches_textbook_form_and_is_odd() {
        let iso = Isolator {
            kv: 1.3e4,
            ..Isolator::paper()
        };
        for &s in &[1e-3, 0.02, 0.08, 0.5, 3.0] {
            let naive = (iso.kv + iso.kh * (1.0 - iso.l0 / (s * s + iso.a * iso.a).sqrt())) * s;
            assert!((iso.spring_force(s) - naive).abs() <= 1e-13 * naive.abs());
            assert_eq!(iso.spring_force(-s), -iso.spring_force(s));
            let kn = iso.kv
                + iso.kh * (1.0 - iso.l0 * iso.a * iso.a / (s * s + iso.a * iso.a).powf(1.5));
            assert!((iso.stiffness(s) - kn).abs() <= 1e-12 * kn.abs().max(1.0));
        }
    }

    #[test]
    fn tiny_slip_forces_are_refused() {
        // <= 1e-100 N (subnormal included) only ends in a Zeno cascade: refused, naming
        // slip_force; just above it and inf (no friction) are accepted.
        for sf in [1e-100, 1e-200, 2.2e-308, 5e-324, 0.0, -1.0, f64::NAN] {
            let iso = crate::testing::paper_with_slip(sf);
            match iso.validate() {
                Err(QzsError::InvalidParameter { name, allowed, .. }) => {
                    assert_eq!(name, "slip_force");
                    assert!(
                        allowed.starts_with("1e-100 < slip_force <= inf"),
                        "{allowed}"
                    );
                }
                other => panic!("{sf:e}: {other:?}"),
            }
        }
        for sf in [1.0000000000000001e-100, 1e-99, 1e-9, 10.0, f64::INFINITY] {
            let iso = crate::testing::paper_with_slip(sf);
            assert!(iso.validate().is_ok(), "{sf:e}");
        }
    }

    #[test]
    fn k0_is_accurate_near_qzs() {
        // kv = 1, kh = 1, L0/a = 2 - 2^-40: k0 = 2^-40 exactly representable, naive form gives
        // kv + kh*(1 - L0/a) = 1 + (1 - (2 - 2^-40)) = 2^-40 only if 1 - L0/a is exact (it is
        // here), so use a case where L0/a rounds: a = 3, L0 = 3 * (2 - 1e-9) (rounded).
        let a = 3.0;
        let l0 = 3.0 * (2.0 - 1e-9);
        let iso = Isolator {
            kv: 1.0,
            kh: 1.0,
            a,
            l0,
            ..Isolator::paper()
        };
        // Exact k0 of the given doubles: 2 - l0/a with l0/a evaluated exactly; l0 and a are
        // doubles, so 2 - l0/a = (2a - l0)/a with 2a - l0 exact (Sterbenz).
        let exact = (2.0 * a - l0) / a;
        assert!(
            (iso.k0() - exact).abs() <= 2.0 * f64::EPSILON * exact.abs(),
            "{} {}",
            iso.k0(),
            exact
        );
    }

    #[test]
    fn exact_qzs_small_s_keeps_all_digits() {
        // At k0 = 0, g(s) = (kh L0 / (2 a^3)) s^3 (1 - 3 s^2/(4 a^2) + ...): leading term exact.
        let iso = Isolator::paper();
        assert_eq!(iso.k0(), 0.0);
        let s: f64 = 1e-7;
        let eps = (s / iso.a).powi(2);
        let lead = iso.kh * iso.l0 / (2.0 * iso.a.powi(3)) * s.powi(3) * (1.0 - 0.75 * eps);
        let g = iso.spring_force(s);
        // Next term of the expansion is O(eps^2) = 2.4e-24: the two agree to rounding.
        assert!((g / lead - 1.0).abs() < 1e-15, "{}", g / lead - 1.0);
        let klead = 3.0 * iso.kh * iso.l0 / (2.0 * iso.a.powi(3)) * s * s;
        // k = klead (1 + O(eps)), eps = 1.6e-12.
        assert!((iso.stiffness(s) / klead - 1.0).abs() < 1e-11);
    }
}
