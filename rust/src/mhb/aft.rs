//! Multi-harmonic balance residual and its exact Jacobian by the alternating frequency-time
//! (AFT) scheme, for `m x'' + c (x' - z') + F(x - z) = 0`, `z = Z sin(theta)`, `theta = omega t`.
//!
//! Unknowns `q` are the Fourier coefficients of the ABSOLUTE motion
//! `x(theta) = c0 + sum_k (a_k sin k theta + b_k cos k theta)` over a [`Layout`] of harmonic
//! orders (odd orders only by default: the symmetric system has no even harmonics; the full set
//! 0..=H with the mean is available). The residual rows are the same projections:
//! `(1/pi) int e sin k theta`, `(1/pi) int e cos k theta`, `(1/2pi) int e` for the mean, where
//! `e` is the equation of motion; so for H = 1 the rows are exactly those of [`crate::hb::Hb1`].
//!
//! Linear terms are exact. The element force `F(u)`, `u = x - z`, is obtained in the time domain
//! by marching the nonlinear-spring Jenkins element over one period (return mapping: stick
//! `F = g(u - w)` with `w` constant, slip `|F| = slip_force` with `w = u -+ d`), then projected
//! with the DFT (plain DFT matrices: at these sizes, 2H+1 <= ~60 coefficients and N <= ~1024
//! samples, one matrix product is cheaper than an FFT plus the reshuffling, and the Jacobian
//! needs the projection matrix anyway).
//!
//! # The march, made exact between samples
//! Besides the N samples the march visits every turning point of `u` (a zero of `u'`, located
//! by safeguarded Newton on the trigonometric polynomial between samples where `u'` changes
//! sign). Between two consecutive visited points `u` is monotone, and for monotone input the
//! Jenkins return mapping is exact (`w_end = max(w, u_end - d)` rising, `min(w, u_end + d)`
//! falling). So the force samples are EXACT samples of the true continuous hysteresis loop; the
//! only AFT error is the aliasing of the non-smooth points of `F`. The slope jumps at the
//! stick->slip transitions (O(N^-2) on their own) are removed by an Euler-Maclaurin correction
//! at the located transition times (with its exact derivative, see `kink_correction`), which
//! leaves O(N^-3) from the curvature jumps (measured: 2e-5, 1e-6, 2e-9..1e-8 slip_force at
//! N = 64, 256, 1024 for H = 1, against 2e-3..6e-3, 5e-5..4e-4, 4e-6..2e-5 without it).
//!
//! # Consistent start, one pass
//! If the element slips at all in the periodic state, then at the global maximum `u_M` of `u`
//! the element is at the end of a positive slip: `w(t_M) = u_M - d` (w only grows during
//! positive slips, where `w = u - d <= u_M - d`, and `|u_M - w| <= d` forces `w >= u_M - d`).
//! So the march starts at the global maximum with `w = u_M - d` and one pass closes the loop
//! exactly: no second pass is needed (the tests compare with a brute-force return mapping
//! marched over three periods from w = 0 on a 2^18-point grid). The start itself is visited
//! last, which closes the loop. It slips iff
//! `u_M - u_m > 2 d`. Otherwise the element is stuck with any constant `w` in
//! `[u_M - d, u_m + d]`; we take the one nearest zero (w = 0 for the symmetric odd-harmonic
//! solutions, matching the single-harmonic closed form).
//!
//! # Exact Jacobian
//! Every visited point `p` has a value `u_p` and a gradient `du_p/dq`: the basis vector at
//! `theta_p` (for a turning point too, since `u'(theta_p) = 0` makes the dependence of
//! `theta_p` on `q` drop out). The state `w` is always `u_anchor -+ d` for the anchor, the last
//! point where the element slipped (or the start). So `dF_j/dq = k(s_j) (phi_j - phi_anchor)` in
//! stick and 0 in slip: the derivative of the march itself, no finite differences. At a sample
//! exactly at a transition the two one-sided derivatives differ; the classification of the
//! march (strict `|s| > d` for slip) picks one side.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

use crate::error::{invalid, Result};
use crate::math::root::newton_bracketed;
use crate::model::element::Element;
use crate::model::params::Isolator;

/// Largest harmonic order accepted.
pub const MAX_ORDER: usize = 200;
/// Largest number of time samples accepted.
pub const MAX_SAMPLES: usize = 1 << 16;

/// Which harmonic orders are balanced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// Harmonic orders k >= 1, ascending.
    pub orders: Vec<usize>,
    /// Is the mean (order 0) included?
    pub mean: bool,
}

impl Layout {
    /// Odd orders 1, 3, ..., <= h (h >= 1).
    pub fn odd(h: usize) -> Result<Self> {
        check_order(h)?;
        Ok(Layout {
            orders: (1..=h).step_by(2).collect(),
            mean: false,
        })
    }

    /// All orders 0 (mean), 1, 2, ..., h.
    pub fn full(h: usize) -> Result<Self> {
        check_order(h)?;
        Ok(Layout {
            orders: (1..=h).collect(),
            mean: true,
        })
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        2 * self.orders.len() + usize::from(self.mean)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Highest order.
    pub fn max_order(&self) -> usize {
        self.orders.last().copied().unwrap_or(0)
    }

    /// Offset of the first sine coefficient (1 if the mean is present).
    pub fn offset(&self) -> usize {
        usize::from(self.mean)
    }

    /// Index of the sine coefficient of order k, if present.
    pub fn sin_index(&self, k: usize) -> Option<usize> {
        self.orders
            .iter()
            .position(|&o| o == k)
            .map(|i| self.offset() + 2 * i)
    }

    /// Writes the basis values at theta into `out` (length len()), the sines and cosines by the
    /// recurrence of [`Layout::for_each_order`] (a few ulps; the sample tables of [`Mhb`] take
    /// one `sin_cos` per order instead, once).
    pub fn basis(&self, theta: f64, out: &mut [f64]) {
        let off = self.offset();
        if self.mean {
            out[0] = 1.0;
        }
        self.for_each_order(theta, |i, _, s, c| {
            (out[off + 2 * i], out[off + 2 * i + 1]) = (s, c);
        });
    }

    /// Calls `f(i, k, sin k theta, cos k theta)` for each order k (index i) in turn. One sine and
    /// cosine per eight orders; the orders between by the angle-addition recurrence, a rotation
    /// by the step to the next order (the first order's own angle for a step equal to it, its
    /// double angle for twice it: the odd and the full layouts take one `sin_cos` per eight
    /// orders). Each rotation adds a few ulps of absolute rounding, at most 7 in a row.
    #[inline]
    fn for_each_order(&self, theta: f64, mut f: impl FnMut(usize, f64, f64, f64)) {
        let mut prev = (0usize, 0.0f64, 1.0f64); // (order, sine, cosine) of the last one
        let mut first = (0usize, 0.0f64, 1.0f64);
        let mut rot = (0usize, 0.0f64, 1.0f64); // (step, sine, cosine) of the last rotation
        for (i, &k) in self.orders.iter().enumerate() {
            let (s, c) = if i % 8 == 0 {
                (k as f64 * theta).sin_cos()
            } else {
                let d = k - prev.0;
                if d != rot.0 {
                    let (s1, c1) = (first.1, first.2);
                    rot = if d == first.0 {
                        (d, s1, c1)
                    } else if d == 2 * first.0 {
                        (d, 2.0 * s1 * c1, (c1 - s1) * (c1 + s1))
                    } else {
                        let (sd, cd) = (d as f64 * theta).sin_cos();
                        (d, sd, cd)
                    };
                }
                let (sp, cp) = (prev.1, prev.2);
                (sp * rot.2 + cp * rot.1, cp * rot.2 - sp * rot.1)
            };
            if i == 0 {
                first = (k, s, c);
            }
            prev = (k, s, c);
            f(i, k as f64, s, c);
        }
    }

    /// Value, first and second theta-derivatives of the polynomial with coefficients q.
    pub fn eval3(&self, q: &[f64], theta: f64) -> (f64, f64, f64) {
        let off = self.offset();
        let mut v = if self.mean { q[0] } else { 0.0 };
        let (mut d1, mut d2) = (0.0, 0.0);
        self.for_each_order(theta, |i, kf, s, c| {
            let (a, b) = (q[off + 2 * i], q[off + 2 * i + 1]);
            v += a * s + b * c;
            d1 += kf * (a * c - b * s);
            d2 -= kf * kf * (a * s + b * c);
        });
        (v, d1, d2)
    }
}

fn check_order(h: usize) -> Result<()> {
    if (1..=MAX_ORDER).contains(&h) {
        Ok(())
    } else {
        invalid(
            "harmonics",
            h as f64,
            "1 <= harmonics <= 200 (highest harmonic order)",
        )
    }
}

/// The documented rule for the number of time samples per period from the highest harmonic
/// order H: `N = max(128, 2^ceil(log2(16 H)))`.
///
/// Why: the samples of `F` are exact and the slope jumps are corrected (see the module docs),
/// so the AFT error decays like N^-3 (measured in `tests/test_mhb.py`). Nyquist needs N > 2H
/// and a product of two H-harmonic signals N > 3H without aliasing into the balanced orders;
/// 16 samples per period of the highest harmonic, and at least 128, keep the AFT error of the
/// H = 1 coefficients below ~1e-5 slip_force (7e-6 at N = 128 measured), far below the 1e-3
/// accuracy of the physical comparisons. Every branch point reports the residual re-evaluated
/// with 2N samples ([`Mhb::sampling_error`]), so convergence in N is checked, not assumed.
pub fn default_samples(h: usize) -> usize {
    let n = (16 * h.max(1)).next_power_of_two();
    n.clamp(128, MAX_SAMPLES)
}

/// Drift data of a kink correction: the input's drift per radian and the drift derivative of the
/// anchor's u.
#[derive(Debug, Clone, Copy)]
struct KinkDrift {
    dr: f64,
    ga_d: f64,
}

/// Kind of a visited point of the march.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Visit {
    Sample(usize),
    Turn(usize),
}

