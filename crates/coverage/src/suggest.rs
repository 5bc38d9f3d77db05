//! The next initial offset to demonstrate (DESIGN.md §2.2: "the suggested next initial state
//! (centre of the largest uncovered region) for the game and the planner").

use std::collections::VecDeque;

use crate::prove::{Geom, Prepared};
use crate::{Cell, CoverProof, Domain, Ellipse};

/// Side of the raster laid over the unproved region.
const RASTER: usize = 256;
/// Budget of quadratic-form evaluations of the fallback search.
const FALLBACK_EVALS: usize = 2_000_000;

/// The initial offset whose new trajectory would add most coverage (DESIGN.md §2.2), or `None`
/// when the proof is complete (or the domain is invalid).
///
/// A raster of 256 × 256 points is laid over the bounding box of the unproved cells; a point is
/// *uncovered* when it lies in `D`, in an unproved cell and in no ellipse (f64 value `> 1` for
/// every valid ellipse; invalid ellipses are ignored). Among the 8-connected uncovered regions the
/// largest (by area) is chosen, and within it the point farthest from everything covered or
/// outside `D` (a chamfer distance transform): the centre of the largest uncovered region, inside
/// `D` and inside no ellipse. When no raster point is uncovered (the unproved cells are thin
/// slivers, or covered only by several ellipses together), the worst-covered sample point of the
/// unproved cells (largest `min_i value_i`), moved into `D`, is returned.
pub fn suggest_next(domain: &Domain, ellipses: &[Ellipse], proof: &CoverProof) -> Option<[f64; 2]> {
    if proof.complete {
        return None;
    }
    let geom = Geom::new(domain).ok()?;
    let prep: Vec<Prepared> = ellipses
        .iter()
        .enumerate()
        .filter_map(|(i, e)| Prepared::new(i, e).ok())
        .collect();
    let unproved: Vec<Cell> = proof
        .unproved()
        .filter(|c| (0..2).all(|k| c.lower[k] <= c.upper[k]))
        .filter(|c| c.lower.iter().chain(c.upper.iter()).all(|x| x.is_finite()))
        .copied()
        .collect();
    if unproved.is_empty() {
        return None;
    }
    let mut lo = geom.hi;
    let mut hi = geom.lo;
    for c in &unproved {
        for k in 0..2 {
            lo[k] = lo[k].min(c.lower[k]);
            hi[k] = hi[k].max(c.upper[k]);
        }
    }
    for k in 0..2 {
        lo[k] = lo[k].max(geom.lo[k]);
        hi[k] = hi[k].min(geom.hi[k]);
    }
    raster(&geom, &prep, &unproved, lo, hi).or_else(|| fallback(&geom, &prep, &unproved))
}

