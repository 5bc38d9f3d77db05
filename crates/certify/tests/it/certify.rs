//! End-to-end certification (issue 4): shipped datasets → certificates whose numbers pass f64
//! re-checks; invalid nominals are rejected with their first reason; incomplete coverage is
//! reported with the uncovered fraction.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use playsafe_certify::domain;
use playsafe_certify::validate::offset_map;
use playsafe_certify::{
    certify, read_certificate, write_certificate, Certificate, CertifyOptions, Controller,
};
use playsafe_dataset::{read_file, DatasetWriter, Episode};
use playsafe_flat::LinearCore;
use playsafe_lmi::AlphaSearch;
use playsafe_plants::Scenario;

use crate::common::{closed_loop, mat, planner_file, scenario, scenario_files};

fn min_eig(m: &DMatrix<f64>) -> f64 {
    let sym = (m + m.transpose()) / 2.0;
    sym.symmetric_eigen().eigenvalues.min()
}

fn max_eig(m: &DMatrix<f64>) -> f64 {
    let sym = (m + m.transpose()) / 2.0;
    sym.symmetric_eigen().eigenvalues.max()
}

/// The certificate's claims re-checked in f64 (the exact checker is crates/check).
fn recheck(s: &Scenario, cert: &Certificate) {
    let core = LinearCore::for_plant(&s.plant);
    let pi = offset_map(s).unwrap();
    for t in &cert.trajectories {
        let p = mat(&t.p);
        let k = mat(&t.k);
        assert!(min_eig(&p) > 0.0, "P ≻ 0");
        let acl = &core.a + &core.b * &k;
        let lmi = acl.transpose() * &p + &p * &acl + &p * (2.0 * t.alpha);
        assert!(
            max_eig(&lmi) < 0.0,
            "decay LMI holds strictly: {}",
            max_eig(&lmi)
        );
        let pinv = p.clone().try_inverse().unwrap();
        let sy = max_eig(&(&core.cy * &pinv * core.cy.transpose())).sqrt();
        let su = max_eig(&(&k * &pinv * k.transpose())).sqrt();
        assert!(
            sy <= t.sigma_y && su <= t.sigma_u,
            "claimed σ bound the true ones"
        );
        // The stated ellipse is ΠᵀPΠ / r0², a relative ELLIPSE_INFLATION inside.
        let m =
            pi.transpose() * &p * &pi / (t.r0 * t.r0) * (1.0 + playsafe_certify::ELLIPSE_INFLATION);
        for i in 0..2 {
            for j in 0..2 {
                assert!((m[(i, j)] - t.ellipse.m[i][j]).abs() <= 1e-15 * m[(i, j)].abs().max(1.0));
            }
        }
        assert!(t.goal_step as f64 * s.h <= s.t_max);
        assert_eq!(t.q.len(), t.goal_step + 1);
        // Goal: the output tube at k_g is inside Goal.
        let y = &core.cy * DVector::from_vec(t.q[t.goal_step].clone());
        let r_g = t.r0 * (-t.alpha * t.goal_step as f64 * s.h).exp() * t.sigma_y;
        assert!(s.goal.contains([y[0], y[1]]));
        assert!(s.goal.distance([y[0], y[1]]) == 0.0 && r_g > 0.0);
    }
    // Every covered cell's vertices lie in its ellipse.
    for c in &cert.coverage.cells {
        if c.verdict == "covered" {
            let t = &cert.trajectories[c.trajectory.unwrap()];
            for v in [
                [c.lower[0], c.lower[1]],
                [c.upper[0], c.lower[1]],
                [c.upper[0], c.upper[1]],
                [c.lower[0], c.upper[1]],
            ] {
                assert!(playsafe_certify::controller::ellipse_value(t, &v) <= 1.0);
            }
        }
    }
}

#[test]
fn rigid_object_is_covered_by_a_single_trajectory() {
    let s = scenario("rigid-object");
    let r = certify(
        &s,
        &[planner_file("rigid-object")],
        &CertifyOptions::default(),
    )
    .unwrap();
    eprintln!(
        "rigid-object: {} offered, {} valid, {} used, best radius {:.4}, α {:?}, {:.2} s",
        r.offered,
        r.valid,
        r.certificate.trajectories.len(),
        r.best_radius,
        r.certificate
            .trajectories
            .iter()
            .map(|t| t.alpha)
            .collect::<Vec<_>>(),
        r.seconds
    );
    assert!(r.proof.complete(), "covered {}", r.proof.covered_fraction());
    assert_eq!(
        r.certificate.trajectories.len(),
        1,
        "one trajectory covers Init with α > 0"
    );
    assert!(r.best_radius > 0.1414, "the Init corner is at 0.1414");
    recheck(&s, &r.certificate);
    // Round trip through the file, bit-exactly.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.json");
    write_certificate(&r.certificate, &path).unwrap();
    assert_eq!(read_certificate(&path).unwrap(), r.certificate);
}