/// Result of the march of the element over one period.
#[derive(Debug, Clone)]
pub struct March {
    /// Force samples F_j [N] and dF_j/dq (N x n).
    pub f: Vec<f64>,
    pub dfdq: DMatrix<f64>,
    /// The element never slips.
    pub stuck: bool,
    pub slip_samples: usize,
    /// Slip phases per period (stick -> slip transitions; 0 when stuck): piecewise constant
    /// along a branch, it changes at a corner of the residual.
    pub slip_phases: usize,
    /// The phases' directions in march order as binary digits after a leading 1 (1: upward),
    /// e.g. 0b110 for an upward then a downward slip (1 when stuck; the first 63 phases).
    pub slip_code: u64,
    /// max and min of u over the period [m].
    pub u_max: f64,
    pub u_min: f64,
    /// Trapezoid corrections of the projected coefficients for the kinks at the stick->slip
    /// transitions [N], and their q-derivatives (n x n).
    pub corr: DVector<f64>,
    pub dcorr: DMatrix<f64>,
    /// Mean slip over the samples [m] and its q-gradient.
    pub w_mean: f64,
    pub dw_mean: Vec<f64>,
    /// dF_j/d(drift) [N/m] (N) and the drift derivative of `corr` (n): the derivatives with
    /// respect to the drift per cycle of [`Mhb::march_drift`] (zero-drift march: unused).
    pub dfdd: Vec<f64>,
    pub dcorr_dd: DVector<f64>,
}

/// Slip thresholds of the element: it sticks while `s_dn <= s <= s_up` (spring stretch, m),
/// i.e. while `f_dn <= g(s) <= f_up` (N). Symmetric without a static load:
/// `(-d, d, -slip_force, slip_force)`; with a static load `L` carried by the contact,
/// `f_dn = L - slip_force`, `f_up = L + slip_force`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub s_dn: f64,
    pub s_up: f64,
    pub f_dn: f64,
    pub f_up: f64,
}

impl Thresholds {
    /// The thresholds of `iso` with the static load `load` [N], `0 <= load < slip_force`.
    pub fn new(iso: &Isolator, load: f64) -> Result<Self> {
        let sf = iso.slip_force;
        if !(load.is_finite() && load >= 0.0 && (load < sf || !sf.is_finite())) {
            let allowed =
                "0 <= static_load < slip_force [N] (the contact must hold the load at rest)";
            return invalid("static_load", load, allowed);
        }
        if !sf.is_finite() {
            return Ok(Thresholds {
                s_dn: f64::NEG_INFINITY,
                s_up: f64::INFINITY,
                f_dn: f64::NEG_INFINITY,
                f_up: f64::INFINITY,
            });
        }
        let d = crate::model::element::slip_deflection(iso)?;
        if load == 0.0 {
            return Ok(Thresholds {
                s_dn: -d,
                s_up: d,
                f_dn: -sf,
                f_up: sf,
            });
        }
        // g is odd and increasing: g^-1(L + sf) and -g^-1(sf - L)
        let up = crate::model::element::slip_deflection(&Isolator {
            slip_force: sf + load,
            ..*iso
        })?;
        let dn = crate::model::element::slip_deflection(&Isolator {
            slip_force: sf - load,
            ..*iso
        })?;
        Ok(Thresholds {
            s_dn: -dn,
            s_up: up,
            f_dn: load - sf,
            f_up: load + sf,
        })
    }
}

/// Residual, Jacobian and element summary at one point.
#[derive(Debug, Clone)]
pub struct MhbEval {
    /// Residual rows [N] (layout order).
    pub r: DVector<f64>,
    /// dR/dq [N/m] (n x n) with dR/domega [N s/rad] as the last column (n x (n+1)).
    pub jac: DMatrix<f64>,
    /// True when the element never slips over the period.
    pub stuck: bool,
    /// Number of force samples in slip.
    pub slip_samples: usize,
    /// Slip phases per period (0 when stuck) and their directions ([`March::slip_code`]).
    pub slip_phases: usize,
    pub slip_code: u64,
    /// max u, min u over the period [m] (at the turning points).
    pub u_max: f64,
    pub u_min: f64,
}

/// Multi-harmonic balance of one isolator under one base amplitude, with its sampling tables.
#[derive(Debug, Clone)]
pub struct Mhb {
    iso: Isolator,
    z: f64,
    c: f64,
    d: f64,
    thr: Thresholds,
    layout: Layout,
    n: usize,
    /// Basis values at the samples, N x n (row j: phi(theta_j)).
    phi: DMatrix<f64>,
    /// theta-derivatives of the basis at the samples, N x n.
    dphi: DMatrix<f64>,
    /// Projection, n x N: coefficients of a sampled signal.
    proj: DMatrix<f64>,
}

impl Mhb {
    /// `z`: base amplitude [m] in (0, inf); `layout`: balanced orders; `samples`: N per period,
    /// at least 2 max_order + 2 and at most 65536 (use [`default_samples`]).
    pub fn new(iso: &Isolator, z: f64, layout: Layout, samples: usize) -> Result<Self> {
        if !(z.is_finite() && z > 0.0) {
            return invalid("Z", z, "0 < Z < inf [m] (base amplitude)");
        }
        if layout.is_empty() || layout.max_order() > MAX_ORDER {
            return invalid(
                "harmonics",
                layout.max_order() as f64,
                "1 <= harmonics <= 200 (highest harmonic order)",
            );
        }
        let nmin = 2 * layout.max_order() + 2;
        if samples < nmin.max(8) || samples > MAX_SAMPLES {
            return invalid(
                "samples",
                samples as f64,
                "max(8, 2 H + 2) <= samples <= 65536 (time samples per period)",
            );
        }
        let el = Element::new(iso)?;
        let nc = layout.len();
        let mut phi = DMatrix::zeros(samples, nc);
        let mut dphi = DMatrix::zeros(samples, nc);
        let mut proj = DMatrix::zeros(nc, samples);
        let mut row = vec![0.0; nc];
        for j in 0..samples {
            let th = 2.0 * PI * j as f64 / samples as f64;
            // the tables once, each order by its own sin_cos (within an ulp)
            if layout.mean {
                row[0] = 1.0;
            }
            let off = layout.offset();
            for (i, &k) in layout.orders.iter().enumerate() {
                (row[off + 2 * i], row[off + 2 * i + 1]) = (k as f64 * th).sin_cos();
            }
            for (c, v) in row.iter().enumerate() {
                phi[(j, c)] = *v;
                let w = if layout.mean && c == 0 { 1.0 } else { 2.0 };
                proj[(c, j)] = w * v / samples as f64;
            }
            for (i, &k) in layout.orders.iter().enumerate() {
                let kf = k as f64;
                // d/dtheta: sin -> k cos, cos -> -k sin
                dphi[(j, off + 2 * i)] = kf * row[off + 2 * i + 1];
                dphi[(j, off + 2 * i + 1)] = -kf * row[off + 2 * i];
            }
        }
        let d = el.slip_deflection();
        Ok(Mhb {
            iso: *iso,
            z,
            c: iso.c(),
            d,
            thr: Thresholds {
                s_dn: -d,
                s_up: d,
                f_dn: -iso.slip_force,
                f_up: iso.slip_force,
            },
            layout,
            n: samples,
            phi,
            dphi,
            proj,
        })
    }

