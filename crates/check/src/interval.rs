//! A small outward-rounded interval type: every operation is done in f64 and its bounds are
//! widened by one ulp (`next_down` / `next_up`), which is sound and simple (DESIGN.md §4).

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
    fn out(lo: f64, hi: f64) -> I {
        I {
            lo: lo.next_down(),
            hi: hi.next_up(),
        }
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
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        let mut lo = p[0];
        let mut hi = p[0];
        for &x in &p[1..] {
            if x.is_nan() {
                return I::new(f64::NAN, f64::NAN);
            }
            lo = lo.min(x);
            hi = hi.max(x);
        }
        if p[0].is_nan() {
            return I::new(f64::NAN, f64::NAN);
        }
        I::out(lo, hi)
    }
    /// Division by a positive integer.
    pub fn div_n(self, n: u32) -> I {
        let n = f64::from(n);
        I::out(self.lo / n, self.hi / n)
    }
    /// Square (tighter than `mul` for intervals containing 0).
    pub fn sq(self) -> I {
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
    /// Upper bound of the square root of the upper bound.
    pub fn sqrt_hi(self) -> f64 {
        self.hi.max(0.0).sqrt().next_up()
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