#[test]
fn alpha_zero_needs_more_trajectories() {
    let s = scenario("rigid-object");
    let opts = CertifyOptions {
        alpha: AlphaSearch {
            fixed: Some(0.0),
            ..AlphaSearch::default()
        },
        ..CertifyOptions::default()
    };
    let r = certify(&s, &[planner_file("rigid-object")], &opts).unwrap();
    eprintln!(
        "rigid-object with α = 0: {} used, covered {:.4}, best radius {:.4}",
        r.certificate.trajectories.len(),
        r.proof.covered_fraction(),
        r.best_radius
    );
    assert!(r.certificate.trajectories.iter().all(|t| t.alpha == 0.0));
    assert!(r.certificate.trajectories.len() > 1 || !r.proof.complete());
    recheck(&s, &r.certificate);
}

fn write_episodes(path: &Path, s: &Scenario, episodes: &[Episode]) {
    let ds = read_file(planner_file(&s.name)).unwrap();
    let mut w = DatasetWriter::create_new(path, &ds.meta).unwrap();
    for e in episodes {
        w.write_episode(e).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn invalid_nominals_are_rejected_with_their_first_reason() {
    let s = scenario("point-mass");
    let base = read_file(planner_file("point-mass")).unwrap().episodes[4].clone();
    let mut cases: Vec<(Episode, &str)> = Vec::new();
    // Truncated before Goal.
    let mut short = base.clone();
    short.samples.truncate(100);
    short.samples.last_mut().unwrap().u = None;
    short.samples.last_mut().unwrap().omega = None;
    short.end.steps = 99;
    cases.push((short, "does not reach Goal"));
    // One ω sample changed: a defect.
    let mut defect = base.clone();
    defect.samples[50].omega.as_mut().unwrap()[0] += 0.1;
    cases.push((defect, "defect"));
    // A recorded Init offset that is not where the nominal starts.
    let mut wrong_start = base.clone();
    wrong_start.start.init_offset = Some(vec![0.05, 0.05]);
    cases.push((wrong_start, "first state"));
    let dir = tempfile::tempdir().unwrap();
    let mut eps = Vec::new();
    for (i, (mut e, _)) in cases.iter().cloned().enumerate() {
        e.start.episode = i as u64;
        e.end.episode = i as u64;
        eps.push(e);
    }
    let file = dir.path().join("bad.mcap");
    write_episodes(&file, &s, &eps);
    let r = certify(&s, &[file], &CertifyOptions::default()).unwrap();
    assert_eq!(r.valid, 0);
    assert_eq!(r.rejected.len(), cases.len());
    for (rej, (_, needle)) in r.rejected.iter().zip(&cases) {
        assert!(
            rej.reason.contains(needle),
            "{}: `{}` should mention `{needle}`",
            rej.episode,
            rej.reason
        );
    }
    assert!(!r.proof.complete() && r.certificate.trajectories.is_empty());
}

#[test]
fn a_nominal_into_unsafe_is_rejected() {
    let s = scenario("point-mass");
    // Move the unsafe disk onto the planned path of episode 4 (Init's centre), half way.
    let e = read_file(planner_file("point-mass")).unwrap().episodes[4].clone();
    let y = &e.samples[e.samples.len() / 2].y;
    let text = s.source_text.replace(
        "center = [1.0, 1.0]",
        &format!("center = [{}, {}]", y[0], y[1] + 0.2),
    );
    let moved = Scenario::parse(&text, "moved.toml").unwrap();
    let r = certify(
        &moved,
        &[planner_file("point-mass")],
        &CertifyOptions::default(),
    );
    let r = r.unwrap();
    assert!(
        r.rejected
            .iter()
            .any(|x| x.reason.contains("enters unsafe[0]")),
        "{:?}",
        r.rejected
    );
}

#[test]
fn the_controller_serves_init_and_keeps_the_plant_safe() {
    let s = scenario("rigid-object");
    let r = certify(
        &s,
        &[planner_file("rigid-object")],
        &CertifyOptions::default(),
    )
    .unwrap();
    let cert = &r.certificate;
    // From every corner of Init and its centre, close the loop on the nonlinear plant.
    for d in [
        [-0.1, -0.1],
        [0.1, -0.1],
        [0.1, 0.1],
        [-0.1, 0.1],
        [0.0, 0.0],
    ] {
        closed_loop(&s, cert, &d);
    }
    let outside = s.init.state(&[0.0, 0.0]) + DVector::from_vec(vec![0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(Controller::from_certificate(cert, &s, &outside).is_err());
}

#[test]
fn malformed_and_foreign_datasets_are_errors() {
    let s = scenario("rigid-object");
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"nope").unwrap();
    let e = certify(&s, &[junk], &CertifyOptions::default()).unwrap_err();
    assert!(e.to_string().contains("junk.mcap"), "{e}");
    let e = certify(
        &s,
        &[planner_file("point-mass")],
        &CertifyOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("point-mass"), "{e}");
    let _ = domain(&s).unwrap();
}

#[test]
fn shipped_certificates_recheck_and_their_controllers_work() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../certificates");
    let mut n = 0;
    for name in [
        "car-sbend",
        "car-wide",
        "corridors",
        "point-mass",
        "rigid-object",
        "rigid-object-wide",
        "rigid-object-maze",
    ] {
        let cert = read_certificate(&dir.join(format!("{name}.cert.json"))).unwrap();
        let s = scenario(name);
        assert!(
            cert.coverage.complete,
            "{name}: shipped certificates cover Init"
        );
        recheck(&s, &cert);
        let (lo, hi) = match &s.init.domain {
            playsafe_plants::InitDomain::Box { lower, upper } => (lower.clone(), upper.clone()),
            _ => unreachable!("box Init in these scenarios"),
        };
        for d in [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [hi[0], hi[1]],
            [lo[0], hi[1]],
        ] {
            closed_loop(&s, &cert, &d);
        }
        n += 1;
    }
    assert_eq!(n, 7);
}

#[test]
fn the_demo_regenerates_the_shipped_certificates() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../certificates");
    for name in ["rigid-object", "rigid-object-maze"] {
        let s = scenario(name);
        let files = scenario_files(name);
        let fresh = certify(&s, &files, &CertifyOptions::default())
            .unwrap()
            .certificate;
        let shipped = read_certificate(&dir.join(format!("{name}.cert.json"))).unwrap();
        // The source paths differ (absolute here, relative in the shipped file). Interior-point
        // solves may differ in the last digits between builds (release vs. test profile), so
        // the numbers are compared to 1e-5; the same trajectories must be chosen.
        let msg =
            format!("{name}: the shipped certificate is stale; regenerate it with `make demo`");
        assert_eq!(
            fresh.trajectories.len(),
            shipped.trajectories.len(),
            "{msg}"
        );
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(1.0);
        for (a, b) in fresh.trajectories.iter().zip(&shipped.trajectories) {
            assert_eq!(
                (&a.source.sha256, a.source.episode, a.goal_step),
                (&b.source.sha256, b.source.episode, b.goal_step),
                "{msg}"
            );
            assert_eq!((&a.q, &a.omega), (&b.q, &b.omega), "{msg}");
            assert!(
                close(a.alpha, b.alpha)
                    && close(a.sigma_y, b.sigma_y)
                    && close(a.sigma_u, b.sigma_u),
                "{msg}"
            );
            for (ra, rb) in a.p.iter().zip(&b.p).chain(a.k.iter().zip(&b.k)) {
                assert!(ra.iter().zip(rb).all(|(x, y)| close(*x, *y)), "{msg}");
            }
        }
        assert_eq!(fresh.coverage.complete, shipped.coverage.complete, "{msg}");
    }
}

/// A scenario file whose Unsafe set is given by half-planes: the synthesis embeds it as a
/// polygon, and the independent checker binds that polygon to the file's half-planes by
/// exact containment (DESIGN.md §4.1).
#[test]
fn a_half_plane_scenario_binds_through_the_synthesis_embedding() {
    let maze = repo_path("datasets/rigid-object-maze/scenario.toml");
    let text = std::fs::read_to_string(&maze).unwrap();
    // The first outer wall, [-0.6, 2.6] × [-0.6, -0.45], as four half-planes.
    let wall = "[[unsafe]]\nshape = \"box\"\nlower = [-0.6, -0.6]\nupper = [2.6, -0.45]\n";
    assert!(text.contains(wall));
    let planes = "[[unsafe]]\nshape = \"halfplanes\"\nnormals = [[0, -1], [1, 0], [0, 1], [-1, 0]]\noffsets = [0.6, 2.6, -0.45, 0.6]\n";
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scenario.toml");
    std::fs::write(&file, text.replace(wall, planes)).unwrap();
    let s = Scenario::load(&file).unwrap();
    let cert_text =
        std::fs::read_to_string(repo_path("certificates/rigid-object-maze.cert.json")).unwrap();
    let mut cert: serde_json::Value = serde_json::from_str(&cert_text).unwrap();
    cert["scenario"] = serde_json::to_value(playsafe_certify::cert_scenario(&s)).unwrap();
    let opts = playsafe_check::CheckOptions {
        data_root: None,
        scenario: playsafe_check::ScenarioSource::File(file.clone()),
    };
    let v = playsafe_check::check_str(&cert.to_string(), &opts);
    assert!(
        matches!(&v, playsafe_check::Verdict::Valid(b) if matches!(b.scenario, playsafe_check::ScenarioBound::File { .. })),
        "{v:?}"
    );
    // The wall moved in the file: the embedded polygon no longer contains it.
    std::fs::write(&file, text.replace(wall, &planes.replace("-0.45", "-0.44"))).unwrap();
    let v = playsafe_check::check_str(&cert.to_string(), &opts);
    assert!(
        matches!(&v, playsafe_check::Verdict::Invalid(e) if e.contains("scenario.unsafe[0]")),
        "{v:?}"
    );
}

fn repo_path(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}
