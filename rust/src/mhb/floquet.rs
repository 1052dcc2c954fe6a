//! Floquet multipliers of a multi-harmonic orbit from the variational equation of the element's
//! stick and slip phases along it (a check of Hill's method at stick-slip points).
//!
//! Along the balance's periodic motion `u(theta)` (with its drift per cycle on the ratchet
//! branch), a perturbation of the mass `du`, its velocity `dv` and the slider `dw` obeys, with
//! the stretch perturbation `ds = du - dw` and `k = g'(s)`:
//!
//! * stick: `ds' = dv`, `dv' = -(c dv + k(s) ds) / m` (the slider is fixed);
//! * slip: the spring force stays at the threshold, so `ds = 0` and `dv' = -(c/m) dv`;
//! * stick -> slip: `ds` is reset to 0 (the perturbed motion reaches the threshold a little
//!   earlier or later, and from then on only its velocity differs); the force is continuous, so
//!   `dv` is;
//! * slip -> stick, at a turning point of `u` (`u' = 0`, so the turning time's shift drops
//!   out): the slider keeps `dw = du` there, `ds = 0`.
//!
//! The translation of mass and slider together (`du = dw` = const) is the neutral direction
//! (multiplier 1) and drops out of `(ds, dv)`; the two multipliers returned are those of the
//! 2x2 monodromy of `(ds, dv)` over one period. Each slip phase makes it singular (one
//! multiplier 0). Hill's method on the balance's Jacobian treats the stretch accumulated since
//! the last slip as a periodic function: exact where the exponent is 0 (at folds), not for a
//! multiplier near -1 (period doubling), which Hill can miss on the ratchet branch.
//!
//! The schedule is followed on a grid of `steps` intervals per period by the return mapping,
//! the switches located inside an interval by the crate's root finder on the trigonometric
//! polynomial (threshold crossings, zeros of `u'`; a turning point inside an interval is
//! checked against the thresholds, so a slip phase shorter than an interval, as where a new
//! one begins, is not missed; two turns inside one interval are not resolved), two periods from the slider `w0` (the
//! orbit's own slider when it is stuck; a slipping orbit forgets it at its first slip, within
//! the first period); the stick arcs of the second are integrated by the classical Runge-Kutta
//! scheme on those sub-intervals, the slip arcs in closed form.

use num_complex::Complex64;
use std::f64::consts::PI;

use crate::error::{invalid, Result};
use crate::math::root::{illinois, Bracket};
use crate::mhb::aft::Mhb;

/// One piece of a grid interval: from, to, slipping, the slider during it (stick) [m].
type Piece = (f64, f64, bool, f64);

