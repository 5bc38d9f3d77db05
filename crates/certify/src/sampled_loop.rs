//! Validation of a robust, sampled-data certificate (DESIGN.md §4.2): the nonlinear plant flies
//! exactly the loop the certificate covers — sampled state with a bounded error, the plant
//! input computed at the sample and **held**, a bounded disturbance on the plant input — from
//! many initial states and under several disturbance families, at the certified bound and
//! beyond it.
//!
//! **The loop.** For an initial offset `d` the serving trajectory is the one the controller
//! picks ([`Controller::from_certificate`], as for continuous runs). At each sample
//! `t_k = k h`, `k < k_g`, the controller reads `x̂_k = x(t_k) + noise` with
//! `‖q̂_k − q(t_k)‖ ≤ E` (and `|θ̂_k − θ(t_k)| ≤ E` for the rigid object's zero dynamics),
//! computes `ω_k = ω*_k + K (q̂_k − q*_k)` — relative to the recorded sample `q*_k`, not to a
//! continuous nominal — and the plant input from `x̂_k` by the plant's transform
//! (`CoreTransform::plant_input`: `u_k = ω_k` for the point mass, `F_k = R(θ̂_k) ω_k` for the
//! rigid object), and holds it on `[t_k, t_{k+1})`. The plant feels `u_k + δ_d(t)` with
//! `‖δ_d(t)‖ ≤ D_run` and is integrated by classic RK4 at `h / substeps` (at least 10
//! sub-steps).
//!
//! **Checks** (the notions of [`closed_loop`](crate::closed_loop), and its [`Run`]): at every
//! RK4 sub-step the output is never inside an Unsafe set (up to the goal step), and it is in
//! Goal at some sub-step no later than `t_{k_g} ≤ T_max`; at every sample the *commanded*
//! input `u_k` is inside the input bound (the certificate proves it stays there, so no
//! saturation happens). [`SampledRun::goal_margin`] is the depth of the output in Goal at
//! `t_{k_g}` itself, the point the certificate places inside Goal.
//!
//! **Disturbance families** ([`Family`]), each with `‖δ_d‖ ≤ D_run`:
//! * `random`: piecewise constant, a new uniform vector of the `D_run`-ball at each sample;
//! * `bang-bang`: at each sample one of the four diagonals `D_run (±1, ±1)/√2`, at random;
//! * `toward-unsafe`: at every RK4 stage, full strength towards the nearest point of the
//!   nearest Unsafe set;
//! * `away-from-goal`: at every RK4 stage, full strength away from Goal's centre;
//! * `grow-error`: at every RK4 stage, full strength along `Bᵀ P e`, the core acceleration that
//!   grows `‖e‖_P` fastest, `e = q − q̄_k(s)` the error to the exact ZOH nominal flow.
//!
//! The adversarial laws choose a core acceleration direction `v` (for the cores of the
//! `Axes` layout, [`playsafe_plants::CoreLayout`], core input `j` accelerates output `j`), and
//! the force that realises it is the plant's own transform at the true state: `δ_d = v` for
//! the point mass, `δ_d = R(θ) v` for the rigid object (`R = R⁻¹` of
//! [`playsafe_plants::model::thrust_map`]), so `‖δ_d‖ = ‖v‖ = D_run`.
//!
//! **State error** ([`NoiseKind`]): `random`, uniform in the `E`-ball of `q` (and `θ̂ − θ`
//! uniform in `[−E, E]`); or `adversarial`, `n = −E e_k/‖e_k‖` with `e_k = q(t_k) − q*_k` (the
//! controller under-estimates its error) and `θ̂ = θ ± E`, the sign that turns the held force
//! so that the realised core input pushes along `Bᵀ P e_k`. A campaign alternates the two over
//! runs.
//!
//! **Campaigns** ([`campaign`]): every family at `D_run = D` (the certified bound: a violation
//! there contradicts the certificate) and at multiples outside it; runs in parallel (rayon),
//! each with its own seed derived from the campaign seed and its position, so results do not
//! depend on scheduling. [`tally`] aggregates per family and setting.
//!
//! The quadrotor has no sampled certificate (DESIGN.md §4.2): its plant input is a nonlinear
//! function of `(x, u1, u1')`, which this loop does not model; [`SampledLoop::new`] refuses it.

