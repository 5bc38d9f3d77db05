//! A small outward-rounded interval type: every operation is done in f64 and its bounds are
//! widened by one ulp (`next_down` / `next_up`), which is sound and simple (DESIGN.md §4).
//! Also the interval matrix exponential enclosure of the tube and interval `sin`/`cos`.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A closed interval `[lo, hi]` of reals (NaN bounds make every test fail).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct I {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl I {
    /// The point interval of an exact f64.
    pub fn pt(x: f64) -> I {
        I { lo: x, hi: x }
    }
    /// `[lo, hi]`.
    pub fn new(lo: f64, hi: f64) -> I {
        I { lo, hi }
    }
    /// The interval of both NaN bounds (every test on it fails).
    pub fn nan() -> I {
        I::new(f64::NAN, f64::NAN)
    }
    fn has_nan(self) -> bool {
        self.lo.is_nan() || self.hi.is_nan()
    }
    /// `[lo, hi]` widened by one ulp each side; a NaN bound makes both NaN, so that no later
    /// `min`/`max` can silently drop it.
    fn out(lo: f64, hi: f64) -> I {
        if lo.is_nan() || hi.is_nan() {
            return I::nan();
        }
        I {
            lo: lo.next_down(),
            hi: hi.next_up(),
        }
    }
    /// The hull of four candidate bounds (NaN if one is NaN), widened.
    fn hull(p: [f64; 4]) -> I {
        if p.iter().any(|x| x.is_nan()) {
            return I::nan();
        }
        let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        I::out(lo, hi)
    }
    /// Sum.
    pub fn add(self, o: I) -> I {
        I::out(self.lo + o.lo, self.hi + o.hi)
    }
    /// Difference.
    pub fn sub(self, o: I) -> I {
        I::out(self.lo - o.hi, self.hi - o.lo)
    }
    /// Product.
    pub fn mul(self, o: I) -> I {
        I::hull([
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ])
    }
    /// Quotient; NaN unless the divisor lies on one side of 0.
    pub fn div(self, o: I) -> I {
        if !(o.lo > 0.0 || o.hi < 0.0) {
            return I::nan();
        }
        I::hull([
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ])
    }
    /// Negation (exact).
    pub fn neg(self) -> I {
        I::new(-self.hi, -self.lo)
    }
    /// Division by a positive integer.
    pub fn div_n(self, n: u32) -> I {
        let n = f64::from(n);
        I::out(self.lo / n, self.hi / n)
    }
    /// Square (tighter than `mul` for intervals containing 0).
    pub fn sq(self) -> I {
        if self.has_nan() {
            return I::nan();
        }
        let a = self.lo.abs().max(self.hi.abs());
        let b = if self.lo <= 0.0 && self.hi >= 0.0 {
            0.0
        } else {
            self.lo.abs().min(self.hi.abs())
        };
        I::out(b * b, a * a).max0()
    }
    fn max0(self) -> I {
        I::new(self.lo.max(0.0), self.hi)
    }
    /// Upper bound of the square root of the upper bound (NaN for a NaN bound).
    pub fn sqrt_hi(self) -> f64 {
        if self.has_nan() {
            return f64::NAN;
        }
        self.hi.max(0.0).sqrt().next_up()
    }
    /// Square root of the non-negative part; NaN if the interval has none or a NaN bound.
    pub fn sqrt(self) -> I {
        if self.has_nan() || self.hi < 0.0 {
            return I::nan();
        }
        I::new(
            self.lo.max(0.0).sqrt().next_down().max(0.0),
            self.hi.sqrt().next_up(),
        )
    }
}

/// The operators, for the plant maps written over `dual::Num`: the methods above.
macro_rules! op {
    ($tr:ident, $f:ident) => {
        impl $tr for I {
            type Output = I;
            fn $f(self, o: I) -> I {
                I::$f(self, o)
            }
        }
    };
}
op!(Add, add);
op!(Sub, sub);
op!(Mul, mul);
op!(Div, div);

impl Neg for I {
    type Output = I;
    fn neg(self) -> I {
        I::neg(self)
    }
}

/// An upper bound of `x + y` for upper bounds `x`, `y`.
pub fn up_add(x: f64, y: f64) -> f64 {
    (x + y).next_up()
}

/// An upper bound of `x · y` for non-negative upper bounds `x`, `y`.
pub fn up_mul(x: f64, y: f64) -> f64 {
    (x * y).next_up()
}

/// An interval matrix.
pub type Mat = Vec<Vec<I>>;

/// Interval matrix-vector product.
pub fn matvec(m: &[Vec<I>], v: &[I]) -> Vec<I> {
    m.iter()
        .map(|row| {
            row.iter()
                .zip(v)
                .fold(I::pt(0.0), |s, (a, b)| s.add(a.mul(*b)))
        })
        .collect()
}

