//! One player's authoritative simulation of one episode (issue 8): the player's command becomes
//! the linear-core input `ω` (with the optional assist), the nonlinear plant is stepped through
//! its exact transform, and at the end the whole `ω` sequence is re-run by the independent
//! validated rollout (`plants::rollout`), which is what gets recorded.

use nalgebra::DVector;
use playsafe_certify::record::{episode, Provenance};
use playsafe_dataset::{Episode, SourceKind};
use playsafe_flat::LinearCore;
use playsafe_plants::rollout::{rollout, Drive, StopAt};
use playsafe_plants::sim::simulate_through_transform;
use playsafe_plants::{GameCommand, InputBound, Scenario};

/// Velocity damping of the rigid-object family's assist, 1/s: with the assist the command is an
/// acceleration command, `p'' = cap · u_max · c − ASSIST_DAMPING · p'` per axis.
pub const ASSIST_DAMPING: f64 = 1.0;

/// The quadrotor's command is a velocity command `v = QUAD_SPEED · c` (m/s), tracked by the
/// assist (always on: the 4-chain per axis is not playable by hand).
pub const QUAD_SPEED: f64 = 1.5;

/// The quadrotor assist's gains on `(v − v_cmd, a, j)` per axis: poles −2, −2.5, −3 rad/s,
/// `(s + 2)(s + 2.5)(s + 3) = s³ + 7.5 s² + 18.5 s + 15`.
pub const QUAD_GAINS: [f64; 3] = [15.0, 18.5, 7.5];

/// The command plus the assist is clipped to this fraction of the input bound (or the cap, if
/// larger), so that every nominal leaves the certificate's feedback an input margin.
pub const NOMINAL_LIMIT: f64 = 0.8;

/// An episode ends in Goal once the output has stayed inside Goal this long (s): a tube needs
/// room around the nominal's goal sample, which the first sample inside does not have.
pub const GOAL_DWELL: f64 = 1.0;

/// RK4 sub-steps per step for the live display (the recorded run is re-simulated by the
/// validated rollout at its own, finer step).
const LIVE_SUBSTEPS: usize = 4;

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// The output is in Goal at a step.
    Goal,
    /// The output entered Unsafe.
    Unsafe,
    /// `T_max` was reached.
    Timeout,
    /// The player aborted, or the plant left the transform's domain.
    Aborted,
}

/// One running episode.
pub struct Session {
    scenario: Scenario,
    core: LinearCore,
    /// The Init offset.
    pub d: Vec<f64>,
    x: DVector<f64>,
    z: DVector<f64>,
    omegas: Vec<DVector<f64>>,
    assist: bool,
    cap: f64,
    /// Consecutive steps with the output inside Goal.
    in_goal: usize,
}

/// What one step produced.
pub struct Step {
    /// Step index (after the step).
    pub k: u64,
    /// Plant state.
    pub x: Vec<f64>,
    /// Output.
    pub y: [f64; 2],
    /// Plant input at the step's start.
    pub u: Vec<f64>,
    /// Set when the episode is over.
    pub ending: Option<Ending>,
}

impl Session {
    /// An episode of `scenario` from Init offset `d`.
    pub fn new(scenario: &Scenario, d: &[f64], assist: bool, cap: f64) -> Self {
        let assist = assist || scenario.plant.seam().game_command() == GameCommand::Velocity;
        Self {
            core: LinearCore::for_plant(&scenario.plant),
            scenario: scenario.clone(),
            d: d.to_vec(),
            x: scenario.init.state(d),
            z: scenario.init.extension.clone(),
            omegas: Vec::new(),
            assist,
            cap,
            in_goal: 0,
        }
    }

    /// Whether the assist is on.
    pub fn assist(&self) -> bool {
        self.assist
    }

