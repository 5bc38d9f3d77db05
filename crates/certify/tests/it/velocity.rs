//! An Init in p ≥ 3 dimensions (DESIGN.md §2 "Init in p dimensions", §2.2 "Covers in p
//! dimensions"): the shipped `point-mass-velocity` (a 4-D box over start positions and
//! velocities) is certified, needs many trajectories (at least 10, by points of Init no
//! candidate shares), every start of Init is inside its
//! serving tube (tested directly, not through the proof), the controller serves 4-D starts and
//! flies them safely, shards merge to the same certificate, too few trajectories leave an
//! honest partial cover, and a 4-D disk is refused with the rule.

use std::time::Instant;

use playsafe_certify::{
    certify, finalize, merge, read_partial, survey, write_partial, Certificate, CertifyOptions,
    Controller, PartialCertificate, Shard,
};
use playsafe_plants::{InitDomain, Scenario};

use crate::common::{closed_loop, planner_file, scenario, start_ratio};

const NAME: &str = "point-mass-velocity";

/// The certificate of the shipped data (made once for the tests of this file).
fn shipped() -> (Scenario, Certificate) {
    static CERT: std::sync::OnceLock<Certificate> = std::sync::OnceLock::new();
    let s = scenario(NAME);
    let c = CERT.get_or_init(|| {
        let r = certify(&s, &[planner_file(NAME)], &CertifyOptions::default()).unwrap();
        assert!(r.proof.complete(), "{}", r.proof.covered_fraction());
        r.certificate
    });
    (s, c.clone())
}

#[test]
fn every_start_of_the_four_dimensional_init_is_inside_its_serving_tube() {
    let (s, c) = shipped();
    let InitDomain::Box { lower, upper } = &s.init.domain else {
        panic!("a box")
    };
    assert_eq!(s.init.dim(), 4);
    // Many trajectories: a tube's ellipsoid is narrow in the velocity directions.
    assert!(c.trajectories.len() >= 10, "{}", c.trajectories.len());
    assert!(c
        .trajectories
        .iter()
        .all(|t| t.ellipse.center.len() == 4 && t.ellipse.m.len() == 4));
    assert!(c
        .coverage
        .cells
        .iter()
        .all(|c| c.lower.len() == 4 && c.verdict == "covered" && c.rho.is_none()));
    let mut seed = 23u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut worst: f64 = 0.0;
    for k in 0..4000 {
        let d: Vec<f64> = (0..4)
            .map(|i| {
                if k < 16 {
                    [lower[i], upper[i]][k >> i & 1]
                } else {
                    lower[i] + (upper[i] - lower[i]) * next()
                }
            })
            .collect();
        worst = worst.max(start_ratio(&s, &c, &d));
    }
    eprintln!("{NAME}: the tightest of 4000 starts is at {worst:.4} r_0 of its tube");
    assert!(worst <= 1.0 + 1e-9, "a start at {worst} r_0");
    assert!(worst > 0.7, "the cover is not trivially loose: {worst}");
}

#[test]
fn the_controller_serves_four_dimensional_starts_and_flies_them_safely() {
    let (s, c) = shipped();
    for d in [
        [0.2, -0.2, 0.75, 0.0],
        [-0.2, 0.2, -0.75, 1.5],
        [0.05, 0.1, -0.3, 1.2],
    ] {
        let x0 = s.init.state(&d);
        let ctl = Controller::from_certificate(&c, &s, &x0).unwrap();
        assert_eq!(ctl.offset(), &d[..]);
        closed_loop(&s, &c, &d);
    }
    // A start velocity outside the box: not in Init.
    let x0 = s.init.state(&[0.0, 0.0, 0.0, 1.51]);
    assert!(Controller::from_certificate(&c, &s, &x0).is_err());
}

