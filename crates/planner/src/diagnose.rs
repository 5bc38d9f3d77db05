//! Why no plan was found (issue 20): never "no valid trajectory was found" alone.
//!
//! When no arrival up to the horizon gives a collision-free plan, [`Diagnosis`] says which of
//! two things failed at the longest arrival tried, with the numbers a user drawing a world
//! needs:
//!
//! * **Goal unreachable** (Clarabel proves the convex program infeasible: the obstacle
//!   constraints alone are always feasible, so the goal cone is what cannot be met): the route's
//!   length, the peak acceleration of the input fraction and the route bound against the
//!   horizon.
//! * **A collision the iterations could not remove**: which Unsafe set (its number in the
//!   scenario file and its shape), when and where, the passage there (the two sets on either
//!   side of the route and its width), how far along the route, and which constraint binds —
//!   the input (at its bound on most steps of the second before: the trajectory cannot slow
//!   down or turn in time) or none (the linearisation did not settle).

use std::fmt;

use playsafe_plants::geometry::{segment_nearest_point, Point, Region};
use playsafe_plants::{InputRule, Scenario};

use crate::arrival::{NoArrival, Probe};
use crate::global::GlobalPath;
use crate::profile::RouteTiming;
use crate::scp::ScpError;
use crate::PlanSettings;

/// Share of the bound at which an input counts as saturated.
const SATURATED: f64 = 0.98;

/// What failed at the longest arrival tried.
#[derive(Clone, Debug, PartialEq)]
pub enum Cause {
    /// Clarabel proved Goal unreachable in the time with the input fraction.
    Unreachable,
    /// The best iterate still enters an Unsafe set.
    Collides(Box<Collision>),
    /// Clarabel did not solve a program (numerical trouble), or the plant is unsupported.
    Solver(String),
}

/// Where the best iterate collides.
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    /// Index of the Unsafe set (0-based; the file's `[[unsafe]]` tables in order).
    pub set: usize,
    /// The set's shape in words.
    pub shape: String,
    /// The exact clearance reached (≤ 0).
    pub clearance: f64,
    /// Time from the start (s).
    pub time: f64,
    /// The output there.
    pub position: Point,
    /// Arc length along the route of the route point nearest to it (m).
    pub along_route: f64,
    /// The passage at that route point: the two sets on either side and its width (m).
    pub passage: Option<(usize, usize, f64)>,
    /// Share of the steps in the second before at the input bound (`None` for the quadrotor,
    /// whose bound is not a cone on `ω` alone).
    pub saturated: Option<f64>,
    /// SCP iterations of the failed run.
    pub iterations: usize,
}

/// Why a start has no plan (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnosis {
    /// The longest arrival tried (s).
    pub horizon: f64,
    /// The route's length to Goal (m).
    pub route_length: f64,
    /// The route bound (s).
    pub route_bound: f64,
    /// The input fraction's peak acceleration (m/s²).
    pub peak_acceleration: f64,
    /// The input fraction.
    pub input_fraction: f64,
    /// Whether the arrival was fixed (`--arrival`) rather than searched.
    pub fixed: bool,
    /// What failed.
    pub cause: Cause,
    /// The search's probes.
    pub probes: Vec<Probe>,
}

/// `(x, y)` with 3 decimals.
fn pt(p: Point) -> String {
    format!("({:.3}, {:.3})", p[0], p[1])
}

/// A set's shape in words: `disk at (x, y), radius r`, `box [x0, x1] × [y0, y1]`, or a
/// polygon's vertex count and centroid.
pub fn shape(r: &Region) -> String {
    match r {
        Region::Disk { center, radius } => format!("disk at {}, radius {radius}", pt(*center)),
        Region::Polygon(p) => {
            let (lo, hi) = r.bounding_box();
            let boxy = p.vertices.len() == 4
                && p.vertices
                    .iter()
                    .all(|v| (v[0] == lo[0] || v[0] == hi[0]) && (v[1] == lo[1] || v[1] == hi[1]));
            if boxy {
                format!("box [{}, {}] × [{}, {}]", lo[0], hi[0], lo[1], hi[1])
            } else {
                format!(
                    "polygon of {} vertices in [{}, {}] × [{}, {}]",
                    p.vertices.len(),
                    lo[0],
                    hi[0],
                    lo[1],
                    hi[1]
                )
            }
        }
    }
}

