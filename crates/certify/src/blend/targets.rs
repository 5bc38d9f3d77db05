//! The targets of a blending round and their parent sets (DESIGN.md §2.3): the largest
//! unproved cells, the nearest valid starts around each, convex weights on the simplex.

use crate::certificate::Cover;
use playsafe_plants::{InitDomain, Scenario};

use super::{Blend, BlendOptions, Parent};

/// The convex weights `λ` (on the simplex) that bring `Σ λ_i u_i` closest to `target`, with
/// a small preference for near points: minimises `‖Σ λ_i u_i − t‖² + 10⁻³ Σ λ_i ‖u_i − t‖²`
/// by projected gradient steps (all in the caller's normalised coordinates). The result is
/// non-negative and sums to 1 up to rounding.
pub fn weights(points: &[Vec<f64>], target: &[f64]) -> Vec<f64> {
    let n = points.len();
    if n == 0 {
        return Vec::new();
    }
    let dim = target.len();
    let dist2 = |u: &[f64]| -> f64 { u.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum() };
    let near: Vec<f64> = points.iter().map(|u| 1e-3 * dist2(u)).collect();
    // Lipschitz constant of the gradient: 2 λmax(UᵀU) ≤ 2 ‖U‖_F².
    let frob: f64 = points
        .iter()
        .map(|u| u.iter().map(|x| x * x).sum::<f64>())
        .sum();
    let step = 1.0 / (2.0 * frob).max(1e-12);
    let mut w = vec![1.0 / n as f64; n];
    let (mut r, mut moved) = (vec![0.0; dim], vec![0.0; n]);
    for _ in 0..4000 {
        for (j, rj) in r.iter_mut().enumerate() {
            *rj = (0..n).map(|i| w[i] * points[i][j]).sum::<f64>() - target[j];
        }
        for (i, m) in moved.iter_mut().enumerate() {
            let g = 2.0 * points[i].iter().zip(&r).map(|(a, b)| a * b).sum::<f64>() + near[i];
            *m = w[i] - step * g;
        }
        let next = simplex_projection(&moved);
        let change = next
            .iter()
            .zip(&w)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        w = next;
        if change < 1e-13 {
            break;
        }
    }
    w
}

/// The Euclidean projection onto the probability simplex (sort-based).
fn simplex_projection(v: &[f64]) -> Vec<f64> {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    let (mut sum, mut theta) = (0.0, 0.0);
    for (i, x) in s.iter().enumerate() {
        sum += x;
        let t = (sum - 1.0) / (i + 1) as f64;
        if x - t > 0.0 {
            theta = t;
        }
    }
    v.iter().map(|x| (x - theta).max(0.0)).collect()
}

/// Init's bounding box, to measure distances between offsets in units of its half-widths.
pub(super) struct Scale {
    pub(super) center: Vec<f64>,
    pub(super) half: Vec<f64>,
    pub(super) lower: Vec<f64>,
    pub(super) upper: Vec<f64>,
    pub(super) disk: Option<(Vec<f64>, f64)>,
}

impl Scale {
    pub(super) fn of(scenario: &Scenario) -> Self {
        let (lower, upper, disk) = match &scenario.init.domain {
            InitDomain::Box { lower, upper } => (lower.clone(), upper.clone(), None),
            InitDomain::Disk { center, radius } => (
                center.iter().map(|c| c - radius).collect(),
                center.iter().map(|c| c + radius).collect(),
                Some((center.clone(), *radius)),
            ),
        };
        let center = lower
            .iter()
            .zip(&upper)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        let half = lower
            .iter()
            .zip(&upper)
            .map(|(a, b)| (0.5 * (b - a)).max(1e-12))
            .collect();
        Self {
            center,
            half,
            lower,
            upper,
            disk,
        }
    }

    pub(super) fn normalise(&self, d: &[f64]) -> Vec<f64> {
        d.iter()
            .zip(&self.center)
            .zip(&self.half)
            .map(|((x, c), h)| (x - c) / h)
            .collect()
    }

    pub(super) fn contains(&self, d: &[f64]) -> bool {
        match &self.disk {
            Some((c, r)) => d.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() <= r * r,
            None => d
                .iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(x, (lo, hi))| lo <= x && x <= hi),
        }
    }
}

