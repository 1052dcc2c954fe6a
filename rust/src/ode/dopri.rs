//! One Dormand-Prince 5(4) step as a pure function (diffrax style): it takes the right-hand side,
//! the state, the FSAL derivative and the step size, and returns the new state, the FSAL
//! derivative at the end, the scaled error norm and the dense-output polynomial. No allocation.

use super::tableau::{A_1, A_2, A_3, A_4, A_5, B, C, E, P};

/// State of the oscillator: (u, u') relative displacement [m] and velocity [m/s].
pub type State = [f64; 2];

/// Dense output of one step: `y(t0 + theta h) = y0 + sum_i q[i] theta^(i+1)`, theta in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dense {
    pub t0: f64,
    pub h: f64,
    pub y0: State,
    /// Coefficients of theta^1..theta^4 per component (already multiplied by h).
    pub q: [State; 4],
}

impl Dense {
    /// Component `c` at theta.
    #[inline]
    pub fn comp(&self, c: usize, th: f64) -> f64 {
        let q = &self.q;
        self.y0[c] + th * (q[0][c] + th * (q[1][c] + th * (q[2][c] + th * q[3][c])))
    }

    /// d/dtheta of component `c`.
    #[inline]
    pub fn dcomp(&self, c: usize, th: f64) -> f64 {
        let q = &self.q;
        q[0][c] + th * (2.0 * q[1][c] + th * (3.0 * q[2][c] + th * 4.0 * q[3][c]))
    }

    /// Both components at theta.
    #[inline]
    pub fn eval(&self, th: f64) -> State {
        [self.comp(0, th), self.comp(1, th)]
    }

    /// theta of time t (not clamped).
    #[inline]
    pub fn theta(&self, t: f64) -> f64 {
        (t - self.t0) / self.h
    }

    /// Both components at time t, bit for bit `eval(theta(t))`: at the end of a step planned
    /// onto a break (t - t0 == h, so theta is exactly 1) without the division, and with the
    /// multiplications by theta = 1 (exact) left out.
    #[inline(always)]
    pub fn eval_at(&self, t: f64) -> State {
        let dt = t - self.t0;
        if dt == self.h {
            let q = &self.q;
            let end = |c: usize| self.y0[c] + (q[0][c] + (q[1][c] + (q[2][c] + q[3][c])));
            [end(0), end(1)]
        } else {
            self.eval(dt / self.h)
        }
    }

    /// Bounds (lo, hi) of component `c` over theta in [0, 1]: the extreme Bernstein
    /// coefficients of the quartic (convex-hull property of the Bernstein form; exact at the
    /// end points and much tighter than summing the monomial coefficients).
    #[inline(always)]
    pub fn bounds(&self, c: usize) -> (f64, f64) {
        let a0 = self.y0[c];
        let (a1, a2, a3, a4) = (self.q[0][c], self.q[1][c], self.q[2][c], self.q[3][c]);
        let b1 = a0 + 0.25 * a1;
        let b2 = a0 + 0.5 * a1 + a2 / 6.0;
        let b3 = a0 + 0.75 * a1 + 0.5 * a2 + 0.25 * a3;
        let b4 = a0 + a1 + a2 + a3 + a4;
        // Balanced reductions (shorter dependency chains than a linear fold), by plain
        // comparisons: one instruction each where f64::min/max also handle NaN, which cannot
        // occur here (a step whose stages hold a NaN has a NaN error and is rejected before
        // its dense output is looked at); for finite values the results are the same.
        let mn = |x: f64, y: f64| if y < x { y } else { x };
        let mx = |x: f64, y: f64| if y > x { y } else { x };
        let lo = mn(mn(mn(a0, b1), mn(b2, b3)), b4);
        let hi = mx(mx(mx(a0, b1), mx(b2, b3)), b4);
        // Rounding of the b_j: widen by a few ulps of their size.
        let pad = 8.0 * f64::EPSILON * (a0.abs() + a1.abs() + a2.abs() + a3.abs() + a4.abs());
        (lo - pad, hi + pad)
    }
}

/// A placeholder result (all zero).
pub const EMPTY: StepResult = StepResult {
    y1: [0.0; 2],
    k7: [0.0; 2],
    err: 0.0,
    dense: Dense {
        t0: 0.0,
        h: 0.0,
        y0: [0.0; 2],
        q: [[0.0; 2]; 4],
    },
};

