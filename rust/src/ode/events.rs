//! Event location on the dense output.
//!
//! The dense output of a Dormand-Prince step is a quartic in theta for each component. Its
//! critical points (roots of the cubic derivative, found between the roots of the quadratic
//! second derivative) split [0, 1] into at most four pieces on which the component is monotone.
//! An event function that is a monotone function of one component (the spring force g(u - w) for
//! a monotone spring, the velocity u') is then monotone on each piece too, so checking the
//! piece end points finds EVERY sign change, including two crossings inside one step and a
//! grazing touch that crosses, and the first root is bracketed on one piece and solved by the
//! Illinois method to a few ulps of theta. Nothing is sampled, so nothing can be missed between
//! samples.

use super::dopri::Dense;
use crate::math::root::{self, Bracket};

/// Critical points closer than this to a piece end (in theta) are merged into the end.
pub const THETA_EPS: f64 = 1e-12;

/// Maximum number of monotone pieces of a quartic on [0, 1] (3 critical points).
pub const MAX_BREAKS: usize = 12;

/// Root of a continuous function on [a, b] with f(a) < 0 <= f(b) (or the reverse); returns the
/// end of the final bracket on the side of f(b)'s sign, i.e. the first point at or after the
/// crossing: the crate's one root finder ([`crate::math::root::illinois`]) to a few ulps of
/// theta, at most 200 evaluations.
pub fn illinois<F: FnMut(f64) -> f64>(f: F, a: f64, fa: f64, b: f64, fb: f64) -> f64 {
    root::illinois(f, a, fa, b, fb, Bracket::ULPS)
}

/// Real roots of a x^2 + b x + c in (lo, hi), ascending; returns the count.
fn quadratic_roots(a: f64, b: f64, c: f64, lo: f64, hi: f64, out: &mut [f64; 2]) -> usize {
    let mut n = 0;
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return 0;
    }
    if a.abs() <= 1e-14 * scale {
        if b != 0.0 {
            let r = -c / b;
            if r > lo && r < hi {
                out[0] = r;
                n = 1;
            }
        }
        return n;
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return 0;
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (r1, r2) = if q != 0.0 { (q / a, c / q) } else { (0.0, 0.0) };
    let (r1, r2) = (r1.min(r2), r1.max(r2));
    for r in [r1, r2] {
        if r > lo && r < hi && (n == 0 || r > out[n - 1]) {
            out[n] = r;
            n += 1;
        }
    }
    n
}

/// Break points 0 = b_0 < ... < b_{n-1} = 1 such that component `c` of the dense output is
/// monotone on each [b_i, b_{i+1}]. Returns n (2..=5).
pub fn monotone_breaks(d: &Dense, c: usize, out: &mut [f64; MAX_BREAKS]) -> usize {
    let q = [d.q[0][c], d.q[1][c], d.q[2][c], d.q[3][c]];
    // p'(th) = q0 + 2 q1 th + 3 q2 th^2 + 4 q3 th^3 ; p''(th) = 2 q1 + 6 q2 th + 12 q3 th^2.
    let dp = |th: f64| d.dcomp(c, th);
    let mut r2 = [0.0; 2];
    let n2 = quadratic_roots(12.0 * q[3], 6.0 * q[2], 2.0 * q[1], 0.0, 1.0, &mut r2);
    let mut pts = [0.0; 4];
    pts[0] = 0.0;
    pts[1..1 + n2].copy_from_slice(&r2[..n2]);
    pts[1 + n2] = 1.0;
    let np = n2 + 2;
    out[0] = 0.0;
    let mut n = 1;
    for i in 0..np - 1 {
        let (a, b) = (pts[i], pts[i + 1]);
        let (fa, fb) = (dp(a), dp(b));
        if (fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0) {
            let r = illinois(dp, a, fa, b, fb);
            if r > THETA_EPS && r < 1.0 - THETA_EPS && r > out[n - 1] + THETA_EPS {
                out[n] = r;
                n += 1;
            }
        }
    }
    out[n] = 1.0;
    n + 1
}

/// Inserts into sorted `breaks[..n]` the theta values where component `c` crosses `level`
/// (at most one per monotone piece). Returns the new count.
pub fn add_level_crossings(
    d: &Dense,
    c: usize,
    level: f64,
    breaks: &mut [f64; MAX_BREAKS],
    n: usize,
) -> usize {
    let mut tmp = [0.0; MAX_BREAKS];
    let mut m = 0;
    tmp[m] = breaks[0];
    m += 1;
    for i in 0..n - 1 {
        let (a, b) = (breaks[i], breaks[i + 1]);
        let (fa, fb) = (d.comp(c, a) - level, d.comp(c, b) - level);
        if ((fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0)) && m + 1 < MAX_BREAKS {
            let r = illinois(|t| d.comp(c, t) - level, a, fa, b, fb);
            if r > tmp[m - 1] + THETA_EPS && r < b - THETA_EPS {
                tmp[m] = r;
                m += 1;
            }
        }
        tmp[m] = b;
        m += 1;
    }
    breaks[..m].copy_from_slice(&tmp[..m]);
    m
}