/// The passage at `p`: the nearest set, the nearest set on the other side of `p` (directions
/// to their nearest points more than 110° apart), and the sum of the two distances.
pub fn passage(sets: &[Region], p: Point) -> Option<(usize, usize, f64)> {
    let dir = |r: &Region| {
        let c = r.nearest_point(p);
        let v = [c[0] - p[0], c[1] - p[1]];
        let l = v[0].hypot(v[1]);
        (l > 0.0).then(|| [v[0] / l, v[1] / l])
    };
    let mut by_distance: Vec<(f64, usize)> = sets
        .iter()
        .enumerate()
        .map(|(j, r)| (r.distance(p), j))
        .collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
    let &(d1, j1) = by_distance.first()?;
    let u1 = dir(&sets[j1])?;
    by_distance.iter().skip(1).find_map(|&(d2, j2)| {
        let u2 = dir(&sets[j2])?;
        (u1[0] * u2[0] + u1[1] * u2[1] < -0.34).then_some((j1, j2, d1 + d2))
    })
}

/// The arc length of the route point nearest to `p`, and that point.
fn along(points: &[Point], p: Point) -> (f64, Point) {
    let mut best = (f64::INFINITY, 0.0, points.first().copied().unwrap_or(p));
    let mut s = 0.0;
    for w in points.windows(2) {
        let c = segment_nearest_point(p, w[0], w[1]);
        let d = (p[0] - c[0]).hypot(p[1] - c[1]);
        if d < best.0 {
            best = (d, s + (c[0] - w[0][0]).hypot(c[1] - w[0][1]), c);
        }
        s += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
    }
    (best.1, best.2)
}

/// Share of the steps of `omega` (step `h`) in `[t − 1, t]` at the shrunk input bound.
fn saturation(
    scenario: &Scenario,
    f: f64,
    omega: &[nalgebra::DVector<f64>],
    h: f64,
    t: f64,
) -> Option<f64> {
    let rule = scenario.plant.seam().input_rule(&scenario.input).ok()?;
    let at_bound = |w: &nalgebra::DVector<f64>| match &rule {
        InputRule::CoreNorm { max } => w.norm() >= SATURATED * f * max,
        InputRule::InscribedBall { lower, upper } => {
            let r = lower
                .iter()
                .zip(upper)
                .map(|(l, h)| (-l).min(*h))
                .fold(f64::INFINITY, f64::min);
            w.norm() >= SATURATED * f * r
        }
        InputRule::CoreBox { lower, upper } => (0..w.len()).any(|j| {
            let (c, r) = ((lower[j] + upper[j]) / 2.0, (upper[j] - lower[j]) / 2.0);
            (w[j] - c).abs() >= SATURATED * f * r
        }),
        InputRule::FlatBand { .. } | InputRule::CarBand { .. } => false,
    };
    if matches!(rule, InputRule::FlatBand { .. } | InputRule::CarBand { .. }) {
        return None;
    }
    let steps: Vec<_> = omega
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            let tk = *k as f64 * h;
            tk >= t - 1.0 && tk <= t
        })
        .collect();
    if steps.is_empty() {
        return None;
    }
    Some(steps.iter().filter(|(_, w)| at_bound(w)).count() as f64 / steps.len() as f64)
}

impl Diagnosis {
    /// The diagnosis of a failed search (or fixed arrival).
    pub fn new(
        scenario: &Scenario,
        path: &GlobalPath,
        timing: &RouteTiming,
        settings: &PlanSettings,
        failure: NoArrival,
    ) -> Self {
        let cause = match &failure.error {
            // The route is the only known way around the obstacles: shorter than its bound,
            // Goal is out of reach whatever the linearisation says.
            e if e.is_infeasible() || failure.arrival < timing.bound => Cause::Unreachable,
            ScpError::Collides { best } => {
                let c = best.closest;
                let set = c.set.unwrap_or(0);
                let (along_route, on_route) = along(&path.points, c.position);
                let h = failure.arrival / best.omega.len().max(1) as f64;
                Cause::Collides(Box::new(Collision {
                    set,
                    shape: scenario.unsafe_sets.get(set).map(shape).unwrap_or_default(),
                    clearance: c.clearance,
                    time: c.time,
                    position: c.position,
                    along_route,
                    passage: passage(&scenario.unsafe_sets, on_route),
                    saturated: saturation(
                        scenario,
                        settings.input_fraction,
                        &best.omega,
                        h,
                        c.time,
                    ),
                    iterations: best.iterations,
                }))
            }
            e => Cause::Solver(e.to_string()),
        };
        Self {
            horizon: failure.arrival,
            route_length: timing.length_to_goal,
            route_bound: timing.bound,
            peak_acceleration: timing.peak_acceleration,
            input_fraction: settings.input_fraction,
            fixed: settings.arrival.is_some(),
            cause,
            probes: failure.probes,
        }
    }
}

