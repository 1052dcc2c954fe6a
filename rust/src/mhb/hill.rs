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
//! solved by the eigenvalues of the real Schur form (bounded iterations), see
//! [`schur_eigenvalues`].
//!
//! The spectrum is the family `lambda_i + i k omega` of the true exponents, truncated. The
//! Floquet exponents are the two eigenvalues with the smallest |Im| (the centre of each family,
//! furthest from the truncation edge). Accuracy indicator: the siblings `lambda +- i omega` of a
//! well-resolved exponent are also eigenvalues; `accuracy = max over both exponents and both
//! shifts of (distance to the nearest eigenvalue) / omega`. It is ~1e-12 for a converged
//! spectrum and grows when H is too small for the perturbation.

use nalgebra::linalg::givens::GivensRotation;
use nalgebra::linalg::householder;
use nalgebra::{Const, DMatrix, Dyn, Hessenberg, Schur, Vector2, Vector3};
use num_complex::Complex64;

use crate::error::{invalid, QzsError, Result};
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
        return invalid(
            "jac",
            jac.nrows() as f64,
            "an n x n (or n x (n+1)) Jacobian for the layout's n unknowns",
        );
    }
    if !(m > 0.0 && m.is_finite() && c >= 0.0 && c.is_finite() && omega > 0.0 && omega.is_finite())
    {
        return invalid("omega", omega, "0 < m, 0 <= c, 0 < omega, all finite");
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
    if a.as_slice().iter().any(|v| !v.is_finite()) {
        return invalid("jac", f64::NAN, "finite Jacobian entries");
    }
    schur_eigenvalues(a, HILL_SCHUR_EPS, HILL_SCHUR_MAX_ITER).ok_or_else(|| {
        QzsError::NoConvergence {
            what: "Hill eigenvalues (real Schur form)",
            detail: format!("omega = {omega} rad/s, {} x {}", 2 * n, 2 * n),
        }
    })
}

/// Deflation tolerance of the Hill QR iteration (relative to the neighbouring diagonal).
pub(crate) const HILL_SCHUR_EPS: f64 = 1e-15;
/// Iteration cap of the Hill QR iteration (a QR sweep converges a block in a few sweeps).
pub(crate) const HILL_SCHUR_MAX_ITER: usize = 10_000;

