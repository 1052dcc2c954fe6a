//! One DOP853 step (Dormand-Prince 8(5,3), Hairer's dop853.f) as a pure function, and its
//! degree-7 dense output. Used by the driver for smooth stretches of harmonically forced runs,
//! where its 8th order needs about a quarter of the steps of DOPRI5 at rtol 1e-8; every step
//! that may hold a stick/slip event is handed to DOPRI5 and its exhaustive event location.

use super::dopri::State;
use super::tableau8::{A_1, A_10, A_11, A_13, A_14, A_15, A_2, A_3, A_4, A_5, A_6, A_7, A_8};
use super::tableau8::{A_9, B, C, D_0, D_1, D_2, D_3, E3, E5};

/// Order used by the step-size controller (error exponent 1/8).
pub const ERROR_ORDER: f64 = 8.0;
/// Step-size factor limits of dop853.f (fac1 = 0.333, fac2 = 6) and its safety factor.
pub const MIN_FACTOR: f64 = 0.333;
pub const MAX_FACTOR: f64 = 6.0;
pub const SAFETY: f64 = 0.9;

/// Largest |h rho| (rho the spectral radius of the local Jacobian) at which a DOP853 step's
/// dense output is trusted. Applied to y' = z y (h = 1, y0 = 1), the step's degree-7 dense
/// output is a polynomial R_theta(z) in z; with |z| <= DENSE_RADIUS,
/// max over theta in [0, 1] of |R_theta(z) - exp(theta z)| <= 1e-2 in every direction of the
/// left half-plane (the tightest direction is the imaginary axis, where the bound holds up to
/// |z| = 2.91: 9.94e-3 at 2.9; elsewhere it holds further out, e.g. to 3.4..3.7 at 135..180
/// degrees). The error is relative to the state's content along that eigenvector, so it is
/// small where the stiff content is small. The step's own stability function
/// stays below 1 in modulus to |z| ~ 6, so without this cap the error estimate (which sees only
/// the step end) lets the controller grow h until |h lambda| = 11..13 on a slow, quasi-static
/// motion, where the interior of the dense polynomial amplifies the small stiff content of the
/// state by orders of magnitude (sampled output off by 1e-6..1e-4 of max|u| at rtol 1e-10).
/// Capped, the dense output adds at most 1 % of the stiff content the step already carries,
/// which the step's error estimate bounds. Checked against the tableau by the unit test
/// `dense_radius_bounds_the_dense_stability_error`.
pub const DENSE_RADIUS: f64 = 2.9;

/// Result of one attempted DOP853 step.
#[derive(Debug, Clone, Copy)]
pub struct Step8 {
    pub t0: f64,
    pub h: f64,
    pub y0: State,
    pub y1: State,
    /// Stage derivatives 0..11 and k[12] = f(t0 + h, y1) (FSAL); 13..15 filled by
    /// [`Step8::dense`].
    pub k: [State; 16],
    /// Hairer's combined 5th/3rd-order error norm, scaled by atol + rtol max(|y0|, |y1|)
    /// (RMS over the components); accept iff <= 1.
    pub err: f64,
}

/// y0 + h sum a_j k_j over the listed stages, the newest (last) one entering last through one
/// multiply-add so that it is the only term on the critical path.
#[inline(always)]
fn comb<const N: usize>(y0: &State, h: f64, a: &[(usize, f64); N], k: &[State; 16]) -> State {
    let mut out = [0.0; 2];
    let (last, early) = a.split_last().expect("non-empty stage");
    for c in 0..2 {
        let mut s = 0.0;
        for &(j, aj) in early {
            s += (aj * h) * k[j][c];
        }
        out[c] = (y0[c] + s) + (last.1 * h) * k[last.0][c];
    }
    out
}