/// Result of one attempted step.
#[derive(Debug, Clone, Copy)]
pub struct StepResult {
    pub y1: State,
    /// f(t0 + h, y1): the first stage of the next step (FSAL).
    pub k7: State,
    /// RMS norm of the error estimate scaled by atol + rtol max(|y0|, |y1|); accept iff <= 1.
    pub err: f64,
    pub dense: Dense,
}

/// States of K independent lanes, component-major: `y[c][lane]`.
pub type Lanes<const K: usize> = [[f64; K]; 2];

/// y + h sum_i a_i k_i, arranged for latency: the stage that was just computed (the last
/// term) enters through one multiply and one add, ((y + sum_{i<last} (h a_i) k_i) +
/// (h a_last) k_last), the rest is summed while that stage is still being evaluated.
#[inline(always)]
fn axpy<const K: usize>(y: &Lanes<K>, h: &[f64; K], terms: &[(f64, &Lanes<K>)]) -> Lanes<K> {
    let mut out = *y;
    let (last, early) = match terms.split_last() {
        Some(x) => x,
        None => return out,
    };
    for c in 0..2 {
        for l in 0..K {
            let mut s = 0.0;
            for (a, k) in early {
                s += (a * h[l]) * k[c][l];
            }
            out[c][l] = (out[c][l] + s) + (last.0 * h[l]) * last.1[c][l];
        }
    }
    out
}

/// A right-hand side evaluated on K lanes at once.
pub trait LaneRhs<const K: usize> {
    fn eval(&mut self, t: &[f64; K], y: &Lanes<K>) -> Lanes<K>;
}

/// One-lane adapter of a scalar right-hand side.
struct OneLane<'a, F>(&'a mut F);

impl<F: FnMut(f64, &State) -> State> LaneRhs<1> for OneLane<'_, F> {
    #[inline(always)]
    fn eval(&mut self, t: &[f64; 1], y: &Lanes<1>) -> Lanes<1> {
        let r = (self.0)(t[0], &[y[0][0], y[1][0]]);
        [[r[0]], [r[1]]]
    }
}

/// One Dormand-Prince step from (t0, y0) with derivative `k1 = f(t0, y0)` and step `h`.
#[inline(always)]
pub fn step<F: FnMut(f64, &State) -> State>(
    f: &mut F,
    t0: f64,
    y0: &State,
    k1: &State,
    h: f64,
    rtol: f64,
    atol: f64,
) -> StepResult {
    let lane = |y: &State| [[y[0]], [y[1]]];
    let mut out = [EMPTY];
    step_lanes(
        &mut OneLane(f),
        &[t0],
        &lane(y0),
        &lane(k1),
        &[h],
        rtol,
        atol,
        &mut out,
    );
    out[0]
}

