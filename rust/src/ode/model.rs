//! The stick-slip oscillator in relative coordinates: m u'' + c u' + F = -m z'' - dW.
//!
//! With a static load L through the contact (`Isolator::static_load`) the contact sticks while
//! `L - slip_force <= g(u - w) <= L + slip_force` and slips at those force levels; dW is the
//! payload mismatch (`Isolator::payload_mismatch`). L = 0 and dW = 0 are the paper's model,
//! evaluated with the same floating-point operations as before they existed (the threshold
//! levels are then exactly +-slip_force, and the dW terms subtract an exact zero).

use crate::error::{invalid, Result};
use crate::model::element::{slip_deflection, slip_thresholds};
use crate::model::params::Isolator;

/// Contact mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// w constant, F = g(u - w).
    #[default]
    Stick,
    /// F = static_load + slip_force, w' = u' > 0, spring deflection frozen.
    SlipPos,
    /// F = static_load - slip_force, w' = u' < 0, spring deflection frozen.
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
    /// The constants of the stage right-hand side (c/m, k0/m, (kh L0/a)/m, dW/m, a, a^2).
    stage: Stage,
    /// slip_force/m.
    sf_m: f64,
    /// Slip deflection d = g^-1(slip_force) for a monotone spring (infinite without friction;
    /// NaN for a bistable spring with friction, where the threshold is located on g itself).
    pub d: f64,
    /// For a bistable spring: deflection s* > 0 where g' = 0 (g has a local max at -s* and a
    /// local min at +s*); NaN otherwise.
    pub s_star: f64,
    /// min(G(s_dn), G(s_up))/m: specific spring energy at the nearer slip threshold [J/kg]
    /// (G(d)/m without static load; infinite without friction, NaN for a bistable spring with
    /// friction).
    pub e_slip_m: f64,
    /// Slip force levels L + slip_force and L - slip_force [N] (exactly +-slip_force at L = 0).
    pub f_up: f64,
    pub f_dn: f64,
    /// Slip thresholds in spring stretch, g(s_up) = f_up, g(s_dn) = f_dn [m] (+-d at L = 0;
    /// NaN for a bistable spring with friction).
    pub s_up: f64,
    pub s_dn: f64,
    /// max(|f_up|, |f_dn|) [N]: the force scale of rounding tolerances (slip_force at L = 0).
    pub f_scale: f64,
    /// f_up/m, f_dn/m.
    f_up_m: f64,
    f_dn_m: f64,
    /// Payload mismatch dW [N].
    pub dw: f64,
}

/// The constants of the right-hand side of an integration stage.
#[derive(Debug, Clone, Copy)]
pub struct Stage {
    c_m: f64,
    k0_m: f64,
    kg_m: f64,
    dw_m: f64,
    a: f64,
    a2: f64,
}

impl Stage {
    /// u'' in `mode` at (u, u' = v) with slip w and base acceleration `base`; `sa` is
    /// [`Model::slip_accel`] of the mode. Arranged for latency, since one run's stages form a
    /// dependency chain through it: 1/m is folded into the constants, the viscous and base
    /// terms are formed while the spring force is still being computed, and the spring force
    /// enters last, g(s)/m = s k0/m + (kg/m) s^3 / (r (r + a)) (the form of [`Model::g`]).
    #[inline(always)]
    pub fn accel(&self, mode: Mode, sa: f64, u: f64, w: f64, v: f64, base: f64) -> f64 {
        match mode {
            Mode::Stick => self.stick_accel(u, w, v, base),
            _ => self.slip_accel(sa, v, base),
        }
    }

    /// [`Stage::accel`] in stick (the same operations), for a step whose mode is fixed.
    #[inline(always)]
    pub fn stick_accel(&self, u: f64, w: f64, v: f64, base: f64) -> f64 {
        let lin = -base - self.c_m * v - self.dw_m;
        lin - self.g_over_m(u - w)
    }

    /// [`Stage::accel`] in a slip mode whose [`Model::slip_accel`] is `sa`.
    #[inline(always)]
    pub fn slip_accel(&self, sa: f64, v: f64, base: f64) -> f64 {
        let lin = -base - self.c_m * v - self.dw_m;
        lin - sa
    }

    /// g(s) / m, as used by [`Stage::accel`].
    #[inline(always)]
    pub fn g_over_m(&self, s: f64) -> f64 {
        let s2 = s * s;
        let r = (s2 + self.a2).sqrt();
        s * self.k0_m + (self.kg_m * s * s2) / (r * (r + self.a))
    }

