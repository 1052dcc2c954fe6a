//! PI step-size controller (Hairer, Norsett & Wanner, Solving ODEs I, sec. II.4; the DOPRI5
//! code): h_new = h * SAFETY * err^-(1/5 - 0.75 beta) * err_prev^beta, beta = 0.04, with the
//! factor limited to [MIN_FACTOR, MAX_FACTOR] and no increase right after a rejection.

use super::tableau::{ERROR_ORDER, MAX_FACTOR, MIN_FACTOR, SAFETY};

pub const BETA: f64 = 0.04;

/// log2 x for normal positive x, to ~1.5e-4 absolute, without a division: exponent from the
/// bits, mantissa 1 + m in [1, 2) through a quartic least-squares fit of log2(1 + m) that is
/// exact at both ends (so the result is continuous across powers of two). The step-size factor needs no
/// more (it is multiplied by a safety factor 0.9 anyway), and this sits on the critical path
/// from one step to the next.
#[inline]
pub fn fast_log2(x: f64) -> f64 {
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000) - 1.0;
    let p = m
        * (1.438_073_245_399_825_5
            + m * (-0.674_766_662_634_890_3
                + m * (0.317_000_721_093_762_26 - m * 0.080_307_303_858_697_44)));
    e as f64 + p
}

/// 2^x for |x| < 1000, to ~1.5e-4 relative: 2^k by the bits, 2^f (f in [0, 1)) by a cubic
/// least-squares fit exact at both ends.
#[inline]
pub fn fast_exp2(x: f64) -> f64 {
    let x = x.clamp(-1000.0, 1000.0);
    let k = if x >= 0.0 { x as i64 } else { x as i64 - 1 };
    let f = x - k as f64;
    let p = 1.0
        + f * (0.695_928_470_363_485_9
            + f * (0.224_946_311_090_293_14 + f * 0.079_125_218_546_220_93));
    p * f64::from_bits(((k + 1023) as u64) << 52)
}

/// Spectral radius of the Jacobian [[0, 1], [-k/m, -c/m]] of m u'' + c u' + k u bounded from
/// above: rho = c/(2m) + sqrt(c^2/(4m^2) + |k|/m) >= |lambda| for both eigenvalues
/// lambda = -c/(2m) +- sqrt(c^2/(4m^2) - k/m) (equal to max |lambda| when k <= 0 or c = 0, at
/// most max |lambda| + c/m otherwise). `c_2m` = c/(2m), `k_m` = |k|/m [1/s, 1/s^2].
#[inline]
pub fn spectral_radius(c_2m: f64, k_m: f64) -> f64 {
    // No mul_add: without a target FMA it is a library call, on the path of every step.
    c_2m + (c_2m * c_2m + k_m.abs()).sqrt()
}

/// Whether h rho <= radius for rho = [`spectral_radius`](c_2m, k_m), without its square root:
/// h sqrt(c_2m^2 + k_m) <= radius - h c_2m, squared (both sides >= 0).
#[inline]
pub fn within_radius(h: f64, c_2m: f64, k_m: f64, radius: f64) -> bool {
    let x = radius - h * c_2m;
    x >= 0.0 && h * h * (c_2m * c_2m + k_m.abs()) <= x * x
}

