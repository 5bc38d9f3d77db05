//! The planar quadrotor through differential flatness, end to end (issue 6): the shipped
//! planner dataset certifies with Init fully covered; the dynamic-extension controller drives
//! the nonlinear plant exactly along the flat prediction; the input band holds over the tube;
//! the independent checker accepts the certificate and rejects the quadrotor-specific
//! mutations.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use playsafe_certify::{certify, read_certificate, Certificate, CertifyOptions};
use playsafe_plants::Scenario;

use crate::common::closed_loop;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario() -> Scenario {
    Scenario::resolve("quadrotor-2d", &root().join("datasets")).unwrap()
}

fn planner_file() -> PathBuf {
    root().join("datasets/quadrotor-2d/planner/quadrotor-2d.mcap")
}

fn fresh() -> Certificate {
    let r = certify(&scenario(), &[planner_file()], &CertifyOptions::default()).unwrap();
    assert!(r.rejected.is_empty(), "{:?}", r.rejected);
    r.certificate
}

fn mat(rows: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

#[test]
fn the_quadrotor_certifies_with_init_covered() {
    let cert = fresh();
    assert!(
        cert.coverage.complete,
        "Init (disk of radius 0.3) fully covered"
    );
    for t in &cert.trajectories {
        assert_eq!(t.q[0].len(), 8, "q ∈ R⁸ (Errata 2)");
        assert_eq!(t.sigma_q.len(), 8);
        // The claimed per-coordinate gains bound sqrt((P⁻¹)_ii).
        let pinv = mat(&t.p).try_inverse().unwrap();
        for i in 0..8 {
            assert!(pinv[(i, i)].sqrt() <= t.sigma_q[i]);
        }
        assert!(t.r0 > 0.0 && t.r0 < 1.0);
    }
}

/// From the nominal's own start the tube has zero width: the nonlinear plant under the
/// dynamic-extension controller follows the flat prediction `q̄(t)` to 1e-6 (RK4 at h/10).
#[test]
fn the_dynamic_extension_controller_matches_the_flat_prediction() {
    let s = scenario();
    let cert = fresh();
    for t in &cert.trajectories {
        let d = [t.init_offset[0], t.init_offset[1]];
        let run = closed_loop(&s, &cert, &d);
        eprintln!(
            "trajectory {}: max ‖Ξ⁻¹(x, z) − q̄‖_∞ = {:.3e}, clearance {:.3} m",
            t.id, run.max_core_error, run.clearance
        );
        assert!(
            run.max_core_error < 1e-6,
            "‖Ξ⁻¹(x, z) − q̄‖_∞ = {:e}",
            run.max_core_error
        );
    }
}

/// From the boundary of Init the plant stays safe, inside the input band and reaches Goal.
#[test]
fn the_controller_serves_all_of_init() {
    let s = scenario();
    let cert = read_certificate(&root().join("certificates/quadrotor-2d.cert.json")).unwrap();
    for j in 0..8 {
        let a = std::f64::consts::TAU * j as f64 / 8.0;
        // Just inside the disk of radius 0.3 (rounding of cos/sin must not leave Init).
        let d = [0.2999 * a.cos(), 0.2999 * a.sin()];
        closed_loop(&s, &cert, &d);
    }
    closed_loop(&s, &cert, &[0.0, 0.0]);
    // A hover state that is not the scenario's is refused.
    let mut x0 = s.init.state(&[0.0, 0.0]);
    x0[2] += 0.1;
    assert!(playsafe_certify::Controller::from_certificate(&cert, &s, &x0).is_err());
}

fn check(cert: &serde_json::Value) -> playsafe_check::Verdict {
    playsafe_check::check_str(&cert.to_string(), &playsafe_check::CheckOptions::default())
}

fn shipped() -> serde_json::Value {
    let text = std::fs::read_to_string(root().join("certificates/quadrotor-2d.cert.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The smallest nominal thrust `u1 = m‖a‖` along trajectory 0 before its goal step.
fn min_nominal_thrust(cert: &serde_json::Value) -> f64 {
    let t = &cert["trajectories"][0];
    let kg = t["goal_step"].as_u64().unwrap() as usize;
    let s = scenario();
    let playsafe_plants::PlantModel::Quadrotor2d(quad) = &s.plant else {
        unreachable!()
    };
    (0..kg)
        .map(|k| {
            let q: Vec<f64> = serde_json::from_value(t["q"][k].clone()).unwrap();
            let a = quad.specific_force(&DVector::from_vec(q)).a;
            quad.mass * a[0].hypot(a[1])
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_checker_accepts_the_quadrotor_and_rejects_its_mutations() {
    let cert = shipped();
    assert!(matches!(check(&cert), playsafe_check::Verdict::Valid(_)));

    // Thrust floor just below the nominal's smallest thrust: the nominal keeps it, the tube
    // does not.
    let floor = min_nominal_thrust(&cert) - 1e-3;
    let mut m = cert.clone();
    m["scenario"]["input"]["lower"][0] = floor.into();
    let v = check(&m);
    assert!(
        matches!(&v, playsafe_check::Verdict::Invalid(e) if e.contains("thrust")),
        "{v:?}"
    );

    // A u2 band too narrow for the tube.
    let mut m = cert.clone();
    m["scenario"]["input"]["lower"][1] = (-0.5).into();
    m["scenario"]["input"]["upper"][1] = 0.5.into();
    let v = check(&m);
    assert!(
        matches!(&v, playsafe_check::Verdict::Invalid(e) if e.contains("u2")),
        "{v:?}"
    );

    // A per-coordinate gain claimed too small.
    let mut m = cert.clone();
    let s = m["trajectories"][0]["sigma_q"][5].as_f64().unwrap();
    m["trajectories"][0]["sigma_q"][5] = (s * 0.99).into();
    assert!(matches!(check(&m), playsafe_check::Verdict::Invalid(_)));

    // Without σ_q the input band over the tube cannot be checked.
    let mut m = cert.clone();
    m["trajectories"][0]
        .as_object_mut()
        .unwrap()
        .remove("sigma_q");
    assert!(!matches!(check(&m), playsafe_check::Verdict::Valid(_)));

    // P not exactly symmetric (an entry coupling X and Ẋ).
    let mut m = cert.clone();
    let v = m["trajectories"][0]["P"][0][2].as_f64().unwrap();
    assert!(v != 0.0);
    m["trajectories"][0]["P"][0][2] = (v * (1.0 + 1e-12)).into();
    assert!(matches!(check(&m), playsafe_check::Verdict::Invalid(_)));

    // An Unsafe disk on the nominal's path (q = (X, Y, …): the output is q0, q1).
    let mut m = cert.clone();
    let q = &cert["trajectories"][0]["q"][240];
    m["scenario"]["unsafe"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"shape": "disk", "center": [q[0], q[1]], "radius": 0.05}));
    let v = check(&m);
    assert!(
        matches!(&v, playsafe_check::Verdict::Invalid(e) if e.contains("unsafe[1]")),
        "{v:?}"
    );

    // A larger initial radius than the input band allows.
    let mut m = cert.clone();
    let r0 = m["trajectories"][0]["r0"].as_f64().unwrap();
    m["trajectories"][0]["r0"] = (r0 * 1.5).into();
    assert!(matches!(check(&m), playsafe_check::Verdict::Invalid(_)));
}