#[test]
fn four_dimensional_shards_merge_to_the_unsharded_certificate() {
    let s = scenario(NAME);
    let opts = CertifyOptions::default();
    let files = [planner_file(NAME)];
    let whole = certify(&s, &files, &opts).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let n = 2;
    let partials: Vec<PartialCertificate> = (0..n)
        .map(|i| {
            let part = survey(
                &s,
                &files,
                &opts,
                Some(Shard { index: i, count: n }),
                &|| {},
            )
            .unwrap();
            let path = dir.path().join(format!("{i}.json"));
            write_partial(&PartialCertificate::new(&s, &opts, part).unwrap(), &path).unwrap();
            read_partial(&path).unwrap()
        })
        .collect();
    assert!(partials[0]
        .survey
        .tubes
        .iter()
        .all(|t| t.ellipsoid.is_some()));
    let names: Vec<String> = (0..n).map(|i| format!("{i}.json")).collect();
    let merged = merge(&s, &opts, &partials, &names).unwrap();
    let r = finalize(&s, &merged, &opts, Instant::now()).unwrap();
    assert_eq!(
        serde_json::to_string(&r.certificate).unwrap(),
        serde_json::to_string(&whole.certificate).unwrap()
    );
}

#[test]
fn too_few_trajectories_leave_an_honest_partial_four_dimensional_cover() {
    let s = scenario(NAME);
    let all = playsafe_dataset::read_file(planner_file(NAME)).unwrap();
    // The starts at rest in the XY centre... of the velocity box's middle layer: 3 × 3 starts
    // with X = Y = 0, all start velocities of the grid.
    let centre: Vec<_> = all
        .episodes
        .into_iter()
        .filter(|e| {
            let x = &e.samples[0].x;
            x[0] == 0.0 && x[2] == 0.0
        })
        .collect();
    assert!(centre.len() >= 3, "{}", centre.len());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("centre.mcap");
    let mut w = playsafe_dataset::DatasetWriter::create_new(&path, &all.meta).unwrap();
    for e in &centre {
        w.write_episode(e).unwrap();
    }
    w.finish().unwrap();
    let r = certify(&s, &[path], &CertifyOptions::default()).unwrap();
    let f = r.proof.covered_fraction();
    assert!(!r.proof.complete() && 0.0 < f && f < 1.0, "{f}");
    assert_eq!(r.certificate.coverage.covered_fraction, f);
    // The suggestion (DESIGN.md §2.2 "Suggestions in p dimensions"): a 4-D start inside
    // Init, in an unproved cell.
    let d = r.suggestion.clone().unwrap();
    assert!(d.len() == 4 && s.init.contains(&d), "{d:?}");
    let playsafe_certify::Cover::Boxes(proof) = &r.proof else {
        panic!("not a box proof")
    };
    assert!(proof
        .cells
        .iter()
        .any(|(c, v)| *v == playsafe_coverage::Verdict::Unproved
            && c.lower
                .iter()
                .zip(&c.upper)
                .zip(&d)
                .all(|((l, u), x)| l <= x && x <= u)));
    assert!(r
        .certificate
        .coverage
        .cells
        .iter()
        .any(|c| c.verdict == "unproved"));
    // The cells still tile Init: their volumes add up.
    let vol: f64 = r
        .certificate
        .coverage
        .cells
        .iter()
        .map(|c| {
            c.lower
                .iter()
                .zip(&c.upper)
                .map(|(l, u)| u - l)
                .product::<f64>()
        })
        .sum();
    let InitDomain::Box { lower, upper } = &s.init.domain else {
        panic!("a box")
    };
    let total: f64 = lower.iter().zip(upper).map(|(l, u)| u - l).product();
    assert!((vol - total).abs() < 1e-9 * total, "{vol} vs {total}");
}