/// The unproved cells of `cover`, as (centre, size), largest first (ties by centre).
pub(super) fn gaps(cover: &Cover) -> Vec<(Vec<f64>, f64)> {
    let mut out: Vec<(Vec<f64>, f64)> = match cover {
        Cover::Plane(proof) => proof
            .unproved()
            .map(|c| (c.center().to_vec(), c.area()))
            .collect(),
        Cover::Boxes(proof) => proof
            .cells
            .iter()
            .filter(|(_, v)| *v == playsafe_coverage::Verdict::Unproved)
            .map(|(c, _)| (c.center(), c.volume()))
            .collect(),
        Cover::Heading(_) => Vec::new(),
    };
    out.sort_by(|a, b| {
        b.1.total_cmp(&a.1).then_with(|| {
            a.0.iter()
                .zip(&b.0)
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        })
    });
    out
}

/// One target of a round: an uncovered point and the parent sets to try for it, in order.
pub(super) struct Target {
    pub(super) point: Vec<f64>,
    pub(super) sets: Vec<Vec<(usize, f64)>>,
}

/// This round's targets: the centres of the largest unproved cells, each skipped when a
/// blend already planned this round (or tried before) is expected to cover it. The expected
/// covered set of a blend is its heaviest parent's, moved to the blend's start (halved, for
/// the blends of earlier rounds, so that a gap that stays open is tried again nearby).
pub(super) fn targets(
    scenario: &Scenario,
    scale: &Scale,
    cover: &Cover,
    pool: &[Parent],
    blends: &[Blend],
    opts: &BlendOptions,
    room: usize,
) -> Vec<Target> {
    let normalised: Vec<Vec<f64>> = pool
        .iter()
        .map(|x| scale.normalise(&x.candidate.d))
        .collect();
    let mut planned: Vec<Target> = Vec::new();
    // Each gap costs a few small fits; a round looks at most at 20 per blend it may form.
    for (g, _) in gaps(cover).into_iter().take(20 * room) {
        if planned.len() >= room {
            break;
        }
        if !scale.contains(&g) {
            continue;
        }
        let seen = planned.iter().any(|t| {
            t.sets
                .first()
                .is_some_and(|set| expects(pool, &start_of(pool, set), set, &g, 1.0))
        }) || blends
            .iter()
            .any(|b| expects(pool, &b.d, &b.parents, &g, 0.25));
        if seen {
            continue;
        }
        let sets = parent_sets(scenario, pool, &normalised, &scale.normalise(&g), &g, opts);
        if !sets.is_empty() {
            planned.push(Target { point: g, sets });
        }
    }
    planned
}

/// Whether a blend of `parents` started at `d` is expected to cover `g` (its heaviest
/// parent's covered set, scaled by `level`, moved to `d`).
fn expects(pool: &[Parent], d: &[f64], parents: &[(usize, f64)], g: &[f64], level: f64) -> bool {
    parents
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .is_some_and(|&(i, _)| pool[i].value_at(d, g) <= level)
}

