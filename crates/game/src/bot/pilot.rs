//! The person-like decision loop of one episode: reaction delay, intermittent corrections,
//! an internal model to anticipate with, noisy commands.

use std::collections::VecDeque;

use playsafe_plants::geometry::Point;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::route::Route;
use super::scene::{Axes, PlantKind, Scene};

/// The reflex of [`Pilot::evade`] looks this much further than the stopping time (s).
const EVADE_SLACK: f64 = 0.3;

/// Within this distance of Unsafe (m), [`Pilot::evade`] does not follow a route into it.
const EVADE_NEAR: f64 = 0.15;

/// The speed away from the obstacle that [`Pilot::evade`] aims for (m/s).
const EVADE_SPEED: f64 = 0.2;

/// How far ahead [`Pilot::escape`] runs the internal model (s).
const ESCAPE_HORIZON: f64 = 1.5;

/// The clearance (m) over [`ESCAPE_HORIZON`] that lets [`Pilot::evade`]'s swerve, or a
/// chosen escape, stand.
const ESCAPE_MARGIN: f64 = 0.2;

/// The stick directions [`Pilot::escape`] weighs.
const ESCAPE_DIRECTIONS: usize = 16;

/// Scales `c` into the unit disk.
pub(crate) fn clip_unit(c: Point) -> Point {
    let n = c[0].hypot(c[1]);
    if n > 1.0 {
        [c[0] / n, c[1] / n]
    } else {
        c
    }
}

/// One observation: the state message after `k` steps (`k = 0`: the initial state).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Obs {
    pub k: i64,
    y: Point,
    v: Point,
}

/// The person-like decision loop of one episode.
#[derive(Clone, Debug)]
pub(crate) struct Pilot {
    scene: Scene,
    pub route: Route,
    pub reaction_steps: i64,
    noise: f64,
    rng: ChaCha8Rng,
    /// Observations not yet old enough to act on, and the newest one that is (first).
    pub history: VecDeque<Obs>,
    next_decision: i64,
    /// The command in force on the step to state `k`, as the server reported it (index 0
    /// unused): the model's exact memory of what it did, late commands included.
    applied: Vec<Point>,
    /// The last command sent (in force soon).
    last_sent: Point,
    /// The internal model's open-loop run of the commands in force, one state per step from
    /// the initial state: it supplies what the model cannot see (the quadrotor's acceleration
    /// and jerk) when predicting from an observation.
    model: Vec<Axes>,
    /// Whether the last decision was [`Pilot::evade`]'s.
    evading: bool,
    /// The full-stick command of the last decision, if it was [`Pilot::escape`]'s.
    escaping: Option<Point>,
}

impl Pilot {
    /// A new episode from the initial output `y0` with velocity `v0` (at rest otherwise).
    pub fn new(scene: &Scene, y0: Point, v0: Point, reaction: f64, noise: f64, seed: u64) -> Self {
        let route = Route::plan(scene, y0);
        let start = [0, 1].map(|i| [y0[i], v0[i], 0.0, 0.0]);
        Self {
            scene: scene.clone(),
            route,
            reaction_steps: (reaction.max(0.0) / scene.h).round() as i64,
            noise: noise.max(0.0),
            rng: ChaCha8Rng::seed_from_u64(seed),
            history: VecDeque::from([Obs { k: 0, y: y0, v: v0 }]),
            next_decision: 0,
            applied: vec![[0.0, 0.0]],
            last_sent: [0.0, 0.0],
            model: vec![start],
            evading: false,
            escaping: None,
        }
    }

    /// The first command, decided from the initial state during the countdown.
    pub fn first_command(&mut self) -> Point {
        let obs = self.history[0];
        self.next_decision = self.hold_steps();
        self.decide(obs, 0)
    }

