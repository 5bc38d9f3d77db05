//! Every shipped scenario is plannable from several starts, and every plan passes an
//! independent re-simulation of the nonlinear plant (`common::independent_check`).

use std::path::{Path, PathBuf};

use crate::common::independent_check;
use playsafe_planner::{plan, Objective, PlanError, PlanSettings};
use playsafe_plants::Scenario;

fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

fn scenario(name: &str) -> Scenario {
    Scenario::resolve(name, &datasets()).unwrap()
}

fn check_scenario(name: &str, starts: &[Vec<f64>]) {
    let s = scenario(name);
    let settings = PlanSettings::default();
    for d in starts {
        let t = std::time::Instant::now();
        let p = plan(&s, d, &settings).unwrap_or_else(|e| panic!("{name} from {d:?}: {e}"));
        let c = independent_check(&s, d, &p.nominal.omega);
        let (clear, margin, goal) = (c.clearance, c.input_margin, c.goal_step);
        eprintln!(
            "{name} from {d:?}: {} steps, goal at step {goal}, clearance {clear:.4} (planner {:.4}), input margin {margin:.4}, {} SCP iterations, tracking {:.1e}, {:.2} s",
            p.nominal.steps(),
            p.scp.clearance,
            p.scp.iterations,
            p.tracking_error,
            t.elapsed().as_secs_f64()
        );
        assert!(
            p.tracking_error < 1e-8,
            "the nonlinear plant follows the nominal: {}",
            p.tracking_error
        );
    }
}

#[test]
fn point_mass() {
    check_scenario("point-mass", &[vec![0.0, 0.0], vec![0.1, -0.1]]);
}

#[test]
fn rigid_object() {
    check_scenario("rigid-object", &[vec![0.0, 0.0], vec![-0.1, 0.1]]);
}

#[test]
fn rigid_object_wide() {
    check_scenario("rigid-object-wide", &[vec![0.5, 0.5], vec![-0.5, -0.5]]);
}

#[test]
fn rigid_object_maze() {
    check_scenario("rigid-object-maze", &[vec![0.0, 0.0], vec![0.1, 0.1]]);
}

#[test]
fn quadrotor() {
    check_scenario("quadrotor-2d", &[vec![0.0, 0.0], vec![0.0, 0.3]]);
}

#[test]
fn walled_off_goal_is_reported_infeasible() {
    let text = std::fs::read_to_string(datasets().join("rigid-object/scenario.toml")).unwrap();
    // A closed ring of four boxes around the goal disk at (2, 0).
    let ring = "\n[[unsafe]]\nshape = \"box\"\nlower = [1.6, -0.4]\nupper = [2.4, -0.3]\n\
                [[unsafe]]\nshape = \"box\"\nlower = [1.6, 0.3]\nupper = [2.4, 0.4]\n\
                [[unsafe]]\nshape = \"box\"\nlower = [1.6, -0.4]\nupper = [1.7, 0.4]\n\
                [[unsafe]]\nshape = \"box\"\nlower = [2.3, -0.4]\nupper = [2.4, 0.4]\n";
    let text = text.replace("[input]", &format!("{ring}\n[input]"));
    let s = Scenario::parse(&text, "walled.toml").unwrap();
    let err = plan(&s, &[0.0, 0.0], &PlanSettings::default()).unwrap_err();
    assert!(matches!(err, PlanError::Global(_)), "{err}");
    let msg = err.to_string();
    assert!(
        msg.starts_with("infeasible") && msg.contains("no collision-free path"),
        "{msg}"
    );
}

#[test]
fn bad_starts_and_settings_are_rejected() {
    let s = scenario("rigid-object");
    assert!(matches!(
        plan(&s, &[0.5, 0.0], &PlanSettings::default()),
        Err(PlanError::OutsideInit(_))
    ));
    let bad = PlanSettings {
        input_fraction: 1.5,
        ..PlanSettings::default()
    };
    assert!(matches!(
        plan(&s, &[0.0, 0.0], &bad),
        Err(PlanError::Settings(_))
    ));
    let bad = PlanSettings {
        horizon: Some(100.0),
        ..PlanSettings::default()
    };
    assert!(matches!(
        plan(&s, &[0.0, 0.0], &bad),
        Err(PlanError::Settings(_))
    ));
}

#[test]
fn too_short_a_horizon_is_infeasible_not_a_panic() {
    let s = scenario("rigid-object");
    // 0.3 s cannot reach a goal 2 m away with |w| <= 1.2.
    let short = PlanSettings {
        horizon: Some(0.3),
        ..PlanSettings::default()
    };
    let err = plan(&s, &[0.0, 0.0], &short).unwrap_err();
    assert!(err.to_string().contains("infeasible"), "{err}");
}

#[test]
fn the_energy_objective_trades_clearance_for_energy() {
    let s = scenario("rigid-object");
    let energy = |p: &playsafe_planner::Plan| {
        p.nominal
            .omega
            .iter()
            .map(|w| w.norm_squared())
            .sum::<f64>()
            * s.h
    };
    let wide = plan(&s, &[0.0, 0.0], &PlanSettings::default()).unwrap();
    let lazy_settings = PlanSettings {
        objective: Objective::Energy,
        ..PlanSettings::default()
    };
    let lazy = plan(&s, &[0.0, 0.0], &lazy_settings).unwrap();
    independent_check(&s, &[0.0, 0.0], &lazy.nominal.omega);
    eprintln!(
        "clearance objective: clearance {:.3}, energy {:.3}; energy objective: clearance {:.3}, energy {:.3}",
        wide.rollout.min_clearance,
        energy(&wide),
        lazy.rollout.min_clearance,
        energy(&lazy)
    );
    assert!(energy(&lazy) < 0.5 * energy(&wide));
    assert!(lazy.rollout.min_clearance < wide.rollout.min_clearance);
}
