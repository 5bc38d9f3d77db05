//! # playsafe-planner
//!
//! Valid nominal trajectories for a scenario, planned for certification (DESIGN.md §2, §2.1):
//!
//! 1. [`global`]: a grid search (A*) in the 2-D output space finds a collision-free path from
//!    the start's output to Goal, keeping to the middle of corridors;
//! 2. [`scp`]: sequential second-order-cone programming on the linear core (Clarabel) turns the
//!    path into a dynamically exact nominal `(q*, ω*)`: exact ZOH dynamics, the input bound as
//!    a cone on a fraction of the bound, Goal as a terminal cone, Unsafe sets by linearised
//!    signed distances, maximising the clearance the tube will need;
//! 3. [`plan`] validates the result by re-simulating the **nonlinear** plant through its
//!    transform ([`playsafe_plants::rollout`]) before returning it.

pub mod conic;
pub mod global;
pub mod scp;
pub mod sweep;

use nalgebra::DVector;
use playsafe_flat::{LinearCore, Nominal};
use playsafe_plants::geometry::Point;
use playsafe_plants::rollout::{rollout, Drive, Rollout, StopAt};
use playsafe_plants::{Scenario, TransformError};
use serde::Serialize;

pub use global::{GlobalError, GlobalPath, GlobalSettings};
pub use scp::{ScpError, ScpResult};

/// The planner's name as recorded in datasets.
pub const PLANNER_NAME: &str = "playsafe-planner/astar-scp";

/// What the convex stage maximises or minimises.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Maximise the smallest clearance to Unsafe (weighted by `e^{−α₀ t}`) plus the goal
    /// margin: the widest room for a tube (DESIGN.md §2.1). The default.
    Clearance,
    /// Minimise input energy `Σ ‖ω_k‖² h` once a collision-free iterate is found, keeping
    /// half its clearance (at most 0.02 m) and half its goal margin: smooth, lazy trajectories
    /// that may pass close to obstacles, for comparison.
    Energy,
}

/// Settings of one plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanSettings {
    /// The objective.
    pub objective: Objective,
    /// Fraction of the input bound the nominal may use (default 0.6), leaving the rest to the
    /// tube's feedback (DESIGN.md §2.1, `ρ_u`).
    pub input_fraction: f64,
    /// Planning horizon in seconds; default `0.8 T_max`. The nominal ends deep in Goal then.
    pub horizon: Option<f64>,
    /// `α₀` of the clearance weight `e^{−α₀ t}`: with a shrinking tube (α > 0), early
    /// clearance matters more than late clearance. Default 0.
    pub clearance_decay: f64,
    /// Weight of the goal margin against the clearance (default 1).
    pub goal_weight: f64,
    /// Weight of the input energy in the `Clearance` objective (default 1e−3).
    pub energy_weight: f64,
    /// Most SCP iterations (default 25).
    pub max_iterations: usize,
    /// SCP stops when no output moves by more than this (m, default 1e−4).
    pub tolerance: f64,
    /// Largest RK4 step of the validating re-simulation (default 1e−3 s).
    pub rk4_step: f64,
    /// The grid search's settings.
    #[serde(skip)]
    pub global: GlobalSettings,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            objective: Objective::Clearance,
            input_fraction: 0.6,
            horizon: None,
            clearance_decay: 0.0,
            goal_weight: 1.0,
            energy_weight: 1e-3,
            max_iterations: 25,
            tolerance: 1e-4,
            rk4_step: 1e-3,
            global: GlobalSettings::default(),
        }
    }
}

/// A validated plan.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The Init offset `d` planned from.
    pub d: Vec<f64>,
    /// The nominal `(q*, ω*)` of the linear core.
    pub nominal: Nominal,
    /// The grid search's waypoints in output space.
    pub waypoints: Vec<Point>,
    /// What the convex stage reached.
    pub scp: ScpResult,
    /// The validating nonlinear re-simulation (with its substep checks).
    pub rollout: Rollout,
    /// Largest `|q_rollout − q*|` at the samples: how exactly the nonlinear plant follows.
    pub tracking_error: f64,
}

