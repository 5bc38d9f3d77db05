//! Tests of the global stage (see the parent module).

use super::*;
use playsafe_plants::Scenario;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

/// `datasets/` of the workspace (falls back to the absolute path for out-of-tree builds).
fn datasets() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    if here.is_dir() {
        here
    } else {
        PathBuf::from("/work/main/datasets")
    }
}

fn scenario(name: &str) -> Scenario {
    Scenario::resolve(name, &datasets()).expect("scenario loads")
}

fn boxed(lo: Point, hi: Point) -> Region {
    Region::Polygon(ConvexPolygon::from_box(lo, hi))
}

fn with_clearance(clearance: f64) -> GlobalSettings {
    GlobalSettings {
        clearance,
        ..GlobalSettings::default()
    }
}

const O: Point = [0.0, 0.0];

/// Smallest distance to Unsafe (via `Region::distance`) at points `step` apart on the polyline.
fn dense_min(sets: &[Region], pts: &[Point], step: f64) -> f64 {
    let mut m = f64::INFINITY;
    for w in pts.windows(2) {
        let k = (dist(w[0], w[1]) / step).ceil().max(1.0) as usize;
        for j in 0..=k {
            let t = j as f64 / k as f64;
            let q = [
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ];
            m = sets.iter().map(|r| r.distance(q)).fold(m, f64::min);
        }
    }
    m
}

/// The `y` values where the polyline crosses the vertical line at `x`.
fn crossings(pts: &[Point], x: f64) -> Vec<f64> {
    pts.windows(2)
        .filter(|w| (w[0][0] - x) * (w[1][0] - x) <= 0.0 && w[0][0] != w[1][0])
        .map(|w| w[0][1] + (x - w[0][0]) / (w[1][0] - w[0][0]) * (w[1][1] - w[0][1]))
        .collect()
}

/// Starts at `start`, ends in `goal`, keeps `need` (densely sampled), reports honestly.
fn check_path(sets: &[Region], goal: &Region, start: Point, p: &GlobalPath, need: f64) {
    assert_eq!(p.points.first(), Some(&start));
    assert!(p.points.last().is_some_and(|&e| goal.contains(e)), "{p:?}");
    assert!(p.min_clearance >= need, "{p:?}");
    let dense = dense_min(sets, &p.points, 1e-3);
    assert!(dense >= need - 1e-12, "dense clearance {dense} < {need}");
    if dense.is_finite() {
        // The exact minimum lies below the sampled one, by at most half the sample step.
        assert!(p.min_clearance <= dense + 1e-12 && dense - p.min_clearance <= 5e-4);
    } else {
        assert_eq!(p.min_clearance, f64::INFINITY);
    }
    let len: f64 = p.points.windows(2).map(|w| dist(w[0], w[1])).sum();
    assert!((len - p.length).abs() < 1e-12);
}

#[test]
fn maze_is_solved_through_both_passages() {
    let sc = scenario("rigid-object-maze");
    let s = GlobalSettings::default();
    let t0 = std::time::Instant::now();
    let p = find_path(&sc.unsafe_sets, &sc.goal, O, &s).expect("maze path");
    eprintln!(
        "maze: {:?}, {} waypoints, length {:.3}, min clearance {:.4}: {:?}",
        t0.elapsed(),
        p.points.len(),
        p.length,
        p.min_clearance,
        p.points
    );
    check_path(&sc.unsafe_sets, &sc.goal, O, &p, s.clearance);
    assert_eq!(p.points.last(), Some(&[2.05, 2.0]));
    let first = crossings(&p.points, 0.675);
    let second = crossings(&p.points, 1.425);
    assert!(first.iter().any(|&y| y > 1.2 && y < 1.45), "{first:?}");
    assert!(second.iter().any(|&y| y > 0.15 && y < 0.40), "{second:?}");
    for w in p.points.windows(2) {
        for r in &sc.unsafe_sets {
            assert!(dense_min(std::slice::from_ref(r), w, 1e-3) >= s.clearance - 1e-12);
        }
    }
    let again = find_path(&sc.unsafe_sets, &sc.goal, O, &s).unwrap();
    assert_eq!(p, again, "deterministic");
}

#[test]
fn rigid_object_path_is_nearly_straight() {
    let sc = scenario("rigid-object");
    let s = GlobalSettings::default();
    let p = find_path(&sc.unsafe_sets, &sc.goal, O, &s).unwrap();
    check_path(&sc.unsafe_sets, &sc.goal, O, &p, s.clearance);
    assert!(p.length < 2.2, "{p:?}");
    // From behind the disk the path has to bend around it.
    let p = find_path(&sc.unsafe_sets, &sc.goal, [0.7, 1.6], &s).unwrap();
    check_path(&sc.unsafe_sets, &sc.goal, [0.7, 1.6], &p, s.clearance);
    assert!(p.points.len() >= 3 && p.length < 2.7, "{p:?}");
}

