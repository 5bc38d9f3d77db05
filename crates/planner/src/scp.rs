//! The convex stage: sequential second-order-cone programming on the linear core
//! (DESIGN.md §2, §2.1).
//!
//! Decision variables are the nominal states `q_0 … q_K` and inputs `ω_0 … ω_{K−1}` of the
//! linear core on a [`Stage`]'s time grid (step `h_s`, a multiple of the scenario's `h`), tied
//! by the exact ZOH dynamics `q_{k+1} = Φ(h_s) q_k + Γ(h_s)(B ω_k + c)`. Each iteration
//! linearises the signed distance to every nearby Unsafe set around the previous iterate's
//! outputs (a separating half-plane per set and time point, at every sample and at the midpoint
//! of every step), which is an *inner* approximation of the free space: every iterate that
//! satisfies it is collision-free at those time points. The objective maximises the smallest
//! (optionally time-weighted) clearance `τ` and the goal margin `τ_g`, so that the tube built
//! around the nominal can be wide (DESIGN.md §2.1: `ρ_y` is the minimum clearance). Input
//! bounds are cones on a chosen fraction of the bound, leaving authority to the feedback.
//!
//! A nominal on a coarse stage is also an exact nominal on the fine grid: its inputs, held for
//! `h_s`, are the fine grid's inputs repeated (`crate::arrival::Problem::refine` lifts it and
//! polishes it there).

pub(crate) mod constraints;

use nalgebra::DVector;
use playsafe_flat::{LinearCore, Zoh};
use playsafe_plants::geometry::Point;
use playsafe_plants::Scenario;

use crate::conic::{ConicProgram, SolveError};
use crate::{Objective, PlanSettings};
use constraints::{build, output_value, point_guess, Iterate, Layout};

/// An Unsafe set enters a time point's constraints once some iterate's output at that point
/// came within this distance of it, and stays in (the active sets only grow, so the iteration
/// cannot cycle between including and dropping a set).
const PRUNE_DISTANCE: f64 = 0.75;

/// Cap on the clearance objective, so that a scenario without nearby obstacles stays bounded.
const TAU_CAP: f64 = 1.0;

/// Slack (m) on the trust-region pruning of [`Active::Binding`]: covers the midpoints, which
/// the trust region on the samples bounds only up to the input's `h²/8` effect.
const BINDING_SLACK: f64 = 0.01;

/// The time grid one program is posed on: its step and the exact ZOH flows of a step and of
/// half a step (for the midpoint constraints).
#[derive(Clone, Debug)]
pub struct Stage {
    /// The step `h_s` in seconds.
    pub h: f64,
    /// `Φ(h_s)`, `Γ(h_s)B`, `Γ(h_s)c`.
    pub zoh: Zoh,
    /// The same over `h_s / 2`.
    pub half: Zoh,
}

impl Stage {
    /// The stage of step `h` on `core`.
    pub fn new(core: &LinearCore, h: f64) -> Self {
        Self {
            h,
            zoh: Zoh::new(core, h),
            half: Zoh::new(core, h / 2.0),
        }
    }
}

/// Which Unsafe sets constrain which time points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Active {
    /// A set enters once an iterate came within 0.75 m of it at that point and stays in (no
    /// trust region needed: the iteration may move far).
    Grow,
    /// Under a trust region `δ` (required): a set enters a point when its distance from the
    /// linearisation point is below `τ_ub w_p + δ + 0.01`, with `τ_ub = min_p (c_p + δ)/w_p`
    /// an upper bound of the program's `τ` (`c_p` the point's clearance, `w_p` its weight
    /// `e^{−α₀ t}`): the sets left out cannot bind, so the pruned program has the full one's
    /// optimum. Re-decided every iteration.
    Binding,
}

