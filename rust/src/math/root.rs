//! The bracketing root finders of the crate: the Illinois variant of regula falsi with a
//! bisection safeguard, used by the event location of the time integrator and by the
//! refinement of special points on continued branches; and Newton kept in a bracket, used by
//! the AFT march for the turning points and the stick-slip transitions of smooth inputs.

use std::convert::Infallible;

/// Stopping rule and budget of [`illinois`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket {
    /// Stop when the bracket is no wider than `max(abs, rel max(|a|, |b|, f64::MIN_POSITIVE))`.
    pub abs: f64,
    pub rel: f64,
    /// At most this many evaluations of the function.
    pub max_evals: usize,
}

impl Bracket {
    /// A few ulps of the root, at most 200 evaluations (event location).
    pub const ULPS: Bracket = Bracket {
        abs: 0.0,
        rel: 2.0 * f64::EPSILON,
        max_evals: 200,
    };
}

/// Root of a continuous function on [a, b] with f(a) < 0 <= f(b) (or the reverse); returns the
/// end of the final bracket on the side of f(b)'s sign, i.e. the first point at or after the
/// crossing (or a point where f is exactly 0). Every eighth step is a bisection, and so is every
/// secant point that falls outside the bracket.
pub fn illinois<F: FnMut(f64) -> f64>(
    mut f: F,
    a: f64,
    fa: f64,
    b: f64,
    fb: f64,
    tol: Bracket,
) -> f64 {
    match try_illinois(|x| Ok::<f64, Infallible>(f(x)), a, fa, b, fb, tol) {
        Ok(x) => x,
        Err(e) => match e {},
    }
}

/// [`illinois`] for a fallible function: the first error ends the iteration and is returned.
pub fn try_illinois<E, F: FnMut(f64) -> std::result::Result<f64, E>>(
    mut f: F,
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    tol: Bracket,
) -> std::result::Result<f64, E> {
    if fb == 0.0 {
        return Ok(b);
    }
    let mut side = 0i8;
    for it in 0..tol.max_evals {
        let width = tol
            .abs
            .max(tol.rel * a.abs().max(b.abs()).max(f64::MIN_POSITIVE));
        if (b - a).abs() <= width {
            break;
        }
        let mut c = if it % 8 == 7 {
            0.5 * (a + b)
        } else {
            (a * fb - b * fa) / (fb - fa)
        };
        if !(c > a.min(b) && c < a.max(b)) {
            c = 0.5 * (a + b);
        }
        let fc = f(c)?;
        if fc == 0.0 {
            return Ok(c);
        }
        if (fc > 0.0) == (fb > 0.0) {
            // c replaces b (same sign as the "after" end).
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
    }
    Ok(b)
}

/// Newton on `f` (value and derivative from `fd`) from `x` inside the bracket [lo, hi] on
/// which f changes sign, `f_lo` of the sign f has at lo: a step leaving the bracket is replaced
/// by bisection, unless the step is below the tolerance (at convergence the iterate is a
/// bracket end, and the step from it may round onto it). Stops where f = 0, after a step below
/// 1e-15 (1 + |x|), once the bracket is no wider than `width`, or after 60 iterations; returns
/// the last iterate.
#[inline]
pub fn newton_bracketed(
    mut x: f64,
    (mut lo, mut hi): (f64, f64),
    f_lo: f64,
    width: f64,
    mut fd: impl FnMut(f64) -> (f64, f64),
) -> f64 {
    for _ in 0..60 {
        let (f, df) = fd(x);
        if f == 0.0 {
            break;
        }
        if (f > 0.0) == (f_lo > 0.0) {
            lo = x;
        } else {
            hi = x;
        }
        let tol = 1e-15 * (1.0 + x.abs());
        let mut nx = x - f / df;
        if !(nx > lo && nx < hi && nx.is_finite()) {
            if (nx - x).abs() <= tol {
                // Converged onto the bracket end x has just become (the step rounds to x or
                // lands on the end): x is the root to the step tolerance. Bisecting from here
                // would take ~20 more evaluations to shrink the bracket to `width`.
                break;
            }
            nx = 0.5 * (lo + hi);
        }
        let done = (nx - x).abs() <= tol || hi - lo <= width;
        x = nx;
        if done {
            break;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The root of cos(x) - x (Dottie number, 0.7390851332151607 to 16 digits, a closed form
    /// being unavailable: checked against Newton's method in f64 run to a fixed point) to a few
    /// ulps, from both orientations of the bracket, and an error ending the iteration.
    #[test]
    fn finds_dottie_number_and_stops_on_error() {
        let f = |x: f64| x.cos() - x;
        let mut x = 0.7f64;
        for _ in 0..50 {
            x -= (x.cos() - x) / (-x.sin() - 1.0);
        }
        for (a, b) in [(1.0, 0.0), (0.0, 1.0)] {
            let r = illinois(f, a, f(a), b, f(b), Bracket::ULPS);
            assert!((r - x).abs() <= 4.0 * f64::EPSILON, "{r} vs {x}");
        }
        let mut n = 0;
        let r: Result<f64, &str> = try_illinois(
            |x| {
                n += 1;
                if n == 3 {
                    Err("stop")
                } else {
                    Ok(f(x))
                }
            },
            0.0,
            1.0,
            1.0,
            f(1.0),
            Bracket::ULPS,
        );
        assert_eq!(r, Err("stop"));
        assert_eq!(n, 3);
    }

    /// Newton converges quadratically to the zero of cos at pi/2 from a bracket's secant point,
    /// and stops there: f64 cos never reaches 0 near pi/2, so at convergence the step (about
    /// 6e-17) rounds onto the iterate, which is then a bracket end. That once sent the iteration
    /// into bisection until the bracket was 1e-15 wide (about 20 more evaluations).
    #[test]
    fn newton_stops_when_the_step_rounds_onto_a_bracket_end() {
        for (lo, hi) in [(1.0f64, 2.0f64), (1.2, 1.6), (1.5, 1.6)] {
            let mut evals = 0;
            let (flo, fhi) = (lo.cos(), hi.cos());
            let x0 = lo - flo * (hi - lo) / (fhi - flo);
            let r = newton_bracketed(x0, (lo, hi), flo, 1e-15, |x| {
                evals += 1;
                (x.cos(), -x.sin())
            });
            assert!(
                (r - std::f64::consts::FRAC_PI_2).abs() <= 2.0 * f64::EPSILON,
                "{r} on [{lo}, {hi}]"
            );
            // quadratic convergence from within 0.5 of the root: 6 steps at the most
            assert!(evals <= 6, "{evals} evaluations on [{lo}, {hi}]");
        }
    }
}
