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
                let n = v.len();
                if !(3..=10_000).contains(&n) {
                    return Err(format!("{name}: polygon with {n} vertices (3..10000)"));
                }
                for i in 0..n {
                    let (a, b) = (v[i], v[(i + 1) % n]);
                    let (ex, ey) = (q(b[0]) - q(a[0]), q(b[1]) - q(a[1]));
                    for (j, w) in v.iter().enumerate() {
                        // cross(e, w − a) ≥ 0 for CCW convex position; > 0 off the edge.
                        let cr = &ex * (q(w[1]) - q(a[1])) - &ey * (q(w[0]) - q(a[0]));
                        if cr.is_negative() || (cr.is_zero() && j != i && j != (i + 1) % n) {
                            return Err(format!(
                                "{name}: polygon not strictly convex counter-clockwise at edge {i}, vertex {j}"
                            ));
                        }
                    }
                }
            }
        }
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

/// Whether the box `bx × by` grown by `g` avoids `set` (sound; outward rounding): for a
/// polygon, some edge's outward normal `n` separates.
pub fn separated(set: &Set, bx: I, by: I, g: f64) -> bool {
    match set {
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
                || polygon_far(v, [bx.lo, bx.hi, by.lo, by.hi], g)
        }
    }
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

/// Exact fallback: the box `[x0, x1] × [y0, y1]` and the convex polygon `v` are disjoint (a
/// separating axis among the edge normals of both) and their distance, the least
/// vertex-to-edge distance, exceeds `g`.
fn polygon_far(v: &[[f64; 2]], b: [f64; 4], g: f64) -> bool {
    if !b.iter().all(|x| x.is_finite()) {
        return false;
    }
    let bq: Vec<[Q; 2]> = [[b[0], b[2]], [b[1], b[2]], [b[1], b[3]], [b[0], b[3]]]
        .iter()
        .map(|p| [q(p[0]), q(p[1])])
        .collect();
    let pq: Vec<[Q; 2]> = v.iter().map(|p| [q(p[0]), q(p[1])]).collect();
    let dot = |n: &[Q; 2], p: &[Q; 2]| &n[0] * &p[0] + &n[1] * &p[1];
    let separates = |n: [Q; 2]| {
        let (a, b): (Vec<Q>, Vec<Q>) = (
            bq.iter().map(|p| dot(&n, p)).collect(),
            pq.iter().map(|p| dot(&n, p)).collect(),
        );
        let (amin, amax) = (a.iter().min().cloned(), a.iter().max().cloned());
        let (bmin, bmax) = (b.iter().min().cloned(), b.iter().max().cloned());
        amax < bmin || bmax < amin
    };
    let mut axes = vec![[qi(1), qi(0)], [qi(0), qi(1)]];
    for i in 0..pq.len() {
        let (a, b) = (&pq[i], &pq[(i + 1) % pq.len()]);
        axes.push([&b[1] - &a[1], &a[0] - &b[0]]);
    }
    if !axes.into_iter().any(separates) {
        return false;
    }
    let seg2 = |p: &[Q; 2], a: &[Q; 2], b: &[Q; 2]| -> Q {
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
    };
    let g2 = q(g) * q(g);
    let far = |ps: &[[Q; 2]], poly: &[[Q; 2]]| {
        ps.iter()
            .all(|p| (0..poly.len()).all(|i| seg2(p, &poly[i], &poly[(i + 1) % poly.len()]) > g2))
    };
    far(&bq, &pq) && far(&pq, &bq)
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
