//! Observers: a recorder of samples at a requested rate from the dense output, and a
//! summary-only observer (running statistics, first harmonic over the last cycles, energy
//! balance) that stores no time history.

use super::dopri::Dense;
use super::driver::{DenseRef, Observer, Segment};
use super::excitation::{Excitation, Forcing};
use super::model::Mode;
use crate::error::Result;

/// 5-point Gauss-Legendre nodes and weights on [0, 1] (exact for polynomials of degree 9:
/// the products of two dense-output quartics are integrated exactly).
pub const GL5_X: [f64; 5] = [
    0.046_910_077_030_668_004,
    0.230_765_344_947_158_45,
    0.5,
    0.769_234_655_052_841_6,
    0.953_089_922_969_332,
];
pub const GL5_W: [f64; 5] = [
    0.118_463_442_528_094_54,
    0.239_314_335_249_683_23,
    0.284_444_444_444_444_45,
    0.239_314_335_249_683_23,
    0.118_463_442_528_094_54,
];

/// Relative rounding within which a sample index j counts as j = t fs (t_end fs and t_stat fs
/// are products of quantities the caller rounded, e.g. t_end = n T and fs = 64 / T with
/// T = 2 pi / omega: a few ulps; 64 ulps leave a wide margin and still no sample moves by a
/// measurable time).
const SAMPLE_ROUNDING: f64 = 64.0 * f64::EPSILON;

/// Number of sample times j / fs, j = 0, 1, ..., in [0, t_end]: t_end itself is one when
/// t_end fs is an integer to within rounding (then the last sample is reported at t_end, see
/// [`sample_time`]), so that e.g. 31 periods sampled at 64 per period give 31 * 64 + 1 samples
/// whichever way the product rounds.
pub fn sample_count(fs: f64, t_end: f64) -> u64 {
    sample_index(t_end * fs, f64::floor) + 1
}

/// Index of the first sample time j / fs >= t_start (to within rounding, as [`sample_count`]).
pub fn first_sample(fs: f64, t_start: f64) -> u64 {
    sample_index(t_start * fs, f64::ceil)
}

/// The sample index at x = t fs: the nearest integer when x is one to within rounding, else
/// `other`(x) (floor or ceil); at least 0.
fn sample_index(x: f64, other: fn(f64) -> f64) -> u64 {
    let k = x.round();
    let j = if (x - k).abs() <= SAMPLE_ROUNDING * k {
        k
    } else {
        other(x)
    };
    j.max(0.0) as u64
}

/// Time of sample j of a record at rate fs ending at t_end: j / fs, never beyond t_end (the
/// last one of [`sample_count`] may lie above t_end by rounding; it is t_end).
#[inline]
pub fn sample_time(j: u64, fs: f64, t_end: f64) -> f64 {
    // Through i64 (one instruction on x86-64; a conversion from u64 takes a branchy sequence):
    // the same value for j < 2^63, far beyond any sample count (at most 1e9 + 1).
    ((j as i64) as f64 / fs).min(t_end)
}

/// Whether sample `j` (of `n`) at time t belongs to a segment ending at t1: t <= t1, or the
/// last sample within rounding of t1 (the run may end a rounding amount before t_end, e.g.
/// at the last sample of a sampled base; the sample is then taken at t1).
#[inline]
fn in_segment(j: u64, n: u64, t: f64, t1: f64) -> bool {
    t <= t1 || (j + 1 == n && t - t1 <= SAMPLE_ROUNDING * t)
}

/// Running first-harmonic integrals of x = u + z and of u against the base phase (sin, cos)
/// over a window of whole cycles, by 5-point Gauss-Legendre on the dense output.
#[derive(Debug, Clone, Copy, Default)]
pub struct FirstHarmonic {
    x1c: f64,
    x1s: f64,
    u1c: f64,
    u1s: f64,
}

