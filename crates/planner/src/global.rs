//! Global stage of the planner: a grid search in the 2-D output space for a collision-free
//! polyline from a start point to a point deep inside Goal. The polyline seeds the convex
//! (sequential SOCP) trajectory optimiser, which cannot find its way through a maze alone.
//!
//! Algorithm ([`find_path`]):
//!
//! 1. **Grid** of square cells of side `resolution` over the bounding box of the start, Goal and
//!    every Unsafe set, grown by `padding`. The clearance `min_i dist(centre, Unsafe_i)` of every
//!    cell centre is computed once (exact point-to-set distances, as [`Region::distance`], with
//!    bounding-box culling: ~5 ms for the maze's 44 100 cells). A cell is *free* when its
//!    clearance is at least the required `clearance` (and positive: touching a closed Unsafe set
//!    is a collision). NaN clearances count as blocked; non-finite sets are rejected up front.
//! 2. **End points.** The start is its own graph node (not snapped to a cell centre), linked to
//!    the free cells of its 3×3 block. The target is [`region_center`] of Goal when that point
//!    has the clearance; otherwise the free cell centre inside Goal that maximises
//!    `min(depth inside Goal, clearance)`. The target is linked to the cells of its 3×3 block.
//!    If the straight segment start → target is clear, that segment is the answer.
//! 3. **A\*** over the 8-connected grid (binary heap, ties broken by node index, so the result is
//!    deterministic). A step of length `L` between points of clearance `c_a`, `c_b` costs
//!    `L · (1 + w · (1/max(c_a, 1e-3) + 1/max(c_b, 1e-3)) / 2)` with `w = clearance_weight`:
//!    the path keeps to the middle of corridors. Every step costs at least `L`, so the Euclidean
//!    heuristic is admissible and consistent. **Every edge is verified**: accepted at once when
//!    the 1-Lipschitz bound `min(c_a, c_b) − L/2` already keeps the clearance, otherwise by the
//!    exact segment clearance (below). If the target is unreachable but some free cell inside
//!    Goal was reached (the search then explored the start's whole component), the path ends at
//!    the best such cell instead.
//! 4. **Shortcutting.** Cells in the middle of straight grid runs are dropped (exact: the run
//!    is the union of verified edges); then from each kept point the path jumps to the farthest
//!    later point whose straight segment keeps the clearance, checked *exactly* (cheap grid
//!    look-ups reject hopeless candidates first).
//!
//! Segment clearance is computed exactly rather than by sampling: the distance from a segment to
//! a disk is the distance from its centre to the segment minus the radius; to a convex polygon it
//! is 0 if the segment meets it, else the least of the endpoint-to-edge and vertex-to-segment
//! distances. So [`GlobalPath::min_clearance`] is the true minimum over the whole polyline (up to
//! floating-point rounding), and `min_clearance ≥ clearance` holds for every returned path.
//!
//! Limits: the search is complete only up to the grid: a passage is found when some cell
//! centres in it have the clearance, so at the default resolution a gap must be about
//! `2 · clearance + resolution` wide. The maze takes about 10 ms (tests at opt-level 1).

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fmt;

use playsafe_plants::geometry::{ConvexPolygon, Point, Region};

/// Largest grid [`find_path`] builds (cells); beyond it the settings are rejected.
pub const MAX_CELLS: usize = 4_000_000;
/// Clearances below this count as this in the step cost (avoids division by zero).
const MIN_PENALTY_CLEARANCE: f64 = 1e-3;
/// How far [`GlobalPath::room`] looks across the path on either side (m).
const ROOM_REACH: f64 = 2.0;
/// Margin on the Lipschitz acceptance of a grid edge, far above floating-point rounding.
const LIPSCHITZ_SLACK: f64 = 1e-9;

