//! Base excitations. The equation of motion needs only the base ACCELERATION z''(t); the base
//! displacement z(t) is needed only to report the absolute displacement x = u + z.

use crate::error::{invalid, non_negative, positive, Result};

/// Base excitation.
#[derive(Debug, Clone, PartialEq)]
pub enum Excitation {
    /// z(t) = Z sin(omega (t - t_ref) + phase).
    Harmonic {
        z: f64,
        omega: f64,
        t_ref: f64,
        phase: f64,
    },
    /// Samples of the base acceleration at rate fs from t = 0, linear in between (first-order
    /// hold). Base velocity and displacement are the exact integrals of that piecewise-linear
    /// acceleration with z(0) = z'(0) = 0.
    Sampled(Sampled),
}

/// Sampled base acceleration with its exact integrals at the sample times (computed on first
/// use: the equation of motion needs only the acceleration, so a Monte Carlo run never pays
/// for them).
#[derive(Debug, Clone)]
pub struct Sampled {
    acc: Vec<f64>,
    fs: f64,
    integrals: std::sync::OnceLock<(Vec<f64>, Vec<f64>)>,
}

/// Equal samples and rate (the integrals follow from them, computed or not).
impl PartialEq for Sampled {
    fn eq(&self, other: &Self) -> bool {
        self.fs == other.fs && self.acc == other.acc
    }
}

impl Sampled {
    /// Validates the samples (finite, at least two) and the rate (finite, > 0).
    pub fn new(acc: Vec<f64>, fs: f64) -> Result<Self> {
        positive("fs", fs, "0 < fs < inf [Hz]")?;
        if acc.len() < 2 {
            return invalid("len(acc)", acc.len() as f64, "at least 2 samples");
        }
        if let Some(&bad) = acc.iter().find(|v| !v.is_finite()) {
            return invalid("acc", bad, "finite samples [m/s^2]");
        }
        Ok(Sampled {
            acc,
            fs,
            integrals: std::sync::OnceLock::new(),
        })
    }

    /// The samples back, for reuse as the buffer of the next chunk of a stream.
    pub fn into_samples(self) -> Vec<f64> {
        self.acc
    }

    /// Base velocity and displacement at the sample times.
    #[inline(always)]
    fn integrals(&self) -> (&[f64], &[f64]) {
        // The initialised case inline (one load and a test per output sample), the first
        // call out of line.
        match self.integrals.get() {
            Some((v, z)) => (v, z),
            None => self.integrals_init(),
        }
    }

    #[cold]
    #[inline(never)]
    fn integrals_init(&self) -> (&[f64], &[f64]) {
        let (v, z) = self.integrals.get_or_init(|| self.integrate());
        (v, z)
    }

    fn integrate(&self) -> (Vec<f64>, Vec<f64>) {
        let acc = &self.acc;
        let n = acc.len();
        let dt = 1.0 / self.fs;
        let mut vel = Vec::with_capacity(n);
        let mut disp = Vec::with_capacity(n);
        let (mut v, mut z) = (0.0, 0.0);
        vel.push(v);
        disp.push(z);
        for k in 0..n - 1 {
            let (a0, a1) = (acc[k], acc[k + 1]);
            // Exact integrals of the linear acceleration over one interval.
            z += v * dt + dt * dt * (a0 / 3.0 + a1 / 6.0);
            v += 0.5 * dt * (a0 + a1);
            vel.push(v);
            disp.push(z);
        }
        (vel, disp)
    }

    pub fn fs(&self) -> f64 {
        self.fs
    }

    /// Time of the last sample [s].
    pub fn duration(&self) -> f64 {
        (self.acc.len() - 1) as f64 / self.fs
    }

    /// The sample interval k holding t, the time tau since its start, and the acceleration
    /// a0 at its start and its slope s there: z''(t) = a0 + s tau.
    #[inline]
    fn locate(&self, t: f64) -> (usize, f64, f64, f64) {
        let x = t * self.fs;
        let last = self.acc.len() - 2;
        let k = if x <= 0.0 {
            0
        } else {
            // x > 0: truncation is floor (and avoids a libm call on baseline x86-64); through
            // i64, one instruction, the same value (saturated beyond 2^63, then clamped).
            ((x as i64) as usize).min(last)
        };
        let a0 = self.acc[k];
        (
            k,
            t - k as f64 / self.fs,
            a0,
            (self.acc[k + 1] - a0) * self.fs,
        )
    }

    #[inline]
    fn acc(&self, t: f64) -> f64 {
        let (_, tau, a0, s) = self.locate(t);
        a0 + s * tau
    }

