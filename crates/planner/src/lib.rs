//! # playsafe-planner
//!
//! Valid nominal trajectories for a scenario, planned for certification (DESIGN.md §2, §2.1):
//!
//! 1. [`global`]: a grid search (A*) in the 2-D output space finds a collision-free path from
//!    the start's output to Goal, keeping to the middle of corridors;
//! 2. [`profile`]: the route is timed — the *route bound* on the arrival time, and a speed
//!    profile (corners slowed to what the input fraction can turn) that times the first
//!    linearisation points;
//! 3. [`arrival`]: on a coarse grid (0.1 s), a search over the arrival time finds a
//!    near-shortest one (within 10 %) that keeps the tube's margins, each probe a run of the
//!    convex stage;
//! 4. [`scp`], the convex stage: sequential second-order-cone programming on the linear core (Clarabel), which
//!    turns the path into a dynamically exact nominal `(q*, ω*)`: exact ZOH dynamics, the input
//!    bound as a cone on a fraction of the bound, Goal as a terminal cone, Unsafe sets by
//!    linearised signed distances, maximising the clearance the tube will need; the chosen
//!    coarse nominal is lifted to the scenario's step `h` (exactly) and refined there;
//! 5. [`plan`] validates the result by re-simulating the **nonlinear** plant through its
//!    transform ([`playsafe_plants::rollout`]) before returning it. When no plan exists,
//!    [`diagnose`] says where and why (which Unsafe set, where on the route, which bound).

pub mod arrival;
pub mod conic;
pub mod diagnose;
pub mod global;
mod kinds;
pub mod profile;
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
    /// The latest arrival the search may choose, in seconds; default `0.8 T_max`.
    pub horizon: Option<f64>,
    /// A fixed arrival time in seconds (no search): the nominal ends in Goal then. Default
    /// `None`: the near-shortest arrival with the tube margins ([`arrival`]) for the
    /// `Clearance` objective, the horizon for `Energy` (a lazy plan takes its time).
    pub arrival: Option<f64>,
    /// The search's tolerance: the arrival is within this fraction of the shortest feasible
    /// one the search can find (default 0.1).
    pub arrival_tolerance: f64,
    /// The tube margins a probe must keep, as a fraction of the route's clearance (at most
    /// 1 m) and of the depth of its end in Goal (default 0.5).
    pub margin_fraction: f64,
    /// Step of the coarse grid in seconds (default 0.1; rounded to a multiple of `h`, `h` or
    /// less: no coarse grid).
    pub coarse_step: f64,
    /// Most SCP iterations of the refinement on the fine grid (default 1; 0: the lifted
    /// coarse nominal as it is).
    pub refine_iterations: usize,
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
            arrival: None,
            arrival_tolerance: 0.1,
            margin_fraction: 0.5,
            coarse_step: 0.1,
            refine_iterations: 1,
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
    /// The arrival time (s): the nominal's last sample, in Goal.
    pub arrival: f64,
    /// The route's length to Goal, its peak acceleration and the route bound.
    pub route: RouteSummary,
    /// The arrival search's probes (one, at the fixed arrival, under `--arrival`).
    pub probes: Vec<arrival::Probe>,
    /// Wall-clock seconds of the whole plan.
    pub seconds: f64,
}

/// The route's timing as reported with a plan ([`profile`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RouteSummary {
    /// Length of the grid search's route up to Goal (m).
    pub length: f64,
    /// The input fraction's peak acceleration (m/s²).
    pub peak_acceleration: f64,
    /// The route bound `T_route` (s): the shortest time of the route at that acceleration.
    pub bound: f64,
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
    /// No arrival up to the horizon gives a collision-free plan: where and why.
    #[error("infeasible: {0}")]
    NoArrival(Box<diagnose::Diagnosis>),
    /// The plan failed the nonlinear re-simulation.
    #[error("the planned trajectory fails its nonlinear re-simulation: {0}")]
    Invalid(String),
}