impl FirstHarmonic {
    /// Adds the piece [a, t1] of `seg` under a base z = `z` sin(phase) [m].
    #[inline(always)]
    pub fn add(&mut self, seg: &Segment<'_>, a: f64, t1: f64, z: f64) {
        let l = t1 - a;
        for (x, wgt) in GL5_X.iter().zip(&GL5_W) {
            let t = a + x * l;
            let u = seg.dense.comp(0, seg.dense.theta(t));
            // The phase of the forcing, by rotation within the step.
            let (sn, cs) = seg.forcing.phase_sin_cos(t);
            let xv = u + z * sn;
            let k = wgt * l;
            self.x1s += k * xv * sn;
            self.x1c += k * xv * cs;
            self.u1s += k * u * sn;
            self.u1c += k * u * cs;
        }
    }

    /// The amplitudes (|X1|, |U1|) [m] over a window of length `len` (exact when it is an
    /// integer number of periods).
    pub fn amplitudes(&self, len: f64) -> (f64, f64) {
        let k = 2.0 / len;
        (k * self.x1c.hypot(self.x1s), k * self.u1c.hypot(self.u1s))
    }
}

/// Recorded time history.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub t: Vec<f64>,
    /// Absolute displacement x = u + z [m].
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub w: Vec<f64>,
    pub force: Vec<f64>,
    /// Absolute acceleration of the mass [m/s^2].
    pub acc: Vec<f64>,
    pub slipping: Vec<bool>,
}

/// Records samples at t = j / fs (see [`sample_count`], [`sample_time`]).
pub struct Recorder {
    fs: f64,
    t_end: f64,
    next: u64,
    /// sample_time(next) (computed once per sample, not once per segment).
    t_next: f64,
    n: u64,
    pub traj: Trajectory,
}

impl Recorder {
    pub fn new(fs: f64, t_end: f64) -> Self {
        let n = sample_count(fs, t_end);
        let cap = n.min(1 << 28) as usize;
        let v = || Vec::with_capacity(cap);
        Recorder {
            fs,
            t_end,
            next: 0,
            t_next: sample_time(0, fs, t_end),
            n,
            traj: Trajectory {
                t: v(),
                x: v(),
                u: v(),
                v: v(),
                w: v(),
                force: v(),
                acc: v(),
                slipping: Vec::with_capacity(cap),
            },
        }
    }
}

impl Observer for Recorder {
    #[inline(always)]
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        while self.next < self.n {
            let t = self.t_next;
            if !in_segment(self.next, self.n, t, seg.t1) {
                break;
            }
            let s = seg.sample(t.min(seg.t1));
            let z = seg.base_disp(t.min(seg.t1));
            let tr = &mut self.traj;
            tr.t.push(t);
            tr.x.push(s.u + z);
            tr.u.push(s.u);
            tr.v.push(s.v);
            tr.w.push(s.w);
            tr.force.push(s.force);
            tr.acc.push(s.acc);
            tr.slipping.push(s.slipping);
            self.next += 1;
            self.t_next = sample_time(self.next, self.fs, self.t_end);
        }
        Ok(())
    }
}

