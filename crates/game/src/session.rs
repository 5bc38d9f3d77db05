//! One player's authoritative simulation of one episode (issue 8): the player's command becomes
//! the linear-core input `ω` (with the optional assist; for the quadrotor and the car, a
//! velocity command tracked by the assist), the nonlinear plant is stepped through
//! its exact transform, and at the end the whole `ω` sequence is re-run by the independent
//! validated rollout (`plants::rollout`), which is what gets recorded.

use nalgebra::DVector;
use playsafe_certify::record::{episode, Provenance};
use playsafe_dataset::{Episode, SourceKind};
use playsafe_flat::LinearCore;
use playsafe_plants::rollout::{rollout, Drive, StopAt};
use playsafe_plants::sim::simulate_through_transform;
use playsafe_plants::{CoreLayout, GameCommand, InputBound, InputRule, Scenario};

use crate::protocol::CommandKind;

/// Velocity damping of the rigid-object family's assist, 1/s: with the assist the command is an
/// acceleration command, `p'' = cap · u_max · c − ASSIST_DAMPING · p'` per axis.
pub const ASSIST_DAMPING: f64 = 1.0;

/// The quadrotor's command is a velocity command `v = QUAD_SPEED · c` (m/s), tracked by the
/// assist (always on: the 4-chain per axis is not playable by hand).
pub const QUAD_SPEED: f64 = 1.5;

/// The quadrotor assist's gains on `(v − v_cmd, a, j)` per axis: poles −2, −2.5, −3 rad/s,
/// `(s + 2)(s + 2.5)(s + 3) = s³ + 7.5 s² + 18.5 s + 15`.
pub const QUAD_GAINS: [f64; 3] = [15.0, 18.5, 7.5];

/// The car's command speeds as fractions of its speed band `[v_min, v_max]`: a released stick
/// keeps the car going along its heading at `v_min + 0.1 (v_max − v_min)`, a full stick asks
/// for `v_min + 0.5 (v_max − v_min)` (0.7 and 1.5 m/s in the band `[0.5, 2.5]`): the nominal
/// keeps away from both ends of the band the certificate proves along the tube.
pub const CAR_SPEEDS: [f64; 2] = [0.1, 0.5];

/// The car assist's gain on the speed error and on the heading error (1/s), before saturation.
pub const CAR_GAIN: f64 = 2.0;

/// The command plus the assist is clipped to this fraction of the input bound (or the cap, if
/// larger), so that every nominal leaves the certificate's feedback an input margin.
pub const NOMINAL_LIMIT: f64 = 0.8;

/// An episode ends in Goal once the output has stayed inside Goal this long (s): a tube needs
/// room around the nominal's goal sample, which the first sample inside does not have.
pub const GOAL_DWELL: f64 = 1.0;

/// RK4 sub-steps per step for the live display (the recorded run is re-simulated by the
/// validated rollout at its own, finer step).
const LIVE_SUBSTEPS: usize = 4;

/// What the stick commands in scenario `s`: the welcome's `command` and, for a velocity
/// command, its speeds `[released, full stick]` (m/s; the quadrotor hovers when released).
pub fn stick(s: &Scenario) -> (CommandKind, Option<[f64; 2]>) {
    match Law::of(s) {
        Law::Core => (CommandKind::CoreInput, None),
        Law::Quadrotor => (CommandKind::Velocity, Some([0.0, QUAD_SPEED])),
        Law::Car(car) => (CommandKind::Velocity, Some(car.speeds)),
    }
}

/// How the session turns the stick into the core input `ω` (from the seam: the kind's
/// [`GameCommand`], its core layout and its input rule).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Law {
    /// The stick sets `ω` (scaled by the cap; with the assist, drift cancelled and damped).
    Core,
    /// A velocity command tracked on the quadrotor's chains of four integrators.
    Quadrotor,
    /// A velocity command tracked by the car's assist on its double integrators.
    Car(CarAssist),
}

impl Law {
    fn of(s: &Scenario) -> Self {
        let seam = s.plant.seam();
        if seam.game_command() == GameCommand::CoreInput {
            return Law::Core;
        }
        match (seam.core_layout(), seam.input_rule(&s.input)) {
            (CoreLayout::Chain { order: 1, .. }, Ok(InputRule::CarBand { car, lower, upper })) => {
                Law::Car(CarAssist::new(car.wheelbase, car.speed, lower, upper, s.h))
            }
            (CoreLayout::Chain { order: 3, .. }, _) => Law::Quadrotor,
            // A velocity command this file does not know how to track: the stick as `ω`.
            _ => Law::Core,
        }
    }
}

