//! Convex sets in the 2-D output space: the Goal, Unsafe and Init-image sets of a scenario
//! (DESIGN.md §1, §3).
//!
//! Every set is closed and convex: a disk, or a convex polygon kept both as counter-clockwise
//! vertices and as unit-normal half-planes `n·y ≤ b`. Polygons may be degenerate (a segment or a
//! point) only when they describe the output image of Init; Goal and Unsafe sets are checked to
//! have positive area by the scenario loader.

use serde::Serialize;

/// A point or vector of the 2-D output space `y = (X, Y)`.
pub type Point = [f64; 2];

/// A closed convex region of the output space.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "shape", rename_all = "kebab-case")]
pub enum Region {
    /// `{y : ‖y − center‖ ≤ radius}`.
    Disk {
        /// Centre of the disk.
        center: Point,
        /// Radius, `≥ 0`.
        radius: f64,
    },
    /// The convex hull of `vertices`, equivalently `{y : nᵢ·y ≤ bᵢ for all i}`.
    Polygon(ConvexPolygon),
}

/// A convex polygon: vertices in counter-clockwise order and the matching half-planes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConvexPolygon {
    /// Vertices, counter-clockwise, no repeats. One vertex is a point, two a segment.
    pub vertices: Vec<Point>,
    /// Half-planes `(n, b)` with unit outward normal `n`: the polygon is `{y : n·y ≤ b}`.
    /// Empty for degenerate (segment or point) polygons.
    #[serde(skip)]
    pub halfplanes: Vec<(Point, f64)>,
}

/// Why a list of points or half-planes does not describe a convex polygon.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// Fewer than three distinct vertices.
    #[error("a polygon needs at least 3 distinct vertices, got {0}")]
    TooFewVertices(usize),
    /// A value is NaN or infinite.
    #[error("coordinate {0} is not finite")]
    NotFinite(f64),
    /// The vertices are not in convex position (or three are collinear).
    #[error("vertices are not strictly convex at vertex {index} ({point:?})")]
    NotConvex {
        /// Index of the offending vertex in the given order.
        index: usize,
        /// The vertex.
        point: Point,
    },
    /// The half-planes do not bound a region of positive area.
    #[error("the half-planes {0}")]
    BadHalfplanes(&'static str),
}

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}
fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn cross(a: Point, b: Point) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn norm(a: Point) -> f64 {
    a[0].hypot(a[1])
}

/// The point of the segment `[a, b]` nearest to `p` (its orthogonal projection, clamped).
pub fn segment_nearest_point(p: Point, a: Point, b: Point) -> Point {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * ab[0], a[1] + t * ab[1]]
}

/// Euclidean distance from point `p` to the segment `[a, b]`.
pub fn point_segment_distance(p: Point, a: Point, b: Point) -> f64 {
    norm(sub(p, segment_nearest_point(p, a, b)))
}

/// Whether the closed segments `[a, b]` and `[c, d]` share a point.
fn segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool {
    let o1 = cross(sub(b, a), sub(c, a));
    let o2 = cross(sub(b, a), sub(d, a));
    let o3 = cross(sub(d, c), sub(a, c));
    let o4 = cross(sub(d, c), sub(b, c));
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    // Collinear or touching cases: an endpoint lies on the other segment.
    point_segment_distance(c, a, b) == 0.0
        || point_segment_distance(d, a, b) == 0.0
        || point_segment_distance(a, c, d) == 0.0
        || point_segment_distance(b, c, d) == 0.0
}

impl ConvexPolygon {
    /// Builds a polygon of positive area from vertices in either orientation.
    pub fn from_vertices(points: &[Point]) -> Result<Self, PolygonError> {
        for p in points {
            for &v in p {
                if !v.is_finite() {
                    return Err(PolygonError::NotFinite(v));
                }
            }
        }
        let mut pts: Vec<Point> = Vec::with_capacity(points.len());
        for &p in points {
            if pts.last() != Some(&p) {
                pts.push(p);
            }
        }
        if pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        if pts.len() < 3 {
            return Err(PolygonError::TooFewVertices(pts.len()));
        }
        let n = pts.len();
        let area2: f64 = (0..n).map(|i| cross(pts[i], pts[(i + 1) % n])).sum();
        if area2 < 0.0 {
            pts.reverse();
        }
        for i in 0..n {
            let turn = cross(sub(pts[(i + 1) % n], pts[i]), sub(pts[(i + 2) % n], pts[i]));
            if turn <= 0.0 {
                let index = (i + 1) % n;
                return Err(PolygonError::NotConvex {
                    index: if area2 < 0.0 { n - 1 - index } else { index },
                    point: pts[index],
                });
            }
        }
        // A simple polygon with all left turns may still wind twice (a star); the total
        // turning must be one revolution, i.e. edge directions strictly increase in angle.
        let mut total = 0.0;
        for i in 0..n {
            let e1 = sub(pts[(i + 1) % n], pts[i]);
            let e2 = sub(pts[(i + 2) % n], pts[(i + 1) % n]);
            total += cross(e1, e2).atan2(dot(e1, e2));
        }
        if total > 2.0 * std::f64::consts::PI * 1.5 {
            return Err(PolygonError::NotConvex {
                index: 0,
                point: pts[0],
            });
        }
        Ok(Self::from_ccw_unchecked(pts))
    }

