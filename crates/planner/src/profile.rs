//! Timing of the grid search's route (issue 20): the **route bound** on the arrival time, and a
//! **speed profile** along the route, which times the first linearisation points of the convex
//! stage so that its first iterate is nearly dynamically feasible and collision-free.
//!
//! * The *peak acceleration* `a_peak` of the input fraction `f` is the largest output
//!   acceleration the shrunk input set allows, drift ignored: `f·max` for a norm bound on the
//!   core input (point mass, rigid object), the norm of the box's half-widths for a box, the
//!   inscribed ball's radius for the rigid object's box, and for the quadrotor the largest
//!   `‖a − (0, g)‖` over its shrunk thrust band (`a` the specific force, DESIGN.md §3).
//! * The *route bound* `T_route` is the shortest time a double integrator with
//!   `|ÿ| ≤ a_peak`, starting with the start's speed along the route, needs for the route's
//!   length up to where it enters Goal: `(−v₀ + √(v₀² + 2 a_peak L)) / a_peak`. It is a lower
//!   bound on the arrival time for plants without drift along the way (the point mass with
//!   `bias = stiffness = 0`); a drift that pushes toward Goal can beat it.
//! * The *profile* is the time-optimal traversal of the polyline by a point with tangential
//!   acceleration `a_t` and a speed limit at each corner, `v ≤ √(a_n R)`, where `R` is the
//!   radius of the arc that rounds the corner by at most half its clearance and fits in the
//!   neighbouring segments (a forward and a backward pass over arc-length nodes, free speed at
//!   the end). [`RouteTiming::guess`] samples it at any arrival time by stretching time.

use nalgebra::DVector;
use playsafe_flat::LinearCore;
use playsafe_plants::geometry::{Point, Region};
use playsafe_plants::{InputRule, Scenario};

/// Largest spacing of the profile's arc-length nodes (m).
const NODE_SPACING: f64 = 0.02;
/// Most arc-length nodes (longer routes get a coarser spacing).
const MAX_NODES: usize = 20_000;

/// The route's timing: its length, the route bound and the speed profile.
#[derive(Clone, Debug)]
pub struct RouteTiming {
    /// The polyline.
    points: Vec<Point>,
    /// Arc length at each vertex.
    vertex_s: Vec<f64>,
    /// Arc-length nodes and the profile's time at each.
    node_s: Vec<f64>,
    node_t: Vec<f64>,
    /// Length of the whole route (m).
    pub length: f64,
    /// Length up to where the route first enters Goal (m).
    pub length_to_goal: f64,
    /// The start's speed along the first segment (m/s, at least 0).
    pub start_speed: f64,
    /// `a_peak` (m/s²).
    pub peak_acceleration: f64,
    /// `T_route` (s).
    pub bound: f64,
    /// The profile's duration (s).
    pub duration: f64,
}

/// The peak output acceleration of the input fraction `f` (module docs), and the acceleration
/// available in every direction (the profile's budget before its safety factor).
pub fn accelerations(scenario: &Scenario, f: f64) -> Result<(f64, f64), String> {
    let rule = scenario.plant.seam().input_rule(&scenario.input)?;
    let half = |lo: &[f64], hi: &[f64]| -> Vec<f64> {
        lo.iter().zip(hi).map(|(l, h)| f * (h - l) / 2.0).collect()
    };
    Ok(match rule {
        InputRule::CoreNorm { max } => (f * max, f * max),
        InputRule::CoreBox { lower, upper } => {
            let r = half(&lower, &upper);
            let peak = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            (peak, r.iter().copied().fold(f64::INFINITY, f64::min))
        }
        InputRule::InscribedBall { lower, upper } => {
            let r = lower
                .iter()
                .zip(&upper)
                .map(|(l, h)| (-l).min(*h))
                .fold(f64::INFINITY, f64::min);
            (f * r, f * r)
        }
        InputRule::CarBand { car, lower, upper } => {
            crate::kinds::car::accelerations(&car, &lower, &upper, f)
        }
        InputRule::FlatBand { quad, lower, upper } => {
            crate::kinds::quadrotor::accelerations(&quad, &lower, &upper, f)
        }
    })
}

/// The start's output velocity `C (A q₀ + c)` (the core input does not reach `ẏ`: every core
/// has relative degree at least 2).
pub fn start_velocity(core: &LinearCore, q0: &DVector<f64>) -> Point {
    let v = &core.cy * (&core.a * q0 + &core.c);
    [v[0], v[1]]
}

fn dist(a: Point, b: Point) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

