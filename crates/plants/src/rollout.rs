//! A recorded run of the nonlinear plant from an initial state in Init, with the scenario's
//! events (Goal, Unsafe, `T_max`, input bound) checked at every RK4 substep (DESIGN.md §1, §3).
//!
//! This is how playsafe *validates* trajectories independently of whoever produced them: the
//! planner's plans, simulated input files and (later) game recordings are all re-run here.

use nalgebra::DVector;

use crate::scenario::Scenario;
use crate::sim::{substeps, try_rk4_step};
use crate::transform::TransformError;

/// The inputs of a run, one per nominal step `h`, each held on its step.
#[derive(Clone, Copy, Debug)]
pub enum Drive<'a> {
    /// Plant inputs `u` (zero-order hold on `u`).
    Plant(&'a [DVector<f64>]),
    /// Linear-core inputs `ω` (zero-order hold on `ω`); the plant input is the transform's
    /// `u(x, z, ω)` at every RK4 stage, so `q = T(x, z)` follows the linear core exactly.
    Core(&'a [DVector<f64>]),
}

/// When to stop a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopAt {
    /// At the first grid sample whose output lies in Goal (a person's or a file's run).
    FirstGoalSample,
    /// Only when the inputs run out (a planned nominal that ends deep inside Goal).
    InputsEnd,
}

/// One grid sample `t_k = k h` of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RolloutSample {
    /// Plant state.
    pub x: DVector<f64>,
    /// Controller extension state (empty for static transforms).
    pub z: DVector<f64>,
    /// Linear-core state `q = T(x, z)`.
    pub q: DVector<f64>,
    /// Output `y`.
    pub y: [f64; 2],
    /// Plant input at `t_k` and core input on `[t_k, t_{k+1})`; `None` at the last sample.
    pub inputs: Option<(DVector<f64>, DVector<f64>)>,
}

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Ending {
    /// Stopped at a sample in Goal ([`StopAt::FirstGoalSample`]).
    Goal,
    /// The output entered Unsafe set `set` at time `t` (recorded up to the next sample).
    Unsafe {
        /// Index of the Unsafe set.
        set: usize,
        /// First RK4 substep time found inside it.
        t: f64,
    },
    /// `T_max` was reached.
    Timeout,
    /// The inputs ran out.
    InputsEnd,
    /// The plant left the transform's domain (e.g. the quadrotor's thrust reached 0).
    Singular(TransformError),
}

/// A run with its samples and what the fine checks found.
#[derive(Clone, Debug)]
pub struct Rollout {
    /// Nominal step `h`.
    pub h: f64,
    /// Samples `k = 0..=K`.
    pub samples: Vec<RolloutSample>,
    /// Why it ended.
    pub ending: Ending,
    /// Smallest distance from the output to Unsafe over all RK4 substeps (`+∞` if no Unsafe).
    pub min_clearance: f64,
    /// Smallest input margin (`InputBound::margin`) over all RK4 substeps, with its time.
    pub min_input_margin: (f64, f64),
    /// The first sample index whose output lies in Goal, if any.
    pub first_goal_sample: Option<usize>,
}

impl Rollout {
    /// The tracking error of the run against a nominal's core states: the largest
    /// `‖q_k − q*_k‖_∞` over the samples both have (the nonlinear plant through its exact
    /// transform against the linear-core prediction, DESIGN.md §2).
    pub fn tracking_error(&self, nominal_q: &[DVector<f64>]) -> f64 {
        self.samples
            .iter()
            .zip(nominal_q)
            .map(|(s, q)| (&s.q - q).amax())
            .fold(0.0, f64::max)
    }

    /// Whether the last sample's output lies in Goal.
    pub fn ends_in_goal(&self, scenario: &Scenario) -> bool {
        self.samples
            .last()
            .is_some_and(|s| scenario.goal.contains(s.y))
    }

    /// Whether the run is a valid trajectory of the scenario: it enters Goal at a sample no
    /// later than `T_max`, never enters Unsafe (checked at every RK4 substep until it ends),
    /// keeps the input bound at every substep, and never leaves the transform's domain.
    pub fn is_valid(&self, scenario: &Scenario) -> Result<(), String> {
        match &self.ending {
            Ending::Unsafe { set, t } => {
                return Err(format!("enters unsafe[{set}] at t = {t:.3} s"))
            }
            Ending::Singular(e) => return Err(e.to_string()),
            Ending::Timeout => {
                return Err(format!(
                    "does not reach Goal by T_max = {} s",
                    scenario.t_max
                ))
            }
            Ending::Goal | Ending::InputsEnd => {}
        }
        let Some(k) = self.first_goal_sample else {
            return Err("never enters Goal".into());
        };
        if k as f64 * self.h > scenario.t_max + 1e-9 {
            return Err(format!(
                "enters Goal at t = {:.3} s, after T_max",
                k as f64 * self.h
            ));
        }
        if !(self.min_clearance > 0.0) {
            return Err(format!(
                "touches Unsafe (clearance {:e})",
                self.min_clearance
            ));
        }
        if self.min_input_margin.0 < 0.0 {
            return Err(format!(
                "exceeds the input bound by {:.4e} at t = {:.3} s",
                -self.min_input_margin.0, self.min_input_margin.1
            ));
        }
        Ok(())
    }
}