/// Why no valid plan was found from a start.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The start is not in Init.
    #[error("the offset {0:?} is outside Init")]
    OutsideInit(Vec<f64>),
    /// The settings make no sense.
    #[error("bad planner settings: {0}")]
    Settings(String),
    /// The initial state is outside the transform's domain.
    #[error("the initial state cannot be mapped to the linear core: {0}")]
    Transform(#[from] TransformError),
    /// No path in output space (e.g. Goal walled off).
    #[error("infeasible: {0}")]
    Global(#[from] GlobalError),
    /// The convex stage failed.
    #[error("infeasible: {0}")]
    Scp(#[from] ScpError),
    /// The plan failed the nonlinear re-simulation.
    #[error("the planned trajectory fails its nonlinear re-simulation: {0}")]
    Invalid(String),
}

/// Plans from the Init offset `d` and validates the plan on the nonlinear plant.
pub fn plan(scenario: &Scenario, d: &[f64], settings: &PlanSettings) -> Result<Plan, PlanError> {
    if !scenario.init.contains(d) {
        return Err(PlanError::OutsideInit(d.to_vec()));
    }
    if !(settings.input_fraction > 0.0 && settings.input_fraction <= 1.0) {
        return Err(PlanError::Settings(format!(
            "input fraction {} must be in (0, 1]",
            settings.input_fraction
        )));
    }
    if settings.max_iterations == 0 {
        return Err(PlanError::Settings(
            "max_iterations must be at least 1".into(),
        ));
    }
    let horizon = settings.horizon.unwrap_or(0.8 * scenario.t_max);
    if !(horizon > 0.0 && horizon <= scenario.t_max + 1e-9) {
        return Err(PlanError::Settings(format!(
            "horizon {horizon} s must be positive and at most T_max = {} s",
            scenario.t_max
        )));
    }
    let steps = ((horizon / scenario.h).round() as usize).clamp(1, scenario.max_steps());
    let core = LinearCore::for_plant(&scenario.plant);
    let transform = scenario.transform();
    let x0 = scenario.init.state(d);
    let q0 = transform.core_state(&x0, &scenario.init.extension)?;
    let y0 = {
        let y = &core.cy * &q0;
        [y[0], y[1]]
    };
    let path = global::find_path(&scenario.unsafe_sets, &scenario.goal, y0, &settings.global)?;
    let guess = time_along(&path.points, steps);
    let scp = scp::optimise(scenario, &core, &q0, steps, guess, settings)?;
    let nominal = Nominal::new(&core, scenario.h, scp.q.clone(), scp.omega.clone())
        .map_err(|e| PlanError::Invalid(e.to_string()))?;
    let run = rollout(
        scenario,
        d,
        Drive::Core(&nominal.omega),
        settings.rk4_step,
        StopAt::InputsEnd,
    )
    .map_err(PlanError::Invalid)?;
    run.is_valid(scenario).map_err(PlanError::Invalid)?;
    if !run.ends_in_goal(scenario) {
        return Err(PlanError::Invalid("does not end in Goal".into()));
    }
    let tracking_error = run.tracking_error(&nominal.q);
    Ok(Plan {
        d: d.to_vec(),
        nominal,
        waypoints: path.points,
        scp,
        rollout: run,
        tracking_error,
    })
}

/// `steps + 1` points along a polyline, timed by the smooth profile `3s² − 2s³` of arc
/// length (starting and ending slowly), as the first linearisation points.
fn time_along(points: &[Point], steps: usize) -> Vec<Point> {
    let seg: Vec<f64> = points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .collect();
    let total: f64 = seg.iter().sum();
    (0..=steps)
        .map(|k| {
            let s = k as f64 / steps as f64;
            let mut target = total * s * s * (3.0 - 2.0 * s);
            for (i, &len) in seg.iter().enumerate() {
                if target <= len || i + 1 == seg.len() {
                    let f = if len > 0.0 {
                        (target / len).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (a, b) = (points[i], points[i + 1]);
                    return [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
                }
                target -= len;
            }
            points.first().copied().unwrap_or([0.0, 0.0])
        })
        .collect()
}

/// Initial offsets for a batch: an `n × n` grid over Init's bounding box (points outside a
/// disk Init are dropped), or `count` uniform samples from a seeded generator.
pub fn grid_offsets(scenario: &Scenario, n: usize) -> Vec<Vec<f64>> {
    let (lo, hi) = init_box(scenario);
    let p = lo.len();
    let axis = |i: usize, j: usize| {
        if n == 1 {
            (lo[i] + hi[i]) / 2.0
        } else {
            lo[i] + (hi[i] - lo[i]) * j as f64 / (n - 1) as f64
        }
    };
    let total = n.pow(p as u32);
    (0..total)
        .map(|mut idx| {
            (0..p)
                .map(|i| {
                    let j = idx % n;
                    idx /= n;
                    axis(i, j)
                })
                .collect::<Vec<f64>>()
        })
        .filter(|d| scenario.init.contains(d))
        .collect()
}

/// The bounding box of Init's domain `D`.
pub fn init_box(scenario: &Scenario) -> (Vec<f64>, Vec<f64>) {
    match &scenario.init.domain {
        playsafe_plants::InitDomain::Box { lower, upper } => (lower.clone(), upper.clone()),
        playsafe_plants::InitDomain::Disk { center, radius } => (
            center.iter().map(|c| c - radius).collect(),
            center.iter().map(|c| c + radius).collect(),
        ),
    }
}

/// `count` offsets drawn uniformly from Init's domain `D` by a ChaCha8 generator seeded with
/// `seed` (reproducible on every platform; rejection sampling for a disk Init).
pub fn random_offsets(scenario: &Scenario, count: usize, seed: u64) -> Vec<Vec<f64>> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = init_box(scenario);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let d: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(a, b)| rng.gen_range(*a..=*b))
            .collect();
        if scenario.init.contains(&d) {
            out.push(d);
        }
    }
    out
}

/// A convenience: the nominal's largest core input `max_k ‖ω*_k‖`.
pub fn peak_input(omega: &[DVector<f64>]) -> f64 {
    omega.iter().map(|w| w.norm()).fold(0.0, f64::max)
}
