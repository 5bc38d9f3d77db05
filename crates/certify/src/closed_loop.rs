//! Closed-loop validation on the nonlinear plant (issue 7): the certified controller flies the
//! real plant, not the linear core, from many initial states, and every run is checked against
//! the scenario at a fine step.
//!
//! A certificate is a proof about a model; this is the experiment. For each initial offset `d`
//! the serving trajectory is the one the controller picks ([`Controller::from_certificate`]);
//! the plant and the controller's own state `z` (the quadrotor's dynamic extension
//! `(u1, u1')`) are integrated together by classic RK4 at `h / substeps`, with the feedback
//! evaluated at each stage's own time (the nominal `q̄_k(s)` moves within a sub-step). At every
//! fine step the run is checked: the output never in Unsafe, the plant input inside the bound;
//! it must be in Goal at a fine step no later than the goal step `t_{k_g} ≤ T_max`.
//!
//! With a [`Disturbance`] the runs leave the certificate's model on purpose (bounded input
//! disturbances, measurement noise): what they report is how far the guarantees stretch, not
//! part of them.

use nalgebra::DVector;
use playsafe_flat::Zoh;
use playsafe_plants::{InitDomain, PlantModel, Scenario};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::controller::{ellipse_value, Controller, ControllerError};
use crate::format::Certificate;

/// Bounded perturbations outside the certificate's model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Disturbance {
    /// Each plant input component is perturbed by a uniform value in `[−input, input]`,
    /// drawn afresh every fine step.
    pub input: f64,
    /// The controller sees the plant state plus a uniform value in `[−noise, noise]` per
    /// coordinate, drawn afresh every fine step.
    pub noise: f64,
}

/// Options of a validation run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// RK4 sub-steps per nominal step `h` (at least 10: the fine step is at most `h/10`).
    pub substeps: usize,
    /// Perturbations (none by default: the certificate's own model).
    pub disturbance: Option<Disturbance>,
    /// Seed of the disturbance draws.
    pub seed: u64,
}

impl Default for RunOptions {
    /// 10 sub-steps, no disturbance.
    fn default() -> Self {
        Self {
            substeps: 10,
            disturbance: None,
            seed: 0,
        }
    }
}

/// How a run broke the scenario.
#[derive(Clone, Debug, PartialEq)]
pub enum Violation {
    /// No certified trajectory serves the initial state (Init not covered there).
    Uncovered,
    /// The output entered Unsafe set `set` at time `t`.
    Unsafe {
        /// The Unsafe set's index.
        set: usize,
        /// The fine-step time.
        t: f64,
    },
    /// The plant input left the bound at time `t`.
    Input {
        /// The fine-step time.
        t: f64,
        /// The (negative) margin.
        margin: f64,
    },
    /// Not in Goal at any fine step up to the goal step.
    NoGoal {
        /// The goal step's time.
        t: f64,
    },
    /// The plant left the transform's domain (e.g. the quadrotor's thrust reached 0).
    Transform {
        /// The fine-step time.
        t: f64,
        /// The transform's message.
        reason: String,
    },
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Violation::Uncovered => write!(f, "no certified trajectory serves it"),
            Violation::Unsafe { set, t } => write!(f, "enters unsafe[{set}] at t = {t:.3} s"),
            Violation::Input { t, margin } => {
                write!(
                    f,
                    "input bound exceeded at t = {t:.3} s (margin {margin:.4})"
                )
            }
            Violation::NoGoal { t } => write!(f, "not in Goal by the goal step (t = {t:.2} s)"),
            Violation::Transform { t, reason } => write!(f, "at t = {t:.3} s: {reason}"),
        }
    }
}

/// One closed-loop run.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// The initial offset.
    pub d: Vec<f64>,
    /// The serving trajectory (`None` if uncovered).
    pub trajectory: Option<usize>,
    /// The first violation, if any (the run stops there).
    pub violation: Option<Violation>,
    /// First fine-step time in Goal.
    pub goal_time: Option<f64>,
    /// Smallest distance of the output to Unsafe over the run.
    pub min_clearance: f64,
    /// Smallest input margin over the run (distance of `u` to the bound's boundary).
    pub min_input_margin: f64,
    /// Range of the zero dynamics over the run (the rigid object's `θ`), if the plant has any.
    pub zero_dynamics: Option<(f64, f64)>,
    /// Largest `‖T(x, z) − q̄(t)‖_∞` at the fine steps: how far the plant's linear-core state
    /// strays from the tube's centre (≈ 0 from the nominal's own start, DESIGN.md §2).
    pub max_core_error: f64,
    /// The output at the end of the run (the goal step, or the violation).
    pub end_output: [f64; 2],
}

