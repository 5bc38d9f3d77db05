//! `playsafe validate` of a robust, sampled-data certificate (DESIGN.md §4.2): the certified
//! loop (sampled state with error, held input, bounded disturbance) flies with 0 violations at
//! the certificate's D under every disturbance family, the settings outside it are labelled, and
//! the certificates it cannot fly are clear errors.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{playsafe, repo};

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The shipped sampled point-mass certificate if the repository has one, else one certified
/// here (`playsafe certify --disturbance 0.1 --state-error 0.002`) into `dir`.
fn sampled_point_mass(dir: &Path) -> PathBuf {
    let shipped = repo().join("certificates/point-mass.sampled.cert.json");
    if shipped.is_file() {
        return shipped;
    }
    let out = dir.join("point-mass.sampled.cert.json");
    let o = playsafe(&[
        "certify",
        "--scenario",
        "point-mass",
        "--disturbance",
        "0.1",
        "--state-error",
        "0.002",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    out
}

/// The table row of `family`: (runs, violations) per setting.
fn row(out: &str, family: &str) -> Vec<(usize, usize)> {
    let line = out
        .lines()
        .find(|l| l.split_whitespace().next() == Some(family))
        .unwrap_or_else(|| panic!("no row {family} in\n{out}"));
    let cells: Vec<&str> = line.split_whitespace().skip(1).collect();
    cells
        .chunks(4)
        .map(|c| (c[0].parse().unwrap(), c[1].parse().unwrap()))
        .collect()
}

#[test]
fn the_certified_loop_flies_without_violations_at_d() {
    let dir = tempfile::tempdir().unwrap();
    let cert = sampled_point_mass(dir.path());
    let cert = cert.to_str().unwrap();
    let args = ["validate", "--cert", cert, "--samples", "12", "--seed", "3"];
    let o = playsafe(&args);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("the sampled loop of DESIGN.md §4.2"), "{out}");
    assert!(
        out.contains("× 5 disturbance families × 3 settings = 180 runs"),
        "{out}"
    );
    for family in [
        "random",
        "bang-bang",
        "toward-unsafe",
        "away-from-goal",
        "grow-error",
    ] {
        let cells = row(&out, family);
        assert_eq!(cells.len(), 3, "{family}: {out}");
        assert_eq!(cells[0], (12, 0), "{family} at D: {out}");
        assert!(cells.iter().all(|c| c.0 == 12), "{out}");
    }
    assert_eq!(row(&out, "all")[0], (60, 0), "{out}");
    assert!(out.contains("violations: 0 of 60"), "{out}");
    assert!(out.contains("OUTSIDE THE CERTIFICATE at 1.5 D"), "{out}");
    assert!(out.contains("OUTSIDE THE CERTIFICATE at 3 D"), "{out}");
    // The continuous report's stress-test label does not appear: this is the certificate.
    assert!(!out.contains("STRESS TEST"), "{out}");

    // Deterministic: the same seed gives the same report (but for the wall time).
    let again = text(&playsafe(&args));
    let strip = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with("time:"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&out), strip(&again));
}

#[test]
fn far_outside_the_certificate_runs_fail_and_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let cert = sampled_point_mass(dir.path());
    // At 3 D the adversarial families leave the tube (measured on the shipped certificate,
    // D = 0.2766: 2313 of 5000 runs, most toward-unsafe and away-from-goal ones, the commanded
    // input first); the command still exits 0 and locates the first failure.
    let o = playsafe(&[
        "validate",
        "--cert",
        cert.to_str().unwrap(),
        "--samples",
        "8",
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    let line = out
        .lines()
        .find(|l| l.starts_with("OUTSIDE THE CERTIFICATE at 3 D"))
        .unwrap_or_else(|| panic!("{out}"));
    assert!(!line.contains(": 0 of"), "{line}");
    assert!(line.contains("first: "), "{line}");
    assert!(line.contains(" start ["), "{line}");
    assert!(line.contains("t = "), "{line}");
}

#[test]
fn what_the_sampled_loop_cannot_fly_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let cert = sampled_point_mass(dir.path());

    // The continuous stress test does not apply to a sampled certificate.
    let o = playsafe(&[
        "validate",
        "--cert",
        cert.to_str().unwrap(),
        "--samples",
        "4",
        "--disturbance",
        "0.5",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--disturbance and --noise are the stress test of continuous"),
        "{}",
        text(&o)
    );

    // A sampled quadrotor certificate should not exist: a clear message, no panic.
    let mut v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("certificates/quadrotor-2d.cert.json")).unwrap(),
    )
    .unwrap();
    v["sampled"] = serde_json::json!({
        "period": v["scenario"]["h"],
        "hold": "zero-order",
        "disturbance": 0.01,
        "state_error": 0.0,
        "grid": 32
    });
    for t in v["trajectories"].as_array_mut().unwrap() {
        t["sampled"] = serde_json::json!({
            "growth": 1.0, "bk_pp": 1.0, "bk_2p": 1.0, "b_2p": 1.0, "k_norm": 1.0,
            "lambda": 0.9, "mu": 1.0, "beta": 1.0, "gamma": 1.0
        });
    }
    let quad = dir.path().join("quadrotor-2d.sampled.cert.json");
    std::fs::write(&quad, v.to_string()).unwrap();
    let o = playsafe(&[
        "validate",
        "--cert",
        quad.to_str().unwrap(),
        "--samples",
        "4",
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(
        out.contains("a sampled certificate for the quadrotor-2d plant")
            && out.contains("should not exist"),
        "{out}"
    );
    assert!(!out.contains("panicked"), "{out}");

    // A sampled certificate the checker rejects (D raised after certification) is not flown.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).unwrap()).unwrap();
    v["sampled"]["disturbance"] = 5.0.into();
    let bad = dir.path().join("bad.sampled.cert.json");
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
}
