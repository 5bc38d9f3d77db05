//! Exact rational arithmetic: binary64 → rational, and the LDLᵀ definiteness tests.

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, Zero};

/// A rational.
pub type Q = BigRational;

/// The exact rational a finite f64 denotes (`0` for non-finite, which the reader rejects first).
pub fn q(x: f64) -> Q {
    BigRational::from_float(x).unwrap_or_else(Q::zero)
}

/// An integer as a rational.
pub fn qi(n: i64) -> Q {
    Q::from_integer(BigInt::from(n))
}

/// Why a matrix is not (semi)definite: the failing pivot index and its (approximate) value.
pub struct PivotFail {
    /// Pivot index.
    pub index: usize,
    /// The pivot (or, for a zero pivot, the nonzero entry of its column), as f64.
    pub value: f64,
}

fn approx(x: &Q) -> f64 {
    use num_traits::ToPrimitive;
    x.to_f64().unwrap_or(f64::NAN)
}

/// Exact LDLᵀ test of a symmetric matrix: positive definite (`strict`) or positive semidefinite
/// (pivots ≥ 0, a zero pivot requires its remaining column to be zero).
pub fn ldl(mut m: Vec<Vec<Q>>, strict: bool) -> Result<(), PivotFail> {
    let n = m.len();
    for k in 0..n {
        let p = m[k][k].clone();
        if p.is_negative() || (strict && p.is_zero()) {
            return Err(PivotFail {
                index: k,
                value: approx(&p),
            });
        }
        if p.is_zero() {
            if let Some(j) = (k + 1..n).find(|&j| !m[j][k].is_zero()) {
                return Err(PivotFail {
                    index: k,
                    value: approx(&m[j][k]),
                });
            }
            continue;
        }
        for i in k + 1..n {
            if m[i][k].is_zero() {
                continue;
            }
            let f = &m[i][k] / &p;
            let (top, rest) = m.split_at_mut(i);
            for (x, y) in rest[0][k + 1..].iter_mut().zip(&top[k][k + 1..]) {
                *x -= &f * y;
            }
        }
    }
    Ok(())
}

/// Matrix product of rationals.
pub fn mul(a: &[Vec<Q>], b: &[Vec<Q>]) -> Vec<Vec<Q>> {
    let m = b.first().map_or(0, Vec::len);
    a.iter()
        .map(|ra| {
            (0..m)
                .map(|j| {
                    ra.iter()
                        .zip(b)
                        .fold(Q::zero(), |s, (x, rb)| s + x * &rb[j])
                })
                .collect()
        })
        .collect()
}

/// An exact dyadic number `m · 2^e`: the f64 values and their sums and products, without the
/// gcd normalisations of a rational (used for the many cells of the cover proof).
#[derive(Clone, Debug)]
pub struct D {
    m: BigInt,
    e: i64,
}

impl D {
    /// The exact value of a finite f64.
    pub fn of(x: f64) -> D {
        if x == 0.0 || !x.is_finite() {
            return D {
                m: BigInt::zero(),
                e: 0,
            };
        }
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i64;
        let frac = bits & ((1u64 << 52) - 1);
        let (m, e) = if exp == 0 {
            (frac, -1074)
        } else {
            (frac | (1u64 << 52), exp - 1075)
        };
        let m = BigInt::from(m);
        D {
            m: if bits >> 63 == 1 { -m } else { m },
            e,
        }
    }
    /// Sum.
    pub fn add(&self, o: &D) -> D {
        let e = self.e.min(o.e);
        let a = &self.m << (self.e - e) as usize;
        let b = &o.m << (o.e - e) as usize;
        D { m: a + b, e }
    }
    /// Difference.
    pub fn sub(&self, o: &D) -> D {
        self.add(&D {
            m: -o.m.clone(),
            e: o.e,
        })
    }
    /// Product.
    pub fn mul(&self, o: &D) -> D {
        D {
            m: &self.m * &o.m,
            e: self.e + o.e,
        }
    }
    /// Whether `self ≤ o`.
    pub fn le(&self, o: &D) -> bool {
        !self.sub(o).m.is_positive()
    }
    /// Whether `self = o`.
    pub fn eq(&self, o: &D) -> bool {
        self.sub(o).m.is_zero()
    }
    /// An approximation.
    pub fn approx(&self) -> f64 {
        use num_traits::ToPrimitive;
        let bits = self.m.bits() as i64;
        let shift = (bits - 60).max(0);
        let m = (&self.m >> shift as usize).to_f64().unwrap_or(f64::NAN);
        m * 2f64.powi((self.e + shift).clamp(-2000, 2000) as i32)
    }
}