impl Run {
    /// A run from offset `d` before its first step: nothing seen yet.
    pub(crate) fn start(d: &[f64]) -> Self {
        Self {
            d: d.to_vec(),
            trajectory: None,
            violation: None,
            goal_time: None,
            min_clearance: f64::INFINITY,
            min_input_margin: f64::INFINITY,
            zero_dynamics: None,
            max_core_error: 0.0,
            end_output: [f64::NAN; 2],
        }
    }
}

/// The nominal at the RK4 stage times of one step: `q̄_k(i · h / (2 · substeps))`, as the
/// affine maps of the exact ZOH flow (computed once, not per stage).
struct StageFlow {
    zoh: Vec<Zoh>,
}

/// Runs the certified controller on the nonlinear plant from Init offset `d`.
pub fn run(cert: &Certificate, scenario: &Scenario, d: &[f64], options: &RunOptions) -> Run {
    let flow = StageFlow::new(scenario, options.substeps.max(10));
    run_with(cert, scenario, d, options, &flow)
}

impl StageFlow {
    fn new(scenario: &Scenario, substeps: usize) -> Self {
        let core = playsafe_flat::LinearCore::for_plant(&scenario.plant);
        let half = scenario.h / (2 * substeps) as f64;
        Self {
            zoh: (0..=2 * substeps)
                .map(|i| Zoh::new(&core, i as f64 * half))
                .collect(),
        }
    }
    fn substeps(&self) -> usize {
        (self.zoh.len() - 1) / 2
    }
}

/// The angle of the plant's zero dynamics (the rigid object's `θ`), if it has any.
fn zero_dynamics(plant: &PlantModel, x: &DVector<f64>) -> Option<f64> {
    plant.seam().zero_dynamics().map(|zd| x[zd.coords()[0]])
}

