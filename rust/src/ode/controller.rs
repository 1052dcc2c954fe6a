//! PI step-size controller (Hairer, Norsett & Wanner, Solving ODEs I, sec. II.4; the DOPRI5
//! code): h_new = h * SAFETY * err^-(1/5 - 0.75 beta) * err_prev^beta, beta = 0.04, with the
//! factor limited to [MIN_FACTOR, MAX_FACTOR] and no increase right after a rejection.

use super::tableau::{ERROR_ORDER, MAX_FACTOR, MIN_FACTOR, SAFETY};

pub const BETA: f64 = 0.04;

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
        let ln_e = err.max(1e-10).ln();
        let mut fac = SAFETY * (BETA * self.ln_err_prev - alpha * ln_e).exp();
        fac = fac.clamp(MIN_FACTOR, MAX_FACTOR);
        if self.last_rejected {
            fac = fac.min(1.0);
        }
        self.ln_err_prev = ln_e.max(-9.210_340_371_976_184);
        self.last_rejected = false;
        h * fac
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
    fn grows_on_small_error_and_never_after_rejection() {
        let mut c = PiController::default();
        assert!(c.accept(1.0, 1e-12) <= MAX_FACTOR);
        assert!(c.accept(1.0, 1.0) < 1.0);
        c.rejected();
        assert!(c.accept(1.0, 1e-6) <= 1.0);
    }
}
