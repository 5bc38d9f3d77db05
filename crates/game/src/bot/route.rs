//! The route an operator model plans once per episode (waypoints in output space around the
//! Unsafe sets, from the planner's grid A*) and the velocity it aims for along it.

use playsafe_planner::global::{self, GlobalSettings};
use playsafe_plants::geometry::Point;

use super::scene::{PlantKind, Scene};

/// Route clearances tried in turn (m): the first one that has a path is used, so open
/// scenarios get a wide berth and the maze's 0.25 m passages still fit.
const ROUTE_CLEARANCES: [f64; 6] = [0.3, 0.22, 0.16, 0.12, 0.1, 0.08];
/// Slowest speed through a sharp corner (m/s).
const CORNER_SPEED: f64 = 0.1;
/// Time a turn takes to settle (s): the corner speed keeps `speed · TURN_TIME · |Δdirection|`
/// within the clearance at the corner.
const TURN_TIME: f64 = 1.0;
/// The next segment is taken this close to the end of the current one (m).
const SWITCH_RADIUS: f64 = 0.05;
/// The route's grid: cells of the world's span (the sets' bounding box) over this many, but
/// never finer than the planner's 0.02 m nor coarser than 0.05 m. In a large world (the car's
/// 11 m S-bend) a finer grid costs a person's planning time the car spends coasting: the
/// episode runs while the route is planned.
const ROUTE_CELLS: f64 = 300.0;

/// Below this clearance from Unsafe the model slows down in proportion (m).
const CAUTION: f64 = 0.3;
/// Never slower than this fraction of the route speed because of nearby obstacles.
const CAUTION_FLOOR: f64 = 0.35;

/// A polyline from the start to the Goal centre that keeps clear of Unsafe, and how far along
/// it the model has got.
#[derive(Clone, Debug)]
pub(crate) struct Route {
    pub points: Vec<Point>,
    /// The segment being followed: `points[seg] → points[seg + 1]`.
    pub seg: usize,
}

impl Route {
    /// Plans the route with the planner's grid A*, with the widest clearance that has a path;
    /// the straight line to the Goal centre when none has.
    pub fn plan(scene: &Scene, start: Point) -> Self {
        let (mut lo, mut hi) = (start, start);
        for r in scene.unsafe_sets.iter().chain([&scene.goal]) {
            let (a, b) = r.bounding_box();
            lo = [lo[0].min(a[0]), lo[1].min(a[1])];
            hi = [hi[0].max(b[0]), hi[1].max(b[1])];
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let resolution = (span / ROUTE_CELLS).clamp(GlobalSettings::default().resolution, 0.05);
        for clearance in ROUTE_CLEARANCES {
            let settings = GlobalSettings {
                clearance,
                resolution,
                ..GlobalSettings::default()
            };
            if let Ok(path) = global::find_path(&scene.unsafe_sets, &scene.goal, start, &settings) {
                if path.points.len() >= 2 {
                    return Self {
                        points: path.points,
                        seg: 0,
                    };
                }
            }
        }
        Self {
            points: vec![start, global::region_center(&scene.goal)],
            seg: 0,
        }
    }

    /// The velocity a person would aim for at `p`: along the current segment at a speed that
    /// slows for the corners ahead, for the goal and near obstacles, plus a pull back onto the
    /// route; the last stretch heads straight for the goal point.
    pub fn steer(&mut self, p: Point, scene: &Scene) -> Point {
        let handling = scene.handling();
        let cruise = handling.cruise;
        // Move on to the next segment once past the end of this one, or close to its end.
        while self.seg + 2 < self.points.len() {
            let (a, b) = (self.points[self.seg], self.points[self.seg + 1]);
            let len = dist(a, b).max(1e-9);
            let s = ((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / (len * len);
            if s >= 1.0 || dist(p, b) < SWITCH_RADIUS {
                self.seg += 1;
            } else {
                break;
            }
        }
        let (a, b) = (self.points[self.seg], self.points[self.seg + 1]);
        // Slow enough to brake down to the speed of every slow point ahead.
        let mut speed =
            cruise * (global::clearance(&scene.unsafe_sets, p) / CAUTION).clamp(CAUTION_FLOOR, 1.0);
        let mut ahead = dist(p, b);
        for j in self.seg + 1..self.points.len() {
            if j > self.seg + 1 {
                ahead += dist(self.points[j - 1], self.points[j]);
            }
            let slow = self.slow_speed(j, scene, cruise);
            speed = speed.min((slow * slow + 2.0 * handling.decel * ahead).sqrt());
        }
        let last = self.seg + 2 == self.points.len();
        let t = unit(a, b);
        let along = (p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1];
        if last && scene.kind == PlantKind::Car {
            // A car cannot stop: it drives on through the goal point along the last stretch
            // (slowed by the assist to its lower speed), kept on that line.
            return follow(p, a, b, speed, handling.k_cross);
        }
        if last && (dist(p, b) < 0.3 || along > dist(a, b)) {
            // Close to (or past) the goal point: head straight for it and stop there.
            let u = unit(p, b);
            let speed = speed.min(handling.k_arrive * dist(p, b));
            return [u[0] * speed, u[1] * speed];
        }
        follow(p, a, b, speed, handling.k_cross)
    }

    /// The speed to have at route point `j`: rest at the goal point; at a corner,
    /// slow enough that the overshoot of a late turn stays within the clearance there.
    fn slow_speed(&self, j: usize, scene: &Scene, cruise: f64) -> f64 {
        if j + 1 >= self.points.len() {
            return 0.0;
        }
        let (a, b, c) = (self.points[j - 1], self.points[j], self.points[j + 1]);
        let (t1, t2) = (unit(a, b), unit(b, c));
        let cos_turn = (t1[0] * t2[0] + t1[1] * t2[1]).clamp(-1.0, 1.0);
        // |Δv| = 2 v sin(φ/2) must be absorbed within the clearance in about TURN_TIME.
        let change = 2.0 * ((1.0 - cos_turn) / 2.0).sqrt();
        let room = global::clearance(&scene.unsafe_sets, b);
        (room / (TURN_TIME * change.max(1e-9))).clamp(CORNER_SPEED, cruise)
    }
}

/// Along the segment `a → b` at `speed`, plus the pull back onto it.
fn follow(p: Point, a: Point, b: Point, speed: f64, k_cross: f64) -> Point {
    let t = unit(a, b);
    let along = (p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1];
    let q = [a[0] + along * t[0], a[1] + along * t[1]];
    [
        speed * t[0] + k_cross * (q[0] - p[0]),
        speed * t[1] + k_cross * (q[1] - p[1]),
    ]
}

pub(crate) fn dist(a: Point, b: Point) -> f64 {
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