fn run_with(
    cert: &Certificate,
    scenario: &Scenario,
    d: &[f64],
    options: &RunOptions,
    flow: &StageFlow,
) -> Run {
    let x0 = scenario.init.state(d);
    let mut out = Run::start(d);
    let c = match Controller::from_certificate(cert, scenario, &x0) {
        Ok(c) => c,
        Err(ControllerError::Uncovered(_)) => {
            out.violation = Some(Violation::Uncovered);
            return out;
        }
        Err(e) => {
            out.violation = Some(Violation::Transform {
                t: 0.0,
                reason: e.to_string(),
            });
            return out;
        }
    };
    out.trajectory = Some(c.trajectory());
    let goal_step = cert.trajectories[c.trajectory()].goal_step;
    let sub = flow.substeps();
    let dt = scenario.h / sub as f64;
    let plant = scenario.plant.plant();
    let transform = scenario.transform();
    let (n, ne) = (plant.state_dim(), transform.extension_dim());
    let outc = plant.output_coords();
    let mut xz = DVector::zeros(n + ne);
    xz.rows_mut(0, n).copy_from(&x0);
    xz.rows_mut(n, ne).copy_from(&c.initial_extension());
    let split = |v: &DVector<f64>| (v.rows(0, n).into_owned(), v.rows(n, ne).into_owned());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(options.seed);
    let dist = options.disturbance.unwrap_or_default();
    let mut draw = |len: usize, size: f64| -> DVector<f64> {
        if size > 0.0 {
            DVector::from_fn(len, |_, _| rng.gen_range(-size..=size))
        } else {
            DVector::zeros(len)
        }
    };
    let track = |out: &mut Run, x: &DVector<f64>| {
        if let Some(th) = zero_dynamics(&scenario.plant, x) {
            let (lo, hi) = out.zero_dynamics.unwrap_or((th, th));
            out.zero_dynamics = Some((lo.min(th), hi.max(th)));
        }
    };
    track(&mut out, &x0);
    out.end_output = [x0[outc[0]], x0[outc[1]]];
    for i in 0..goal_step * sub {
        let (k, j) = (i / sub, i % sub);
        let t = i as f64 * dt;
        let noise = draw(n, dist.noise);
        let push = draw(plant.input_dim(), dist.input);
        // The plant input the controller applies at stage time index `stage` (half sub-steps).
        let input = |stage: usize, v: &DVector<f64>| -> Result<_, ControllerError> {
            let (x, z) = split(v);
            let (qbar, w) = c.nominal_with(k, &flow.zoh[stage]);
            let (u, dz) = c.dynamic_input_from(&(&x + &noise), &z, &qbar, w)?;
            Ok((u, dz, x))
        };
        // The plant feels the commanded input plus the disturbance; the bound applies to the
        // command.
        let field = |stage: usize, v: &DVector<f64>| {
            input(stage, v).map(|(u, dz, x)| {
                let mut f = DVector::zeros(n + ne);
                f.rows_mut(0, n)
                    .copy_from(&plant.dynamics(&x, &(u + &push)));
                f.rows_mut(n, ne).copy_from(&dz);
                f
            })
        };
        let stages = (|| {
            let (u, _, _) = input(2 * j, &xz)?;
            let k1 = field(2 * j, &xz)?;
            let k2 = field(2 * j + 1, &(&xz + &k1 * (dt / 2.0)))?;
            let k3 = field(2 * j + 1, &(&xz + &k2 * (dt / 2.0)))?;
            let k4 = field(2 * j + 2, &(&xz + &k3 * dt))?;
            Ok::<_, ControllerError>((u, (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)))
        })();
        let (x, z) = split(&xz);
        if let Ok(q) = transform.core_state(&x, &z) {
            let qbar = c.nominal_with(k, &flow.zoh[2 * j]).0;
            out.max_core_error = out.max_core_error.max((q - qbar).amax());
        }
        let (u, step) = match stages {
            Ok(s) => s,
            Err(e) => {
                out.violation = Some(Violation::Transform {
                    t,
                    reason: e.to_string(),
                });
                return out;
            }
        };
        let margin = scenario.input.margin(u.as_slice());
        out.min_input_margin = out.min_input_margin.min(margin);
        if !(margin >= 0.0) {
            out.violation = Some(Violation::Input { t, margin });
            return out;
        }
        xz += step;
        let t1 = (i + 1) as f64 * dt;
        let x = xz.rows(0, n).into_owned();
        track(&mut out, &x);
        let y = [x[outc[0]], x[outc[1]]];
        out.end_output = y;
        if let Some(set) = scenario.unsafe_sets.iter().position(|u| u.contains(y)) {
            out.min_clearance = 0.0;
            out.violation = Some(Violation::Unsafe { set, t: t1 });
            return out;
        }
        out.min_clearance = out.min_clearance.min(scenario.clearance(y));
        if out.goal_time.is_none() && scenario.goal.contains(y) && t1 <= scenario.t_max {
            out.goal_time = Some(t1);
        }
    }
    if out.goal_time.is_none() {
        out.violation = Some(Violation::NoGoal {
            t: goal_step as f64 * scenario.h,
        });
    }
    out
}

/// Where an initial state of a validation came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SampleKind {
    /// A corner of a box Init (for a disk: the points at the axis directions and diagonals).
    Corner,
    /// Evenly spaced on Init's boundary.
    Boundary,
    /// On the boundary of a trajectory's covered ellipse, just inside it (and inside Init):
    /// the states the certificate barely covers (over a heading: the proof's cell vertices
    /// whose start error is nearest their tube's `r_0`).
    Adversarial,
    /// Uniform in Init.
    Uniform,
}

