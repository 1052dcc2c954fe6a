//! All step-size control of the integrator. DOPRI5: the PI controller (Hairer, Norsett &
//! Wanner, Solving ODEs I, sec. II.4; the DOPRI5 code), h_new = h * SAFETY *
//! err^-(1/5 - 0.75 beta) * err_prev^beta, beta = 0.04, with the factor limited to
//! [MIN_FACTOR, MAX_FACTOR] and no increase right after a rejection; a rejected step shrinks by
//! SAFETY err^-1/5 (at least MIN_FACTOR). DOP853: the I controller of dop853.f
//! (SAFETY err^-1/8 within [1/3, 6], no growth after a rejection) and the stability cap
//! h rho <= [`dop853::DENSE_RADIUS`] that keeps its dense output trustworthy
//! ([`Dop853Controller`]). The starting step: [`initial_step`].

use super::dop853;
use super::dopri::State;
use super::model::{Mode, Model};
use super::tableau::{ERROR_ORDER, MAX_FACTOR, MIN_FACTOR, SAFETY};

pub const BETA: f64 = 0.04;

/// Error level below which the PI factor is certainly >= 1 (see [`PiController::next`]).
const PI_NO_SHRINK: f64 = 0.06;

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

/// Hairer-Norsett-Wanner / scipy starting step from y0 with derivative f0 = f(t0, y0):
/// `f1(h0, y1)` is f(t0 + h0, y1) at the explicit Euler step y1 = y0 + h0 f0 of a trial h0.
pub fn initial_step<F: FnOnce(f64, State) -> State>(
    y0: State,
    f0: State,
    rtol: f64,
    atol: f64,
    max_step: f64,
    f1: F,
) -> f64 {
    let norm = |v: [f64; 2]| {
        let s0 = v[0] / (atol + y0[0].abs() * rtol);
        let s1 = v[1] / (atol + y0[1].abs() * rtol);
        (0.5 * (s0 * s0 + s1 * s1)).sqrt()
    };
    let d0 = norm(y0);
    let d1 = norm(f0);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let f1 = f1(h0, [y0[0] + h0 * f0[0], y0[1] + h0 * f0[1]]);
    let d2 = norm([f1[0] - f0[0], f1[1] - f0[1]]) / h0;
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(0.2)
    };
    (100.0 * h0).min(h1).min(max_step)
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

    /// Proposal after a rejected step of size h with scaled error err > 1 (or NaN): h SAFETY
    /// err^-1/5, at least h MIN_FACTOR (MIN_FACTOR for a non-finite error); the next accepted
    /// step does not grow.
    #[inline]
    pub fn reject(&mut self, h: f64, err: f64) -> f64 {
        let fac = if err.is_finite() {
            (SAFETY * err.powf(-0.2)).max(MIN_FACTOR)
        } else {
            MIN_FACTOR
        };
        self.rejected();
        h * fac
    }

    /// Proposal after an accepted whole step of size h with scaled error err <= 1, planned with
    /// the proposal `h_prop`; `hits`: the step was shortened to land on a break, which does not
    /// shrink the next one. When err <= PI_NO_SHRINK the factor is >= 1 whatever the memory
    /// (SAFETY err^-0.17 err_prev^0.04 >= 0.9 * 1.61 * 1e-4^0.04 >= 1), so for a shortened
    /// step the kept proposal h_prop >= h is already the answer up to growth that the next
    /// break would clip anyway: the controller is skipped (it sits on the critical path of the
    /// next step).
    #[inline(always)]
    pub fn next(&mut self, h: f64, err: f64, hits: bool, h_prop: f64) -> f64 {
        if hits && err <= PI_NO_SHRINK {
            self.accepted_unchanged();
            h_prop
        } else {
            let hn = self.accept(h, err);
            if hits {
                hn.max(h_prop)
            } else {
                hn
            }
        }
    }

    /// Proposal after an event restart inside an accepted step of size h: h kept (the
    /// truncated step was accepted at its full length), the history forgotten.
    #[inline]
    pub fn restart(&mut self, h: f64) -> f64 {
        self.reset();
        h
    }

    /// DOPRI5 proposal when a DOP853 step of size h8 is handed over to DOPRI5: a quarter of it,
    /// the history forgotten.
    #[inline]
    pub fn hand_over(&mut self, h8: f64) -> f64 {
        self.reset();
        0.25 * h8
    }
}

