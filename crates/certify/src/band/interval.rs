//! The synthesis side's f64 intervals ([`Iv`], rounding to nearest — not rigorous; the margins
//! of [`super::BAND_SAFETY`] and [`super::BOX_SAFETY`] make room for the checker's
//! outward-rounded enclosures) and forward-mode interval differentiation ([`Dual`]: an
//! enclosure of a value together with enclosures of its partial derivatives over a box).
//!
//! A plant's band components are written once, generically over [`Num`], and evaluated as
//! [`Iv`] (the naive enclosure, or a point) or as [`Dual`] (the naive enclosure and the
//! interval gradient that the mean-value form needs, DESIGN.md §2.1).

use std::ops::{Add, Mul, Sub};

/// A closed f64 interval `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iv {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Iv {
    /// `[lo, hi]`.
    pub fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
    /// The point `[x, x]`.
    pub fn pt(x: f64) -> Self {
        Self::new(x, x)
    }
    /// `[−r, r]`.
    pub fn sym(r: f64) -> Self {
        Self::new(-r, r)
    }
    /// `c + [−r, r]`.
    pub fn around(c: f64, r: f64) -> Self {
        Self::new(c - r, c + r)
    }
    /// The midpoint.
    pub fn mid(self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
    /// `hi − lo`.
    pub fn width(self) -> f64 {
        self.hi - self.lo
    }
    /// The intersection (empty, `lo > hi`, only for disjoint arguments — which two enclosures
    /// of the same quantity never are).
    pub fn meet(self, o: Self) -> Self {
        Self::new(self.lo.max(o.lo), self.hi.min(o.hi))
    }
    /// The smallest interval holding both.
    pub fn hull(self, o: Self) -> Self {
        Self::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }
    /// Whether `x ∈ self`.
    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
    /// Whether `self ⊆ o`.
    pub fn within(self, o: Self) -> bool {
        o.lo <= self.lo && self.hi <= o.hi
    }
    fn square(self) -> Self {
        if self.lo >= 0.0 {
            Self::new(self.lo * self.lo, self.hi * self.hi)
        } else if self.hi <= 0.0 {
            Self::new(self.hi * self.hi, self.lo * self.lo)
        } else {
            Self::new(0.0, (self.lo * self.lo).max(self.hi * self.hi))
        }
    }
    /// `self / o`, or `None` unless `o > 0` throughout.
    fn quotient(self, o: Self) -> Option<Self> {
        (o.lo > 0.0).then(|| self * Self::new(1.0 / o.hi, 1.0 / o.lo))
    }
}

impl Add for Iv {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.lo + o.lo, self.hi + o.hi)
    }
}

impl Sub for Iv {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.lo - o.hi, self.hi - o.lo)
    }
}

impl Mul for Iv {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        Self::new(
            p.iter().copied().fold(f64::INFINITY, f64::min),
            p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    }
}

/// The numbers a band component is written over: [`Iv`] and [`Dual`]. The partial operations
/// return `None` where the map is not smooth on the whole argument (a denominator or a root
/// argument that is not positive throughout): the flat maps are singular there.
pub trait Num: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {
    /// A constant.
    fn cst(c: f64) -> Self;
    /// `c · self`.
    fn scale(self, c: f64) -> Self;
    /// `self²` (tighter than `self · self` for an interval containing 0).
    fn sq(self) -> Self;
    /// `self / o` for `o > 0` throughout.
    fn div_pos(self, o: Self) -> Option<Self>;
    /// `√self` for `self > 0` throughout.
    fn sqrt_pos(self) -> Option<Self>;
    /// The enclosure of the value.
    fn value(self) -> Iv;
}

impl Num for Iv {
    fn cst(c: f64) -> Self {
        Self::pt(c)
    }
    fn scale(self, c: f64) -> Self {
        self * Self::pt(c)
    }
    fn sq(self) -> Self {
        self.square()
    }
    fn div_pos(self, o: Self) -> Option<Self> {
        self.quotient(o)
    }
    fn sqrt_pos(self) -> Option<Self> {
        (self.lo > 0.0).then(|| Self::new(self.lo.sqrt(), self.hi.sqrt()))
    }
    fn value(self) -> Iv {
        self
    }
}

/// Forward-mode interval differentiation in `V` variables: an enclosure `v` of a function
/// over a box and enclosures `g[i]` of its partial derivatives over the same box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const V: usize> {
    /// The value's enclosure.
    pub v: Iv,
    /// The gradient's enclosure, `∂/∂x_i` in `g[i]`.
    pub g: [Iv; V],
}

