//! Hill's method for multi-harmonic solutions.
//!
//! A perturbation `y = e^(lambda t) p(omega t)`, `p` a trigonometric polynomial on the FULL
//! harmonic set 0..=H (the (2H+1)-dimensional problem: with odd harmonics only, perturbations
//! that break the half-period symmetry would be missed), projected like the residual, gives the
//! quadratic eigenproblem
//!
//! ```text
//! (J + lambda (c I + 2 m omega D) + lambda^2 m I) v = 0
//! ```
//!
//! with `J = dR/dq` (the AFT Jacobian, which carries the stick/slip history of the element) and
//! `D` the theta-derivative in coefficient space (`(a_k, b_k) -> (-k b_k, k a_k)`). For H = 1 it
//! reduces to eqs 31-36 of the paper (`D1 = [[c, -2 w m], [2 w m, c]]`). Linearised to the
//! standard eigenproblem of size 2(2H+1):
//! `lambda [v; lambda v] = [[0, I], [-J/m, -(c I + 2 m omega D)/m]] [v; lambda v]`,
//! solved by the real Schur form (bounded iterations).
//!
//! The spectrum is the family `lambda_i + i k omega` of the true exponents, truncated. The
//! Floquet exponents are the two eigenvalues with the smallest |Im| (the centre of each family,
//! furthest from the truncation edge). Accuracy indicator: the siblings `lambda +- i omega` of a
//! well-resolved exponent are also eigenvalues; `accuracy = max over both exponents and both
//! shifts of (distance to the nearest eigenvalue) / omega`. It is ~1e-12 for a converged
//! spectrum and grows when H is too small for the perturbation.

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

use crate::error::{QzsError, Result};
use crate::mhb::aft::Layout;

/// Floquet exponents of one multi-harmonic solution.
#[derive(Debug, Clone, PartialEq)]
pub struct HillFloquet {
    /// The two exponents with the smallest |Im| [1/s], largest real part first.
    pub exponents: [Complex64; 2],
    /// max Re of the two [1/s].
    pub max_re: f64,
    /// Sibling-consistency indicator (dimensionless, see the module docs): the max of
    /// `accuracies`.
    pub accuracy: f64,
    /// The indicator of each exponent (same order as `exponents`; the first decides stability).
    pub accuracies: [f64; 2],
    /// The whole spectrum [1/s].
    pub spectrum: Vec<Complex64>,
}

/// Floquet exponents by Hill's method. `jac` is dR/dq [N/m] on the `layout` (n x n, or n x
/// (n+1) with the omega column, which is ignored); `m` [kg], `c` [N s/m], `omega` [rad/s].
pub fn hill_floquet(
    layout: &Layout,
    jac: &DMatrix<f64>,
    m: f64,
    c: f64,
    omega: f64,
) -> Result<HillFloquet> {
    let mu = hill_spectrum(layout, jac, m, c, omega)?;
    Ok(select_exponents(&mu, omega))
}