    /// Takes the state after `k` steps and the command that was in force on the step to it;
    /// returns a new command when a correction is due.
    pub fn observe(&mut self, k: u64, y: Point, v: Point, in_force: Point) -> Option<Point> {
        let k = k as i64;
        if k < 1 {
            return None;
        }
        // Steps whose state never arrived keep the previous command.
        while (self.applied.len() as i64) < k {
            let prev = *self.applied.last().expect("index 0");
            self.applied.push(prev);
        }
        if let Some(c) = self.applied.get_mut(k as usize) {
            *c = in_force;
        } else {
            self.applied.push(in_force);
        }
        while (self.model.len() as i64) <= k {
            let j = self.model.len();
            let next = self.scene.model_step(self.model[j - 1], self.applied[j]);
            self.model.push(next);
        }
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
        Some(self.decide(obs, k))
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

    /// The command in force on step `j` (the step that leads to state `j`): as reported, or
    /// the last one sent for steps not seen yet.
    fn command_at(&self, j: i64) -> Point {
        usize::try_from(j)
            .ok()
            .and_then(|j| self.applied.get(j))
            .copied()
            .unwrap_or(self.last_sent)
    }

    /// The command at step `now` from an older observation: like a person, the model
    /// anticipates, predicting the state at `now` from the seen one and the commands it has
    /// given since.
    fn decide(&mut self, obs: Obs, now: i64) -> Point {
        // The state now, predicted once from the observation.
        let x = self.predict_axes(obs, now);
        let (p, v) = ([x[0][0], x[1][0]], [x[0][1], x[1][1]]);
        let lead = self.scene.handling().lead;
        let route = if lead > 0.0 {
            // Steer from where the slow response will carry it with the command held.
            let ahead = self.held(x, lead);
            self.route.steer(ahead, &self.scene)
        } else {
            self.route.steer(p, &self.scene)
        };
        let evading = self.evade(p, v, route);
        if evading.is_none() && self.evading {
            // Past the obstacle: a new route from here (the old one may lie behind it).
            self.route = Route::plan(&self.scene, p);
        }
        self.evading = evading.is_some();
        let vd = evading.unwrap_or(route);
        let swerve = clip_unit(self.scene.command_for(p, v, vd));
        let was_escaping = self.escaping.is_some();
        // Faster than it would ever fly itself (a start velocity) or swerving: look ahead.
        let fast = v[0].hypot(v[1]) > self.scene.handling().cruise;
        self.escaping = if self.scene.kind.rigid() && (fast || evading.is_some()) {
            self.escape(x, vd, evading.is_some())
        } else {
            None
        };
        if was_escaping && self.escaping.is_none() {
            // Out of the way: a new route from here.
            self.route = Route::plan(&self.scene, p);
        }
        let c = self.escaping.unwrap_or(swerve);
        let n = [self.gaussian() * self.noise, self.gaussian() * self.noise];
        let c = clip_unit([c[0] + n[0], c[1] + n[1]]);
        self.last_sent = c;
        c
    }

    /// A person's reflex near an obstacle (a start with a velocity, DESIGN.md §2 "Init in p
    /// dimensions"): if the body would enter Unsafe coasting on before it could stop (the
    /// straight line `p + v t` up to the stopping time at half the commanded acceleration,
    /// plus [`EVADE_SLACK`]), or, right after such a swerve, it is within [`EVADE_NEAR`] of
    /// Unsafe and the route's velocity `route` points into it, it swerves: along the set's tangent, on the side the
    /// velocity (or the route, when slow) leans to, drifting away from it at [`EVADE_SPEED`]
    /// (a new route is planned once past it). `None` otherwise. The rigid object and the
    /// point mass only (the quadrotor's and the car's velocity commands have their own
    /// response).
    fn evade(&self, p: Point, v: Point, route: Point) -> Option<Point> {
        if !matches!(
            self.scene.kind,
            PlantKind::RigidObject | PlantKind::PointMass
        ) {
            return None;
        }
        let speed = v[0].hypot(v[1]);
        let swerve = |r: &playsafe_plants::geometry::Region, lean: Point, keep: f64| {
            let q = r.nearest_point(p);
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            let d = dx.hypot(dy).max(1e-9);
            let n = [dx / d, dy / d];
            let mut t = [-n[1], n[0]];
            if t[0] * lean[0] + t[1] * lean[1] < 0.0 {
                t = [-t[0], -t[1]];
            }
            [
                keep * t[0] + EVADE_SPEED * n[0],
                keep * t[1] + EVADE_SPEED * n[1],
            ]
        };
        let cruise = self.scene.handling().cruise;
        if speed > 1e-6 {
            let a = 0.5 * self.scene.cap * self.scene.u_max;
            let horizon = speed / a + EVADE_SLACK;
            let steps = (horizon / self.scene.h).ceil().max(1.0) as usize;
            for i in 1..=steps {
                let t = horizon * i as f64 / steps as f64;
                let ahead = [p[0] + v[0] * t, p[1] + v[1] * t];
                if let Some(r) = self.scene.unsafe_sets.iter().find(|r| r.contains(ahead)) {
                    return Some(swerve(r, v, speed.min(cruise)));
                }
            }
        }
        // Only right after a swerve: routes through narrow passages run close to walls.
        let wanted = route[0].hypot(route[1]);
        if !self.evading {
            return None;
        }
        for r in &self.scene.unsafe_sets {
            let q = r.nearest_point(p);
            let into = (q[0] - p[0]) * route[0] + (q[1] - p[1]) * route[1];
            if r.distance(p) < EVADE_NEAR && into > 0.0 && wanted > 1e-9 {
                return Some(swerve(r, route, wanted.min(cruise)));
            }
        }
        None
    }

    /// A look ahead, for the rigid family when it moves faster than its cruise speed (a start
    /// velocity) or swerves (`evading`): the internal model runs the velocity target `vd` —
    /// the route's, or [`Pilot::evade`]'s swerve — for [`ESCAPE_HORIZON`]. If the route would
    /// end in Unsafe, or the swerve come within [`ESCAPE_MARGIN`] of it (the drift and the
    /// assist's saturated input carry the body at the obstacle), a person tries harder: the
    /// full stick in whichever of [`ESCAPE_DIRECTIONS`] directions the model says keeps
    /// farthest from Unsafe over the horizon, held, and kept at the next corrections while it
    /// still clears by the margin. `None` when `vd` stands, or no direction does better.
    fn escape(&self, x0: Axes, vd: Point, evading: bool) -> Option<Point> {
        let steps = (ESCAPE_HORIZON / self.scene.h).ceil() as usize;
        let clearance = |x: &Axes| {
            let p = [x[0][0], x[1][0]];
            self.scene
                .unsafe_sets
                .iter()
                .map(|r| if r.contains(p) { -1.0 } else { r.distance(p) })
                .fold(f64::INFINITY, f64::min)
        };
        let run = |law: &dyn Fn(&Axes) -> Point| {
            let mut x = x0;
            let mut worst = clearance(&x);
            for _ in 0..steps {
                x = self.scene.model_step(x, law(&x));
                worst = worst.min(clearance(&x));
                if worst < 0.0 {
                    break;
                }
            }
            worst
        };
        let swerve = run(&|x: &Axes| {
            let (p, v) = ([x[0][0], x[1][0]], [x[0][1], x[1][1]]);
            clip_unit(self.scene.command_for(p, v, vd))
        });
        // The route (routes through passages run close to walls: only into Unsafe), or the
        // swerve with room to spare, stands.
        if swerve > if evading { ESCAPE_MARGIN } else { 0.0 } {
            return None;
        }
        // Like a person, keep to the way out chosen while it still clears.
        if let Some(c) = self.escaping {
            if run(&|_: &Axes| c) > ESCAPE_MARGIN {
                return Some(c);
            }
        }
        (0..ESCAPE_DIRECTIONS)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / ESCAPE_DIRECTIONS as f64;
                let c = [a.cos(), a.sin()];
                (run(&|_: &Axes| c), c)
            })
            .filter(|(worst, _)| *worst > swerve)
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, c)| c)
    }

    /// The position `lead` seconds after the state `x`, with the last command sent held.
    fn held(&self, mut x: Axes, lead: f64) -> Point {
        let c = self.last_sent;
        for _ in 0..(lead / self.scene.h).round() as usize {
            x = self.scene.model_step(x, c);
        }
        [x[0][0], x[1][0]]
    }

    /// The state at step `now`, predicted from `obs` by the internal model with the commands
    /// in force in between.
    fn predict_axes(&self, obs: Obs, now: i64) -> Axes {
        let mut x = self
            .model
            .get(obs.k as usize)
            .copied()
            .unwrap_or([[0.0; 4]; 2]);
        for (axis, (y, v)) in x.iter_mut().zip(obs.y.into_iter().zip(obs.v)) {
            axis[0] = y;
            axis[1] = v;
        }
        for j in obs.k + 1..=now {
            x = self.scene.model_step(x, self.command_at(j));
        }
        x
    }
}
