//! Closed-loop validation on the nonlinear plants (issue 7): the shipped certificates' controllers
//! fly without violations; the negative controls (a broken gain, Init larger than the covered
//! ellipses) make the validator report violations; bad certificates are clear errors.

use std::process::Output;

use playsafe_certify::closed_loop::{initial_states, run_all, summarize, RunOptions, SampleKind};
use playsafe_certify::{read_certificate, Certificate};
use playsafe_plants::Scenario;

use crate::common::{playsafe, repo};

fn shipped(name: &str) -> (Certificate, Scenario) {
    let cert = read_certificate(&repo().join(format!("certificates/{name}.cert.json"))).unwrap();
    let s = Scenario::resolve(name, &repo().join("datasets")).unwrap();
    (cert, s)
}

fn violations(cert: &Certificate, s: &Scenario, n: usize) -> (usize, Vec<String>) {
    let states = initial_states(cert, s, n, 1);
    let runs = run_all(cert, s, &states, &RunOptions::default(), &|| {});
    let reasons = runs
        .iter()
        .filter_map(|r| r.violation.as_ref().map(|v| v.to_string()))
        .collect();
    (summarize(&runs).violations, reasons)
}

#[test]
fn shipped_controllers_fly_without_violations() {
    for name in [
        "rigid-object",
        "rigid-object-maze",
        "quadrotor-2d",
        "car-heading",
        "point-mass-velocity",
    ] {
        let (cert, s) = shipped(name);
        let states = initial_states(&cert, &s, 40, 3);
        assert!(states.iter().any(|(k, _)| *k == SampleKind::Corner));
        assert!(
            states.iter().all(|(_, d)| s.init.contains(d)),
            "{name}: states in Init"
        );
        let runs = run_all(&cert, &s, &states, &RunOptions::default(), &|| {});
        let sum = summarize(&runs);
        assert_eq!(
            sum.violations,
            0,
            "{name}: {:?}",
            runs.iter().find(|r| r.violation.is_some())
        );
        assert!(sum.min_clearance > 0.0 && sum.min_input_margin >= 0.0);
        let [lo, _, _, hi] = sum.goal_time.unwrap();
        assert!(0.0 < lo && hi <= s.t_max);
        // The rigid object reports its zero dynamics θ; the quadrotor has none.
        assert_eq!(sum.zero_dynamics.is_some(), name.starts_with("rigid"));
        if name == "car-heading" || name == "point-mass-velocity" {
            // A 3-D (4-D) Init: its 8 (16) corners and the proof's tightest vertices.
            assert_eq!(
                states
                    .iter()
                    .filter(|(k, _)| *k == SampleKind::Corner)
                    .count(),
                1 << s.init.dim()
            );
            assert!(states.iter().any(|(k, _)| *k == SampleKind::Adversarial));
        }
    }
}

/// Negative control 1: the gain with the wrong sign destabilises the error dynamics.
#[test]
fn a_broken_gain_is_caught() {
    for name in ["rigid-object", "quadrotor-2d"] {
        let (mut cert, s) = shipped(name);
        for t in &mut cert.trajectories {
            for row in &mut t.k {
                for v in row.iter_mut() {
                    *v = -*v;
                }
            }
        }
        let (n, reasons) = violations(&cert, &s, 12);
        assert!(n > 0, "{name}: the validator must fail a broken controller");
        eprintln!("{name}: {n} of 12 violate, e.g. {}", reasons[0]);
    }
}

/// Negative control 2: a certificate whose covered ellipses are smaller than Init (here the
/// rigid object's ellipse shrunk 10× in radius): Init's corners are not served.
#[test]
fn init_larger_than_its_cover_is_caught() {
    let (mut cert, s) = shipped("rigid-object");
    for t in &mut cert.trajectories {
        for row in &mut t.ellipse.m {
            for v in row.iter_mut() {
                *v *= 100.0;
            }
        }
    }
    let (n, reasons) = violations(&cert, &s, 8);
    assert!(n >= 4, "the four corners at least: {n}");
    assert!(reasons
        .iter()
        .any(|r| r.contains("no certified trajectory serves it")));
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn the_command_reports_and_fails_clearly() {
    let o = playsafe(&[
        "validate",
        "--cert",
        "certificates/quadrotor-2d.cert.json",
        "--samples",
        "16",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("violations: 0 of 16"), "{}", text(&o));

    // The dataset files are resolved against --root: elsewhere they are missing.
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_str().unwrap();
    let o = playsafe(&[
        "validate",
        "--cert",
        "certificates/rigid-object.cert.json",
        "--samples",
        "4",
        "--root",
        root,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("names dataset file datasets/rigid-object/")
            && text(&o).contains("missing"),
        "{}",
        text(&o)
    );

    // An invalid certificate is not validated.
    let bad = dir.path().join("bad.cert.json");
    let mut v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("certificates/rigid-object.cert.json")).unwrap(),
    )
    .unwrap();
    v["trajectories"][0]["r0"] = 5.0.into();
    std::fs::write(&bad, v.to_string()).unwrap();
    let o = playsafe(&[
        "validate",
        "--cert",
        bad.to_str().unwrap(),
        "--samples",
        "4",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("the checker rejects the certificate"),
        "{}",
        text(&o)
    );

    // A stress test outside the certificate is labelled as such and may fail runs.
    let o = playsafe(&[
        "validate",
        "--cert",
        "certificates/rigid-object.cert.json",
        "--samples",
        "8",
        "--disturbance",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("STRESS TEST OUTSIDE THE CERTIFICATE"));
    assert!(
        !text(&o).contains("violations: 0 of 8"),
        "±5 N against a 2 N bound: {}",
        text(&o)
    );

    let o = playsafe(&["validate", "--cert", "certificates/nope.cert.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("nope.cert.json"));
}
