//! Shared test helpers: ellipse construction, a deterministic RNG, and an independent re-check
//! of cover proofs in exact rational arithmetic (what DESIGN.md §4's checker does).
#![allow(dead_code)]

use num_rational::BigRational;
use num_traits::{One, Zero};
use playsafe_coverage::{Cell, CoverProof, Domain, Ellipse, Verdict};

/// The ellipse with semi-axes `a`, `b`, rotated by `angle`: `M = R diag(1/a², 1/b²) Rᵀ`.
pub fn ellipse(center: [f64; 2], a: f64, b: f64, angle: f64) -> Ellipse {
    let (s, c) = angle.sin_cos();
    let (ia, ib) = (1.0 / (a * a), 1.0 / (b * b));
    let m00 = c * c * ia + s * s * ib;
    let m11 = s * s * ia + c * c * ib;
    let m01 = c * s * (ia - ib);
    Ellipse {
        center,
        m: [[m00, m01], [m01, m11]],
    }
}

/// SplitMix64.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// The exact rational a finite f64 denotes.
pub fn q(x: f64) -> BigRational {
    BigRational::from_float(x).expect("finite")
}

/// `(v − c)ᵀ M (v − c)` exactly.
pub fn exact_value(e: &Ellipse, v: [f64; 2]) -> BigRational {
    let a = q(v[0]) - q(e.center[0]);
    let b = q(v[1]) - q(e.center[1]);
    &a * &a * q(e.m[0][0]) + &a * &b * (q(e.m[0][1]) + q(e.m[1][0])) + &b * &b * q(e.m[1][1])
}

/// Exact squared distance from `c` to the closed cell.
pub fn exact_dist2(c: [f64; 2], cell: &Cell) -> BigRational {
    let mut d2 = BigRational::zero();
    for (k, &ck) in c.iter().enumerate() {
        let (lo, hi, x) = (q(cell.lower[k]), q(cell.upper[k]), q(ck));
        let d = if x < lo {
            lo - x
        } else if x > hi {
            x - hi
        } else {
            BigRational::zero()
        };
        d2 += &d * &d;
    }
    d2
}

/// Re-checks a proof exactly: the cells lie in the bounding box, their exact areas add up to the
/// bounding box's, the bounding box contains `D`, every `Covered` vertex is inside its ellipse
/// (`≤ 1`), every `Outside` cell misses the disk (`dist² > r²`). With [`assert_disjoint`] this
/// shows that the cells tile the bounding box.
pub fn exact_check(domain: &Domain, ellipses: &[Ellipse], proof: &CoverProof) {
    let [blo, bhi] = domain.bounding_box();
    match domain {
        Domain::Box { lower, upper } => assert_eq!((blo, bhi), (*lower, *upper)),
        Domain::Disk { center, radius } => {
            for k in 0..2 {
                assert!(q(blo[k]) <= q(center[k]) - q(*radius));
                assert!(q(bhi[k]) >= q(center[k]) + q(*radius));
            }
        }
    }
    let one = BigRational::one();
    let mut area = BigRational::zero();
    let mut unproved = 0usize;
    for (cell, verdict) in &proof.cells {
        for k in 0..2 {
            assert!(blo[k] <= cell.lower[k] && cell.lower[k] < cell.upper[k]);
            assert!(cell.upper[k] <= bhi[k]);
        }
        area += (q(cell.upper[0]) - q(cell.lower[0])) * (q(cell.upper[1]) - q(cell.lower[1]));
        match verdict {
            Verdict::Covered(i) => {
                let e = &ellipses[*i];
                for v in cell.vertices() {
                    assert!(exact_value(e, v) <= one, "vertex {v:?} not in ellipse {i}");
                }
            }
            Verdict::Outside => {
                let Domain::Disk { center, radius } = domain else {
                    panic!("Outside cell in a box domain");
                };
                let r = q(*radius);
                assert!(
                    exact_dist2(*center, cell) > &r * &r,
                    "cell {cell:?} meets the disk"
                );
            }
            Verdict::Unproved => unproved += 1,
        }
    }
    let total = (q(bhi[0]) - q(blo[0])) * (q(bhi[1]) - q(blo[1]));
    assert_eq!(area, total, "cell areas do not add up to the bounding box");
    assert_eq!(proof.complete, unproved == 0);
}

/// No two cells overlap in their interiors (O(n log n) sweep over x).
pub fn assert_disjoint(proof: &CoverProof) {
    let mut cells: Vec<&Cell> = proof.cells.iter().map(|(c, _)| c).collect();
    cells.sort_by(|a, b| a.lower[0].total_cmp(&b.lower[0]));
    for (i, a) in cells.iter().enumerate() {
        for b in &cells[i + 1..] {
            if b.lower[0] >= a.upper[0] {
                break;
            }
            let overlap_y = b.lower[1] < a.upper[1] && a.lower[1] < b.upper[1];
            assert!(!overlap_y, "cells {a:?} and {b:?} overlap");
        }
    }
}

/// The fraction of a `n × n` grid of points of `D` that lies in some ellipse (f64, no margin).
pub fn sampled_fraction(domain: &Domain, ellipses: &[Ellipse], n: usize) -> f64 {
    let [lo, hi] = domain.bounding_box();
    let (mut inside, mut total) = (0usize, 0usize);
    for i in 0..n {
        for j in 0..n {
            let p = [
                lo[0] + (i as f64 + 0.5) / n as f64 * (hi[0] - lo[0]),
                lo[1] + (j as f64 + 0.5) / n as f64 * (hi[1] - lo[1]),
            ];
            if domain.contains(p) {
                total += 1;
                inside += ellipses.iter().any(|e| e.value(p) <= 1.0) as usize;
            }
        }
    }
    inside as f64 / total as f64
}