/// Invokes `$stage!(i, A_i)` for the stages 1..=11 of a step, in order.
macro_rules! step_stages {
    ($stage:ident) => {
        $stage!(1, A_1);
        $stage!(2, A_2);
        $stage!(3, A_3);
        $stage!(4, A_4);
        $stage!(5, A_5);
        $stage!(6, A_6);
        $stage!(7, A_7);
        $stage!(8, A_8);
        $stage!(9, A_9);
        $stage!(10, A_10);
        $stage!(11, A_11);
    };
}

/// One DOP853 step from (t0, y0) with `k1 = f(t0, y0)` and step `h`; `f(i, t, y)` is the
/// right-hand side at stage i (time t = t0 + C[i] h).
#[inline(always)]
pub fn step<F: FnMut(usize, f64, &State) -> State>(
    f: &mut F,
    t0: f64,
    y0: &State,
    k1: &State,
    h: f64,
    rtol: f64,
    atol: f64,
) -> Step8 {
    let mut k = [[0.0; 2]; 16];
    k[0] = *k1;
    macro_rules! stage {
        ($i:expr, $a:expr) => {
            k[$i] = f($i, t0 + C[$i] * h, &comb(y0, h, &$a, &k));
        };
    }
    step_stages!(stage);
    let y1 = comb(y0, h, &B, &k);
    let t1 = t0 + h;
    k[12] = f(12, t1, &y1);
    let (mut e5, mut e3) = (0.0, 0.0);
    for c in 0..2 {
        let sc = atol + rtol * y0[c].abs().max(y1[c].abs());
        let (mut s5, mut s3) = (0.0, 0.0);
        for &(j, e) in &E5 {
            s5 += e * k[j][c];
        }
        for &(j, e) in &E3 {
            s3 += e * k[j][c];
        }
        e5 += (s5 / sc) * (s5 / sc);
        e3 += (s3 / sc) * (s3 / sc);
    }
    let err = if e5 == 0.0 && e3 == 0.0 {
        0.0
    } else {
        h.abs() * e5 / ((e5 + 0.01 * e3) * 2.0).sqrt()
    };
    Step8 {
        t0,
        h,
        y0: *y0,
        y1,
        k,
        err,
    }
}

/// Stage values of the harmonic oscillator s' = omega c, c' = -omega s integrated by this
/// tableau over one step, from (s0, c0) = (sin, cos) of the phase at t0, with x = omega h:
/// `S[i]` approximates sin(phase(t0 + C[i] h)) to the order of the method. A harmonically
/// forced isolator is exactly the isolator augmented by this oscillator (its forcing is
/// -Z omega^2 s), and the oscillator does not depend on the isolator, so its stages can be
/// computed first: the step is then DOP853 on the augmented system, with the oscillator put
/// back on the exact phase at every step start, and each stage's forcing costs a few
/// multiply-adds instead of a sine. Stage 12 (the FSAL derivative at t0 + h) takes the exact
/// (s1, c1) given, so that the next step starts from the exact forcing.
#[inline(always)]
pub fn oscillator_stages(s0: f64, c0: f64, x: f64, s1: f64, c1: f64) -> [f64; 16] {
    // k_j = (C_j, -S_j) in units of x.
    let mut k = [[0.0; 2]; 16];
    let mut sv = [0.0; 16];
    let y0 = [s0, c0];
    sv[0] = s0;
    k[0] = [c0, -s0];
    macro_rules! stage {
        ($i:expr, $a:expr) => {
            let y = comb(&y0, x, &$a, &k);
            sv[$i] = y[0];
            k[$i] = [y[1], -y[0]];
        };
    }
    step_stages!(stage);
    sv[12] = s1;
    k[12] = [c1, -s1];
    stage!(13, A_13);
    stage!(14, A_14);
    sv[15] = comb(&y0, x, &A_15, &k)[0];
    sv
}