/// The raster search; `None` when no raster point is uncovered.
fn raster(
    geom: &Geom,
    prep: &[Prepared],
    unproved: &[Cell],
    lo: [f64; 2],
    hi: [f64; 2],
) -> Option<[f64; 2]> {
    let n = RASTER;
    let step = [(hi[0] - lo[0]) / n as f64, (hi[1] - lo[1]) / n as f64];
    if !(step[0] > 0.0 && step[1] > 0.0 && step[0].is_finite() && step[1].is_finite()) {
        return None;
    }
    let w = n + 2; // one pixel of padding on each side, never uncovered
    let idx = |i: usize, j: usize| (i + 1) + (j + 1) * w;
    let centre = |i: usize, j: usize| {
        [
            lo[0] + (i as f64 + 0.5) * step[0],
            lo[1] + (j as f64 + 0.5) * step[1],
        ]
    };
    // The pixel range whose centres lie in [a, b] along axis k.
    let range = |a: f64, b: f64, k: usize| -> Option<(usize, usize)> {
        let first = ((a - lo[k]) / step[k] - 0.5).ceil().max(0.0);
        let last = ((b - lo[k]) / step[k] - 0.5).floor().min((n - 1) as f64);
        (first <= last).then_some((first as usize, last as usize))
    };
    let mut mask = vec![false; w * w];
    for c in unproved {
        let (Some((i0, i1)), Some((j0, j1))) = (
            range(c.lower[0], c.upper[0], 0),
            range(c.lower[1], c.upper[1], 1),
        ) else {
            continue;
        };
        for j in j0..=j1 {
            for i in i0..=i1 {
                mask[idx(i, j)] = true;
            }
        }
    }
    for j in 0..n {
        for i in 0..n {
            if mask[idx(i, j)] && !geom.contains(centre(i, j)) {
                mask[idx(i, j)] = false;
            }
        }
    }
    for e in prep {
        let (Some((i0, i1)), Some((j0, j1))) =
            (range(e.lo[0], e.hi[0], 0), range(e.lo[1], e.hi[1], 1))
        else {
            continue;
        };
        for j in j0..=j1 {
            for i in i0..=i1 {
                if mask[idx(i, j)] && !(e.value(centre(i, j)) > 1.0) {
                    mask[idx(i, j)] = false;
                }
            }
        }
    }
    // The largest 8-connected uncovered region.
    let mut label = vec![0u32; w * w];
    let mut best: Option<(usize, u32)> = None;
    let mut next = 0u32;
    let mut queue = VecDeque::new();
    for start in 0..w * w {
        if !mask[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        queue.push_back(start);
        let mut size = 0usize;
        while let Some(p) = queue.pop_front() {
            size += 1;
            for q in [
                p - w - 1,
                p - w,
                p - w + 1,
                p - 1,
                p + 1,
                p + w - 1,
                p + w,
                p + w + 1,
            ] {
                if mask[q] && label[q] == 0 {
                    label[q] = next;
                    queue.push_back(q);
                }
            }
        }
        if best.is_none_or(|(s, _)| size > s) {
            best = Some((size, next));
        }
    }
    let (_, region) = best?;
    // Chamfer distance to the nearest pixel that is not uncovered.
    let (dx, dy) = (step[0], step[1]);
    let dd = dx.hypot(dy);
    let mut dist: Vec<f64> = mask
        .iter()
        .map(|&m| if m { f64::INFINITY } else { 0.0 })
        .collect();
    for j in 1..=n {
        for i in 1..=n {
            let p = i + j * w;
            let d = dist[p]
                .min(dist[p - 1] + dx)
                .min(dist[p - w] + dy)
                .min(dist[p - w - 1] + dd)
                .min(dist[p - w + 1] + dd);
            dist[p] = d;
        }
    }
    for j in (1..=n).rev() {
        for i in (1..=n).rev() {
            let p = i + j * w;
            let d = dist[p]
                .min(dist[p + 1] + dx)
                .min(dist[p + w] + dy)
                .min(dist[p + w + 1] + dd)
                .min(dist[p + w - 1] + dd);
            dist[p] = d;
        }
    }
    let mut deepest: Option<(f64, usize)> = None;
    for (p, &l) in label.iter().enumerate() {
        if l == region && deepest.is_none_or(|(d, _)| dist[p] > d) {
            deepest = Some((dist[p], p));
        }
    }
    let (_, p) = deepest?;
    Some(centre(p % w - 1, p / w - 1))
}

/// The worst-covered sample point of the unproved cells (largest cells first, within a budget).
fn fallback(geom: &Geom, prep: &[Prepared], unproved: &[Cell]) -> Option<[f64; 2]> {
    let mut cells: Vec<&Cell> = unproved.iter().collect();
    cells.sort_by(|a, b| b.area().total_cmp(&a.area()));
    let budget = (FALLBACK_EVALS / (5 * prep.len().max(1))).max(64);
    let mut best: Option<(f64, [f64; 2])> = None;
    for c in cells.into_iter().take(budget) {
        let (l, u) = (c.lower, c.upper);
        let at = |fx: f64, fy: f64| [l[0] + fx * (u[0] - l[0]), l[1] + fy * (u[1] - l[1])];
        let samples = [
            at(0.5, 0.5),
            at(0.25, 0.25),
            at(0.75, 0.25),
            at(0.25, 0.75),
            at(0.75, 0.75),
        ];
        for p in samples {
            let p = into_domain(geom, p);
            let badness = prep
                .iter()
                .map(|e| e.value(p))
                .fold(f64::INFINITY, f64::min);
            if best.is_none_or(|(b, _)| badness > b) {
                best = Some((badness, p));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// Moves a point of the bounding box into the domain (radially, for a disk).
fn into_domain(geom: &Geom, p: [f64; 2]) -> [f64; 2] {
    let Some((c, r2)) = geom.disk else {
        return p;
    };
    if geom.contains(p) {
        return p;
    }
    let v = [p[0] - c[0], p[1] - c[1]];
    let norm = v[0].hypot(v[1]);
    if !(norm > 0.0) {
        return c;
    }
    let s = r2.sqrt() * (1.0 - 1e-9) / norm;
    [c[0] + v[0] * s, c[1] + v[1] * s]
}