    /// An axis-aligned box `[lower, upper]`; may be degenerate (segment or point).
    pub fn from_box(lower: Point, upper: Point) -> Self {
        let corners = [lower, [upper[0], lower[1]], upper, [lower[0], upper[1]]];
        let mut pts: Vec<Point> = Vec::new();
        for c in corners {
            if !pts.contains(&c) {
                pts.push(c);
            }
        }
        if pts.len() == 4 {
            Self::from_ccw_unchecked(pts)
        } else {
            Self {
                vertices: pts,
                halfplanes: Vec::new(),
            }
        }
    }

    /// Builds `{y : nᵢ·y ≤ bᵢ}`; the region must be bounded with positive area.
    pub fn from_halfplanes(normals: &[Point], offsets: &[f64]) -> Result<Self, PolygonError> {
        if normals.len() != offsets.len() {
            return Err(PolygonError::BadHalfplanes(
                "need as many offsets as normals",
            ));
        }
        if normals.len() < 3 {
            return Err(PolygonError::BadHalfplanes("need at least 3 half-planes"));
        }
        let mut planes = Vec::with_capacity(normals.len());
        for (n, &b) in normals.iter().zip(offsets) {
            for v in [n[0], n[1], b] {
                if !v.is_finite() {
                    return Err(PolygonError::NotFinite(v));
                }
            }
            let len = norm(*n);
            if len == 0.0 {
                return Err(PolygonError::BadHalfplanes("contain a zero normal"));
            }
            planes.push(([n[0] / len, n[1] / len], b / len));
        }
        // Bounded iff the normals positively span the plane: every angular gap is < π.
        let mut angles: Vec<f64> = planes.iter().map(|(n, _)| n[1].atan2(n[0])).collect();
        angles.sort_by(f64::total_cmp);
        let max_gap = angles.windows(2).map(|w| w[1] - w[0]).fold(
            angles[0] + 2.0 * std::f64::consts::PI - angles[angles.len() - 1],
            f64::max,
        );
        if max_gap >= std::f64::consts::PI {
            return Err(PolygonError::BadHalfplanes("do not bound a region"));
        }
        let scale = planes.iter().map(|(_, b)| b.abs()).fold(1.0, f64::max);
        let tol = 1e-9 * scale;
        let mut pts: Vec<Point> = Vec::new();
        for i in 0..planes.len() {
            for j in i + 1..planes.len() {
                let (n1, b1) = planes[i];
                let (n2, b2) = planes[j];
                let det = cross(n1, n2);
                if det.abs() < 1e-12 {
                    continue;
                }
                let p = [
                    (b1 * n2[1] - b2 * n1[1]) / det,
                    (n1[0] * b2 - n2[0] * b1) / det,
                ];
                if planes.iter().all(|(n, b)| dot(*n, p) <= b + tol)
                    && !pts.iter().any(|q| norm(sub(*q, p)) <= tol)
                {
                    pts.push(p);
                }
            }
        }
        if pts.len() < 3 {
            return Err(PolygonError::BadHalfplanes(
                "enclose no region of positive area",
            ));
        }
        let hull = convex_hull(pts);
        if hull.len() < 3 {
            return Err(PolygonError::BadHalfplanes(
                "enclose no region of positive area",
            ));
        }
        Ok(Self::from_ccw_unchecked(hull))
    }

    /// The polygon scaled by `factor > 0` about the mean of its vertices (an interior point):
    /// a factor above 1 grows it, below 1 shrinks it.
    pub fn scaled(&self, factor: f64) -> Self {
        let n = self.vertices.len() as f64;
        let c = self
            .vertices
            .iter()
            .fold([0.0, 0.0], |a, v| [a[0] + v[0] / n, a[1] + v[1] / n]);
        let vertices = self
            .vertices
            .iter()
            .map(|v| [c[0] + factor * (v[0] - c[0]), c[1] + factor * (v[1] - c[1])])
            .collect();
        Self::from_ccw_unchecked(vertices)
    }