/// The two Floquet multipliers (largest modulus first) of the orbit with coefficients `q` of x
/// [m] (the layout of `mhb`), drift per cycle `delta` [m] and frequency `omega` [rad/s], the
/// slider at `w0` [m] at theta = 0, from the variational equation on `steps` intervals per
/// period (at least 64).
pub fn monodromy_multipliers(
    mhb: &Mhb,
    q: &[f64],
    (delta, w0): (f64, f64),
    omega: f64,
    steps: usize,
) -> Result<[Complex64; 2]> {
    if q.len() != mhb.len() || q.iter().any(|v| !v.is_finite()) {
        return invalid(
            "q",
            q.len() as f64,
            "finite, len(q) = the layout's coefficients",
        );
    }
    if !(omega.is_finite() && omega > 0.0) {
        return invalid("omega", omega, "0 < omega < inf [rad/s]");
    }
    if !delta.is_finite() {
        return invalid("delta", delta, "a finite drift per cycle [m]");
    }
    if !w0.is_finite() {
        return invalid("w0", w0, "a finite slider position [m]");
    }
    if steps < 64 {
        return invalid("steps", steps as f64, "steps >= 64 per period");
    }
    let iso = *mhb.isolator();
    let thr = mhb.thresholds();
    let uq = mhb.relative(q);
    let lay = mhb.layout();
    let dr = delta / (2.0 * PI);
    let u = |th: f64| lay.eval3(&uq, th).0 + dr * th;
    let du = |th: f64| lay.eval3(&uq, th).1 + dr;
    let (m, c) = (iso.m, iso.c());
    // d/dtheta of the two columns (ds, dv) in stick, the stiffness at theta with the slider at w
    type Cols = [[f64; 2]; 2];
    let stiff = |th: f64, w: f64| iso.force_and_stiffness(u(th) - w).1;
    let f = |k: f64, y: &Cols| -> Cols {
        y.map(|y| [y[1] / omega, -(c * y[1] + k * y[0]) / (m * omega)])
    };
    let ax = |y: &Cols, a: f64, d: &Cols| -> Cols {
        [0, 1].map(|i| [y[i][0] + a * d[i][0], y[i][1] + a * d[i][1]])
    };
    // one RK4 step of length h with the stiffness (ka, kh, kb) at its start, middle and end
    let rk4 = |h: f64, (ka, kh, kb): (f64, f64, f64), y: Cols| -> Cols {
        let k1 = f(ka, &y);
        let k2 = f(kh, &ax(&y, 0.5 * h, &k1));
        let k3 = f(kh, &ax(&y, 0.5 * h, &k2));
        let k4 = f(kb, &ax(&y, h, &k3));
        [0, 1].map(|i| {
            [0, 1].map(|r| y[i][r] + h / 6.0 * (k1[i][r] + 2.0 * (k2[i][r] + k3[i][r]) + k4[i][r]))
        })
    };
    let root = |f: &dyn Fn(f64) -> f64, lo: f64, hi: f64| -> f64 {
        let (flo, fhi) = (f(lo), f(hi));
        if flo * fhi > 0.0 {
            return lo; // only in the first period, from the arbitrary start w = 0
        }
        illinois(f, lo, flo, hi, fhi, Bracket::ULPS)
    };
    let h = 2.0 * PI / steps as f64;
    // the periodic part of u and u' at the grid points and u at the midpoints, once
    let mut up = Vec::with_capacity(steps);
    let mut dup = Vec::with_capacity(steps);
    let mut um = Vec::with_capacity(steps);
    for j in 0..steps {
        let (v, d1, _) = lay.eval3(&uq, j as f64 * h);
        up.push(v);
        dup.push(d1);
        um.push(lay.eval3(&uq, (j as f64 + 0.5) * h).0);
    }
    // u and u' at grid point `jj` (counted from theta = 0 over the periods), u at its midpoint
    let ug = |jj: usize| up[jj % steps] + dr * (jj as f64 * h);
    let dug = |jj: usize| dup[jj % steps] + dr;
    let umid = |jj: usize| um[jj % steps] + dr * ((jj as f64 + 0.5) * h);
    // columns of the monodromy: the identity at the start of the last period
    let mut ys: Cols = [[1.0, 0.0], [0.0, 1.0]];
    let (mut w, mut slip_dir) = (w0, 0.0f64); // slip_dir: +1 up, -1 down, 0 stuck
    let bound = |dir: f64| if dir > 0.0 { thr.s_up } else { thr.s_dn };
    for j in 0..2 * steps {
        let (a, b) = (j as f64 * h, (j + 1) as f64 * h);
        // the pieces of [a, b] (at most three): from, to, slipping, the slider in stick
        let mut pieces: [Piece; 3] = [
            (a, b, slip_dir != 0.0, w),
            (b, b, false, w),
            (b, b, false, w),
        ];
        if slip_dir != 0.0 {
            // the slip lasts while u keeps moving the way it slips; then stick from the
            // turning point, the slider left at u there minus the threshold
            if dug(j + 1) * slip_dir < 0.0 {
                let t = root(&du, a, b);
                w = u(t) - bound(slip_dir);
                pieces[0] = (a, t, true, w);
                pieces[1] = (t, b, false, w);
                slip_dir = 0.0;
            } else {
                w = ug(j + 1) - bound(slip_dir);
            }
        } else if dug(j) * dug(j + 1) < 0.0 {
            // a turning point inside: a slip phase shorter than the interval ends there when
            // the stretch at the turn lies beyond a threshold (the onset of a new slip phase
            // is a grazing of the threshold at a turning point)
            let t = root(&du, a, b);
            let (ut, w0) = (u(t), w);
            let st = ut - w0;
            if st > thr.s_up || st < thr.s_dn {
                let bd = if st > thr.s_up { thr.s_up } else { thr.s_dn };
                let ts = root(&|th| u(th) - w0 - bd, a, t);
                w = ut - bd;
                pieces = [(a, ts, false, w0), (ts, t, true, w0), (t, b, false, w)];
            }
        } else {
            let sb = ug(j + 1) - w;
            if sb > thr.s_up || sb < thr.s_dn {
                slip_dir = if sb > thr.s_up { 1.0 } else { -1.0 };
                let (w0, bd) = (w, bound(slip_dir));
                let t = root(&|th| u(th) - w0 - bd, a, b);
                pieces[0] = (a, t, false, w0);
                pieces[1] = (t, b, true, w0);
                w = u(b) - bd;
            }
        }
        if j < steps {
            continue;
        }
        for (k, &(lo, hi, slip, wp)) in pieces.iter().enumerate() {
            if hi <= lo {
                continue;
            }
            ys = if slip {
                let e = (-c * (hi - lo) / (m * omega)).exp();
                ys.map(|y| [0.0, y[1] * e])
            } else if k == 0 && hi == b {
                // the whole interval in stick: the tabulated input
                let ks = |v: f64| iso.force_and_stiffness(v - wp).1;
                rk4(h, (ks(ug(j)), ks(umid(j)), ks(ug(j + 1))), ys)
            } else {
                let hp = hi - lo;
                rk4(
                    hp,
                    (stiff(lo, wp), stiff(lo + 0.5 * hp, wp), stiff(hi, wp)),
                    ys,
                )
            };
        }
    }
    let (m00, m01, m10, m11) = (ys[0][0], ys[1][0], ys[0][1], ys[1][1]);
    let tr = m00 + m11;
    let det = m00 * m11 - m01 * m10;
    let disc = Complex64::new(tr * tr - 4.0 * det, 0.0).sqrt();
    let mut mu = [(tr + disc) / 2.0, (tr - disc) / 2.0];
    if mu[1].norm() > mu[0].norm() {
        mu.swap(0, 1);
    }
    Ok(mu)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mhb::aft::{default_samples, Layout};
    use crate::model::params::Isolator;

    /// A stuck orbit of the linear spring (kh = 0): the variational equation is the damped
    /// oscillator, whose multipliers are exp(T (-zeta w_n +- i w_n sqrt(1 - zeta^2))) whatever
    /// the orbit. RK4 on 4096 steps per period: error ~ (w_n h / omega)^4 / 120 per step;
    /// measured below 1e-12.
    #[test]
    fn stuck_linear_orbit_has_the_damped_oscillator_multipliers() {
        let iso = Isolator::new(1.0, 2e4, 0.0, 0.08, 0.16, 1e3, 0.05, 0.0, 0.0).unwrap();
        let z = 0.01 * iso.a;
        let mhb = Mhb::new(&iso, z, Layout::odd(5).unwrap(), default_samples(5)).unwrap();
        let wn = (iso.kv / iso.m).sqrt();
        let omega = 0.7 * wn;
        let mut q = vec![0.0; mhb.len()];
        q[0] = 1.3 * z;
        q[1] = 0.4 * z;
        q[2] = 0.02 * z;
        let mu = monodromy_multipliers(&mhb, &q, (0.0, 0.0), omega, 4096).unwrap();
        let t = 2.0 * PI / omega;
        let zeta = iso.zeta;
        let lam = Complex64::new(-zeta * wn, wn * (1.0 - zeta * zeta).sqrt());
        let exact = (lam * t).exp();
        for m in mu {
            let err = (m - exact).norm().min((m - exact.conj()).norm());
            eprintln!("multiplier {m}, exact {exact}: {err:.2e}");
            assert!(err < 1e-9, "{m} vs {exact}");
        }
    }

    /// A slipping orbit: one multiplier is 0 (the reset of the stretch perturbation at each
    /// slip), and the other converges with the grid (the switches are located inside the
    /// intervals, so the error is that of RK4 alone: 4096 against 32768 steps per period).
    #[test]
    fn slipping_orbit_has_a_zero_multiplier_and_converges() {
        let iso = Isolator::paper();
        let z = 0.055 * iso.a;
        let mhb = Mhb::new(&iso, z, Layout::odd(7).unwrap(), default_samples(7)).unwrap();
        let omega = 0.16 * iso.omega_n();
        let d = mhb.d();
        let mut q = vec![0.0; mhb.len()];
        q[0] = z + 2.5 * d;
        q[1] = 0.7 * d;
        q[2] = 0.1 * d;
        let a = monodromy_multipliers(&mhb, &q, (0.0, 0.0), omega, 4096).unwrap();
        let b = monodromy_multipliers(&mhb, &q, (0.0, 0.0), omega, 32768).unwrap();
        eprintln!("4096: {a:?}; 32768: {b:?}");
        assert!(a[1].norm() < 1e-12 && b[1].norm() < 1e-12);
        assert!((a[0] - b[0]).norm() < 1e-8 * b[0].norm().max(1e-3));
        assert!(monodromy_multipliers(&mhb, &q, (0.0, 0.0), omega, 10).is_err());
    }
}