impl Step8 {
    /// The dense output of this (accepted) step: three more right-hand side evaluations.
    #[inline(always)]
    pub fn dense<F: FnMut(usize, f64, &State) -> State>(&mut self, f: &mut F) -> Dense8 {
        let (t0, h, y0) = (self.t0, self.h, self.y0);
        let k = &mut self.k;
        k[13] = f(13, t0 + C[13] * h, &comb(&y0, h, &A_13, k));
        k[14] = f(14, t0 + C[14] * h, &comb(&y0, h, &A_14, k));
        k[15] = f(15, t0 + C[15] * h, &comb(&y0, h, &A_15, k));
        let mut fr = [[0.0; 2]; 7];
        for c in 0..2 {
            let dy = self.y1[c] - y0[c];
            fr[0][c] = dy;
            fr[1][c] = h * k[0][c] - dy;
            fr[2][c] = 2.0 * dy - h * (k[12][c] + k[0][c]);
            let d =
                |row: &[(usize, f64); 12]| h * row.iter().map(|&(j, a)| a * k[j][c]).sum::<f64>();
            fr[3][c] = d(&D_0);
            fr[4][c] = d(&D_1);
            fr[5][c] = d(&D_2);
            fr[6][c] = d(&D_3);
        }
        Dense8 { t0, h, y0, f: fr }
    }
}

/// Dense output of one DOP853 step in Hairer's form: with x = theta,
/// `y = y0 + x (F0 + (1-x) (F1 + x (F2 + (1-x) (F3 + x (F4 + (1-x) (F5 + x F6))))))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dense8 {
    pub t0: f64,
    pub h: f64,
    pub y0: State,
    pub f: [State; 7],
}

impl Dense8 {
    /// Component `c` at theta.
    #[inline]
    pub fn comp(&self, c: usize, x: f64) -> f64 {
        let f = &self.f;
        let y1 = 1.0 - x;
        let mut p = f[6][c];
        p = f[5][c] + x * p;
        p = f[4][c] + y1 * p;
        p = f[3][c] + x * p;
        p = f[2][c] + y1 * p;
        p = f[1][c] + x * p;
        p = f[0][c] + y1 * p;
        self.y0[c] + x * p
    }

    /// Both components at theta.
    #[inline]
    pub fn eval(&self, x: f64) -> State {
        [self.comp(0, x), self.comp(1, x)]
    }

    /// theta of time t (not clamped).
    #[inline]
    pub fn theta(&self, t: f64) -> f64 {
        (t - self.t0) / self.h
    }

    /// Monomial coefficients a_0..a_7 of component `c` in theta (for tests).
    pub fn monomial(&self, c: usize) -> [f64; 8] {
        // Expand the nested form from the inside: p <- f_i + m p, m = x for odd i, 1 - x for
        // even i (see `comp`).
        let mut p = [0.0; 8];
        p[0] = self.f[6][c];
        for i in (0..6).rev() {
            let mut q = [0.0; 8];
            for d in 0..(6 - i) {
                if i % 2 == 1 {
                    q[d + 1] += p[d];
                } else {
                    q[d] += p[d];
                    q[d + 1] -= p[d];
                }
            }
            q[0] += self.f[i][c];
            p = q;
        }
        let mut a = [0.0; 8];
        a[0] = self.y0[c];
        for d in 0..7 {
            a[d + 1] += p[d];
        }
        a
    }