    crate::model::balance_accessors!();
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    pub fn samples(&self) -> usize {
        self.n
    }
    /// Projection matrix (n x N): coefficients of a sampled signal.
    pub(crate) fn projection(&self) -> &DMatrix<f64> {
        &self.proj
    }
    /// Basis values at the samples (N x n).
    pub(crate) fn basis_samples(&self) -> &DMatrix<f64> {
        &self.phi
    }
    /// The slip thresholds of the march.
    pub fn thresholds(&self) -> Thresholds {
        self.thr
    }
    /// The same balance with the static load `load` [N] carried by the contact (asymmetric
    /// thresholds, see [`Thresholds::new`]).
    pub fn with_static_load(mut self, load: f64) -> Result<Self> {
        self.thr = Thresholds::new(&self.iso, load)?;
        Ok(self)
    }
    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.layout.len()
    }
    pub fn is_empty(&self) -> bool {
        self.layout.is_empty()
    }

    /// Coefficients of the relative motion u = x - z.
    pub fn relative(&self, q: &[f64]) -> Vec<f64> {
        let mut u = q.to_vec();
        if let Some(i) = self.layout.sin_index(1) {
            u[i] -= self.z;
        }
        u
    }

    /// Element force samples F_j [N] and dF_j/dq (N x n) over one period of the steady loop.
    pub fn march(&self, q: &[f64]) -> March {
        self.march_drift(q, 0.0)
    }

    /// [`march`](Self::march) under the drifting input `u(theta) = u_p(theta) + delta theta /
    /// (2 pi)` (`u_p` from `q`, `delta` [m] the drift per cycle): the steady state in which the
    /// stretch `s = u - w` is periodic and the slider slips by `delta` per cycle.
    ///
    /// Consistent start with drift: for `delta < 0` the element is at the end of a negative
    /// slip (`w = u - s_dn`) at the global minimum `u_m` of `u` over one period. That point is a
    /// record low (u was higher at every earlier time, since `u(theta - 2 pi) = u(theta) -
    /// delta`); if the last negative slip before it was at theta_1, `w >= u(theta_1) - s_dn >
    /// u_m - s_dn` (w only grows in between), against `w <= u_m - s_dn` (s >= s_dn): so `w =
    /// u_m - s_dn` there. `delta > 0` mirrors it at the maximum; `delta = 0` is the periodic
    /// case of the module docs. `dfdd`, `dcorr_dd` are the exact delta-derivatives (a visited
    /// point at unwrapped angle theta has du/ddelta = theta / (2 pi)).
    pub fn march_drift(&self, q: &[f64], delta: f64) -> March {
        self.march_with(q, delta, true)
    }

    /// [`march`](Self::march) without the derivatives: the force samples, the kink corrections
    /// and the summary, bit for bit as the full march has them; `dfdq` has no rows and `dcorr`,
    /// `dw_mean`, `dfdd`, `dcorr_dd` are zero (the residual alone needs none of them).
    pub(crate) fn march_values(&self, q: &[f64]) -> March {
        self.march_with(q, 0.0, false)
    }

    /// The march under the drift `delta`, with the q- and delta-derivatives when `jac`.
    fn march_with(&self, q: &[f64], delta: f64, jac: bool) -> March {
        let n = self.n;
        let nc = self.layout.len();
        let uq = self.relative(q);
        let lay = &self.layout;
        let dr = delta / (2.0 * PI);
        let thr = self.thr;
        // samples of u and u'
        let uqv = DVector::from_column_slice(&uq);
        let h = 2.0 * PI / n as f64;
        let us: Vec<f64> = (&self.phi * &uqv)
            .iter()
            .enumerate()
            .map(|(j, v)| v + dr * (j as f64 * h))
            .collect();
        let dus: Vec<f64> = (&self.dphi * &uqv).iter().map(|v| v + dr).collect();
        // turning points between samples: a sign change of u' (one turn), or, without one, a
        // pair hidden in one interval (|u'| has an interior minimum, located as the zero of
        // u'', where u' changes sign); safeguarded Newton on the trigonometric polynomial.
        // Missing a hidden pair would make w jump when the pair moves apart across a sample.
        let mut uq2 = uq.clone();
        for (i, &k) in lay.orders.iter().enumerate() {
            let k2 = (k * k) as f64;
            uq2[lay.offset() + 2 * i] *= -k2;
            uq2[lay.offset() + 2 * i + 1] *= -k2;
        }
        if lay.mean {
            uq2[0] = 0.0;
        }
        let d2us: Vec<f64> = (&self.phi * DVector::from_column_slice(&uq2))
            .iter()
            .copied()
            .collect();
        let mut turns: Vec<(f64, f64)> = Vec::new(); // (theta, u)
        let mut turn_after: Vec<[Option<usize>; 2]> = vec![[None, None]; n];
        // value and theta-derivative of the drifting input
        let ev = |th: f64| -> (f64, f64) {
            let (v, d1, _) = lay.eval3(&uq, th);
            (v + dr * th, d1 + dr)
        };
        // root of the `deriv`-th theta-derivative (1: u', 2: u'') on [lo, hi] with a sign change
        let root = |deriv: usize, lo: f64, hi: f64, flo: f64, guess: f64| -> f64 {
            let th = if guess > lo && guess < hi {
                guess
            } else {
                0.5 * (lo + hi)
            };
            // the largest double below 1e-15: the bracket test `hi - lo < 1e-15`
            let width = f64::from_bits(1e-15f64.to_bits() - 1);
            newton_bracketed(th, (lo, hi), flo, width, |th| {
                let (_, d1, d2) = lay.eval3(&uq, th);
                if deriv == 1 {
                    (d1 + dr, d2)
                } else {
                    // the third derivative by a central difference of u'' steers the bisection
                    let e = 1e-7;
                    (
                        d2,
                        (lay.eval3(&uq, th + e).2 - lay.eval3(&uq, th - e).2) / (2.0 * e),
                    )
                }
            })
        };
        // Certainly stuck without a slip offset (|u| < d everywhere, with the sampled extremes
        // widened by twice the interpolation bound max|u''| h^2 / 8): the turning points are
        // not needed (F = g(u) at the samples, w = 0), which saves most of the march there.
        let (smax, smin) = us
            .iter()
            .fold((f64::NEG_INFINITY, f64::INFINITY), |(a, b), &v| {
                (a.max(v), b.min(v))
            });
        let bound = 2.0 * d2us.iter().fold(0.0f64, |m, v| m.max(v.abs())) * h * h / 8.0;
        let surely_stuck = delta == 0.0
            && (!thr.s_up.is_finite() || (smax + bound < thr.s_up && smin - bound > thr.s_dn));
        for j in 0..n {
            if surely_stuck {
                break;
            }
            let j1 = (j + 1) % n;
            let (a, b) = (dus[j], dus[j1]);
            let (lo, hi) = (j as f64 * h, (j + 1) as f64 * h);
            if a == 0.0 {
                turn_after[j][0] = Some(turns.len());
                turns.push((lo, us[j]));
            } else if a * b < 0.0 {
                let th = root(1, lo, hi, a, lo - a * (hi - lo) / (b - a));
                turn_after[j][0] = Some(turns.len());
                turns.push((th, ev(th).0));
            } else if b != 0.0 && d2us[j] * a < 0.0 && d2us[j1] * a > 0.0 {
                // |u'| falls then rises inside: is there a pair of turns?
                let te = root(2, lo, hi, d2us[j], f64::NAN);
                let d1e = ev(te).1;
                if d1e * a < 0.0 {
                    let t1 = root(1, lo, te, a, f64::NAN);
                    let t2 = root(1, te, hi, d1e, f64::NAN);
                    turn_after[j][0] = Some(turns.len());
                    turns.push((t1, ev(t1).0));
                    turn_after[j][1] = Some(turns.len());
                    turns.push((t2, ev(t2).0));
                }
            }
        }
        let dfdd = vec![0.0; n];
        let mut f = vec![0.0; n];
        // global extremes (over samples and turning points)
        let (mut imax, mut umax) = (Visit::Sample(0), us[0]);
        let (mut imin, mut umin) = (Visit::Sample(0), us[0]);
        for (j, &v) in us.iter().enumerate() {
            if v > umax {
                (imax, umax) = (Visit::Sample(j), v);
            }
            if v < umin {
                (imin, umin) = (Visit::Sample(j), v);
            }
        }
        for (i, &(_, v)) in turns.iter().enumerate() {
            if v > umax {
                (imax, umax) = (Visit::Turn(i), v);
            }
            if v < umin {
                (imin, umin) = (Visit::Turn(i), v);
            }
        }
        let grad = |v: Visit, out: &mut [f64]| match v {
            Visit::Sample(j) => {
                for (c, o) in out.iter_mut().enumerate().take(nc) {
                    *o = self.phi[(j, c)];
                }
            }
            Visit::Turn(i) => lay.basis(turns[i].0, out),
        };
        let angle = |v: Visit| match v {
            Visit::Sample(j) => j as f64 * h,
            Visit::Turn(i) => turns[i].0,
        };
        let mut ga = vec![0.0; nc];
        let mut row = vec![0.0; nc];
        let slips = thr.s_up.is_finite() && (delta != 0.0 || umax - umin > thr.s_up - thr.s_dn);
        if !slips {
            // stuck: constant w nearest zero within [umax - s_up, umin - s_dn]
            let (w, anchor) =
                if !thr.s_up.is_finite() || (umax - thr.s_up <= 0.0 && 0.0 <= umin - thr.s_dn) {
                    (0.0, None)
                } else if umax - thr.s_up > 0.0 {
                    (umax - thr.s_up, Some(imax))
                } else {
                    (umin - thr.s_dn, Some(imin))
                };
            if let Some(a) = anchor {
                grad(a, &mut ga);
            }
            let mut ks = vec![0.0; n];
            for j in 0..n {
                (f[j], ks[j]) = self.iso.force_and_stiffness(us[j] - w);
            }
            // every entry written once: no zeroed N x n block first
            let rows = if jac { n } else { 0 };
            let dfdq = DMatrix::from_fn(rows, nc, |j, c| ks[j] * (self.phi[(j, c)] - ga[c]));
            return March {
                f,
                dfdq,
                stuck: true,
                slip_samples: 0,
                slip_phases: 0,
                slip_code: 1,
                u_max: umax,
                u_min: umin,
                corr: DVector::zeros(nc),
                dcorr: DMatrix::zeros(nc, nc),
                w_mean: w,
                dw_mean: ga.clone(),
                dfdd,
                dcorr_dd: DVector::zeros(nc),
            };
        }
        let mut dfdq = DMatrix::zeros(if jac { n } else { 0 }, nc);
        let mut dfdd = dfdd;
        // slipping: start at the global maximum with w = umax - s_up (at the minimum with
        // w = umin - s_dn for a negative drift, see `march_drift`)
        let istart = if delta < 0.0 { imin } else { imax };
        let mut w = if delta < 0.0 {
            umin - thr.s_dn
        } else {
            umax - thr.s_up
        };
        let mut anchor = istart;
        grad(anchor, &mut ga);
        // drift derivative of the anchor's u (unwrapped angle / 2 pi)
        let mut ga_d = angle(istart) / (2.0 * PI);
        // visiting order, starting right after the start and ending with it
        let turns_of =
            |j: usize| -> Vec<usize> { turn_after[j].iter().flatten().copied().collect() };
        let mut order: Vec<Visit> = Vec::with_capacity(n + turns.len());
        let (js, k_start) = match istart {
            Visit::Sample(j0) => (j0, None),
            Visit::Turn(it) => {
                let js = turn_after
                    .iter()
                    .position(|t| t.contains(&Some(it)))
                    .unwrap_or(0);
                let k = turns_of(js).iter().position(|&x| x == it).unwrap_or(0);
                (js, Some(k))
            }
        };
        let first = turns_of(js);
        let skip = k_start.map_or(0, |k| k + 1);
        order.extend(first.iter().skip(skip).map(|&i| Visit::Turn(i)));
        for step in 1..=n {
            let j = (js + step) % n;
            order.push(Visit::Sample(j));
            let ts = turns_of(j);
            let upto = if step == n {
                // the interval of the start: only the turns before it (none for a sample start)
                k_start.unwrap_or(0)
            } else {
                ts.len()
            };
            order.extend(ts.iter().take(upto).map(|&i| Visit::Turn(i)));
        }
        if let Visit::Turn(it) = istart {
            // the start closes the loop: visiting it applies the kink correction of a slip arc
            // that ends there without containing a sample (w = u_start - s_bound is restored)
            order.push(Visit::Turn(it));
        }
        let mut slip_count = 0;
        let (mut slip_phases, mut slip_code) = (0, 1u64);
        let (mut w_sum, mut dw_sum) = (0.0, vec![0.0; nc]);
        let mut corr = DVector::zeros(nc);
        let mut dcorr = DMatrix::zeros(nc, nc);
        let mut dcorr_dd = DVector::zeros(nc);
        // march order is increasing theta; keep it unwrapped for the transition search
        let mut th_prev = angle(istart);
        let mut in_stick = false; // the start is the end of a slip
        let unwrap = |th: f64, prev: f64| -> f64 {
            let mut t = th;
            let mut guard = 0;
            while t < prev - 1e-12 && guard < 4 {
                t += 2.0 * PI;
                guard += 1;
            }
            t
        };
        // the input at the unwrapped angle `t` of a point stored at `th` in [0, 2 pi)
        let shifted = |v: f64, th: f64, t: f64| -> f64 {
            if delta == 0.0 {
                v
            } else {
                v + delta * ((t - th) / (2.0 * PI)).round()
            }
        };
        let kink = KinkDrift { dr, ga_d: 0.0 };
        // a slip from `anchor` at the unwrapped angle `th` (input `v`) on the threshold
        // stretch `sb`: the kink correction of the stick arc it ends (through `th_end`, the
        // angle where the slip ends, evaluated only then), then the slider follows the input
        macro_rules! slip_at {
            ($at:expr, $th:expr, $v:expr, $sb:expr, $th_end:expr) => {
                if in_stick {
                    if slip_phases < 63 {
                        slip_code = slip_code << 1 | u64::from($sb == thr.s_up);
                    }
                    slip_phases += 1;
                    self.kink_correction(
                        &uq,
                        [th_prev, $th, $th_end],
                        (w + $sb, $sb),
                        (&ga, jac),
                        KinkDrift { ga_d, ..kink },
                        &mut corr,
                        &mut dcorr,
                        &mut dcorr_dd,
                    );
                }
                w = $v - $sb;
                anchor = $at;
                if jac {
                    grad(anchor, &mut ga);
                }
                ga_d = $th / (2.0 * PI);
            };
        }
        // if the start is a sample, it is processed last (it closes the loop); if it is a turn,
        // the sample after it is processed first.
        for visit in order {
            let j = match visit {
                Visit::Sample(j) => j,
                Visit::Turn(i) => {
                    let th_t = unwrap(turns[i].0, th_prev);
                    let v = shifted(turns[i].1, turns[i].0, th_t);
                    let s = v - w;
                    if s > thr.s_up || s < thr.s_dn {
                        let sb = if s > thr.s_up { thr.s_up } else { thr.s_dn };
                        slip_at!(Visit::Turn(i), th_t, v, sb, th_t);
                    }
                    // after a turning point u reverses: the element sticks
                    in_stick = true;
                    th_prev = th_t;
                    continue;
                }
            };
            // sample j
            // (the start sample, if the extreme is a sample, comes last: s is at or beyond the
            // threshold there, and it slips unless exactly on it, when g = the threshold force
            // either way)
            let th_j = unwrap(j as f64 * h, th_prev);
            let uj = shifted(us[j], j as f64 * h, th_j);
            let s = uj - w;
            if s > thr.s_up || s < thr.s_dn {
                let (sb, fb) = if s > thr.s_up {
                    (thr.s_up, thr.f_up)
                } else {
                    (thr.s_dn, thr.f_dn)
                };
                // the slip lasts until the next turning point of u
                let th_end = || {
                    (0..n)
                        .find_map(|m| turn_after[(j + m) % n][0])
                        .map_or(th_j + 2.0 * PI, |i| unwrap(turns[i].0, th_j))
                };
                slip_at!(Visit::Sample(j), th_j, uj, sb, th_end());
                f[j] = fb;
                slip_count += 1;
                in_stick = false;
                // dF/dq = 0 (row stays zero)
            } else {
                let (g, k) = self.iso.force_and_stiffness(s);
                f[j] = g;
                if jac {
                    grad(Visit::Sample(j), &mut row);
                    for c in 0..nc {
                        dfdq[(j, c)] = k * (row[c] - ga[c]);
                    }
                    dfdd[j] = k * (th_j / (2.0 * PI) - ga_d);
                }
                in_stick = true;
            }
            w_sum += w;
            if jac {
                for (a, b) in dw_sum.iter_mut().zip(&ga) {
                    *a += b;
                }
            }
            th_prev = th_j;
        }
        March {
            f,
            dfdq,
            stuck: false,
            slip_samples: slip_count,
            slip_phases,
            slip_code,
            u_max: umax,
            u_min: umin,
            corr,
            dcorr,
            w_mean: w_sum / n as f64,
            dw_mean: dw_sum.iter().map(|v| v / n as f64).collect(),
            dfdd,
            dcorr_dd,
        }
    }
    /// Trapezoid correction for the slope jump of F at a stick->slip transition between the
    /// visited points at `th0 < th1` (u monotone there), where `u(theta_s) = target`.
    ///
    /// For a slope jump `Delta` of the integrand at `theta_s` in the sample panel
    /// `[theta_l, theta_r]`, the periodic trapezoid rule errs by `K Delta` + O(h^3),
    /// `K = (theta_s - theta_l)(theta_r - theta_s)/2 - h^2/12` (Euler-Maclaurin with the
    /// periodic Bernoulli polynomial B2). Here
    /// `Delta_c = -k(d) u'(theta_s) phi_c(theta_s)` (F' = k u' in stick, 0 in slip), so the
    /// coefficient gains `(w_c / 2 pi) K k(d) u'(theta_s) phi_c(theta_s)`; this lifts the AFT
    /// error from O(N^-2) to O(N^-3). Its derivative is exact: with `w = target -+ d` moving with
    /// the anchor (gradient `ga`), `dtheta_s/dq = (ga - phi(theta_s)) / u'(theta_s)`.
    ///
    /// `sb` is the threshold stretch reached (`k(d)` above is `k(sb)`); with a drifting input
    /// (`drift.dr` per radian, the anchor's drift derivative `drift.ga_d`), `u` carries
    /// `dr theta` and the drift derivative goes to `dcorr_dd`.
    #[allow(clippy::too_many_arguments)]
    fn kink_correction(
        &self,
        uq: &[f64],
        [th0, th1, th_end]: [f64; 3],
        (target, sb): (f64, f64),
        (ga, jac): (&[f64], bool),
        drift: KinkDrift,
        corr: &mut DVector<f64>,
        dcorr: &mut DMatrix<f64>,
        dcorr_dd: &mut DVector<f64>,
    ) {
        let lay = &self.layout;
        let nc = lay.len();
        let h = 2.0 * PI / self.n as f64;
        let dr = drift.dr;
        let ev3 = |th: f64| -> (f64, f64, f64) {
            let (v, d1, d2) = lay.eval3(uq, th);
            (v + dr * th, d1 + dr, d2)
        };
        // bracketed Newton on u(theta) - target (u monotone on [th0, th1])
        let (lo, hi) = (th0, th1);
        let f_lo = ev3(lo).0 - target;
        let f_hi = ev3(hi).0 - target;
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        let mut th = if f_lo * f_hi > 0.0 {
            // the march saw the transition inside [th0, th1]; without a sign change the root
            // sits at an end point up to rounding (a transition exactly at a sample)
            if f_lo.abs() <= f_hi.abs() {
                lo
            } else {
                hi
            }
        } else {
            lo - f_lo * (hi - lo) / (f_hi - f_lo)
        };
        if f_lo * f_hi <= 0.0 {
            th = newton_bracketed(th, (lo, hi), f_lo, 1e-15, |th| {
                let (v, d1, _) = ev3(th);
                (v - target, d1)
            });
        }
        let (_, u1, u2) = ev3(th);
        if u1 == 0.0 || !u1.is_finite() {
            return;
        }
        let l = (th / h).floor();
        let (tl, tr) = (l * h, (l + 1.0) * h);
        // Peano kernel of the panel minus the global h^2/12 term of the periodic rule
        // (Euler-Maclaurin: T - I = Delta h^2 (alpha (1 - alpha) / 2 - 1/12))
        let kk = 0.5 * (th - tl) * (tr - th) - h * h / 12.0;
        let dk = 0.5 * (tl + tr - 2.0 * th);
        let kd = self.iso.stiffness(sb.abs());
        let mut phi = vec![0.0; nc];
        let mut dphi = vec![0.0; nc];
        lay.basis(th, &mut phi);
        let off = lay.offset();
        for (i, &k) in lay.orders.iter().enumerate() {
            let kf = k as f64;
            dphi[off + 2 * i] = kf * phi[off + 2 * i + 1];
            dphi[off + 2 * i + 1] = -kf * phi[off + 2 * i];
        }
        // Blend for short slip arcs: the correction models an isolated slope jump; when the
        // slip arc delta = theta_end - theta_s (up to the turning point that ends the slip) is
        // shorter than a panel, the kink and the curvature jump at the turn are not separated
        // and, near slip onset, u'(theta_s) ~ sqrt(U - d) would give the residual a square-root
        // slope. rho = r/(1 + r), r = (delta/h)^2 ~ (U - d) keeps the residual C1 at the onset
        // and differs from 1 by O(h^2/delta^2) (O(h^4) overall) once the arc is resolved.
        let delta = (th_end - th).max(0.0);
        let r = (delta / h).powi(2);
        let rho = r / (1.0 + r);
        let wc = |c: usize| if lay.mean && c == 0 { 1.0 } else { 2.0 } / (2.0 * PI);
        if !jac {
            for c in 0..nc {
                let g = kk * kd * u1 * phi[c];
                corr[c] += wc(c) * rho * g;
            }
            return;
        }
        let drho_dr = 1.0 / ((1.0 + r) * (1.0 + r));
        let (_, _, ut2) = ev3(th_end);
        let mut phi_t = vec![0.0; nc];
        lay.basis(th_end, &mut phi_t);
        let mut dphi_t = vec![0.0; nc];
        for (i, &k) in lay.orders.iter().enumerate() {
            let kf = k as f64;
            dphi_t[off + 2 * i] = kf * phi_t[off + 2 * i + 1];
            dphi_t[off + 2 * i + 1] = -kf * phi_t[off + 2 * i];
        }
        // dtheta_s/dq_m and drho/dq_m do not depend on the row c: once per column
        let mut dth_m = vec![0.0; nc];
        let mut drho_m = vec![0.0; nc];
        for m in 0..nc {
            let dth = (ga[m] - phi[m]) / u1;
            // theta_end: u'(theta_end) = 0 -> dtheta_end/dq = -phi'(theta_end) / u''
            let dth_end = if ut2 != 0.0 && delta > 0.0 {
                -dphi_t[m] / ut2
            } else {
                0.0
            };
            dth_m[m] = dth;
            drho_m[m] = drho_dr * 2.0 * delta / (h * h) * (dth_end - dth);
        }
        for c in 0..nc {
            let wcc = wc(c);
            let g = kk * kd * u1 * phi[c];
            corr[c] += wcc * rho * g;
            // d/dtheta_s of K k u' phi_c
            let a = kd * (dk * u1 * phi[c] + kk * u2 * phi[c] + kk * u1 * dphi[c]);
            let kkp = kd * kk * phi[c];
            for m in 0..nc {
                let dg = a * dth_m[m] + kkp * dphi[m];
                dcorr[(c, m)] += wcc * (rho * dg + g * drho_m[m]);
            }
            // drift: dtheta_s = (ga_d - theta_s / 2 pi) / u', du'/ddelta = 1 / 2 pi,
            // dtheta_end = -(1 / 2 pi) / u''(theta_end)
            let tau = 1.0 / (2.0 * PI);
            let dth = (drift.ga_d - th * tau) / u1;
            let dg = a * dth + kd * kk * phi[c] * tau;
            let dth_end = if ut2 != 0.0 && delta > 0.0 {
                -tau / ut2
            } else {
                0.0
            };
            let drho = drho_dr * 2.0 * delta / (h * h) * (dth_end - dth);
            dcorr_dd[c] += wcc * (rho * dg + g * drho);
        }
    }

    /// Residual and Jacobian (with d/domega as the last column) at coefficients `q` [m] and
    /// frequency `omega` [rad/s].
    pub fn eval(&self, q: &[f64], omega: f64) -> Result<MhbEval> {
        let nc = self.layout.len();
        if q.len() != nc {
            return invalid(
                "q",
                q.len() as f64,
                "len(q) = number of unknowns of the harmonic layout",
            );
        }
        if !(omega.is_finite() && omega > 0.0) || q.iter().any(|v| !v.is_finite()) {
            return invalid(
                "omega",
                omega,
                "0 < omega < inf [rad/s] with finite coefficients",
            );
        }
        let mr = self.march(q);
        let (stuck, slip_samples) = (mr.stuck, mr.slip_samples);
        let (slip_phases, slip_code) = (mr.slip_phases, mr.slip_code);
        let (u_max, u_min) = (mr.u_max, mr.u_min);
        let r = self.residual_of(&mr, q, omega);
        let mut jf = &self.proj * mr.dfdq + &mr.dcorr;
        if self.layout.mean && !stuck {
            // Gauge of the free slider offset: in stick-slip, shifting u by a constant shifts w
            // by the same and leaves F unchanged (errata item 14), so the mean column of dR/dq
            // vanishes and the solutions form a family. The mean row becomes
            // mean(F) + kv mean(w) = 0: at the symmetric solutions (mean F = 0) it selects
            // mean(w) = 0, continuous with the stuck convention w = 0.
            let kv = self.iso.kv;
            for (c, g) in mr.dw_mean.iter().enumerate() {
                jf[(0, c)] += kv * g;
            }
        }
        let mut jac = DMatrix::zeros(nc, nc + 1);
        jac.view_mut((0, 0), (nc, nc)).copy_from(&jf);
        self.add_linear(q, omega, None, Some(&mut jac));
        Ok(MhbEval {
            r,
            jac,
            stuck,
            slip_samples,
            slip_phases,
            slip_code,
            u_max,
            u_min,
        })
    }

    /// The residual [N] alone (no Jacobian) at coefficients `q` [m] and frequency `omega`
    /// [rad/s]: the same numbers as `eval(q, omega).r`.
    pub fn residual(&self, q: &[f64], omega: f64) -> Result<DVector<f64>> {
        if q.len() != self.layout.len()
            || !(omega.is_finite() && omega > 0.0)
            || q.iter().any(|v| !v.is_finite())
        {
            // the one place that words the errors
            return self.eval(q, omega).map(|e| e.r);
        }
        Ok(self.residual_of(&self.march_values(q), q, omega))
    }

    /// Residual from a march: projected element force, kink corrections, the slider gauge in
    /// stick-slip with a mean, and the linear terms.
    fn residual_of(&self, mr: &March, q: &[f64], omega: f64) -> DVector<f64> {
        let mut r = &self.proj * DVector::from_column_slice(&mr.f) + &mr.corr;
        if self.layout.mean && !mr.stuck {
            r[0] += self.iso.kv * mr.w_mean;
        }
        self.add_linear(q, omega, Some(&mut r), None);
        r
    }

    /// Adds the linear terms of the orders k >= 1 (inertia, damping and the base input) at
    /// coefficients `q` [m] and `omega` [rad/s] to the residual `r`, and to dR/dq of `jac`
    /// (n x (n+1)) with dR/domega set in its last column.
    pub(crate) fn add_linear(
        &self,
        q: &[f64],
        omega: f64,
        mut r: Option<&mut DVector<f64>>,
        mut jac: Option<&mut DMatrix<f64>>,
    ) {
        let (m, c, z) = (self.iso.m, self.c, self.z);
        let (off, nc) = (self.layout.offset(), self.layout.len());
        for (i, &k) in self.layout.orders.iter().enumerate() {
            let kf = k as f64;
            let (is, ic) = (off + 2 * i, off + 2 * i + 1);
            let (a, b) = (q[is], q[ic]);
            let mk = m * kf * kf * omega * omega;
            let ck = c * kf * omega;
            let zk = if k == 1 { z } else { 0.0 };
            if let Some(r) = r.as_deref_mut() {
                r[is] += -mk * a - ck * b;
                r[ic] += -mk * b + ck * (a - zk);
            }
            if let Some(jac) = jac.as_deref_mut() {
                jac[(is, is)] -= mk;
                jac[(is, ic)] -= ck;
                jac[(ic, ic)] -= mk;
                jac[(ic, is)] += ck;
                jac[(is, nc)] = -2.0 * m * kf * kf * omega * a - c * kf * b;
                jac[(ic, nc)] = -2.0 * m * kf * kf * omega * b + c * kf * (a - zk);
            }
        }
    }

    /// The same balance with twice the samples (at most [`MAX_SAMPLES`]), for the per-point
    /// sampling check of the branches.
    pub(crate) fn doubled(&self) -> Result<Mhb> {
        let n = (2 * self.n).min(MAX_SAMPLES);
        Mhb::new(&self.iso, self.z, self.layout.clone(), n)
    }

    /// AFT sampling check: max-norm of the residual at `q` evaluated with 2N samples, relative
    /// to kv Z (at a solution converged with N samples this is the AFT error in force units).
    pub fn sampling_error(&self, q: &[f64], omega: f64) -> Result<f64> {
        let fine = Mhb::new(&self.iso, self.z, self.layout.clone(), 2 * self.n)?;
        Ok(fine.residual(q, omega)?.amax() / (self.iso.kv * self.z))
    }
}