/// The car's assist: the stick is a velocity command (direction and speed) tracked through the
/// car's linear core, the double integrator `q = (X, Y, Ẋ, Ẏ)`, `ω = (Ẍ, Ÿ)` (DESIGN.md §3),
/// as a speed and a heading. A car cannot stand still (`v_min > 0`), so a released stick keeps
/// it going along its heading at the lower command speed.
///
/// Per step, at the speed `s = ‖v‖` and heading `v̂`, with `n̂` the left normal:
///
/// * the target: the stick's direction at the speed `clamp(|c| v_full, v_slow, v_full)` (a
///   released stick: the heading at `v_slow`), slowed in a turn to `max(v_slow, s* cos φ)`
///   where `φ` is the turn from `v̂` to the target direction (what tracking the velocity would
///   do, without ever braking below `v_slow`);
/// * along the path `a = v̂·ω = K (s* − s)`, across it `n̂·ω = s² tan δ / L` with
///   `tan δ = L K φ / s` (the heading turns at `θ̇ = K φ`);
/// * saturation at the current speed: `tan δ` inside `[tan(0.8 δ_lo), tan(0.8 δ_hi)]`, `a`
///   inside `0.8 [a_lo, a_hi]` ([`NOMINAL_LIMIT`]), the upper end lowered by `h (n̂·ω)² / s`,
///   the rise of `a = v̂·ω` over a step in a turn (`ω` is held while `v̂` turns towards it).
///
/// The speed stays between `v_slow` and `v_full` (or moves towards them from a start outside),
/// inside the speed band the certificate proves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarAssist {
    /// The wheelbase `L` (m).
    pub wheelbase: f64,
    /// The command speeds `[v_slow, v_full]` (m/s): [`CAR_SPEEDS`] of the speed band.
    pub speeds: [f64; 2],
    /// The nominal's acceleration band, [`NOMINAL_LIMIT`] × `[a_lo, a_hi]` (m/s²).
    pub accel: [f64; 2],
    /// The nominal's steering band as `[tan(0.8 δ_lo), tan(0.8 δ_hi)]`.
    pub tan_steer: [f64; 2],
    /// The step `h` (s).
    pub h: f64,
}

impl CarAssist {
    /// The assist of a car with wheelbase `L`, speed band `band = [v_min, v_max]` and input box
    /// `lower ≤ (a, δ) ≤ upper`, stepped at `h`.
    pub fn new(wheelbase: f64, band: [f64; 2], lower: [f64; 2], upper: [f64; 2], h: f64) -> Self {
        let span = band[1] - band[0];
        Self {
            wheelbase,
            speeds: CAR_SPEEDS.map(|f| band[0] + f * span),
            accel: [NOMINAL_LIMIT * lower[0], NOMINAL_LIMIT * upper[0]],
            tan_steer: [
                (NOMINAL_LIMIT * lower[1]).tan(),
                (NOMINAL_LIMIT * upper[1]).tan(),
            ],
            h,
        }
    }

    /// The speed `s*` and unit direction the stick `c` (unit disk) asks for at the velocity
    /// `v`, before the slow-down in turns.
    pub fn target(&self, v: [f64; 2], c: [f64; 2]) -> (f64, [f64; 2]) {
        let m = c[0].hypot(c[1]);
        if m > 0.0 {
            let speed = (m * self.speeds[1]).clamp(self.speeds[0], self.speeds[1]);
            (speed, [c[0] / m, c[1] / m])
        } else {
            let s = v[0].hypot(v[1]);
            (self.speeds[0], [v[0] / s, v[1] / s])
        }
    }