/// Runs the scenario's plant from `x0(d)` (with the scenario's initial extension state) under
/// `drive`, RK4 with steps of at most `max_dt`. Unsafe, the input bound and the clearance are
/// checked at every substep; Goal at the grid samples. Returns an error only for inputs of the
/// wrong dimension; everything the run itself does is reported in the [`Rollout`].
pub fn rollout(
    scenario: &Scenario,
    d: &[f64],
    drive: Drive,
    max_dt: f64,
    stop: StopAt,
) -> Result<Rollout, String> {
    let plant = scenario.plant.plant();
    let transform = scenario.transform();
    let (n, m, ne) = (
        plant.state_dim(),
        plant.input_dim(),
        transform.extension_dim(),
    );
    let inputs = match drive {
        Drive::Plant(v) | Drive::Core(v) => v,
    };
    if let Some((k, bad)) = inputs.iter().enumerate().find(|(_, v)| v.len() != m) {
        return Err(format!(
            "input {k} has {} values, the plant has {m} inputs",
            bad.len()
        ));
    }
    if matches!(drive, Drive::Plant(_)) && ne > 0 {
        return Err(format!(
            "the {} has a dynamic extension: drive it with core inputs ω, not plant inputs",
            plant.kind()
        ));
    }
    let h = scenario.h;
    let sub = substeps(h, max_dt);
    let dt = h / sub as f64;
    let out = plant.output_coords();
    let y_of = |x: &DVector<f64>| [x[out[0]], x[out[1]]];
    let split = |s: &DVector<f64>| (s.rows(0, n).into_owned(), s.rows(n, ne).into_owned());
    let input_at = |x: &DVector<f64>, z: &DVector<f64>, v: &DVector<f64>| match drive {
        Drive::Plant(_) => transform
            .core_input(x, z, v)
            .map(|w| (v.clone(), DVector::zeros(0), w)),
        Drive::Core(_) => transform
            .plant_input(x, z, v)
            .map(|(u, zd)| (u, zd, v.clone())),
    };
    let clearance = |y: [f64; 2]| {
        scenario
            .unsafe_sets
            .iter()
            .enumerate()
            .map(|(i, u)| (u.distance(y), i))
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
    };

    let mut state = DVector::zeros(n + ne);
    state.rows_mut(0, n).copy_from(&scenario.init.state(d));
    state.rows_mut(n, ne).copy_from(&scenario.init.extension);
    let mut run = Rollout {
        h,
        samples: Vec::new(),
        ending: Ending::InputsEnd,
        min_clearance: f64::INFINITY,
        min_input_margin: (f64::INFINITY, 0.0),
        first_goal_sample: None,
    };
    let mut entered: Option<(usize, f64)> = None;
    loop {
        let k = run.samples.len();
        let (x, z) = split(&state);
        let q = match transform.core_state(&x, &z) {
            Ok(q) => q,
            Err(e) => {
                run.ending = Ending::Singular(e);
                break;
            }
        };
        let y = y_of(&x);
        let (c, set) = clearance(y);
        run.min_clearance = run.min_clearance.min(c);
        if c <= 0.0 && entered.is_none() {
            entered = Some((set, k as f64 * h));
        }
        run.samples.push(RolloutSample {
            x,
            z,
            q,
            y,
            inputs: None,
        });
        if let Some((set, t)) = entered {
            run.ending = Ending::Unsafe { set, t };
            break;
        }
        if scenario.goal.contains(y) {
            run.first_goal_sample.get_or_insert(k);
            if stop == StopAt::FirstGoalSample {
                run.ending = Ending::Goal;
                break;
            }
        }
        let Some(v) = inputs.get(k) else {
            run.ending = Ending::InputsEnd;
            break;
        };
        if k >= scenario.max_steps() && run.first_goal_sample.is_none() {
            run.ending = Ending::Timeout;
            break;
        }
        let mut failure = None;
        for j in 0..sub {
            let (x, z) = split(&state);
            match input_at(&x, &z, v) {
                Ok((u, _, w)) => {
                    if j == 0 {
                        run.samples[k].inputs = Some((u.clone(), w));
                    }
                    let margin = scenario.input.margin(u.as_slice());
                    if margin < run.min_input_margin.0 {
                        run.min_input_margin = (margin, k as f64 * h + j as f64 * dt);
                    }
                }
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
            let next = try_rk4_step(
                |s: &DVector<f64>| {
                    let (x, z) = split(s);
                    let (u, zdot, _) = input_at(&x, &z, v)?;
                    let mut ds = DVector::zeros(s.len());
                    ds.rows_mut(0, n).copy_from(&plant.dynamics(&x, &u));
                    ds.rows_mut(n, ne).copy_from(&zdot);
                    Ok::<_, TransformError>(ds)
                },
                &state,
                dt,
            );
            match next {
                Ok(s) => state = s,
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
            let (c, set) = clearance(y_of(&state.rows(0, n).into_owned()));
            run.min_clearance = run.min_clearance.min(c);
            if c <= 0.0 && entered.is_none() {
                entered = Some((set, k as f64 * h + (j + 1) as f64 * dt));
            }
        }
        if let Some(e) = failure {
            run.samples[k].inputs = None;
            run.ending = Ending::Singular(e);
            break;
        }
    }
    if let Some(last) = run.samples.last_mut() {
        last.inputs = None;
    }
    Ok(run)
}