/// Half peak-to-peak (max - min)/2 [m] of the trigonometric polynomial with coefficients `q`
/// (plus `z_sin` sin theta) over one period: the best of `n` samples, refined at the extremes by
/// Newton on the derivative (steps limited to one sample spacing).
pub fn half_peak_to_peak(layout: &Layout, q: &[f64], n: usize) -> f64 {
    let n = n.clamp(8, MAX_SAMPLES);
    let h = 2.0 * PI / n as f64;
    let samples: Vec<f64> = (0..n).map(|j| layout.eval3(q, j as f64 * h).0).collect();
    refined_half_range(layout, q, h, &samples, |j| j as f64 * h)
}

/// (max - min)/2 of the polynomial `q` from its values `samples` at the angles `theta(j)`,
/// spaced `h`: the extremes of [`refined_extremes`].
fn refined_half_range(
    layout: &Layout,
    q: &[f64],
    h: f64,
    samples: &[f64],
    theta: impl Fn(usize) -> f64,
) -> f64 {
    let ((_, vmax), (_, vmin)) = refined_extremes(layout, q, h, samples, theta, (20, 1e-14));
    0.5 * (vmax - vmin)
}

/// Extremes of the trigonometric polynomial `uq`: (theta, value) of the max and of the min,
/// from its values at the N samples (`samples`, from the basis table) by
/// [`refined_extremes`].
pub(crate) fn extremes(lay: &Layout, uq: &[f64], samples: &[f64]) -> ((f64, f64), (f64, f64)) {
    let h = 2.0 * PI / samples.len() as f64;
    refined_extremes(lay, uq, h, samples, |j| j as f64 * h, (30, 1e-15))
}