    /// The core input `ω = (Ẍ, Ÿ)` at the velocity `v = (Ẋ, Ẏ)` under the stick `c`; `0` at
    /// `v = 0`, where the car's flat map is singular (the step then leaves the domain).
    pub fn core_input(&self, v: [f64; 2], c: [f64; 2]) -> [f64; 2] {
        let s = v[0].hypot(v[1]);
        if !(s > 0.0) {
            return [0.0, 0.0];
        }
        let t = [v[0] / s, v[1] / s];
        let n = [-t[1], t[0]];
        let (speed, dir) = self.target(v, c);
        let turn = (t[0] * dir[1] - t[1] * dir[0]).atan2(t[0] * dir[0] + t[1] * dir[1]);
        let speed = (speed * turn.cos()).max(self.speeds[0]);
        let tan_delta =
            (self.wheelbase * CAR_GAIN * turn / s).clamp(self.tan_steer[0], self.tan_steer[1]);
        let lateral = s * s * tan_delta / self.wheelbase;
        let rise = self.h * lateral * lateral / s;
        let a = (CAR_GAIN * (speed - s)).clamp(self.accel[0], (self.accel[1] - rise).max(0.0));
        [a * t[0] + lateral * n[0], a * t[1] + lateral * n[1]]
    }
}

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
    law: Law,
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
            law: Law::of(scenario),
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
        let mut w = match &self.law {
            // q = (X, Y, Ẋ, Ẏ): speed and heading tracked inside the car's bands.
            Law::Car(car) => return DVector::from_vec(car.core_input([q[2], q[3]], c).to_vec()),
            Law::Quadrotor => {
                // q = (η, η', η'', η'''): track v_cmd per axis.
                let [k1, k2, k3] = QUAD_GAINS;
                return DVector::from_fn(2, |j, _| {
                    -k1 * (q[2 + j] - QUAD_SPEED * c[j]) - k2 * q[4 + j] - k3 * q[6 + j]
                });
            }
            Law::Core => {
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
            InputBound::Norm { max } => {
                let n = w.norm();
                if n > limit * max {
                    w *= limit * max / n;
                }
            }
            InputBound::Box { lower, upper } => {
                for j in 0..2 {
                    w[j] = w[j].clamp(limit * lower[j], limit * upper[j]);
                }
            }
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
            "command": match self.law {
                Law::Car(_) => "velocity (speed and heading, inside the car's bands)",
                Law::Quadrotor => "velocity",
                Law::Core if self.assist => "acceleration (drift cancelled, damping 1/s)",
                Law::Core => "core input",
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

    /// The car's speed and heading along the recorded samples: `x = (X, Y, θ, v)`.
    fn car_speeds(e: &Episode) -> Vec<f64> {
        e.samples.iter().map(|s| s.x[3]).collect()
    }

    /// The recorded car episode is a valid run of the plant: the validated re-run keeps the
    /// input box at every substep and stays in the speed band (else the transform refuses),
    /// and the recording agrees with its core states.
    fn assert_valid_car_recording(s: &Scenario, sess: &Session, e: &Episode) {
        let run = rollout(
            s,
            &sess.d,
            Drive::Core(&sess.omegas),
            s.h / 10.0,
            StopAt::InputsEnd,
        )
        .unwrap();
        assert!(
            !matches!(run.ending, playsafe_plants::rollout::Ending::Singular(_)),
            "{:?}",
            run.ending
        );
        assert!(run.min_input_margin.0 > 0.0, "{:?}", run.min_input_margin);
        assert_eq!(e.samples.len(), sess.steps() + 1);
        let core = LinearCore::for_plant(&s.plant);
        playsafe_certify::consistency::check_episode(
            s,
            &core,
            e,
            &playsafe_certify::consistency::Tolerances::CERTIFY,
        )
        .unwrap();
        let [lo, hi] = [0.5, 2.5];
        assert!(car_speeds(e).iter().all(|v| lo < *v && *v < hi));
    }

    /// The car follows a velocity command: it turns to the stick's direction and speeds up to
    /// the full-stick speed; released, it keeps its heading and slows to the lower command
    /// speed (it cannot stand still); its inputs stay inside the nominal's share of the box.
    #[test]
    fn the_car_follows_a_velocity_command() {
        // The command law alone: car-wide without its obstacles.
        let mut s = scenario("car-wide");
        s.unsafe_sets.clear();
        let mut sess = Session::new(&s, &[0.0, 0.0], false, 0.6);
        assert!(sess.assist());
        let Law::Car(car) = sess.law else {
            panic!("{:?}", sess.law)
        };
        assert_eq!(car.speeds, [0.7, 1.5]);
        // Up and to the right at full stick for 3 s.
        let dir = [0.6, 0.8];
        for _ in 0..150 {
            let st = sess.step(dir);
            assert!(st.ending.is_none(), "{:?}", st.y);
            assert!(s.input.contains(&st.u), "{:?}", st.u);
            assert!(st.u[0].abs() <= NOMINAL_LIMIT * 1.5 + 1e-9, "{:?}", st.u);
            assert!(st.u[1].abs() <= NOMINAL_LIMIT * 0.6 + 1e-9, "{:?}", st.u);
        }
        let x = sess.state().clone();
        assert!((x[2] - 0.8f64.atan2(0.6)).abs() < 0.01, "θ = {}", x[2]);
        assert!((x[3] - 1.5).abs() < 0.05, "v = {}", x[3]);
        // Released: straight on at 0.7 m/s.
        for _ in 0..150 {
            let st = sess.step([0.0, 0.0]);
            if st.ending.is_some() {
                break;
            }
        }
        let y = sess.state().clone();
        assert!((y[2] - x[2]).abs() < 1e-9, "θ = {} → {}", x[2], y[2]);
        assert!((y[3] - 0.7).abs() < 0.01, "v = {}", y[3]);
        let e = sess.record(1, SourceKind::OperatorModel, "bot", true);
        assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Aborted);
        assert_valid_car_recording(&s, &sess, &e);
    }

    /// Straight along the gate's axis at a small stick, the car drives through car-wide's gate
    /// into Goal, and the recording is a valid trajectory (Goal, no Unsafe, the input box).
    #[test]
    fn the_car_drives_through_the_gate_to_the_goal() {
        let s = scenario("car-wide");
        let mut sess = Session::new(&s, &[0.0, 0.0], true, 0.6);
        let mut end = None;
        for _ in 0..s.max_steps() {
            let y = sess.y();
            // Aim at the goal (6, 0) at the lower speed.
            let c = [6.0 - y[0], -y[1]];
            let n = c[0].hypot(c[1]).max(1e-9);
            if let Some(e) = sess.step([0.1 * c[0] / n, 0.1 * c[1] / n]).ending {
                end = Some(e);
                break;
            }
        }
        assert_eq!(end, Some(Ending::Goal));
        let e = sess.record(3, SourceKind::Human, "test", false);
        assert_eq!(e.end.outcome, playsafe_dataset::Outcome::Goal);
        assert_valid_car_recording(&s, &sess, &e);
        let run = rollout(
            &s,
            &sess.d,
            Drive::Core(&sess.omegas),
            s.h / 10.0,
            StopAt::InputsEnd,
        )
        .unwrap();
        run.is_valid(&s).unwrap();
    }

    /// Whatever the player does — turning back, full stick, released, tiny or noisy commands,
    /// switched often — the car stays inside its speed band and input box, and the recording
    /// is a valid trajectory of the plant up to its end.
    #[test]
    fn whatever_the_player_does_the_car_stays_in_its_bands() {
        use rand::{Rng, SeedableRng};
        let s = scenario("car-sbend");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for episode in 0..12 {
            let d = [rng.gen_range(-0.1..0.1), rng.gen_range(-0.1..0.1)];
            let mut sess = Session::new(&s, &d, rng.gen_bool(0.5), 0.6);
            let mut c = [0.0, 0.0];
            for k in 0..400 {
                if k % rng.gen_range(1..25) == 0 {
                    c = match rng.gen_range(0..5) {
                        0 => [0.0, 0.0],
                        1 => [-1.0, 0.0],
                        2 => [rng.gen_range(-0.02..0.02), rng.gen_range(-0.02..0.02)],
                        _ => [rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5)],
                    };
                }
                let st = sess.step(c);
                assert!(s.input.contains(&st.u), "episode {episode}: {:?}", st.u);
                if let Some(end) = st.ending {
                    assert_ne!(end, Ending::Aborted, "episode {episode} left the domain");
                    break;
                }
            }
            let e = sess.record(episode, SourceKind::Human, "fuzz", false);
            assert_valid_car_recording(&s, &sess, &e);
            let v = car_speeds(&e);
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
            assert!(lo > 0.7 - 0.02 && hi < 1.5 + 0.02, "speeds in [{lo}, {hi}]");
        }
    }
}
