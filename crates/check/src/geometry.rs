//! Output-space geometry of the safety and goal checks: convex sets, boxes grown by a radius,
//! with outward rounding or exact rationals.

use crate::exact::{q, qi, Q};
use crate::format::{Scenario, Set};
use crate::interval::{up_add, up_mul, I};
use num_traits::{Signed, ToPrimitive, Zero};

type R<T> = Result<T, String>;

fn f(x: &Q) -> f64 {
    x.to_f64().unwrap_or(f64::NAN)
}

/// Largest number of vertices of one polygon.
pub const MAX_VERTICES: usize = 10_000;

/// Polygons must be in convex position and counter-clockwise (exactly), so that each is the
/// intersection of its edges' inner half-planes.
pub fn check_sets(s: &Scenario) -> R<()> {
    for (name, set) in std::iter::once(("goal".to_string(), &s.goal)).chain(
        s.unsafe_sets
            .iter()
            .enumerate()
            .map(|(i, u)| (format!("unsafe[{i}]"), u)),
    ) {
        match set {
            Set::Disk { radius, .. } if !(*radius > 0.0) => {
                return Err(format!("{name}: radius {radius} must be positive"))
            }
            Set::Disk { .. } => {}
            Set::Polygon { vertices: v } => {
                strictly_convex_ccw(v).map_err(|e| format!("{name}: {e}"))?
            }
        }
    }
    Ok(())
}

/// A polygon given in order is strictly convex and counter-clockwise, exactly, in O(n): every
/// turn `cross(v_{i+1} − v_i, v_{i+2} − v_{i+1})` is strictly positive (so the edge direction
/// turns left by less than π at each vertex) and the x-components of the edges change sign
/// exactly twice around the polygon (the direction turns once around, not twice as in a
/// star; each full turn changes the sign twice).
pub fn strictly_convex_ccw(v: &[[f64; 2]]) -> R<()> {
    let n = v.len();
    if !(3..=MAX_VERTICES).contains(&n) {
        return Err(format!("polygon with {n} vertices (3..{MAX_VERTICES})"));
    }
    let edge = |i: usize| {
        let (a, b) = (v[i], v[(i + 1) % n]);
        [q(b[0]) - q(a[0]), q(b[1]) - q(a[1])]
    };
    let edges: Vec<[Q; 2]> = (0..n).map(edge).collect();
    for i in 0..n {
        let (e, f) = (&edges[i], &edges[(i + 1) % n]);
        let cr = &e[0] * &f[1] - &e[1] * &f[0];
        if !cr.is_positive() {
            return Err(format!(
                "polygon not strictly convex counter-clockwise at vertex {}",
                (i + 1) % n
            ));
        }
    }
    let signs: Vec<bool> = edges
        .iter()
        .filter(|e| !e[0].is_zero())
        .map(|e| e[0].is_positive())
        .collect();
    let changes = (0..signs.len())
        .filter(|&i| signs[i] != signs[(i + 1) % signs.len()])
        .count();
    if changes != 2 {
        return Err(format!(
            "polygon winds {} times around (its edges' directions turn more than once): not convex",
            changes / 2
        ));
    }
    Ok(())
}

/// An upper bound of the Euclidean norm of the exact vector `(a, b)` of rationals.
fn norm_upper(a: &Q, b: &Q) -> Q {
    let n2 = a * a + b * b;
    let mut u = f(&n2).sqrt().next_up();
    for _ in 0..8 {
        if q(u) * q(u) >= n2 {
            return q(u);
        }
        u = u.next_up() * (1.0 + 1e-15);
    }
    q(u * 2.0 + 1.0)
}

/// Largest number of polygon vertices the exact fallback of [`separated`] may visit over a
/// whole certificate (each visit a few rational products): beyond it the certificate is
/// refused rather than checked for minutes.
pub const MAX_EXACT_VERTICES: usize = 50_000_000;

/// The work left for the exact fallback of [`separated`] and for the conditioned-slice
/// enclosures of the flat plants' bands (module `slices`, [`MAX_SLICE_ENCLOSURES`]), shared
/// by the parallel checks: counts, so the refusal does not depend on the machine.
pub struct Budget {
    vertices: std::sync::atomic::AtomicUsize,
    slices: std::sync::atomic::AtomicUsize,
}

