//! The nonlinear plant (RK4 in Rust, as the sampled loop integrates it, no disturbance) flown
//! under the compiled controller (C, and the Rust crate) — `ps_select` once, `ps_step` at every sample, the input
//! held — from Init's corners: never in Unsafe, in Goal at the goal step, the input bound kept;
//! and the same samples as the Rust sampled loop (`SampledLoop::run_traced` at `D = E = 0`).

use nalgebra::DVector;
use playsafe_certify::sampled_loop::{Exposure, Family, NoiseKind, SampledLoop};
use playsafe_plants::{InitDomain, Scenario};

use crate::common::*;

/// Init's corners (a disk's four axis points).
fn corners(s: &Scenario) -> Vec<Vec<f64>> {
    match &s.init.domain {
        InitDomain::Box { lower, upper } => vec![
            vec![lower[0], lower[1]],
            vec![upper[0], lower[1]],
            vec![lower[0], upper[1]],
            vec![upper[0], upper[1]],
        ],
        InitDomain::Disk { center, radius } => vec![
            vec![center[0] - radius, center[1]],
            vec![center[0] + radius, center[1]],
            vec![center[0], center[1] - radius],
            vec![center[0], center[1] + radius],
        ],
    }
}

#[derive(Default)]
struct Flight {
    samples: Vec<DVector<f64>>,
    violations: Vec<String>,
    min_clearance: f64,
    goal_depth: f64,
    min_input_margin: f64,
}

/// Flies `x0` under the compiled controller with `sub` RK4 sub-steps per period.
fn fly(lib: &Lib, s: &Scenario, x0: &DVector<f64>, sub: usize) -> Flight {
    let plant = s.plant.plant();
    let oc = plant.output_coords();
    let out = |x: &DVector<f64>| [x[oc[0]], x[oc[1]]];
    let mut f = Flight {
        min_clearance: f64::INFINITY,
        min_input_margin: f64::INFINITY,
        ..Flight::default()
    };
    let (rc, traj) = lib.select(x0.as_slice());
    if rc != PS_OK {
        f.violations.push(format!("ps_select returned {rc}"));
        return f;
    }
    let traj = traj.expect("traj");
    let kg = lib.goal_step(traj);
    let dt = s.h / sub as f64;
    let mut x = x0.clone();
    for k in 0..kg {
        f.samples.push(x.clone());
        let (rc, u) = lib.step(traj, k, x.as_slice());
        if rc != PS_OK {
            f.violations
                .push(format!("ps_step({traj}, {k}) returned {rc}"));
            return f;
        }
        let margin = s.input.margin(&u);
        f.min_input_margin = f.min_input_margin.min(margin);
        if !(margin >= 0.0) {
            f.violations
                .push(format!("input {u:?} out of bound at k = {k}"));
        }
        let u = DVector::from_vec(u);
        for _ in 0..sub {
            let k1 = plant.dynamics(&x, &u);
            let k2 = plant.dynamics(&(&x + &k1 * (dt / 2.0)), &u);
            let k3 = plant.dynamics(&(&x + &k2 * (dt / 2.0)), &u);
            let k4 = plant.dynamics(&(&x + &k3 * dt), &u);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
            let y = out(&x);
            if let Some(i) = s.unsafe_sets.iter().position(|r| r.contains(y)) {
                f.violations.push(format!("in Unsafe set {i} on step {k}"));
            }
            f.min_clearance = f.min_clearance.min(s.clearance(y));
        }
    }
    f.samples.push(x.clone());
    f.goal_depth = s.goal.depth(out(&x));
    if !s.goal.contains(out(&x)) {
        f.violations
            .push(format!("not in Goal at the goal step {kg}"));
    }
    f
}

#[test]
fn the_generated_controllers_fly_init_corners_without_violation() {
    for (path, lang) in cases() {
        let (lib, cert, s) = Lib::of(&path, lang);
        let lp = SampledLoop::new(&cert, &s, 20).expect("sampled loop");
        let sub = lp.substeps();
        let name = format!("{} ({lang:?})", path.file_name().unwrap().to_string_lossy());
        for d in corners(&s) {
            let x0 = s.init.state(&d);
            let f = fly(&lib, &s, &x0, sub);
            assert!(
                f.violations.is_empty(),
                "{name} from {d:?}: {:?}",
                f.violations
            );
            println!(
                "{name} from d = {d:?}: 0 violations, {} samples, min clearance {:.4}, \
                 goal depth {:.4}, min input margin {:.4}",
                f.samples.len() - 1,
                f.min_clearance,
                f.goal_depth,
                f.min_input_margin
            );
            // The Rust sampled loop, unperturbed, visits the same samples.
            let exposure = Exposure {
                family: Family::Random,
                disturbance: 0.0,
                noise: NoiseKind::Random,
                state_error: 0.0,
                seed: 1,
            };
            let (run, samples) = lp.run_traced(&d, &exposure, true);
            assert!(
                run.run.violation.is_none(),
                "{name}: Rust run {:?}",
                run.run.violation
            );
            assert_eq!(samples.len(), f.samples.len(), "{name}");
            for (a, b) in f.samples.iter().zip(&samples) {
                let rel = (a - b).amax() / b.amax().max(f64::MIN_POSITIVE);
                assert!(rel <= 1e-12, "{name}: C-flown {a} vs Rust-flown {b}");
            }
        }
    }
}