    fn from_ccw_unchecked(vertices: Vec<Point>) -> Self {
        let n = vertices.len();
        let halfplanes = (0..n)
            .map(|i| {
                let e = sub(vertices[(i + 1) % n], vertices[i]);
                let len = norm(e);
                let normal = [e[1] / len, -e[0] / len];
                (normal, dot(normal, vertices[i]))
            })
            .collect();
        Self {
            vertices,
            halfplanes,
        }
    }

    /// Twice the signed area (positive for counter-clockwise vertices).
    pub fn area(&self) -> f64 {
        let v = &self.vertices;
        let n = v.len();
        (0..n).map(|i| cross(v[i], v[(i + 1) % n])).sum::<f64>() / 2.0
    }

    /// Whether `p` lies in the closed polygon.
    pub fn contains(&self, p: Point) -> bool {
        match self.vertices.len() {
            0 => false,
            1 => self.vertices[0] == p,
            2 => point_segment_distance(p, self.vertices[0], self.vertices[1]) == 0.0,
            _ => self.halfplanes.iter().all(|(n, b)| dot(*n, p) <= *b),
        }
    }

    /// The edges as segments (a single degenerate edge for a point).
    fn edges(&self) -> Vec<(Point, Point)> {
        let v = &self.vertices;
        match v.len() {
            0 => Vec::new(),
            1 => vec![(v[0], v[0])],
            2 => vec![(v[0], v[1])],
            n => (0..n).map(|i| (v[i], v[(i + 1) % n])).collect(),
        }
    }

    /// The point of the polygon's boundary nearest to `p` (the first edge's, in vertex order,
    /// on a tie); `p` itself for a polygon without vertices.
    pub fn nearest_boundary_point(&self, p: Point) -> Point {
        let mut best = (f64::INFINITY, p);
        for (a, b) in self.edges() {
            let c = segment_nearest_point(p, a, b);
            let d = norm(sub(p, c));
            if d < best.0 {
                best = (d, c);
            }
        }
        best.1
    }

