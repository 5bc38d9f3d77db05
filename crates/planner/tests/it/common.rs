//! An independent re-simulation of a nominal on the nonlinear plant (not the planner's
//! numbers, nor `plants::rollout`): RK4 at h/20 through the transform, with outputs and plant
//! inputs checked every h/10.

use nalgebra::DVector;
use playsafe_plants::sim::simulate_through_transform;
use playsafe_plants::Scenario;

/// What the re-simulation measured.
#[allow(dead_code)]
pub struct Check {
    /// Smallest distance from the output to Unsafe, every h/10.
    pub clearance: f64,
    /// Smallest input margin, every h/10.
    pub input_margin: f64,
    /// First grid sample in Goal.
    pub goal_step: usize,
}

/// Re-simulates the core inputs `omega` from `x0(d)` and panics on anything the scenario
/// forbids: leaving the transform's domain, entering Unsafe, exceeding the input bound, not
/// reaching Goal at a grid sample by `T_max`.
#[allow(dead_code)]
pub fn independent_check(s: &Scenario, d: &[f64], omega: &[DVector<f64>]) -> Check {
    const FINE: usize = 10;
    let fine: Vec<DVector<f64>> = omega
        .iter()
        .flat_map(|w| std::iter::repeat_n(w.clone(), FINE))
        .collect();
    let x0 = s.init.state(d);
    let run = simulate_through_transform(
        s.plant.plant(),
        s.transform(),
        &x0,
        &s.init.extension,
        &fine,
        s.h / FINE as f64,
        2,
    )
    .expect("the nominal stays in the transform's domain");
    let out = s.plant.plant().output_coords();
    let mut clearance = f64::INFINITY;
    let mut input_margin = f64::INFINITY;
    let mut goal = None;
    for (i, sample) in run.iter().enumerate() {
        let y = [sample.x[out[0]], sample.x[out[1]]];
        // The transform's domain at every fine sample (the car's speed band, the quadrotor's
        // positive thrust).
        if let Err(e) = s.transform().core_state(&sample.x, &sample.z) {
            panic!(
                "leaves the transform's domain at t = {:.3} s: {e}",
                i as f64 * s.h / FINE as f64
            );
        }
        if goal.is_none() {
            clearance = clearance.min(s.clearance(y));
        }
        if let Some(w) = fine.get(i) {
            let (u, _) = s.transform().plant_input(&sample.x, &sample.z, w).unwrap();
            input_margin = input_margin.min(s.input.margin(u.as_slice()));
        }
        if i % FINE == 0 && goal.is_none() && s.goal.contains(y) {
            goal = Some(i / FINE);
        }
    }
    let goal_step = goal.expect("reaches Goal at a sample");
    assert!(goal_step as f64 * s.h <= s.t_max, "reaches Goal by T_max");
    assert!(
        clearance > 0.0,
        "never enters Unsafe before Goal: clearance {clearance}"
    );
    assert!(
        input_margin >= 0.0,
        "keeps the input bound: margin {input_margin}"
    );
    Check {
        clearance,
        input_margin,
        goal_step,
    }
}