/// Settings of the grid search (all lengths in output units, metres).
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalSettings {
    /// Side of a grid cell (default 0.02). Finer finds narrower passages, at a quadratic cost.
    pub resolution: f64,
    /// Minimum distance to every Unsafe set along the returned path (default 0.06).
    pub clearance: f64,
    /// How strongly the step cost prefers the middle of corridors (default 0.05; 0 gives the
    /// shortest grid path).
    pub clearance_weight: f64,
    /// Margin added around the bounding box of all sets and the start (default 0.5).
    pub padding: f64,
}

impl Default for GlobalSettings {
    fn default() -> Self {
        Self {
            resolution: 0.02,
            clearance: 0.06,
            clearance_weight: 0.05,
            padding: 0.5,
        }
    }
}

impl GlobalSettings {
    /// Checks that every setting is a finite number in its range.
    pub fn validate(&self) -> Result<(), GlobalError> {
        let bad = |name: &str, v: f64, what: &str| {
            Err(GlobalError::Settings(format!(
                "{name} = {v}: must be {what}"
            )))
        };
        if !(self.resolution > 0.0 && self.resolution.is_finite()) {
            return bad("resolution", self.resolution, "a positive finite number");
        }
        for (name, v) in [
            ("clearance", self.clearance),
            ("clearance_weight", self.clearance_weight),
            ("padding", self.padding),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(name, v, "a non-negative finite number");
            }
        }
        Ok(())
    }
}

/// A collision-free polyline from the start to a point deep inside Goal.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalPath {
    /// Waypoints after shortcutting: the start first, the goal point (inside Goal) last.
    pub points: Vec<Point>,
    /// Euclidean length of the polyline.
    pub length: f64,
    /// Smallest distance from the polyline (every point of every segment, computed exactly) to
    /// Unsafe; at least the requested clearance. Infinite when there are no Unsafe sets.
    pub min_clearance: f64,
    /// The *room* along the route: about half the width of the narrowest passage the route
    /// goes through — at every node of the grid path (before shortcutting), the largest
    /// clearance across the path there, the least over the nodes; for a straight
    /// start → target segment, its clearance. What the planner's tube margins are a fraction
    /// of.
    pub room: f64,
}

/// Shows a point as `(x, y)`.
struct Pt(Point);

impl fmt::Display for Pt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", num(self.0[0]), num(self.0[1]))
    }
}

/// A length for a message: at most 6 decimals, trailing zeros dropped.
fn num(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    s.to_string()
}

/// `, where Unsafe sets 3 and 5 (counted from 1, as in the file) are nearest`.
fn blockers(sets: &[usize]) -> String {
    match sets {
        [] => String::new(),
        [a] => format!(
            ", where Unsafe set {} (counted from 1, as in the file) is nearest",
            a + 1
        ),
        [a, b, ..] => format!(
            ", where Unsafe sets {} and {} (counted from 1, as in the file) are nearest",
            a + 1,
            b + 1
        ),
    }
}

fn start_blocked(start: Point, clearance: f64, distance: f64) -> String {
    if distance > 0.0 {
        format!(
            "the start {} is only {} m from Unsafe, {} m short of the required clearance {} m",
            Pt(start),
            num(distance),
            num(clearance - distance),
            clearance
        )
    } else {
        format!(
            "the start {} is inside (or on the boundary of) an Unsafe set; the path must keep \
             {clearance} m from Unsafe",
            Pt(start)
        )
    }
}

