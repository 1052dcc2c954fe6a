//! Hill's method for the single-harmonic solution (eqs 31-36 of the paper, errata item 12 of the docs).
//!
//! A perturbation `y = e^(lambda t) (a sin wt + b cos wt)` of the solution, projected like the
//! residual, gives `(J + lambda D1 + lambda^2 D2) (a, b) = 0` with `J = dR/d(Xs, Xc)`,
//! `D1 = [[c, -2 w m], [2 w m, c]]` (sign checked against our residual: the sine row of
//! `y'` is `lambda a - w b`, the cosine row `lambda b + w a`) and `D2 = m I`. Its determinant is
//!
//! ```text
//! m^2 l^4 + 2 c m l^3 + (4 m^2 w^2 + m (a11 + a22) + c^2) l^2
//!   + (2 w m (a21 - a12) + c (a11 + a22)) l + det J = 0.
//! ```
//!
//! Solved in `mu = lambda / w` (coefficients O(1)). The Floquet exponents are the two roots with
//! the smallest |Im|; the solution is stable iff both have negative real part.

use num_complex::Complex64;

/// Floquet exponents of one periodic solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floquet {
    /// The two roots with the smallest |Im lambda| [1/s], ordered by real part (largest first).
    pub exponents: [Complex64; 2],
    /// All four roots of the quartic [1/s].
    pub roots: [Complex64; 4],
    /// max Re of the two exponents [1/s].
    pub max_re: f64,
}

// Relative tolerance on Re(mu) = Re(lambda)/omega below which a point counts as marginal:
// the quartic roots are accurate to ~1e-15 for simple roots and ~1e-8 at double roots.
pub use crate::cont::MARGINAL_TOL;

/// Floquet exponents for mass `m` [kg], damping `c` [N s/m], frequency `omega` [rad/s] and
/// the 2x2 Jacobian `a = dR/d(Xs, Xc)` [N/m].
pub fn floquet(m: f64, c: f64, omega: f64, a: [[f64; 2]; 2]) -> Floquet {
    let (w, tr) = (omega, a[0][0] + a[1][1]);
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let mw = m * w;
    let p3 = 2.0 * c / mw;
    let p2 = 4.0 + tr / (mw * w) + (c / mw) * (c / mw);
    let p1 = (c * tr + 2.0 * w * m * (a[1][0] - a[0][1])) / (mw * mw * w);
    let p0 = det / (mw * mw * w * w);
    let mu = if p3 == 0.0 && p1 == 0.0 {
        biquadratic(p2, p0)
    } else {
        // warm start: roots of the even part, mu -> mu + shift (the odd part is the damping
        // and friction), separated slightly so that double roots do not stall Aberth
        let shift = Complex64::new(-0.25 * p3, 0.0);
        let mut z0 = biquadratic(p2, p0);
        for (k, zk) in z0.iter_mut().enumerate() {
            *zk += shift + Complex64::from_polar(1e-3, 0.3 + 1.7 * k as f64);
        }
        aberth([p0, p1, p2, p3], z0)
    };
    let mut idx = [0usize, 1, 2, 3];
    idx.sort_by(|&i, &j| mu[i].im.abs().total_cmp(&mu[j].im.abs()));
    let mut e = [mu[idx[0]] * w, mu[idx[1]] * w];
    if e[1].re > e[0].re {
        e.swap(0, 1);
    }
    Floquet {
        exponents: e,
        roots: [mu[0] * w, mu[1] * w, mu[2] * w, mu[3] * w],
        max_re: e[0].re,
    }
}

/// Roots of mu^4 + p2 mu^2 + p0 (exact zero real parts for negative real mu^2).
fn biquadratic(p2: f64, p0: f64) -> [Complex64; 4] {
    let disc = p2 * p2 - 4.0 * p0;
    let x = if disc >= 0.0 {
        let sq = disc.sqrt();
        // stable quadratic formula
        let x1 = -0.5 * (p2 + p2.signum() * sq);
        let x2 = if x1 != 0.0 { p0 / x1 } else { -p2 - x1 };
        [Complex64::new(x1, 0.0), Complex64::new(x2, 0.0)]
    } else {
        let sq = (-disc).sqrt();
        [
            Complex64::new(-0.5 * p2, 0.5 * sq),
            Complex64::new(-0.5 * p2, -0.5 * sq),
        ]
    };
    let root = |x: Complex64| -> Complex64 {
        if x.im == 0.0 {
            if x.re <= 0.0 {
                Complex64::new(0.0, (-x.re).sqrt())
            } else {
                Complex64::new(x.re.sqrt(), 0.0)
            }
        } else {
            x.sqrt()
        }
    };
    let (r1, r2) = (root(x[0]), root(x[1]));
    [r1, -r1, r2, -r2]
}