    /// Inlined so that [`Sampled::disp`], which reads only z, does not compute v.
    #[inline(always)]
    fn vel_disp(&self, t: f64) -> (f64, f64) {
        let (k, tau, a0, s) = self.locate(t);
        let (vel, disp) = self.integrals();
        let v = vel[k] + tau * (a0 + 0.5 * s * tau);
        let z = disp[k] + tau * (vel[k] + tau * (0.5 * a0 + s * tau / 6.0));
        (v, z)
    }

    /// Base displacement z(t) alone: the z of [`Sampled::vel_disp`].
    #[inline(always)]
    fn disp(&self, t: f64) -> f64 {
        self.vel_disp(t).1
    }

    /// [`Sampled::next_break`]`(t)` and the [`Forcing`] of a step from t (the sample interval
    /// of [`Sampled::step_index`]) with one floor: the two share the sample count k.
    #[inline(always)]
    fn plan(&self, t: f64) -> (f64, Forcing) {
        let k = self.break_count(t);
        (k / self.fs, self.linear(self.interval(k)))
    }

    /// The forcing over sample interval i.
    #[inline(always)]
    fn linear(&self, i: usize) -> Forcing {
        let a0 = self.acc[i];
        Forcing::Linear {
            t0: i as f64 / self.fs,
            a0,
            slope: (self.acc[i + 1] - a0) * self.fs,
        }
    }

    /// Index of the sample interval that a step starting at t covers (the one ending at
    /// [`Sampled::next_break`]`(t)`), clamped to the valid range.
    #[inline]
    fn step_index(&self, t: f64) -> usize {
        self.interval(self.break_count(t))
    }

    /// The first sample time strictly after t (ignoring samples within 1e-6 of a sample
    /// interval of t, so that rounding never produces a step of a few ulps).
    #[inline]
    fn next_break(&self, t: f64) -> f64 {
        self.break_count(t) / self.fs
    }

    /// The sample count k of [`Sampled::next_break`]`(t)` = k / fs. t >= 0 in every caller:
    /// truncation is floor. Through i64 (one instruction on x86-64, where a conversion to u64
    /// takes a branchy sequence): the same values for 0 <= t fs < 2^63, far beyond any sample
    /// count.
    #[inline(always)]
    fn break_count(&self, t: f64) -> f64 {
        let x = t * self.fs;
        let k = (x.max(0.0) as i64) as f64 + 1.0;
        if k - x < 1e-6 {
            k + 1.0
        } else {
            k
        }
    }

    /// The sample interval that ends at sample count k, clamped to the valid range.
    #[inline(always)]
    fn interval(&self, k: f64) -> usize {
        if k < 1.0 {
            0
        } else {
            (((k - 1.0) as i64) as usize).min(self.acc.len() - 2)
        }
    }
}

/// The base acceleration over one step, evaluated without searching the samples (linear on
/// the sample interval the step lies in) or, for the harmonic, by rotating sin/cos of the phase
/// at the step start with short Taylor series of the phase increment (one sin_cos per step
/// instead of one sin per stage; exact to ~1e-16 for increments below 0.6 rad, beyond which
/// it falls back to libm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Forcing {
    Linear {
        t0: f64,
        a0: f64,
        slope: f64,
    },
    Harmonic {
        zw2: f64,
        omega: f64,
        t_ref: f64,
        phase: f64,
        /// Step start and sin/cos of the phase there; `small` / `short`: omega h is within
        /// [`SMALL_PHASE`] / [`SHORT_PHASE`], so [`sin_cos_small`] / [`sin_cos_short`] of
        /// the increment serves every time in the step.
        t0: f64,
        s0: f64,
        c0: f64,
        small: bool,
        short: bool,
    },
}

/// No base acceleration (a placeholder).
impl Default for Forcing {
    fn default() -> Self {
        Forcing::Linear {
            t0: 0.0,
            a0: 0.0,
            slope: 0.0,
        }
    }
}

/// Largest phase increment [rad] for [`sin_cos_short`].
pub const SHORT_PHASE: f64 = 0.25;

/// (sin d, cos d) for |d| <= [`SHORT_PHASE`] = 0.25: Taylor to d^11 / d^12 (remainders
/// < 1e-16 relative). Cheaper than [`sin_cos_small`]; used when the whole step allows it.
#[inline(always)]
pub fn sin_cos_short(d: f64) -> (f64, f64) {
    sin_cos_taylor::<6, 7>(d)
}

/// Largest phase increment [rad] for [`sin_cos_small`].
pub const SMALL_PHASE: f64 = 0.6;

/// (sin d, cos d) for |d| <= [`SMALL_PHASE`] = 0.6: Taylor to d^15 / d^16 (remainders
/// 0.6^17/17! = 5e-19 and 0.6^18/18! = 1.6e-20, far below 1e-16).
#[inline(always)]
pub fn sin_cos_small(d: f64) -> (f64, f64) {
    sin_cos_taylor::<8, 9>(d)
}