    /// The plant state.
    pub fn state(&self) -> &DVector<f64> {
        &self.x
    }

    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.omegas.len()
    }

    /// The core input for the command `c` (unit disk) at the current state.
    fn core_input(&self, c: [f64; 2], q: &DVector<f64>) -> DVector<f64> {
        let norm = c[0].hypot(c[1]);
        let c = if norm > 1.0 {
            [c[0] / norm, c[1] / norm]
        } else {
            c
        };
        let command = self.scenario.plant.seam().game_command();
        let mut w = match command {
            GameCommand::Velocity => {
                // q = (η, η', η'', η'''): track v_cmd per axis.
                let [k1, k2, k3] = QUAD_GAINS;
                DVector::from_fn(2, |j, _| {
                    -k1 * (q[2 + j] - QUAD_SPEED * c[j]) - k2 * q[4 + j] - k3 * q[6 + j]
                })
            }
            GameCommand::CoreInput => {
                let umax = match &self.scenario.input {
                    InputBound::Norm { max } => *max,
                    InputBound::Box { upper, .. } => {
                        upper.iter().copied().fold(f64::INFINITY, f64::min)
                    }
                };
                let mut w = DVector::from_fn(2, |j, _| self.cap * umax * c[j]);
                if self.assist {
                    // Cancel the drift of the velocity rows, add damping.
                    let drift = &self.core.a * q + &self.core.c;
                    for j in 0..2 {
                        let row = (0..self.core.b.nrows())
                            .find(|&r| self.core.b[(r, j)] != 0.0)
                            .unwrap_or(0);
                        w[j] -= drift[row] + ASSIST_DAMPING * q[row];
                    }
                }
                w
            }
        };
        // The nominal keeps NOMINAL_LIMIT of the bound (at least the cap): the certificate's
        // feedback needs the rest as its input margin.
        let limit = NOMINAL_LIMIT.max(self.cap);
        match &self.scenario.input {
            InputBound::Norm { max } if command == GameCommand::CoreInput => {
                let n = w.norm();
                if n > limit * max {
                    w *= limit * max / n;
                }
            }
            InputBound::Box { lower, upper } if command == GameCommand::CoreInput => {
                for j in 0..2 {
                    w[j] = w[j].clamp(limit * lower[j], limit * upper[j]);
                }
            }
            _ => {}
        }
        w
    }

    /// One step `h` under command `c`.
    pub fn step(&mut self, c: [f64; 2]) -> Step {
        let transform = self.scenario.transform();
        let plant = self.scenario.plant.plant();
        let k = self.omegas.len() as u64 + 1;
        let fail = |s: &Self| Step {
            k,
            x: s.x.as_slice().to_vec(),
            y: s.y(),
            u: vec![0.0; plant.input_dim()],
            ending: Some(Ending::Aborted),
        };
        let Ok(q) = transform.core_state(&self.x, &self.z) else {
            return fail(self);
        };
        let w = self.core_input(c, &q);
        let Ok((u, _)) = transform.plant_input(&self.x, &self.z, &w) else {
            return fail(self);
        };
        let Ok(run) = simulate_through_transform(
            plant,
            transform,
            &self.x,
            &self.z,
            std::slice::from_ref(&w),
            self.scenario.h,
            LIVE_SUBSTEPS,
        ) else {
            return fail(self);
        };
        let last = run.last().expect("one step");
        self.x = last.x.clone();
        self.z = last.z.clone();
        self.omegas.push(w);
        let y = self.y();
        let t = self.omegas.len() as f64 * self.scenario.h;
        self.in_goal = if self.scenario.goal.contains(y) {
            self.in_goal + 1
        } else {
            0
        };
        let dwell = (GOAL_DWELL / self.scenario.h).round() as usize;
        let ending = if self.scenario.unsafe_sets.iter().any(|s| s.contains(y)) {
            Some(Ending::Unsafe)
        } else if self.in_goal >= dwell {
            Some(Ending::Goal)
        } else if t >= self.scenario.t_max - 1e-9 {
            Some(if self.in_goal > 0 {
                Ending::Goal
            } else {
                Ending::Timeout
            })
        } else {
            None
        };
        Step {
            k,
            x: self.x.as_slice().to_vec(),
            y,
            u: u.as_slice().to_vec(),
            ending,
        }
    }

    fn y(&self) -> [f64; 2] {
        let out = self.scenario.plant.plant().output_coords();
        [self.x[out[0]], self.x[out[1]]]
    }

    /// The recorded episode: the `ω` sequence re-run by the validated rollout (substep checks
    /// of Unsafe and the input bound) to its end, with honest provenance (outcome `goal` when
    /// the run ends inside Goal). `aborted`
    /// forces the outcome `aborted` for an episode the player ended.
    pub fn record(&self, id: u64, kind: SourceKind, name: &str, aborted: bool) -> Episode {
        let settings = serde_json::json!({
            "game": "playsafe play",
            "assist": self.assist,
            "cap": self.cap,
            "command": if self.scenario.plant.seam().game_command() == GameCommand::Velocity {
                "velocity"
            } else if self.assist {
                "acceleration (drift cancelled, damping 1/s)"
            } else {
                "core input"
            },
        });
        let who = Provenance {
            source: kind,
            name,
            settings,
        };
        let max_dt = self.scenario.h / 10.0;
        match rollout(
            &self.scenario,
            &self.d,
            Drive::Core(&self.omegas),
            max_dt,
            StopAt::InputsEnd,
        ) {
            Ok(run) => {
                let mut e = episode(&self.scenario, &run, id, &self.d, who);
                let at_t_max =
                    self.omegas.len() as f64 * self.scenario.h >= self.scenario.t_max - 1e-9;
                if aborted {
                    e.end.outcome = playsafe_dataset::Outcome::Aborted;
                } else if e.end.outcome == playsafe_dataset::Outcome::Aborted && at_t_max {
                    // The inputs ran out at T_max outside Goal: that is a timeout.
                    e.end.outcome = playsafe_dataset::Outcome::Timeout;
                }
                e
            }
            Err(_) => unreachable_empty(&self.scenario, id, &self.d, who),
        }
    }
}