/// Why [`find_path`] found no path.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GlobalError {
    /// No collision-free way at the required clearance: Goal is walled off, or the passages are
    /// narrower than twice the clearance (at the grid resolution).
    #[error(
        "no collision-free path from {} to the goal at {} keeping {clearance} m from Unsafe: \
         the goal is unreachable in output space (walled off, or passages narrower than {} m); \
         the start's free region comes no closer than {} m to it, at {}{}",
        Pt(*.start), Pt(*.goal), 2.0 * .clearance, num(*.gap), Pt(*.nearest),
        blockers(.blocking)
    )]
    NoPath {
        /// The start point.
        start: Point,
        /// The goal point the search aimed at.
        goal: Point,
        /// The required clearance.
        clearance: f64,
        /// The point of the start's free region (at the clearance) nearest to the goal point.
        nearest: Point,
        /// Its distance to the goal point.
        gap: f64,
        /// The (at most two) Unsafe sets nearest to that point, by index: what walls it off.
        blocking: Vec<usize>,
    },
    /// The start is inside Unsafe or closer to it than the clearance.
    #[error("{}", start_blocked(*.start, *.clearance, *.distance))]
    StartBlocked {
        /// The start point.
        start: Point,
        /// The required clearance.
        clearance: f64,
        /// Its distance to Unsafe (0 inside).
        distance: f64,
    },
    /// No point of Goal has the required clearance from Unsafe (at the grid resolution).
    #[error(
        "the goal around {} has no point keeping {clearance} m from Unsafe (its centre and \
         every grid point inside it are closer)",
        Pt(*.goal)
    )]
    GoalBlocked {
        /// The centre of Goal.
        goal: Point,
        /// The required clearance.
        clearance: f64,
    },
    /// Bad settings, or a grid that would be larger than [`MAX_CELLS`].
    #[error("global planner settings: {0}")]
    Settings(String),
    /// A coordinate of the start or of a set is NaN or infinite.
    #[error("global planner input: {0}")]
    InvalidInput(String),
}

/// The deepest point of a region: the centre of a disk, the area centroid of a polygon (the mean
/// of the vertices for a degenerate one; NaN for a polygon without vertices).
pub fn region_center(r: &Region) -> Point {
    match r {
        Region::Disk { center, .. } => *center,
        Region::Polygon(p) => polygon_centroid(p),
    }
}

