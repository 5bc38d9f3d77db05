//! The transforms of `playsafe-plants` are exact: the nonlinear plant driven through its
//! transform by a linear-core input follows the linear core's exact (matrix-exponential)
//! solution, to 1e-9 over 10 s at RK4 step 1e-3 (issue 2, DESIGN.md §2–§3).

use std::path::Path;

use nalgebra::DVector;
use playsafe_flat::{LinearCore, Nominal, Zoh};
use playsafe_plants::sim::{simulate_through_transform, substeps};
use playsafe_plants::{PlantModel, Quadrotor2d, Scenario};

const TOL: f64 = 1e-9;
const HORIZON: f64 = 10.0;
const RK4_STEP: f64 = 1e-3;

fn scenario(name: &str) -> Scenario {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    Scenario::resolve(name, &dir).unwrap()
}

/// A smooth, varied core input sequence held on each step `h`.
fn inputs(h: f64, steps: usize, scale: f64) -> Vec<DVector<f64>> {
    (0..steps)
        .map(|k| {
            let t = k as f64 * h;
            DVector::from_vec(vec![
                scale * (0.7 * t).sin() + 0.3 * scale * (2.3 * t).cos(),
                scale * (0.4 * t + 1.0).cos() - 0.2 * scale,
            ])
        })
        .collect()
}

/// A plant state `x` with its controller's extension state `z`.
type PlantAndExtension = (DVector<f64>, DVector<f64>);

/// Drives the nonlinear plant of `name` from `x0`, `z0` and returns the largest deviation of
/// `q = T(x, z)` from the exact linear-core solution at the grid points, and the run itself.
fn run(
    name: &str,
    x0: DVector<f64>,
    z0: DVector<f64>,
    scale: f64,
) -> (f64, Vec<DVector<f64>>, Vec<PlantAndExtension>) {
    let s = scenario(name);
    let core = LinearCore::for_plant(&s.plant);
    let h = s.h;
    let steps = (HORIZON / h).round() as usize;
    let omega = inputs(h, steps, scale);
    let q0 = s.transform().core_state(&x0, &z0).unwrap();
    let exact = Nominal::propagate(&Zoh::new(&core, h), q0, omega.clone());
    let run = simulate_through_transform(
        s.plant.plant(),
        s.transform(),
        &x0,
        &z0,
        &omega,
        h,
        substeps(h, RK4_STEP),
    )
    .unwrap();
    assert_eq!(run.len(), steps + 1);
    let mut worst: f64 = 0.0;
    for (sample, q_exact) in run.iter().zip(&exact.q) {
        let q = s.transform().core_state(&sample.x, &sample.z).unwrap();
        worst = worst.max((q - q_exact).amax());
    }
    (
        worst,
        exact.q,
        run.into_iter().map(|r| (r.x, r.z)).collect(),
    )
}

#[test]
fn rigid_object_feedback_linearization_is_exact() {
    let s = scenario("rigid-object");
    let mut x0 = s.init.state(&[0.05, -0.07]);
    x0[4] = 0.3; // a non-zero initial angle exercises R(θ)
    x0[5] = -0.4;
    let (worst, _, run) = run("rigid-object", x0, DVector::zeros(0), 1.5);
    assert!(worst < TOL, "max |q - q_exact| = {worst:e}");
    // θ moved: the zero dynamics were really exercised.
    let theta_range = run
        .iter()
        .map(|(x, _)| x[4])
        .fold(0.0f64, |m, t| m.max((t - 0.3).abs()));
    assert!(theta_range > 0.1, "θ moved by {theta_range}");
    eprintln!("rigid object: max deviation {worst:e}");
}

#[test]
fn point_mass_is_its_own_linear_core() {
    let s = scenario("point-mass");
    let x0 = s.init.state(&[-0.1, 0.1]);
    let (worst, _, _) = run("point-mass", x0, DVector::zeros(0), 1.5);
    assert!(worst < TOL, "max |q - q_exact| = {worst:e}");
}