use nalgebra::{DMatrix, DVector};
use playsafe_flat::{LinearCore, Zoh};
use playsafe_plants::{CoreLayout, Point, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::closed_loop::{Run, SampleKind, Violation};
use crate::controller::{sampled_core_input, sampled_input, Controller, ControllerError};
use crate::format::{CertSampled, Certificate};

/// Why a certificate cannot be flown as a sampled loop.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SampledLoopError {
    /// The certificate has no top-level `sampled` object.
    #[error("the certificate has no `sampled` object: it covers the continuous-time loop (DESIGN.md §4), not a sampled one")]
    NotSampled,
    /// A plant this loop (and DESIGN.md §4.2) does not cover, e.g. the quadrotor.
    #[error("a sampled certificate for the {plant} plant: DESIGN.md §4.2 has no sampled tube for it (its plant input is not a static map of the core input, so a held input and a disturbance bound do not reach the linear core as the certificate assumes); such a certificate should not exist (`playsafe certify --disturbance` refuses this plant)")]
    UnsupportedPlant {
        /// The plant kind.
        plant: &'static str,
    },
    /// The sampled object or a trajectory's numbers do not fit the scenario.
    #[error("malformed sampled certificate: {0}")]
    Malformed(String),
}

/// What one run is exposed to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// The disturbance family.
    pub family: Family,
    /// `D_run`: the disturbance bound of this run.
    pub disturbance: f64,
    /// How the state error is chosen.
    pub noise: NoiseKind,
    /// `E` of this run (the certificate's by default).
    pub state_error: f64,
    /// Seed of the run's random draws.
    pub seed: u64,
}

/// One sampled-loop run: the closed-loop [`Run`] (same notions of success and violation) and
/// what it was exposed to.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledRun {
    /// The run (`min_input_margin` is the commanded input's, at the samples).
    pub run: Run,
    /// What it was exposed to.
    pub exposure: Exposure,
    /// Depth of the output in Goal at `t_{k_g}` (negative outside Goal); `None` if the run
    /// stopped before (an Unsafe set entered, an input out of bound, uncovered).
    pub goal_margin: Option<f64>,
    /// The largest `‖δ_d‖` applied (≤ `D_run`).
    pub max_disturbance: f64,
    /// The largest `‖q̂ − q‖` applied (≤ `E`).
    pub max_state_error: f64,
}

/// Per trajectory: the recorded samples and the metric's `Bᵀ P`.
struct TrajectoryData {
    q: Vec<DVector<f64>>,
    omega: Vec<DVector<f64>>,
    bt_p: DMatrix<f64>,
    p: DMatrix<f64>,
}

/// A sampled certificate prepared for flying: the scenario, the exact ZOH flows at the RK4
/// stage times, each trajectory's samples and metric.
pub struct SampledLoop<'a> {
    cert: &'a Certificate,
    scenario: &'a Scenario,
    sampled: CertSampled,
    core: LinearCore,
    /// `Zoh` of duration `i · h / (2 · substeps)`, `i = 0..=2 substeps`.
    stage: Vec<Zoh>,
    substeps: usize,
    trajectories: Vec<TrajectoryData>,
    /// The state coordinate of the zero dynamics' angle (rigid object `θ`), if any.
    angle: Option<usize>,
    /// The centre of Goal (a disk's centre, a polygon's vertex mean).
    goal_center: Point,
}

fn dvec(rows: &[Vec<f64>]) -> Vec<DVector<f64>> {
    rows.iter().map(|v| DVector::from_vec(v.clone())).collect()
}

