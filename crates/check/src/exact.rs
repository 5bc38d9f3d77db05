//! Exact rational arithmetic: binary64 → rational, and the LDLᵀ definiteness tests.

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};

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
    /// The exact rational.
    pub fn to_q(&self) -> Q {
        let two = |e: i64| BigInt::one() << e.unsigned_abs() as usize;
        if self.e >= 0 {
            Q::from_integer(&self.m * two(self.e))
        } else {
            Q::new(self.m.clone(), two(self.e))
        }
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

/// Exact test that a symmetric matrix of dyadics is positive semidefinite, with the verdict
/// and the failing pivot of [`ldl`] (`strict = false`), without its gcds: fraction-free
/// (Bareiss) elimination of the matrix scaled to integers, whose `k`-th pivot is the `k`-th
/// leading principal minor, so its sign is that of `ldl`'s `k`-th pivot while the earlier ones
/// are positive; at a zero minor `ldl` decides.
pub fn psd(m: &[Vec<D>]) -> Result<(), PivotFail> {
    let n = m.len();
    let nonzero = || m.iter().flatten().filter(|x| !x.m.is_zero());
    let e = nonzero().map(|x| x.e).min().unwrap_or(0);
    let mut a: Vec<Vec<BigInt>> = m
        .iter()
        .map(|r| {
            r.iter()
                .map(|x| {
                    if x.m.is_zero() {
                        BigInt::zero()
                    } else {
                        &x.m << (x.e - e) as usize
                    }
                })
                .collect()
        })
        .collect();
    let mut prev = BigInt::one();
    for k in 0..n {
        let piv = a[k][k].clone();
        if piv.is_zero() {
            return ldl(
                m.iter().map(|r| r.iter().map(D::to_q).collect()).collect(),
                false,
            );
        }
        if piv.is_negative() {
            // The pivot of the unscaled matrix: piv / prev · 2^e.
            let scale = D {
                m: BigInt::one(),
                e,
            };
            return Err(PivotFail {
                index: k,
                value: approx(&(Q::new(piv, prev) * scale.to_q())),
            });
        }
        for i in k + 1..n {
            for j in k + 1..n {
                a[i][j] = (&piv * &a[i][j] - &a[i][k] * &a[k][j]) / &prev;
            }
        }
        prev = piv;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn qm(m: &[Vec<D>]) -> Vec<Vec<Q>> {
        m.iter().map(|r| r.iter().map(D::to_q).collect()).collect()
    }

    /// `Σ_k s_k v_k v_kᵀ + c I` from small integers scaled by powers of two.
    fn matrix() -> impl Strategy<Value = Vec<Vec<D>>> {
        (
            1usize..6,
            prop::collection::vec((-3i32..4, prop::collection::vec(-4i32..5, 6)), 0..4),
            -2i32..3,
            -60i32..60,
        )
            .prop_map(|(n, terms, c, shift)| {
                let two = D::of(2f64.powi(shift));
                (0..n)
                    .map(|i| {
                        (0..n)
                            .map(|j| {
                                let mut x = f64::from(c) * f64::from(u8::from(i == j));
                                for (s, v) in &terms {
                                    x += f64::from(*s) * f64::from(v[i]) * f64::from(v[j]);
                                }
                                D::of(x).mul(&two)
                            })
                            .collect()
                    })
                    .collect()
            })
    }

    proptest! {
        #[test]
        fn psd_agrees_with_ldl(m in matrix()) {
            let (fast, slow) = (psd(&m), ldl(qm(&m), false));
            prop_assert_eq!(fast.is_ok(), slow.is_ok());
            if let (Err(a), Err(b)) = (fast, slow) {
                prop_assert_eq!(a.index, b.index);
                prop_assert!((a.value - b.value).abs() <= 1e-12 * b.value.abs(), "{} {}", a.value, b.value);
            }
        }
    }

    #[test]
    fn dyadics_are_the_rationals_of_their_floats() {
        for x in [0.0, 1.0, -0.1, 1e300, 5e-324, 3.0 * 2f64.powi(-1000)] {
            assert_eq!(D::of(x).to_q(), q(x), "{x}");
        }
        // Semidefinite with zero pivots: [[0, 0], [0, 1]] and vvᵀ.
        let z = |v: &[f64]| -> Vec<Vec<D>> {
            v.iter()
                .map(|a| v.iter().map(|b| D::of(a * b)).collect())
                .collect()
        };
        assert!(psd(&z(&[0.0, 1.0])).is_ok());
        assert!(psd(&z(&[1.0, -2.0, 3.0])).is_ok());
        let mut m = z(&[0.0, 1.0]);
        m[0][1] = D::of(1e-300);
        m[1][0] = D::of(1e-300);
        assert!(psd(&m).is_err());
    }
}