impl RouteTiming {
    /// Times the polyline `points` (at least one point) for a start velocity `v0`, with the
    /// peak acceleration `peak` (route bound) and the profile's tangential and normal
    /// accelerations `a_t`, `a_n` (all positive).
    pub fn new(
        points: &[Point],
        v0: Point,
        peak: f64,
        a_t: f64,
        a_n: f64,
        unsafe_sets: &[Region],
        goal: &Region,
    ) -> Self {
        let points = if points.is_empty() {
            vec![[0.0, 0.0]]
        } else {
            points.to_vec()
        };
        let mut vertex_s = vec![0.0];
        for w in points.windows(2) {
            let last = *vertex_s.last().unwrap_or(&0.0);
            vertex_s.push(last + dist(w[0], w[1]));
        }
        let length = *vertex_s.last().unwrap_or(&0.0);
        let start_speed = match points.get(1) {
            Some(&p1) if dist(points[0], p1) > 0.0 => {
                let l = dist(points[0], p1);
                ((v0[0] * (p1[0] - points[0][0]) + v0[1] * (p1[1] - points[0][1])) / l).max(0.0)
            }
            _ => 0.0,
        };
        let spacing = NODE_SPACING.max(length / MAX_NODES as f64);
        // Nodes: every vertex, and evenly spaced points on every segment.
        let mut node_s = vec![0.0];
        let mut node_limit = vec![f64::INFINITY];
        for i in 1..points.len() {
            let (s0, s1) = (vertex_s[i - 1], vertex_s[i]);
            let pieces = (((s1 - s0) / spacing).ceil() as usize).max(1);
            for j in 1..=pieces {
                node_s.push(s0 + (s1 - s0) * j as f64 / pieces as f64);
                node_limit.push(f64::INFINITY);
            }
            if i + 1 < points.len() {
                let v = corner_speed(&points, i, a_n, unsafe_sets);
                if let Some(l) = node_limit.last_mut() {
                    *l = v;
                }
            }
        }
        node_limit[0] = start_speed;
        let at = |s: f64| point_at(&points, &vertex_s, s);
        let length_to_goal = node_s
            .iter()
            .copied()
            .find(|&s| goal.contains(at(s)))
            .unwrap_or(length);
        let a_peak = peak.max(1e-9);
        let bound = (-start_speed
            + (start_speed * start_speed + 2.0 * a_peak * length_to_goal).sqrt())
            / a_peak;
        // Forward and backward passes on v² (free speed at the end).
        let a_t = a_t.max(1e-9);
        let mut v = node_limit.clone();
        for j in 1..v.len() {
            let ds = node_s[j] - node_s[j - 1];
            v[j] = v[j].min((v[j - 1] * v[j - 1] + 2.0 * a_t * ds).sqrt());
        }
        for j in (0..v.len().saturating_sub(1)).rev() {
            let ds = node_s[j + 1] - node_s[j];
            v[j] = v[j].min((v[j + 1] * v[j + 1] + 2.0 * a_t * ds).sqrt());
        }
        let mut node_t = vec![0.0];
        for j in 1..v.len() {
            let ds = node_s[j] - node_s[j - 1];
            let mean = (v[j - 1] + v[j]) / 2.0;
            let dt = if mean > 0.0 { ds / mean } else { 0.0 };
            node_t.push(node_t[j - 1] + dt);
        }
        let duration = *node_t.last().unwrap_or(&0.0);
        Self {
            points,
            vertex_s,
            node_s,
            node_t,
            length,
            length_to_goal,
            start_speed,
            peak_acceleration: a_peak,
            bound,
            duration,
        }
    }

    /// `steps + 1` outputs at the times `k T / steps`, the profile stretched (or compressed) to
    /// arrive at `T`: the first linearisation points of a plan arriving at `T`.
    pub fn guess(&self, steps: usize) -> Vec<Point> {
        (0..=steps)
            .map(|k| {
                let t = self.duration * k as f64 / steps.max(1) as f64;
                let j = self
                    .node_t
                    .partition_point(|&x| x < t)
                    .min(self.node_t.len() - 1);
                let s = if j == 0 {
                    0.0
                } else {
                    let (t0, t1) = (self.node_t[j - 1], self.node_t[j]);
                    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
                    self.node_s[j - 1] + f.clamp(0.0, 1.0) * (self.node_s[j] - self.node_s[j - 1])
                };
                point_at(&self.points, &self.vertex_s, s)
            })
            .collect()
    }
}