impl<'a> SampledLoop<'a> {
    /// Prepares `cert` (which must have `sampled`) for flying on `scenario`'s plant with
    /// `substeps` RK4 sub-steps per period (at least 10).
    pub fn new(
        cert: &'a Certificate,
        scenario: &'a Scenario,
        substeps: usize,
    ) -> Result<Self, SampledLoopError> {
        let sampled = cert.sampled.clone().ok_or(SampledLoopError::NotSampled)?;
        let seam = scenario.plant.seam();
        let plant = scenario.plant.plant();
        let transform = scenario.transform();
        let unsupported = SampledLoopError::UnsupportedPlant {
            plant: plant.kind(),
        };
        if transform.extension_dim() > 0 || !matches!(seam.core_layout(), CoreLayout::Axes(_)) {
            return Err(unsupported);
        }
        // The core state must be the leading coordinates of the plant state (so that an error
        // on q̂ is an error on those coordinates of x̂): probe the transform.
        let (n, nq) = (plant.state_dim(), transform.core_dim());
        let probe = DVector::from_fn(n, |i, _| 1.0 + i as f64);
        let z = DVector::zeros(0);
        match transform.core_state(&probe, &z) {
            Ok(q) if q.len() == nq && q == probe.rows(0, nq) => {}
            _ => return Err(unsupported),
        }
        let bad = |what: String| Err(SampledLoopError::Malformed(what));
        if !(sampled.disturbance.is_finite() && sampled.disturbance >= 0.0) {
            return bad(format!("disturbance D = {}", sampled.disturbance));
        }
        if !(sampled.state_error.is_finite() && sampled.state_error >= 0.0) {
            return bad(format!("state_error E = {}", sampled.state_error));
        }
        if sampled.period != scenario.h {
            return bad(format!(
                "period {} differs from the scenario's h = {}",
                sampled.period, scenario.h
            ));
        }
        let core = LinearCore::for_plant(&scenario.plant);
        let m = core.input_dim();
        let mut trajectories = Vec::new();
        for t in &cert.trajectories {
            if t.sampled.is_none() {
                return bad(format!(
                    "trajectory {} has no `sampled` constants (DESIGN.md §4.2: every trajectory or none)",
                    t.id
                ));
            }
            if t.p.len() != nq || t.p.iter().any(|r| r.len() != nq) {
                return bad(format!("trajectory {}: P must be {nq} × {nq}", t.id));
            }
            let p = DMatrix::from_fn(nq, nq, |i, j| t.p[i][j]);
            let (q, omega) = (dvec(&t.q), dvec(&t.omega));
            if q.iter().any(|v| v.len() != nq)
                || omega.iter().any(|v| v.len() != m)
                || t.goal_step > omega.len()
                || q.len() != omega.len() + 1
            {
                return bad(format!(
                    "trajectory {}: nominal samples of the wrong size",
                    t.id
                ));
            }
            trajectories.push(TrajectoryData {
                bt_p: core.b.transpose() * &p,
                p,
                q,
                omega,
            });
        }
        let substeps = substeps.max(10);
        let half = scenario.h / (2 * substeps) as f64;
        let stage = (0..=2 * substeps)
            .map(|i| Zoh::new(&core, i as f64 * half))
            .collect();
        Ok(Self {
            cert,
            scenario,
            sampled,
            core,
            stage,
            substeps,
            trajectories,
            angle: seam.zero_dynamics().map(|zd| zd.coords()[0]),
            goal_center: center(&scenario.goal),
        })
    }

    /// The certificate's sampled loop (`D`, `E`, period).
    pub fn sampled(&self) -> &CertSampled {
        &self.sampled
    }

    /// RK4 sub-steps per period.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The exposure of the certified model: family `family` at `D_run = D`, the certificate's
    /// `E`, with the given noise kind and seed.
    pub fn certified(&self, family: Family, noise: NoiseKind, seed: u64) -> Exposure {
        Exposure {
            family,
            disturbance: self.sampled.disturbance,
            noise,
            state_error: self.sampled.state_error,
            seed,
        }
    }

