//! Cover proofs on hand-made cases (DESIGN.md §2.2), each re-checked exactly.

use std::time::Instant;

use crate::common::{assert_disjoint, ellipse, exact_check, sampled_fraction};
use playsafe_coverage::{
    prove_cover, suggest_next, CoverProof, CoverSettings, CoverageError, Domain, Ellipse, Verdict,
    VERTEX_MARGIN,
};

fn unit_box() -> Domain {
    Domain::Box {
        lower: [0.0, 0.0],
        upper: [1.0, 1.0],
    }
}

fn settings(max_depth: u32) -> CoverSettings {
    CoverSettings {
        max_depth,
        ..CoverSettings::default()
    }
}

#[test]
fn one_big_disk_covers_a_box() {
    let domain = Domain::Box {
        lower: [-0.5, -0.25],
        upper: [0.5, 0.75],
    };
    let e = vec![Ellipse::disk([0.0, 0.25], 0.75)];
    let proof = prove_cover(&domain, &e, &settings(12)).unwrap();
    assert!(proof.complete);
    assert_eq!(proof.covered_fraction, 1.0);
    assert_eq!(proof.unproved_area, 0.0);
    // Ellipses are convex: one that covers the box contains its 4 corners, so the root cell is
    // proved at once.
    assert_eq!(proof.cells.len(), 1);
    let mut area = 0.0;
    for (cell, v) in &proof.cells {
        let Verdict::Covered(i) = v else {
            panic!("cell {cell:?} is {v:?}");
        };
        for p in cell.vertices() {
            assert!(e[*i].value(p) <= 1.0 - VERTEX_MARGIN, "{p:?}");
            assert!(e[*i].value(p) <= 1.0);
            assert!(e[*i].contains(p));
        }
        area += cell.area();
    }
    // A dyadic box: every cell area and partial sum is exact.
    assert_eq!(area, 1.0);
    assert_disjoint(&proof);
    exact_check(&domain, &e, &proof);
}

#[test]
fn uncovered_corner_is_found_and_suggested() {
    let domain = unit_box();
    // Corner (1, 1) is 0.778 from the centre, the other corners at most 0.711.
    let e = vec![Ellipse::disk([0.45, 0.45], 0.76)];
    let proof = prove_cover(&domain, &e, &settings(12)).unwrap();
    assert!(!proof.complete);
    assert!(proof.covered_fraction < 1.0 && proof.covered_fraction > 0.99);
    let unproved: Vec<_> = proof.unproved().collect();
    assert!(!unproved.is_empty());
    assert!(
        unproved.iter().any(|c| c.upper == [1.0, 1.0]),
        "corner cell"
    );
    for c in &unproved {
        assert!(
            c.lower[0] > 0.95 && c.lower[1] > 0.95,
            "far from the corner: {c:?}"
        );
    }
    exact_check(&domain, &e, &proof);
    assert_disjoint(&proof);
    let s = suggest_next(&domain, &e, &proof).unwrap();
    assert!(domain.contains(s));
    assert!(e[0].value(s) > 1.0, "suggestion {s:?} is covered");
    let d = ((1.0 - s[0]).powi(2) + (1.0 - s[1]).powi(2)).sqrt();
    assert!(d < 0.03, "suggestion {s:?} is {d} from the corner");
    // The fraction is a lower bound of the sampled truth.
    assert!(proof.covered_fraction <= sampled_fraction(&domain, &e, 400) + 1e-4);
}

#[test]
fn two_ellipses_together_but_not_alone() {
    let domain = unit_box();
    let e = vec![
        ellipse([0.25, 0.5], 0.45, 0.75, 0.0),
        ellipse([0.75, 0.5], 0.45, 0.75, 0.0),
    ];
    for single in [&e[..1], &e[1..]] {
        let p = prove_cover(&domain, single, &settings(8)).unwrap();
        assert!(!p.complete);
    }
    let proof = prove_cover(&domain, &e, &settings(12)).unwrap();
    assert!(proof.complete);
    let used: std::collections::BTreeSet<_> = proof.cells.iter().map(|c| c.1).collect();
    assert_eq!(used.len(), 2, "{used:?}");
    exact_check(&domain, &e, &proof);
    assert_disjoint(&proof);
}

#[test]
fn disk_domain_with_outside_cells() {
    let domain = Domain::Disk {
        center: [0.1, -0.2],
        radius: 0.3,
    };
    let e = vec![ellipse([0.1, -0.2], 0.33, 0.315, 0.4)];
    let proof = prove_cover(&domain, &e, &settings(12)).unwrap();
    assert!(proof.complete, "{} unproved", proof.unproved().count());
    let outside: Vec<_> = proof
        .cells
        .iter()
        .filter(|c| c.1 == Verdict::Outside)
        .map(|c| c.0)
        .collect();
    assert!(!outside.is_empty());
    for c in &outside {
        // Closest point of the cell to the centre, in f64 and well away from the disk.
        let px = 0.1f64.clamp(c.lower[0], c.upper[0]);
        let py = (-0.2f64).clamp(c.lower[1], c.upper[1]);
        assert!(((px - 0.1).powi(2) + (py + 0.2).powi(2)).sqrt() > 0.3);
    }
    exact_check(&domain, &e, &proof);
    assert_disjoint(&proof);
    assert!(suggest_next(&domain, &e, &proof).is_none());
}

