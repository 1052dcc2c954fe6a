//! PI step-size controller (Hairer, Norsett & Wanner, Solving ODEs I, sec. II.4; the DOPRI5
//! code): h_new = h * SAFETY * err^-(1/5 - 0.75 beta) * err_prev^beta, beta = 0.04, with the
//! factor limited to [MIN_FACTOR, MAX_FACTOR] and no increase right after a rejection.

use super::tableau::{ERROR_ORDER, MAX_FACTOR, MIN_FACTOR, SAFETY};

pub const BETA: f64 = 0.04;

/// ln x for normal positive x, to ~2e-6 absolute: exponent from the bits, mantissa m in
/// [sqrt(1/2), sqrt(2)) through ln m = 2 atanh((m - 1)/(m + 1)) (odd series to t^5, |t| < 0.172).
/// The controller needs only a few digits; libm's ln and exp were 13 % of a step.
#[inline]
pub fn fast_ln(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let series = t * (2.0 + t2 * (2.0 / 3.0 + t2 * 0.4));
    e as f64 * std::f64::consts::LN_2 + series
}

/// exp x for |x| < 700, to ~3e-6 relative: 2^k by the bits, e^r with |r| <= ln2/2 by a
/// degree-5 Taylor polynomial. (A step-size factor needs no more.)
#[inline]
pub fn fast_exp(x: f64) -> f64 {
    let x = x.clamp(-700.0, 700.0);
    // Round to nearest by truncation of x log2(e) +- 1/2 (no libm call on baseline x86-64).
    let y = x * std::f64::consts::LOG2_E;
    let k = (y + 0.5f64.copysign(y)) as i64 as f64;
    let r = x - k * std::f64::consts::LN_2;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0)))));
    p * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiController {
    /// ln of the previous error (floored at 1e-4).
    ln_err_prev: f64,
    last_rejected: bool,
}

impl Default for PiController {
    fn default() -> Self {
        PiController {
            ln_err_prev: -9.210_340_371_976_184, // ln 1e-4
            last_rejected: false,
        }
    }
}

impl PiController {
    /// Next step after an accepted step of size h with scaled error err <= 1.
    #[inline]
    pub fn accept(&mut self, h: f64, err: f64) -> f64 {
        let alpha = 1.0 / ERROR_ORDER - 0.75 * BETA;
        // One ln and one exp per step: ln(err) is reused as ln(err_prev) by the next step.
        let ln_e = fast_ln(err.max(1e-10));
        let mut fac = SAFETY * fast_exp(BETA * self.ln_err_prev - alpha * ln_e);
        fac = fac.clamp(MIN_FACTOR, MAX_FACTOR);
        if self.last_rejected {
            fac = fac.min(1.0);
        }
        self.ln_err_prev = ln_e.max(-9.210_340_371_976_184);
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
    fn fast_ln_exp_are_accurate_enough() {
        let mut x = 1e-10;
        while x < 1e3 {
            assert!((fast_ln(x) - x.ln()).abs() < 4e-6, "{x}");
            x *= 1.37;
        }
        for i in -200..=200 {
            let y = i as f64 * 0.173;
            assert!((fast_exp(y) / y.exp() - 1.0).abs() < 4e-6, "{y}");
        }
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