impl<const V: usize> Dual<V> {
    /// The variable `x_i` over `x`.
    pub fn var(x: Iv, i: usize) -> Self {
        let mut g = [Iv::pt(0.0); V];
        g[i] = Iv::pt(1.0);
        Self { v: x, g }
    }
    fn map(self, v: Iv, f: impl Fn(Iv) -> Iv) -> Self {
        Self {
            v,
            g: self.g.map(f),
        }
    }
}

impl<const V: usize> Add for Dual<V> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            v: self.v + o.v,
            g: std::array::from_fn(|i| self.g[i] + o.g[i]),
        }
    }
}

impl<const V: usize> Sub for Dual<V> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            v: self.v - o.v,
            g: std::array::from_fn(|i| self.g[i] - o.g[i]),
        }
    }
}

impl<const V: usize> Mul for Dual<V> {
    type Output = Self;
    /// The product rule `(a b)' = a b' + b a'`.
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn mul(self, o: Self) -> Self {
        Self {
            v: self.v * o.v,
            g: std::array::from_fn(|i| self.v * o.g[i] + o.v * self.g[i]),
        }
    }
}

impl<const V: usize> Num for Dual<V> {
    fn cst(c: f64) -> Self {
        Self {
            v: Iv::pt(c),
            g: [Iv::pt(0.0); V],
        }
    }
    fn scale(self, c: f64) -> Self {
        let c = Iv::pt(c);
        self.map(self.v * c, |g| g * c)
    }
    fn sq(self) -> Self {
        let two_v = self.v.scale(2.0);
        self.map(self.v.square(), |g| two_v * g)
    }
    /// `(a/b)' = (a' − (a/b) b') / b`.
    fn div_pos(self, o: Self) -> Option<Self> {
        let v = self.v.quotient(o.v)?;
        Some(Self {
            v,
            g: std::array::from_fn(|i| {
                (self.g[i] - v * o.g[i])
                    .quotient(o.v)
                    .expect("o.v > 0 was checked")
            }),
        })
    }
    /// `(√a)' = a' / (2√a)`.
    fn sqrt_pos(self) -> Option<Self> {
        let v = self.v.sqrt_pos()?;
        let two_v = v.scale(2.0);
        Some(self.map(v, |g| g.quotient(two_v).expect("√a > 0")))
    }
    fn value(self) -> Iv {
        self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `f(x, y) = √(x² + y²) · x / (1 + y²)`: the dual's gradient encloses the central
    /// differences at sample points, and its value the point values.
    #[test]
    fn duals_enclose_values_and_derivatives() {
        fn f<T: Num>(x: T, y: T) -> Option<T> {
            let r = (x.sq() + y.sq()).sqrt_pos()?;
            (r * x).div_pos(T::cst(1.0) + y.sq())
        }
        let (bx, by) = (Iv::new(0.5, 0.7), Iv::new(-0.2, 0.3));
        let d = f(Dual::<2>::var(bx, 0), Dual::<2>::var(by, 1)).unwrap();
        let naive = f(bx, by).unwrap();
        assert_eq!(d.v, naive, "the dual's value is the naive enclosure");
        for i in 0..=10 {
            for j in 0..=10 {
                let x = bx.lo + bx.width() * i as f64 / 10.0;
                let y = by.lo + by.width() * j as f64 / 10.0;
                let p = |x: f64, y: f64| f(Iv::pt(x), Iv::pt(y)).unwrap().lo;
                assert!(d.v.contains(p(x, y)));
                let e = 1e-6;
                let dx = (p(x + e, y) - p(x - e, y)) / (2.0 * e);
                let dy = (p(x, y + e) - p(x, y - e)) / (2.0 * e);
                assert!(
                    d.g[0].lo - 1e-8 <= dx && dx <= d.g[0].hi + 1e-8,
                    "{dx} {:?}",
                    d.g[0]
                );
                assert!(
                    d.g[1].lo - 1e-8 <= dy && dy <= d.g[1].hi + 1e-8,
                    "{dy} {:?}",
                    d.g[1]
                );
            }
        }
        // Not smooth where the root's argument reaches 0.
        assert!(f(Iv::new(-0.1, 0.1), Iv::new(-0.1, 0.1)).is_none());
    }
}
