//! Forward-mode interval differentiation, for the centred (mean-value) form of the flat
//! plants' input bands (module `tube`). A [`Dual`] is an enclosure of a value with enclosures
//! of its `V` partial derivatives, all in the outward-rounded [`I`]. The plant maps are written
//! once over [`Num`]: evaluated on [`I`] they give the naive enclosure, on [`Dual`] the same
//! enclosure (its value part) and the gradient over the same box.

use crate::interval::I;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic the plant maps are written in.
pub trait Num:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The constant `x` (an exact f64).
    fn cst(x: f64) -> Self;
    /// The square.
    fn sq(self) -> Self;
    /// The square root.
    fn sqrt(self) -> Self;
}

impl Num for I {
    fn cst(x: f64) -> I {
        I::pt(x)
    }
    fn sq(self) -> I {
        I::sq(self)
    }
    fn sqrt(self) -> I {
        I::sqrt(self)
    }
}

/// A value `v` and its partial derivatives `d` with respect to `V` variables, each enclosed.
#[derive(Clone, Copy, Debug)]
pub struct Dual<const V: usize> {
    /// The value.
    pub v: I,
    /// `∂/∂x_i` for each variable `i`.
    pub d: [I; V],
}

impl<const V: usize> Dual<V> {
    /// The variable `x_i` ranging over `x` (`i < V`).
    pub fn var(x: I, i: usize) -> Self {
        let mut d = [I::pt(0.0); V];
        d[i] = I::pt(1.0);
        Dual { v: x, d }
    }
    fn with(v: I, d: impl FnMut(usize) -> I) -> Self {
        Dual {
            v,
            d: std::array::from_fn(d),
        }
    }
}

impl<const V: usize> Add for Dual<V> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Dual::with(self.v + o.v, |i| self.d[i] + o.d[i])
    }
}

impl<const V: usize> Sub for Dual<V> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Dual::with(self.v - o.v, |i| self.d[i] - o.d[i])
    }
}

/// `(fg)' = f'g + fg'`.
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const V: usize> Mul for Dual<V> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Dual::with(self.v * o.v, |i| self.d[i] * o.v + self.v * o.d[i])
    }
}

/// `(f/g)' = (f' − (f/g) g')/g` (NaN unless `g` keeps one sign).
#[allow(clippy::suspicious_arithmetic_impl)]
impl<const V: usize> Div for Dual<V> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        Dual::with(v, |i| (self.d[i] - v * o.d[i]) / o.v)
    }
}

impl<const V: usize> Neg for Dual<V> {
    type Output = Self;
    fn neg(self) -> Self {
        Dual::with(-self.v, |i| -self.d[i])
    }
}

impl<const V: usize> Num for Dual<V> {
    fn cst(x: f64) -> Self {
        Dual::with(I::pt(x), |_| I::pt(0.0))
    }
    fn sq(self) -> Self {
        let two_v = I::pt(2.0) * self.v;
        Dual::with(self.v.sq(), |i| two_v * self.d[i])
    }
    /// `(√f)' = f' / (2√f)`: NaN where `f` reaches 0.
    fn sqrt(self) -> Self {
        let v = self.v.sqrt();
        let two_v = I::pt(2.0) * v;
        Dual::with(v, |i| self.d[i] / two_v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn has(x: I, v: f64) -> bool {
        let tol = 1e-12 * (1.0 + v.abs());
        x.lo - tol <= v && v <= x.hi + tol
    }

    /// `f(x, y) = (x² y − √(x² + y²)) / (y − x/3)` over `[T]`.
    fn f<T: Num>(x: T, y: T) -> T {
        (x.sq() * y - (x.sq() + y.sq()).sqrt()) / (y - x / T::cst(3.0)) + -x
    }

    proptest! {
        #[test]
        fn the_gradient_over_a_box_contains_the_gradient_at_its_points(
            x0 in -2.0..2.0f64, y0 in 2.0..4.0f64, wx in 0.0..0.5f64, wy in 0.0..0.5f64,
            s in 0.0..=1.0f64, t in 0.0..=1.0f64,
        ) {
            let (bx, by) = (I::new(x0, x0 + wx), I::new(y0, y0 + wy));
            let d = f(Dual::<2>::var(bx, 0), Dual::var(by, 1));
            // The value part is the naive enclosure.
            prop_assert_eq!(d.v, f(bx, by));
            let (x, y) = (x0 + s * wx, y0 + t * wy);
            let r = (x * x + y * y).sqrt();
            let den = y - x / 3.0;
            let num = x * x * y - r;
            let fx = ((2.0 * x * y - x / r) * den + num / 3.0) / (den * den) - 1.0;
            let fy = ((x * x - y / r) * den - num) / (den * den);
            prop_assert!(has(d.v, num / den - x));
            prop_assert!(has(d.d[0], fx), "{:?} ∌ {}", d.d[0], fx);
            prop_assert!(has(d.d[1], fy), "{:?} ∌ {}", d.d[1], fy);
        }
    }

    #[test]
    fn a_root_or_quotient_at_zero_has_no_derivative() {
        let z = Dual::<1>::var(I::new(-1.0, 1.0), 0);
        assert!(z.sq().sqrt().d[0].lo.is_nan());
        assert!((Dual::cst(1.0) / z).v.lo.is_nan());
        // A constant has a zero derivative.
        let d = Dual::<3>::cst(2.0).sq().d;
        assert!(
            d.iter()
                .all(|x| x.lo <= 0.0 && 0.0 <= x.hi && x.hi < 1e-300),
            "{d:?}"
        );
    }
}