/// Step-size control of the DOP853 steps: the proposal (dop853.f's controller, exponent
/// 1/[`dop853::ERROR_ORDER`]) and the stability cap h rho <= [`dop853::DENSE_RADIUS`], with rho
/// the [`spectral_radius`](c/(2m), k/m) bound of the local Jacobian over the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dop853Controller {
    /// Proposal [s] (NaN: not yet known).
    h: f64,
    /// The last attempt was rejected (no growth on the next).
    rejected: bool,
    /// c/(2m) [1/s], |k(0)|/m [1/s^2], k(0) [N/m], kh L0/a [N/m], a [m] and 1/m [1/kg] (for
    /// the stiffness bound [`Dop853Controller::stiffness_bound`]).
    c_2m: f64,
    k0_abs_m: f64,
    k0: f64,
    kg: f64,
    a: f64,
    inv_m: f64,
    /// Bound of |k|/m over the last accepted DOP853 step (its stretch range, end included: it
    /// covers the current state) [1/s^2]; NaN after any other step or a state change
    /// ([`Dop853Controller::forget_bound`]).
    k_prev: f64,
}

impl Dop853Controller {
    /// For the isolator of `model`.
    pub fn new(model: &Model) -> Self {
        let iso = &model.iso;
        Dop853Controller {
            h: f64::NAN,
            rejected: false,
            c_2m: 0.5 * iso.c() / iso.m,
            k0_abs_m: iso.k0().abs() / iso.m,
            k0: iso.k0(),
            kg: iso.kg(),
            a: iso.a,
            inv_m: model.inv_m,
            k_prev: f64::NAN,
        }
    }

    /// The current proposal [s] (NaN before the first DOP853 step).
    pub fn proposal(&self) -> f64 {
        self.h
    }

    /// Forgets the stiffness bound of the previous DOP853 step (after a DOPRI5 step or a change
    /// of state or excitation): the next a priori cap uses the current stretch.
    #[inline]
    pub fn forget_bound(&mut self) {
        self.k_prev = f64::NAN;
    }

    /// The next DOP853 step from a state in `mode` whose spring stretch is `s_now` [m]: the
    /// proposal capped a priori at h rho <= DENSE_RADIUS, with the stiffness over the previous
    /// DOP853 step's stretch range (which holds the current state), or at `s_now` after any
    /// other step; the step checks it again on its own range ([`Dop853Controller::beyond_cap`]).
    /// The first proposal is four DOPRI5 steps' worth, 4 `h5`. (Set once: a proposal that
    /// later shrinks to zero must end in the step-size underflow error, not be reset.)
    #[inline]
    pub fn propose(&mut self, h5: f64, mode: Mode, s_now: f64) -> f64 {
        if self.h.is_nan() {
            self.h = 4.0 * h5;
        }
        let k_m = if self.k_prev.is_nan() {
            self.stiffness_bound(mode, s_now)
        } else {
            self.k_prev
        };
        stability_cap(self.h, self.c_2m, k_m, dop853::DENSE_RADIUS)
    }

    /// Upper bound of |k|/m [1/s^2] over a step in `mode` on which the spring stretch stays
    /// within |u - w| <= s_max, for the spectral radius bound [`spectral_radius`](c/(2m), k/m)
    /// of the local Jacobian: in stick k = g'(u - w), and g'(s) = k(0) + (kh L0/a) f(|s|) with
    /// f increasing, so max |k| over |s| <= s_max is max(|k(0)|, |k(s_max)|) for a monotone and
    /// a bistable spring alike; in slip the spring force is constant (k = 0, rho = c/m).
    #[inline]
    pub fn stiffness_bound(&self, mode: Mode, s_max: f64) -> f64 {
        match mode {
            Mode::Stick => {
                // Isolator::stiffness with k(0) and kh L0/a precomputed, no mul_add (a library
                // call without a target FMA; this is on the path of every step).
                let a = self.a;
                let s2 = s_max * s_max;
                let r = (s2 + a * a).sqrt();
                let k = self.k0 + self.kg * s2 * (r * r + r * a + a * a) / ((r + a) * r * r * r);
                (k.abs() * self.inv_m).max(self.k0_abs_m)
            }
            _ => 0.0,
        }
    }