/// The parent sets for the target `g` (`u` normalised), best first: convex weights over its
/// nearest valid starts and over the nearest `p + 1` ([`weights`]), then every pair of near
/// starts by how close their segment passes to `g`. A set whose blend is not expected to
/// cover `g` is left out, unless no set is: then those expected to come within twice their
/// covered radius of it are kept.
fn parent_sets(
    scenario: &Scenario,
    pool: &[Parent],
    normalised: &[Vec<f64>],
    u: &[f64],
    g: &[f64],
    opts: &BlendOptions,
) -> Vec<Vec<(usize, f64)>> {
    let p = scenario.init.dim();
    let dist2 =
        |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum() };
    let mut near: Vec<usize> = (0..pool.len()).collect();
    near.sort_by(|&a, &b| {
        dist2(&normalised[a], u)
            .total_cmp(&dist2(&normalised[b], u))
            .then(a.cmp(&b))
    });
    near.truncate(opts.neighbours.max(p + 1));
    let convex = |among: &[usize]| -> Vec<(usize, f64)> {
        let points: Vec<Vec<f64>> = among.iter().map(|&i| normalised[i].clone()).collect();
        let w = weights(&points, u);
        let kept: Vec<(usize, f64)> = among
            .iter()
            .zip(&w)
            .filter(|(_, &w)| w >= 1e-3)
            .map(|(&i, &w)| (i, w))
            .collect();
        let total: f64 = kept.iter().map(|x| x.1).sum();
        kept.iter().map(|&(i, w)| (i, w / total)).collect()
    };
    let mut sets = vec![convex(&near), convex(&near[..near.len().min(p + 1)])];
    let mut pairs: Vec<(f64, Vec<(usize, f64)>)> = Vec::new();
    for (x, &i) in near.iter().enumerate() {
        for &j in &near[x + 1..] {
            let (a, b) = (&normalised[i], &normalised[j]);
            let ab = dist2(a, b);
            if ab <= 0.0 {
                continue;
            }
            let t: f64 = a
                .iter()
                .zip(b)
                .zip(u)
                .map(|((a, b), u)| (u - b) * (a - b))
                .sum::<f64>()
                / ab;
            if !(1e-3..=1.0 - 1e-3).contains(&t) {
                continue;
            }
            let at: Vec<f64> = a
                .iter()
                .zip(b)
                .map(|(a, b)| t * a + (1.0 - t) * b)
                .collect();
            pairs.push((dist2(&at, u), vec![(i, t), (j, 1.0 - t)]));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    sets.extend(pairs.into_iter().map(|x| x.1));
    // Sets expected to cover `g`; failing any, those expected to come within twice their
    // radius of it (a gap beyond the plays' hull is then narrowed from its side).
    for level in [1.0, 4.0] {
        let mut out: Vec<Vec<(usize, f64)>> = Vec::new();
        for set in &sets {
            if set.len() < 2 || out.contains(set) {
                continue;
            }
            if expects(pool, &start_of(pool, set), set, g, level) {
                out.push(set.clone());
            }
            if out.len() >= opts.tries.max(1) {
                break;
            }
        }
        if !out.is_empty() {
            return out;
        }
    }
    Vec::new()
}

/// `Σ λ_i d_i`.
pub(super) fn start_of(pool: &[Parent], parents: &[(usize, f64)]) -> Vec<f64> {
    let p = pool.first().map_or(0, |x| x.candidate.d.len());
    let mut d = vec![0.0; p];
    for &(i, w) in parents {
        for (a, b) in d.iter_mut().zip(&pool[i].candidate.d) {
            *a += w * b;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    proptest! {
        /// For a target inside the points' hull the weights are on the simplex and bring the
        /// combination to the target (up to the small preference for near points).
        #[test]
        fn weights_are_convex_and_reach_a_target_in_the_hull(
            points in prop::collection::vec(prop::collection::vec(-1.0..1.0f64, 4), 3..9),
            raw in prop::collection::vec(0.0..1.0f64, 9),
        ) {
            let n = points.len();
            let total: f64 = raw[..n].iter().sum::<f64>() + 1e-9;
            let target: Vec<f64> = (0..4)
                .map(|j| (0..n).map(|i| raw[i] / total * points[i][j]).sum())
                .collect();
            let w = weights(&points, &target);
            prop_assert_eq!(w.len(), n);
            prop_assert!(w.iter().all(|&x| x >= 0.0));
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let reached: Vec<f64> = (0..4)
                .map(|j| (0..n).map(|i| w[i] * points[i][j]).sum())
                .collect();
            let miss = reached.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            prop_assert!(miss < 0.03, "missed by {miss}");
        }
    }

    #[test]
    fn a_target_outside_the_hull_gets_its_nearest_hull_point() {
        // Two points on the x axis; the target above their midpoint: the midpoint.
        let w = weights(&[vec![-1.0, 0.0], vec![1.0, 0.0]], &[0.0, 1.0]);
        assert!(
            (w[0] - 0.5).abs() < 1e-6 && (w[1] - 0.5).abs() < 1e-6,
            "{w:?}"
        );
        // Beyond one end: all weight on it.
        let w = weights(&[vec![-1.0, 0.0], vec![1.0, 0.0]], &[3.0, 0.0]);
        assert!(w[1] > 0.999, "{w:?}");
        assert!(weights(&[], &[0.0]).is_empty());
    }
}
