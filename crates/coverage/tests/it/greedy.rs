//! Greedy selection of covering trajectories (DESIGN.md §2.2).

use std::time::Instant;

use crate::common::{assert_disjoint, ellipse, exact_check, Rng};
use playsafe_coverage::{
    greedy_cover, prove_cover, suggest_next, CoverSettings, Domain, Ellipse, Verdict,
};

fn unit_box() -> Domain {
    Domain::Box {
        lower: [0.0, 0.0],
        upper: [1.0, 1.0],
    }
}

fn random_ellipse(rng: &mut Rng, lo: f64, hi: f64, amin: f64, amax: f64) -> Ellipse {
    let c = [rng.uniform(lo, hi), rng.uniform(lo, hi)];
    let a = rng.uniform(amin, amax);
    let b = rng.uniform(amin, amax);
    ellipse(c, a, b, rng.uniform(0.0, std::f64::consts::PI))
}

/// Three columns, each an ellipse through its column's corners inflated by 10%.
fn three_columns() -> Vec<Ellipse> {
    let k = 2f64.sqrt() * 1.1;
    (0..3)
        .map(|i| ellipse([(2 * i + 1) as f64 / 6.0, 0.5], k / 6.0, k * 0.5, 0.0))
        .collect()
}

/// The chosen ellipses, in the order of `chosen` (the proof's indices).
fn chosen(candidates: &[Ellipse], idx: &[usize]) -> Vec<Ellipse> {
    idx.iter().map(|&i| candidates[i].clone()).collect()
}

#[test]
fn known_three_among_fifty_random() {
    let domain = unit_box();
    let mut rng = Rng(7);
    let mut cands: Vec<Ellipse> = (0..47)
        .map(|_| random_ellipse(&mut rng, -0.2, 1.2, 0.05, 0.25))
        .collect();
    for (k, e) in three_columns().into_iter().enumerate() {
        cands.insert(10 + 15 * k, e);
    }
    assert_eq!(cands.len(), 50);
    assert!(
        prove_cover(&domain, &three_columns(), &CoverSettings::default())
            .unwrap()
            .complete
    );
    let sel = greedy_cover(&domain, &cands, &CoverSettings::default()).unwrap();
    assert!(sel.proof.complete, "chosen {:?}", sel.chosen);
    assert!(sel.chosen.len() <= 5, "chosen {:?}", sel.chosen);
    assert!(sel.candidates_considered <= 50 && sel.candidates_considered >= 3);
    let mut sorted = sel.chosen.clone();
    sorted.dedup();
    assert_eq!(sorted.len(), sel.chosen.len(), "no candidate twice");
    let e = chosen(&cands, &sel.chosen);
    // The proof's indices refer to the chosen list, and they really are inside.
    exact_check(&domain, &e, &sel.proof);
    assert_disjoint(&sel.proof);
    for (_, v) in &sel.proof.cells {
        if let Verdict::Covered(i) = v {
            assert!(*i < sel.chosen.len());
        }
    }
    assert!(suggest_next(&domain, &e, &sel.proof).is_none());
}

#[test]
fn hole_that_no_candidate_covers() {
    let domain = unit_box();
    // Four corner disks of radius 0.6 leave a star-shaped hole around (0.5, 0.5).
    let mut cands: Vec<Ellipse> = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
        .iter()
        .map(|&c| Ellipse::disk(c, 0.6))
        .collect();
    let mut rng = Rng(11);
    while cands.len() < 50 {
        let e = random_ellipse(&mut rng, -0.2, 1.2, 0.05, 0.2);
        // Keep only candidates that stay away from the hole (test with points of its disk).
        let near = (0..64).any(|k| {
            let t = k as f64 / 64.0 * std::f64::consts::TAU;
            [0.0, 0.1, 0.2].iter().any(|&r| {
                let p = [0.5 + r * t.cos(), 0.5 + r * t.sin()];
                e.value(p) <= 1.2
            })
        });
        if !near {
            cands.push(e);
        }
    }
    let sel = greedy_cover(&domain, &cands, &CoverSettings::default()).unwrap();
    assert!(!sel.proof.complete);
    assert!(sel.proof.covered_fraction < 1.0 && sel.proof.covered_fraction > 0.9);
    let e = chosen(&cands, &sel.chosen);
    exact_check(&domain, &e, &sel.proof);
    let s = suggest_next(&domain, &e, &sel.proof).unwrap();
    assert!(domain.contains(s));
    assert!(cands.iter().all(|c| c.value(s) > 1.0), "{s:?} is covered");
    let d = ((s[0] - 0.5).powi(2) + (s[1] - 0.5).powi(2)).sqrt();
    assert!(d < 0.05, "suggestion {s:?} is {d} from the hole's centre");
    // The uncovered part is only around the hole.
    for c in sel.proof.unproved() {
        let m = c.center();
        assert!(
            (m[0] - 0.5).abs() < 0.2 && (m[1] - 0.5).abs() < 0.2,
            "{c:?}"
        );
    }
}