/// Running statistics of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Number of samples in the statistics window.
    pub n: u64,
    pub mean_acc: f64,
    pub rms_acc: f64,
    pub mean_u: f64,
    pub rms_u: f64,
    pub max_abs_x: f64,
    pub max_abs_u: f64,
    pub max_abs_force: f64,
    /// First-harmonic amplitudes |X1|, |U1| over the last `harmonic_cycles` periods (harmonic
    /// excitation only; NaN otherwise) [m].
    pub x1: f64,
    pub u1: f64,
    /// Time spent slipping in the statistics window [t_stat, t_end] / its length.
    pub slip_fraction: f64,
    /// Energy balance over the whole run [J]: work of the inertial base forcing
    /// int -m z'' u' dt, viscous dissipation int c u'^2 dt, friction dissipation
    /// int (F - static_load) w' dt = slip_force times the slip travel,
    /// stored energy m u'^2/2 + G(u - w) at the start and at the end.
    pub work_in: f64,
    pub dissipated_viscous: f64,
    pub dissipated_friction: f64,
    pub energy_start: f64,
    pub energy_end: f64,
    /// Net slip of the slider over the statistics window, w(last sample) - w(first sample)
    /// [m]: the payload's drift when it ratchets (negative = sinking).
    pub drift: f64,
    /// Time from the first to the last sample of the statistics window [s] (drift /
    /// drift_time is the sink rate).
    pub drift_time: f64,
    /// Mean payload position x = u + z over the statistics window samples [m].
    pub mean_x: f64,
    /// Work of the static forces over the whole run [J]: static_load (w_end - w_start) +
    /// payload_mismatch (u_end - u_start); minus the potential energy the payload lost. The
    /// balance is work_in = energy_end - energy_start + dissipated_viscous +
    /// dissipated_friction + static_work.
    pub static_work: f64,
}

/// Accumulates a [`Summary`] from samples at rate fs in [t_stat, t_end] and exact (Gauss)
/// integrals over segments.
#[derive(Default)]
pub struct SummaryObserver {
    fs: f64,
    next: u64,
    /// sample_time(next) (computed once per sample, not once per segment).
    t_next: f64,
    n: u64,
    /// (Z, window start) for the first harmonic.
    harm: Option<(f64, f64)>,
    s: Summary,
    sum_acc: f64,
    sum_acc2: f64,
    sum_u: f64,
    sum_u2: f64,
    sum_x: f64,
    /// w at the first and the last sample of the statistics window.
    w_first: f64,
    w_last: f64,
    t_first: f64,
    t_last: f64,
    /// (u, w) at the start of the run.
    start_uw: (f64, f64),
    first_harmonic: FirstHarmonic,
    first: bool,
    t_end: f64,
    /// Start of the statistics window [s].
    t_stat: f64,
    /// Slip time inside [t_stat, t_end] so far [s].
    slip_in: f64,
    /// Stored energy at the end of the last segment, from its end state (computed at finish).
    last: Option<(f64, f64, f64, f64)>,
    model: Option<super::model::Model>,
}

impl SummaryObserver {
    /// `harmonic_cycles`: number of final periods for the first harmonic (harmonic input).
    pub fn new(exc: &Excitation, fs: f64, t_stat: f64, t_end: f64, harmonic_cycles: f64) -> Self {
        let harm = match exc {
            Excitation::Harmonic { z, omega, .. } => {
                let per = 2.0 * std::f64::consts::PI / omega;
                let start = (t_end - harmonic_cycles * per).max(0.0);
                Some((*z, start))
            }
            Excitation::Sampled(_) => None,
        };
        let next = first_sample(fs, t_stat);
        SummaryObserver {
            fs,
            next,
            t_next: sample_time(next, fs, t_end),
            n: sample_count(fs, t_end),
            harm,
            s: Summary {
                x1: f64::NAN,
                u1: f64::NAN,
                ..Summary::default()
            },
            w_first: f64::NAN,
            w_last: f64::NAN,
            first: true,
            t_end,
            t_stat,
            ..SummaryObserver::default()
        }
    }