/// Options of one [`optimise`] run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScpOptions {
    /// Most iterations.
    pub max_iterations: usize,
    /// A box `|y_k − ȳ_k|∞ ≤ δ` on every sample's output around the previous iterate.
    pub trust: Option<f64>,
    /// How sets are made active.
    pub active: Active,
    /// The energy phase's floors on `(τ, τ_g)`, if already in it (the fine refinement of an
    /// `Energy` plan starts there).
    pub floor: Option<(f64, f64)>,
    /// Stop at the first iterate whose exact clearance and goal margin reach these (a probe of
    /// the arrival search only asks whether a time is feasible) — and give up once the
    /// linearised objective has settled below them.
    pub stop_at: Option<(f64, f64)>,
}

impl ScpOptions {
    /// Up to `max_iterations` iterations to convergence: no trust region, sets made active as
    /// iterates come near ([`Active::Grow`]), no floors, no early stop.
    pub fn converge(max_iterations: usize) -> Self {
        Self {
            max_iterations,
            trust: None,
            active: Active::Grow,
            floor: None,
            stop_at: None,
        }
    }
}

/// Where an iterate comes closest to Unsafe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Time from the start, seconds.
    pub time: f64,
    /// The output there.
    pub position: Point,
    /// Index of the nearest Unsafe set (`None` without Unsafe sets).
    pub set: Option<usize>,
    /// The exact clearance there (negative: inside the set).
    pub clearance: f64,
}

/// The result of the convex stage.
#[derive(Clone, Debug, PartialEq)]
pub struct ScpResult {
    /// `q*_0 … q*_K`.
    pub q: Vec<DVector<f64>>,
    /// `ω*_0 … ω*_{K−1}`.
    pub omega: Vec<DVector<f64>>,
    /// Smallest exact clearance of the outputs at samples and step midpoints.
    pub clearance: f64,
    /// Goal margin of the last output (`r_goal − ‖y_K − c‖` for a disk).
    pub goal_margin: f64,
    /// Where the clearance is smallest.
    pub closest: Closest,
    /// SCP iterations run in all.
    pub iterations: usize,
    /// Total Clarabel time over all iterations, seconds.
    pub solver_time: f64,
    /// The energy phase's floors, when it was reached.
    pub floor: Option<(f64, f64)>,
}

/// Why the convex stage failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScpError {
    /// The convex program of one iteration was not solved.
    #[error("SCP iteration {iteration}: {source}")]
    Solver {
        /// 1-based iteration.
        iteration: usize,
        /// What Clarabel said.
        source: SolveError,
    },
    /// The iterations ended with outputs touching Unsafe.
    #[error(
        "after {iterations} SCP iterations the best trajectory still comes within {clearance:.4} m \
         of Unsafe (needs > 0)",
        iterations = best.iterations,
        clearance = best.clearance
    )]
    Collides {
        /// The best iterate (its `closest` says where it collides).
        best: Box<ScpResult>,
    },
    /// A combination of plant and input bound the planner cannot express.
    #[error("unsupported: {0}")]
    Unsupported(String),
}

impl ScpError {
    /// Whether Clarabel proved the program infeasible (the goal cannot be reached with the
    /// input budget in the time given: the obstacle constraints alone are always feasible).
    pub fn is_infeasible(&self) -> bool {
        matches!(self, ScpError::Solver { source: SolveError::Status { status, .. }, .. }
            if status.contains("Infeasible"))
    }
}

/// The exact clearance (where it is smallest) and the goal margin of a nominal on `stage`.
pub fn assess(
    scenario: &Scenario,
    core: &LinearCore,
    stage: &Stage,
    q: &[DVector<f64>],
    omega: &[DVector<f64>],
) -> (Closest, f64) {
    let near = closest(scenario, &bounding_boxes(scenario), core, stage, q, omega);
    let last = q.last().map_or([f64::NAN; 2], |q| output_value(core, q));
    (near, scenario.goal.depth(last))
}

/// A lower bound of the distance from `p` to a set: the distance to its bounding box.
fn box_distance((lo, hi): (Point, Point), p: Point) -> f64 {
    let dx = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0);
    let dy = (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0);
    dx.hypot(dy)
}

