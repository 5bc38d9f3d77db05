//! The operator model's hands and eyes: what it knows of the scenario ([`Scene`], read from the
//! `welcome` message), the route it plans once per episode ([`Route`]) and the person-like
//! decision loop ([`Pilot`]: reaction delay, intermittent corrections, noisy commands).
//!
//! Nothing here talks to the network, so the heuristic is tested against a small in-test
//! simulation of the server's command laws.

use std::collections::VecDeque;

use anyhow::{anyhow, bail, Context};
use playsafe_planner::global::{self, GlobalSettings};
use playsafe_plants::geometry::{ConvexPolygon, Point, Region};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

/// Speed of a velocity command at full stick for the quadrotor (m/s, the server's law).
pub(crate) const QUADROTOR_SPEED: f64 = 1.5;
/// Route clearances tried in turn (m): the first one that has a path is used, so open
/// scenarios get a wide berth and the maze's 0.25 m passages still fit.
const ROUTE_CLEARANCES: [f64; 6] = [0.3, 0.22, 0.16, 0.12, 0.1, 0.08];
/// Gain of the velocity tracking (1/s): the wanted acceleration is `K_V (v_des − v)` on top
/// of cancelling the damping at `v_des`.
const K_V: f64 = 1.5;
/// The same for the quadrotor's velocity command (dimensionless: extra command per m/s).
const K_VQ: f64 = 0.5;
/// Gain pulling back onto the route across it (1/s).
const K_CROSS: f64 = 1.5;
/// Speed at which the model arrives at the goal point (m/s).
const ARRIVE_SPEED: f64 = 0.15;
/// Slowest speed through a sharp corner (m/s).
const CORNER_SPEED: f64 = 0.2;
/// How fast the wanted speed may grow with the distance to the next slow point (1/s).
const BRAKE: f64 = 0.8;
/// Below this clearance from Unsafe the model slows down in proportion (m).
const CAUTION: f64 = 0.3;
/// Never slower than this fraction of the route speed because of nearby obstacles.
const CAUTION_FLOOR: f64 = 0.35;

/// Which of the server's command laws applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum PlantKind {
    /// `x = (X, Ẋ, Y, Ẏ)`; acceleration command.
    PointMass,
    /// `x = (X, Ẋ, Y, Ẏ, θ, θ̇)`; acceleration command (its output has the point mass's
    /// dynamics).
    RigidObject,
    /// `x = (X, Y, θ, Ẋ, Ẏ, θ̇)`; velocity command.
    Quadrotor,
}

/// The per-axis force field `bias − stiffness p + damping v` of the rigid family.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Drift {
    pub bias: f64,
    pub stiffness: f64,
    pub damping: f64,
}

impl Drift {
    pub fn accel(&self, p: f64, v: f64) -> f64 {
        self.bias - self.stiffness * p + self.damping * v
    }
}

/// What the operator model knows of the game: from `welcome`.
#[derive(Clone, Debug)]
pub(crate) struct Scene {
    pub kind: PlantKind,
    pub drift: Drift,
    pub goal: Region,
    pub unsafe_sets: Vec<Region>,
    /// Norm bound of the input (rigid family); 1 for a box bound.
    pub u_max: f64,
    pub h: f64,
    pub cap: f64,
    pub assist: bool,
}

fn number(v: &Value, what: &str) -> anyhow::Result<f64> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| anyhow!("scenario: {what} is not a finite number"))
}

fn point(v: &Value, what: &str) -> anyhow::Result<Point> {
    match v.as_array().map(Vec::as_slice) {
        Some([a, b]) => Ok([number(a, what)?, number(b, what)?]),
        _ => bail!("scenario: {what} is not a point [x, y]"),
    }
}

/// A set of the certificate schema: `{"shape":"disk",…}` or `{"shape":"polygon",…}`.
fn region(v: &Value, what: &str) -> anyhow::Result<Region> {
    match v["shape"].as_str() {
        Some("disk") => Ok(Region::Disk {
            center: point(&v["center"], what)?,
            radius: number(&v["radius"], what)?,
        }),
        Some("polygon") => {
            let vertices = v["vertices"]
                .as_array()
                .ok_or_else(|| anyhow!("scenario: {what} has no vertices"))?
                .iter()
                .map(|p| point(p, what))
                .collect::<anyhow::Result<Vec<Point>>>()?;
            let poly = ConvexPolygon::from_vertices(&vertices)
                .with_context(|| format!("scenario: {what}"))?;
            Ok(Region::Polygon(poly))
        }
        other => bail!("scenario: {what} has an unknown shape {other:?}"),
    }
}