    /// Final statistics.
    pub fn finish(&self) -> Summary {
        let mut s = self.s;
        let n = s.n.max(1) as f64;
        s.mean_acc = self.sum_acc / n;
        s.rms_acc = (self.sum_acc2 / n).sqrt();
        s.mean_u = self.sum_u / n;
        s.rms_u = (self.sum_u2 / n).sqrt();
        if let Some((_, start)) = self.harm {
            let len = self.t_end - start;
            if len > 0.0 {
                // Exactly an integer number of periods when t_end - start = K 2 pi / omega.
                (s.x1, s.u1) = self.first_harmonic.amplitudes(len);
            }
        }
        if let (Some((m, v, u, w)), Some(model)) = (self.last, self.model) {
            s.energy_end = 0.5 * m * v * v + model.energy(u - w);
            s.static_work =
                model.iso.static_load * (w - self.start_uw.1) + model.dw * (u - self.start_uw.0);
        }
        s.mean_x = self.sum_x / n;
        s.drift = if s.n > 0 {
            self.w_last - self.w_first
        } else {
            0.0
        };
        s.drift_time = self.t_last - self.t_first;
        let window = self.t_end - self.t_stat;
        s.slip_fraction = if window > 0.0 {
            self.slip_in / window
        } else {
            0.0
        };
        s
    }
}

/// (int_0^1 -m z'' u' dtheta, int_0^1 c u'^2 dtheta) over a segment of length `len` by
/// 5-point Gauss-Legendre on its dense output (exact for the products of quartics and the
/// linear base acceleration of a sampled base; the harmonic one to ~1e-12 per step).
fn energy_gl5(seg: &Segment<'_>, len: f64) -> (f64, f64) {
    let m = seg.model;
    let (mut wi, mut vi) = (0.0, 0.0);
    for (x, wgt) in GL5_X.iter().zip(&GL5_W) {
        let t = seg.t0 + x * len;
        let [_, v] = seg.dense.eval(seg.dense.theta(t));
        wi += wgt * (-m.m * seg.forcing.acc(t) * v);
        vi += wgt * m.c * v * v;
    }
    (wi, vi)
}

/// [`energy_gl5`] of a whole DOPRI5 step in closed form: u'(theta) = sum_i c_i theta^i
/// (c_0 = u'_0, c_(i+1) = q_i) and z'' = alpha + beta theta linear between its values at the
/// step ends, so int_0^1 z'' u' = sum_i c_i (alpha/(i+1) + beta/(i+2)) and
/// int_0^1 u'^2 = sum_(i,j) c_i c_j/(i+j+1): the same integrals as the quadrature (which is
/// exact for them), to rounding, without its five evaluations of the dense output.
#[inline(always)]
fn energy_moments(d: &Dense, acc0: f64, acc1: f64, mass: f64, c: f64) -> (f64, f64) {
    // Reciprocals as constants (multiplications, not divisions, per step).
    const R3: f64 = 1.0 / 3.0;
    const R5: f64 = 1.0 / 5.0;
    const R6: f64 = 1.0 / 6.0;
    const R7: f64 = 1.0 / 7.0;
    const R9: f64 = 1.0 / 9.0;
    let v = [d.y0[1], d.q[0][1], d.q[1][1], d.q[2][1], d.q[3][1]];
    let (al, be) = (acc0, acc1 - acc0);
    let av = v[0] * (al + be * 0.5)
        + v[1] * (al * 0.5 + be * R3)
        + v[2] * (al * R3 + be * 0.25)
        + v[3] * (al * 0.25 + be * R5)
        + v[4] * (al * R5 + be * R6);
    let sq =
        v[0] * v[0] + v[1] * v[1] * R3 + v[2] * v[2] * R5 + v[3] * v[3] * R7 + v[4] * v[4] * R9;
    let cross = v[0] * (v[1] * 0.5 + v[2] * R3 + v[3] * 0.25 + v[4] * R5)
        + v[1] * (v[2] * 0.25 + v[3] * R5 + v[4] * R6)
        + v[2] * (v[3] * R6 + v[4] * R7)
        + v[3] * v[4] * 0.125;
    (-mass * av, c * (sq + 2.0 * cross))
}

/// Stored energy at the start of a segment.
fn stored(seg: &Segment<'_>, t: f64) -> f64 {
    let smp = seg.sample(t);
    0.5 * seg.model.m * smp.v * smp.v + seg.model.energy(smp.u - smp.w)
}

