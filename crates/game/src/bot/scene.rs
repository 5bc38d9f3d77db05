//! What the operator model knows of the game, from `welcome`: the plant kind, the sets, the
//! command law (its internal model of how a command moves the output) and how it handles the
//! plant (speeds and gains).

use anyhow::{anyhow, bail, Context};
use playsafe_plants::geometry::{ConvexPolygon, Point, Region};
use serde_json::Value;

use crate::session::{CarAssist, ASSIST_DAMPING, NOMINAL_LIMIT, QUAD_GAINS, QUAD_SPEED};

/// The internal model's state of each axis: `[position, velocity, acceleration, jerk]`.
pub(crate) type Axes = [[f64; 4]; 2];

/// Gain of the velocity tracking (1/s) of the rigid family: the command asks for the
/// acceleration `(1 + K_V)(v_des − v)`, a velocity time constant of 0.4 s.
const K_V: f64 = 1.5;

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
    /// `x = (X, Y, θ, v)`; velocity command, tracked as a speed and a heading by the car's
    /// assist ([`CarAssist`]); it never stops.
    Car,
}

impl PlantKind {
    /// The rigid family (point mass, rigid object): an acceleration command on a drift.
    pub fn rigid(self) -> bool {
        matches!(self, PlantKind::PointMass | PlantKind::RigidObject)
    }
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

/// Speeds and gains of the route following for one kind of plant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Handling {
    /// Cruise speed along the route (m/s).
    pub cruise: f64,
    /// Deceleration planned for slowing down before corners and the goal (m/s²).
    pub decel: f64,
    /// The model steers from where it will be this long ahead with its command held (s): a
    /// person's anticipation of a slow response.
    pub lead: f64,
    /// Gain pulling back onto the route across it (1/s).
    pub k_cross: f64,
    /// Near the goal point the aimed speed is at most this times the distance (1/s): the
    /// model comes to rest there (the server wants the output to stay in Goal for a while).
    pub k_arrive: f64,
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
    /// Whether the input bound is a norm bound (the server then clips the command plus the
    /// assist to [`NOMINAL_LIMIT`] of it, which the model knows).
    pub norm_bound: bool,
    pub h: f64,
    pub cap: f64,
    pub assist: bool,
    /// The car's assist (the server's, rebuilt from the scenario), for [`PlantKind::Car`].
    pub car: Option<CarAssist>,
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
            Some("car") => PlantKind::Car,
            other => bail!("scenario: unknown plant kind {other:?}"),
        };
        let drift = if matches!(kind, PlantKind::Quadrotor | PlantKind::Car) {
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
        let car = if kind == PlantKind::Car {
            let pair = |v: &Value, what: &str| -> anyhow::Result<[f64; 2]> {
                let p = point(v, what)?;
                Ok([p[0], p[1]])
            };
            let band = pair(&plant["speed"], "plant.speed")?;
            let wheelbase = number(&plant["wheelbase"], "plant.wheelbase")?;
            if input["kind"].as_str() != Some("box") {
                bail!("scenario: the car needs a box input bound on (a, δ)");
            }
            let (lower, upper) = (
                pair(&input["lower"], "input.lower")?,
                pair(&input["upper"], "input.upper")?,
            );
            if !(wheelbase > 0.0 && 0.0 < band[0] && band[0] < band[1]) {
                bail!("scenario: the car's wheelbase {wheelbase} or speed band {band:?}");
            }
            Some(CarAssist::new(wheelbase, band, lower, upper, h))
        } else {
            None
        };
        Ok(Self {
            kind,
            drift,
            goal: region(&scenario["goal"], "goal")?,
            unsafe_sets,
            u_max,
            norm_bound: input["kind"].as_str() == Some("norm"),
            h,
            cap,
            assist,
            car,
        })
    }

    /// The output `y = (X, Y)` of a plant state.
    pub fn output(&self, x: &[f64]) -> Point {
        let j = match self.kind {
            PlantKind::Quadrotor | PlantKind::Car => 1,
            PlantKind::PointMass | PlantKind::RigidObject => 2,
        };
        [
            x.first().copied().unwrap_or(0.0),
            x.get(j).copied().unwrap_or(0.0),
        ]
    }

    /// The output velocity `(Ẋ, Ẏ)` in a plant state.
    pub fn velocity(&self, x: &[f64]) -> Point {
        let (i, j) = match self.kind {
            PlantKind::PointMass | PlantKind::RigidObject => (1, 3),
            PlantKind::Quadrotor => (3, 4),
            PlantKind::Car => {
                let (theta, v) = (x.get(2).copied(), x.get(3).copied());
                let (theta, v) = (theta.unwrap_or(0.0), v.unwrap_or(0.0));
                return [v * theta.cos(), v * theta.sin()];
            }
        };
        [
            x.get(i).copied().unwrap_or(0.0),
            x.get(j).copied().unwrap_or(0.0),
        ]
    }

    /// The internal model: one step `h` of both axes' `(position, velocity, acceleration,
    /// jerk)` under the command `c` by the server's command law (for the rigid family with its
    /// clipping to [`NOMINAL_LIMIT`] of a norm bound: near an obstacle at speed the assist's
    /// damping saturates the input, and the model must know it). The rigid family's
    /// acceleration and jerk are not tracked (left 0).
    pub fn model_step(&self, x: Axes, c: Point) -> Axes {
        let h = self.h;
        if let Some(car) = &self.car {
            // The car's assist couples the axes (speed and heading); its core is a double
            // integrator, stepped exactly under the held ω.
            let w = car.core_input([x[0][1], x[1][1]], c);
            return [0, 1].map(|i| {
                let [p, v, _, _] = x[i];
                [p + v * h + 0.5 * w[i] * h * h, v + w[i] * h, w[i], 0.0]
            });
        }
        let gain = self.cap * self.u_max;
        // The rigid family's core input, as the server forms it: the command (with the
        // assist, drift cancelled and damped), clipped to NOMINAL_LIMIT of a norm bound.
        let mut w = [0.0; 2];
        for (i, [p, v, _, _]) in x.into_iter().enumerate() {
            w[i] = if self.assist {
                gain * c[i] - self.drift.accel(p, v) - ASSIST_DAMPING * v
            } else {
                gain * c[i]
            };
        }
        let limit = NOMINAL_LIMIT.max(self.cap) * self.u_max;
        let n = w[0].hypot(w[1]);
        if self.norm_bound && n > limit {
            w = [w[0] * limit / n, w[1] * limit / n];
        }
        let mut out = x;
        for (i, [p, v, a, j]) in x.into_iter().enumerate() {
            let (acc, jerk) = match self.kind {
                PlantKind::Quadrotor => {
                    // The assist's velocity tracking on the chain (v, a, j).
                    let [k1, k2, k3] = QUAD_GAINS;
                    let snap = -k1 * (v - QUAD_SPEED * c[i]) - k2 * a - k3 * j;
                    let jerk = j + snap * h;
                    (a + jerk * h, jerk)
                }
                _ => (self.drift.accel(p, v) + w[i], 0.0),
            };
            let v = v + acc * h;
            let mut next = [p + v * h, v, 0.0, 0.0];
            if self.kind == PlantKind::Quadrotor {
                next[2] = acc;
                next[3] = jerk;
            }
            out[i] = next;
        }
        out
    }

    /// How the model handles this plant.
    pub fn handling(&self) -> Handling {
        match self.kind {
            // The server's velocity tracking lags about 1.2 s: gentle position corrections.
            PlantKind::Quadrotor => Handling {
                cruise: 1.3,
                decel: 0.5,
                lead: 0.8,
                k_cross: 0.5,
                k_arrive: 0.4,
            },
            // The car turns with a 0.5 s heading lag and never stops: it anticipates a little,
            // slows (to the assist's lower speed) before corners and the goal, and drives
            // through the goal point along the last stretch.
            PlantKind::Car => Handling {
                cruise: 1.1,
                decel: 0.3,
                lead: 0.3,
                k_cross: 1.2,
                k_arrive: 1.0,
            },
            _ => Handling {
                cruise: 0.8,
                decel: 0.3,
                lead: 0.3,
                k_cross: 1.5,
                k_arrive: 1.0,
            },
        }
    }

    /// The (unclipped, noise-free) stick command that tracks the velocity `vd` from the
    /// believed position `p` and velocity `v`.
    pub fn command_for(&self, p: Point, v: Point, vd: Point) -> Point {
        if let Some(car) = &self.car {
            // Direction and speed; never the released stick (a noisy zero would point
            // anywhere): slower than the assist's lower speed is that speed, straight on.
            let [slow, full] = car.speeds;
            let n = vd[0].hypot(vd[1]);
            let (dir, speed) = if n > 1e-9 {
                ([vd[0] / n, vd[1] / n], n)
            } else {
                let s = v[0].hypot(v[1]).max(1e-9);
                ([v[0] / s, v[1] / s], slow)
            };
            let m = (speed / full).clamp(slow / full, 1.0);
            return [dir[0] * m, dir[1] * m];
        }
        let mut c = [0.0; 2];
        for i in 0..2 {
            c[i] = match self.kind {
                // The server tracks the velocity command itself.
                PlantKind::Quadrotor => vd[i] / QUAD_SPEED,
                _ => {
                    // Wanted acceleration a = (1 + K_V)(vd − v). With the assist the command
                    // gives p'' = cap·u_max·c − v; without it p'' = drift + cap·u_max·c.
                    let a = (1.0 + K_V) * (vd[i] - v[i]);
                    let needed = if self.assist {
                        a + ASSIST_DAMPING * v[i]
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