#[test]
fn thin_overlaps_are_resolved_by_whole_cell_candidates() {
    // Two columns that overlap only in a sliver; a third candidate covers the sliver whole.
    let domain = unit_box();
    let k = 2f64.sqrt();
    let cands = vec![
        ellipse([0.25, 0.5], 0.25 * k * 1.0001, 0.5 * k * 1.0001, 0.0),
        ellipse([0.75, 0.5], 0.25 * k * 1.0001, 0.5 * k * 1.0001, 0.0),
        ellipse([0.5, 0.5], 0.1, 0.9, 0.0),
    ];
    let sel = greedy_cover(&domain, &cands, &CoverSettings::default()).unwrap();
    assert!(sel.proof.complete, "{:?}", sel.chosen);
    exact_check(&domain, &chosen(&cands, &sel.chosen), &sel.proof);
}

#[test]
fn disk_domain_greedy() {
    let domain = Domain::Disk {
        center: [0.0, 0.0],
        radius: 0.1,
    };
    let mut rng = Rng(3);
    let cands: Vec<Ellipse> = (0..200)
        .map(|_| random_ellipse(&mut rng, -0.12, 0.12, 0.03, 0.08))
        .collect();
    let sel = greedy_cover(&domain, &cands, &CoverSettings::default()).unwrap();
    let e = chosen(&cands, &sel.chosen);
    exact_check(&domain, &e, &sel.proof);
    assert!(
        sel.proof.covered_fraction > 0.5,
        "{}",
        sel.proof.covered_fraction
    );
    if !sel.proof.complete {
        let s = suggest_next(&domain, &e, &sel.proof).unwrap();
        assert!(domain.contains(s));
    }
}

#[test]
fn no_candidates_at_all() {
    let sel = greedy_cover(&unit_box(), &[], &CoverSettings::default()).unwrap();
    assert!(sel.chosen.is_empty() && !sel.proof.complete);
    assert_eq!(sel.proof.covered_fraction, 0.0);
    let far = vec![Ellipse::disk([10.0, 10.0], 1.0)];
    let sel = greedy_cover(&unit_box(), &far, &CoverSettings::default()).unwrap();
    assert!(sel.chosen.is_empty());
    assert_eq!(sel.candidates_considered, 0);
}

#[test]
fn invalid_candidate_is_named() {
    let mut cands = three_columns();
    cands[2].m[1][1] = -1.0;
    let err = greedy_cover(&unit_box(), &cands, &CoverSettings::default()).unwrap_err();
    assert!(err.to_string().contains("ellipse 2"), "{err}");
}

#[test]
fn timing_greedy_from_1000_candidates() {
    let domain = Domain::Box {
        lower: [-0.5, -0.5],
        upper: [0.5, 0.5],
    };
    let mut rng = Rng(2024);
    let cands: Vec<Ellipse> = (0..1000)
        .map(|_| random_ellipse(&mut rng, -0.6, 0.6, 0.04, 0.15))
        .collect();
    let settings = CoverSettings::default();
    let start = Instant::now();
    let sel = greedy_cover(&domain, &cands, &settings).unwrap();
    let t = start.elapsed();
    eprintln!(
        "TIMING greedy_cover, 1000 candidates, box: {:.1} ms; chose {}, complete {}, \
         covered fraction {:.6}, {} cells",
        t.as_secs_f64() * 1e3,
        sel.chosen.len(),
        sel.proof.complete,
        sel.proof.covered_fraction,
        sel.proof.cells.len()
    );
    let e = chosen(&cands, &sel.chosen);
    exact_check(&domain, &e, &sel.proof);
    assert!(sel.proof.covered_fraction > 0.9);
    assert!(sel.chosen.len() < 400);
}

#[test]
#[ignore = "stress timing; run with --ignored --nocapture"]
fn stress_thousands_of_small_candidates() {
    let domain = Domain::Box {
        lower: [-0.5, -0.5],
        upper: [0.5, 0.5],
    };
    for (n, amin, amax, hole) in [
        (5000, 0.02, 0.06, false),
        (5000, 0.02, 0.06, true),
        (3000, 0.01, 0.3, false),
    ] {
        let mut rng = Rng(99);
        let mut cands = Vec::new();
        while cands.len() < n {
            let e = random_ellipse(&mut rng, -0.55, 0.55, amin, amax);
            if hole && e.value([0.1, 0.1]) <= 4.0 {
                continue;
            }
            cands.push(e);
        }
        let start = Instant::now();
        let sel = greedy_cover(&domain, &cands, &CoverSettings::default()).unwrap();
        let t = start.elapsed();
        let e = chosen(&cands, &sel.chosen);
        let start = Instant::now();
        let s = suggest_next(&domain, &e, &sel.proof);
        let ts = start.elapsed();
        eprintln!(
            "STRESS {n} candidates (semi-axes {amin}..{amax}, hole {hole}): greedy {:.0} ms, \
             chose {}, complete {}, fraction {:.6}, {} cells; suggest {:.1} ms -> {s:?}",
            t.as_secs_f64() * 1e3,
            sel.chosen.len(),
            sel.proof.complete,
            sel.proof.covered_fraction,
            sel.proof.cells.len(),
            ts.as_secs_f64() * 1e3,
        );
        let start = Instant::now();
        let all = prove_cover(&domain, &cands, &CoverSettings::default()).unwrap();
        eprintln!(
            "STRESS prove with all {n}: {:.0} ms, {} cells, complete {}",
            start.elapsed().as_secs_f64() * 1e3,
            all.cells.len(),
            all.complete
        );
    }
}