/// `n` initial offsets (at least the corners): corners, then about 10 % on the boundary, about
/// 10 % adversarial (16 directions per trajectory ellipse, cycled), the rest uniform (seeded).
pub fn initial_states(
    cert: &Certificate,
    scenario: &Scenario,
    n: usize,
    seed: u64,
) -> Vec<(SampleKind, Vec<f64>)> {
    let init = &scenario.init;
    if init.dim() != 2 {
        return initial_states_box(cert, scenario, n, seed);
    }
    let mut out: Vec<(SampleKind, Vec<f64>)> = Vec::new();
    // Points on the boundary, just inside (rounding of cos/sin must not leave Init).
    let on_boundary = |u: f64| -> Vec<f64> {
        match &init.domain {
            InitDomain::Box { lower, upper } => {
                let (w, h) = (upper[0] - lower[0], upper[1] - lower[1]);
                let s = u * 2.0 * (w + h);
                if s < w {
                    vec![lower[0] + s, lower[1]]
                } else if s < w + h {
                    vec![upper[0], lower[1] + (s - w)]
                } else if s < 2.0 * w + h {
                    vec![upper[0] - (s - w - h), upper[1]]
                } else {
                    vec![lower[0], upper[1] - (s - 2.0 * w - h)]
                }
            }
            InitDomain::Disk { center, radius } => {
                let a = std::f64::consts::TAU * u;
                let r = radius * (1.0 - 1e-12);
                vec![center[0] + r * a.cos(), center[1] + r * a.sin()]
            }
        }
    };
    match &init.domain {
        InitDomain::Box { lower, upper } => {
            for c in [
                [lower[0], lower[1]],
                [upper[0], lower[1]],
                [upper[0], upper[1]],
                [lower[0], upper[1]],
            ] {
                out.push((SampleKind::Corner, c.to_vec()));
            }
        }
        InitDomain::Disk { .. } => {
            for j in 0..8 {
                out.push((SampleKind::Corner, on_boundary(j as f64 / 8.0)));
            }
        }
    }
    let rest = n.saturating_sub(out.len());
    let boundary = rest / 10;
    for j in 0..boundary {
        out.push((
            SampleKind::Boundary,
            on_boundary((j as f64 + 0.5) / boundary as f64),
        ));
    }
    let adversarial_target = rest / 10;
    let mut adversarial = Vec::new();
    for t in &cert.trajectories {
        for j in 0..16 {
            let a = std::f64::consts::TAU * (j as f64 + 0.25) / 16.0;
            let dir = [a.cos(), a.sin()];
            let value = ellipse_value(
                t,
                &[t.ellipse.center[0] + dir[0], t.ellipse.center[1] + dir[1]],
            );
            if !(value.is_finite() && value > 0.0) {
                continue;
            }
            let s = (1.0 - 1e-9) / value.sqrt();
            let d = vec![
                t.ellipse.center[0] + s * dir[0],
                t.ellipse.center[1] + s * dir[1],
            ];
            if init.contains(&d) {
                adversarial.push(d);
            }
        }
    }
    for d in adversarial.into_iter().take(adversarial_target) {
        out.push((SampleKind::Adversarial, d));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = match &init.domain {
        InitDomain::Box { lower, upper } => (lower.clone(), upper.clone()),
        InitDomain::Disk { center, radius } => (
            center.iter().map(|c| c - radius).collect(),
            center.iter().map(|c| c + radius).collect(),
        ),
    };
    while out.len() < n {
        let d: Vec<f64> = (0..2).map(|i| rng.gen_range(lo[i]..=hi[i])).collect();
        if init.contains(&d) {
            out.push((SampleKind::Uniform, d));
        }
    }
    out
}

/// [`initial_states`] for a box Init of any dimension `p ≠ 2` (an Init over a heading): the
/// `2^p` corners, about 10 % uniform on random faces, about 10 % adversarial — the vertices of
/// the proof's covered cells whose start error `‖q(x0(d)) − q*_0‖_P` is closest to their
/// trajectory's `r_0` —, the rest uniform (seeded).
fn initial_states_box(
    cert: &Certificate,
    scenario: &Scenario,
    n: usize,
    seed: u64,
) -> Vec<(SampleKind, Vec<f64>)> {
    let init = &scenario.init;
    let InitDomain::Box { lower, upper } = &init.domain else {
        return Vec::new();
    };
    let p = lower.len();
    let mut out: Vec<(SampleKind, Vec<f64>)> = (0..1usize << p.min(16))
        .map(|bits| {
            let c = (0..p)
                .map(|i| {
                    if bits >> i & 1 == 1 {
                        upper[i]
                    } else {
                        lower[i]
                    }
                })
                .collect();
            (SampleKind::Corner, c)
        })
        .collect();
    let rest = n.saturating_sub(out.len());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let uniform = |rng: &mut rand_chacha::ChaCha8Rng| -> Vec<f64> {
        (0..p).map(|i| rng.gen_range(lower[i]..=upper[i])).collect()
    };
    for _ in 0..rest / 10 {
        let mut d = uniform(&mut rng);
        let i = rng.gen_range(0..p);
        d[i] = if rng.gen_bool(0.5) {
            upper[i]
        } else {
            lower[i]
        };
        out.push((SampleKind::Boundary, d));
    }
    // The proof's vertices, by how little of the tube's radius they leave.
    let transform = scenario.transform();
    let ratio = |d: &[f64], id: usize| -> Option<f64> {
        let t = cert.trajectories.iter().find(|t| t.id == id)?;
        let q = transform.core_state(&init.state(d), &init.extension).ok()?;
        let e: Vec<f64> = q.iter().zip(t.q.first()?).map(|(a, b)| a - b).collect();
        if t.p.len() != e.len() || t.p.iter().any(|r| r.len() != e.len()) {
            return None;
        }
        let v: f64 = (0..e.len())
            .map(|i| (0..e.len()).map(|j| e[i] * t.p[i][j] * e[j]).sum::<f64>())
            .sum();
        Some(v.max(0.0).sqrt() / t.r0)
    };
    let mut tight: Vec<(f64, Vec<f64>)> = Vec::new();
    for c in cert
        .coverage
        .cells
        .iter()
        .filter(|c| c.verdict == "covered")
    {
        let (Some(id), true) = (c.trajectory, c.lower.len() == p && c.upper.len() == p) else {
            continue;
        };
        for bits in 0..1usize << p {
            let d: Vec<f64> = (0..p)
                .map(|i| {
                    if bits >> i & 1 == 1 {
                        c.upper[i]
                    } else {
                        c.lower[i]
                    }
                })
                .collect();
            if let Some(r) = ratio(&d, id) {
                tight.push((r, d));
            }
        }
    }
    tight.sort_by(|a, b| b.0.total_cmp(&a.0));
    tight.dedup_by(|a, b| a.1 == b.1);
    for (_, d) in tight.into_iter().take(rest / 10) {
        out.push((SampleKind::Adversarial, d));
    }
    while out.len() < n {
        out.push((SampleKind::Uniform, uniform(&mut rng)));
    }
    out
}

/// Runs every initial state (rayon), calling `progress` after each run.
pub fn run_all(
    cert: &Certificate,
    scenario: &Scenario,
    states: &[(SampleKind, Vec<f64>)],
    options: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> Vec<Run> {
    let flow = StageFlow::new(scenario, options.substeps.max(10));
    states
        .par_iter()
        .enumerate()
        .map(|(i, (_, d))| {
            let opts = RunOptions {
                seed: options.seed.wrapping_add(i as u64),
                ..*options
            };
            let r = run_with(cert, scenario, d, &opts, &flow);
            progress();
            r
        })
        .collect()
}

/// The aggregate of a validation.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Runs.
    pub runs: usize,
    /// Runs with a violation.
    pub violations: usize,
    /// Smallest clearance to Unsafe over all runs.
    pub min_clearance: f64,
    /// Smallest input margin over all runs.
    pub min_input_margin: f64,
    /// Time to Goal: minimum, median, 90th percentile, maximum (over the runs that got there).
    pub goal_time: Option<[f64; 4]>,
    /// Range of the zero dynamics over all runs.
    pub zero_dynamics: Option<(f64, f64)>,
}

/// Summarises runs.
pub fn summarize(runs: &[Run]) -> Summary {
    let mut times: Vec<f64> = runs.iter().filter_map(|r| r.goal_time).collect();
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    Summary {
        runs: runs.len(),
        violations: runs.iter().filter(|r| r.violation.is_some()).count(),
        min_clearance: runs
            .iter()
            .map(|r| r.min_clearance)
            .fold(f64::INFINITY, f64::min),
        min_input_margin: runs
            .iter()
            .map(|r| r.min_input_margin)
            .fold(f64::INFINITY, f64::min),
        goal_time: (!times.is_empty()).then(|| [q(0.0), q(0.5), q(0.9), q(1.0)]),
        zero_dynamics: runs
            .iter()
            .filter_map(|r| r.zero_dynamics)
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1))),
    }
}
