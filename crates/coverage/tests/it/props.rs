//! Property tests: every verdict holds (exactly and on interior points) and the covered fraction
//! is a lower bound (DESIGN.md §2.2, §4).

use crate::common::{assert_disjoint, ellipse, exact_check, exact_value, q, sampled_fraction};
use playsafe_coverage::{
    greedy_cover, prove_cover, suggest_next, CoverSettings, Domain, Ellipse, Verdict,
};
use proptest::prelude::*;

fn arb_ellipse() -> impl Strategy<Value = Ellipse> {
    (
        -1.5f64..1.5,
        -1.5f64..1.5,
        0.05f64..2.0,
        0.05f64..2.0,
        0.0f64..std::f64::consts::PI,
    )
        .prop_map(|(x, y, a, b, t)| ellipse([x, y], a, b, t))
}

fn arb_domain() -> impl Strategy<Value = Domain> {
    prop_oneof![
        (-1.0f64..1.0, -1.0f64..1.0, 0.05f64..2.0, 0.05f64..2.0).prop_map(|(x, y, w, h)| {
            Domain::Box {
                lower: [x, y],
                upper: [x + w, y + h],
            }
        }),
        (-1.0f64..1.0, -1.0f64..1.0, 0.05f64..1.0).prop_map(|(x, y, r)| Domain::Disk {
            center: [x, y],
            radius: r
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn verdicts_hold_and_fraction_is_a_lower_bound(
        domain in arb_domain(),
        ellipses in prop::collection::vec(arb_ellipse(), 1..5),
        depth in 3u32..8,
    ) {
        let settings = CoverSettings { max_depth: depth, max_cells: 200_000 };
        let proof = prove_cover(&domain, &ellipses, &settings).unwrap();
        exact_check(&domain, &ellipses, &proof);
        if proof.cells.len() < 5000 {
            assert_disjoint(&proof);
        }
        let mut covered_area = 0.0;
        for (cell, v) in &proof.cells {
            match v {
                Verdict::Covered(i) => {
                    covered_area += cell.area();
                    let e = &ellipses[*i];
                    for p in cell.vertices() {
                        prop_assert!(e.value(p) <= 1.0 - 0.5e-9, "vertex {:?}", p);
                    }
                    for a in 0..=4 {
                        for b in 0..=4 {
                            let p = [
                                cell.lower[0] + a as f64 / 4.0 * (cell.upper[0] - cell.lower[0]),
                                cell.lower[1] + b as f64 / 4.0 * (cell.upper[1] - cell.lower[1]),
                            ];
                            prop_assert!(e.value(p) <= 1.0, "interior {:?} of {:?}", p, cell);
                        }
                    }
                }
                Verdict::Outside => {
                    prop_assert!(matches!(domain, Domain::Disk { .. }), "Outside cell in a box");
                    let [lo, hi] = [cell.lower, cell.upper];
                    for a in 0..=4 {
                        for b in 0..=4 {
                            let p = [
                                lo[0] + a as f64 / 4.0 * (hi[0] - lo[0]),
                                lo[1] + b as f64 / 4.0 * (hi[1] - lo[1]),
                            ];
                            prop_assert!(!domain.contains(p), "{:?} in D", p);
                        }
                    }
                }
                Verdict::Unproved => {}
            }
        }
        prop_assert!((0.0..=1.0).contains(&proof.covered_fraction));
        prop_assert_eq!(proof.complete, proof.covered_fraction == 1.0);
        if let Domain::Box { .. } = domain {
            // Covered cells are disjoint and inside the union: their area bounds the truth.
            prop_assert!(proof.covered_fraction <= covered_area / domain.area() + 1e-12);
        }
        let truth = sampled_fraction(&domain, &ellipses, 200);
        prop_assert!(proof.covered_fraction <= truth + 0.02,
            "fraction {} > sampled {}", proof.covered_fraction, truth);
        match suggest_next(&domain, &ellipses, &proof) {
            None => prop_assert!(proof.complete),
            Some(s) => {
                prop_assert!(!proof.complete);
                prop_assert!(domain.contains(s), "suggestion {:?} outside D", s);
            }
        }
    }

    #[test]
    fn greedy_proofs_are_exactly_valid(
        domain in arb_domain(),
        ellipses in prop::collection::vec(arb_ellipse(), 1..30),
    ) {
        let settings = CoverSettings { max_depth: 7, max_cells: 200_000 };
        let sel = greedy_cover(&domain, &ellipses, &settings).unwrap();
        let chosen: Vec<Ellipse> = sel.chosen.iter().map(|&i| ellipses[i].clone()).collect();
        exact_check(&domain, &chosen, &sel.proof);
        // Greedy over a subset never beats proving with all candidates by much... but proving
        // with all candidates is complete whenever greedy is.
        if sel.proof.complete {
            prop_assert!(prove_cover(&domain, &ellipses, &settings).unwrap().complete);
        }
    }

    #[test]
    fn never_panics_on_odd_numbers(
        c in prop::array::uniform2(prop_oneof![any::<f64>(), -2.0f64..2.0]),
        m in prop::array::uniform4(prop_oneof![any::<f64>(), -3.0f64..3.0]),
        lo in prop::array::uniform2(prop_oneof![any::<f64>(), -2.0f64..2.0]),
        w in prop::array::uniform2(prop_oneof![any::<f64>(), 0.0f64..2.0]),
    ) {
        let e = Ellipse { center: c, m: [[m[0], m[1]], [m[2], m[3]]] };
        let domain = Domain::Box { lower: lo, upper: [lo[0] + w[0], lo[1] + w[1]] };
        let settings = CoverSettings { max_depth: 6, max_cells: 10_000 };
        if let Ok(p) = prove_cover(&domain, std::slice::from_ref(&e), &settings) {
            exact_check(&domain, std::slice::from_ref(&e), &p);
            let _ = suggest_next(&domain, std::slice::from_ref(&e), &p);
        }
        let _ = greedy_cover(&domain, std::slice::from_ref(&e), &settings);
        let disk = Domain::Disk { center: lo, radius: w[0] };
        let _ = prove_cover(&disk, &[e], &settings);
    }

    #[test]
    fn margin_test_is_exactly_sound_near_the_boundary(
        e in arb_ellipse(),
        p in prop::array::uniform2(-3.0f64..3.0),
        delta in 0.0f64..3e-9,
        asym in prop_oneof![Just(0.0), -1e-10f64..1e-10],
    ) {
        let v = e.value(p);
        prop_assume!(v > 1e-6 && v.is_finite());
        // Scale M so that p sits just inside (or on) the boundary, and perturb the symmetry.
        let k = (1.0 - delta) / v;
        let mut e = Ellipse { center: e.center, m: e.m.map(|r| r.map(|x| x * k)) };
        e.m[0][1] *= 1.0 + asym;
        let one = num_rational::BigRational::from_integer(1.into());
        if e.contains(p) {
            prop_assert!(exact_value(&e, p) < one);
            // Also when the checker reads the off-diagonal as 2 M[0][1] or 2 M[1][0].
            let a = q(p[0]) - q(e.center[0]);
            let b = q(p[1]) - q(e.center[1]);
            let diag = &a * &a * q(e.m[0][0]) + &b * &b * q(e.m[1][1]);
            let two = q(2.0);
            for off in [e.m[0][1], e.m[1][0]] {
                prop_assert!(&diag + &a * &b * &two * q(off) < one);
            }
        }
        if delta > 2e-9 && asym == 0.0 {
            // Not needlessly strict for a well-conditioned M.
            let [[m00, m01], [_, m11]] = e.m;
            if m01 * m01 < 0.25 * m00 * m11 {
                prop_assert!(e.contains(p), "value {} rejected", e.value(p));
            }
        }
    }
}
