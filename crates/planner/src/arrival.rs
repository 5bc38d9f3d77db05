//! The arrival time as a decision (issue 20), and the coarse-to-fine solve.
//!
//! **Coarse stage.** Every program of the search is posed on a coarse grid of step
//! `h_c = c h` (`c = round(coarse_step / h)`, 5 by default: 0.1 s). A coarse nominal is an
//! exact nominal of the fine grid too (its inputs repeated `c` times, DESIGN.md §2's ZOH), so
//! nothing is approximated by solving coarse: only the obstacle constraints are imposed at
//! fewer time points, which the fine refinement ([`refine`]) restores.
//!
//! **Search.** A *probe* at arrival `T = K h_c` runs the convex stage for `K` coarse steps and
//! asks whether some iterate keeps the *tube margins*: an exact clearance of at least
//! `margin_fraction · min(room, 1 m)` (the route's room: about half the narrowest passage's
//! width, [`crate::global::GlobalPath::room`]) and a goal margin of at least
//! `margin_fraction · depth of the route's end in Goal` (half of the room the world offers, by
//! default: a plan that arrives sooner but leaves no room for a tube is of no use to
//! certification, DESIGN.md §2.1). The search assumes feasibility is monotone in `T`:
//!
//! 1. the first probe is the route's speed profile's duration (clamped to
//!    `[T_route, horizon]`, [`crate::profile`]); while infeasible, `T` grows by half up to the
//!    horizon;
//! 2. then bisection (geometric) between the largest infeasible (or `T_route`, untested) and
//!    the smallest feasible arrival until they are within `arrival_tolerance` (10 %) or one
//!    coarse step apart. The smallest feasible probe is the arrival; its iterate is then
//!    optimised to convergence (the plan's objective), lifted to the fine grid and refined.
//!
//! Each probe is seeded with the nearest feasible probe's outputs, time-scaled, or else with
//! the profile: warm starts in the only sense an interior-point solver allows (the
//! linearisation point).

use nalgebra::DVector;
use playsafe_flat::{LinearCore, Zoh};
use playsafe_plants::geometry::Point;
use playsafe_plants::Scenario;
use serde::Serialize;

use crate::profile::RouteTiming;
use crate::scp::{self, optimise, Active, ScpError, ScpOptions, ScpResult, Stage};
use crate::{Objective, PlanSettings};

/// Most SCP iterations of one probe (it stops earlier at the first iterate with the margins).
const PROBE_ITERATIONS: usize = 10;
/// Trust region of the fine refinement (m): the coarse solution is already near its optimum.
const REFINE_TRUST: f64 = 0.05;

/// What one probe of the search found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Probe {
    /// The arrival time tried (s).
    pub arrival: f64,
    /// Whether some iterate kept the tube margins.
    pub feasible: bool,
    /// The best iterate's exact clearance (m; `null` when Clarabel found no iterate).
    pub clearance: Option<f64>,
    /// Its goal margin (m).
    pub goal_margin: Option<f64>,
    /// SCP iterations of the probe.
    pub iterations: usize,
}

/// The coarse grid's factor `c` for a plan of `steps` fine steps, at most `wanted`: the
/// largest divisor of `steps` not above `wanted` (so a fixed arrival stays exact).
pub fn coarse_factor(steps: usize, wanted: usize) -> usize {
    (1..=wanted.max(1).min(steps.max(1)))
        .rev()
        .find(|&c| steps.is_multiple_of(c))
        .unwrap_or(1)
}

/// The problem the search and the refinement share.
pub struct Problem<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its linear core.
    pub core: &'a LinearCore,
    /// The start's core state.
    pub q0: &'a DVector<f64>,
    /// The plan's settings.
    pub settings: &'a PlanSettings,
    /// The route's timing.
    pub timing: &'a RouteTiming,
    /// The tube margins a probe must keep: `(clearance, goal margin)`.
    pub margins: (f64, f64),
}

/// The outcome of the coarse stage: the chosen arrival's converged coarse iterate.
pub struct Coarse {
    /// The coarse factor `c`.
    pub factor: usize,
    /// The converged iterate on the coarse grid.
    pub result: ScpResult,
    /// The probes in the order they ran.
    pub probes: Vec<Probe>,
}

/// Why the coarse stage found no plan: the last (longest) probe's failure, and every probe.
pub struct NoArrival {
    /// The convex stage's error at the longest arrival tried.
    pub error: ScpError,
    /// The probes in the order they ran.
    pub probes: Vec<Probe>,
    /// The longest arrival tried (s).
    pub arrival: f64,
}

/// Resamples the outputs `ys` (uniform in time) at `steps + 1` uniform times: a plan's
/// geometry at another arrival time.
fn rescale(ys: &[Point], steps: usize) -> Vec<Point> {
    let last = ys.len().saturating_sub(1);
    (0..=steps)
        .map(|k| {
            let x = k as f64 / steps.max(1) as f64 * last as f64;
            let i = (x.floor() as usize).min(last.saturating_sub(1));
            let f = (x - i as f64).clamp(0.0, 1.0);
            match (ys.get(i), ys.get(i + 1)) {
                (Some(a), Some(b)) => [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])],
                (Some(a), None) => *a,
                _ => [0.0, 0.0],
            }
        })
        .collect()
}

