//! Property tests of the covers in p dimensions (DESIGN.md §2.2 "Covers in p dimensions"):
//! every covered cell's vertices lie in its ellipsoid exactly (rationals), the cells tile the
//! box (volume, and the halving tree rebuilt from the root as the checker does), the covered
//! fraction is a lower bound, and greedy's choice proves what it claims.

use std::collections::HashMap;

use num_rational::BigRational;
use num_traits::{One, Zero};
use playsafe_coverage::boxes::split;
use playsafe_coverage::{
    greedy_boxes, prove_boxes, BoxCell, BoxDomain, BoxProof, CoverSettings, Ellipsoid, Verdict,
};
use proptest::prelude::*;

use crate::common::q;

/// A random symmetric positive definite ellipsoid: `M = (A Aᵀ + s I)`, scaled.
fn arb_ellipsoid(p: usize) -> impl Strategy<Value = Ellipsoid> {
    (
        prop::collection::vec(-1.0f64..2.0, p),
        prop::collection::vec(-1.0f64..1.0, p * p),
        0.2f64..3.0,
    )
        .prop_map(move |(c, a, s)| {
            let m = (0..p)
                .map(|i| {
                    (0..p)
                        .map(|j| {
                            let aa: f64 = (0..p).map(|k| a[i * p + k] * a[j * p + k]).sum();
                            aa + if i == j { s } else { 0.0 }
                        })
                        .collect()
                })
                .collect();
            Ellipsoid { center: c, m }
        })
}

fn exact_value(e: &Ellipsoid, v: &[f64]) -> BigRational {
    let p = v.len();
    let a: Vec<BigRational> = (0..p).map(|i| q(v[i]) - q(e.center[i])).collect();
    let mut s = BigRational::zero();
    for i in 0..p {
        for j in 0..p {
            s += q(e.m[i][j]) * &a[i] * &a[j];
        }
    }
    s
}

/// The checker's tiling test: rebuild the halving tree from the root; every cell must be a
/// leaf, every leaf a cell.
fn rebuilds(domain: &BoxDomain, proof: &BoxProof) -> bool {
    let key = |c: &BoxCell| -> Vec<u64> {
        c.lower
            .iter()
            .chain(&c.upper)
            .map(|v| v.to_bits())
            .collect()
    };
    let mut left: HashMap<Vec<u64>, usize> = proof.cells.iter().map(|(c, _)| (key(c), 0)).collect();
    if left.len() != proof.cells.len() {
        return false;
    }
    let mut stack = vec![domain.root()];
    let mut visited = 0;
    while let Some(cell) = stack.pop() {
        visited += 1;
        if visited > 2 * proof.cells.len() + 1 {
            return false;
        }
        if let Some(n) = left.get_mut(&key(&cell)) {
            *n += 1;
            continue;
        }
        match split(&cell) {
            Some((a, b)) => {
                stack.push(a);
                stack.push(b);
            }
            None => return false,
        }
    }
    left.values().all(|&n| n == 1)
}

fn check(domain: &BoxDomain, es: &[Ellipsoid], proof: &BoxProof) {
    let one = BigRational::one();
    let mut vol = 0.0;
    for (cell, v) in &proof.cells {
        vol += cell.volume();
        if let Verdict::Covered(j) = v {
            for x in cell.vertices() {
                assert!(
                    exact_value(&es[*j], &x) < one,
                    "vertex {x:?} outside ellipsoid {j}"
                );
            }
        }
    }
    assert!((vol - domain.volume()).abs() <= 1e-9 * domain.volume());
    assert!(
        rebuilds(domain, proof),
        "the cells are not the leaves of the halving tree"
    );
    assert_eq!(
        proof.complete,
        proof.cells.iter().all(|(_, v)| *v != Verdict::Unproved)
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn verdicts_hold_exactly_and_the_cells_are_the_halving_leaves(
        p in 3usize..5,
        seed in prop::collection::vec(arb_ellipsoid(4), 1..5),
        depth in 2u32..4,
    ) {
        let es: Vec<Ellipsoid> = seed.into_iter().map(|e| Ellipsoid {
            center: e.center[..p].to_vec(),
            m: e.m[..p].iter().map(|r| r[..p].to_vec()).collect(),
        }).collect();
        let domain = BoxDomain { lower: vec![0.0; p], upper: vec![1.0; p] };
        let settings = CoverSettings { max_depth: depth, max_cells: 20_000 };
        let proof = prove_boxes(&domain, &es, &settings).unwrap();
        check(&domain, &es, &proof);
        // The fraction is a lower bound: sampled points of unproved cells excluded, every
        // point of a covered cell inside its ellipsoid.
        let unproved: f64 = proof.cells.iter()
            .filter(|(_, v)| *v == Verdict::Unproved).map(|(c, _)| c.volume()).sum();
        prop_assert!(proof.covered_fraction <= 1.0 - unproved + 1e-12);
        let sel = greedy_boxes(&domain, &es, &settings).unwrap();
        let chosen: Vec<Ellipsoid> = sel.chosen.iter().map(|&j| es[j].clone()).collect();
        check(&domain, &chosen, &sel.proof);
        let again = prove_boxes(&domain, &chosen, &settings).unwrap();
        prop_assert_eq!(again.complete, sel.proof.complete);
    }
}
