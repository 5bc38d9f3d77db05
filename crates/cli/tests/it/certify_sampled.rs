//! `playsafe certify --disturbance / --state-error / --max-disturbance` (DESIGN.md §4.2): a
//! sampled-data certificate that the independent checker accepts bound to its data, clear
//! refusals, and the shipped sampled certificates re-checked.

use std::process::Output;

use crate::common::{playsafe, repo};

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn certify_disturbance_writes_a_sampled_certificate_the_checker_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pm.sampled.cert.json");
    let o = playsafe(&[
        "certify",
        "--scenario",
        "point-mass",
        "--disturbance",
        "0.1",
        "--state-error",
        "0.001",
        "--out",
        out.to_str().unwrap(),
        "datasets/point-mass/planner",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(cert["sampled"]["disturbance"], 0.1);
    assert_eq!(cert["sampled"]["state_error"], 0.001);
    assert_eq!(cert["sampled"]["hold"], "zero-order");
    assert!(
        cert["trajectories"][0]["sampled"]["lambda"]
            .as_f64()
            .unwrap()
            < 1.0
    );
    let o = playsafe(&["check", "--strict", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("valid (scenario datasets/point-mass/scenario.toml; provenance checked"),
        "{}",
        text(&o)
    );
}

#[test]
fn sampled_options_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.json");
    let out = out.to_str().unwrap();
    for (args, want) in [
        (
            vec!["--scenario", "quadrotor-2d", "--disturbance", "0.1"],
            "the quadrotor has no sampled-data certificate",
        ),
        (
            vec!["--scenario", "point-mass", "--disturbance", "-0.1"],
            "--disturbance -0.1: must be a number in [0, 1e6]",
        ),
        (
            vec!["--scenario", "point-mass", "--state-error", "NaN"],
            "--state-error NaN",
        ),
        (
            vec![
                "--scenario",
                "point-mass",
                "--disturbance",
                "0.1",
                "--alpha",
                "0",
            ],
            "--alpha is for continuous-time certificates",
        ),
    ] {
        let mut a = vec!["certify"];
        a.extend(args.iter().copied());
        a.extend(["--out", out]);
        let o = playsafe(&a);
        assert_ne!(o.status.code(), Some(0), "{args:?}");
        assert!(text(&o).contains(want), "{args:?}: {}", text(&o));
        assert!(
            !std::path::Path::new(out).exists(),
            "{args:?} wrote a certificate"
        );
    }
}

/// The shipped sampled certificates (written by `playsafe demo`) are valid, bound to their
/// scenario files and recordings, and each states the disturbance it was certified for.
#[test]
fn shipped_sampled_certificates_check_valid() {
    let mut found = 0;
    for name in ["point-mass", "rigid-object", "rigid-object-wide"] {
        let path = repo().join(format!("certificates/{name}.sampled.cert.json"));
        if !path.is_file() {
            continue;
        }
        found += 1;
        let o = playsafe(&["check", "--strict", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", text(&o));
        let cert: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert!(
            cert["sampled"]["disturbance"].as_f64().unwrap() > 0.0,
            "{name}"
        );
    }
    assert!(
        found >= 2,
        "the point-mass and rigid-object sampled certificates ship"
    );
}
