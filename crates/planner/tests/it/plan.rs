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
fn car_sbend() {
    check_scenario("car-sbend", &[vec![0.0, 0.0], vec![0.1, -0.1]]);
}

#[test]
fn car_wide() {
    check_scenario("car-wide", &[vec![-0.6, 0.6], vec![0.6, -0.6]]);
}

#[test]
fn corridors() {
    check_scenario("corridors", &[vec![0.0, 0.0]]);
}

/// The arrival search's bracket is closed: the arrival is within 10 % (or one coarse step) of
/// an arrival that was tried and failed the tube margins, or of the route bound; the route
/// bound is below every arrival; the margins hold.
#[test]
fn the_arrival_is_near_the_shortest_with_the_margins() {
    for (name, d) in [
        ("rigid-object", vec![0.0, 0.0]),
        ("rigid-object-maze", vec![0.1, -0.1]),
        ("quadrotor-2d", vec![0.0, 0.0]),
    ] {
        let s = scenario(name);
        let p = plan(&s, &d, &PlanSettings::default()).unwrap();
        let below = p
            .probes
            .iter()
            .filter(|q| !q.feasible && q.arrival < p.arrival)
            .map(|q| q.arrival)
            .fold(p.route.bound, f64::max);
        eprintln!(
            "{name}: arrival {:.2} s, largest infeasible below {below:.2} s, route bound {:.2} s, \
             {} probes, {:.3} s",
            p.arrival,
            p.route.bound,
            p.probes.len(),
            p.seconds
        );
        assert!(
            p.arrival <= 1.1 * below + 0.1 + 1e-9,
            "{name}: {} vs {below}",
            p.arrival
        );
        assert!(p.route.bound > 0.0 && p.route.bound < p.arrival, "{name}");
        assert!(p
            .probes
            .iter()
            .any(|q| q.feasible && (q.arrival - p.arrival).abs() < 1e-9));
        // Shorter than the old fixed horizon of 0.8 T_max, by far.
        assert!(p.arrival < 0.5 * 0.8 * s.t_max, "{name}: {}", p.arrival);
    }
}

#[test]
fn a_fixed_arrival_is_kept_and_checked() {
    let s = scenario("rigid-object");
    let fixed = PlanSettings {
        arrival: Some(6.0),
        ..PlanSettings::default()
    };
    let p = plan(&s, &[0.0, 0.0], &fixed).unwrap();
    assert_eq!(p.nominal.steps(), 300);
    assert_eq!(p.probes.len(), 1);
    independent_check(&s, &[0.0, 0.0], &p.nominal.omega);
    // Not a multiple of the coarse step: the coarse factor divides the steps (301 = 7 · 43 has
    // no divisor from 2 to 5, so that program is posed on h itself).
    let odd = PlanSettings {
        arrival: Some(6.02),
        ..PlanSettings::default()
    };
    assert_eq!(plan(&s, &[0.0, 0.0], &odd).unwrap().nominal.steps(), 301);
    for bad in [0.001, 15.5, f64::NAN] {
        let settings = PlanSettings {
            arrival: Some(bad),
            ..PlanSettings::default()
        };
        let e = plan(&s, &[0.0, 0.0], &settings).unwrap_err();
        assert!(matches!(e, PlanError::Settings(_)), "{bad}: {e}");
    }
}

/// Issue 20: never "no valid trajectory was found" alone — which set, where, which passage
/// and which bound.
#[test]
fn a_failure_says_which_set_where_and_which_bound() {
    let s = scenario("corridors");
    let short = PlanSettings {
        arrival: Some(20.0),
        ..PlanSettings::default()
    };
    let e = plan(&s, &[0.0, 0.0], &short).unwrap_err();
    let PlanError::NoArrival(diag) = &e else {
        panic!("{e}")
    };
    let msg = e.to_string();
    eprintln!("{msg}");
    for part in [
        "infeasible: no collision-free trajectory arriving by 20.00 s",
        "Unsafe set ",
        "[[unsafe]] table: box [",
        "m along the ",
        "in the passage between Unsafe sets ",
        "0.500 m wide there",
        "the input is at its bound",
        "a longer --arrival",
    ] {
        assert!(msg.contains(part), "missing {part:?} in: {msg}");
    }
    let playsafe_planner::diagnose::Cause::Collides(c) = &diag.cause else {
        panic!("{msg}")
    };
    assert!(c.clearance <= 0.0 && c.time > 0.0 && c.time < 20.0);
    // Shorter than the route bound: Goal is out of reach along the route.
    let hopeless = PlanSettings {
        horizon: Some(5.0),
        ..PlanSettings::default()
    };
    let msg = plan(&s, &[0.0, 0.0], &hopeless).unwrap_err().to_string();
    for part in [
        "Goal cannot be reached by 5.00 s with 0.6 of the input bound",
        "m long; at the peak acceleration of 0.6 of the input bound (1.200 m/s²) it takes at least",
        "raise T_max",
    ] {
        assert!(msg.contains(part), "missing {part:?} in: {msg}");
    }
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