/// The step h limited to h rho <= radius (rho = [`spectral_radius`](c_2m, k_m) of the local
/// Jacobian; `radius` the method's trusted |h lambda|, e.g. [`super::dop853::DENSE_RADIUS`]).
/// The square root and division only when the cap bites.
#[inline]
pub fn stability_cap(h: f64, c_2m: f64, k_m: f64, radius: f64) -> f64 {
    if within_radius(h, c_2m, k_m, radius) {
        h
    } else {
        radius / spectral_radius(c_2m, k_m)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiController {
    /// log2 of the previous error (floored at 1e-4).
    l2_err_prev: f64,
    last_rejected: bool,
}

impl Default for PiController {
    fn default() -> Self {
        PiController {
            l2_err_prev: -13.287_712_379_549_45, // log2 1e-4
            last_rejected: false,
        }
    }
}

impl PiController {
    /// Next step after an accepted step of size h with scaled error err <= 1.
    #[inline]
    pub fn accept(&mut self, h: f64, err: f64) -> f64 {
        let alpha = 1.0 / ERROR_ORDER - 0.75 * BETA;
        // One log2 and one exp2 per step: log2(err) is reused as log2(err_prev) next step.
        let l2_e = fast_log2(err.max(1e-10));
        let mut fac = SAFETY * fast_exp2(BETA * self.l2_err_prev - alpha * l2_e);
        fac = fac.clamp(MIN_FACTOR, MAX_FACTOR);
        if self.last_rejected {
            fac = fac.min(1.0);
        }
        self.l2_err_prev = l2_e.max(-13.287_712_379_549_45);
        self.last_rejected = false;
        h * fac
    }

    /// An accepted step whose proposal the caller keeps (no growth after a rejection either).
    pub fn accepted_unchanged(&mut self) {
        self.last_rejected = false;
    }

    pub fn rejected(&mut self) {
        self.last_rejected = true;
    }

    /// Forget the history (after an event restart or a change of the excitation).
    pub fn reset(&mut self) {
        *self = PiController::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_log2_exp2_are_accurate_enough() {
        let mut x = 1e-10;
        while x < 1e3 {
            assert!(
                (fast_log2(x) - x.log2()).abs() < 2e-4,
                "{x} {}",
                fast_log2(x) - x.log2()
            );
            x *= 1.0137;
        }
        for i in -2000..=2000 {
            let y = i as f64 * 0.01731;
            assert!((fast_exp2(y) / y.exp2() - 1.0).abs() < 2e-4, "{y}");
        }
    }

    #[test]
    fn spectral_radius_bounds_the_eigenvalues() {
        // Against the eigenvalues of [[0, 1], [-k/m, -c/m]] from the characteristic polynomial
        // lambda^2 + (c/m) lambda + k/m = 0: rho >= max|lambda|, with equality (to rounding)
        // when k <= 0 or c = 0, and rho <= max|lambda| + c/m otherwise.
        for &(c_m, k_m) in &[
            (0.0f64, 1.0f64),
            (0.0, 100.0),
            (1.0, 100.0),
            (30.0, 100.0),
            (0.5, -50.0),
            (2.0, 0.0),
            (5.0, 1e6),
        ] {
            let disc = 0.25 * c_m * c_m - k_m;
            let lam = if disc >= 0.0 {
                (0.5 * c_m + disc.sqrt()).max((0.5 * c_m - disc.sqrt()).abs())
            } else {
                // |lambda|^2 = (c/2m)^2 + (k/m - (c/2m)^2) = k/m.
                k_m.sqrt()
            };
            let rho = spectral_radius(0.5 * c_m, k_m.abs());
            assert!(rho >= lam * (1.0 - 1e-15), "{c_m} {k_m}: {rho} < {lam}");
            if k_m <= 0.0 || c_m == 0.0 {
                assert!((rho - lam).abs() <= 1e-14 * lam.max(1.0), "{c_m} {k_m}");
            } else {
                assert!(rho <= lam + c_m + 1e-14 * lam, "{c_m} {k_m}");
                assert!(rho > lam * (1.0 + 1e-3), "{c_m} {k_m}");
            }
        }
        // The square-root-free test agrees with h rho <= radius (off the boundary by 1e-12).
        for &(c_2m, k_m) in &[(0.0, 100.0), (0.5, 100.0), (15.0, 100.0), (0.25, -50.0)] {
            let rho = spectral_radius(c_2m, k_m);
            for i in 1..400 {
                let h = i as f64 * 1e-3;
                if (h * rho / 2.9 - 1.0).abs() > 1e-12 {
                    assert_eq!(within_radius(h, c_2m, k_m, 2.9), h * rho <= 2.9, "{h}");
                }
                let hc = stability_cap(h, c_2m, k_m, 2.9);
                assert!(hc <= h && hc * rho <= 2.9 * (1.0 + 1e-15), "{h} {hc}");
            }
        }
        assert_eq!(stability_cap(0.1, 0.0, 100.0, 2.9), 0.1);
        assert_eq!(stability_cap(1.0, 0.0, 100.0, 2.9), 0.29);
    }

    #[test]
    fn grows_on_small_error_and_never_after_rejection() {
        let mut c = PiController::default();
        assert!(c.accept(1.0, 1e-12) <= MAX_FACTOR);
        assert!(c.accept(1.0, 1.0) < 1.0);
        c.rejected();
        assert!(c.accept(1.0, 1e-6) <= 1.0);
        // The driver's shortcut: err <= 0.06 gives a factor >= 1 for any memory >= 1e-4.
        for prev in [1e-4, 1e-2, 0.5, 1.0] {
            let mut c = PiController::default();
            c.accept(1.0, prev);
            assert!(c.accept(1.0, 0.06) >= 1.0, "{prev}");
        }
    }
}