#[test]
fn quadrotor_flat_transform_is_exact_and_xi_recovers_the_state() {
    let s = scenario("quadrotor-2d");
    let PlantModel::Quadrotor2d(quad) = s.plant else {
        panic!()
    };
    let x0 = s.init.state(&[0.2, -0.1]);
    let z0 = s.init.extension.clone();
    let (worst, exact, run) = run("quadrotor-2d", x0, z0, 1.0);
    assert!(worst < TOL, "max |q - q_exact| = {worst:e}");
    // Ξ(q) of the flat trajectory equals the nonlinear state, and the extension state too.
    let mut worst_x: f64 = 0.0;
    let mut min_thrust = f64::INFINITY;
    let mut max_tilt: f64 = 0.0;
    for ((x, z), q) in run.iter().zip(&exact) {
        worst_x = worst_x.max((quad.xi(q).unwrap() - x).amax());
        worst_x = worst_x.max((quad.extension_state(q).unwrap() - z).amax());
        min_thrust = min_thrust.min(z[0]);
        max_tilt = max_tilt.max(x[2].abs());
    }
    assert!(worst_x < TOL, "max |Ξ(q) - x| = {worst_x:e}");
    // The run was a real manoeuvre, not a hover.
    assert!(max_tilt > 0.05, "tilt {max_tilt}");
    assert!(min_thrust > 1.0, "thrust stayed positive: {min_thrust}");
    eprintln!("quadrotor: max |q - q*| {worst:e}, max |Ξ(q) - x| {worst_x:e}");
}

#[test]
fn quadrotor_run_into_free_fall_fails_clearly() {
    // Without wind the hover is straight up; a constant negative vertical snap lowers the
    // required thrust to zero in finite time (≈ 0.7 s) with θ ≡ 0.
    let quad = Quadrotor2d {
        mass: 1.0,
        gravity: 9.81,
        drag: 0.1,
        wind: [0.0, 0.0],
    };
    let x0 = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let z0 = DVector::from_vec(vec![9.81, 0.0]);
    let omega = vec![DVector::from_vec(vec![0.0, -40.0]); 200];
    let Err(err) = simulate_through_transform(&quad, &quad, &x0, &z0, &omega, 0.02, 20) else {
        panic!("the run through free fall was accepted");
    };
    assert!(err.to_string().contains("singular as u1 → 0"), "{err}");
}

#[test]
fn car_flat_transform_is_exact_and_xi_recovers_the_state() {
    let s = scenario("car-sbend");
    let PlantModel::Car(car) = s.plant else {
        panic!()
    };
    let mut x0 = s.init.state(&[0.05, -0.07]);
    x0[2] = 0.4; // a heading off the axes exercises the rotation of (a, δ)
    let (worst, exact, run) = run("car-sbend", x0, DVector::zeros(0), 0.12);
    assert!(worst < TOL, "max |q - q_exact| = {worst:e}");
    // Ξ(q) of the flat trajectory equals the nonlinear state (θ up to whole turns).
    let (mut worst_x, mut turned, mut speeds): (f64, f64, [f64; 2]) =
        (0.0, 0.0, [f64::INFINITY, 0.0]);
    for ((x, _), q) in run.iter().zip(&exact) {
        let xi = car.xi(q).unwrap();
        let dtheta = (xi[2] - x[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        worst_x = worst_x.max((xi[0] - x[0]).abs().max((xi[1] - x[1]).abs()));
        worst_x = worst_x.max(dtheta.abs()).max((xi[3] - x[3]).abs());
        turned = turned.max((x[2] - 0.4).abs());
        speeds = [speeds[0].min(x[3]), speeds[1].max(x[3])];
    }
    assert!(worst_x < TOL, "max |Ξ(q) - x| = {worst_x:e}");
    // A real manoeuvre inside the speed band: the heading turned and the speed changed.
    assert!(turned > 0.3, "heading moved by {turned}");
    assert!(
        speeds[0] >= car.speed[0] && speeds[1] <= car.speed[1] && speeds[1] - speeds[0] > 0.1,
        "{speeds:?}"
    );
    eprintln!("car: max |q - q*| {worst:e}, max |Ξ(q) - x| {worst_x:e}, speeds {speeds:?}");
}