    /// A posteriori stability cap of a step of size h over which |k|/m <= `k_m`
    /// ([`Dop853Controller::stiffness_bound`] of its stretch range): true (and the proposal set
    /// to DENSE_RADIUS / rho) when h rho exceeds DENSE_RADIUS; such a step is done again, with
    /// no caution flag (its error estimate was fine).
    #[inline]
    pub fn beyond_cap(&mut self, h: f64, k_m: f64) -> bool {
        if within_radius(h, self.c_2m, k_m, dop853::DENSE_RADIUS * (1.0 + 1e-9)) {
            false
        } else {
            self.h = dop853::DENSE_RADIUS / spectral_radius(self.c_2m, k_m);
            true
        }
    }

    /// After a rejected step of size h with scaled error err > 1 (or NaN): the proposal
    /// shrinks by SAFETY err^-1/8, at least by MIN_FACTOR (MIN_FACTOR for a non-finite error).
    #[inline]
    pub fn reject(&mut self, h: f64, err: f64) {
        let fac = if err.is_finite() {
            let l2 = fast_log2(err.max(1e-30));
            (dop853::SAFETY * fast_exp2(-l2 / dop853::ERROR_ORDER)).max(dop853::MIN_FACTOR)
        } else {
            dop853::MIN_FACTOR
        };
        self.h = h * fac;
        self.rejected = true;
    }