/// Largest number of conditioned-slice enclosures (one coordinate's parts over one
/// sub-interval, about 0.15 ms each in a release build) over a whole certificate: the shipped
/// quadrotor certificate uses about 1,300, and a certificate within the work limit's samples
/// uses at most ~30,000 at that rate; beyond this one it is refused rather than checked for
/// minutes.
pub const MAX_SLICE_ENCLOSURES: usize = 60_000;

impl Default for Budget {
    fn default() -> Self {
        Self::new()
    }
}

impl Budget {
    /// The budget of [`MAX_EXACT_VERTICES`] and [`MAX_SLICE_ENCLOSURES`].
    pub fn new() -> Self {
        Self::of(MAX_EXACT_VERTICES)
    }

    /// A budget of `units` vertex visits (and [`MAX_SLICE_ENCLOSURES`]).
    pub fn of(units: usize) -> Self {
        Self::with(units, MAX_SLICE_ENCLOSURES)
    }

    /// A budget of `vertices` vertex visits and `slices` slice enclosures.
    pub fn with(vertices: usize, slices: usize) -> Self {
        Budget {
            vertices: std::sync::atomic::AtomicUsize::new(vertices),
            slices: std::sync::atomic::AtomicUsize::new(slices),
        }
    }

    /// Spends `n` vertex visits, or says the limit is reached.
    fn spend(&self, n: usize) -> R<()> {
        take(&self.vertices, n).ok_or_else(|| {
            format!(
                "refused: the exact polygon separation checks exceed their work limit of {MAX_EXACT_VERTICES} vertex visits (the tube passes close to polygon corners too often)"
            )
        })
    }

    /// Spends `n` conditioned-slice enclosures, or says the limit is reached.
    pub fn spend_slices(&self, n: usize) -> R<()> {
        take(&self.slices, n).ok_or_else(|| {
            format!(
                "refused: the tubes' input bands need more than {MAX_SLICE_ENCLOSURES} conditioned-slice enclosures, the checker's work limit"
            )
        })
    }
}

/// Takes `n` from `left`, or `None` if fewer are left.
fn take(left: &std::sync::atomic::AtomicUsize, n: usize) -> Option<()> {
    use std::sync::atomic::Ordering;
    left.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |l| l.checked_sub(n))
        .ok()
        .map(|_| ())
}

/// Whether the box `bx × by` grown by `g` avoids `set` (sound; outward rounding): for a
/// polygon, some edge's outward normal `n` separates, or (exactly, charged to `budget`) the
/// box and the polygon are disjoint and farther apart than `g`.
pub fn separated(set: &Set, bx: I, by: I, g: f64, budget: &Budget) -> R<bool> {
    Ok(match set {
        Set::Disk { center, radius } => {
            let lo = |c: f64, b: I| {
                ((c - b.hi).next_down())
                    .max((b.lo - c).next_down())
                    .max(0.0)
            };
            let (dx, dy) = (lo(center[0], bx), lo(center[1], by));
            let d2 = ((dx * dx).next_down() + (dy * dy).next_down()).next_down();
            let rg = up_add(*radius, g);
            up_mul(rg, rg) < d2
        }
        Set::Polygon { vertices: v } => {
            bbox_far(v, bx, by, g)
                || (0..v.len()).any(|i| {
                    let (a, b) = (v[i], v[(i + 1) % v.len()]);
                    // Outward normal of a CCW edge: (e_y, −e_x).
                    let nx = I::pt(b[1]).sub(I::pt(a[1]));
                    let ny = I::pt(a[0]).sub(I::pt(b[0]));
                    // Separated when min over the box of n·y − g‖n‖ > n·a.
                    let inf = nx.mul(bx).add(ny.mul(by)).lo;
                    let nn = nx.sq().add(ny.sq()).sqrt_hi();
                    let lhs = (inf - up_mul(g, nn)).next_down();
                    let rhs = nx.mul(I::pt(a[0])).add(ny.mul(I::pt(a[1]))).hi;
                    lhs > rhs
                })
                || {
                    budget.spend(v.len())?;
                    polygon_far(v, [bx.lo, bx.hi, by.lo, by.hi], g, budget)?
                }
        }
    })
}