fn outputs(core: &LinearCore, q: &[DVector<f64>]) -> Vec<Point> {
    q.iter()
        .map(|q| {
            let y = &core.cy * q;
            [y[0], y[1]]
        })
        .collect()
}

/// The search's record: every probe, the feasible iterates, the last failure.
#[derive(Default)]
struct Search {
    probes: Vec<Probe>,
    feasible: Vec<(usize, ScpResult)>,
    last_error: Option<ScpError>,
}

impl Search {
    fn fail(self, arrival: f64) -> NoArrival {
        NoArrival {
            error: self
                .last_error
                .unwrap_or_else(|| ScpError::Unsupported("no probe ran".into())),
            probes: self.probes,
            arrival,
        }
    }
}

impl Problem<'_> {
    /// One probe at `k` coarse steps; whether it kept the margins.
    fn probe(
        &self,
        stage: &Stage,
        k: usize,
        settings: &PlanSettings,
        options: &ScpOptions,
        state: &mut Search,
        accept_any: bool,
    ) -> bool {
        let guess = match state.feasible.iter().min_by_key(|(j, _)| j.abs_diff(k)) {
            Some((_, r)) => rescale(&outputs(self.core, &r.q), k),
            None => self.timing.guess(k),
        };
        let arrival = k as f64 * stage.h;
        match self.run(stage, k, guess, settings, options) {
            Ok(r) => {
                let ok = accept_any
                    || (r.clearance >= self.margins.0 && r.goal_margin >= self.margins.1);
                state.probes.push(Probe {
                    arrival,
                    feasible: ok,
                    clearance: Some(r.clearance),
                    goal_margin: Some(r.goal_margin),
                    iterations: r.iterations,
                });
                if ok {
                    state.feasible.push((k, r));
                }
                ok
            }
            Err(e) => {
                state.probes.push(failed_probe(arrival, &e));
                state.last_error = Some(e);
                false
            }
        }
    }

    fn run(
        &self,
        stage: &Stage,
        steps: usize,
        guess: Vec<Point>,
        settings: &PlanSettings,
        options: &ScpOptions,
    ) -> Result<ScpResult, ScpError> {
        optimise(
            self.scenario,
            self.core,
            self.q0,
            stage,
            steps,
            guess,
            settings,
            options,
        )
    }

    /// The coarse stage at a fixed arrival of `fine_steps` fine steps.
    pub fn fixed(&self, fine_steps: usize, wanted_factor: usize) -> Result<Coarse, NoArrival> {
        let factor = coarse_factor(fine_steps, wanted_factor);
        let steps = fine_steps / factor;
        let stage = Stage::new(self.core, factor as f64 * self.scenario.h);
        let options = ScpOptions::converge(self.settings.max_iterations);
        let arrival = fine_steps as f64 * self.scenario.h;
        match self.run(
            &stage,
            steps,
            self.timing.guess(steps),
            self.settings,
            &options,
        ) {
            Ok(result) => Ok(Coarse {
                factor,
                probes: vec![Probe {
                    arrival,
                    feasible: true,
                    clearance: Some(result.clearance),
                    goal_margin: Some(result.goal_margin),
                    iterations: result.iterations,
                }],
                result,
            }),
            Err(error) => Err(NoArrival {
                probes: vec![failed_probe(arrival, &error)],
                error,
                arrival,
            }),
        }
    }

    /// The search for the shortest arrival with the tube margins, up to `horizon` seconds.
    pub fn shortest(&self, horizon: f64, factor: usize) -> Result<Coarse, NoArrival> {
        let s = self.scenario;
        let hc = factor as f64 * s.h;
        let stage = Stage::new(self.core, hc);
        let cap = ((horizon / hc + 1e-9).floor() as usize).max(1);
        let low = ((self.timing.bound / hc).floor() as usize).clamp(1, cap);
        let first = ((self.timing.duration / hc).ceil() as usize).clamp(low, cap);
        let probe_settings = PlanSettings {
            objective: Objective::Clearance,
            ..self.settings.clone()
        };
        let probe_options = ScpOptions {
            stop_at: Some(self.margins),
            ..ScpOptions::converge(PROBE_ITERATIONS.min(self.settings.max_iterations))
        };
        let mut state = Search::default();
        // 1. Up from the profile's duration until feasible (the longest arrival, when nothing
        // shorter worked, gets every iteration: its failure is what the user is told).
        let mut k = first;
        // The largest arrival known (or, below the route bound, assumed) infeasible.
        let mut lo = if first > low { low } else { low - 1 };
        loop {
            let options = if k == cap {
                ScpOptions {
                    max_iterations: self.settings.max_iterations,
                    ..probe_options
                }
            } else {
                probe_options
            };
            // At the horizon any collision-free plan is taken, margins or not.
            if self.probe(&stage, k, &probe_settings, &options, &mut state, k == cap) {
                break;
            }
            lo = k;
            if k == cap {
                return Err(state.fail(cap as f64 * hc));
            }
            k = ((k as f64 * 1.5).ceil() as usize).clamp(k + 1, cap);
        }
        // 2. Bisection down to the tolerance.
        let mut hi = k;
        while hi > lo + 1 && hi as f64 > (1.0 + self.settings.arrival_tolerance) * lo.max(1) as f64
        {
            let mid =
                ((lo.max(1) as f64 * hi as f64).sqrt().round() as usize).clamp(lo + 1, hi - 1);
            if self.probe(
                &stage,
                mid,
                &probe_settings,
                &probe_options,
                &mut state,
                false,
            ) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let Some(at) = state.feasible.iter().position(|(j, _)| *j == hi) else {
            return Err(state.fail(hi as f64 * hc));
        };
        let (_, chosen) = state.feasible.swap_remove(at);
        let probes = state.probes;
        // The chosen arrival's iterate, optimised to convergence with the plan's objective.
        let options = ScpOptions::converge(self.settings.max_iterations);
        let guess = outputs(self.core, &chosen.q);
        let result = match self.run(&stage, hi, guess, self.settings, &options) {
            Ok(mut r)
                if r.clearance >= self.margins.0.min(chosen.clearance)
                    && r.goal_margin >= self.margins.1.min(chosen.goal_margin) =>
            {
                r.iterations += chosen.iterations;
                r
            }
            _ => chosen,
        };
        Ok(Coarse {
            factor,
            result,
            probes,
        })
    }

    /// Lifts the coarse result to the fine grid (inputs repeated, states by the fine ZOH) and
    /// refines it there: at most `settings.refine_iterations` SCP iterations under a trust
    /// region of 0.05 m, with only the sets that can bind ([`Active::Binding`]). The refined
    /// nominal replaces the lifted one when its clearance is at least as large.
    pub fn refine(&self, coarse: &Coarse) -> ScpResult {
        let s = self.scenario;
        let fine = Stage::new(self.core, s.h);
        let (q, omega) = lift(&fine.zoh, self.q0, &coarse.result.omega, coarse.factor);
        let (closest, goal_margin) = scp::assess(s, self.core, &fine, &q, &omega);
        let lifted = ScpResult {
            clearance: closest.clearance,
            closest,
            goal_margin,
            q,
            omega,
            ..coarse.result.clone()
        };
        if coarse.factor == 1 || self.settings.refine_iterations == 0 {
            return lifted;
        }
        let options = ScpOptions {
            trust: Some(REFINE_TRUST),
            active: Active::Binding,
            floor: coarse.result.floor,
            ..ScpOptions::converge(self.settings.refine_iterations)
        };
        let steps = lifted.omega.len();
        let guess = outputs(self.core, &lifted.q);
        match self.run(&fine, steps, guess, self.settings, &options) {
            Ok(mut r) if r.clearance >= lifted.clearance && r.goal_margin >= 0.0 => {
                r.iterations += lifted.iterations;
                r.solver_time += lifted.solver_time;
                r
            }
            _ => lifted,
        }
    }
}