/// Roots of the monic quartic mu^4 + p[3] mu^3 + p[2] mu^2 + p[1] mu + p[0] by Aberth-Ehrlich
/// iteration followed by Newton polishing.
fn aberth(p: [f64; 4], z0: [Complex64; 4]) -> [Complex64; 4] {
    let eval = |z: Complex64| -> (Complex64, Complex64) {
        let mut v = Complex64::new(1.0, 0.0);
        let mut dv = Complex64::new(0.0, 0.0);
        for &ck in p.iter().rev() {
            dv = dv * z + v;
            v = v * z + ck;
        }
        (v, dv)
    };
    let mut z = z0;
    if z.iter().any(|v| !v.is_finite()) {
        // Fujiwara-type radius for an initial circle.
        let rad = p[3]
            .abs()
            .max(p[2].abs().sqrt())
            .max(p[1].abs().cbrt())
            .max(p[0].abs().sqrt().sqrt())
            .max(1e-3);
        for (k, zk) in z.iter_mut().enumerate() {
            *zk = Complex64::from_polar(rad, 0.4 + std::f64::consts::FRAC_PI_2 * k as f64);
        }
    }
    for _ in 0..500 {
        let mut maxw: f64 = 0.0;
        for k in 0..4 {
            let (v, dv) = eval(z[k]);
            if v == Complex64::new(0.0, 0.0) {
                continue;
            }
            let ratio = v / dv;
            let mut sum = Complex64::new(0.0, 0.0);
            for (j, zj) in z.iter().enumerate() {
                if j != k {
                    sum += 1.0 / (z[k] - zj);
                }
            }
            let wk = ratio / (1.0 - ratio * sum);
            if wk.is_finite() {
                z[k] -= wk;
                maxw = maxw.max(wk.norm() / z[k].norm().max(1e-300));
            }
        }
        if maxw < 1e-15 {
            break;
        }
    }
    for zk in z.iter_mut() {
        for _ in 0..2 {
            let (v, dv) = eval(*zk);
            let step = v / dv;
            if step.is_finite() {
                *zk -= step;
            }
        }
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quartic(m: f64, c: f64, w: f64, a: [[f64; 2]; 2], l: Complex64) -> Complex64 {
        let tr = a[0][0] + a[1][1];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let mut v = Complex64::new(m * m, 0.0);
        for ck in [
            2.0 * c * m,
            4.0 * m * m * w * w + m * tr + c * c,
            2.0 * w * m * (a[1][0] - a[0][1]) + c * tr,
            det,
        ] {
            v = v * l + ck;
        }
        v
    }

    #[test]
    fn roots_satisfy_the_quartic_and_the_determinant() {
        let (m, c, w) = (1.0, 4.2, 30.0);
        for a in [
            [[-500.0, -126.0], [126.0, -700.0]],
            [[2e4, 300.0], [-50.0, -3e3]],
            [[-900.0, 0.0], [0.0, -900.0]],
        ] {
            let f = floquet(m, c, w, a);
            for l in f.roots {
                let scale = (m * l.norm().powi(2) + 2.0 * m * w * l.norm() + 3e4).powi(2);
                assert!(quartic(m, c, w, a, l).norm() < 1e-12 * scale, "{l}");
                // det(J + l D1 + l^2 D2) = 0 directly
                let m11 = a[0][0] + c * l + m * l * l;
                let m22 = a[1][1] + c * l + m * l * l;
                let m12 = a[0][1] - 2.0 * w * m * l;
                let m21 = a[1][0] + 2.0 * w * m * l;
                assert!((m11 * m22 - m12 * m21).norm() < 1e-12 * scale);
            }
        }
    }

    #[test]
    fn linear_oscillator_exponents_are_the_free_decay_shifted() {
        // For a linear spring k the perturbation is the free decay e^{s t} with
        // m s^2 + c s + k = 0; in Hill's form lambda = s -+ i w. The two with the smallest
        // |Im| are s_+ - i w and its conjugate partner, with Re = -c/(2m).
        let (m, k, c) = (1.0, 2e4, 4.2);
        let w = 100.0;
        let a = [[k - m * w * w, -c * w], [c * w, k - m * w * w]];
        let f = floquet(m, c, w, a);
        for e in f.exponents {
            assert!((e.re + c / (2.0 * m)).abs() < 1e-9 * w, "{e}");
        }
    }

    #[test]
    fn undamped_symmetric_jacobian_is_exactly_marginal() {
        let f = floquet(1.0, 0.0, 50.0, [[-1000.0, 10.0], [10.0, -1500.0]]);
        assert_eq!(f.max_re, 0.0);
        // one negative determinant: a positive real root
        let f = floquet(1.0, 0.0, 50.0, [[1000.0, 10.0], [10.0, -1500.0]]);
        assert!(f.max_re > 0.0);
    }
}