/// The bounding box of every Unsafe set, for [`box_distance`].
fn bounding_boxes(scenario: &Scenario) -> Vec<(Point, Point)> {
    scenario
        .unsafe_sets
        .iter()
        .map(|u| u.bounding_box())
        .collect()
}

/// The smallest exact clearance over samples and step midpoints, and where it is (`boxes`:
/// [`bounding_boxes`]).
fn closest(
    scenario: &Scenario,
    boxes: &[(Point, Point)],
    core: &LinearCore,
    stage: &Stage,
    q: &[DVector<f64>],
    omega: &[DVector<f64>],
) -> Closest {
    let mut best = Closest {
        time: 0.0,
        position: output_value(core, &q[0]),
        set: None,
        clearance: f64::INFINITY,
    };
    let mut visit = |time: f64, y: Point| {
        for (j, u) in scenario.unsafe_sets.iter().enumerate() {
            if box_distance(boxes[j], y) >= best.clearance {
                continue;
            }
            let c = u.distance(y);
            if c < best.clearance {
                best = Closest {
                    time,
                    position: y,
                    set: Some(j),
                    clearance: c,
                };
            }
        }
    };
    for (k, qk) in q.iter().enumerate() {
        visit(k as f64 * stage.h, output_value(core, qk));
        if k < omega.len() {
            let mid = stage.half.apply(qk, &omega[k]);
            visit((k as f64 + 0.5) * stage.h, output_value(core, &mid));
        }
    }
    best
}

