//! Sensitivities of the metrics by the implicit-function theorem, with every derivative exact
//! (forward-mode dual numbers over the residual assembly, fed with the element's analytic
//! parameter derivatives of [`crate::model::jet`]).
//!
//! One evaluation of `Phi(x, p) = ([R1, R2] / (kv Z), h, Q)` on dual numbers in the eleven
//! directions `(Xs, Xc, omega, m, kv, kh, a, L0, slip_force, zeta, Z)` gives the whole
//! `d Phi / d(x, p)`: the element coefficients enter as `f(U(x, Z), p)` with
//! `df = f' dU + f_p dp` (and likewise `f'` with `f''` and `f'_p`), so the Jacobian entries
//! that the fold and peak conditions `h` are made of carry their own first derivatives, i.e.
//! the second derivatives of R (state-state and state-parameter) that those conditions need.
//! The viscous coefficient `c = 2 zeta sqrt(kv m)`, the scale `kv Z` and the slip deflection
//! `d(p)` (`d_p = (F_p - g_p(d)) / k(d)`) are duals too.

use std::f64::consts::PI;

use super::{iso_of, solve3, Cond, Qty, N_PARAMS};
use crate::error::Result;
use crate::hb::residual::assemble;
use crate::math::dual::{Dual, Scalar};
use crate::model::element::Element;
use crate::model::jet::{slip_deflection_gradient, N_EP};
use crate::model::params::Isolator;

/// The directions: x = (Xs, Xc, omega), then the parameters in `PARAM_NAMES` order.
const NV: usize = 3 + N_PARAMS;
type D = Dual<NV>;
/// Direction of each element parameter (kv, kh, a, L0, slip_force).
const EP_DIR: [usize; N_EP] = [4, 5, 6, 7, 8];

/// The extra condition `h` (scaled as in the module doc of `design`) and the quantity `q` at a
/// point, from the residual `r`, its Jacobian `jac`, the relative amplitude `u` and the slip
/// deflection `d` (infinite without friction).
#[allow(clippy::too_many_arguments)]
pub(super) fn conditions<T: Scalar>(
    r: [T; 2],
    jac: [[T; 3]; 2],
    x: [T; 3],
    u: T,
    d: T,
    z: T,
    kv: T,
    c: T,
    slip_force: T,
    cond: Cond,
    q: Qty,
) -> ([T; 3], T) {
    let one = T::cst(1.0);
    let scale = kv * z;
    let j = &jac;
    let h = match cond {
        Cond::Fold => (j[0][0] * j[1][1] - j[0][1] * j[1][0]) / (scale * scale / (z * z)),
        Cond::PeakAbs | Cond::PeakU => {
            // tangent r1 x r2 of the (Xs, Xc, omega) rows
            let t = [
                j[0][1] * j[1][2] - j[0][2] * j[1][1],
                j[0][2] * j[1][0] - j[0][0] * j[1][2],
                j[0][0] * j[1][1] - j[0][1] * j[1][0],
            ];
            let g = if cond == Cond::PeakAbs {
                let xa = x[0].hypot(x[1]);
                [x[0] / xa, x[1] / xa]
            } else {
                [(x[0] - z) / u, x[1] / u]
            };
            (g[0] * t[0] + g[1] * t[1]) * z / (scale * scale)
        }
        Cond::Kink => (u - d) / z,
        Cond::Iso => (x[0] * x[0] + x[1] * x[1]) / (z * z) - one,
        Cond::Edge(w) => (x[2] - T::cst(w)) / T::cst(w),
    };
    let qv = match q {
        Qty::TAbs => x[0].hypot(x[1]) / z,
        Qty::TRel => u / z,
        Qty::U => u,
        Qty::Omega => x[2],
        Qty::Energy => {
            let fr = if cond != Cond::Kink && d.val().is_finite() && (u - d).val() > 0.0 {
                T::cst(4.0) * slip_force * (u - d)
            } else {
                T::cst(0.0)
            };
            T::cst(PI) * c * x[2] * u * u + fr
        }
    };
    ([r[0] / scale, r[1] / scale, h], qv)
}