fn polygon_centroid(p: &ConvexPolygon) -> Point {
    let v = &p.vertices;
    let n = v.len();
    let mean = [
        v.iter().map(|q| q[0]).sum::<f64>() / n as f64,
        v.iter().map(|q| q[1]).sum::<f64>() / n as f64,
    ];
    if n < 3 {
        return mean;
    }
    // Centroid of the triangle fan around the vertex mean (well conditioned far from 0).
    let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (p0, p1) = (sub(v[i], mean), sub(v[(i + 1) % n], mean));
        let c = cross(p0, p1);
        a2 += c;
        cx += (p0[0] + p1[0]) * c;
        cy += (p0[1] + p1[1]) * c;
    }
    if a2.abs() > 0.0 {
        [mean[0] + cx / (3.0 * a2), mean[1] + cy / (3.0 * a2)]
    } else {
        mean
    }
}

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}
fn cross(a: Point, b: Point) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn dist(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Whether clearance `c` satisfies the requirement `need` (NaN and 0 never do).
fn ok(c: f64, need: f64) -> bool {
    c >= need && c > 0.0
}

/// Distance from point `p` to the union of `unsafe_sets` (infinite for none; 0 if any distance
/// is NaN, so that undefined counts as blocked).
pub fn clearance(unsafe_sets: &[Region], p: Point) -> f64 {
    min_distance(unsafe_sets, |r| r.distance(p))
}

/// The least of `d(r)` over `sets` (infinite for none; 0 if any is NaN).
fn min_distance(sets: &[Region], d: impl Fn(&Region) -> f64) -> f64 {
    sets.iter()
        .map(d)
        .try_fold(f64::INFINITY, |m, d| {
            if d.is_nan() {
                Err(())
            } else {
                Ok(m.min(d))
            }
        })
        .unwrap_or(0.0)
}

/// Exact distance from the segment `[a, b]` to the union of `unsafe_sets` (infinite for none;
/// 0 if any distance is NaN).
pub fn segment_clearance(unsafe_sets: &[Region], a: Point, b: Point) -> f64 {
    min_distance(unsafe_sets, |r| r.segment_distance(a, b))
}

/// Whether the segment `[a, b]` keeps clearance `need` from every set (stops at the first
/// violation).
fn segment_ok(unsafe_sets: &[Region], a: Point, b: Point, need: f64) -> bool {
    unsafe_sets
        .iter()
        .all(|r| ok(r.segment_distance(a, b), need))
}

fn region_finite(r: &Region) -> bool {
    match r {
        Region::Disk { center, radius } => center.iter().chain([radius]).all(|v| v.is_finite()),
        Region::Polygon(p) => {
            p.vertices.iter().flatten().all(|v| v.is_finite())
                && p.halfplanes
                    .iter()
                    .all(|(n, b)| n.iter().chain([b]).all(|v| v.is_finite()))
        }
    }
}

/// The cell grid with the clearance of every cell centre.
struct Grid {
    lo: Point,
    res: f64,
    nx: usize,
    ny: usize,
    clear: Vec<f64>,
}

impl Grid {
    fn new(
        sets: &[Region],
        goal: &Region,
        start: Point,
        s: &GlobalSettings,
    ) -> Result<Self, GlobalError> {
        let mut lo = start;
        let mut hi = start;
        for r in sets.iter().chain([goal]) {
            let (l, h) = r.bounding_box();
            for i in 0..2 {
                lo[i] = lo[i].min(l[i]);
                hi[i] = hi[i].max(h[i]);
            }
        }
        let lo = [lo[0] - s.padding, lo[1] - s.padding];
        let span = [hi[0] + s.padding - lo[0], hi[1] + s.padding - lo[1]];
        let (fx, fy) = (
            (span[0] / s.resolution).ceil().max(1.0),
            (span[1] / s.resolution).ceil().max(1.0),
        );
        if !(fx * fy <= MAX_CELLS as f64) {
            return Err(GlobalError::Settings(format!(
                "a grid of {fx} × {fy} = {} cells at resolution {} exceeds the limit of \
                 {MAX_CELLS} cells; use a coarser resolution or less padding",
                fx * fy,
                s.resolution
            )));
        }
        let (nx, ny) = (fx as usize, fy as usize);
        let mut g = Self {
            lo,
            res: s.resolution,
            nx,
            ny,
            clear: Vec::new(),
        };
        // Same as `clearance`, but skipping sets whose bounding box is already farther.
        let boxes: Vec<(Point, Point)> = sets.iter().map(Region::bounding_box).collect();
        g.clear = (0..nx * ny)
            .map(|i| {
                let p = g.centre(i);
                let mut m = f64::INFINITY;
                for (r, (l, h)) in sets.iter().zip(&boxes) {
                    let dx = (l[0] - p[0]).max(p[0] - h[0]).max(0.0);
                    let dy = (l[1] - p[1]).max(p[1] - h[1]).max(0.0);
                    if dx * dx + dy * dy < m * m {
                        let d = r.distance(p);
                        m = if d.is_nan() { 0.0 } else { m.min(d) };
                    }
                }
                m
            })
            .collect();
        Ok(g)
    }

    fn centre(&self, i: usize) -> Point {
        let (ix, iy) = (i % self.nx, i / self.nx);
        [
            self.lo[0] + (ix as f64 + 0.5) * self.res,
            self.lo[1] + (iy as f64 + 0.5) * self.res,
        ]
    }

    /// The cell containing `p` (clamped to the grid).
    fn cell_of(&self, p: Point) -> (usize, usize) {
        let f = |v: f64, lo: f64, n: usize| {
            (((v - lo) / self.res).floor().max(0.0) as usize).min(n - 1)
        };
        (f(p[0], self.lo[0], self.nx), f(p[1], self.lo[1], self.ny))
    }

    /// Cells of the 3×3 block around the cell containing `p`, in index order.
    fn block(&self, p: Point) -> Vec<usize> {
        let (cx, cy) = self.cell_of(p);
        let mut out = Vec::with_capacity(9);
        for iy in cy.saturating_sub(1)..=(cy + 1).min(self.ny - 1) {
            for ix in cx.saturating_sub(1)..=(cx + 1).min(self.nx - 1) {
                out.push(iy * self.nx + ix);
            }
        }
        out
    }

    /// The room along a grid path: at every node, the largest cell clearance on the line
    /// through it across the path (perpendicular to the direction from the previous to the
    /// next node), walked both ways up to [`ROOM_REACH`] or the first cell below `need`;
    /// the least of these over the nodes. In a corridor it is about half the corridor's width
    /// wherever the path runs in it (a path that cuts a corner still crosses the middle).
    fn room(&self, nodes: &[Point], need: f64) -> f64 {
        let clearance_at = |p: Point| {
            let (ix, iy) = self.cell_of(p);
            self.clear[iy * self.nx + ix]
        };
        let inside = |p: Point| {
            p[0] >= self.lo[0]
                && p[1] >= self.lo[1]
                && p[0] <= self.lo[0] + self.nx as f64 * self.res
                && p[1] <= self.lo[1] + self.ny as f64 * self.res
        };
        let mut room = f64::INFINITY;
        for i in 0..nodes.len() {
            let (a, b) = (
                nodes[i.saturating_sub(1)],
                nodes[(i + 1).min(nodes.len() - 1)],
            );
            let d = sub(b, a);
            let l = d[0].hypot(d[1]);
            if l == 0.0 {
                continue;
            }
            let n = [-d[1] / l, d[0] / l];
            let p = nodes[i];
            let mut best = clearance_at(p);
            for sign in [-1.0, 1.0] {
                let steps = (ROOM_REACH / self.res).ceil() as usize;
                for k in 1..=steps {
                    let t = sign * k as f64 * self.res;
                    let q = [p[0] + t * n[0], p[1] + t * n[1]];
                    if !inside(q) {
                        break;
                    }
                    let c = clearance_at(q);
                    if !ok(c, need) {
                        break;
                    }
                    best = best.max(c);
                }
            }
            room = room.min(best);
        }
        room
    }

    /// Whether the segment certainly violates `need`: at some sample `q` the bound
    /// `dist(q) ≤ clear(centre) + |q − centre|` is already below it.
    fn surely_blocked(&self, a: Point, b: Point, need: f64) -> bool {
        let steps = (dist(a, b) / self.res).ceil().min(1e6) as usize;
        (0..=steps).any(|k| {
            let t = if steps == 0 {
                0.0
            } else {
                k as f64 / steps as f64
            };
            let q = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let (ix, iy) = self.cell_of(q);
            let i = iy * self.nx + ix;
            self.clear[i] + dist(q, self.centre(i)) < need
        })
    }
}

/// Finds a collision-free polyline from `start` to a point deep inside `goal` that keeps
/// `settings.clearance` from every set in `unsafe_sets` (see the module documentation).
pub fn find_path(
    unsafe_sets: &[Region],
    goal: &Region,
    start: Point,
    settings: &GlobalSettings,
) -> Result<GlobalPath, GlobalError> {
    settings.validate()?;
    if !start.iter().all(|v| v.is_finite()) {
        return Err(GlobalError::InvalidInput(format!(
            "the start {} is not finite",
            Pt(start)
        )));
    }
    if let Some(i) = unsafe_sets.iter().position(|r| !region_finite(r)) {
        return Err(GlobalError::InvalidInput(format!(
            "unsafe set {i} has a non-finite coordinate"
        )));
    }
    if !region_finite(goal) {
        return Err(GlobalError::InvalidInput(
            "the goal has a non-finite coordinate".into(),
        ));
    }
    let need = settings.clearance;
    let c_start = clearance(unsafe_sets, start);
    if !ok(c_start, need) {
        return Err(GlobalError::StartBlocked {
            start,
            clearance: need,
            distance: c_start,
        });
    }
    let grid = Grid::new(unsafe_sets, goal, start, settings)?;
    let n = grid.clear.len();
    let score = |i: usize| goal.depth(grid.centre(i)).min(grid.clear[i]);
    let goal_cells: Vec<usize> = (0..n)
        .filter(|&i| ok(grid.clear[i], need) && goal.contains(grid.centre(i)))
        .collect();
    // Best cell of a list by score, ties to the lowest index.
    let best = |cells: &mut dyn Iterator<Item = usize>| {
        cells.fold(None, |acc: Option<usize>, i| match acc {
            Some(j) if score(j) >= score(i) => Some(j),
            _ => Some(i),
        })
    };
    let center = region_center(goal);
    let target = if goal.contains(center) && ok(clearance(unsafe_sets, center), need) {
        center
    } else {
        match best(&mut goal_cells.iter().copied()) {
            Some(i) => grid.centre(i),
            None => {
                return Err(GlobalError::GoalBlocked {
                    goal: center,
                    clearance: need,
                })
            }
        }
    };
    if segment_ok(unsafe_sets, start, target, need) {
        return finish(unsafe_sets, vec![start, target], need, start, target, None);
    }

    // A* over nodes 0..n (cells), n (the start), n + 1 (the target).
    let (s_node, t_node) = (n, n + 1);
    let pos = |i: usize| match i {
        _ if i == s_node => start,
        _ if i == t_node => target,
        _ => grid.centre(i),
    };
    let c_target = clearance(unsafe_sets, target);
    let clr = |i: usize| match i {
        _ if i == s_node => c_start,
        _ if i == t_node => c_target,
        _ => grid.clear[i],
    };
    let penalty = |c: f64| settings.clearance_weight / c.max(MIN_PENALTY_CLEARANCE);
    let (t_cx, t_cy) = grid.cell_of(target);
    let start_block = grid.block(start);
    let mut g = vec![f64::INFINITY; n + 2];
    let mut parent = vec![usize::MAX; n + 2];
    let mut closed = vec![false; n + 2];
    let mut heap = BinaryHeap::new();
    g[s_node] = 0.0;
    // Priorities are finite and non-negative, so their IEEE bits order like their values.
    heap.push(Reverse((dist(start, target).to_bits(), s_node)));
    let mut nbrs: Vec<usize> = Vec::with_capacity(9);
    let mut reached = false;
    while let Some(Reverse((_, u))) = heap.pop() {
        if closed[u] {
            continue;
        }
        closed[u] = true;
        if u == t_node {
            reached = true;
            break;
        }
        nbrs.clear();
        if u == s_node {
            nbrs.extend(&start_block);
        } else {
            let (ix, iy) = (u % grid.nx, u / grid.nx);
            for jy in iy.saturating_sub(1)..=(iy + 1).min(grid.ny - 1) {
                for jx in ix.saturating_sub(1)..=(ix + 1).min(grid.nx - 1) {
                    if (jx, jy) != (ix, iy) {
                        nbrs.push(jy * grid.nx + jx);
                    }
                }
            }
            if ix.abs_diff(t_cx) <= 1 && iy.abs_diff(t_cy) <= 1 {
                nbrs.push(t_node);
            }
        }
        let (pu, cu) = (pos(u), clr(u));
        for &v in &nbrs {
            let cv = clr(v);
            if closed[v] || !ok(cv, need) {
                continue;
            }
            let (pv, len) = (pos(v), dist(pu, pos(v)));
            let cost = g[u] + len * (1.0 + (penalty(cu) + penalty(cv)) / 2.0);
            if !(cost < g[v]) {
                continue;
            }
            let lipschitz = cu.min(cv) - len / 2.0 - LIPSCHITZ_SLACK;
            if !ok(lipschitz, need) && !segment_ok(unsafe_sets, pu, pv, need) {
                continue;
            }
            g[v] = cost;
            parent[v] = u;
            heap.push(Reverse(((cost + dist(pv, target)).to_bits(), v)));
        }
    }
    let (end, end_point) = if reached {
        (t_node, target)
    } else {
        // The start's whole component was explored: end at its best cell inside Goal, if any.
        match best(&mut goal_cells.iter().copied().filter(|&i| closed[i])) {
            Some(i) => (i, grid.centre(i)),
            None => {
                let nearest = (0..n)
                    .filter(|&i| closed[i])
                    .map(|i| grid.centre(i))
                    .chain([start])
                    .min_by(|a, b| dist(*a, target).total_cmp(&dist(*b, target)))
                    .unwrap_or(start);
                let mut by: Vec<(f64, usize)> = unsafe_sets
                    .iter()
                    .enumerate()
                    .map(|(j, r)| (r.distance(nearest), j))
                    .collect();
                by.sort_by(|a, b| a.0.total_cmp(&b.0));
                return Err(GlobalError::NoPath {
                    start,
                    goal: target,
                    clearance: need,
                    nearest,
                    gap: dist(nearest, target),
                    blocking: by.iter().take(2).map(|&(_, j)| j).collect(),
                });
            }
        }
    };
    let mut nodes = vec![end];
    while let Some(&u) = nodes.last() {
        if u == s_node || parent[u] == usize::MAX {
            break;
        }
        nodes.push(parent[u]);
    }
    nodes.reverse();
    let path_points: Vec<Point> = nodes.iter().map(|&u| pos(u)).collect();
    let room = grid.room(&path_points, need);
    // Drop cells in the middle of straight grid runs (exact: the two edges were both verified).
    let step = |a: usize, b: usize| {
        let xy = |i: usize| ((i % grid.nx) as isize, (i / grid.nx) as isize);
        (a < n && b < n).then(|| (xy(b).0 - xy(a).0, xy(b).1 - xy(a).1))
    };
    let mut points: Vec<Point> = Vec::with_capacity(nodes.len());
    for k in 0..nodes.len() {
        let straight = k > 0
            && k + 1 < nodes.len()
            && step(nodes[k - 1], nodes[k]).is_some()
            && step(nodes[k - 1], nodes[k]) == step(nodes[k], nodes[k + 1]);
        if !straight {
            points.push(pos(nodes[k]));
        }
    }
    // Greedy shortcutting to the farthest clear later point. `points` is never empty (it keeps
    // the first node), so `points[0]` cannot panic.
    let mut out = vec![points[0]];
    let mut i = 0;
    while i + 1 < points.len() {
        let j = (i + 2..points.len())
            .rev()
            .find(|&j| {
                !grid.surely_blocked(points[i], points[j], need)
                    && segment_ok(unsafe_sets, points[i], points[j], need)
            })
            .unwrap_or(i + 1);
        out.push(points[j]);
        i = j;
    }
    finish(unsafe_sets, out, need, start, end_point, Some(room))
}

/// Measures the polyline and enforces the clearance contract; `room` is the grid path's
/// (`None`: the polyline's own clearance).
fn finish(
    sets: &[Region],
    points: Vec<Point>,
    need: f64,
    start: Point,
    goal: Point,
    room: Option<f64>,
) -> Result<GlobalPath, GlobalError> {
    let length = points.windows(2).map(|w| dist(w[0], w[1])).sum();
    let min_clearance = points
        .windows(2)
        .map(|w| segment_clearance(sets, w[0], w[1]))
        .fold(f64::INFINITY, f64::min);
    // Every segment was verified, so this holds; kept so the contract never depends on it.
    if !ok(min_clearance, need) {
        return Err(GlobalError::NoPath {
            start,
            goal,
            clearance: need,
            nearest: start,
            gap: dist(start, goal),
            blocking: Vec::new(),
        });
    }
    Ok(GlobalPath {
        points,
        length,
        min_clearance,
        room: room.unwrap_or(min_clearance).max(min_clearance),
    })
}

#[cfg(test)]
mod tests;