impl Observer for SummaryObserver {
    #[inline(always)]
    fn segment(&mut self, seg: &Segment<'_>) -> Result<()> {
        if self.first {
            self.s.energy_start = stored(seg, seg.t0);
            let smp = seg.sample(seg.t0);
            self.start_uw = (smp.u, smp.w);
            self.model = Some(*seg.model);
            self.first = false;
        }
        // Exact integrals over the segment: in closed form for a whole DOPRI5 step under a
        // sampled base (the common case), else Gauss-Legendre 5 on the dense output.
        let (t0, t1) = (seg.t0, seg.t1);
        let len = t1 - t0;
        let m = seg.model;
        let (wi, vi) = match (seg.end, seg.dense, seg.forcing) {
            (Some(_), DenseRef::Dopri5(d), &Forcing::Linear { .. }) => {
                energy_moments(d, seg.forcing.acc(t0), seg.forcing.acc(t0 + len), m.m, m.c)
            }
            _ => energy_gl5(seg, len),
        };
        // The dense-output state at t1: kept for the energy at the end, and the sample there
        // when one falls on t1 (the common case of output at the excitation's sample rate).
        let y_t1 = seg.dense.eval_at(t1);
        {
            let [u, v] = y_t1;
            let w = match seg.mode {
                Mode::Stick => seg.w,
                _ => u - seg.s_frozen,
            };
            self.last = Some((m.m, v, u, w));
        }
        self.s.work_in += wi * len;
        self.s.dissipated_viscous += vi * len;
        if seg.mode != Mode::Stick {
            let (a, b) = (t0.max(self.t_stat), t1.min(self.t_end));
            if b > a {
                self.slip_in += b - a;
            }
            // F w' = sigma sf u' in slip: integral sigma sf (u(t1) - u(t0)) >= 0.
            let u0 = seg.dense.comp(0, seg.dense.theta(t0));
            let u1 = y_t1[0];
            self.s.dissipated_friction += seg.mode.sign() * m.sf * (u1 - u0);
        }
        if let Some((z, start)) = self.harm {
            if t1 > start {
                self.first_harmonic.add(seg, t0.max(start), t1, z);
            }
        }
        while self.next < self.n {
            // From first_sample(fs, t_stat) on: no time comparison with t_stat (a sample at
            // t_stat to within rounding belongs to the window).
            let t = self.t_next;
            if !in_segment(self.next, self.n, t, t1) {
                break;
            }
            self.next += 1;
            self.t_next = sample_time(self.next, self.fs, self.t_end);
            let t = t.min(t1);
            let smp = if t == t1 {
                seg.sample_of(y_t1)
            } else {
                seg.sample(t)
            };
            let z = seg.base_disp(t);
            let s = &mut self.s;
            s.n += 1;
            self.sum_acc += smp.acc;
            self.sum_acc2 += smp.acc * smp.acc;
            self.sum_u += smp.u;
            self.sum_u2 += smp.u * smp.u;
            self.sum_x += smp.u + z;
            if s.n == 1 {
                self.w_first = smp.w;
                self.t_first = t;
            }
            self.w_last = smp.w;
            self.t_last = t;
            s.max_abs_x = s.max_abs_x.max((smp.u + z).abs());
            s.max_abs_u = s.max_abs_u.max(smp.u.abs());
            s.max_abs_force = s.max_abs_force.max(smp.force.abs());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_energy_integrals_match_gauss_legendre() {
        // Against an independent 5-point Gauss-Legendre quadrature over theta (exact for the
        // degree-5 and degree-8 integrands), on 20000 pseudo-random quartic velocity profiles
        // (coefficients of mixed signs and sizes down to 1e-6 of u'_0, as in real steps) and
        // base accelerations; both relative to the sum of the magnitudes of the integrand's
        // terms (the scale of their rounding). Measured: 6.2e-16 (work) and 5.8e-16
        // (viscous); the bound 2e-15 leaves a margin of 3 (a wrong weight, e.g. 1/6 for 1/7,
        // errs by ~1e-2).
        let mut uni = crate::testing::uniform();
        let (mut worst_w, mut worst_v) = (0.0f64, 0.0f64);
        for _ in 0..20_000 {
            let scale = 10f64.powf(-6.0 * uni().abs());
            let y0v = uni();
            let q = [
                [0.0, uni() * scale],
                [0.0, uni() * scale],
                [0.0, uni() * scale * scale],
                [0.0, uni() * scale * scale],
            ];
            let d = Dense {
                t0: 0.0,
                h: 2e-4,
                y0: [0.0, y0v],
                q,
            };
            let (a0, a1) = (50.0 * uni(), 50.0 * uni());
            let (mass, c) = (1.0 + uni().abs(), 0.1 + uni().abs());
            let (w, v) = energy_moments(&d, a0, a1, mass, c);
            let (mut wq, mut vq, mut wmag, mut vmag) = (0.0, 0.0, 0.0, 0.0);
            for (x, wgt) in GL5_X.iter().zip(&GL5_W) {
                let vel = d.comp(1, *x);
                let acc = a0 + (a1 - a0) * x;
                wq += wgt * (-mass * acc * vel);
                vq += wgt * c * vel * vel;
                let vabs = y0v.abs() + q.iter().map(|r| r[1].abs()).sum::<f64>();
                wmag += wgt * mass * acc.abs() * vabs;
                vmag += wgt * c * vabs * vabs;
            }
            worst_w = worst_w.max((w - wq).abs() / wmag);
            worst_v = worst_v.max((v - vq).abs() / vmag);
        }
        assert!(
            worst_w < 2e-15 && worst_v < 2e-15,
            "{worst_w:e} {worst_v:e}"
        );
    }

    #[test]
    fn sample_counts_include_t_end_within_rounding_and_nothing_beyond() {
        // 31 periods at 64 samples per period: t_end fs = 1983.9999999999998 in floating point
        // for omega = 16.11, and 1984 / fs lies one ulp above t_end.
        let per = 2.0 * std::f64::consts::PI / 16.11;
        let (t_end, fs) = (31.0 * per, 64.0 / per);
        assert!(t_end * fs < 1984.0 && 1984.0 / fs > t_end);
        assert_eq!(sample_count(fs, t_end), 1985);
        assert_eq!(sample_time(1984, fs, t_end), t_end);
        assert_eq!(sample_time(1983, fs, t_end), 1983.0 / fs);
        // Over many frequencies and lengths: always n * 64 + 1 samples, the last one at t_end.
        for i in 0..400 {
            let om = 15.0 + 0.0375 * i as f64;
            let per = 2.0 * std::f64::consts::PI / om;
            for n in [1.0, 7.0, 31.0, 200.0] {
                let (t_end, fs) = (n * per, 64.0 / per);
                let c = sample_count(fs, t_end);
                assert_eq!(c, n as u64 * 64 + 1, "{om} {n}");
                assert!(sample_time(c - 1, fs, t_end) <= t_end);
                assert!((sample_time(c - 1, fs, t_end) - t_end).abs() <= 1e-15 * t_end);
            }
        }
        // Not a sample time: t_end fs = 10.5, and 10 - 1e-9 (far beyond rounding): 11 and 10.
        assert_eq!(sample_count(100.0, 0.105), 11);
        assert_eq!(sample_count(1.0, 10.0 - 1e-9), 10);
        assert_eq!(sample_count(3.0, 0.0), 1);
        // The first sample at or after t_start: 0.3 * 10 = 3.0000000000000004 is sample 3.
        assert_eq!(first_sample(10.0, 0.3), 3);
        assert_eq!(first_sample(10.0, 0.31), 4);
        assert_eq!(first_sample(10.0, 0.0), 0);
    }
}