/// The eigenvalues of `m`, in the order and to the bit of
/// `Schur::try_new(m, eps, max_niter)?.complex_eigenvalues()` (nalgebra 0.35), at a fraction of
/// its cost: the same Hessenberg reduction and implicit double-shift QR sweeps, but without the
/// orthogonal factor (neither assembled from the Hessenberg reflectors nor updated by the
/// sweeps), with each reflection applied only inside the active window `[start, end]`
/// instead of to whole rows and columns of `T`, and the sweeps on the raw column-major storage
/// (no views, no workspace).
///
/// Why the bits are the same: every entry is computed by the floating operations of nalgebra's
/// routines in their order (see [`reflect_window`]); a reflection (rotation) updates each
/// column (row) it touches from that column's (row's) own entries only, so restricting it to
/// the window leaves every entry with both indices inside the window computed by the same
/// operations; the deflation tests and the eigenvalue formulas read only such entries (entries
/// of a later, higher window are never written by a sweep on a lower one, in either version).
/// `None`: no convergence in `max_niter` sweeps (as `Schur::try_new`).
pub fn schur_eigenvalues(
    mut m: DMatrix<f64>,
    eps: f64,
    max_niter: usize,
) -> Option<Vec<Complex64>> {
    let dim = m.nrows();
    assert_eq!(dim, m.ncols(), "schur_eigenvalues needs a square matrix");
    if dim <= 2 {
        // nalgebra's closed-form small cases
        let s = Schur::try_new(m, eps, max_niter)?;
        return Some(s.complex_eigenvalues().iter().copied().collect());
    }
    // nalgebra's `camax` (|first|, then `if a >= |x| { a } else { |x| }` in storage order)
    let ms = m.as_slice();
    let amax = ms[1..]
        .iter()
        .fold(ms[0].abs(), |a, x| if a >= x.abs() { a } else { x.abs() });
    if amax != 0.0 {
        m.unscale_mut(amax);
    }
    let mut t = Hessenberg::new(m).unpack_h();
    let mut niter = 0;
    let (mut start, mut end) = delimit_subproblem(t.as_mut_slice(), dim, eps, dim - 1);
    while end != start {
        let subdim = end - start + 1;
        if subdim > 2 {
            double_shift_sweep(t.as_mut_slice(), dim, start, end);
        } else {
            // decouple the 2x2 block if it has real eigenvalues
            if let Some(rot) = basis_2x2(t.as_slice(), dim, start) {
                let inv_rot = rot.inverse();
                inv_rot.rotate(
                    &mut t.generic_view_mut((start, start), (Const::<2>, Dyn(end + 1 - start))),
                );
                rot.rotate_rows(
                    &mut t.generic_view_mut((start, start), (Dyn(end + 1 - start), Const::<2>)),
                );
                t[(end, start)] = 0.0;
            }
            if end > 2 {
                end -= 2;
            } else {
                break;
            }
        }
        let sub = delimit_subproblem(t.as_mut_slice(), dim, eps, end);
        start = sub.0;
        end = sub.1;
        niter += 1;
        if niter == max_niter {
            return None;
        }
    }
    t.scale_mut(amax);
    // the eigenvalues of the quasi-triangular T, as nalgebra's complex_eigenvalues
    let mut out = Vec::with_capacity(dim);
    let mut mi = 0;
    while mi < dim - 1 {
        let n = mi + 1;
        if t[(n, mi)] == 0.0 {
            out.push(Complex64::new(t[(mi, mi)], 0.0));
            mi += 1;
        } else {
            let (hmm, hnm, hmn, hnn) = (t[(mi, mi)], t[(n, mi)], t[(mi, n)], t[(n, n)]);
            let val = (hmm - hnn) * 0.5;
            let discr = hnm * hmn + val * val;
            let sqrt_discr = Complex64::new(0.0, (-discr).sqrt());
            let half_tra = (hnn + hmm) * 0.5;
            out.push(Complex64::new(half_tra, 0.0) + sqrt_discr);
            out.push(Complex64::new(half_tra, 0.0) - sqrt_discr);
            mi += 2;
        }
    }
    if mi == dim - 1 {
        out.push(Complex64::new(t[(mi, mi)], 0.0));
    }
    Some(out)
}

/// One implicit double-shift QR sweep of nalgebra's Schur iteration on the window `[start,
/// end]` (more than 2 x 2) of the column-major `t` (dim x dim): the shifted first column, the
/// 3-vector reflections that chase the bulge (`householder::reflection_axis_mut`, nalgebra's
/// own) and the closing 2-vector one, each applied by [`reflect_window`].
fn double_shift_sweep(t: &mut [f64], dim: usize, start: usize, end: usize) {
    assert!(start + 2 <= end && end < dim && t.len() == dim * dim);
    let p = t.as_mut_ptr();
    // SAFETY: every entry read or written is (i, j) with i, j <= end < dim, at i + j dim
    let e = |i: usize, j: usize| unsafe { p.add(i + j * dim) };
    let (m, n) = (end - 1, end);
    unsafe {
        let h11 = *e(start, start);
        let h12 = *e(start, start + 1);
        let h21 = *e(start + 1, start);
        let h22 = *e(start + 1, start + 1);
        let h32 = *e(start + 2, start + 1);
        let hnn = *e(n, n);
        let hmm = *e(m, m);
        let hnm = *e(n, m);
        let hmn = *e(m, n);
        let tra = hnn + hmm;
        let det = hnn * hmm - hnm * hmn;
        let mut axis = Vector3::new(
            h11 * h11 + h12 * h21 - tra * h11 + det,
            h21 * (h11 + h22 - tra),
            h21 * h32,
        );
        for k in start..n - 1 {
            let (norm, not_zero) = householder::reflection_axis_mut(&mut axis);
            if not_zero {
                if k > start {
                    *e(k, k - 1) = norm;
                    *e(k + 1, k - 1) = 0.0;
                    *e(k + 2, k - 1) = 0.0;
                }
                let rows_end = (k + 4).min(end + 1);
                reflect_window(p, dim, k, start, rows_end, end, [axis.x, axis.y, axis.z]);
            }
            axis.x = *e(k + 1, k);
            axis.y = *e(k + 2, k);
            if k < n - 2 {
                axis.z = *e(k + 3, k);
            }
        }
        let mut axis = Vector2::new(axis.x, axis.y);
        let (norm, not_zero) = householder::reflection_axis_mut(&mut axis);
        if not_zero {
            *e(m, m - 1) = norm;
            *e(n, m - 1) = 0.0;
            reflect_window(p, dim, m, start, end + 1, end, [axis.x, axis.y]);
        }
    }
}