/// The global max and min of the trigonometric polynomial `q`, (theta, value) each, from its
/// values `samples` at the angles `theta(j)` spaced `h` over one period: every local extreme
/// of the samples that could be the global one is refined by Newton on the derivative
/// (`newton`: iterations and step tolerance) and the best value wins (a refined value, or the
/// sample where Newton ends lower). A local sample extreme lies within h/2 of a true one, so
/// below it by at most max|u''| h^2 / 8 (bounded by sum k^2 (|a_k| + |b_k|)); the candidates
/// are those within twice that of the best sample. Refining the best sample alone makes the
/// result jump where two extremes exchange (by up to that bound, ~1e-4 of the range at
/// N = 256), and the ratchet balance, whose drift follows them, with it; this way it is
/// continuous, with a corner there. With one candidate (away from an exchange) it is the
/// refined best sample, the first of equal ones.
fn refined_extremes(
    lay: &Layout,
    q: &[f64],
    h: f64,
    samples: &[f64],
    theta: impl Fn(usize) -> f64,
    (iters, tol): (usize, f64),
) -> ((f64, f64), (f64, f64)) {
    let n = samples.len();
    let off = lay.offset();
    let curv: f64 = (lay.orders.iter().enumerate())
        .map(|(i, &k)| (k * k) as f64 * (q[off + 2 * i].abs() + q[off + 2 * i + 1].abs()))
        .sum();
    let slack = 2.0 * curv * h * h / 8.0;
    let best = |sign: f64| -> (f64, f64) {
        let v = |j: usize| sign * samples[j];
        let mut top = 0;
        for j in 1..n {
            if v(j) > v(top) {
                top = j;
            }
        }
        let refine = |j: usize| -> (f64, f64) {
            let th0 = theta(j);
            let th = newton_extreme(lay, q, th0, h, iters, tol);
            let x = sign * lay.eval3(q, th).0;
            if x >= v(j) {
                (th, x)
            } else {
                (th0, v(j))
            }
        };
        let (mut th, mut x) = refine(top);
        let floor = v(top) - slack;
        for j in 0..n {
            // the other local extremes of the samples (cyclic) close enough to the best one
            if j == top || v(j) < floor {
                continue;
            }
            let (prev, next) = (if j == 0 { n - 1 } else { j - 1 }, (j + 1) % n);
            if v(j) > v(prev) && v(j) >= v(next) {
                let (tj, xj) = refine(j);
                if xj > x {
                    (th, x) = (tj, xj);
                }
            }
        }
        (th, sign * x)
    };
    (best(1.0), best(-1.0))
}