    /// The core acceleration direction of a feedback family at true state `x` on step `k` at
    /// RK4 stage `stage` (half sub-steps), at norm `size`, as the plant-input disturbance that
    /// realises it (`CoreTransform::plant_input` at the true state: `R(θ) v` for the rigid
    /// object).
    pub fn push(
        &self,
        family: Family,
        trajectory: usize,
        k: usize,
        stage: usize,
        x: &DVector<f64>,
        size: f64,
    ) -> Result<DVector<f64>, String> {
        let t = &self.trajectories[trajectory];
        let k = k.min(t.omega.len() - 1);
        let qbar = self.stage[stage].apply(&t.q[k], &t.omega[k]);
        self.push_at(family, trajectory, &qbar, x, size)
    }

    /// [`SampledLoop::push`] with the nominal `q̄_k(s)` of the stage given.
    fn push_at(
        &self,
        family: Family,
        trajectory: usize,
        qbar: &DVector<f64>,
        x: &DVector<f64>,
        size: f64,
    ) -> Result<DVector<f64>, String> {
        let transform = self.scenario.transform();
        let z = DVector::zeros(0);
        let m = self.core.input_dim();
        let y = self.output(x);
        let v = match family {
            Family::TowardUnsafe => {
                let nearest = self
                    .scenario
                    .unsafe_sets
                    .iter()
                    .map(|u| (u.distance(y), u))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                match nearest {
                    Some((_, u)) => {
                        let p = nearest_point(u, y);
                        DVector::from_fn(m, |i, _| if i < 2 { p[i] - y[i] } else { 0.0 })
                    }
                    // No Unsafe set to push towards: grow the error instead.
                    None => return self.push_at(Family::GrowError, trajectory, qbar, x, size),
                }
            }
            Family::AwayFromGoal => DVector::from_fn(m, |i, _| {
                if i < 2 {
                    y[i] - self.goal_center[i]
                } else {
                    0.0
                }
            }),
            Family::GrowError => {
                let q = transform.core_state(x, &z).map_err(|e| e.to_string())?;
                &self.trajectories[trajectory].bt_p * (q - qbar)
            }
            Family::Random | Family::BangBang => {
                return Err(format!("{family} is not a feedback law"))
            }
        };
        transform
            .plant_input(x, &z, &at_norm(v, size))
            .map(|(u, _)| u)
            .map_err(|e| e.to_string())
    }

    fn output(&self, x: &DVector<f64>) -> Point {
        let oc = self.scenario.plant.plant().output_coords();
        [x[oc[0]], x[oc[1]]]
    }

    /// Flies Init offset `d` under `exposure`.
    pub fn run(&self, d: &[f64], exposure: &Exposure) -> SampledRun {
        self.run_traced(d, exposure, false).0
    }