/// Four boxes closing the square annulus between half-widths `a` and `b` around `c`.
fn ring(c: Point, a: f64, b: f64) -> Vec<Region> {
    vec![
        boxed([c[0] - b, c[1] - b], [c[0] + b, c[1] - a]),
        boxed([c[0] - b, c[1] + a], [c[0] + b, c[1] + b]),
        boxed([c[0] - b, c[1] - a], [c[0] - a, c[1] + a]),
        boxed([c[0] + a, c[1] - a], [c[0] + b, c[1] + a]),
    ]
}

#[test]
fn walled_off_goal_has_no_path() {
    let sc = scenario("rigid-object");
    let mut sets = sc.unsafe_sets.clone();
    sets.extend(ring([2.0, 0.0], 0.15, 0.2));
    let e = find_path(&sets, &sc.goal, O, &GlobalSettings::default()).unwrap_err();
    assert!(
        matches!(
            e,
            GlobalError::NoPath {
                goal: [2.0, 0.0],
                ..
            }
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("no collision-free path from (0, 0) to the goal at (2, 0)"),
        "{msg}"
    );
    assert!(
        msg.contains("keeping 0.06 m") && msg.contains("narrower than 0.12 m"),
        "{msg}"
    );
    // Where the start's free region ends: outside the ring, next to two of its boxes (the
    // ring is sets 2–5 of the file, after the scenario's disk).
    let GlobalError::NoPath {
        nearest,
        gap,
        blocking,
        ..
    } = &e
    else {
        unreachable!()
    };
    assert!(*gap > 0.2 && *gap < 0.4, "{gap} at {nearest:?}");
    assert!(blocking.iter().all(|&j| j >= 1), "{blocking:?}");
    assert!(
        msg.contains("comes no closer than") && msg.contains("Unsafe sets "),
        "{msg}"
    );
    // The maze goal sits in a corner: two boxes close it off.
    let sc = scenario("rigid-object-maze");
    let mut sets = sc.unsafe_sets.clone();
    sets.push(boxed([1.7, 1.6], [2.45, 1.7]));
    sets.push(boxed([1.7, 1.6], [1.8, 2.45]));
    let e = find_path(&sets, &sc.goal, O, &GlobalSettings::default()).unwrap_err();
    assert!(matches!(e, GlobalError::NoPath { .. }), "{e:?}");
}

#[test]
fn too_much_clearance_for_the_passages() {
    let sc = scenario("rigid-object-maze");
    let e = find_path(&sc.unsafe_sets, &sc.goal, O, &with_clearance(0.2)).unwrap_err();
    assert!(
        matches!(e, GlobalError::NoPath { clearance: 0.2, .. }),
        "{e:?}"
    );
    // The narrowest gap is the 0.2 m beside the middle pillar: 0.11 is too much; 0.085
    // passes (the cell centres nearest the middle of that gap have clearance 0.09).
    let e = find_path(&sc.unsafe_sets, &sc.goal, O, &with_clearance(0.11)).unwrap_err();
    assert!(matches!(e, GlobalError::NoPath { .. }), "{e:?}");
    let p = find_path(&sc.unsafe_sets, &sc.goal, O, &with_clearance(0.085)).unwrap();
    check_path(&sc.unsafe_sets, &sc.goal, O, &p, 0.085);
}

#[test]
fn goal_centre_out_of_reach_ends_elsewhere_in_goal() {
    let goal = Region::Disk {
        center: [2.0, 0.0],
        radius: 0.6,
    };
    let s = GlobalSettings::default();
    // The centre is free but in a closed pocket: end in the reachable part of Goal.
    let sets = ring([2.0, 0.0], 0.15, 0.25);
    let p = find_path(&sets, &goal, O, &s).unwrap();
    check_path(&sets, &goal, O, &p, s.clearance);
    assert!(
        p.points.last().is_some_and(|&e| dist(e, [2.0, 0.0]) > 0.25),
        "{p:?}"
    );
    // The centre is inside Unsafe: aim at the best free cell of Goal.
    let sets = vec![Region::Disk {
        center: [2.0, 0.0],
        radius: 0.3,
    }];
    let p = find_path(&sets, &goal, O, &s).unwrap();
    check_path(&sets, &goal, O, &p, s.clearance);
}

#[test]
fn blocked_ends_and_bad_input() {
    let sc = scenario("rigid-object");
    let s = GlobalSettings::default();
    let e = find_path(&sc.unsafe_sets, &sc.goal, [1.0, 1.1], &s).unwrap_err();
    assert!(
        matches!(e, GlobalError::StartBlocked { distance: 0.0, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("inside"), "{e}");
    let e = find_path(&sc.unsafe_sets, &sc.goal, [1.0, 1.34], &s).unwrap_err();
    let GlobalError::StartBlocked { distance, .. } = e else {
        panic!("{e:?}")
    };
    assert!((distance - 0.04).abs() < 1e-9);
    let mut sets = sc.unsafe_sets.clone();
    sets.push(Region::Disk {
        center: [2.0, 0.0],
        radius: 0.15,
    });
    let e = find_path(&sets, &sc.goal, O, &s).unwrap_err();
    assert!(
        matches!(
            e,
            GlobalError::GoalBlocked {
                goal: [2.0, 0.0],
                ..
            }
        ),
        "{e:?}"
    );
    let mut bad = vec![with_clearance(f64::NAN), with_clearance(-0.1)];
    for r in [f64::NAN, 0.0, -0.1, f64::INFINITY] {
        bad.push(GlobalSettings {
            resolution: r,
            ..GlobalSettings::default()
        });
    }
    for b in &bad {
        let e = find_path(&sc.unsafe_sets, &sc.goal, O, b);
        assert!(matches!(e, Err(GlobalError::Settings(_))), "{b:?}: {e:?}");
    }
    let fine = GlobalSettings {
        resolution: 1e-4,
        ..GlobalSettings::default()
    };
    let msg = find_path(&sc.unsafe_sets, &sc.goal, O, &fine)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("cells") && msg.contains("4000000"), "{msg}");
    let nan_set = [Region::Disk {
        center: [f64::NAN, 1.0],
        radius: 0.3,
    }];
    let e = find_path(&nan_set, &sc.goal, O, &s);
    assert!(matches!(e, Err(GlobalError::InvalidInput(_))), "{e:?}");
    let e = find_path(&sc.unsafe_sets, &sc.goal, [f64::NAN, 0.0], &s);
    assert!(matches!(e, Err(GlobalError::InvalidInput(_))), "{e:?}");
}

#[test]
fn centres() {
    let tri = ConvexPolygon::from_vertices(&[[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]).unwrap();
    let c = region_center(&Region::Polygon(tri));
    assert!(
        (c[0] - 1.0).abs() < 1e-12 && (c[1] - 1.0).abs() < 1e-12,
        "{c:?}"
    );
    let b = region_center(&boxed([10.0, 20.0], [12.0, 21.0]));
    assert!(
        (b[0] - 11.0).abs() < 1e-12 && (b[1] - 20.5).abs() < 1e-12,
        "{b:?}"
    );
    assert_eq!(region_center(&boxed([0.0, 1.0], [2.0, 1.0])), [1.0, 1.0]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn returned_paths_keep_the_clearance(
        disks in prop::collection::vec((0.3..3.7f64, -1.5..1.5f64, 0.05..0.6f64), 0..12),
        need in 0.0..0.15f64,
    ) {
        let sets: Vec<Region> = disks
            .iter()
            .map(|&(x, y, r)| Region::Disk { center: [x, y], radius: r })
            .collect();
        let goal = Region::Disk { center: [4.0, 0.3], radius: 0.2 };
        let s = GlobalSettings { resolution: 0.04, clearance: need, ..Default::default() };
        if let Ok(p) = find_path(&sets, &goal, O, &s) {
            check_path(&sets, &goal, O, &p, need);
        }
    }

    #[test]
    fn segment_and_point_clearance_are_exact(
        a in (-2.0..2.0f64, -2.0..2.0f64),
        b in (-2.0..2.0f64, -2.0..2.0f64),
        lo in (-1.0..0.0f64, -1.0..0.0f64),
        size in (0.0..1.0f64, 0.0..1.0f64),
        r in 0.0..1.0f64,
    ) {
        let (a, b) = ([a.0, a.1], [b.0, b.1]);
        for set in [
            boxed([lo.0, lo.1], [lo.0 + size.0, lo.1 + size.1]),
            Region::Disk { center: [lo.0, lo.1], radius: r },
        ] {
            let sets = [set];
            prop_assert!((clearance(&sets, a) - sets[0].distance(a)).abs() < 1e-12);
            let exact = segment_clearance(&sets, a, b);
            let dense = dense_min(&sets, &[a, b], 1e-3);
            prop_assert!(exact <= dense + 1e-12 && dense <= exact + 5e-4, "{exact} {dense}");
        }
    }
}