/// The polygon's bounding box is farther than `g` from the box (outward rounding).
fn bbox_far(v: &[[f64; 2]], bx: I, by: I, g: f64) -> bool {
    let (mut xl, mut xh, mut yl, mut yh) = (v[0][0], v[0][0], v[0][1], v[0][1]);
    for p in v {
        (xl, xh, yl, yh) = (xl.min(p[0]), xh.max(p[0]), yl.min(p[1]), yh.max(p[1]));
    }
    let gap = |l: f64, h: f64, b: I| (l - b.hi).next_down().max((b.lo - h).next_down()).max(0.0);
    let (dx, dy) = (gap(xl, xh, bx), gap(yl, yh, by));
    up_mul(g, g) < ((dx * dx).next_down() + (dy * dy).next_down()).next_down()
}

/// The budget units one exact rational test of [`polygon_far`] costs (one vertex visit with
/// intervals costs 1).
const EXACT_COST: usize = 64;

/// A lower bound of the squared distance from the point `p` to the segment `[a, b]`: the
/// squared distance to the segment's bounding box, rounded down (sound, and tight for short
/// or axis-aligned segments).
fn seg2_lower(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let gap = |x: f64, l: f64, h: f64| (l - x).next_down().max((x - h).next_down()).max(0.0);
    let dx = gap(p[0], a[0].min(b[0]), a[0].max(b[0]));
    let dy = gap(p[1], a[1].min(b[1]), a[1].max(b[1]));
    ((dx * dx).next_down() + (dy * dy).next_down()).next_down()
}

