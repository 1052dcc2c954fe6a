//! Base excitations. The equation of motion needs only the base ACCELERATION z''(t); the base
//! displacement z(t) is needed only to report the absolute displacement x = u + z.

use crate::error::{QzsError, Result};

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

/// Sampled base acceleration with its exact integrals at the sample times.
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    acc: Vec<f64>,
    fs: f64,
    vel: Vec<f64>,
    disp: Vec<f64>,
}

impl Sampled {
    /// Validates the samples (finite, at least two) and the rate (finite, > 0).
    pub fn new(acc: Vec<f64>, fs: f64) -> Result<Self> {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(QzsError::InvalidParameter {
                name: "fs",
                value: fs,
                allowed: "0 < fs < inf [Hz]",
            });
        }
        if acc.len() < 2 {
            return Err(QzsError::InvalidParameter {
                name: "len(acc)",
                value: acc.len() as f64,
                allowed: "at least 2 samples",
            });
        }
        if let Some(&bad) = acc.iter().find(|v| !v.is_finite()) {
            return Err(QzsError::InvalidParameter {
                name: "acc",
                value: bad,
                allowed: "finite samples [m/s^2]",
            });
        }
        let n = acc.len();
        let dt = 1.0 / fs;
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
        Ok(Sampled { acc, fs, vel, disp })
    }

    pub fn fs(&self) -> f64 {
        self.fs
    }

    pub fn samples(&self) -> &[f64] {
        &self.acc
    }

    /// Time of the last sample [s].
    pub fn duration(&self) -> f64 {
        (self.acc.len() - 1) as f64 / self.fs
    }

    #[inline]
    fn locate(&self, t: f64) -> (usize, f64) {
        let x = t * self.fs;
        let last = self.acc.len() - 2;
        let k = if x <= 0.0 {
            0
        } else {
            (x.floor() as usize).min(last)
        };
        (k, t - k as f64 / self.fs)
    }

    #[inline]
    fn acc(&self, t: f64) -> f64 {
        let (k, tau) = self.locate(t);
        let a0 = self.acc[k];
        a0 + (self.acc[k + 1] - a0) * self.fs * tau
    }

    fn vel_disp(&self, t: f64) -> (f64, f64) {
        let (k, tau) = self.locate(t);
        let a0 = self.acc[k];
        let s = (self.acc[k + 1] - a0) * self.fs;
        let v = self.vel[k] + tau * (a0 + 0.5 * s * tau);
        let z = self.disp[k] + tau * (self.vel[k] + tau * (0.5 * a0 + s * tau / 6.0));
        (v, z)
    }

    /// Index of the sample interval that a step starting at t covers (the one ending at
    /// [`Sampled::next_break`]`(t)`), clamped to the valid range.
    #[inline]
    fn step_index(&self, t: f64) -> usize {
        let x = t * self.fs;
        let mut k = x.floor() + 1.0;
        if k - x < 1e-6 {
            k += 1.0;
        }
        let last = self.acc.len() - 2;
        if k < 1.0 {
            0
        } else {
            ((k - 1.0) as usize).min(last)
        }
    }

    /// The first sample time strictly after t (ignoring samples within 1e-6 of a sample
    /// interval of t, so that rounding never produces a step of a few ulps).
    #[inline]
    fn next_break(&self, t: f64) -> f64 {
        let x = t * self.fs;
        let mut k = x.floor() + 1.0;
        if k - x < 1e-6 {
            k += 1.0;
        }
        k / self.fs
    }
}

/// The base acceleration over one step, evaluated without searching the samples: linear on
/// the sample interval the step lies in, or the harmonic.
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
    },
}

impl Forcing {
    /// z''(t) [m/s^2].
    #[inline(always)]
    pub fn acc(&self, t: f64) -> f64 {
        match *self {
            Forcing::Linear { t0, a0, slope } => a0 + slope * (t - t0),
            Forcing::Harmonic {
                zw2,
                omega,
                t_ref,
                phase,
            } => -zw2 * (omega * (t - t_ref) + phase).sin(),
        }
    }
}

impl Excitation {
    /// The forcing of a step that starts at t (and ends at or before [`Excitation::next_break`]).
    #[inline]
    pub fn forcing(&self, t: f64) -> Forcing {
        match self {
            Excitation::Harmonic {
                z,
                omega,
                t_ref,
                phase,
            } => Forcing::Harmonic {
                zw2: z * omega * omega,
                omega: *omega,
                t_ref: *t_ref,
                phase: *phase,
            },
            Excitation::Sampled(s) => {
                let k = s.step_index(t);
                let a0 = s.acc[k];
                Forcing::Linear {
                    t0: k as f64 / s.fs,
                    a0,
                    slope: (s.acc[k + 1] - a0) * s.fs,
                }
            }
        }
    }

    /// Harmonic base displacement z = Z sin(omega t).
    pub fn harmonic(z: f64, omega: f64) -> Result<Self> {
        if !(z.is_finite() && z >= 0.0) {
            return Err(QzsError::InvalidParameter {
                name: "Z",
                value: z,
                allowed: "0 <= Z < inf [m]",
            });
        }
        if !(omega.is_finite() && omega > 0.0) {
            return Err(QzsError::InvalidParameter {
                name: "omega",
                value: omega,
                allowed: "0 < omega < inf [rad/s]",
            });
        }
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

    /// Period of a harmonic excitation.
    pub fn period(&self) -> Option<f64> {
        match self {
            Excitation::Harmonic { omega, .. } => Some(2.0 * std::f64::consts::PI / omega),
            Excitation::Sampled(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