    /// Euclidean distance from `p` to the polygon (0 inside).
    pub fn distance(&self, p: Point) -> f64 {
        if self.contains(p) {
            return 0.0;
        }
        self.edges()
            .iter()
            .map(|&(a, b)| point_segment_distance(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }
}

/// Andrew's monotone chain; returns counter-clockwise hull without collinear points.
fn convex_hull(mut pts: Vec<Point>) -> Vec<Point> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<Point> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(
                    sub(hull[hull.len() - 1], hull[hull.len() - 2]),
                    sub(p, hull[hull.len() - 2]),
                ) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

impl Region {
    /// The point of the region nearest to `p`: `p` itself when inside.
    pub fn nearest_point(&self, p: Point) -> Point {
        match self {
            Region::Disk { center, radius } => {
                let v = sub(p, *center);
                let l = norm(v);
                if l <= *radius {
                    p
                } else {
                    [center[0] + v[0] * radius / l, center[1] + v[1] * radius / l]
                }
            }
            Region::Polygon(poly) if poly.contains(p) => p,
            Region::Polygon(poly) => poly.nearest_boundary_point(p),
        }
    }

    /// Whether `p` lies in the closed region.
    pub fn contains(&self, p: Point) -> bool {
        match self {
            Region::Disk { center, radius } => norm(sub(p, *center)) <= *radius,
            Region::Polygon(poly) => poly.contains(p),
        }
    }

    /// Euclidean distance from `p` to the region (0 inside). For an Unsafe set this is the
    /// clearance of the output `p` (DESIGN.md §2.1).
    pub fn distance(&self, p: Point) -> f64 {
        match self {
            Region::Disk { center, radius } => (norm(sub(p, *center)) - radius).max(0.0),
            Region::Polygon(poly) => poly.distance(p),
        }
    }

    /// Whether the two closed regions share a point.
    pub fn intersects(&self, other: &Region) -> bool {
        match (self, other) {
            (
                Region::Disk {
                    center: c1,
                    radius: r1,
                },
                Region::Disk {
                    center: c2,
                    radius: r2,
                },
            ) => norm(sub(*c1, *c2)) <= r1 + r2,
            (Region::Disk { center, radius }, Region::Polygon(p))
            | (Region::Polygon(p), Region::Disk { center, radius }) => {
                p.distance(*center) <= *radius
            }
            (Region::Polygon(p), Region::Polygon(q)) => {
                p.vertices.iter().any(|&v| q.contains(v))
                    || q.vertices.iter().any(|&v| p.contains(v))
                    || p.edges().iter().any(|&(a, b)| {
                        q.edges()
                            .iter()
                            .any(|&(c, d)| segments_intersect(a, b, c, d))
                    })
            }
        }
    }

    /// How deep `p` lies inside the region: the distance to its boundary inside (for a
    /// polygon, the smallest slack of its half-planes), `≤ 0` outside. The goal margin of an
    /// output (DESIGN.md §2.1: the clearance to the Goal boundary at `k_g`).
    pub fn depth(&self, p: Point) -> f64 {
        match self {
            Region::Disk { center, radius } => radius - norm(sub(p, *center)),
            Region::Polygon(poly) if !poly.halfplanes.is_empty() => poly
                .halfplanes
                .iter()
                .map(|(n, b)| b - dot(*n, p))
                .fold(f64::INFINITY, f64::min),
            Region::Polygon(poly) => -poly.distance(p),
        }
    }

    /// Euclidean distance from the closed segment `[a, b]` to the region (0 if they meet):
    /// the clearance of a straight piece of output path.
    pub fn segment_distance(&self, a: Point, b: Point) -> f64 {
        match self {
            Region::Disk { center, radius } => {
                (point_segment_distance(*center, a, b) - radius).max(0.0)
            }
            Region::Polygon(p) => {
                if p.contains(a) || p.contains(b) {
                    return 0.0;
                }
                let edges = p.edges();
                if edges.iter().any(|&(c, d)| segments_intersect(a, b, c, d)) {
                    return 0.0;
                }
                // Disjoint convex sets: the distance is attained at an endpoint of one segment.
                let from_ends = p.distance(a).min(p.distance(b));
                let from_vertices = p
                    .vertices
                    .iter()
                    .map(|&v| point_segment_distance(v, a, b))
                    .fold(f64::INFINITY, f64::min);
                from_ends.min(from_vertices)
            }
        }
    }

    /// Axis-aligned bounding box `(lower, upper)`.
    pub fn bounding_box(&self) -> (Point, Point) {
        match self {
            Region::Disk { center, radius } => (
                [center[0] - radius, center[1] - radius],
                [center[0] + radius, center[1] + radius],
            ),
            Region::Polygon(p) => {
                let mut lo = [f64::INFINITY; 2];
                let mut hi = [f64::NEG_INFINITY; 2];
                for v in &p.vertices {
                    for i in 0..2 {
                        lo[i] = lo[i].min(v[i]);
                        hi[i] = hi[i].max(v[i]);
                    }
                }
                (lo, hi)
            }
        }
    }

    /// Area of the region.
    pub fn area(&self) -> f64 {
        match self {
            Region::Disk { radius, .. } => std::f64::consts::PI * radius * radius,
            Region::Polygon(p) => p.area(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn square() -> ConvexPolygon {
        ConvexPolygon::from_vertices(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).unwrap()
    }

    #[test]
    fn polygon_orientation_and_contains() {
        let cw = ConvexPolygon::from_vertices(&[[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
            .unwrap();
        assert!(cw.area() > 0.0);
        assert!(cw.contains([0.5, 0.5]));
        assert!(cw.contains([1.0, 0.5]));
        assert!(!cw.contains([1.0 + 1e-12, 0.5]));
        assert!((cw.distance([2.0, 2.0]) - 2f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn rejects_nonconvex_and_degenerate() {
        let dart = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [1.0, 2.0]];
        assert!(matches!(
            ConvexPolygon::from_vertices(&dart),
            Err(PolygonError::NotConvex { .. })
        ));
        let collinear = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        assert!(ConvexPolygon::from_vertices(&collinear).is_err());
        assert!(ConvexPolygon::from_vertices(&[[0.0, 0.0], [1.0, 1.0]]).is_err());
        assert!(ConvexPolygon::from_vertices(&[[0.0, f64::NAN], [1.0, 0.0], [0.0, 1.0]]).is_err());
        // A pentagram visits its vertices with left turns only but winds twice.
        let star: Vec<Point> = (0..5)
            .map(|i| {
                let a = std::f64::consts::PI / 2.0 + 4.0 * std::f64::consts::PI * i as f64 / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        assert!(ConvexPolygon::from_vertices(&star).is_err());
    }

    #[test]
    fn scaling_grows_and_shrinks_about_the_centre() {
        let sq = ConvexPolygon::from_box([0.0, 0.0], [2.0, 2.0]);
        let big = sq.scaled(1.5);
        assert_eq!(big.vertices[0], [-0.5, -0.5]);
        assert!(big.contains([2.4, 2.4]) && !sq.contains([2.4, 2.4]));
        let small = sq.scaled(0.5);
        assert!(small.contains([1.4, 1.4]) && !small.contains([1.6, 1.6]));
    }

    #[test]
    fn halfplanes_give_the_square() {
        let p = ConvexPolygon::from_halfplanes(
            &[[1.0, 0.0], [0.0, 1.0], [-2.0, 0.0], [0.0, -1.0]],
            &[1.0, 1.0, 0.0, 0.0],
        )
        .unwrap();
        assert_eq!(p.vertices.len(), 4);
        assert!((p.area() - 1.0).abs() < 1e-12);
        let open =
            ConvexPolygon::from_halfplanes(&[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], &[1.0, 1.0, 1.0]);
        assert!(open.is_err());
        let empty = ConvexPolygon::from_halfplanes(
            &[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]],
            &[-1.0, -1.0, 1.0, 1.0],
        );
        assert!(empty.is_err());
    }

    #[test]
    fn intersections() {
        let sq = Region::Polygon(square());
        let touching = Region::Disk {
            center: [2.0, 0.5],
            radius: 1.0,
        };
        let apart = Region::Disk {
            center: [2.0, 0.5],
            radius: 0.99,
        };
        assert!(sq.intersects(&touching));
        assert!(!sq.intersects(&apart));
        let seg = Region::Polygon(ConvexPolygon::from_box([-1.0, 0.5], [2.0, 0.5]));
        assert!(seg.intersects(&sq));
        let point = Region::Polygon(ConvexPolygon::from_box([3.0, 3.0], [3.0, 3.0]));
        assert!(!point.intersects(&sq));
        let inside_point = Region::Polygon(ConvexPolygon::from_box([0.2, 0.3], [0.2, 0.3]));
        assert!(inside_point.intersects(&sq));
    }

    proptest! {
        #[test]
        fn segment_distance_is_the_minimum_along_the_segment(
            ax in -3.0..3.0f64, ay in -3.0..3.0f64, bx in -3.0..3.0f64, by in -3.0..3.0f64,
        ) {
            let regions = [
                Region::Polygon(square()),
                Region::Disk { center: [0.5, -1.0], radius: 0.7 },
            ];
            for r in &regions {
                let d = r.segment_distance([ax, ay], [bx, by]);
                let sampled = (0..=400)
                    .map(|i| {
                        let t = i as f64 / 400.0;
                        r.distance([ax + t * (bx - ax), ay + t * (by - ay)])
                    })
                    .fold(f64::INFINITY, f64::min);
                // Never more than the sampled minimum, and close to it.
                prop_assert!(d <= sampled + 1e-12);
                let len = (bx - ax).hypot(by - ay);
                prop_assert!(d >= sampled - len / 400.0 - 1e-12);
            }
        }

        #[test]
        fn distance_is_zero_exactly_inside(x in -3.0..3.0f64, y in -3.0..3.0f64) {
            let sq = Region::Polygon(square());
            let d = sq.distance([x, y]);
            prop_assert_eq!(d == 0.0, sq.contains([x, y]));
            // Distance to the square equals the distance to its clamped point.
            let cx = x.clamp(0.0, 1.0);
            let cy = y.clamp(0.0, 1.0);
            prop_assert!((d - (x - cx).hypot(y - cy)).abs() < 1e-12);
        }

        #[test]
        fn the_nearest_point_is_in_the_set_at_the_distance(x in -3.0..3.0f64, y in -3.0..3.0f64) {
            for r in [Region::Polygon(square()), Region::Disk { center: [0.5, 0.2], radius: 0.7 }] {
                let c = r.nearest_point([x, y]);
                // In the closed set (up to rounding), and exactly as far as the distance says.
                prop_assert!(r.distance(c) < 1e-12);
                prop_assert!(((x - c[0]).hypot(y - c[1]) - r.distance([x, y])).abs() < 1e-12);
            }
            // The square's nearest point is the clamped point.
            let c = Region::Polygon(square()).nearest_point([x, y]);
            prop_assert!((c[0] - x.clamp(0.0, 1.0)).abs() < 1e-12 && (c[1] - y.clamp(0.0, 1.0)).abs() < 1e-12);
        }

        #[test]
        fn disk_polygon_intersection_matches_distance(cx in -3.0..3.0f64, cy in -3.0..3.0f64, r in 0.0..2.0f64) {
            let sq = Region::Polygon(square());
            let disk = Region::Disk { center: [cx, cy], radius: r };
            prop_assert_eq!(sq.intersects(&disk), sq.distance([cx, cy]) <= r);
        }
    }
}