    /// [`SampledLoop::run`], also returning the plant states at the samples `t_0 … t_{k_g}`
    /// when `trace` is set (empty otherwise).
    pub fn run_traced(
        &self,
        d: &[f64],
        exposure: &Exposure,
        trace: bool,
    ) -> (SampledRun, Vec<DVector<f64>>) {
        let scenario = self.scenario;
        let x0 = scenario.init.state(d);
        let mut samples = Vec::new();
        let mut out = SampledRun {
            run: Run::start(d),
            exposure: *exposure,
            goal_margin: None,
            max_disturbance: 0.0,
            max_state_error: 0.0,
        };
        let c = match Controller::from_certificate(self.cert, scenario, &x0) {
            Ok(c) => c,
            Err(ControllerError::Uncovered(_)) => {
                out.run.violation = Some(Violation::Uncovered);
                return (out, samples);
            }
            Err(e) => {
                out.run.violation = Some(Violation::Transform {
                    t: 0.0,
                    reason: e.to_string(),
                });
                return (out, samples);
            }
        };
        let id = c.trajectory();
        out.run.trajectory = Some(id);
        let traj = &self.trajectories[id];
        let goal_step = self.cert.trajectories[id].goal_step;
        let plant = scenario.plant.plant();
        let transform = scenario.transform();
        let (nq, m) = (self.core.state_dim(), self.core.input_dim());
        let z = DVector::zeros(0);
        let sub = self.substeps;
        let dt = scenario.h / sub as f64;
        let (dsize, esize) = (exposure.disturbance, exposure.state_error);
        let mut rng = ChaCha8Rng::seed_from_u64(exposure.seed);
        let gain = c.gain();
        let mut x = x0;
        let track = |out: &mut SampledRun, x: &DVector<f64>| {
            if let Some(i) = self.angle {
                let th = x[i];
                let (lo, hi) = out.run.zero_dynamics.unwrap_or((th, th));
                out.run.zero_dynamics = Some((lo.min(th), hi.max(th)));
            }
        };
        track(&mut out, &x);
        let y0 = self.output(&x);
        out.run.end_output = y0;
        let fail = |out: &mut SampledRun, v: Violation| {
            out.run.violation = Some(v);
        };
        for k in 0..goal_step {
            let tk = k as f64 * scenario.h;
            if trace {
                samples.push(x.clone());
            }
            // The sample: q(t_k), its error to the recorded sample, the noisy reading.
            let q = match transform.core_state(&x, &z) {
                Ok(q) => q,
                Err(e) => {
                    fail(
                        &mut out,
                        Violation::Transform {
                            t: tk,
                            reason: e.to_string(),
                        },
                    );
                    return (out, samples);
                }
            };
            let e_k = &q - &traj.q[k];
            let noise = match exposure.noise {
                NoiseKind::Random => in_ball(&mut rng, nq, esize),
                NoiseKind::Adversarial => at_norm(-&e_k, esize),
            };
            out.max_state_error = out.max_state_error.max(noise.norm());
            let q_hat = &q + &noise;
            let omega = sampled_core_input(&traj.q[k], &traj.omega[k], gain, &q_hat);
            let mut x_hat = x.clone();
            x_hat.rows_mut(0, nq).copy_from(&q_hat);
            if let Some(i) = self.angle {
                x_hat[i] += match exposure.noise {
                    NoiseKind::Random if esize > 0.0 => rng.gen_range(-esize..=esize),
                    NoiseKind::Random => 0.0,
                    NoiseKind::Adversarial => {
                        esize * self.angle_sign(&x, &omega, traj, &e_k, i, esize)
                    }
                };
            }
            let u = match sampled_input(transform, &traj.q[k], &traj.omega[k], gain, &x_hat) {
                Ok((_, u)) => u,
                Err(e) => {
                    fail(
                        &mut out,
                        Violation::Transform {
                            t: tk,
                            reason: e.to_string(),
                        },
                    );
                    return (out, samples);
                }
            };
            let margin = scenario.input.margin(u.as_slice());
            out.run.min_input_margin = out.run.min_input_margin.min(margin);
            if !(margin >= 0.0) {
                fail(&mut out, Violation::Input { t: tk, margin });
                return (out, samples);
            }
            // The held disturbance of the sampled families.
            let held = match exposure.family {
                Family::Random => in_ball(&mut rng, m, dsize),
                Family::BangBang => {
                    DVector::from_fn(m, |_, _| if rng.gen_bool(0.5) { dsize } else { -dsize })
                        / (m as f64).sqrt()
                }
                _ => DVector::zeros(m),
            };
            let (u_held, held_norm) = (&u + &held, held.norm());
            // The exact ZOH nominal q̄_k(s) at the stage times of this step.
            let nominal: Vec<DVector<f64>> = self
                .stage
                .iter()
                .map(|f| f.apply(&traj.q[k], &traj.omega[k]))
                .collect();
            for j in 0..sub {
                let i = k * sub + j;
                let feel = |stage: usize, xs: &DVector<f64>| -> Result<_, String> {
                    if exposure.family.is_feedback() {
                        let push = self.push_at(exposure.family, id, &nominal[stage], xs, dsize)?;
                        let norm = push.norm();
                        Ok((plant.dynamics(xs, &(&u + push)), norm))
                    } else {
                        Ok((plant.dynamics(xs, &u_held), held_norm))
                    }
                };
                let stages = (|| {
                    let (k1, n1) = feel(2 * j, &x)?;
                    let (k2, n2) = feel(2 * j + 1, &(&x + &k1 * (dt / 2.0)))?;
                    let (k3, n3) = feel(2 * j + 1, &(&x + &k2 * (dt / 2.0)))?;
                    let (k4, n4) = feel(2 * j + 2, &(&x + &k3 * dt))?;
                    Ok::<_, String>((
                        (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0),
                        n1.max(n2).max(n3).max(n4),
                    ))
                })();
                if let Ok(q) = transform.core_state(&x, &z) {
                    out.run.max_core_error =
                        out.run.max_core_error.max((q - &nominal[2 * j]).amax());
                }
                let (step, pushed) = match stages {
                    Ok(s) => s,
                    Err(reason) => {
                        let t = i as f64 * dt;
                        fail(&mut out, Violation::Transform { t, reason });
                        return (out, samples);
                    }
                };
                out.max_disturbance = out.max_disturbance.max(pushed);
                x += step;
                let t1 = (i + 1) as f64 * dt;
                track(&mut out, &x);
                let y = self.output(&x);
                out.run.end_output = y;
                if let Some(set) = scenario.unsafe_sets.iter().position(|r| r.contains(y)) {
                    out.run.min_clearance = 0.0;
                    fail(&mut out, Violation::Unsafe { set, t: t1 });
                    return (out, samples);
                }
                out.run.min_clearance = out.run.min_clearance.min(scenario.clearance(y));
                if out.run.goal_time.is_none() && scenario.goal.contains(y) && t1 <= scenario.t_max
                {
                    out.run.goal_time = Some(t1);
                }
            }
        }
        if trace {
            samples.push(x.clone());
        }
        out.goal_margin = Some(scenario.goal.depth(out.run.end_output));
        if out.run.goal_time.is_none() {
            out.run.violation = Some(Violation::NoGoal {
                t: goal_step as f64 * scenario.h,
            });
        }
        (out, samples)
    }

