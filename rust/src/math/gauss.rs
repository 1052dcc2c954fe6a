//! Gauss-Legendre rules on [-1, 1], computed once per order by Newton's method on P_n and cached.

use std::sync::OnceLock;

/// Largest order available.
pub const MAX_ORDER: usize = 128;

/// Nodes and weights of one rule, nodes ascending.
#[derive(Debug)]
pub struct Rule {
    pub x: Vec<f64>,
    pub w: Vec<f64>,
}

static RULES: [OnceLock<Rule>; MAX_ORDER + 1] = [const { OnceLock::new() }; MAX_ORDER + 1];

/// The n-point Gauss-Legendre rule, 1 <= n <= MAX_ORDER (clamped into that range).
pub fn rule(n: usize) -> &'static Rule {
    let n = n.clamp(1, MAX_ORDER);
    RULES[n].get_or_init(|| compute(n))
}

fn compute(n: usize) -> Rule {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess for the i-th largest root, then Newton on P_n.
        let mut t = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre(n, t);
            dp = d;
            let dt = p / d;
            t -= dt;
            if dt.abs() < 1e-16 {
                break;
            }
        }
        let (_, d) = legendre(n, t);
        dp = if d.is_finite() { d } else { dp };
        let wi = 2.0 / ((1.0 - t * t) * dp * dp);
        x[n - 1 - i] = t;
        x[i] = -t;
        w[n - 1 - i] = wi;
        w[i] = wi;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    Rule { x, w }
}

/// (P_n(t), P_n'(t)) by the three-term recurrence.
fn legendre(n: usize, t: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, t);
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * t * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    if n == 0 {
        return (1.0, 0.0);
    }
    let d = n as f64 * (t * p1 - p0) / (t * t - 1.0);
    (p1, d)
}

/// Integral of `f` over [lo, hi] with the n-point rule.
#[inline]
pub fn integrate<F: FnMut(f64) -> f64>(n: usize, lo: f64, hi: f64, mut f: F) -> f64 {
    let r = rule(n);
    let (c, h) = (0.5 * (hi + lo), 0.5 * (hi - lo));
    let mut s = 0.0;
    for (xi, wi) in r.x.iter().zip(&r.w) {
        s += wi * f(c + h * xi);
    }
    s * h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_two_and_polynomials_are_exact() {
        for n in [1, 2, 5, 16, 33, 64, 128] {
            let r = rule(n);
            let s: f64 = r.w.iter().sum();
            assert!((s - 2.0).abs() < 1e-14, "n={n} sum={s}");
            // Exact for degree 2n-1: int_{-1}^{1} t^(2n-2) = 2/(2n-1).
            let k = 2 * n - 2;
            let v: f64 =
                r.x.iter()
                    .zip(&r.w)
                    .map(|(x, w)| w * x.powi(k as i32))
                    .sum();
            assert!((v - 2.0 / (k as f64 + 1.0)).abs() < 1e-14, "n={n}");
        }
    }

    #[test]
    fn smooth_integral() {
        let v = integrate(20, 0.0, 1.0, |t| t.exp());
        assert!((v - (1f64.exp() - 1.0)).abs() < 1e-15);
    }
}