/// K independent Dormand-Prince steps computed together, one per lane (lane l from
/// (t0[l], y0[.][l]) with derivative k1[.][l] and step h[l]; `f` evaluates all lanes at once).
/// The lanes share no data, so the out-of-order core overlaps their dependency chains (and the
/// compiler may use SIMD across them); every lane performs exactly the floating-point
/// operations of a one-lane step in the same order, so its result is bit-for-bit that of
/// [`step`], whatever the other lanes hold.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn step_lanes<const K: usize, F: LaneRhs<K>>(
    f: &mut F,
    t0: &[f64; K],
    y0: &Lanes<K>,
    k1: &Lanes<K>,
    h: &[f64; K],
    rtol: f64,
    atol: f64,
    out: &mut [StepResult; K],
) {
    let at = |c: f64| -> [f64; K] { std::array::from_fn(|l| t0[l] + c * h[l]) };
    let t_end: [f64; K] = std::array::from_fn(|l| t0[l] + h[l]);
    let mut f = |t: &[f64; K], y: &Lanes<K>| f.eval(t, y);
    let k2 = f(&at(C[1]), &axpy(y0, h, &[(A_1[0], k1)]));
    let k3 = f(&at(C[2]), &axpy(y0, h, &[(A_2[0], k1), (A_2[1], &k2)]));
    let k4 = f(
        &at(C[3]),
        &axpy(y0, h, &[(A_3[0], k1), (A_3[1], &k2), (A_3[2], &k3)]),
    );
    let k5 = f(
        &at(C[4]),
        &axpy(
            y0,
            h,
            &[(A_4[0], k1), (A_4[1], &k2), (A_4[2], &k3), (A_4[3], &k4)],
        ),
    );
    let k6 = f(
        &t_end,
        &axpy(
            y0,
            h,
            &[
                (A_5[0], k1),
                (A_5[1], &k2),
                (A_5[2], &k3),
                (A_5[3], &k4),
                (A_5[4], &k5),
            ],
        ),
    );
    // B[1] = 0.
    let y1 = axpy(
        y0,
        h,
        &[
            (B[0], k1),
            (B[2], &k3),
            (B[3], &k4),
            (B[4], &k5),
            (B[5], &k6),
        ],
    );
    let k7 = f(&t_end, &y1);
    let ks: [&Lanes<K>; 7] = [k1, &k2, &k3, &k4, &k5, &k6, &k7];
    // The error norms of all lanes together (one loop over the lanes per operation).
    let mut err2 = [0.0; K];
    for c in 0..2 {
        for l in 0..K {
            let mut e = 0.0;
            for j in 0..7 {
                // Zero weights (E[1]) skipped: adding the exact zero 0 * k changes nothing
                // (up to the sign of a zero sum); the condition folds at compile time.
                if E[j] != 0.0 {
                    e += E[j] * ks[j][c][l];
                }
            }
            let sc = atol + rtol * y0[c][l].abs().max(y1[c][l].abs());
            let r = h[l] * e / sc;
            err2[l] += r * r;
        }
    }
    let mut err = [0.0; K];
    for l in 0..K {
        err[l] = (0.5 * err2[l]).sqrt();
    }
    for (l, o) in out.iter_mut().enumerate() {
        let mut q = [[0.0; 2]; 4];
        for (i, qi) in q.iter_mut().enumerate() {
            for c in 0..2 {
                let mut s = 0.0;
                for j in 0..7 {
                    // The zero entries of P (row 1, column 0 below row 0) skipped, as for E.
                    if P[j][i] != 0.0 {
                        s += P[j][i] * ks[j][c][l];
                    }
                }
                qi[c] = h[l] * s;
            }
        }
        *o = StepResult {
            y1: [y1[0][l], y1[1][l]],
            k7: [k7[0][l], k7[1][l]],
            err: err[l],
            dense: Dense {
                t0: t0[l],
                h: h[l],
                y0: [y0[0][l], y0[1][l]],
                q,
            },
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifth_order_on_harmonic_oscillator_and_dense_matches_endpoint() {
        // y'' = -y: exact y = cos t. Local error of a 5th-order method ~ h^6; halving h divides
        // the global error after a fixed time by ~32.
        let mut f = |_t: f64, y: &State| [y[1], -y[0]];
        let run = |n: usize, f: &mut dyn FnMut(f64, &State) -> State| {
            let h = 1.0 / n as f64;
            let mut y = [1.0, 0.0];
            let mut t = 0.0;
            let mut k = f(t, &y);
            let mut g = |t: f64, y: &State| f(t, y);
            for _ in 0..n {
                let s = step(&mut g, t, &y, &k, h, 1e-6, 1e-9);
                let end = s.dense.eval(1.0);
                assert!((end[0] - s.y1[0]).abs() < 1e-14 && (end[1] - s.y1[1]).abs() < 1e-14);
                y = s.y1;
                k = s.k7;
                t += h;
            }
            (y[0] - 1f64.cos()).abs()
        };
        let e1 = run(10, &mut f);
        let e2 = run(20, &mut f);
        let ratio = e1 / e2;
        assert!(ratio > 25.0 && ratio < 40.0, "ratio {ratio} e1 {e1}");
        // Dense output is 4th order: mid-step error of one step h = 0.1 is ~h^5.
        let mut g = |_t: f64, y: &State| [y[1], -y[0]];
        let k = [0.0, -1.0];
        let s = step(&mut g, 0.0, &[1.0, 0.0], &k, 0.1, 1e-6, 1e-9);
        let mid = s.dense.eval(0.5);
        assert!(
            (mid[0] - 0.05f64.cos()).abs() < 1e-7,
            "{}",
            mid[0] - 0.05f64.cos()
        );
        let (lo, hi) = s.dense.bounds(0);
        assert!(lo <= 0.1f64.cos() && hi >= 1.0);
        // Bernstein bounds enclose the quartic and are tight at the ends for a monotone one.
        for i in 0..=100 {
            let y = s.dense.comp(0, i as f64 / 100.0);
            assert!(y >= lo && y <= hi);
        }
        assert!(hi - 1.0 < 1e-12 && 0.1f64.cos() - lo < 1e-6, "{lo} {hi}");
        // dcomp is the theta-derivative: h * y'(t).
        assert!((s.dense.dcomp(0, 0.5) / 0.1 + 0.05f64.sin()).abs() < 1e-6);
    }
}