/// `(Phi, Q)` at `(x0, p0)` on dual numbers (see the module doc). At a slip kink the stuck
/// side's coefficients (those of the frictionless element): along `U = d` the two one-sided
/// linearisations agree (the jump of `df_c/dU` times `dU = dd` cancels the slip side's
/// `df_c/dp`).
fn phi_dual(
    p0: &[f64; N_PARAMS],
    base: &Isolator,
    x0: [f64; 3],
    cond: Cond,
    q: Qty,
) -> Result<([D; 3], D)> {
    let (iso, _) = iso_of(p0, base)?;
    let el = Element::new(&iso)?;
    let var = |k: usize, v: f64| {
        if v.is_finite() {
            D::var(v, k)
        } else {
            D::cst(v)
        }
    };
    let x = [var(0, x0[0]), var(1, x0[1]), var(2, x0[2])];
    let p: [D; N_PARAMS] = std::array::from_fn(|j| var(3 + j, p0[j]));
    let [m, kv, _, _, _, sf, zeta, z] = p;
    let c = D::cst(2.0) * zeta * (kv * m).sqrt();
    let pr = x[0] - z;
    let u = pr.hypot(x[1]);
    let jet = el.jet(u.v, cond == Cond::Kink)?;
    // f(U(x, Z), p): value, derivative along U, partials along the element parameters
    let lift = |v: f64, du: f64, dp: &[f64; N_EP]| {
        let mut g = u.d;
        for k in &mut g {
            *k *= du;
        }
        for (j, &dir) in EP_DIR.iter().enumerate() {
            if p0[dir - 3].is_finite() {
                g[dir] += dp[j];
            }
        }
        D::new(v, g)
    };
    let f = [
        lift(jet.f.fs, jet.f.dfs, &jet.fs_p),
        lift(jet.f.fc, jet.f.dfc, &jet.fc_p),
        lift(jet.f.dfs, jet.d2fs, &jet.dfs_p),
        lift(jet.f.dfc, jet.d2fc, &jet.dfc_p),
    ];
    let (cp, sq) = if u.v > 0.0 {
        (pr / u, x[1] / u)
    } else {
        (D::cst(1.0), D::cst(0.0))
    };
    let (r, jac) = assemble(m, c, x[2], x[0], x[1], pr, u, cp, sq, f);
    let dv = el.slip_deflection();
    let d = if dv.is_finite() {
        let g = slip_deflection_gradient(&iso, dv);
        let mut dd = [0.0; NV];
        for (j, &dir) in EP_DIR.iter().enumerate() {
            dd[dir] = g[j];
        }
        D::new(dv, dd)
    } else {
        D::cst(dv)
    };
    Ok(conditions(r, jac, x, u, d, z, kv, c, sf, cond, q))
}