/// The point at arc length `s` along the polyline.
fn point_at(points: &[Point], vertex_s: &[f64], s: f64) -> Point {
    let i = vertex_s.partition_point(|&x| x < s);
    if i == 0 {
        return points[0];
    }
    if i >= points.len() {
        return points[points.len() - 1];
    }
    let (a, b) = (points[i - 1], points[i]);
    let l = vertex_s[i] - vertex_s[i - 1];
    let f = if l > 0.0 {
        (s - vertex_s[i - 1]) / l
    } else {
        0.0
    };
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
}

/// The speed limit `√(a_n R)` at interior vertex `i`: `R` rounds the corner (turning angle
/// `φ`) by at most half the vertex's clearance, `R (1/cos(φ/2) − 1) ≤ c/2`, and its tangent
/// points lie in the neighbouring halves, `R tan(φ/2) ≤ min(l_in, l_out)/2`.
fn corner_speed(points: &[Point], i: usize, a_n: f64, unsafe_sets: &[Region]) -> f64 {
    let (a, b, c) = (points[i - 1], points[i], points[i + 1]);
    let (l_in, l_out) = (dist(a, b), dist(b, c));
    if l_in == 0.0 || l_out == 0.0 {
        return f64::INFINITY;
    }
    let d_in = [(b[0] - a[0]) / l_in, (b[1] - a[1]) / l_in];
    let d_out = [(c[0] - b[0]) / l_out, (c[1] - b[1]) / l_out];
    let cos_phi = (d_in[0] * d_out[0] + d_in[1] * d_out[1]).clamp(-1.0, 1.0);
    let phi = cos_phi.acos();
    if phi < 1e-6 {
        return f64::INFINITY;
    }
    let clearance = unsafe_sets
        .iter()
        .map(|u| u.distance(b))
        .fold(f64::INFINITY, f64::min)
        .min(1.0);
    let half = phi / 2.0;
    let by_clearance = (clearance / 2.0) / (1.0 / half.cos() - 1.0).max(1e-12);
    let by_segments = l_in.min(l_out) / 2.0 / half.tan().max(1e-12);
    (a_n * by_clearance.min(by_segments)).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disk(c: Point, r: f64) -> Region {
        Region::Disk {
            center: c,
            radius: r,
        }
    }

    #[test]
    fn the_route_bound_is_the_double_integrators_time() {
        let goal = disk([4.0, 0.0], 0.5);
        let t = RouteTiming::new(
            &[[0.0, 0.0], [4.0, 0.0]],
            [0.0, 0.0],
            2.0,
            1.0,
            1.0,
            &[],
            &goal,
        );
        // Enters Goal at 3.5 m (to a node spacing): T = √(2 · 3.5 / 2).
        assert!((t.length_to_goal - 3.5).abs() <= NODE_SPACING);
        assert!((t.bound - (3.5f64).sqrt()).abs() < 0.01, "{}", t.bound);
        // The profile at a_t = 1 over the whole 4 m, free end: √(2 · 4 / 1).
        assert!((t.duration - 8f64.sqrt()).abs() < 0.01, "{}", t.duration);
        // With a start speed along the route the bound shrinks.
        let fast = RouteTiming::new(
            &[[0.0, 0.0], [4.0, 0.0]],
            [1.0, 5.0],
            2.0,
            1.0,
            1.0,
            &[],
            &goal,
        );
        assert!((fast.start_speed - 1.0).abs() < 1e-12);
        assert!(fast.bound < t.bound);
    }

    #[test]
    fn corners_slow_the_profile_down_and_the_guess_follows_the_route() {
        let goal = disk([2.0, 2.0], 0.2);
        let route = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]];
        let wall = [disk([2.5, -0.5], 0.3)];
        let straight = RouteTiming::new(
            &[[0.0, 0.0], [4.0, 0.0]],
            [0.0, 0.0],
            1.0,
            1.0,
            1.0,
            &[],
            &goal,
        );
        let bent = RouteTiming::new(&route, [0.0, 0.0], 1.0, 1.0, 1.0, &wall, &goal);
        assert!(
            bent.duration > straight.duration,
            "{} {}",
            bent.duration,
            straight.duration
        );
        let g = bent.guess(100);
        assert_eq!(g.len(), 101);
        assert_eq!(g[0], [0.0, 0.0]);
        assert!(dist(g[100], [2.0, 2.0]) < 1e-9);
        // Every guess point lies on the polyline, in order of arc length.
        for p in &g {
            let on = p[1].abs() < 1e-9 || (p[0] - 2.0).abs() < 1e-9;
            assert!(on, "{p:?}");
        }
    }
}
