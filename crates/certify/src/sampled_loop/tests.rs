//! Unit tests of the sampled loop (module `sampled_loop`).

use super::*;
use crate::closed_loop::{initial_states, summarize};
use crate::format::CertSampledTube;
use playsafe_plants::Region;
use std::path::Path;

fn repo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A shipped continuous certificate with `sampled` blocks added (constants arbitrary: the
/// simulation does not read them) for `D`, `E`.
fn hand_built(name: &str, d: f64, e: f64) -> (Certificate, Scenario) {
    let mut cert =
        crate::read_certificate(&repo().join(format!("certificates/{name}.cert.json"))).unwrap();
    let s = Scenario::resolve(name, &repo().join("datasets")).unwrap();
    cert.sampled = Some(CertSampled {
        period: s.h,
        hold: "zero-order".into(),
        disturbance: d,
        state_error: e,
        grid: 32,
    });
    for t in &mut cert.trajectories {
        t.sampled = Some(CertSampledTube {
            growth: 1.0,
            bk_pp: 1.0,
            bk_2p: 1.0,
            b_2p: 1.0,
            k_norm: 1.0,
            lambda: 1.0,
            mu: 1.0,
            beta: 1.0,
            gamma: 1.0,
            thetadot_max: None,
        });
    }
    (cert, s)
}

#[test]
fn the_held_input_is_held() {
    // K = 0, D = 0, E = 0: the plant (its own linear core) runs open loop under the held
    // ω*_k and must reproduce the exact ZOH nominal from q*_0.
    let (mut cert, s) = hand_built("point-mass", 0.0, 0.0);
    for t in &mut cert.trajectories {
        for row in &mut t.k {
            row.iter_mut().for_each(|v| *v = 0.0);
        }
    }
    let lp = SampledLoop::new(&cert, &s, 10).unwrap();
    let t = &cert.trajectories[0];
    let exposure = lp.certified(Family::Random, NoiseKind::Random, 7);
    let (run, xs) = lp.run_traced(&t.init_offset, &exposure, true);
    assert_eq!(run.run.trajectory, Some(0));
    assert_eq!(xs.len(), t.goal_step + 1);
    let core = LinearCore::for_plant(&s.plant);
    let zoh = Zoh::new(&core, s.h);
    let mut q = DVector::from_vec(t.q[0].clone());
    assert!((&xs[0] - &q).amax() == 0.0);
    let mut worst: f64 = 0.0;
    for (k, x) in xs.iter().enumerate().skip(1) {
        q = zoh.apply(&q, &DVector::from_vec(t.omega[k - 1].clone()));
        worst = worst.max((x - &q).amax());
    }
    assert!(worst < 1e-9, "open-loop ZOH reproduced to {worst:e}");
    assert_eq!(run.max_disturbance, 0.0);
    assert_eq!(run.max_state_error, 0.0);
    assert!(run.run.max_core_error < 1e-9, "{}", run.run.max_core_error);
    // A nominal that validates reaches Goal under its own held inputs.
    assert_eq!(run.run.violation, None);

    // With a held input the feedback K (q̂ − q*_k) is constant on a step: the sampled loop
    // differs from the continuous one, but starting on the nominal with D = E = 0 both
    // stay on it.
    let (cert, s) = hand_built("point-mass", 0.0, 0.0);
    let lp = SampledLoop::new(&cert, &s, 10).unwrap();
    let (run, _) = lp.run_traced(&t.init_offset, &exposure, false);
    assert!(run.run.max_core_error < 1e-9, "{}", run.run.max_core_error);
}

#[test]
fn adversarial_pushes_have_norm_d() {
    for name in ["point-mass", "rigid-object"] {
        let (cert, s) = hand_built(name, 0.37, 0.0);
        let lp = SampledLoop::new(&cert, &s, 10).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = s.plant.plant().state_dim();
        for _ in 0..200 {
            let x = DVector::from_fn(n, |_, _| rng.gen_range(-2.0..2.0));
            let k = rng.gen_range(0..cert.trajectories[0].goal_step);
            let stage = rng.gen_range(0..=20);
            for family in [
                Family::TowardUnsafe,
                Family::AwayFromGoal,
                Family::GrowError,
            ] {
                let d = lp.push(family, 0, k, stage, &x, 0.37).unwrap();
                assert!(
                    (d.norm() - 0.37).abs() < 1e-12,
                    "{name} {family}: {}",
                    d.norm()
                );
            }
            // Towards Unsafe: the output accelerates towards the disk's centre.
            let y = lp.output(&x);
            let c = [1.0, 1.0];
            let v = core_push(
                &s,
                &x,
                &lp.push(Family::TowardUnsafe, 0, k, stage, &x, 0.37)
                    .unwrap(),
            );
            let (dx, dy) = (c[0] - y[0], c[1] - y[1]);
            if dx.hypot(dy) > 0.3 {
                let cos = (v[0] * dx + v[1] * dy) / (0.37 * dx.hypot(dy));
                assert!((cos - 1.0).abs() < 1e-9, "{name}: {cos}");
            }
            // Away from Goal's centre (2, 0).
            let v = core_push(
                &s,
                &x,
                &lp.push(Family::AwayFromGoal, 0, k, stage, &x, 0.37)
                    .unwrap(),
            );
            let (gx, gy) = (y[0] - 2.0, y[1]);
            let cos = (v[0] * gx + v[1] * gy) / (0.37 * gx.hypot(gy));
            assert!((cos - 1.0).abs() < 1e-9, "{name}: {cos}");
        }
    }
}

/// The core acceleration a plant-input disturbance `d` causes at `x`: the velocity rows of
/// `g(x) d` (the Axes layout's `B`).
fn core_push(s: &Scenario, x: &DVector<f64>, d: &DVector<f64>) -> [f64; 2] {
    let g = s.plant.plant().input_matrix(x) * d;
    [g[1], g[3]]
}

#[test]
fn the_rigid_object_force_realises_the_wanted_core_direction() {
    let (cert, s) = hand_built("rigid-object", 0.5, 0.0);
    let lp = SampledLoop::new(&cert, &s, 10).unwrap();
    let core = LinearCore::for_plant(&s.plant);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..200 {
        let x = DVector::from_fn(6, |_, _| rng.gen_range(-3.0..3.0));
        let k = rng.gen_range(0..cert.trajectories[0].goal_step);
        let stage = rng.gen_range(0..=20);
        let d = lp.push(Family::GrowError, 0, k, stage, &x, 0.5).unwrap();
        // The force's effect on the core is R(θ) d = v along Bᵀ P e.
        let v = core_push(&s, &x, &d);
        let t = &cert.trajectories[0];
        let qbar = lp.stage[stage].apply(
            &DVector::from_vec(t.q[k].clone()),
            &DVector::from_vec(t.omega[k].clone()),
        );
        let want = core.b.transpose() * lp.metric(0) * (x.rows(0, 4) - qbar);
        let want = &want * (0.5 / want.norm());
        assert!((v[0] - want[0]).abs() < 1e-12 && (v[1] - want[1]).abs() < 1e-12);
        // and through R(θ) explicitly.
        let r = playsafe_plants::model::thrust_map(x[4]);
        let f = [
            r[0][0] * want[0] + r[0][1] * want[1],
            r[1][0] * want[0] + r[1][1] * want[1],
        ];
        assert!((d[0] - f[0]).abs() < 1e-12 && (d[1] - f[1]).abs() < 1e-12);
    }
}

#[test]
fn a_tiny_disturbance_is_flown_without_violations() {
    // The continuous tube has margin for a tiny disturbance and state error.
    let (cert, s) = hand_built("point-mass", 0.001, 1e-4);
    let lp = SampledLoop::new(&cert, &s, 10).unwrap();
    let states = initial_states(&cert, &s, 8, 5);
    let set = settings(&lp, &[1.0]);
    let runs = campaign(&lp, &states, &set, 1, &|| {});
    assert_eq!(runs.len(), 8 * Family::ALL.len());
    let plain: Vec<Run> = runs.iter().map(|r| r.run.run.clone()).collect();
    let sum = summarize(&plain);
    assert_eq!(
        sum.violations,
        0,
        "{:?}",
        runs.iter().find(|r| r.run.run.violation.is_some())
    );
    for t in tally(&runs, 1) {
        assert_eq!(t.runs, 8);
        assert!(t.goal_margin > 0.0 && t.unsafe_margin > 0.0 && t.input_margin >= 0.0);
        assert!(t.max_disturbance <= 0.001 * (1.0 + 1e-12));
        if t.family.is_feedback() {
            assert!((t.max_disturbance - 0.001).abs() < 1e-12);
        }
    }
    for r in &runs {
        assert!(r.run.max_state_error <= 1e-4 * (1.0 + 1e-12));
    }
    // Deterministic: the same seed flies the same runs.
    let again = campaign(&lp, &states, &set, 1, &|| {});
    assert_eq!(runs, again);
}

#[test]
fn a_large_disturbance_fails_runs() {
    // Far outside any tube: 1.5 N against a 2 N bound pushes the output away.
    let (cert, s) = hand_built("point-mass", 1.5, 0.0);
    let lp = SampledLoop::new(&cert, &s, 10).unwrap();
    let states = initial_states(&cert, &s, 4, 5);
    let runs = campaign(&lp, &states, &settings(&lp, &[1.0]), 1, &|| {});
    let t = tally(&runs, 1);
    let away = t.iter().find(|t| t.family == Family::AwayFromGoal).unwrap();
    assert_eq!(away.violations, 4, "{away:?}");
    assert!(away.first_failure.is_some());
}

#[test]
fn unsupported_certificates_are_clear_errors() {
    let (cert, s) = hand_built("quadrotor-2d", 0.01, 0.0);
    let err = SampledLoop::new(&cert, &s, 10).err().unwrap();
    assert!(
        matches!(
            err,
            SampledLoopError::UnsupportedPlant {
                plant: "quadrotor-2d"
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("quadrotor-2d"));
    let (mut cert, s) = hand_built("point-mass", 0.01, 0.0);
    cert.sampled = None;
    assert_eq!(
        SampledLoop::new(&cert, &s, 10).err(),
        Some(SampledLoopError::NotSampled)
    );
    let (mut cert, s) = hand_built("point-mass", 0.01, 0.0);
    cert.trajectories[0].sampled = None;
    assert!(matches!(
        SampledLoop::new(&cert, &s, 10).err(),
        Some(SampledLoopError::Malformed(_))
    ));
}

#[test]
fn nearest_points_and_centres() {
    let disk = Region::Disk {
        center: [1.0, 1.0],
        radius: 0.5,
    };
    let p = nearest_point(&disk, [1.0, 3.0]);
    assert!((p[0] - 1.0).abs() < 1e-15 && (p[1] - 1.5).abs() < 1e-15);
    let square = Region::Polygon(playsafe_plants::ConvexPolygon::from_box(
        [0.0, 0.0],
        [1.0, 1.0],
    ));
    assert_eq!(nearest_point(&square, [2.0, 0.5]), [1.0, 0.5]);
    assert_eq!(nearest_point(&square, [2.0, 2.0]), [1.0, 1.0]);
    assert_eq!(nearest_point(&square, [0.5, 0.5]), [0.5, 0.5]);
    assert_eq!(center(&square), [0.5, 0.5]);
    assert_eq!(center(&disk), [1.0, 1.0]);
    assert_ne!(run_seed(0, 0, 0, 1), run_seed(0, 0, 1, 0));
}