    /// dW / m [m/s^2].
    #[inline(always)]
    pub fn dw_m(&self) -> f64 {
        self.dw_m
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
            return invalid(
                "slip_force",
                iso.slip_force,
                "a slip force whose slip deflection g^-1(slip_force) is > 0",
            );
        }
        let (f_dn, f_up) = iso.force_thresholds();
        let (s_dn, s_up) = if d.is_nan() {
            (f64::NAN, f64::NAN)
        } else if iso.is_symmetric() {
            (-d, d)
        } else {
            slip_thresholds(iso)?
        };
        let mut m = Model {
            iso: *iso,
            m: iso.m,
            inv_m: 1.0 / iso.m,
            c: iso.c(),
            sf: iso.slip_force,
            k0: iso.k0(),
            kg: iso.kg(),
            stage: Stage {
                c_m: iso.c() / iso.m,
                k0_m: iso.k0() / iso.m,
                kg_m: iso.kg() / iso.m,
                dw_m: iso.payload_mismatch / iso.m,
                a: iso.a,
                a2: iso.a * iso.a,
            },
            sf_m: iso.slip_force / iso.m,
            d,
            s_star,
            e_slip_m: f64::INFINITY,
            f_up,
            f_dn,
            s_up,
            s_dn,
            f_scale: f_up.abs().max(f_dn.abs()),
            f_up_m: f_up / iso.m,
            f_dn_m: f_dn / iso.m,
            dw: iso.payload_mismatch,
        };
        if m.has_friction() {
            m.e_slip_m = if iso.is_symmetric() {
                m.energy(d) / iso.m
            } else {
                m.energy(s_up).min(m.energy(s_dn)) / iso.m
            };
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
        let r = (s2 + self.stage.a2).sqrt();
        s * (self.k0 + self.kg * s2 / (r * (r + self.stage.a)))
    }

    /// Stored spring energy G(s) = int_0^s g = (s^2/2) (k0 + (kh L0/a) s^2 / (r + a)^2).
    #[inline]
    pub fn energy(&self, s: f64) -> f64 {
        let s2 = s * s;
        let r = (s2 + self.stage.a2).sqrt();
        let rpa = r + self.stage.a;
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

    /// Slip force level on the side `sg` (> 0: f_up, else f_dn) [N].
    #[inline]
    pub fn slip_level(&self, sg: f64) -> f64 {
        if sg > 0.0 {
            self.f_up
        } else {
            self.f_dn
        }
    }

    /// Slip threshold in spring stretch on the side `sg` (> 0: s_up, else s_dn) [m].
    #[inline]
    pub fn threshold_s(&self, sg: f64) -> f64 {
        if sg > 0.0 {
            self.s_up
        } else {
            self.s_dn
        }
    }

    /// dW / m [m/s^2]: the constant acceleration of the payload mismatch.
    #[inline(always)]
    pub fn dw_m(&self) -> f64 {
        self.stage.dw_m
    }

    /// u'' in `mode` at (u, u' = v) with slip w and base acceleration `base`: the right-hand
    /// side of every integration stage ([`Stage::accel`]).
    #[inline(always)]
    pub fn stage_accel(&self, mode: Mode, u: f64, w: f64, v: f64, base: f64) -> f64 {
        self.stage.accel(mode, self.slip_accel(mode), u, w, v, base)
    }

    /// The constants of the stage right-hand side, small enough to be copied into a step's
    /// stage closures (the whole `Model` is not: its copy is a `memcpy` call per step).
    #[inline(always)]
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// c / m [1/s].
    #[inline(always)]
    pub fn c_m(&self) -> f64 {
        self.stage.c_m
    }

    /// Slip force level / m of a slip mode (f_up/m, f_dn/m; 0, or NaN without friction, for
    /// stick).
    #[inline(always)]
    pub fn slip_accel(&self, mode: Mode) -> f64 {
        match mode {
            Mode::SlipPos => self.f_up_m,
            Mode::SlipNeg => self.f_dn_m,
            Mode::Stick => 0.0 * self.sf_m,
        }
    }

    /// u'' for a given element force and base acceleration.
    #[inline]
    pub fn accel(&self, v: f64, force: f64, base_acc: f64) -> f64 {
        -base_acc - (self.c * v + force) * self.inv_m - self.stage.dw_m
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

    #[test]
    fn thresholds_without_static_load_are_the_symmetric_ones_bit_for_bit() {
        let m = Model::new(&Isolator::paper()).unwrap();
        assert_eq!(m.f_up.to_bits(), m.sf.to_bits());
        assert_eq!(m.f_dn.to_bits(), (-m.sf).to_bits());
        assert_eq!(m.s_up.to_bits(), m.d.to_bits());
        assert_eq!(m.s_dn.to_bits(), (-m.d).to_bits());
        assert_eq!(m.f_scale.to_bits(), m.sf.to_bits());
        assert_eq!(m.dw_m().to_bits(), 0.0f64.to_bits());
        for mode in [Mode::SlipPos, Mode::SlipNeg] {
            let old = mode.sign() * (m.sf / m.m);
            assert_eq!(m.slip_accel(mode).to_bits(), old.to_bits());
        }
    }

    #[test]
    fn static_load_shifts_the_thresholds() {
        let iso = Isolator {
            static_load: 9.81,
            payload_mismatch: 0.5,
            ..Isolator::paper()
        };
        let m = Model::new(&iso).unwrap();
        // Newton roots of g = L -+ muN: residual a few ulp of the force scale.
        assert!((m.g(m.s_up) - 19.81).abs() < 1e-13 * 20.0);
        assert!((m.g(m.s_dn) + 0.19).abs() < 1e-13 * 20.0);
        assert!(m.s_dn < 0.0 && m.s_dn > -m.s_up);
        assert_eq!(m.f_dn, 9.81 - 10.0);
        // u'' = -base - (c v + F + dW)/m
        let a = m.stage_accel(Mode::SlipPos, 0.0, 0.0, 0.0, 0.0);
        assert!((a + (19.81 + 0.5)).abs() < 1e-13);
        // energy bound uses the nearer threshold
        assert!((m.e_slip_m - m.energy(m.s_dn)).abs() <= 1e-15 * m.e_slip_m);
    }
}