impl fmt::Display for Diagnosis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let route = format!(
            "the route to Goal is {:.2} m long; at the peak acceleration of {} of the input \
             bound ({:.3} m/s²) it takes at least {:.2} s",
            self.route_length, self.input_fraction, self.peak_acceleration, self.route_bound
        );
        let longer = if self.fixed {
            "a longer --arrival"
        } else {
            "a longer --horizon (at most T_max)"
        };
        match &self.cause {
            Cause::Unreachable => {
                write!(
                    f,
                    "Goal cannot be reached by {:.2} s with {} of the input bound: {route}",
                    self.horizon, self.input_fraction
                )?;
                if self.route_bound >= self.horizon {
                    let more = if self.fixed {
                        "give a longer --arrival"
                    } else {
                        "raise T_max (or --horizon up to it)"
                    };
                    write!(f, "; {more}")
                } else {
                    write!(
                        f,
                        " (the drift, the start's velocity and the turns cost the rest); give \
                         {longer} or a larger --input-fraction"
                    )
                }
            }
            Cause::Collides(c) => {
                write!(
                    f,
                    "no collision-free trajectory arriving by {:.2} s: after {} SCP iterations \
                     the best one still {} Unsafe set {} (the {} [[unsafe]] table: {}) at \
                     t = {:.2} s near {}, {:.2} m along the {:.2} m route",
                    self.horizon,
                    c.iterations,
                    if c.clearance > 0.0 {
                        format!("comes within {:.4} m of", c.clearance)
                    } else {
                        "touches or enters".to_string()
                    },
                    c.set + 1,
                    ordinal(c.set + 1),
                    c.shape,
                    c.time,
                    pt(c.position),
                    c.along_route,
                    self.route_length
                )?;
                if let Some((a, b, w)) = c.passage {
                    let (a, b) = (a.min(b), a.max(b));
                    write!(
                        f,
                        ", in the passage between Unsafe sets {} and {} ({w:.3} m wide there)",
                        a + 1,
                        b + 1
                    )?;
                }
                match c.saturated {
                    Some(s) if s >= 0.5 => write!(
                        f,
                        "; the input is at its bound ({} of the maximum) on {:.0} % of the steps \
                         in the second before: the input budget binds (the trajectory cannot \
                         slow down or turn in time) — a larger --input-fraction or {longer} \
                         gives it room",
                        self.input_fraction,
                        100.0 * s
                    ),
                    Some(s) => write!(
                        f,
                        "; the input has room there (at its bound on {:.0} % of the steps in \
                         the second before): the linearised obstacle constraints did not \
                         settle — try {longer} or a wider passage",
                        100.0 * s
                    ),
                    None => write!(
                        f,
                        "; the linearised obstacle constraints did not settle — try {longer} \
                         or a wider passage"
                    ),
                }
            }
            Cause::Solver(e) => write!(
                f,
                "the convex program at an arrival of {:.2} s was not solved ({e}); {route}",
                self.horizon
            ),
        }
    }
}

/// `1st`, `2nd`, `3rd`, `4th`, …
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, 11) | (2, 12) | (3, 13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use playsafe_plants::ConvexPolygon;

    #[test]
    fn a_passage_is_found_between_two_walls() {
        let walls = [
            Region::Polygon(ConvexPolygon::from_box([0.0, 0.0], [4.0, 1.0])),
            Region::Polygon(ConvexPolygon::from_box([0.0, 1.5], [4.0, 2.5])),
            Region::Disk {
                center: [10.0, 10.0],
                radius: 1.0,
            },
        ];
        let (a, b, w) = passage(&walls, [2.0, 1.2]).unwrap();
        assert_eq!((a.min(b), a.max(b)), (0, 1));
        assert!((w - 0.5).abs() < 1e-12, "{w}");
        assert_eq!(shape(&walls[0]), "box [0, 4] × [0, 1]");
        assert_eq!(ordinal(1), "1st");
        assert_eq!(ordinal(12), "12th");
        assert_eq!(ordinal(23), "23rd");
    }
}
