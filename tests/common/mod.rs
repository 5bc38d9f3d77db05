//! Shared by the end-to-end tests: an independent re-simulation of a nominal on the nonlinear
//! plant (not the planner's numbers, nor `plants::rollout`): RK4 at h/20 through the transform,
//! with outputs and plant inputs checked every h/10.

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

/// What [`closed_loop`] measured.
#[allow(dead_code)]
pub struct ClosedLoop {
    /// Largest `‖Ξ⁻¹(x, z) − q̄(t)‖_∞` over the run: the nonlinear plant against the flat
    /// (linear-core) prediction of the tube's centre, from the nominal's own start.
    pub max_core_error: f64,
    /// Smallest distance of the output to Unsafe.
    pub clearance: f64,
}

/// Closes the loop on the nonlinear plant from offset `d` with the certified controller, its
/// dynamic form `(u, dz/dt)` (RK4 at h/10 on the plant and the controller state `z` together),
/// and panics unless the run is safe, keeps the input bound and is in Goal at the goal step.
#[allow(dead_code)]
pub fn closed_loop(s: &Scenario, cert: &playsafe_certify::Certificate, d: [f64; 2]) -> ClosedLoop {
    let x0 = s.init.state(&d);
    let c = playsafe_certify::Controller::from_certificate(cert, s, &x0)
        .unwrap_or_else(|e| panic!("{}: {d:?}: {e}", s.name));
    let goal_step = cert.trajectories[c.trajectory()].goal_step;
    let sub = 10;
    let dt = s.h / sub as f64;
    let plant = s.plant.plant();
    let (n, ne) = (plant.state_dim(), s.transform().extension_dim());
    let out = plant.output_coords();
    let mut xz = DVector::zeros(n + ne);
    xz.rows_mut(0, n).copy_from(&x0);
    xz.rows_mut(n, ne).copy_from(&c.initial_extension());
    let split = |v: &DVector<f64>| (v.rows(0, n).into_owned(), v.rows(n, ne).into_owned());
    let mut report = ClosedLoop {
        max_core_error: 0.0,
        clearance: f64::INFINITY,
    };
    for i in 0..goal_step * sub {
        let (k, j) = (i / sub, i % sub);
        let t = i as f64 * dt;
        let s0 = j as f64 * dt;
        let (x, z) = split(&xz);
        let (u, _) = c.dynamic_input_at(k, s0, &x, &z).unwrap();
        assert!(
            s.input.margin(u.as_slice()) >= 0.0,
            "{}: input {u} outside the bound at t = {t} from {d:?}",
            s.name
        );
        let q = s.transform().core_state(&x, &z).unwrap();
        let qbar = c.nominal_at(k, s0).0;
        report.max_core_error = report.max_core_error.max((q - qbar).amax());
        // Classic RK4 with the controller evaluated at each stage's own time: q̄(t) moves
        // within a substep, so freezing t would perturb the loop by K q̄' dt.
        let field = |tau: f64, v: &DVector<f64>| {
            let (x, z) = split(v);
            let (u, dz) = c.dynamic_input_at(k, tau, &x, &z).unwrap();
            let mut f = DVector::zeros(n + ne);
            f.rows_mut(0, n).copy_from(&plant.dynamics(&x, &u));
            f.rows_mut(n, ne).copy_from(&dz);
            f
        };
        let k1 = field(s0, &xz);
        let k2 = field(s0 + dt / 2.0, &(&xz + &k1 * (dt / 2.0)));
        let k3 = field(s0 + dt / 2.0, &(&xz + &k2 * (dt / 2.0)));
        let k4 = field(s0 + dt, &(&xz + &k3 * dt));
        xz += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        let y = [xz[out[0]], xz[out[1]]];
        report.clearance = report.clearance.min(s.clearance(y));
        assert!(
            s.clearance(y) > 0.0,
            "{}: safe at t = {t} from {d:?}",
            s.name
        );
    }
    let y = [xz[out[0]], xz[out[1]]];
    assert!(
        s.goal.contains(y),
        "{}: in Goal at the goal step from {d:?}: {y:?}",
        s.name
    );
    report
}
