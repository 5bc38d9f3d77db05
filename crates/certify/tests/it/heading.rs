//! An Init over the car's heading (DESIGN.md §2 "Init over a heading", §2.2 "Heading slabs"):
//! the shipped `car-heading` is certified, every start of Init is inside its serving tube
//! (tested directly, not through the proof), the controller serves 3-D starts, shards merge to
//! the same certificate, and Inits over a heading in another form are refused with the rule.

use std::time::Instant;

use playsafe_certify::heading::{HeadingInit, MAX_SLAB_DEPTH};
use playsafe_certify::validate::offset_map;
use playsafe_certify::{
    certify, finalize, merge, read_partial, survey, write_partial, Certificate, CertifyOptions,
    Controller, PartialCertificate, Shard,
};
use playsafe_plants::{InitDomain, Scenario};

use crate::common::{closed_loop, planner_file, scenario, start_ratio};

fn repo_path(p: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(p)
}

fn shipped() -> (Scenario, Certificate) {
    let s = scenario("car-heading");
    let r = certify(
        &s,
        &[planner_file("car-heading")],
        &CertifyOptions::default(),
    )
    .unwrap();
    assert!(r.proof.complete(), "{}", r.proof.covered_fraction());
    (s, r.certificate)
}

/// The distinct heading intervals of a certificate's cells, sorted.
fn slabs(c: &Certificate) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = c
        .coverage
        .cells
        .iter()
        .map(|c| (c.lower[2], c.upper[2]))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v.dedup();
    v
}

#[test]
fn every_start_of_the_heading_init_is_inside_its_serving_tube() {
    let (s, c) = shipped();
    let InitDomain::Box { lower, upper } = &s.init.domain else {
        panic!("a box")
    };
    assert_eq!(s.init.dim(), 3);
    // The cells are [X, Y, θ] boxes; their heading intervals tile the range.
    assert!(
        c.coverage
            .cells
            .iter()
            .all(|c| c.lower.len() == 3
                && (c.verdict != "covered" || c.rho.is_some_and(|r| r >= 0.0)))
    );
    let sl = slabs(&c);
    assert_eq!(sl[0].0, lower[2]);
    assert_eq!(sl.last().unwrap().1, upper[2]);
    assert!(sl.windows(2).all(|w| w[0].1 == w[1].0), "{sl:?}");
    assert!(sl.len() >= 2 && sl.len() <= 1 << MAX_SLAB_DEPTH, "{sl:?}");
    // Several trajectories, from several headings: one heading does not reach ±0.3.
    let headings: std::collections::BTreeSet<String> = c
        .trajectories
        .iter()
        .map(|t| format!("{:.2}", t.init_offset[2]))
        .collect();
    assert!(
        c.trajectories.len() >= 3 && headings.len() >= 2,
        "{headings:?}"
    );
    // Every start, the corners included, is inside the tube of the trajectory serving it.
    let mut seed = 11u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut worst: f64 = 0.0;
    for k in 0..3000 {
        let d: Vec<f64> = (0..3)
            .map(|i| {
                if k < 8 {
                    [lower[i], upper[i]][k >> i & 1]
                } else {
                    lower[i] + (upper[i] - lower[i]) * next()
                }
            })
            .collect();
        worst = worst.max(start_ratio(&s, &c, &d));
    }
    eprintln!("car-heading: the tightest of 3000 starts is at {worst:.4} r_0 of its tube");
    assert!(worst <= 1.0 + 1e-9, "a start at {worst} r_0");
    assert!(worst > 0.5, "the cover is not trivially loose: {worst}");
}

#[test]
fn the_controller_serves_a_heading_start_and_flies_it_safely() {
    let (s, c) = shipped();
    for d in [[0.3, -0.3, 0.3], [-0.3, 0.3, -0.3], [0.1, 0.05, -0.12]] {
        let x0 = s.init.state(&d);
        let ctl = Controller::from_certificate(&c, &s, &x0).unwrap();
        assert_eq!(ctl.offset(), &d[..]);
        closed_loop(&s, &c, &d);
    }
    // Outside the heading range: not in Init.
    let x0 = s.init.state(&[0.0, 0.0, 0.31]);
    assert!(Controller::from_certificate(&c, &s, &x0).is_err());
}

#[test]
fn heading_shards_merge_to_the_unsharded_certificate() {
    let s = scenario("car-heading");
    let opts = CertifyOptions::default();
    let files = [planner_file("car-heading")];
    let whole = certify(&s, &files, &opts).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let n = 3;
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
    assert!(partials[0].survey.tubes.iter().all(|t| t.heading.is_some()));
    let names: Vec<String> = (0..n).map(|i| format!("{i}.json")).collect();
    let merged = merge(&s, &opts, &partials, &names).unwrap();
    let r = finalize(&s, &merged, &opts, Instant::now()).unwrap();
    assert_eq!(
        serde_json::to_string(&r.certificate).unwrap(),
        serde_json::to_string(&whole.certificate).unwrap()
    );
}

#[test]
fn too_few_trajectories_leave_an_honest_partial_heading_cover() {
    let s = scenario("car-heading");
    let all = playsafe_dataset::read_file(planner_file("car-heading")).unwrap();
    // The three starts at the centre of the XY box: headings −0.3, 0, 0.3.
    let centre: Vec<_> = all
        .episodes
        .into_iter()
        .filter(|e| {
            let x = &e.samples[0].x;
            x[0] == 0.0 && x[1] == 0.0
        })
        .collect();
    assert_eq!(centre.len(), 3);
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
    assert!(r.suggestion.is_none());
    assert!(r
        .certificate
        .coverage
        .cells
        .iter()
        .any(|c| c.verdict == "unproved"));
    let sl = slabs(&r.certificate);
    assert!(sl.windows(2).all(|w| w[0].1 == w[1].0), "{sl:?}");
}

#[test]
fn a_heading_init_in_another_form_is_refused_with_the_rule() {
    let text = std::fs::read_to_string(repo_path("datasets/car-heading/scenario.toml")).unwrap();
    let parse = |t: &str| Scenario::parse(t, "car-heading.toml").unwrap();
    let other_order = parse(&text.replace(
        "vary = [\"X\", \"Y\", \"theta\"]",
        "vary = [\"theta\", \"X\", \"Y\"]",
    ));
    let e = offset_map(&other_order).unwrap_err();
    assert!(
        e.contains("an Init over a heading varies [\"X\", \"Y\", \"theta\"] in this order"),
        "{e}"
    );
    let e = certify(&other_order, &[], &CertifyOptions::default()).unwrap_err();
    assert!(e.to_string().contains("in this order"), "{e}");
    let wide = parse(
        &text
            .replace("lower = [-0.3, -0.3, -0.3]", "lower = [-0.3, -0.3, -1.6]")
            .replace("upper = [0.3, 0.3, 0.3]", "upper = [0.3, 0.3, 1.6]"),
    );
    let e = HeadingInit::of(&wide).unwrap_err();
    assert!(e.contains("π or wider"), "{e}");
    // The 2-D-only commands say so.
    let s = scenario("car-heading");
    let e = playsafe_certify::domain(&s).unwrap_err().to_string();
    assert!(e.contains("2-D Inits only"), "{e}");
    let e = playsafe_certify::compare::compare_source(&s, &[], &CertifyOptions::default());
    assert!(
        e.is_ok(),
        "compare takes an Init over a heading: {:?}",
        e.err()
    );
}