/// Runs the convex stage from `q0` for `steps` steps of `stage`, seeded with the outputs
/// `guess` (`steps + 1` points).
#[allow(clippy::too_many_arguments)] // the program's data, each a different thing
pub fn optimise(
    scenario: &Scenario,
    core: &LinearCore,
    q0: &DVector<f64>,
    stage: &Stage,
    steps: usize,
    mut guess: Vec<Point>,
    settings: &PlanSettings,
    options: &ScpOptions,
) -> Result<ScpResult, ScpError> {
    let h = stage.h;
    let (n, m) = (core.state_dim(), core.input_dim());
    let mut solver_time = 0.0;
    let mut best: Option<ScpResult> = None;
    // In the energy objective: floors on the clearance and the goal margin, set from the
    // first collision-free iterate (half of what it reached; the clearance at most 0.02 m).
    let mut floor = options.floor;
    let mut iterations_run = 0;
    let mut previous: Option<(f64, f64)> = None;
    let sets = scenario.unsafe_sets.len();
    let boxes = bounding_boxes(scenario);
    let weight = |pt: usize| (-settings.clearance_decay * pt as f64 * h / 2.0).exp();
    // active[p][j]: Unsafe set j constrains time point p (2k: sample k, 2k+1: midpoint k).
    let mut active = vec![vec![false; sets]; 2 * steps + 1];
    for iteration in 1..=options.max_iterations.max(1) {
        iterations_run = iteration;
        match options.active {
            Active::Grow => {
                for (pt, row) in active.iter_mut().enumerate() {
                    let ybar = point_guess(&guess, pt);
                    for (j, u) in scenario.unsafe_sets.iter().enumerate() {
                        row[j] |= !row[j]
                            && box_distance(boxes[j], ybar) <= PRUNE_DISTANCE
                            && u.distance(ybar) <= PRUNE_DISTANCE;
                    }
                }
            }
            Active::Binding => {
                let delta = options.trust.unwrap_or(TAU_CAP);
                let dist: Vec<Vec<f64>> = (0..active.len())
                    .map(|pt| {
                        let ybar = point_guess(&guess, pt);
                        scenario
                            .unsafe_sets
                            .iter()
                            .map(|u| u.distance(ybar))
                            .collect()
                    })
                    .collect();
                let tau_ub = dist
                    .iter()
                    .enumerate()
                    .map(|(pt, d)| {
                        (d.iter().copied().fold(f64::INFINITY, f64::min) + delta) / weight(pt)
                    })
                    .fold(TAU_CAP, f64::min);
                for (pt, row) in active.iter_mut().enumerate() {
                    let limit = tau_ub * weight(pt) + delta + BINDING_SLACK;
                    for j in 0..sets {
                        row[j] = dist[pt][j] < limit;
                    }
                }
            }
        }
        let mut p = ConicProgram::new();
        let q0v = p.add_vars((steps + 1) * n);
        let w0v = p.add_vars(steps * m);
        let tau = p.add_vars(1);
        let tau_g = p.add_vars(1);
        let lay = Layout {
            n,
            m,
            k: steps,
            q0: q0v,
            w0: w0v,
            tau,
            tau_g,
        };
        let it = Iterate {
            guess: &guess,
            active: &active,
            floor,
            trust: options.trust,
            q0,
        };
        build(&mut p, scenario, core, stage, &lay, &it, settings)?;
        let sol = match p.solve() {
            Ok(sol) => sol,
            // A later iteration that the solver cannot finish leaves the best collision-free
            // iterate standing (it is validated on the nonlinear plant anyway).
            Err(_) if best.as_ref().is_some_and(|b| b.clearance > 0.0) => break,
            Err(source) => return Err(ScpError::Solver { iteration, source }),
        };
        solver_time += sol.solve_time;
        let q: Vec<DVector<f64>> = (0..=steps)
            .map(|k| DVector::from_iterator(n, (0..n).map(|i| sol.x[lay.q(k, i)])))
            .collect();
        let omega: Vec<DVector<f64>> = (0..steps)
            .map(|k| DVector::from_iterator(m, (0..m).map(|j| sol.x[lay.w(k, j)])))
            .collect();
        // Exact clearance at samples and midpoints, and the new linearisation points.
        let ys: Vec<Point> = q.iter().map(|q| output_value(core, q)).collect();
        let near = closest(scenario, &boxes, core, stage, &q, &omega);
        let exact = near.clearance;
        let moved = ys
            .iter()
            .zip(&guess)
            .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
            .fold(0.0, f64::max);
        let goal_margin = scenario.goal.depth(ys[steps]);
        // The linearised objective has settled and the exact clearance agrees with it (no
        // inactive set is violated): further iterations only move parts of the trajectory
        // that do not matter to the objective.
        let objective = (sol.x[tau], sol.x[tau_g]);
        let settled_objective = previous.is_some_and(|(t, g): (f64, f64)| {
            (objective.0 - t).abs() <= 1e-3 * t.abs().max(0.1)
                && (objective.1 - g).abs() <= 1e-3 * g.abs().max(0.1)
        });
        let settled = previous.is_some_and(|(t, g): (f64, f64)| {
            (objective.0 - t).abs() <= 1e-6 * t.abs().max(1.0)
                && (objective.1 - g).abs() <= 1e-6 * g.abs().max(1.0)
        }) && exact
            >= objective.0 * (-settings.clearance_decay * steps as f64 * h).exp() - 1e-6;
        previous = Some(objective);
        let energy_phase = floor.is_some();
        let result = ScpResult {
            q,
            omega,
            clearance: exact,
            goal_margin,
            closest: near,
            iterations: iteration,
            solver_time,
            floor,
        };
        let reached = options
            .stop_at
            .is_some_and(|(c, g)| exact >= c && goal_margin >= g);
        let better = reached
            || best.as_ref().is_none_or(|b| {
                if energy_phase {
                    result.clearance > 0.0
                } else {
                    result.clearance > b.clearance
                }
            });
        if better {
            best = Some(result);
        }
        guess = ys;
        if settings.objective == Objective::Energy && floor.is_none() && exact > 0.0 {
            floor = Some(((exact / 2.0).min(0.02), goal_margin / 2.0));
            continue;
        }
        if (moved < settings.tolerance || settled) && exact > 0.0 {
            break;
        }
        if reached || (settled_objective && options.stop_at.is_some()) {
            break;
        }
    }
    let mut best = best.expect("at least one iteration ran");
    best.iterations = iterations_run;
    best.solver_time = solver_time;
    if !(best.clearance > 0.0) {
        return Err(ScpError::Collides {
            best: Box::new(best),
        });
    }
    Ok(best)
}
