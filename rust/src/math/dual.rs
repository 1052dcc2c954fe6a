//! Forward-mode dual numbers `v + sum_k d_k e_k` (e_k e_l = 0) with `N` directions, and the
//! scalar trait that lets the residual assembly and the metric conditions run on `f64` (the
//! solver) and on duals (exact first derivatives for the sensitivities) from one source.

#![allow(clippy::needless_range_loop)] // the loops index several arrays in step

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What the shared arithmetic needs of a number. For `f64` every method is the plain
/// operation, so generic code instantiated at `f64` is the code it replaced.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant.
    fn cst(v: f64) -> Self;
    /// The value (the real part).
    fn val(&self) -> f64;
    fn sqrt(self) -> Self;
    fn hypot(self, other: Self) -> Self;
}

impl Scalar for f64 {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn val(&self) -> f64 {
        *self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn hypot(self, other: Self) -> Self {
        f64::hypot(self, other)
    }
}

/// A dual number with `N` derivative directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    pub v: f64,
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The independent variable number `k` at value `v`.
    pub fn var(v: f64, k: usize) -> Self {
        let mut d = [0.0; N];
        d[k] = 1.0;
        Dual { v, d }
    }

    /// `v` with the given gradient.
    pub fn new(v: f64, d: [f64; N]) -> Self {
        Dual { v, d }
    }

    #[inline]
    fn map(self, v: f64, dv: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= dv;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for k in 0..N {
            self.d[k] += o.d[k];
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for k in 0..N {
            self.d[k] -= o.d[k];
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for k in 0..N {
            d[k] = self.d[k] * o.v + self.v * o.d[k];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        let mut d = [0.0; N];
        for k in 0..N {
            d[k] = (self.d[k] - v * o.d[k]) / o.v;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.map(-self.v, -1.0)
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn cst(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }
    fn val(&self) -> f64 {
        self.v
    }
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.map(r, 0.5 / r)
    }
    fn hypot(self, o: Self) -> Self {
        let h = self.v.hypot(o.v);
        let mut d = [0.0; N];
        if h > 0.0 {
            for k in 0..N {
                d[k] = (self.v * self.d[k] + o.v * o.d[k]) / h;
            }
        }
        Dual { v: h, d }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_composite_function() {
        // f(x, y) = sqrt(x y) / hypot(x, y) - x / y at (3, 4): closed-form gradient
        let (x, y) = (3.0f64, 4.0f64);
        let (dx, dy) = (Dual::<2>::var(x, 0), Dual::<2>::var(y, 1));
        let f = (dx * dy).sqrt() / dx.hypot(dy) - dx / dy;
        let h = x.hypot(y);
        let s = (x * y).sqrt();
        let fx = 0.5 * y / s / h - s * x / (h * h * h) - 1.0 / y;
        let fy = 0.5 * x / s / h - s * y / (h * h * h) + x / (y * y);
        assert!((f.v - (s / h - x / y)).abs() < 1e-15);
        assert!((f.d[0] - fx).abs() < 1e-15, "{} {fx}", f.d[0]);
        assert!((f.d[1] - fy).abs() < 1e-15, "{} {fy}", f.d[1]);
        let n = -f + Dual::cst(1.0);
        assert_eq!(n.d[0], -f.d[0]);
    }
}
