//! Carlson's symmetric elliptic integrals R_F and R_D by the duplication theorem
//! (B. C. Carlson, "Numerical computation of real or complex elliptic integrals",
//! Numer. Algorithms 10 (1995) 13-26), for real arguments and for a complex-conjugate pair
//! `(x, conj(x), z)` with real `z`, whose values are real.
//!
//! The conjugate-pair form is what the stick-slip Fourier coefficient reduces to (see
//! `model::element`): with `y = conj(x)` the duplication step stays on conjugate pairs because
//! `sqrt(x) sqrt(conj x) = |x|` and `sqrt(x) + sqrt(conj x) = 2 Re sqrt(x)` (principal branch,
//! `x` off the negative real axis), so one complex square root per step suffices.

use num_complex::Complex64;

/// Relative tolerance parameter `r` of Carlson (1995); the truncation error of the 5th-order
/// series is below `r` once `4^-n Q < |A_n|`.
const R_TOL: f64 = 1e-16;

/// The duplication sequence of (x, y, z) from `A_0 = a0` until `4^-n Q < |A_n|`, with
/// `Q = (c r)^(-1/6) max |A_0 - (x, y, z)|` (`c` = 3 for R_F, 1/4 for R_D): the last (x, y, A).
/// `step(sqrt z, z, lambda)` is called before each step (R_D's sum).
#[inline(always)]
fn duplicate(
    (mut x, mut y, mut z): (f64, f64, f64),
    a0: f64,
    c: f64,
    mut step: impl FnMut(f64, f64, f64),
) -> (f64, f64, f64) {
    let mut q =
        (c * R_TOL).powf(-1.0 / 6.0) * (a0 - x).abs().max((a0 - y).abs()).max((a0 - z).abs());
    let mut a = a0;
    for _ in 0..64 {
        if q < a.abs() {
            break;
        }
        let (sx, sy, sz) = (x.sqrt(), y.sqrt(), z.sqrt());
        let lam = sx * sy + sx * sz + sy * sz;
        step(sz, z, lam);
        x = 0.25 * (x + lam);
        y = 0.25 * (y + lam);
        z = 0.25 * (z + lam);
        a = 0.25 * (a + lam);
        q *= 0.25;
    }
    (x, y, a)
}

/// R_F(x, y, z) = 1/2 int_0^inf dt / sqrt((t+x)(t+y)(t+z)) for x, y, z >= 0, at most one zero.
pub fn rf(x: f64, y: f64, z: f64) -> f64 {
    let (x, y, a) = duplicate((x, y, z), (x + y + z) / 3.0, 3.0, |_, _, _| {});
    let xx = 1.0 - x / a;
    let yy = 1.0 - y / a;
    let zz = -(xx + yy);
    let e2 = xx * yy - zz * zz;
    let e3 = xx * yy * zz;
    (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0) / a.sqrt()
}

/// R_D(x, y, z) = 3/2 int_0^inf dt / (sqrt((t+x)(t+y)) (t+z)^(3/2)), x, y >= 0 (not both 0), z > 0.
pub fn rd(x: f64, y: f64, z: f64) -> f64 {
    let (mut sum, mut fac) = (0.0, 1.0);
    let (x, y, a) = duplicate((x, y, z), (x + y + 3.0 * z) / 5.0, 0.25, |sz, z, lam| {
        sum += fac / (sz * (z + lam));
        fac *= 0.25;
    });
    let xx = 1.0 - x / a;
    let yy = 1.0 - y / a;
    let zz = -(xx + yy) / 3.0;
    rd_series(xx * yy, zz, fac, a) + 3.0 * sum
}

/// The 5th-order series of R_D in terms of `p = X*Y` and `Z`, times `fac * A^-3/2`.
#[inline]
fn rd_series(p: f64, zz: f64, fac: f64, a: f64) -> f64 {
    let z2 = zz * zz;
    let e2 = p - 6.0 * z2;
    let e3 = (3.0 * p - 8.0 * z2) * zz;
    let e4 = 3.0 * (p - z2) * z2;
    let e5 = p * z2 * zz;
    fac / (a * a.sqrt())
        * (1.0 - 3.0 * e2 / 14.0 + e3 / 6.0 + 9.0 * e2 * e2 / 88.0
            - 3.0 * e4 / 22.0
            - 9.0 * e2 * e3 / 52.0
            + 3.0 * e5 / 26.0)
}