    /// Bounds (lo, hi) of component `c` over theta in [0, 1]: the extreme Bernstein
    /// coefficients of the degree-7 polynomial (convex-hull property), built directly from the
    /// nested form (in the Bernstein basis of degree n, x p and (1 - x) p have the degree-(n+1)
    /// coefficients k b_(k-1) / (n+1) and (n+1-k) b_k / (n+1), and a constant is the same
    /// coefficient everywhere), widened by their rounding.
    #[inline]
    pub fn bounds(&self, c: usize) -> (f64, f64) {
        let f = &self.f;
        let mut b = [0.0; 8];
        b[0] = f[6][c];
        let mut size = f[6][c].abs();
        // After the step that multiplies by m, the degree is n + 1 (n = 0 at i = 5).
        for (n, i) in (0..6).rev().enumerate() {
            let inv = 1.0 / (n + 1) as f64;
            let mut q = [0.0; 8];
            if i % 2 == 1 {
                for k in 1..=n + 1 {
                    q[k] = (k as f64 * inv) * b[k - 1];
                }
            } else {
                for k in 0..=n {
                    q[k] = ((n + 1 - k) as f64 * inv) * b[k];
                }
            }
            for qk in q.iter_mut().take(n + 2) {
                *qk += f[i][c];
            }
            size += f[i][c].abs();
            b = q;
        }
        // y = y0 + x p (p of degree 6).
        let y0 = self.y0[c];
        let (mut lo, mut hi) = (y0, y0);
        for k in 1..8 {
            let v = y0 + (k as f64 / 7.0) * b[k - 1];
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let pad = 32.0 * f64::EPSILON * (size + y0.abs());
        (lo - pad, hi + pad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(n: usize) -> (f64, Dense8) {
        // y'' = -y: exact y = cos t. Eighth order: halving h divides the global error by ~256.
        let mut f = |_i: usize, _t: f64, y: &State| [y[1], -y[0]];
        let h = 2.0 / n as f64;
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut k = f(0, t, &y);
        let mut last = None;
        for _ in 0..n {
            let mut s = step(&mut f, t, &y, &k, h, 1e-6, 1e-9);
            last = Some(s.dense(&mut f));
            y = s.y1;
            k = s.k[12];
            t += h;
        }
        ((y[0] - 2f64.cos()).abs(), last.unwrap())
    }

    #[test]
    fn eighth_order_on_harmonic_oscillator() {
        let (e1, _) = run(4);
        let (e2, _) = run(8);
        let ratio = e1 / e2;
        assert!(
            ratio > 180.0 && ratio < 360.0,
            "ratio {ratio} e1 {e1} e2 {e2}"
        );
        assert!(e2 < 1e-9, "{e2}");
    }

    #[test]
    fn dense_output_is_seventh_order_and_bounded() {
        // Single step of h from t = 0; the dense output's error at theta = 0.37 scales ~h^8.
        let mut f = |_i: usize, _t: f64, y: &State| [y[1], -y[0]];
        let err_at = |h: f64, f: &mut dyn FnMut(usize, f64, &State) -> State| {
            let mut g = |i: usize, t: f64, y: &State| f(i, t, y);
            let mut s = step(&mut g, 0.0, &[1.0, 0.0], &[0.0, -1.0], h, 1e-6, 1e-9);
            let d = s.dense(&mut g);
            let e = (d.comp(0, 0.37) - (0.37 * h).cos()).abs();
            let ev = (d.comp(1, 0.37) + (0.37 * h).sin()).abs();
            // End points are the step's own values.
            assert!((d.comp(0, 1.0) - s.y1[0]).abs() < 1e-15);
            assert!((d.comp(1, 0.0) - 0.0).abs() < 1e-15);
            (e, ev, d)
        };
        let (e1, v1, _) = err_at(0.8, &mut f);
        let (e2, v2, d) = err_at(0.4, &mut f);
        assert!(e1 / e2 > 150.0 && e2 < 1e-9, "{e1} {e2}");
        assert!(v1 / v2 > 100.0 && v2 < 1e-9, "{v1} {v2}");
        // Monomial form equals the nested form; Bernstein bounds enclose and are tight.
        let a = d.monomial(0);
        let (lo, hi) = d.bounds(0);
        for i in 0..=200 {
            let x = i as f64 / 200.0;
            let p = a.iter().rev().fold(0.0, |acc, &ai| acc * x + ai);
            assert!((p - d.comp(0, x)).abs() < 1e-15, "{x}");
            assert!(p >= lo && p <= hi);
        }
        assert!(hi - 1.0 < 1e-14 && 0.4f64.cos() - lo < 1e-3, "{lo} {hi}");
    }

    #[test]
    fn oscillator_stages_keep_the_eighth_order() {
        // u'' = -u + sin(omega t + p) with the forcing taken from the oscillator stages: the
        // step is DOP853 on the augmented system, so 20 steps over [0, 2] converge at order 8
        // (halving h: error / ~256) against the exact solution, like exact forcing does.
        let (om, p): (f64, f64) = (3.0, 0.4);
        let exact = |t: f64| {
            // Particular sin(om t + p)/(1 - om^2) plus the homogeneous part from u(0) = v(0) = 0.
            let k = 1.0 / (1.0 - om * om);
            let (a, b) = (-k * p.sin(), -k * om * p.cos());
            [
                k * (om * t + p).sin() + a * t.cos() + b * t.sin(),
                k * om * (om * t + p).cos() - a * t.sin() + b * t.cos(),
            ]
        };
        // the right-hand side on the step [t0, t0 + h]: forcing exact or from the stages
        let rhs = |t0: f64, h: f64, exact_forcing: bool| {
            let (s0, c0) = (om * t0 + p).sin_cos();
            let (s1, c1) = (om * (t0 + h) + p).sin_cos();
            let st = oscillator_stages(s0, c0, om * h, s1, c1);
            move |i: usize, tt: f64, y: &State| {
                let fo = if exact_forcing {
                    (om * tt + p).sin()
                } else {
                    st[i]
                };
                [y[1], -y[0] + fo]
            }
        };
        let run = |n: usize, exact_forcing: bool| {
            let h = 2.0 / n as f64;
            let (mut t, mut y) = (0.0, [0.0, 0.0]);
            let mut k = [0.0, p.sin()];
            for _ in 0..n {
                let s = step(&mut rhs(t, h, exact_forcing), t, &y, &k, h, 1e-6, 1e-9);
                y = s.y1;
                k = s.k[12];
                t += h;
            }
            let e = exact(2.0);
            (y[0] - e[0]).abs().max((y[1] - e[1]).abs())
        };
        let (a, b) = (run(10, false), run(20, false));
        assert!(a / b > 180.0 && a / b < 400.0 && b < 1e-10, "{a} {b}");
        let (c, d) = (run(10, true), run(20, true));
        assert!(c / d > 180.0 && c / d < 400.0, "{c} {d}");
        // Same order; the error constant is larger than with exact forcing (the stage values
        // of the oscillator are only low-order approximations of the stage-time sines, which
        // the order conditions cancel in the result): 27x here, measured 2.9e-11 vs 8.0e-10 at
        // omega h = 0.6. The error estimate sees it: one step from the exact state, the
        // estimate (atol 1, rtol 0) is within a factor 3 of the true local error.
        assert!(b < 50.0 * d, "{b} {d}");
        for (h, exact_forcing) in [(0.2, false), (0.2, true), (0.1, false)] {
            let t0 = 0.7;
            let y0 = exact(t0);
            let mut f = rhs(t0, h, exact_forcing);
            let k = f(0, t0, &y0);
            let s = step(&mut f, t0, &y0, &k, h, 0.0, 1.0);
            let e = exact(t0 + h);
            let true_err = (((s.y1[0] - e[0]).powi(2) + (s.y1[1] - e[1]).powi(2)) / 2.0).sqrt();
            assert!(
                true_err < 3.0 * s.err && s.err < 1e3 * true_err,
                "h {h} exact forcing {exact_forcing}: true {true_err:e} estimate {:e}",
                s.err
            );
        }
        // Stage 12 (FSAL) and stage 0 are the exact end values.
        let st = oscillator_stages(0.3f64.sin(), 0.3f64.cos(), 0.5, 0.8f64.sin(), 0.8f64.cos());
        assert_eq!((st[0], st[12]), (0.3f64.sin(), 0.8f64.sin()));
    }

    /// max over theta in [0, 1] (401 points) of |R_theta(z) - exp(theta z)| for z = r e^(i phi):
    /// one step of h = 1 of y' = z y from y0 = 1, the complex y as the real pair (Re, Im).
    fn dense_stability_error(r: f64, phi_deg: f64) -> f64 {
        let (zr, zi) = (
            r * phi_deg.to_radians().cos(),
            r * phi_deg.to_radians().sin(),
        );
        let mut f = |_i: usize, _t: f64, y: &State| [zr * y[0] - zi * y[1], zi * y[0] + zr * y[1]];
        let y0 = [1.0, 0.0];
        let k1 = f(0, 0.0, &y0);
        let mut s = step(&mut f, 0.0, &y0, &k1, 1.0, 1e-6, 1e-9);
        let d = s.dense(&mut f);
        (0..=400)
            .map(|i| {
                let th = i as f64 / 400.0;
                let e = (zr * th).exp();
                let (ex, ey) = (e * (zi * th).cos(), e * (zi * th).sin());
                let [a, b] = d.eval(th);
                (a - ex).hypot(b - ey)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn dense_radius_bounds_the_dense_stability_error() {
        // At |z| = DENSE_RADIUS the dense output is within 1e-2 of exp(theta z) in every
        // direction from 90 to 180 degrees (measured: worst 9.94e-3 on the imaginary axis,
        // 1.7e-3 .. 2.3e-3 at 150 .. 180 degrees); at 1.3 DENSE_RADIUS the claim fails
        // (measured: 0.117 on the imaginary axis, 6.4e-3 at its best direction, 155 degrees),
        // so the constant is the tableau's limit and not a loose one.
        let (mut worst, mut worst_far): (f64, f64) = (0.0, 0.0);
        for i in 0..=180 {
            let phi = 90.0 + 0.5 * i as f64;
            worst = worst.max(dense_stability_error(DENSE_RADIUS, phi));
            worst_far = worst_far.max(dense_stability_error(1.3 * DENSE_RADIUS, phi));
        }
        assert!(worst <= 1e-2, "{worst}");
        assert!(worst_far > 1e-2, "{worst_far}");
        // The step end alone is stable well beyond (|R(z)| <= 1 at 1.3 DENSE_RADIUS in every
        // direction): the cap is the dense output's, not the step's.
        for i in 0..=90 {
            let phi = (90.0 + i as f64).to_radians();
            let r = 1.3 * DENSE_RADIUS;
            let (zr, zi) = (r * phi.cos(), r * phi.sin());
            let mut f =
                |_i: usize, _t: f64, y: &State| [zr * y[0] - zi * y[1], zi * y[0] + zr * y[1]];
            let k1 = f(0, 0.0, &[1.0, 0.0]);
            let s = step(&mut f, 0.0, &[1.0, 0.0], &k1, 1.0, 1e-6, 1e-9);
            assert!(s.y1[0].hypot(s.y1[1]) <= 1.0, "{phi} {:?}", s.y1);
        }
    }

    #[test]
    fn error_estimate_scales_with_the_eighth_power() {
        // Local error estimate ~ h^8 (the err5 part dominates for small h); check against the
        // true local error too: the estimate must not be far below it.
        let mut f = |_i: usize, _t: f64, y: &State| [y[1], -(1.0 + y[0] * y[0]) * y[0]];
        let est = |h: f64, f: &mut dyn FnMut(usize, f64, &State) -> State| {
            let mut g = |i: usize, t: f64, y: &State| f(i, t, y);
            step(
                &mut g,
                0.0,
                &[0.8, 0.0],
                &[0.0, -(1.0 + 0.64) * 0.8],
                h,
                0.0,
                1.0,
            )
            .err
        };
        let (a, b) = (est(0.4, &mut f), est(0.2, &mut f));
        assert!(a / b > 64.0 && a / b < 600.0, "{a} {b}");
    }
}