/// Newton on the derivative of the polynomial `q` from `th` (steps limited to `h`, at most
/// `iters`, stopping after a step below `tol` or at a vanishing second derivative): the angle
/// of the extreme [rad].
fn newton_extreme(lay: &Layout, q: &[f64], mut th: f64, h: f64, iters: usize, tol: f64) -> f64 {
    for _ in 0..iters {
        let (_, d1, d2) = lay.eval3(q, th);
        if d2 == 0.0 || !d2.is_finite() {
            break;
        }
        let step = (d1 / d2).clamp(-h, h);
        th -= step;
        if step.abs() < tol {
            break;
        }
    }
    th
}

impl Mhb {
    /// The values of the polynomial with coefficients `q` at the N samples (one product with
    /// the basis table).
    pub(crate) fn sample_values(&self, q: &[f64]) -> DVector<f64> {
        &self.phi * DVector::from_column_slice(q)
    }

    /// [`half_peak_to_peak`] of coefficients `q` on this balance's layout over its own N
    /// samples, read from its basis table (one matrix-vector product instead of a sine and a
    /// cosine per order and sample), refined the same way.
    pub fn half_peak_to_peak(&self, q: &[f64]) -> f64 {
        let v = self.sample_values(q);
        let n = self.n as f64;
        refined_half_range(&self.layout, q, 2.0 * PI / n, v.as_slice(), |j| {
            2.0 * PI * j as f64 / n
        })
    }
}