/// Interval matrix product (square).
pub fn matmul(a: &[Vec<I>], b: &[Vec<I>]) -> Vec<Vec<I>> {
    let n = a.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (0..n).fold(I::pt(0.0), |s, k| s.add(a[i][k].mul(b[k][j]))))
                .collect()
        })
        .collect()
}

/// Enclosures of `Φ(s) = e^{As}` and `Γ(s) = ∫₀ˢ e^{Ar} dr` for all `s ∈ [s0, s1]`
/// (`0 ≤ s0 ≤ s1`), by the Taylor polynomial of degree `deg` plus the remainder bound
/// `‖A‖^{n+1} s^{n+1}/(n+1)! / (1 − ‖A‖s/(n+2))` (∞-norm, so it bounds every entry; `Γ`'s tail
/// is at most `s` times `Φ`'s). `None` if the remainder does not converge.
pub fn exp_enclosure(a: &[Vec<f64>], s0: f64, s1: f64, deg: u32) -> Option<(Mat, Mat)> {
    let n = a.len();
    let ai: Vec<Vec<I>> = a
        .iter()
        .map(|r| r.iter().map(|&x| I::pt(x)).collect())
        .collect();
    let s = I::new(s0, s1);
    let mut pow: Vec<Vec<I>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| I::pt(if i == j { 1.0 } else { 0.0 }))
                .collect()
        })
        .collect();
    let mut t = I::pt(1.0); // s^k / k!
    let mut phi = vec![vec![I::pt(0.0); n]; n];
    let mut gam = vec![vec![I::pt(0.0); n]; n];
    for k in 0..=deg {
        let t_next = t.mul(s).div_n(k + 1);
        for i in 0..n {
            for j in 0..n {
                phi[i][j] = phi[i][j].add(pow[i][j].mul(t));
                gam[i][j] = gam[i][j].add(pow[i][j].mul(t_next));
            }
        }
        t = t_next;
        pow = matmul(&pow, &ai);
    }
    // Remainder.
    let mut norm = 0.0f64;
    for r in a {
        let mut sum = 0.0f64;
        for x in r {
            sum = up_add(sum, x.abs());
        }
        norm = norm.max(sum);
    }
    let ns = up_mul(norm, s1);
    let ratio = (ns / f64::from(deg + 2)).next_up();
    if !(ratio < 0.5) {
        return None;
    }
    let mut rem = 1.0f64;
    for k in 1..=deg + 1 {
        rem = (up_mul(rem, ns) / f64::from(k)).next_up();
    }
    rem = (rem / (1.0 - ratio).next_down()).next_up();
    let rg = up_mul(rem, s1);
    for i in 0..n {
        for j in 0..n {
            phi[i][j] = phi[i][j].add(I::new(-rem, rem));
            gam[i][j] = gam[i][j].add(I::new(-rg, rg));
        }
    }
    Some((phi, gam))
}

/// Largest `|θ|` the interval `sin`/`cos` accept.
pub const MAX_ANGLE: f64 = 4.0;
/// Number of Taylor terms of the interval `sin` and `cos` (degree `2·TERMS − 1`): for
/// `|θ| ≤ 4` the remainder is below `4^44/44! ≈ 1e-28`.
const TERMS: u32 = 22;

/// Enclosures of `sin θ` and `cos θ` over the interval `θ` with `|θ| ≤ 4` (`None` for a
/// larger, reversed or NaN one). At a point, [`taylor`]. Over a wider interval the Taylor
/// polynomial evaluated on it would overestimate by about `width³/6` near 0 and be useless
/// away from 0, so each function is enclosed by its values at the two ends (points) and, where
/// the interval may hold a critical point of it in `[−4, 4]` — `±π/2` for `sin`, `0` and `±π`
/// for `cos`, each between an f64 and the next — the value there (`±1`): between critical
/// points both are monotone, so their range is the hull of those values.
pub fn sin_cos(th: I) -> Option<(I, I)> {
    if th.lo.is_nan() || th.hi.is_nan() || !(th.lo <= th.hi) {
        return None;
    }
    if th.lo == th.hi {
        return taylor(th);
    }
    let (sa, ca) = taylor(I::pt(th.lo))?;
    let (sb, cb) = taylor(I::pt(th.hi))?;
    use std::f64::consts::{FRAC_PI_2, PI};
    // Whether θ may hold the critical point in (x, next_up(x)] (or the exact 0).
    let holds = |x: f64| th.lo <= x.next_up() && x <= th.hi;
    let hull = |a: I, b: I, max_at: &[f64], min_at: &[f64]| {
        let hi = if max_at.iter().any(|&x| holds(x)) {
            1.0
        } else {
            a.hi.max(b.hi)
        };
        let lo = if min_at.iter().any(|&x| holds(x)) {
            -1.0
        } else {
            a.lo.min(b.lo)
        };
        I::new(lo, hi)
    };
    let zero = th.lo <= 0.0 && 0.0 <= th.hi;
    let s = hull(sa, sb, &[FRAC_PI_2], &[-FRAC_PI_2.next_up()]);
    let mut c = hull(ca, cb, &[], &[PI, -PI.next_up()]);
    if zero {
        c.hi = 1.0;
    }
    Some((s, c))
}