/// The fine-grid nominal of a coarse input sequence held `factor` fine steps each.
fn lift(
    zoh: &Zoh,
    q0: &DVector<f64>,
    coarse: &[DVector<f64>],
    factor: usize,
) -> (Vec<DVector<f64>>, Vec<DVector<f64>>) {
    let omega: Vec<DVector<f64>> = coarse
        .iter()
        .flat_map(|w| std::iter::repeat_n(w.clone(), factor))
        .collect();
    let mut q = Vec::with_capacity(omega.len() + 1);
    q.push(q0.clone());
    for w in &omega {
        let next = zoh.apply(q.last().unwrap_or(q0), w);
        q.push(next);
    }
    (q, omega)
}

fn failed_probe(arrival: f64, e: &ScpError) -> Probe {
    let best = match e {
        ScpError::Collides { best } => Some(best),
        _ => None,
    };
    Probe {
        arrival,
        feasible: false,
        clearance: best.map(|b| b.clearance),
        goal_margin: best.map(|b| b.goal_margin),
        iterations: best.map_or(0, |b| b.iterations),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_factors_divide_the_steps() {
        assert_eq!(coarse_factor(600, 5), 5);
        assert_eq!(coarse_factor(601, 5), 1);
        assert_eq!(coarse_factor(604, 5), 4);
        assert_eq!(coarse_factor(3, 5), 3);
        assert_eq!(coarse_factor(0, 5), 1);
    }

    #[test]
    fn rescaling_keeps_the_ends_and_the_geometry() {
        let ys: Vec<Point> = (0..=10).map(|k| [k as f64, 0.0]).collect();
        let r = rescale(&ys, 4);
        assert_eq!(
            r,
            vec![[0.0, 0.0], [2.5, 0.0], [5.0, 0.0], [7.5, 0.0], [10.0, 0.0]]
        );
        assert_eq!(rescale(&ys, 10), ys);
    }
}