/// `(R_F(x, conj x, z), R_D(x, conj x, z))` for complex `x` off the negative real axis and real
/// `z > 0`. Both values are real. Computed together since they share the duplication sequence.
pub fn rf_rd_conj(x: Complex64, z: f64) -> (f64, f64) {
    let (mut x, mut z) = (x, z);
    let a0f = (2.0 * x.re + z) / 3.0;
    let a0d = (2.0 * x.re + 3.0 * z) / 5.0;
    let devf = (x - a0f).norm().max((z - a0f).abs());
    let devd = (x - a0d).norm().max((z - a0d).abs());
    let mut qf = (3.0 * R_TOL).powf(-1.0 / 6.0) * devf;
    let mut qd = (0.25 * R_TOL).powf(-1.0 / 6.0) * devd;
    let (mut af, mut ad) = (a0f, a0d);
    let mut sum = 0.0;
    let mut fac = 1.0;
    for _ in 0..64 {
        if qf < af.abs() && qd < ad.abs() {
            break;
        }
        let sx = x.sqrt();
        let sz = z.sqrt();
        let lam = x.norm() + 2.0 * sx.re * sz;
        sum += fac / (sz * (z + lam));
        fac *= 0.25;
        x = (x + lam) * 0.25;
        z = 0.25 * (z + lam);
        af = 0.25 * (af + lam);
        ad = 0.25 * (ad + lam);
        qf *= 0.25;
        qd *= 0.25;
    }
    // R_F: X = 1 - x/A, Y = conj(X), Z = -(X + Y) = -2 Re X.
    let xf = Complex64::new(1.0, 0.0) - x / af;
    let p = xf.norm_sqr();
    let zf = -2.0 * xf.re;
    let e2 = p - zf * zf;
    let e3 = p * zf;
    let rf = (1.0 - e2 / 10.0 + e3 / 14.0 + e2 * e2 / 24.0 - 3.0 * e2 * e3 / 44.0) / af.sqrt();
    // R_D: X = 1 - x/A, Y = conj(X), Z = -(X + Y)/3.
    let xd = Complex64::new(1.0, 0.0) - x / ad;
    let zd = -2.0 * xd.re / 3.0;
    let rd = rd_series(xd.norm_sqr(), zd, fac, ad) + 3.0 * sum;
    (rf, rd)
}

#[cfg(test)]
#[allow(clippy::excessive_precision)] // reference values quoted to the digits mpmath printed
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300)
    }

    #[test]
    fn known_values() {
        // References: mpmath.elliprf / elliprd at 30 digits.
        assert!(close(rf(1.0, 2.0, 0.0), 1.311_028_777_146_059_9, 4e-16));
        assert!(close(rf(2.0, 3.0, 4.0), 0.584_082_841_677_151_7, 4e-16));
        assert!(close(rd(0.0, 2.0, 1.0), 1.797_210_352_103_388_3, 4e-16));
        assert!(close(rd(2.0, 3.0, 4.0), 0.165_105_272_942_610_5, 4e-16));
        // Complete integrals: R_F(0,1,1) = pi/2, R_D(0,1,1) = 3 pi / 4.
        assert!(close(rf(0.0, 1.0, 1.0), PI / 2.0, 2e-16));
        assert!(close(rd(0.0, 1.0, 1.0), 0.75 * PI, 2e-16));
    }

    #[test]
    fn conjugate_pair_matches_real_on_axis_and_symmetric_values() {
        // On the real axis the pair reduces to R_F(x, x, z).
        for &(x, z) in &[(0.3, 1.0), (2.0, 0.5), (7.0, 3.0)] {
            let (f, d) = rf_rd_conj(Complex64::new(x, 0.0), z);
            assert!(close(f, rf(x, x, z), 4e-16));
            assert!(close(d, rd(x, x, z), 4e-16));
        }
        // mpmath.elliprf(1+1j, 1-1j, 1) and elliprd(1+1j, 1-1j, 1), 30 digits.
        let (f, d) = rf_rd_conj(Complex64::new(1.0, 1.0), 1.0);
        assert!(close(f, 0.927_037_338_650_685_96, 4e-16), "{f}");
        assert!(close(d, 0.850_500_716_368_673_94, 4e-16), "{d}");
        // Far from the axis, negative real part (mpmath, 30 digits).
        let (f, d) = rf_rd_conj(Complex64::new(-3.0, 40.0), 1.0);
        assert!(close(f, 0.274_568_289_045_496_44, 4e-16), "{f}");
        assert!(close(d, 0.065_603_733_891_363_49, 4e-16), "{d}");
    }
}