/// Plans from the Init offset `d` and validates the plan on the nonlinear plant.
pub fn plan(scenario: &Scenario, d: &[f64], settings: &PlanSettings) -> Result<Plan, PlanError> {
    let started = std::time::Instant::now();
    if !scenario.init.contains(d) {
        return Err(PlanError::OutsideInit(d.to_vec()));
    }
    check_settings(scenario, settings)?;
    let horizon = settings.horizon.unwrap_or(0.8 * scenario.t_max);
    let core = LinearCore::for_plant(&scenario.plant);
    let transform = scenario.transform();
    let x0 = scenario.init.state(d);
    let q0 = transform.core_state(&x0, &scenario.init.extension)?;
    let y0 = {
        let y = &core.cy * &q0;
        [y[0], y[1]]
    };
    let path = global::find_path(&scenario.unsafe_sets, &scenario.goal, y0, &settings.global)?;
    let (peak, every) =
        profile::accelerations(scenario, settings.input_fraction).map_err(PlanError::Settings)?;
    // The profile turns and speeds up with half of what every direction allows: room for the
    // drift and for the turns the polyline's corners do not show.
    let timing = profile::RouteTiming::new(
        &path.points,
        profile::start_velocity(&core, &q0),
        peak,
        every / 2.0,
        every / 2.0,
        &scenario.unsafe_sets,
        &scenario.goal,
    );
    let target = path.points.last().copied().unwrap_or(y0);
    let f = settings.margin_fraction;
    let margins = (
        f * path.room.min(1.0),
        f * scenario.goal.depth(target).max(0.0),
    );
    let problem = arrival::Problem {
        scenario,
        core: &core,
        q0: &q0,
        settings,
        timing: &timing,
        margins,
    };
    // The coarse step, a multiple of h, and never longer than the horizon itself.
    let factor = ((settings.coarse_step / scenario.h).round() as usize)
        .min((horizon / scenario.h + 1e-9).floor() as usize)
        .max(1);
    // A lazy (energy) plan takes the whole horizon unless told otherwise.
    let fixed = match settings.objective {
        Objective::Clearance => settings.arrival,
        Objective::Energy => Some(settings.arrival.unwrap_or(horizon)),
    };
    let coarse = match fixed {
        Some(t) => {
            let steps = ((t / scenario.h).round() as usize).clamp(1, scenario.max_steps());
            problem.fixed(steps, factor)
        }
        None => problem.shortest(horizon, factor),
    };
    let coarse = coarse.map_err(|e| {
        PlanError::NoArrival(Box::new(diagnose::Diagnosis::new(
            scenario, &path, &timing, settings, e,
        )))
    })?;
    let scp = problem.refine(&coarse);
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
        arrival: nominal.steps() as f64 * scenario.h,
        nominal,
        waypoints: path.points,
        scp,
        rollout: run,
        tracking_error,
        route: RouteSummary {
            length: timing.length_to_goal,
            peak_acceleration: timing.peak_acceleration,
            bound: timing.bound,
        },
        probes: coarse.probes,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Every setting in its range (the CLI checks the same before any work).
fn check_settings(scenario: &Scenario, settings: &PlanSettings) -> Result<(), PlanError> {
    let bad = |m: String| Err(PlanError::Settings(m));
    if !(settings.input_fraction > 0.0 && settings.input_fraction <= 1.0) {
        return bad(format!(
            "input fraction {} must be in (0, 1]",
            settings.input_fraction
        ));
    }
    if settings.max_iterations == 0 {
        return bad("max_iterations must be at least 1".into());
    }
    let horizon = settings.horizon.unwrap_or(0.8 * scenario.t_max);
    if !(horizon > 0.0 && horizon <= scenario.t_max + 1e-9) {
        return bad(format!(
            "horizon {horizon} s must be positive and at most T_max = {} s",
            scenario.t_max
        ));
    }
    if let Some(t) = settings.arrival {
        if !(t >= scenario.h && t <= scenario.t_max + 1e-9) {
            return bad(format!(
                "arrival {t} s must be at least h = {} s and at most T_max = {} s",
                scenario.h, scenario.t_max
            ));
        }
    }
    if !(settings.arrival_tolerance > 0.0 && settings.arrival_tolerance.is_finite()) {
        return bad(format!(
            "arrival tolerance {} must be positive",
            settings.arrival_tolerance
        ));
    }
    if !(settings.margin_fraction >= 0.0 && settings.margin_fraction <= 1.0) {
        return bad(format!(
            "margin fraction {} must be in [0, 1]",
            settings.margin_fraction
        ));
    }
    if !(settings.coarse_step >= 0.0 && settings.coarse_step.is_finite()) {
        return bad(format!(
            "coarse step {} must be a finite number ≥ 0",
            settings.coarse_step
        ));
    }
    Ok(())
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