/// Enclosures of `sin θ` and `cos θ` over the interval `θ` with `|θ| ≤ 4`: the Taylor
/// polynomials with `TERMS` terms (summed smallest term first), plus the Lagrange remainder
/// bound `|θ|^{2n+1}/(2n+1)!` (sin) and `|θ|^{2n}/(2n)!` (cos), `n = TERMS`, intersected
/// with `[−1, 1]`. `None` for a larger or NaN `|θ|`. Tight at a point; over an interval see
/// [`sin_cos`].
fn taylor(th: I) -> Option<(I, I)> {
    let big = th.lo.abs().max(th.hi.abs());
    if th.lo.is_nan() || th.hi.is_nan() || !(big <= MAX_ANGLE) {
        return None;
    }
    let th2 = th.sq();
    let (mut s, mut c) = (th, I::pt(1.0)); // θ^{2k+1}/(2k+1)!, θ^{2k}/(2k)!
    let (mut sins, mut coss) = (Vec::new(), Vec::new());
    for k in 0..TERMS {
        sins.push(s);
        coss.push(c);
        s = s.mul(th2).div_n((2 * k + 2) * (2 * k + 3));
        c = c.mul(th2).div_n((2 * k + 1) * (2 * k + 2));
    }
    let sum = |terms: &[I]| {
        terms
            .iter()
            .enumerate()
            .rev()
            .fold(I::pt(0.0), |acc, (k, t)| {
                if k % 2 == 0 {
                    acc.add(*t)
                } else {
                    acc.sub(*t)
                }
            })
    };
    // rem_k = big^k / k!, rounded up.
    let mut rem = 1.0f64;
    let mut rem_cos = 1.0;
    for k in 1..=2 * TERMS + 1 {
        rem = (up_mul(rem, big) / f64::from(k)).next_up();
        if k == 2 * TERMS {
            rem_cos = rem;
        }
    }
    let widen = |x: I, r: f64| {
        let y = x.add(I::new(-r, r));
        I::new(y.lo.max(-1.0), y.hi.min(1.0))
    };
    Some((widen(sum(&sins), rem), widen(sum(&coss), rem_cos)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frac() -> impl Strategy<Value = f64> {
        prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64]
    }

    fn has(x: I, v: f64) -> bool {
        x.lo <= v && v <= x.hi
    }

    proptest! {
        #[test]
        fn operations_contain_their_point_results(
            a in -1e3..1e3f64, wa in 0.0..10.0f64, b in -1e3..1e3f64, wb in 0.0..10.0f64,
            s in frac(), t in frac(),
        ) {
            let (x, y) = (I::new(a, a + wa), I::new(b, b + wb));
            // Points of the intervals (rounded inside them).
            let px = (a + s * wa).clamp(x.lo, x.hi);
            let py = (b + t * wb).clamp(y.lo, y.hi);
            prop_assert!(has(x.add(y), px + py));
            prop_assert!(has(x.sub(y), px - py));
            prop_assert!(has(x.mul(y), px * py));
            prop_assert!(has(x.neg(), -px));
            prop_assert!(has(x.sq(), px * px));
            prop_assert!(has(x.div_n(7), px / 7.0));
            let q = x.div(y);
            if y.lo > 0.0 || y.hi < 0.0 {
                prop_assert!(has(q, px / py), "{:?} / {:?} = {:?} ∌ {}", x, y, q, px / py);
            } else {
                prop_assert!(q.lo.is_nan() && q.hi.is_nan());
            }
            let r = x.sqrt();
            if x.hi < 0.0 {
                prop_assert!(r.lo.is_nan());
            } else if px >= 0.0 {
                prop_assert!(has(r, px.sqrt()) && px.sqrt() <= x.sqrt_hi());
            }
        }
    }

    proptest! {
        /// Over an interval the enclosures contain the values at its points and are as narrow
        /// as the functions' ranges there (sampled), up to rounding.
        #[test]
        fn interval_sin_cos_are_tight(lo in -4.0..4.0f64, w in prop_oneof![0.0..1e-6f64, 0.0..8.0f64]) {
            let hi = (lo + w).min(4.0);
            let (s, c) = sin_cos(I::new(lo, hi)).unwrap();
            let (mut smin, mut smax, mut cmin, mut cmax) = (2.0f64, -2.0f64, 2.0f64, -2.0f64);
            for k in 0..=2000 {
                let t = (lo + (hi - lo) * f64::from(k) / 2000.0).min(hi);
                prop_assert!(has(s, t.sin()) && has(c, t.cos()), "{}: {:?} {:?}", t, s, c);
                (smin, smax) = (smin.min(t.sin()), smax.max(t.sin()));
                (cmin, cmax) = (cmin.min(t.cos()), cmax.max(t.cos()));
            }
            // The sampling misses the range by at most (step)²/2 at an interior extremum.
            let slack = ((hi - lo) / 2000.0).powi(2) + 1e-12;
            prop_assert!(s.hi - s.lo <= smax - smin + 2.0 * slack, "{:?} vs [{}, {}]", s, smin, smax);
            prop_assert!(c.hi - c.lo <= cmax - cmin + 2.0 * slack, "{:?} vs [{}, {}]", c, cmin, cmax);
        }
    }

    #[test]
    fn nan_is_never_dropped() {
        let nan = I::new(f64::NAN, 1.0);
        for r in [
            nan.add(I::pt(1.0)),
            nan.mul(I::pt(2.0)),
            nan.sq(),
            nan.sqrt(),
            I::pt(1.0).div(nan),
            I::new(f64::NEG_INFINITY, 0.0).add(I::new(f64::INFINITY, 1.0)),
        ] {
            assert!(r.lo.is_nan() && r.hi.is_nan(), "{r:?}");
        }
        assert!(nan.sqrt_hi().is_nan());
    }

    #[test]
    fn interval_sin_cos_contain_f64_and_are_narrow() {
        for i in -4000..=4000 {
            let t = f64::from(i) * 1e-3;
            let (s, c) = sin_cos(I::pt(t)).unwrap();
            assert!(has(s, t.sin()) && has(c, t.cos()), "{t}: {s:?} {c:?}");
            let w = if t.abs() <= 1.0 { 1e-14 } else { 1e-12 };
            assert!(s.hi - s.lo < w && c.hi - c.lo < w, "{t}: {s:?} {c:?}");
        }
        // Awkward points: tiny, the range end, near the zeros of sin and cos.
        for t in [
            1e-300,
            -1e-30,
            4.0,
            -4.0,
            std::f64::consts::PI,
            std::f64::consts::FRAC_PI_2,
        ] {
            let (s, c) = sin_cos(I::pt(t)).unwrap();
            assert!(has(s, t.sin()) && has(c, t.cos()), "{t}");
        }
        // An interval argument contains the values at its points.
        let (s, c) = sin_cos(I::new(0.5, 0.6)).unwrap();
        for t in [0.5f64, 0.55, 0.6] {
            assert!(has(s, t.sin()) && has(c, t.cos()));
        }
        // Around the critical points the ±1 are included; a reversed interval is refused.
        use std::f64::consts::{FRAC_PI_2, PI};
        for (th, s1, c1) in [
            (I::new(1.5, 1.6), Some(1.0), None),
            (I::new(FRAC_PI_2, 2.0), Some(1.0), None),
            (I::new(1.0, FRAC_PI_2), Some(1.0), None),
            (I::new(-2.0, -FRAC_PI_2), Some(-1.0), None),
            (I::new(-0.1, 0.0), None, Some(1.0)),
            (I::new(3.0, PI), None, Some(-1.0)),
            (I::new(-4.0, -PI), None, Some(-1.0)),
            (I::new(-4.0, 4.0), Some(1.0), Some(1.0)),
        ] {
            let (s, c) = sin_cos(th).unwrap();
            if let Some(e) = s1 {
                assert!(s.lo == e || s.hi == e, "{th:?}: {s:?}");
            }
            if let Some(e) = c1 {
                assert!(c.lo == e || c.hi == e, "{th:?}: {c:?}");
            }
        }
        let (s, c) = sin_cos(I::new(-4.0, 4.0)).unwrap();
        assert_eq!((s, c), (I::new(-1.0, 1.0), I::new(-1.0, 1.0)));
        assert!(sin_cos(I::new(0.2, 0.1)).is_none());
        assert!(sin_cos(I::new(0.0, 4.000001)).is_none());
        assert!(sin_cos(I::pt(4.000001)).is_none());
        assert!(sin_cos(I::pt(100.0)).is_none());
        assert!(sin_cos(I::pt(f64::NAN)).is_none());
        assert!(sin_cos(I::new(0.0, f64::INFINITY)).is_none());
    }
}