/// The reflection `I - 2 a a^T` of a sweep, applied from the left to rows `k..k+N` of columns
/// `k..=end`, then from the right to columns `k..k+N` of rows `start..rows_end`, on the
/// column-major `p` (dim x dim). The bits of nalgebra's `Reflection::reflect` (per column the
/// fixed-size dot summed left to right, times -2, then the axpy `f a_i + x_i`) and
/// `reflect_rows` (per row the dot as its gemv accumulates it, `x_0 a_0`, then `x_i a_i + w`,
/// then gerc's axpy `(-2 a_i) w + x_i`; a row needs only its own entries, so the two passes are
/// fused, and two rows are done side by side).
///
/// # Safety
/// `start <= k`, `k + N <= end + 1`, `rows_end <= end + 1`, `end < dim`, `p` valid for dim x dim.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // the loops index the axis and the columns in step
unsafe fn reflect_window<const N: usize>(
    p: *mut f64,
    dim: usize,
    k: usize,
    start: usize,
    rows_end: usize,
    end: usize,
    a: [f64; N],
) {
    unsafe {
        let col = |x: *mut f64| {
            let mut d = a[0] * *x;
            for i in 1..N {
                d += a[i] * *x.add(i);
            }
            let f = d * -2.0;
            for i in 0..N {
                *x.add(i) += f * a[i];
            }
        };
        let mut x = p.add(k + k * dim);
        for _ in 0..(end + 1 - k) / 2 {
            col(x);
            col(x.add(dim));
            x = x.wrapping_add(2 * dim);
        }
        if (end + 1 - k) % 2 == 1 {
            col(x);
        }
        let b = a.map(|x| -2.0 * x);
        let mut r = start;
        while r + 1 < rows_end {
            let x = p.add(r + k * dim);
            let y: [[f64; 2]; N] = std::array::from_fn(|i| [*x.add(i * dim), *x.add(i * dim + 1)]);
            let mut w = [y[0][0] * a[0], y[0][1] * a[0]];
            for i in 1..N {
                w = [y[i][0] * a[i] + w[0], y[i][1] * a[i] + w[1]];
            }
            for i in 0..N {
                *x.add(i * dim) = y[i][0] + b[i] * w[0];
                *x.add(i * dim + 1) = y[i][1] + b[i] * w[1];
            }
            r += 2;
        }
        if r < rows_end {
            let x = p.add(r + k * dim);
            let mut w = *x * a[0];
            for i in 1..N {
                w += *x.add(i * dim) * a[i];
            }
            for i in 0..N {
                *x.add(i * dim) += b[i] * w;
            }
        }
    }
}

/// nalgebra's `delimit_subproblem` of the Schur iteration (the same tests, in the same order),
/// on the column-major `t` (dim x dim).
fn delimit_subproblem(t: &mut [f64], dim: usize, eps: f64, end: usize) -> (usize, usize) {
    assert!(end < dim && t.len() == dim * dim);
    let p = t.as_mut_ptr();
    // SAFETY: every entry read or written is (i, j) with i, j <= end < dim, at i + j dim
    let e = |i: usize, j: usize| unsafe { p.add(i + j * dim) };
    let small = |off: f64, i: usize| unsafe {
        off <= eps * eps || off <= eps * ((*e(i, i)).abs() + (*e(i - 1, i - 1)).abs())
    };
    let mut n = end;
    while n > 0 {
        let off = unsafe { (*e(n, n - 1)).abs() };
        if small(off, n) {
            unsafe { *e(n, n - 1) = 0.0 };
        } else {
            break;
        }
        n -= 1;
    }
    if n == 0 {
        return (0, 0);
    }
    let mut new_start = n - 1;
    while new_start > 0 {
        let off_diag = unsafe { *e(new_start, new_start - 1) };
        if off_diag == 0.0 || small(off_diag.abs(), new_start) {
            unsafe { *e(new_start, new_start - 1) = 0.0 };
            break;
        }
        new_start -= 1;
    }
    (new_start, n)
}