impl Scene {
    /// Reads the certificate's scenario object of `welcome`.
    pub fn from_welcome(scenario: &Value, h: f64, cap: f64, assist: bool) -> anyhow::Result<Self> {
        let plant = &scenario["plant"];
        let kind = match plant["kind"].as_str() {
            Some("point-mass") => PlantKind::PointMass,
            Some("rigid-object") => PlantKind::RigidObject,
            Some("quadrotor-2d") => PlantKind::Quadrotor,
            other => bail!("scenario: unknown plant kind {other:?}"),
        };
        let drift = if kind == PlantKind::Quadrotor {
            Drift {
                bias: 0.0,
                stiffness: 0.0,
                damping: 0.0,
            }
        } else {
            Drift {
                bias: number(&plant["bias"], "plant.bias")?,
                stiffness: number(&plant["stiffness"], "plant.stiffness")?,
                damping: number(&plant["damping"], "plant.damping")?,
            }
        };
        let unsafe_sets = scenario["unsafe"]
            .as_array()
            .ok_or_else(|| anyhow!("scenario: no unsafe list"))?
            .iter()
            .enumerate()
            .map(|(i, s)| region(s, &format!("unsafe set {i}")))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let input = &scenario["input"];
        let u_max = match input["kind"].as_str() {
            Some("norm") => number(&input["max"], "input.max")?,
            _ => 1.0,
        };
        if !(h > 0.0 && cap > 0.0 && u_max > 0.0) {
            bail!("welcome: h = {h}, cap = {cap} and the input bound {u_max} must be positive");
        }
        Ok(Self {
            kind,
            drift,
            goal: region(&scenario["goal"], "goal")?,
            unsafe_sets,
            u_max,
            h,
            cap,
            assist,
        })
    }

    /// The output velocity `(Ẋ, Ẏ)` in a plant state.
    pub fn velocity(&self, x: &[f64]) -> Point {
        let (i, j) = match self.kind {
            PlantKind::PointMass | PlantKind::RigidObject => (1, 3),
            PlantKind::Quadrotor => (3, 4),
        };
        [
            x.get(i).copied().unwrap_or(0.0),
            x.get(j).copied().unwrap_or(0.0),
        ]
    }

    /// Cruise speed along the route (m/s).
    fn cruise_speed(&self) -> f64 {
        match self.kind {
            PlantKind::Quadrotor => 1.1,
            _ => 0.8,
        }
    }

    /// The (unclipped, noise-free) stick command that tracks the velocity `vd` from the
    /// believed position `p` and velocity `v`.
    fn command_for(&self, p: Point, v: Point, vd: Point) -> Point {
        let mut c = [0.0; 2];
        for i in 0..2 {
            c[i] = match self.kind {
                PlantKind::Quadrotor => (vd[i] + K_VQ * (vd[i] - v[i])) / QUADROTOR_SPEED,
                _ => {
                    // Wanted acceleration a = (1 + K_V)(vd − v). With the assist the command
                    // gives p'' = cap·u_max·c − v; without it p'' = drift + cap·u_max·c.
                    let a = (1.0 + K_V) * (vd[i] - v[i]);
                    let needed = if self.assist {
                        a + v[i]
                    } else {
                        a - self.drift.accel(p[i], v[i])
                    };
                    needed / (self.cap * self.u_max)
                }
            };
        }
        c
    }
}