#[test]
fn disk_domain_too_big_for_the_ellipse() {
    let domain = Domain::Disk {
        center: [0.0, 0.0],
        radius: 1.0,
    };
    let e = vec![ellipse([0.0, 0.0], 1.2, 0.9, 0.0)];
    let proof = prove_cover(&domain, &e, &settings(10)).unwrap();
    assert!(!proof.complete);
    exact_check(&domain, &e, &proof);
    let s = suggest_next(&domain, &e, &proof).unwrap();
    assert!(domain.contains(s) && e[0].value(s) > 1.0, "{s:?}");
    // Uncovered: the caps near (0, ±1).
    assert!(s[1].abs() > 0.9, "{s:?}");
    let truth = sampled_fraction(&domain, &e, 400);
    assert!(proof.covered_fraction <= truth + 1e-3);
    assert!(proof.covered_fraction > truth - 0.05);
}

#[test]
fn non_dyadic_box_tiles_exactly() {
    let domain = Domain::Box {
        lower: [-0.1, 0.3],
        upper: [0.7, 0.31],
    };
    let e = vec![ellipse([0.3, 0.305], 0.5, 0.05, 0.01)];
    let proof = prove_cover(&domain, &e, &settings(12)).unwrap();
    exact_check(&domain, &e, &proof);
    assert_disjoint(&proof);
}

#[test]
fn nothing_covers_anything() {
    let domain = unit_box();
    let proof = prove_cover(&domain, &[], &settings(12)).unwrap();
    assert!(!proof.complete);
    assert_eq!(proof.cells.len(), 1);
    assert_eq!(proof.covered_fraction, 0.0);
    let s = suggest_next(&domain, &[], &proof).unwrap();
    assert!(
        (s[0] - 0.5).abs() < 0.01 && (s[1] - 0.5).abs() < 0.01,
        "{s:?}"
    );
}