/// The whole Hill spectrum in `mu = lambda / omega` (dimensionless), see [`hill_floquet`].
pub fn hill_spectrum(
    layout: &Layout,
    jac: &DMatrix<f64>,
    m: f64,
    c: f64,
    omega: f64,
) -> Result<Vec<Complex64>> {
    let n = layout.len();
    if jac.nrows() != n || jac.ncols() < n {
        return Err(QzsError::InvalidParameter {
            name: "jac",
            value: jac.nrows() as f64,
            allowed: "an n x n (or n x (n+1)) Jacobian for the layout's n unknowns",
        });
    }
    if !(m > 0.0 && m.is_finite() && c >= 0.0 && c.is_finite() && omega > 0.0 && omega.is_finite())
    {
        return Err(QzsError::InvalidParameter {
            name: "omega",
            value: omega,
            allowed: "0 < m, 0 <= c, 0 < omega, all finite",
        });
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    // work in mu = lambda / omega so that the entries are O(1)
    let mw2 = m * omega * omega;
    let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        for j in 0..n {
            a[(n + i, j)] = -jac[(i, j)] / mw2;
        }
        a[(n + i, n + i)] = -c / (m * omega);
    }
    let off = layout.offset();
    for (i, &k) in layout.orders.iter().enumerate() {
        let (is, ic) = (off + 2 * i, off + 2 * i + 1);
        let kf = k as f64;
        // -(2 m omega D)/m / omega = -2 D
        a[(n + is, n + ic)] += 2.0 * kf;
        a[(n + ic, n + is)] -= 2.0 * kf;
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(QzsError::InvalidParameter {
            name: "jac",
            value: f64::NAN,
            allowed: "finite Jacobian entries",
        });
    }
    let schur = Schur::try_new(a, 1e-15, 10_000).ok_or_else(|| QzsError::NoConvergence {
        what: "Hill eigenvalues (real Schur form)",
        detail: format!("omega = {omega} rad/s, {} x {}", 2 * n, 2 * n),
    })?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

/// The two exponents with the smallest |Im mu| (ties: larger Re first, so that an unstable
/// real exponent is never hidden) and the sibling-consistency indicator, from a spectrum in
/// `mu = lambda / omega`; the result is in 1/s.
pub fn select_exponents(mu: &[Complex64], omega: f64) -> HillFloquet {
    let nan = Complex64::new(f64::NAN, f64::NAN);
    if mu.len() < 2 {
        return HillFloquet {
            exponents: [nan, nan],
            max_re: f64::NAN,
            accuracy: f64::NAN,
            accuracies: [f64::NAN; 2],
            spectrum: mu.iter().map(|z| z * omega).collect(),
        };
    }
    let mut idx: Vec<usize> = (0..mu.len()).collect();
    idx.sort_by(|&i, &j| {
        mu[i]
            .im
            .abs()
            .total_cmp(&mu[j].im.abs())
            .then(mu[j].re.total_cmp(&mu[i].re))
    });
    let mut e = [mu[idx[0]], mu[idx[1]]];
    if e[1].re > e[0].re {
        e.swap(0, 1);
    }
    let mut accs = [0.0f64; 2];
    for (a, ex) in accs.iter_mut().zip(e) {
        for sh in [1.0, -1.0] {
            let target = ex + Complex64::new(0.0, sh);
            let dist = mu
                .iter()
                .map(|z| (z - target).norm())
                .fold(f64::INFINITY, f64::min);
            *a = a.max(dist);
        }
    }
    let ew = [e[0] * omega, e[1] * omega];
    HillFloquet {
        exponents: ew,
        max_re: ew[0].re,
        accuracy: accs[0].max(accs[1]),
        accuracies: accs,
        spectrum: mu.iter().map(|z| z * omega).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hb::floquet;

    #[test]
    fn one_harmonic_equals_the_quartic() {
        let (m, c, w) = (1.0, 4.2, 30.0);
        let lay = Layout::odd(1).unwrap();
        for a in [
            [[-500.0, -126.0], [126.0, -700.0]],
            [[2e4, 300.0], [-50.0, -3e3]],
            [[-900.0, 0.0], [0.0, -900.0]],
        ] {
            let j = DMatrix::from_row_slice(2, 2, &[a[0][0], a[0][1], a[1][0], a[1][1]]);
            let h = hill_floquet(&lay, &j, m, c, w).unwrap();
            let f = floquet(m, c, w, a);
            for x in h.exponents.iter() {
                // both are exact root-finders of the same quartic: agree to rounding (1e-9 w
                // allows for the conditioning of near-double roots); a complex pair with equal
                // |Im| may be reported as either member (same stability)
                let dist = f
                    .exponents
                    .iter()
                    .map(|y| (x - y).norm().min((x - y.conj()).norm()))
                    .fold(f64::INFINITY, f64::min);
                assert!(dist < 1e-9 * w, "{x} vs {:?}", f.exponents);
            }
        }
    }

    #[test]
    fn linear_oscillator_all_harmonics() {
        // linear spring k: exponents s = -c/2m +- i sqrt(k/m - c^2/4m^2) shifted by i k w;
        // the two with the smallest |Im| have Re = -c/(2m), and siblings are exact
        let (m, k, c, w) = (1.0, 2e4, 4.2, 100.0);
        let lay = Layout::full(5).unwrap();
        let n = lay.len();
        let mut j = DMatrix::zeros(n, n);
        j[(0, 0)] = k;
        for (i, &h) in lay.orders.iter().enumerate() {
            let (is, ic) = (1 + 2 * i, 2 + 2 * i);
            let hf = h as f64;
            j[(is, is)] = k - m * hf * hf * w * w;
            j[(ic, ic)] = k - m * hf * hf * w * w;
            j[(is, ic)] = -c * hf * w;
            j[(ic, is)] = c * hf * w;
        }
        let f = hill_floquet(&lay, &j, m, c, w).unwrap();
        for e in f.exponents {
            assert!((e.re + c / (2.0 * m)).abs() < 1e-9 * w, "{e}");
        }
        assert!(f.accuracy < 1e-9, "{}", f.accuracy);
    }
}