    /// After an accepted step of size h with scaled error err <= 1 over which |k|/m <= `k_m`:
    /// proposal h SAFETY err^-1/8 within [MIN_FACTOR, MAX_FACTOR], no growth right after a
    /// rejection; a step shortened to land on a break (`hits`) does not shrink the proposal;
    /// `k_m` bounds the stiffness at the start of the next step.
    #[inline]
    pub fn accept(&mut self, h: f64, err: f64, hits: bool, k_m: f64) {
        self.k_prev = k_m;
        let l2 = fast_log2(err.max(1e-30));
        let mut fac = (dop853::SAFETY * fast_exp2(-l2 / dop853::ERROR_ORDER))
            .clamp(dop853::MIN_FACTOR, dop853::MAX_FACTOR);
        if self.rejected {
            fac = fac.min(1.0);
        }
        self.rejected = false;
        let hn = h * fac;
        self.h = if hits { hn.max(self.h) } else { hn };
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
    fn rejection_factors_follow_the_error_exponents() {
        // DOPRI5: exactly h SAFETY err^-1/5 (powf), floored at MIN_FACTOR.
        let mut c = PiController::default();
        for err in [1.5f64, 3.0, 20.0] {
            let want = (0.9 * err.powf(-0.2)).max(MIN_FACTOR);
            assert_eq!(c.reject(2.0, err), 2.0 * want, "{err}");
        }
        assert_eq!(c.reject(2.0, f64::NAN), 2.0 * MIN_FACTOR);
        assert_eq!(c.reject(2.0, 1e300), 2.0 * MIN_FACTOR);
        // DOP853: h 0.9 err^-1/8 through fast_log2/fast_exp2 (each ~1.5e-4 relative, so
        // 5e-4 with margin), floored at 0.333; then no growth on the next accepted step.
        let model = Model::new(&crate::model::params::Isolator::paper()).unwrap();
        let mut d = Dop853Controller::new(&model);
        let near = |got: f64, want: f64, err: f64| {
            assert!((got / want - 1.0).abs() < 5e-4, "{err}: {got}");
        };
        for err in [1.5f64, 3.0, 20.0, 1e6] {
            d.reject(2.0, err);
            let want = 2.0 * (0.9 * err.powf(-1.0 / 8.0)).max(0.333);
            near(d.proposal(), want, err);
        }
        d.reject(2.0, f64::NAN);
        assert_eq!(d.proposal(), 2.0 * 0.333);
        d.accept(1.0, 1e-12, false, 0.0);
        assert_eq!(d.proposal(), 1.0);
        // Accepted: 0.9 err^-1/8 within [0.333, 6]; a shortened step does not shrink it.
        for err in [1e-12f64, 1e-6, 0.01, 0.5, 1.0] {
            d.accept(1.0, err, false, 0.0);
            let want = (0.9 * err.powf(-1.0 / 8.0)).clamp(0.333, 6.0);
            near(d.proposal(), want, err);
        }
        let before = d.proposal();
        d.accept(0.1 * before, 1.0, true, 0.0);
        assert_eq!(d.proposal(), before);
    }

    #[test]
    fn dop853_stability_cap_uses_the_stiffest_stretch() {
        // rho from the eigenvalues of [[0, 1], [-k/m, -c/m]] in stick (k the largest |g'| over
        // |s| <= s_max, at s_max or 0), and c/m in slip; the a priori proposal and the a
        // posteriori check both keep h rho <= DENSE_RADIUS.
        let iso = crate::model::params::Isolator::paper();
        let model = Model::new(&iso).unwrap();
        let k0_m = iso.k0().abs() / iso.m;
        let mut d = Dop853Controller::new(&model);
        let c_2m = 0.5 * iso.c() / iso.m;
        let c_m = iso.c() / iso.m;
        // The bound's own stiffness formula (no mul_add) against Isolator::stiffness: equal
        // to rounding (measured identical here; bound 1e-14 relative), never below k(0).
        for s_max in [0.0, 1e-4, 0.01, 0.05, 0.3] {
            let want = (iso.stiffness(s_max).abs() / iso.m).max(k0_m);
            let got = d.stiffness_bound(Mode::Stick, s_max);
            assert!((got - want).abs() <= 1e-14 * want, "{s_max}: {got} {want}");
            assert!(got >= k0_m);
        }
        assert_eq!(d.stiffness_bound(Mode::SlipPos, 0.05), 0.0);
        assert!((spectral_radius(c_2m, 0.0) - c_m).abs() <= 1e-14 * c_m);
        let s_max = 0.05;
        let k_m = d.stiffness_bound(Mode::Stick, s_max);
        let rho = spectral_radius(c_2m, k_m);
        assert!(rho >= k_m.sqrt() && rho <= k_m.sqrt() + c_m * (1.0 + 1e-12));
        // First proposal 4 h5, capped at the stiffness of the current stretch.
        let hp = d.propose(10.0, Mode::Stick, s_max);
        assert_eq!(d.proposal(), 40.0);
        assert!((hp * rho - dop853::DENSE_RADIUS).abs() <= 1e-12 * dop853::DENSE_RADIUS);
        assert_eq!(d.propose(1e-6, Mode::Stick, s_max), 40f64.min(hp));
        assert!(!d.beyond_cap(hp, k_m));
        assert!(d.beyond_cap(1.01 * hp, k_m));
        assert_eq!(d.proposal(), dop853::DENSE_RADIUS / rho);
        // After an accepted step the a priori cap uses that step's bound, whatever the
        // current stretch; after forget_bound, the current stretch again.
        d.accept(hp, 1e-3, false, k_m);
        let h_next = d.proposal();
        assert!(h_next > hp);
        assert_eq!(d.propose(1e-6, Mode::Stick, 0.0), hp.min(h_next));
        d.forget_bound();
        let k0_cap = dop853::DENSE_RADIUS / spectral_radius(c_2m, k0_m);
        assert_eq!(d.propose(1e-6, Mode::Stick, 0.0), h_next.min(k0_cap));
    }

    #[test]
    fn grows_on_small_error_and_never_after_rejection() {
        let mut c = PiController::default();
        assert!(c.accept(1.0, 1e-12) <= MAX_FACTOR);
        assert!(c.accept(1.0, 1.0) < 1.0);
        c.rejected();
        assert!(c.accept(1.0, 1e-6) <= 1.0);
        // The shortcut of `next`: err <= PI_NO_SHRINK gives a factor >= 1 for any memory >= 1e-4.
        for prev in [1e-4, 1e-2, 0.5, 1.0] {
            let mut c = PiController::default();
            c.accept(1.0, prev);
            assert!(c.accept(1.0, PI_NO_SHRINK) >= 1.0, "{prev}");
        }
    }
}