#[test]
fn a_four_dimensional_disk_is_refused_and_two_d_commands_say_so() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../datasets/point-mass-velocity/scenario.toml"),
    )
    .unwrap();
    let disk = text.replace("shape = \"box\"", "shape = \"disk\"").replace(
        "lower = [-0.2, -0.2, -0.75, 0.0]\nupper = [0.2, 0.2, 0.75, 1.5]",
        "center = [0.0, 0.0, 0.0, 1.0]\nradius = 0.2",
    );
    match Scenario::parse(&disk, "disk.toml") {
        // Either the scenario refuses a 4-D disk, or certification does.
        Err(e) => assert!(e.to_string().contains("disk"), "{e}"),
        Ok(s) => {
            let e = certify(&s, &[], &CertifyOptions::default()).unwrap_err();
            assert!(e.to_string().contains("a disk Init is 2-D only"), "{e}");
        }
    }
    let s = scenario(NAME);
    let e = playsafe_certify::domain(&s).unwrap_err().to_string();
    assert!(e.contains("2-D Inits only"), "{e}");
    // It has a start suggestion (the game, --until-covered); an Init over a heading has none.
    playsafe_certify::suggestable(&s).unwrap();
    let e = playsafe_certify::suggestable(&scenario("car-heading"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("X, Y, theta over a car's heading"), "{e}");
}

/// A lower bound on the trajectories any cover from these candidates needs: a set of points
/// of Init (from the grid of 5 per axis) no two of which one candidate's ellipsoid contains —
/// each then needs its own trajectory. Chosen greedily (points in the fewest ellipsoids
/// first); any such set is a bound. Containment is tested loosely (value ≤ 1 + 1e-6), so the
/// bound is safe.
fn points_needing_their_own_trajectory(s: &Scenario, es: &[playsafe_coverage::Ellipsoid]) -> usize {
    let InitDomain::Box { lower, upper } = &s.init.domain else {
        panic!("a box")
    };
    let p = lower.len();
    let g = 5usize;
    let points: Vec<Vec<f64>> = (0..g.pow(p as u32))
        .map(|mut k| {
            (0..p)
                .map(|i| {
                    let t = (k % g) as f64 / (g - 1) as f64;
                    k /= g;
                    lower[i] + t * (upper[i] - lower[i])
                })
                .collect()
        })
        .collect();
    let inside = |e: &playsafe_coverage::Ellipsoid, d: &[f64]| {
        let v: Vec<f64> = (0..p).map(|i| d[i] - e.center[i]).collect();
        let q: f64 = (0..p)
            .map(|i| (0..p).map(|j| v[i] * e.m[i][j] * v[j]).sum::<f64>())
            .sum();
        q <= 1.0 + 1e-6
    };
    // For each point, the ellipsoids containing it (as a bit set over candidates).
    let holders: Vec<Vec<bool>> = points
        .iter()
        .map(|d| es.iter().map(|e| inside(e, d)).collect())
        .collect();
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by_key(|&k| holders[k].iter().filter(|h| **h).count());
    let mut picked: Vec<usize> = Vec::new();
    for k in order {
        let disjoint = picked
            .iter()
            .all(|&j| !holders[k].iter().zip(&holders[j]).any(|(a, b)| *a && *b));
        if disjoint {
            picked.push(k);
        }
    }
    picked.len()
}

#[test]
fn the_cover_needs_many_trajectories_whichever_are_chosen() {
    for name in [NAME, "rigid-object-velocity"] {
        let s = scenario(name);
        let sv = survey(
            &s,
            &[planner_file(name)],
            &CertifyOptions::default(),
            None,
            &|| {},
        )
        .unwrap();
        let es: Vec<playsafe_coverage::Ellipsoid> = sv
            .tubes
            .iter()
            .filter_map(|t| t.ellipsoid.clone())
            .collect();
        assert_eq!(es.len(), sv.tubes.len());
        let k = points_needing_their_own_trajectory(&s, &es);
        let r = certify(&s, &[planner_file(name)], &CertifyOptions::default()).unwrap();
        eprintln!(
            "{name}: {} candidates; any cover needs at least {k} (points of Init no candidate shares); the greedy cover uses {}",
            es.len(),
            r.certificate.trajectories.len()
        );
        assert!(r.proof.complete());
        assert!(k >= 10, "{name}: {k}");
        assert!(r.certificate.trajectories.len() >= k.max(10));
    }
}