/// Brute-force reference of the march: the return mapping (stuck while `s_dn <= u - w <=
/// s_up`) on a fine grid of `per` points per sample, over `periods` periods from w = 0, of
/// the input of `q` drifting by `delta` per period; F at the samples of the last period, and
/// the slip phases (stick -> slip transitions) in it.
#[cfg(test)]
pub(crate) fn fine_march(
    mhb: &Mhb,
    q: &[f64],
    delta: f64,
    (s_dn, s_up): (f64, f64),
    per: usize,
    periods: usize,
) -> (Vec<f64>, usize) {
    let uq = mhb.relative(q);
    let (lay, n, iso) = (mhb.layout(), mhb.samples(), mhb.isolator());
    let fine = n * per;
    let (mut w, mut in_slip, mut phases) = (0.0, false, 0);
    let mut out = vec![0.0; n];
    for pp in 0..periods {
        for i in 0..fine {
            let th = 2.0 * PI * (pp * fine + i) as f64 / fine as f64;
            let u = lay.eval3(&uq, th).0 + delta * th / (2.0 * PI);
            let sv = u - w;
            let slip = sv > s_up || sv < s_dn;
            if sv > s_up {
                w = u - s_up;
            } else if sv < s_dn {
                w = u - s_dn;
            }
            if pp == periods - 1 {
                phases += usize::from(slip && !in_slip);
                if i % per == 0 {
                    out[i / per] = iso.spring_force(u - w);
                }
            }
            in_slip = slip;
        }
    }
    (out, phases)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hb::{Hb1, Side};
    use crate::testing::assert_jacobian;

    fn coeffs(lay: &Layout, z: f64, u1: f64, seed: f64) -> Vec<f64> {
        // first harmonic of u of amplitude ~u1, higher harmonics decaying like k^-2
        let mut q = vec![0.0; lay.len()];
        if lay.mean {
            q[0] = 0.03 * u1 * seed.sin();
        }
        for (i, &k) in lay.orders.iter().enumerate() {
            let o = lay.offset() + 2 * i;
            let amp = u1 / (k * k) as f64;
            q[o] = amp * (0.6 + 0.3 * (seed * k as f64).cos());
            q[o + 1] = amp * 0.8 * (1.3 * seed + k as f64).sin();
        }
        q[lay.sin_index(1).unwrap()] += z;
        q
    }

    /// The recurrence of `for_each_order` against one `sin_cos` per order (libm's, within an
    /// ulp), for the odd and the full layouts up to the largest order and a layout with uneven
    /// steps, at 2,400 angles over [-12.5, 25] on a grid of 1/64 (so that k theta is exact in
    /// f64 and the direct values carry no argument rounding): within 8 eps absolute (7
    /// rotations of about one ulp each after a direct value), and eval3's value and
    /// derivatives within 16 eps k^p of the coefficients' sum.
    #[test]
    fn order_recurrence_matches_direct_sines_and_cosines() {
        let mut layouts = vec![Layout {
            orders: vec![1, 2, 4, 5, 9, 11, 12, 30],
            mean: false,
        }];
        for h in [1, 2, 7, 8, 17, 31, MAX_ORDER] {
            layouts.push(Layout::odd(h).unwrap());
            layouts.push(Layout::full(h).unwrap());
        }
        for lay in &layouts {
            let q: Vec<f64> = (0..lay.len())
                .map(|j| (1.7 * j as f64 + 0.4).sin())
                .collect();
            let scale: f64 = q.iter().map(|v| v.abs()).sum();
            for m in 0..2400 {
                let th = (m as f64 - 800.0) / 64.0;
                lay.for_each_order(th, |i, kf, s, c| {
                    let (s0, c0) = (kf * th).sin_cos();
                    let e = (s - s0).abs().max((c - c0).abs());
                    assert!(e <= 8.0 * f64::EPSILON, "{lay:?} order {kf} at {th}: {e:e}");
                    assert_eq!(kf as usize, lay.orders[i]);
                });
                let (v, d1, d2) = lay.eval3(&q, th);
                let (mut v0, mut d10, mut d20) = (if lay.mean { q[0] } else { 0.0 }, 0.0, 0.0);
                for (i, &k) in lay.orders.iter().enumerate() {
                    let (kf, o) = (k as f64, lay.offset() + 2 * i);
                    let (s0, c0) = (kf * th).sin_cos();
                    v0 += q[o] * s0 + q[o + 1] * c0;
                    d10 += kf * (q[o] * c0 - q[o + 1] * s0);
                    d20 -= kf * kf * (q[o] * s0 + q[o + 1] * c0);
                }
                let k = lay.max_order() as f64;
                let tol = 16.0 * f64::EPSILON * scale;
                assert!((v - v0).abs() <= tol, "{lay:?}: {v} vs {v0}");
                assert!((d1 - d10).abs() <= tol * k, "{lay:?}: {d1} vs {d10}");
                assert!((d2 - d20).abs() <= tol * k * k, "{lay:?}: {d2} vs {d20}");
            }
        }
    }

    #[test]
    fn half_peak_to_peak_from_the_basis_table_matches_the_direct_one_and_brute_force() {
        // The table's samples sum the same products in another order and place theta_j by
        // 2 pi j / N instead of j (2 pi / N): the Newton-refined extremes agree to rounding
        // (1e-15 relative), and both with the max - min of 2^20 samples (whose own error is
        // below (pi / 2^20)^2 / 2 * 49 ~ 2e-10 relative at order 7).
        let iso = Isolator::paper();
        let z = 0.055 * iso.a;
        for lay in [Layout::odd(7).unwrap(), Layout::full(5).unwrap()] {
            let mhb = Mhb::new(&iso, z, lay.clone(), 128).unwrap();
            for (u1, seed) in [
                (0.5 * mhb.d(), 0.3),
                (2.5 * mhb.d(), 1.1),
                (8.0 * mhb.d(), 2.0),
            ] {
                let q = coeffs(&lay, z, u1, seed);
                let (a, b) = (mhb.half_peak_to_peak(&q), half_peak_to_peak(&lay, &q, 128));
                assert!((a - b).abs() <= 1e-15 * b.abs(), "{lay:?}: {a} vs {b}");
                let m = 1 << 20;
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for j in 0..m {
                    let v = lay.eval3(&q, 2.0 * PI * j as f64 / m as f64).0;
                    (lo, hi) = (lo.min(v), hi.max(v));
                }
                let brute = 0.5 * (hi - lo);
                assert!((a - brute).abs() <= 1e-9 * brute && a >= brute * (1.0 - 1e-15));
            }
        }
    }

    #[test]
    fn extremes_are_continuous_where_two_maxima_exchange() {
        // u = cos 3(theta - phi) + t cos(theta - phi): maxima 1 + t at phi and ~1 - t/2 near
        // phi + 2 pi/3 and phi + 4 pi/3, which exchange as t passes 0, each at its own offset
        // from the 128-sample grid. Against an independent reference: every local maximum
        // (minimum) of a 4096-point grid refined by ternary search on u itself (value error
        // ~ u'' dtheta^2 ~ 1e-16 at dtheta ~ 1e-8). Refining the best sample alone was off by
        // up to 9.0e-4 near t = 0 (the sampling bound is 10 h^2 / 8 = 3e-3); measured now:
        // 4.4e-16.
        let lay = Layout::full(3).unwrap();
        let n = 128;
        let h = 2.0 * PI / n as f64;
        let mut worst = 0.0f64;
        for phi in [0.3 * h, 0.77 * h] {
            for i in 0..=200 {
                let t = (i as f64 - 100.0) * 1e-4;
                let mut q = vec![0.0; lay.len()];
                for (k, amp) in [(1, t), (3, 1.0)] {
                    let c = lay.sin_index(k).unwrap();
                    (q[c], q[c + 1]) = (amp * (k as f64 * phi).sin(), amp * (k as f64 * phi).cos());
                }
                let u = |th: f64| lay.eval3(&q, th).0;
                let samples: Vec<f64> = (0..n).map(|j| u(j as f64 * h)).collect();
                let ((_, mx), (_, mn)) = extremes(&lay, &q, &samples);
                let m = 4096;
                let g = 2.0 * PI / m as f64;
                let (mut bmax, mut bmin) = (f64::NEG_INFINITY, f64::INFINITY);
                for j in 0..m {
                    let (a, b, c) = (
                        u((j as f64 - 1.0) * g),
                        u(j as f64 * g),
                        u((j + 1) as f64 * g),
                    );
                    for sign in [1.0, -1.0] {
                        if sign * b >= sign * a && sign * b >= sign * c {
                            let (mut lo, mut hi) = ((j as f64 - 1.0) * g, (j + 1) as f64 * g);
                            for _ in 0..200 {
                                let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
                                if sign * u(m1) < sign * u(m2) {
                                    lo = m1;
                                } else {
                                    hi = m2;
                                }
                            }
                            let v = u(0.5 * (lo + hi));
                            if sign > 0.0 {
                                bmax = bmax.max(v);
                            } else {
                                bmin = bmin.min(v);
                            }
                        }
                    }
                }
                worst = worst.max((mx - bmax).abs()).max((mn - bmin).abs());
                let hp = half_peak_to_peak(&lay, &q, n);
                worst = worst.max((hp - 0.5 * (bmax - bmin)).abs());
            }
        }
        eprintln!("extremes vs ternary-refined reference: {worst:e}");
        assert!(worst < 1e-13, "{worst:e}");
    }

    #[test]
    fn march_matches_fine_return_mapping() {
        let iso = Isolator::paper();
        let z = 0.055 * iso.a;
        for lay in [Layout::odd(7).unwrap(), Layout::full(5).unwrap()] {
            let mhb = Mhb::new(&iso, z, lay.clone(), 64).unwrap();
            let d = mhb.d();
            for (u1, seed) in [(0.5 * d, 0.3), (2.5 * d, 1.1), (8.0 * d, 2.0)] {
                let q = coeffs(&lay, z, u1, seed);
                let mr = mhb.march(&q);
                let (f, stuck) = (mr.f, mr.stuck);
                // the forces, and the regime the continuation bisects on: slip phases
                let (r, phases) = fine_march(&mhb, &q, 0.0, (-d, d), 4096, 3);
                eprintln!("{lay:?} u1/d={}: {} slip phases", u1 / d, mr.slip_phases);
                assert_eq!(mr.slip_phases, phases, "{lay:?} u1/d={}", u1 / d);
                for (a, b) in f.iter().zip(&r) {
                    // the fine march misses turning points by O(h^2) in u: with h = 2 pi /
                    // 262144, k h^2 u ~ 2e4 * 6e-10 * 0.03 ~ 4e-7 N; 1e-5 N leaves room.
                    // (For a stuck point without mean the fine march is stuck at w = 0 too.)
                    assert!(
                        (a - b).abs() < 1e-5,
                        "{lay:?} u1/d={} stuck={stuck}: {a} vs {b}",
                        u1 / d
                    );
                }
            }
        }
    }

    /// The values-only march (the residual's) gives the full march's force samples, kink
    /// corrections and mean slip bit for bit, stuck and slipping, with and without the mean.
    #[test]
    fn values_only_march_is_the_full_march_without_derivatives() {
        let iso = Isolator::paper();
        let z = 0.055 * iso.a;
        for lay in [Layout::odd(7).unwrap(), Layout::full(5).unwrap()] {
            let mhb = Mhb::new(&iso, z, lay.clone(), 64).unwrap();
            let d = mhb.d();
            for (u1, seed) in [
                (0.5 * d, 0.3),
                (1.02 * d, 0.7),
                (2.5 * d, 1.1),
                (8.0 * d, 2.0),
            ] {
                let q = coeffs(&lay, z, u1, seed);
                let (a, b) = (mhb.march(&q), mhb.march_values(&q));
                assert_eq!(a.f, b.f);
                assert_eq!(a.corr, b.corr);
                assert_eq!(a.w_mean.to_bits(), b.w_mean.to_bits());
                assert_eq!((a.stuck, a.slip_samples), (b.stuck, b.slip_samples));
                assert_eq!(b.dfdq.nrows(), 0);
                let omega = 0.3 * iso.omega_n();
                assert_eq!(
                    mhb.residual(&q, omega).unwrap(),
                    mhb.eval(&q, omega).unwrap().r
                );
            }
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        for iso in [
            Isolator::paper(),
            Isolator {
                kh: 0.0,
                ..Isolator::paper()
            },
            Isolator::paper().frictionless(),
        ] {
            let z = 0.045 * iso.a;
            for lay in [Layout::odd(7).unwrap(), Layout::full(4).unwrap()] {
                let mhb = Mhb::new(&iso, z, lay.clone(), 128).unwrap();
                let d = if mhb.d().is_finite() { mhb.d() } else { 0.01 };
                for (u1, seed) in [
                    (0.4 * d, 0.7),
                    (1.02 * d, 0.0),
                    (1.7 * d, 0.2),
                    (5.0 * d, 2.9),
                ] {
                    let q = coeffs(&lay, z, u1, seed);
                    let w = 0.17 * iso.omega_n();
                    let e = mhb.eval(&q, w).unwrap();
                    let n = lay.len();
                    let x: Vec<f64> = q.iter().copied().chain([w]).collect();
                    let h = |j| if j < n { 1e-7 * d } else { 1e-6 * w };
                    let r = |x: &[f64]| mhb.eval(&x[..n], x[n]).unwrap().r.as_slice().to_vec();
                    // central differences of a piecewise-smooth map: exact up to O(h^2) ~
                    // 1e-14 relative unless a sample changes stick/slip state within +-h (then
                    // O(1) on that sample's 1/N share: skip none, the chosen points are away
                    // from switches); rounding eps |R|/h ~ 1e-8 relative to kv.
                    let what = format!("{lay:?} u1/d={}", u1 / d);
                    let jac = |i: usize, j: usize| e.jac[(i, j)];
                    assert_jacobian(&x, h, r, jac, (iso.kv, 1e-6), &what);
                }
            }
        }
    }

    #[test]
    fn single_harmonic_aft_converges_to_closed_form() {
        let iso = Isolator::paper();
        let z = 0.055 * iso.a;
        let hb = Hb1::new(&iso, z).unwrap();
        let d = hb.d();
        let w = 0.16 * iso.omega_n();
        for &(xs, xc) in &[
            (z + 0.3 * d, 0.2 * d),
            (z + 1.5 * d, -0.9 * d),
            (z - 4.0 * d, 3.0 * d),
        ] {
            let exact = hb.eval(xs, xc, w, Side::Auto).unwrap();
            let mut errs = Vec::new();
            for n in [64, 128, 256, 512, 1024] {
                let mhb = Mhb::new(&iso, z, Layout::odd(1).unwrap(), n).unwrap();
                let e = mhb.eval(&[xs, xc], w).unwrap();
                let err =
                    (e.r[0] - exact.r[0]).abs().max((e.r[1] - exact.r[1]).abs()) / iso.slip_force;
                eprintln!("U/d={:.2} N={n} err/slip_force={err:.3e}", exact.u / d);
                if exact.u <= d {
                    // stuck: F = g(u) smooth and periodic, the DFT is spectrally exact
                    assert!(err < 1e-12, "{err}");
                }
                errs.push(err);
            }
            if exact.u > d {
                // kinks at the stick->slip transitions: O(N^-2), not monotone per doubling (the
                // kink's position between samples varies); over 64 -> 1024 (16x) the error must
                // fall by more than 100 (256 for a clean N^-2, 16 for N^-1).
                assert!(errs[4] < errs[0] / 100.0, "{errs:?}");
            }
        }
    }
}