/// nalgebra's `compute_2x2_basis` on the block at (s, s): the rotation that triangulates a
/// 2x2 block with real eigenvalues; `None` for complex ones or an already triangular block.
fn basis_2x2(t: &[f64], dim: usize, s: usize) -> Option<GivensRotation<f64>> {
    let d = s + s * dim;
    let (h00, h01, h10, h11) = (t[d], t[d + dim], t[d + 1], t[d + dim + 1]);
    if h10 == 0.0 {
        return None;
    }
    let val = (h00 - h11) * 0.5;
    let discr = h10 * h01 + val * val;
    if discr.is_nan() || discr < 0.0 {
        return None;
    }
    let sq = discr.sqrt();
    let half_tra = (h00 + h11) * 0.5;
    let (e1, e2) = (half_tra + sq, half_tra - sq);
    let x1 = e1 - h11;
    let x2 = e2 - h11;
    if x1.abs() > x2.abs() {
        Some(GivensRotation::new(x1, h10).0)
    } else {
        Some(GivensRotation::new(x2, h10).0)
    }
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

    /// The eigenvalue-only QR against nalgebra's full real Schur form, bit for bit (same order,
    /// same bits of every real and imaginary part): random dense matrices of sizes 3..40,
    /// matrices with exactly repeated and real eigenvalue clusters (block-diagonal copies, so
    /// that deflation happens in the middle of a window and 2x2 blocks with real eigenvalues
    /// are decoupled), a zero matrix, and Hill companion matrices of random Jacobians.
    #[test]
    fn eigenvalue_only_qr_is_bitwise_nalgebra_schur() {
        let mut rnd = crate::testing::uniform();
        let check = |a: DMatrix<f64>| {
            let want: Vec<Complex64> = Schur::try_new(a.clone(), 1e-15, 10_000)
                .unwrap()
                .complex_eigenvalues()
                .iter()
                .copied()
                .collect();
            let got = schur_eigenvalues(a, 1e-15, 10_000).unwrap();
            assert_eq!(want.len(), got.len());
            for (x, y) in want.iter().zip(&got) {
                assert_eq!(x.re.to_bits(), y.re.to_bits(), "{want:?} vs {got:?}");
                assert_eq!(x.im.to_bits(), y.im.to_bits(), "{want:?} vs {got:?}");
            }
        };
        for n in 3..=40 {
            for _ in 0..3 {
                check(DMatrix::from_fn(n, n, |_, _| rnd()));
            }
            // symmetric: real eigenvalues only (2x2 blocks decoupled by rotations)
            let b = DMatrix::from_fn(n, n, |_, _| rnd());
            check(&b + b.transpose());
            // block-diagonal copies: exactly repeated eigenvalues, deflation mid-window
            let c = DMatrix::from_fn(n, n, |_, _| rnd());
            let mut d = DMatrix::zeros(2 * n, 2 * n);
            d.view_mut((0, 0), (n, n)).copy_from(&c);
            d.view_mut((n, n), (n, n)).copy_from(&c);
            check(d);
        }
        check(DMatrix::zeros(6, 6));
        check(DMatrix::identity(5, 5));
        // already triangular (deflation everywhere) and badly scaled (entries 1e-24..1e24)
        for n in [3usize, 8, 17] {
            check(DMatrix::from_fn(
                n,
                n,
                |i, j| if i <= j { rnd() } else { 0.0 },
            ));
            check(DMatrix::from_fn(n, n, |i, j| {
                rnd() * 10f64.powi(3 * (i as i32 - j as i32).clamp(-8, 8))
            }));
        }
        // Hill companion matrices of random stiffness-like Jacobians (through hill_spectrum)
        for h in [1usize, 3, 5, 7] {
            let lay = Layout::full(h).unwrap();
            let n = lay.len();
            let j = DMatrix::from_fn(n, n, |i, k| 2e4 * rnd() + if i == k { 3e4 } else { 0.0 });
            let (m, c, w) = (1.0, 4.2, 60.0);
            let mw2 = m * w * w;
            let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
            for i in 0..n {
                a[(i, n + i)] = 1.0;
                for k in 0..n {
                    a[(n + i, k)] = -j[(i, k)] / mw2;
                }
                a[(n + i, n + i)] = -c / (m * w);
            }
            check(a);
        }
    }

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