/// d Q / d p for the metric point `x0` pinned by `R = 0` and `cond`: `dx/dp = -A^-1 b` with
/// `A = dPhi/dx`, `b = dPhi/dp`, then `dQ/dp = grad_x Q . dx/dp + dQ/dp|_x`. NaN for a
/// parameter that is not finite (the slip force of a frictionless isolator).
pub(super) fn sensitivity(
    p0: &[f64; N_PARAMS],
    base: &Isolator,
    x0: [f64; 3],
    cond: Cond,
    q: Qty,
) -> Result<[f64; N_PARAMS]> {
    let (phi, qd) = phi_dual(p0, base, x0, cond, q)?;
    let a: [[f64; 3]; 3] = std::array::from_fn(|i| [phi[i].d[0], phi[i].d[1], phi[i].d[2]]);
    let mut out = [f64::NAN; N_PARAMS];
    for (j, o) in out.iter_mut().enumerate() {
        if !p0[j].is_finite() {
            continue;
        }
        let k = 3 + j;
        let Some(dx) = solve3(a, [-phi[0].d[k], -phi[1].d[k], -phi[2].d[k]]) else {
            continue;
        };
        *o = qd.d[0] * dx[0] + qd.d[1] * dx[1] + qd.d[2] * dx[2] + qd.d[k];
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    //! The dual-number sensitivities against the previous construction, five-point central
    //! differences of the `f64` residual and conditions (an independent path: the element is
    //! rebuilt for every perturbed parameter, so `d(p)` comes from its own Newton iteration,
    //! and the Jacobian entries from the analytic `f64` formulas).
    use super::*;
    use crate::error::QzsError;
    use crate::hb::{Hb1, Side};

    fn phi_f64(
        p: &[f64; N_PARAMS],
        base: &Isolator,
        x: [f64; 3],
        cond: Cond,
        q: Qty,
    ) -> Result<([f64; 3], f64)> {
        let (iso, z) = iso_of(p, base)?;
        let mut s = iso;
        if cond == Cond::Kink {
            s.slip_force = f64::INFINITY;
        }
        let hb = Hb1::new(&s, z)?;
        let side = if cond == Cond::Kink {
            Side::Stuck
        } else {
            Side::Auto
        };
        let e = hb.eval(x[0], x[1], x[2], side)?;
        let d = Element::new(&iso)?.slip_deflection();
        let xv = [x[0], x[1], x[2]];
        Ok(conditions(
            e.r,
            e.jac,
            xv,
            hb.rel_amplitude(x[0], x[1]),
            d,
            z,
            iso.kv,
            iso.c(),
            iso.slip_force,
            cond,
            q,
        ))
    }

    fn d5<const K: usize>(h: f64, f: impl Fn(f64) -> Result<[f64; K]>) -> Result<[f64; K]> {
        let mut out = [0.0; K];
        let (a, b, c, d) = (f(-2.0 * h)?, f(-h)?, f(h)?, f(2.0 * h)?);
        for k in 0..K {
            out[k] = (a[k] - 8.0 * b[k] + 8.0 * c[k] - d[k]) / (12.0 * h);
        }
        Ok(out)
    }

    /// The finite-difference sensitivity (steps `rel` relative in x and p).
    fn sensitivity_fd(
        rel: f64,
        p0: &[f64; N_PARAMS],
        base: &Isolator,
        x0: [f64; 3],
        cond: Cond,
        q: Qty,
    ) -> Result<[f64; N_PARAMS]> {
        let z = p0[7];
        let xscale = [z.max(x0[0].abs()), z.max(x0[1].abs()), x0[2].abs()];
        let mut a = [[0.0; 3]; 3];
        let mut gq = [0.0; 3];
        for k in 0..3 {
            let col = d5(rel * xscale[k], |s| {
                let mut x = x0;
                x[k] += s;
                let (f, qv) = phi_f64(p0, base, x, cond, q)?;
                Ok([f[0], f[1], f[2], qv])
            })?;
            for i in 0..3 {
                a[i][k] = col[i];
            }
            gq[k] = col[3];
        }
        let mut out = [f64::NAN; N_PARAMS];
        for (j, o) in out.iter_mut().enumerate() {
            if !p0[j].is_finite() {
                continue;
            }
            let b = d5(rel * p0[j].abs(), |s| {
                let mut p = *p0;
                p[j] += s;
                let (f, qv) = phi_f64(&p, base, x0, cond, q)?;
                Ok([f[0], f[1], f[2], qv])
            })?;
            let dx = solve3(a, [-b[0], -b[1], -b[2]]).ok_or(QzsError::NoConvergence {
                what: "test",
                detail: "singular".into(),
            })?;
            *o = gq[0] * dx[0] + gq[1] * dx[1] + gq[2] * dx[2] + b[3];
        }
        Ok(out)
    }

    #[test]
    fn dual_sensitivities_match_five_point_differences() {
        // slightly stiffer than exact QZS (k0 = 500 N/m): every parameter perturbs both ways
        let mut worst: f64 = 0.0;
        let mut n = 0;
        for (sf, zhat) in [(10.0, 0.055), (f64::INFINITY, 0.03), (2.0, 0.045)] {
            let iso = Isolator {
                kh: 1.975e4,
                slip_force: sf,
                ..Isolator::paper()
            };
            let (hb, _, br) = super::super::tests::branch_of(iso, zhat);
            let z = hb.z();
            let p0 = [iso.m, iso.kv, iso.kh, iso.a, iso.l0, sf, iso.zeta, z];
            for s in &br.special {
                let Some(cond) = super::super::special_cond(s) else {
                    continue;
                };
                let x = [s.xs, s.xc, s.omega];
                for q in [Qty::TAbs, Qty::U, Qty::Omega, Qty::Energy] {
                    let an = sensitivity(&p0, &iso, x, cond, q).unwrap();
                    let fd = sensitivity_fd(1e-5, &p0, &iso, x, cond, q).unwrap();
                    let qv = phi_f64(&p0, &iso, x, cond, q).unwrap().1;
                    for j in 0..N_PARAMS {
                        if !p0[j].is_finite() {
                            continue;
                        }
                        // five-point differences with steps 1e-5: they converge to the dual
                        // values as h^4 (smooth stick-slip peak of T_abs vs a: 3e-6 at 1e-4,
                        // 2.3e-8 at 3e-5, 2.8e-10 at 1e-5), rounding 1e-13 / 1e-5 = 1e-8;
                        // relative to max(|dQ/dp|, |Q| / |p|) (exact zeros: m at fixed zeta)
                        let scale = an[j].abs().max(qv.abs() / p0[j].abs());
                        let e = (an[j] - fd[j]).abs() / scale;
                        worst = worst.max(e);
                        n += 1;
                        assert!(
                            e < 1e-7,
                            "{cond:?} {q:?} {}: dual {} vs fd {}",
                            super::super::PARAM_NAMES[j],
                            an[j],
                            fd[j]
                        );
                    }
                }
            }
        }
        assert!(n > 100, "{n}");
        eprintln!("dual vs five-point: worst {worst:e} over {n}");
    }
}