/// First theta in (0, 1] where `e` reaches `level` from below, given breaks on whose pieces
/// `e` is monotone. Callers pass `level = 0`, or, when the state was just put on this switching
/// manifold (e(0) = 0 up to rounding) and the mode was chosen so that e moves away from it, a
/// rounding-level `level > 0`: then a function that stays on the manifold (an equilibrium on the
/// slip threshold) does not fire again, and one that does come back fires only after measurable
/// progress, so a restart can never loop without advancing time. A start already at or beyond
/// the level fires at theta = 0 (the caller counts it as a zero-progress event).
pub fn first_crossing<F: FnMut(f64) -> f64>(mut e: F, breaks: &[f64], level: f64) -> Option<f64> {
    let mut ea = e(breaks[0]) - level;
    if ea >= 0.0 {
        return Some(0.0);
    }
    for w in breaks.windows(2) {
        let (a, b) = (w[0], w[1]);
        let eb = e(b) - level;
        if eb >= 0.0 {
            return Some(illinois(|t| e(t) - level, a, ea, b, eb));
        }
        ea = eb;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_of(poly: [f64; 5]) -> Dense {
        // y(th) = p0 + p1 th + ... + p4 th^4 in component 0; component 1 unused.
        Dense {
            t0: 0.0,
            h: 1.0,
            y0: [poly[0], 0.0],
            q: [
                [poly[1], 0.0],
                [poly[2], 0.0],
                [poly[3], 0.0],
                [poly[4], 0.0],
            ],
        }
    }

    #[test]
    fn finds_double_crossing_that_end_points_miss() {
        // y = (th - 0.3)(th - 0.31) + 0.0 -> dips below zero only on (0.3, 0.31); both ends > 0.
        // As a quartic: th^2 - 0.61 th + 0.093.
        let d = dense_of([0.093, -0.61, 1.0, 0.0, 0.0]);
        let mut br = [0.0; MAX_BREAKS];
        let n = monotone_breaks(&d, 0, &mut br);
        assert_eq!(n, 3);
        assert!((br[1] - 0.305).abs() < 1e-15);
        // Event: -y reaches 0 from below (y falls to 0): first root at 0.3.
        let r = first_crossing(|t| -d.comp(0, t), &br[..n], 0.0).unwrap();
        // p(0.3) is a difference of terms ~0.09: the root is found to a few ulps of them.
        assert!((r - 0.3).abs() < 2e-15, "{r}");
    }

    #[test]
    fn grazing_below_is_not_an_event_and_above_is() {
        // y = -(th - 0.5)^2 + delta: max delta at 0.5.
        for (delta, expect) in [(-1e-14, false), (1e-14, true)] {
            let d = dense_of([delta - 0.25, 1.0, -1.0, 0.0, 0.0]);
            let mut br = [0.0; MAX_BREAKS];
            let n = monotone_breaks(&d, 0, &mut br);
            let r = first_crossing(|t| d.comp(0, t), &br[..n], 0.0);
            assert_eq!(r.is_some(), expect, "delta {delta}");
            if let Some(r) = r {
                assert!((r - (0.5 - 1e-7)).abs() < 1e-9, "{r}");
            }
        }
    }

    #[test]
    fn quartic_with_three_critical_points() {
        // p = (th-0.2)(th-0.4)(th-0.6)(th-0.8): four roots; first crossing of p from below
        // (p < 0 on (0.2, 0.4)) at 0.4 when starting from 0.25.
        let c = |r: [f64; 4]| {
            let e1: f64 = r.iter().sum();
            let e2 =
                r[0] * r[1] + r[0] * r[2] + r[0] * r[3] + r[1] * r[2] + r[1] * r[3] + r[2] * r[3];
            let e3 =
                r[0] * r[1] * r[2] + r[0] * r[1] * r[3] + r[0] * r[2] * r[3] + r[1] * r[2] * r[3];
            let e4 = r[0] * r[1] * r[2] * r[3];
            [e4, -e3, e2, -e1, 1.0]
        };
        let d = dense_of(c([0.2, 0.4, 0.6, 0.8]));
        let mut br = [0.0; MAX_BREAKS];
        let n = monotone_breaks(&d, 0, &mut br);
        assert_eq!(n, 5);
        // -p from 0: -p(0) < 0, crosses 0 at 0.2.
        let r = first_crossing(|t| -d.comp(0, t), &br[..n], 0.0).unwrap();
        assert!((r - 0.2).abs() < 1e-15);
        let n2 = add_level_crossings(&d, 0, 0.0, &mut br, n);
        assert_eq!(n2, 9);
        // Masked start on the manifold moving away: no immediate event.
        let d2 = dense_of([0.0, -1.0, 0.0, 0.0, 0.0]);
        let mut br2 = [0.0; MAX_BREAKS];
        let m = monotone_breaks(&d2, 0, &mut br2);
        assert_eq!(first_crossing(|t| d2.comp(0, t), &br2[..m], 1e-15), None);
        assert_eq!(
            first_crossing(|t| -d2.comp(0, t), &br2[..m], 1e-15).map(|t| t < 1e-14),
            Some(true)
        );
    }
}