#[test]
fn bad_inputs_are_named() {
    let good = Ellipse::disk([0.0, 0.0], 1.0);
    let mut nan = good.clone();
    nan.center[1] = f64::NAN;
    let err = prove_cover(&unit_box(), &[good.clone(), nan], &settings(4)).unwrap_err();
    assert!(
        matches!(err, CoverageError::NonFinite { index: 1, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("center[1]"), "{err}");

    let npd = Ellipse {
        center: [0.0, 0.0],
        m: [[1.0, 2.0], [2.0, 1.0]],
    };
    let err = prove_cover(&unit_box(), &[npd], &settings(4)).unwrap_err();
    assert!(
        matches!(err, CoverageError::NotPositiveDefinite { index: 0, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("det"), "{err}");
    let neg = Ellipse {
        center: [0.0, 0.0],
        m: [[-1.0, 0.0], [0.0, 1.0]],
    };
    let err = prove_cover(&unit_box(), &[good.clone(), neg], &settings(4)).unwrap_err();
    assert!(err.to_string().contains("ellipse 1") && err.to_string().contains("M[0][0]"));
    let asym = Ellipse {
        center: [0.0, 0.0],
        m: [[1.0, 0.1], [0.0, 1.0]],
    };
    let err = prove_cover(&unit_box(), &[asym], &settings(4)).unwrap_err();
    assert!(matches!(err, CoverageError::NotSymmetric { .. }), "{err}");
    let inf = Ellipse {
        center: [0.0, 0.0],
        m: [[f64::INFINITY, 0.0], [0.0, 1.0]],
    };
    assert!(prove_cover(&unit_box(), &[inf], &settings(4)).is_err());

    let flat = Domain::Box {
        lower: [0.0, 0.0],
        upper: [1.0, 0.0],
    };
    let err = prove_cover(&flat, std::slice::from_ref(&good), &settings(4)).unwrap_err();
    assert!(matches!(err, CoverageError::DegenerateDomain { .. }));
    assert!(
        err.to_string().contains("no width in coordinate 1"),
        "{err}"
    );
    let inverted = Domain::Box {
        lower: [1.0, 0.0],
        upper: [0.0, 1.0],
    };
    assert!(prove_cover(&inverted, std::slice::from_ref(&good), &settings(4)).is_err());
    for radius in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let disk = Domain::Disk {
            center: [0.0, 0.0],
            radius,
        };
        let err = prove_cover(&disk, std::slice::from_ref(&good), &settings(4)).unwrap_err();
        assert!(
            matches!(err, CoverageError::DegenerateDomain { .. }),
            "{err}"
        );
    }
    let nan_box = Domain::Box {
        lower: [f64::NAN, 0.0],
        upper: [1.0, 1.0],
    };
    assert!(prove_cover(&nan_box, std::slice::from_ref(&good), &settings(4)).is_err());
}

#[test]
fn cell_cap_is_an_error() {
    let e = vec![Ellipse::disk([0.45, 0.45], 0.76)];
    let s = CoverSettings {
        max_depth: 12,
        max_cells: 100,
    };
    let err = prove_cover(&unit_box(), &e, &s).unwrap_err();
    assert_eq!(err, CoverageError::CellCapExceeded { cap: 100 });
}

#[test]
fn extreme_but_valid_inputs_do_not_panic() {
    let domain = Domain::Box {
        lower: [1e10, -1e-10],
        upper: [1e10 + 1e3, 1e-10],
    };
    let e = vec![ellipse([1e10 + 500.0, 0.0], 600.0, 1e-9, 0.0)];
    let proof = prove_cover(&domain, &e, &settings(12)).unwrap();
    assert!(proof.complete);
    exact_check(&domain, &e, &proof);
    let huge = Domain::Box {
        lower: [-1e300, -1e300],
        upper: [1e300, 1e300],
    };
    let proof = prove_cover(&huge, &e, &settings(12)).unwrap();
    assert!(!proof.complete);
    // Splitting stops where f64 cannot halve a cell any more.
    let thin = Domain::Box {
        lower: [1.0, 0.0],
        upper: [1.0 + 8.0 * f64::EPSILON, 1.0],
    };
    let edge = vec![Ellipse::disk([1.0, 2.0], 1.5)];
    let proof = prove_cover(&thin, &edge, &settings(2000)).unwrap();
    assert!(
        proof.cells.iter().all(|c| c.0.depth <= 4),
        "{}",
        proof.cells.len()
    );
    exact_check(&thin, &edge, &proof);
    let tiny = Domain::Box {
        lower: [0.0, 0.0],
        upper: [1e-300, 1e-300],
    };
    let proof = prove_cover(&tiny, &[Ellipse::disk([0.0, 0.0], 1.0)], &settings(2000)).unwrap();
    assert!(proof.complete);
    // A needle ellipse, nearly singular.
    let needle = ellipse([0.5, 0.5], 10.0, 1e-6, 0.3);
    let proof = prove_cover(&unit_box(), std::slice::from_ref(&needle), &settings(9)).unwrap();
    exact_check(&unit_box(), &[needle], &proof);
    // Ellipses that barely touch the box edges.
    let tight = Ellipse::disk([0.5, 0.5], 0.5f64.hypot(0.5));
    let proof = prove_cover(&unit_box(), std::slice::from_ref(&tight), &settings(12)).unwrap();
    exact_check(&unit_box(), &[tight], &proof);
    assert!(
        !proof.complete,
        "the corners are on the boundary: need the margin"
    );
}

/// Ten ellipses covering a box: 5 columns × 2 rows, slightly rotated.
pub fn ten_ellipses() -> (Domain, Vec<Ellipse>) {
    let mut e = Vec::new();
    for i in 0..5 {
        for j in 0..2 {
            let c = [0.1 + 0.2 * i as f64, 0.25 + 0.5 * j as f64];
            let angle = 0.02 * (i as f64 - 2.0) + 0.01 * j as f64;
            e.push(ellipse(c, 0.1 * 1.5, 0.25 * 1.5, angle));
        }
    }
    (unit_box(), e)
}

#[test]
fn timing_ten_ellipse_cover() {
    let (domain, e) = ten_ellipses();
    let s = CoverSettings::default();
    let start = Instant::now();
    let proof = prove_cover(&domain, &e, &s).unwrap();
    let t = start.elapsed();
    assert!(proof.complete);
    eprintln!(
        "TIMING prove_cover, 10 ellipses, unit box, max_depth {}: {:.2} ms, {} cells",
        s.max_depth,
        t.as_secs_f64() * 1e3,
        proof.cells.len()
    );
    exact_check(&domain, &e, &proof);
    assert_disjoint(&proof);
}

#[test]
fn proof_round_trips_through_json_bit_exactly() {
    let (domain, e) = ten_ellipses();
    let proof = prove_cover(&domain, &e, &settings(8)).unwrap();
    let text = serde_json::to_string(&proof).unwrap();
    let back: CoverProof = serde_json::from_str(&text).unwrap();
    assert_eq!(back, proof);
    let e_back: Vec<Ellipse> = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
    assert_eq!(e_back, e);
    exact_check(&domain, &e_back, &back);
}