/// The Taylor coefficients of sin(d) / d and of cos(d) in d^2, the highest last.
const SIN_TAYLOR: [f64; 8] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
];
const COS_TAYLOR: [f64; 9] = [
    1.0,
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// d * S(d^2) and C(d^2) by Horner's rule on the first `NS` / `NC` Taylor coefficients of sin
/// and cos, with the coefficients as constants (multiplications only).
#[inline(always)]
fn sin_cos_taylor<const NS: usize, const NC: usize>(d: f64) -> (f64, f64) {
    let (s, c) = (&SIN_TAYLOR[..NS], &COS_TAYLOR[..NC]);
    let d2 = d * d;
    let sp = s
        .iter()
        .rev()
        .skip(1)
        .fold(s[NS - 1], |acc, &k| k + d2 * acc);
    let cp = c
        .iter()
        .rev()
        .skip(1)
        .fold(c[NC - 1], |acc, &k| k + d2 * acc);
    (d * sp, cp)
}

#[cold]
#[inline(never)]
fn libm_sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

impl Forcing {
    /// An upper bound of |z''| over [t, t + h] [m/s^2].
    #[inline]
    pub fn acc_bound(&self, t: f64, h: f64) -> f64 {
        match *self {
            Forcing::Linear { .. } => self.acc(t).abs().max(self.acc(t + h).abs()),
            Forcing::Harmonic { zw2, .. } => zw2.abs(),
        }
    }

    /// z''(t) [m/s^2].
    #[inline(always)]
    pub fn acc(&self, t: f64) -> f64 {
        match *self {
            Forcing::Linear { t0, a0, slope } => a0 + slope * (t - t0),
            Forcing::Harmonic { zw2, .. } => -zw2 * self.phase_sin_cos(t).0,
        }
    }

    /// (sin, cos) of the harmonic phase omega (t - t_ref) + phase at t (harmonic only;
    /// (0, 1) for a sampled base).
    #[inline(always)]
    pub fn phase_sin_cos(&self, t: f64) -> (f64, f64) {
        match *self {
            Forcing::Linear { .. } => (0.0, 1.0),
            Forcing::Harmonic {
                omega,
                t_ref,
                phase,
                t0,
                s0,
                c0,
                small,
                ..
            } => {
                let d = omega * (t - t0);
                if small && d.abs() <= SMALL_PHASE {
                    let (sd, cd) = if d.abs() <= SHORT_PHASE {
                        sin_cos_short(d)
                    } else {
                        sin_cos_small(d)
                    };
                    (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
                } else {
                    libm_sin_cos(omega * (t - t_ref) + phase)
                }
            }
        }
    }
}

impl Excitation {
    /// The forcing of a step [t, t + h] (ending at or before [`Excitation::next_break`]).
    #[inline]
    pub fn forcing(&self, t: f64, h: f64) -> Forcing {
        self.forcing_with(t, h, None)
    }

    /// [`Excitation::forcing`] with (sin, cos) of the harmonic phase at t given (e.g. rotated
    /// from the previous step) instead of computed; ignored for a sampled base.
    #[inline]
    pub fn forcing_with(&self, t: f64, h: f64, sc: Option<(f64, f64)>) -> Forcing {
        match self {
            Excitation::Harmonic {
                z,
                omega,
                t_ref,
                phase,
            } => {
                let (s0, c0) = sc.unwrap_or_else(|| (omega * (t - t_ref) + phase).sin_cos());
                Forcing::Harmonic {
                    zw2: z * omega * omega,
                    omega: *omega,
                    t_ref: *t_ref,
                    phase: *phase,
                    t0: t,
                    s0,
                    c0,
                    small: omega * h <= SMALL_PHASE,
                    short: omega * h <= SHORT_PHASE,
                }
            }
            Excitation::Sampled(s) => s.linear(s.step_index(t)),
        }
    }

    /// Harmonic base displacement z = Z sin(omega t).
    pub fn harmonic(z: f64, omega: f64) -> Result<Self> {
        non_negative("Z", z, "0 <= Z < inf [m]")?;
        positive("omega", omega, "0 < omega < inf [rad/s]")?;
        Ok(Excitation::Harmonic {
            z,
            omega,
            t_ref: 0.0,
            phase: 0.0,
        })
    }

    /// Sampled base acceleration (first-order hold).
    pub fn sampled(acc: Vec<f64>, fs: f64) -> Result<Self> {
        Ok(Excitation::Sampled(Sampled::new(acc, fs)?))
    }

    /// Base acceleration z''(t) [m/s^2].
    #[inline]
    pub fn acc(&self, t: f64) -> f64 {
        match self {
            Excitation::Harmonic {
                z,
                omega,
                t_ref,
                phase,
            } => -z * omega * omega * (omega * (t - t_ref) + phase).sin(),
            Excitation::Sampled(s) => s.acc(t),
        }
    }

    /// Base velocity and displacement (z'(t), z(t)).
    pub fn vel_disp(&self, t: f64) -> (f64, f64) {
        match self {
            Excitation::Harmonic {
                z,
                omega,
                t_ref,
                phase,
            } => {
                let (s, c) = (omega * (t - t_ref) + phase).sin_cos();
                (z * omega * c, z * s)
            }
            Excitation::Sampled(s) => s.vel_disp(t),
        }
    }

    /// Base displacement z(t) [m] (the second of [`Excitation::vel_disp`]).
    #[inline(always)]
    pub fn disp(&self, t: f64) -> f64 {
        match self {
            Excitation::Harmonic { .. } => self.vel_disp(t).1,
            Excitation::Sampled(s) => s.disp(t),
        }
    }

    /// For a sampled base, ([`Excitation::next_break`]`(t)`, [`Excitation::forcing`]`(t, h)`)
    /// together (the forcing of a sampled base does not depend on h); None for a harmonic one.
    #[inline(always)]
    pub fn sampled_plan(&self, t: f64) -> Option<(f64, Forcing)> {
        match self {
            Excitation::Harmonic { .. } => None,
            Excitation::Sampled(s) => Some(s.plan(t)),
        }
    }

    /// Next time after t where z'' is not smooth (a sample time), or infinity.
    #[inline]
    pub fn next_break(&self, t: f64) -> f64 {
        match self {
            Excitation::Harmonic { .. } => f64::INFINITY,
            Excitation::Sampled(s) => s.next_break(t),
        }
    }

    /// Largest time for which the excitation is defined [s].
    pub fn t_max(&self) -> f64 {
        match self {
            Excitation::Harmonic { .. } => f64::INFINITY,
            Excitation::Sampled(s) => s.duration(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_series_match_libm_within_two_ulps() {
        // 20001 points over each series' range: the truncation remainders (<= 5e-19) are
        // far below rounding, so both agree with libm to rounding (|sin|, |cos| <= 1).
        for (f, r) in [
            (sin_cos_short as fn(f64) -> (f64, f64), SHORT_PHASE),
            (sin_cos_small, SMALL_PHASE),
        ] {
            for i in 0..=20_000 {
                let d = -r + 2.0 * r * i as f64 / 20_000.0;
                let (s, c) = f(d);
                assert!((s - d.sin()).abs() <= 2.3e-16, "sin {d}: {}", s - d.sin());
                assert!((c - d.cos()).abs() <= 2.3e-16, "cos {d}: {}", c - d.cos());
            }
        }
    }

    #[test]
    fn sampled_integrals_are_exact_for_a_quadratic_velocity() {
        // a(t) = 2 + 3t is linear: v = 2t + 1.5 t^2, z = t^2 + t^3/2 exactly under FOH.
        let fs = 7.0;
        let acc: Vec<f64> = (0..50).map(|k| 2.0 + 3.0 * k as f64 / fs).collect();
        let e = Excitation::sampled(acc, fs).unwrap();
        for &t in &[0.0, 0.1, 1.0, 3.3, 7.0] {
            let (v, z) = e.vel_disp(t);
            assert!((v - (2.0 * t + 1.5 * t * t)).abs() < 1e-12 * (1.0 + v.abs()));
            assert!((z - (t * t + 0.5 * t * t * t)).abs() < 1e-12 * (1.0 + z.abs()));
            assert!((e.acc(t) - (2.0 + 3.0 * t)).abs() < 1e-12);
        }
        assert_eq!(e.next_break(0.0), 1.0 / fs);
        assert_eq!(e.next_break(1.0 / fs), 2.0 / fs);
        assert!(Excitation::sampled(vec![1.0], 1.0).is_err());
        assert!(Excitation::sampled(vec![1.0, f64::NAN], 1.0).is_err());
        assert!(Excitation::harmonic(1.0, 0.0).is_err());
        // The rotated harmonic forcing equals libm's sin over a step to the rounding of the
        // phase itself: 7 t ~ 86 rad carries ~1e-14 rad of rounding either way.
        let e = Excitation::harmonic(0.3, 7.0).unwrap();
        let f = e.forcing(12.345, 0.03);
        for i in 0..=30 {
            let t = 12.345 + 0.001 * i as f64;
            assert!(
                (f.acc(t) - e.acc(t)).abs() < 4e-16 * 0.3 * 49.0 * 10.0,
                "{t}"
            );
            let (s, c) = f.phase_sin_cos(t);
            assert!((s - (7.0 * t).sin()).abs() < 1e-13 && (c - (7.0 * t).cos()).abs() < 1e-13);
        }
    }
}