/// The exact squared distance from the point `p` to the segment `[a, b]`.
fn seg2(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> Q {
    let (p, a, b) = ([q(p[0]), q(p[1])], [q(a[0]), q(a[1])], [q(b[0]), q(b[1])]);
    let dot = |n: &[Q; 2], p: &[Q; 2]| &n[0] * &p[0] + &n[1] * &p[1];
    let e = [&b[0] - &a[0], &b[1] - &a[1]];
    let w = [&p[0] - &a[0], &p[1] - &a[1]];
    let ee = dot(&e, &e);
    let mut t = if ee.is_zero() {
        Q::zero()
    } else {
        dot(&w, &e) / ee
    };
    if t.is_negative() {
        t = Q::zero();
    } else if t > qi(1) {
        t = qi(1);
    }
    let d = [&w[0] - &t * &e[0], &w[1] - &t * &e[1]];
    dot(&d, &d)
}

/// Exact fallback: the box `[x0, x1] × [y0, y1]` and the convex polygon `v` (CCW) are
/// disjoint — a separating axis among the box's axes and the polygon's edge normals — and
/// their distance, the least vertex-to-edge distance, exceeds `g`. Every test is first tried
/// with outward-rounded f64 and decided exactly only when that is inconclusive (charged to
/// `budget`), so a call costs O(n) floating-point operations and a few rational ones.
fn polygon_far(v: &[[f64; 2]], b: [f64; 4], g: f64, budget: &Budget) -> R<bool> {
    if !b.iter().all(|x| x.is_finite()) {
        return Ok(false);
    }
    let corners = [[b[0], b[2]], [b[1], b[2]], [b[1], b[3]], [b[0], b[3]]];
    let n = v.len();
    // The box's axes (f64 comparisons are exact): the polygon lies beyond one of its faces.
    let beyond = v.iter().all(|p| p[0] < b[0])
        || v.iter().all(|p| p[0] > b[1])
        || v.iter().all(|p| p[1] < b[2])
        || v.iter().all(|p| p[1] > b[3]);
    // A polygon edge with every box corner strictly outside its half-plane.
    let edge = |i: usize| -> R<bool> {
        let (a, c) = (v[i], v[(i + 1) % n]);
        let nx = I::pt(c[1]).sub(I::pt(a[1]));
        let ny = I::pt(a[0]).sub(I::pt(c[0]));
        let na = nx.mul(I::pt(a[0])).add(ny.mul(I::pt(a[1])));
        let side: Vec<I> = corners
            .iter()
            .map(|p| nx.mul(I::pt(p[0])).add(ny.mul(I::pt(p[1]))).sub(na))
            .collect();
        if side.iter().all(|s| s.lo > 0.0) {
            return Ok(true);
        }
        if side.iter().any(|s| s.hi <= 0.0) {
            return Ok(false);
        }
        budget.spend(EXACT_COST)?;
        let (nx, ny) = (q(c[1]) - q(a[1]), q(a[0]) - q(c[0]));
        let na = &nx * q(a[0]) + &ny * q(a[1]);
        Ok(corners.iter().all(|p| &nx * q(p[0]) + &ny * q(p[1]) > na))
    };
    let mut disjoint = beyond;
    for i in 0..n {
        if disjoint {
            break;
        }
        disjoint = edge(i)?;
    }
    if !disjoint {
        return Ok(false);
    }
    // Every (box corner, polygon edge) and (polygon vertex, box edge) distance exceeds g.
    let g2_hi = up_mul(g, g);
    let g2 = q(g) * q(g);
    let far = |p: [f64; 2], a: [f64; 2], c: [f64; 2]| -> R<bool> {
        if seg2_lower(p, a, c) > g2_hi {
            return Ok(true);
        }
        budget.spend(EXACT_COST)?;
        Ok(seg2(p, a, c) > g2)
    };
    for p in corners {
        for i in 0..n {
            if !far(p, v[i], v[(i + 1) % n])? {
                return Ok(false);
            }
        }
    }
    for &p in v {
        for j in 0..4 {
            if !far(p, corners[j], corners[(j + 1) % 4])? {
                return Ok(false);
            }
        }
    }
    Ok(true)
}

/// Whether the point `y` grown by `g` lies inside `set` (exact).
pub fn inside_goal(set: &Set, y: [f64; 2], g: f64) -> bool {
    match set {
        Set::Disk { center, radius } => {
            let room = q(*radius) - q(g);
            let (dx, dy) = (q(y[0]) - q(center[0]), q(y[1]) - q(center[1]));
            !room.is_negative() && &dx * &dx + &dy * &dy <= &room * &room
        }
        Set::Polygon { vertices: v } => (0..v.len()).all(|i| {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            let nx = q(b[1]) - q(a[1]);
            let ny = q(a[0]) - q(b[0]);
            let nn = norm_upper(&nx, &ny);
            &nx * (q(y[0]) - q(a[0])) + &ny * (q(y[1]) - q(a[1])) + q(g) * nn <= Q::zero()
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A right-pointing corner at (1, 0) with edges to (0, ±1) (a diamond's right half) and a
    /// left half-circle of `n − 1` vertices: in the corner's normal cone, off the axis, neither
    /// the bounding box nor an edge normal separates a box close to the corner, so the exact
    /// fallback decides, and is charged to the budget.
    fn corner(n: usize) -> Set {
        let mut v = vec![[1.0, 0.0]];
        for i in 0..n - 1 {
            let a = std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / (n - 2) as f64;
            v.push([a.cos(), a.sin()]);
        }
        Set::Polygon { vertices: v }
    }

    #[test]
    fn the_exact_fallback_decides_near_sharp_corners_and_is_charged() {
        let set = corner(10_000);
        let Set::Polygon { vertices } = &set else {
            unreachable!()
        };
        strictly_convex_ccw(vertices).unwrap();
        let budget = Budget::of(1_000_000);
        // A point box 0.5 from the corner, 0.495 from the upper edge's line, 0.4 from the box.
        let (bx, by) = (I::pt(1.4), I::pt(0.3));
        let t = std::time::Instant::now();
        assert!(separated(&set, bx, by, 0.4999, &budget).unwrap());
        eprintln!("one exact fallback, 10,000 vertices: {:?}", t.elapsed());
        // Within g: not separated.
        assert!(!separated(&set, bx, by, 0.5001, &budget).unwrap());
        // The budget runs out after some 1,000,000 / 10,000 such calls.
        let calls = (0..1000)
            .take_while(|_| separated(&set, bx, by, 0.4999, &budget).is_ok())
            .count();
        assert!((50..100).contains(&calls), "{calls}");
        let e = separated(&set, bx, by, 0.4999, &budget).unwrap_err();
        assert!(e.contains("refused"), "{e}");
    }
}