fn dist(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn unit(a: Point, b: Point) -> Point {
    let d = dist(a, b);
    if d > 0.0 {
        [(b[0] - a[0]) / d, (b[1] - a[1]) / d]
    } else {
        [0.0, 0.0]
    }
}

/// Scales `c` into the unit disk.
pub(crate) fn clip_unit(c: Point) -> Point {
    let n = c[0].hypot(c[1]);
    if n > 1.0 {
        [c[0] / n, c[1] / n]
    } else {
        c
    }
}

/// A polyline from the start to the Goal centre that keeps clear of Unsafe, and how far along
/// it the model has got.
#[derive(Clone, Debug)]
pub(crate) struct Route {
    pub points: Vec<Point>,
    /// The segment being followed: `points[seg] → points[seg + 1]`.
    seg: usize,
    /// The clearance the route was planned with (0 for the straight fallback).
    pub clearance: f64,
}

impl Route {
    /// Plans the route with the planner's grid A*, with the widest clearance that has a path;
    /// the straight line to the Goal centre when none has.
    pub fn plan(scene: &Scene, start: Point) -> Self {
        for clearance in ROUTE_CLEARANCES {
            let settings = GlobalSettings {
                clearance,
                ..GlobalSettings::default()
            };
            if let Ok(path) = global::find_path(&scene.unsafe_sets, &scene.goal, start, &settings) {
                if path.points.len() >= 2 {
                    return Self {
                        points: path.points,
                        seg: 0,
                        clearance,
                    };
                }
            }
        }
        Self {
            points: vec![start, global::region_center(&scene.goal)],
            seg: 0,
            clearance: 0.0,
        }
    }

    /// The velocity a person would aim for at `p`: along the current segment at a speed that
    /// slows for corners, for the goal and near obstacles, plus a pull back onto the route.
    pub fn steer(&mut self, p: Point, scene: &Scene) -> Point {
        let cruise = scene.cruise_speed();
        // Move on to the next segment once past the end of this one, or close to its end.
        while self.seg + 2 < self.points.len() {
            let (a, b) = (self.points[self.seg], self.points[self.seg + 1]);
            let len = dist(a, b).max(1e-9);
            let s = ((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / (len * len);
            if s >= 1.0 || dist(p, b) < 0.05 {
                self.seg += 1;
            } else {
                break;
            }
        }
        let (a, b) = (self.points[self.seg], self.points[self.seg + 1]);
        let caution =
            (global::clearance(&scene.unsafe_sets, p) / CAUTION).clamp(CAUTION_FLOOR, 1.0);
        if self.seg + 2 == self.points.len() {
            // Last leg: head straight for the goal point, slowing down on the way in.
            let d = dist(p, b);
            let speed = (ARRIVE_SPEED + BRAKE * d).min(cruise * caution);
            let t = unit(a, b);
            let along = ((p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1]).max(0.0);
            if along < dist(a, b) - 0.3 {
                // Still far: follow the segment like the others.
                return follow(p, a, b, speed);
            }
            let u = unit(p, b);
            return [u[0] * speed, u[1] * speed];
        }
        let c = self.points[self.seg + 2];
        let (t1, t2) = (unit(a, b), unit(b, c));
        let cos_turn = (t1[0] * t2[0] + t1[1] * t2[1]).clamp(-1.0, 1.0);
        let corner = CORNER_SPEED + (cruise - CORNER_SPEED) * (1.0 + cos_turn) / 2.0;
        let to_end = dist(p, b);
        let speed = (corner + BRAKE * to_end).min(cruise) * caution;
        follow(p, a, b, speed)
    }
}

/// Along the segment `a → b` at `speed`, plus the pull back onto it.
fn follow(p: Point, a: Point, b: Point, speed: f64) -> Point {
    let t = unit(a, b);
    let along = (p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1];
    let q = [a[0] + along * t[0], a[1] + along * t[1]];
    [
        speed * t[0] + K_CROSS * (q[0] - p[0]),
        speed * t[1] + K_CROSS * (q[1] - p[1]),
    ]
}

/// One observation: the state message of step `k` (`k = −1` for the initial state).
#[derive(Clone, Copy, Debug)]
struct Obs {
    k: i64,
    y: Point,
    v: Point,
}

/// The person-like decision loop of one episode.
#[derive(Clone, Debug)]
pub(crate) struct Pilot {
    scene: Scene,
    pub route: Route,
    reaction_steps: i64,
    noise: f64,
    rng: ChaCha8Rng,
    /// Observations not yet old enough to act on, and the newest one that is (first).
    history: VecDeque<Obs>,
    next_decision: i64,
}

impl Pilot {
    /// A new episode from the initial output `y0` with velocity `v0`.
    pub fn new(scene: &Scene, y0: Point, v0: Point, reaction: f64, noise: f64, seed: u64) -> Self {
        let route = Route::plan(scene, y0);
        Self {
            scene: scene.clone(),
            route,
            reaction_steps: (reaction.max(0.0) / scene.h).round() as i64,
            noise: noise.max(0.0),
            rng: ChaCha8Rng::seed_from_u64(seed),
            history: VecDeque::from([Obs {
                k: -1,
                y: y0,
                v: v0,
            }]),
            next_decision: 0,
        }
    }

    /// The first command, decided from the initial state during the countdown.
    pub fn first_command(&mut self) -> Point {
        let obs = self.history[0];
        self.next_decision = self.hold_steps();
        self.decide(obs, 0.0)
    }

    /// Takes the state of step `k`; returns a new command when a correction is due.
    pub fn observe(&mut self, k: u64, y: Point, v: Point) -> Option<Point> {
        let k = k as i64;
        self.history.push_back(Obs { k, y, v });
        let seen_by = k - self.reaction_steps;
        while self.history.len() >= 2 && self.history[1].k <= seen_by {
            self.history.pop_front();
        }
        if k < self.next_decision {
            return None;
        }
        self.next_decision = k + self.hold_steps();
        let obs = self.history[0];
        let age = (k - obs.k) as f64 * self.scene.h;
        Some(self.decide(obs, age))
    }

    /// Steps until the next correction: 0.1–0.3 s.
    fn hold_steps(&mut self) -> i64 {
        let hold: f64 = self.rng.gen_range(0.1..=0.3);
        ((hold / self.scene.h).round() as i64).max(1)
    }

    /// A standard normal number (Box–Muller).
    fn gaussian(&mut self) -> f64 {
        let u1: f64 = 1.0 - self.rng.gen::<f64>(); // (0, 1]
        let u2: f64 = self.rng.gen();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The command from an observation `age` seconds old: the position is extrapolated over
    /// the age with the seen velocity (a person anticipates), the velocity is taken as seen.
    fn decide(&mut self, obs: Obs, age: f64) -> Point {
        let p = [obs.y[0] + obs.v[0] * age, obs.y[1] + obs.v[1] * age];
        let vd = self.route.steer(p, &self.scene);
        let c = self.scene.command_for(p, obs.v, vd);
        let c = clip_unit(c);
        let n = [self.gaussian() * self.noise, self.gaussian() * self.noise];
        clip_unit([c[0] + n[0], c[1] + n[1]])
    }
}

#[cfg(test)]
mod tests;