    /// The sign `s` of the adversarial angle error `θ̂ = θ + s E`: the one whose held force
    /// `R(θ̂) ω`, felt at the true `θ`, pushes the core more along `Bᵀ P e_k` (ties: against
    /// `θ̇`, which lets the hold angle `|θ(t) − θ̂|` grow over the period).
    fn angle_sign(
        &self,
        x: &DVector<f64>,
        omega: &DVector<f64>,
        traj: &TrajectoryData,
        e_k: &DVector<f64>,
        angle: usize,
        e: f64,
    ) -> f64 {
        let transform = self.scenario.transform();
        let z = DVector::zeros(0);
        let g = &traj.bt_p * e_k;
        let score = |s: f64| -> f64 {
            let mut xh = x.clone();
            xh[angle] += s * e;
            let f = match transform.plant_input(&xh, &z, omega) {
                Ok((f, _)) => f,
                Err(_) => return 0.0,
            };
            match transform.core_input(x, &z, &f) {
                Ok(w) => g.dot(&w),
                Err(_) => 0.0,
            }
        };
        let (plus, minus) = (score(1.0), score(-1.0));
        if plus > minus {
            1.0
        } else if minus > plus {
            -1.0
        } else {
            // The rate is the coordinate after the angle (the zero dynamics' (θ, θ̇)).
            let rate = x.get(angle + 1).copied().unwrap_or(0.0);
            if rate > 0.0 {
                -1.0
            } else {
                1.0
            }
        }
    }

    /// The metric `P` of trajectory `id`.
    pub fn metric(&self, id: usize) -> &DMatrix<f64> {
        &self.trajectories[id].p
    }
}

mod campaign;
mod families;
pub use campaign::{campaign, settings, tally, CampaignRun, Setting, Tally};
use families::{at_norm, in_ball};
pub use families::{center, nearest_point, run_seed, Family, NoiseKind};

#[cfg(test)]
mod tests;