/// An episode with no steps (only when the ω sequence had the wrong dimension, which the
/// session never produces).
fn unreachable_empty(s: &Scenario, id: u64, d: &[f64], who: Provenance) -> Episode {
    let run = rollout(s, d, Drive::Core(&[]), s.h / 10.0, StopAt::InputsEnd)
        .expect("an empty input sequence is well formed");
    let mut e = episode(s, &run, id, d, who);
    e.end.outcome = playsafe_dataset::Outcome::Aborted;
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(name: &str) -> Scenario {
        Scenario::resolve(
            name,
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets"),
        )
        .unwrap()
    }

    /// With the assist, a steady command toward the goal reaches it on the rigid object, and
    /// the recorded episode is the validated re-run with the same outcome.
    #[test]
    fn the_assisted_rigid_object_flies_to_the_goal() {
        let s = scenario("rigid-object");
        let mut sess = Session::new(&s, &[0.0, 0.0], true, 0.6);
        let mut end = None;
        for _ in 0..s.max_steps() {
            let y = sess.y();
            let x = sess.state().clone();
            // Aim at the goal (2, 0) with a velocity-tracking command.
            let v_des = [(2.0 - y[0]).clamp(-0.5, 0.5), (0.0 - y[1]).clamp(-0.5, 0.5)];
            let c = [2.0 * (v_des[0] - x[1]), 2.0 * (v_des[1] - x[3])];
            let st = sess.step(c);
            if let Some(e) = st.ending {
                end = Some(e);
                break;
            }
        }
        assert_eq!(end, Some(Ending::Goal));
        let e = sess.record(0, SourceKind::Human, "test", false);
        assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Goal);
        assert_eq!(e.start.source, SourceKind::Human);
        assert_eq!(e.samples.len(), sess.steps() + 1);
        // The recorded inputs keep the bound with the cap's margin.
        assert!(e
            .samples
            .iter()
            .filter_map(|s| s.omega.as_ref())
            .all(|w| w[0].hypot(w[1]) <= NOMINAL_LIMIT * 2.0 + 1e-12));
    }

    /// The quadrotor's velocity command keeps it flying and inside its input band.
    #[test]
    fn the_quadrotor_follows_a_velocity_command() {
        let s = scenario("quadrotor-2d");
        let mut sess = Session::new(&s, &[0.0, 0.0], false, 0.6);
        assert!(sess.assist());
        for _ in 0..150 {
            let st = sess.step([1.0, 0.0]);
            assert!(st.ending.is_none());
            assert!(s.input.contains(&st.u), "{:?}", st.u);
        }
        let x = sess.state();
        assert!((x[3] - QUAD_SPEED).abs() < 0.1, "Ẋ = {}", x[3]);
        let e = sess.record(1, SourceKind::OperatorModel, "bot", true);
        assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Aborted);
        assert_eq!(e.start.source, SourceKind::OperatorModel);
        // Hovering in place until T_max is a timeout.
        let mut sess = Session::new(&s, &[0.0, 0.0], true, 0.6);
        while sess.step([0.0, 0.0]).ending.is_none() {}
        let e = sess.record(2, SourceKind::Human, "t", false);
        assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Timeout);
    }
}
