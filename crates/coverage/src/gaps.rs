//! Where a box cover in `p ≥ 3` dimensions is open, for people (DESIGN.md §2.2 "Covers in p
//! dimensions", "Suggestions in p dimensions"): the start a new trajectory should try
//! ([`suggest_box`]), and what a page can draw of a `p`-D cover in the plane
//! ([`CoverMap`], the covered share of each pixel's column).
//!
//! Neither is part of the proof: both read a [`BoxProof`] and only say where it is open.

use serde::{Deserialize, Serialize};

use crate::boxes::interior_grid;
use crate::{BoxCell, BoxDomain, BoxProof, Ellipsoid, Verdict};

/// The next start for a `p`-D box cover (DESIGN.md §2.2 "Suggestions in p dimensions"): the
/// first of [`suggest_boxes`]. `None` when the proof is complete.
pub fn suggest_box(
    domain: &BoxDomain,
    ellipsoids: &[Ellipsoid],
    proof: &BoxProof,
) -> Option<Vec<f64>> {
    suggest_boxes(domain, ellipsoids, proof, 1)
        .into_iter()
        .next()
}

/// Up to `k` starts for new trajectories, best first, one per unproved cell (DESIGN.md §2.2
/// "Suggestions in p dimensions") among its largest `max(256, 8 k)` unproved cells. The proof
/// does not split a cell no ellipsoid meets, so the
/// largest unproved cells are the regions farthest from every tube: cells whose centre lies
/// outside every ellipsoid come first, then cells are ranked by volume, then by how far their
/// centre lies outside every ellipsoid (the largest `min_i (d − c_i)ᵀ M_i (d − c_i)`). In each of the first `k` the start is the point farthest
/// outside every ellipsoid among the centre and a `3^p` grid of interior points (so that a
/// tube started at a cell's centre, which does not prove the cell, moves the next suggestion
/// away from it). Empty when the proof is complete.
///
/// Every start lies strictly inside `domain` (a cell of the subdivision is a sub-box of it).
pub fn suggest_boxes(
    domain: &BoxDomain,
    ellipsoids: &[Ellipsoid],
    proof: &BoxProof,
    k: usize,
) -> Vec<Vec<f64>> {
    if proof.complete || k == 0 {
        return Vec::new();
    }
    let depth = |d: &[f64]| -> f64 {
        ellipsoids
            .iter()
            .map(|e| value(e, d))
            .fold(f64::INFINITY, f64::min)
    };
    // Only the largest unproved cells are ranked (a proof has up to its cell cap of them).
    let mut largest: Vec<&BoxCell> = proof
        .cells
        .iter()
        .filter(|(_, v)| *v == Verdict::Unproved)
        .map(|(c, _)| c)
        .collect();
    largest.sort_by(|a, b| b.volume().total_cmp(&a.volume()));
    largest.truncate(RANKED.max(8 * k));
    let mut open: Vec<(f64, f64, &BoxCell)> = largest
        .into_iter()
        .map(|c| (c.volume(), depth(&c.center()), c))
        .collect();
    // Cells whose centre no ellipsoid holds first; then largest first; then farthest outside;
    // then in proof order (the sort is stable).
    open.sort_by(|a, b| {
        (b.1 > 1.0)
            .cmp(&(a.1 > 1.0))
            .then(b.0.total_cmp(&a.0))
            .then(b.1.total_cmp(&a.1))
    });
    open.iter()
        .take(k)
        .map(|(_, _, cell)| {
            let mut best = (depth(&cell.center()), cell.center());
            for d in interior_grid(cell) {
                let v = depth(&d);
                if v > best.0 {
                    best = (v, d);
                }
            }
            debug_assert!(best.1.len() == domain.dim());
            best.1
        })
        .collect()
}

/// [`suggest_boxes`] ranks at most this many of the largest unproved cells (or `8 k`).
const RANKED: usize = 256;

/// `(d − c)ᵀ M (d − c)` (f64; infinite for NaN).
fn value(e: &Ellipsoid, d: &[f64]) -> f64 {
    let z: Vec<f64> = d.iter().zip(&e.center).map(|(a, b)| a - b).collect();
    let v: f64 =
        e.m.iter()
            .zip(&z)
            .map(|(row, zi)| zi * row.iter().zip(&z).map(|(m, zj)| m * zj).sum::<f64>())
            .sum();
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

/// The largest side of a [`CoverMap`] in pixels.
pub const MAX_MAP_SIDE: usize = 64;

/// A picture of a `p`-D box cover in the plane of two of its axes (DESIGN.md §2.2 "Suggestions
/// in p dimensions"): Init's box over `axes` cut into `n[0] × n[1]` pixels, and for each pixel
/// the share of its column (the pixel times the whole box over the other axes) that proved
/// cells cover. For the point mass's `(X, Y, Ẋ, Ẏ)` and the position axes it says, for each
/// start position, which share of the start velocities is covered. The volume-weighted mean of
/// the shares is the proof's covered share (up to rounding).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoverMap {
    /// The two axes drawn (indices into the offset `d`).
    pub axes: [usize; 2],
    /// The box's lower corner over `axes`.
    pub lower: [f64; 2],
    /// Its upper corner over `axes`.
    pub upper: [f64; 2],
    /// Pixels along each axis.
    pub n: [usize; 2],
    /// Covered share in `[0, 1]` per pixel, row by row: pixel `(i, j)` (axis 0 index `i`,
    /// axis 1 index `j`) is `covered[j * n[0] + i]`.
    pub covered: Vec<f64>,
}

impl CoverMap {
    /// The map of `proof` over `axes` with `n` pixels per axis (each clamped to
    /// `1..=MAX_MAP_SIDE`). `None` when an axis is out of range or repeated, or the box is
    /// flat over `axes`.
    pub fn of(
        domain: &BoxDomain,
        proof: &BoxProof,
        axes: [usize; 2],
        n: [usize; 2],
    ) -> Option<Self> {
        let p = domain.dim();
        if axes[0] >= p || axes[1] >= p || axes[0] == axes[1] {
            return None;
        }
        let n = n.map(|k| k.clamp(1, MAX_MAP_SIDE));
        let lower = axes.map(|a| domain.lower[a]);
        let upper = axes.map(|a| domain.upper[a]);
        let width = [0, 1].map(|k| (upper[k] - lower[k]) / n[k] as f64);
        if !(width[0] > 0.0 && width[1] > 0.0) {
            return None;
        }
        // The column of one pixel: its area times the box's extent over the other axes.
        let rest: f64 = (0..p)
            .filter(|a| !axes.contains(a))
            .map(|a| domain.upper[a] - domain.lower[a])
            .product();
        let column = width[0] * width[1] * rest;
        let mut covered = vec![0.0; n[0] * n[1]];
        for (cell, verdict) in &proof.cells {
            if !matches!(verdict, Verdict::Covered(_)) {
                continue;
            }
            let other: f64 = (0..p)
                .filter(|a| !axes.contains(a))
                .map(|a| cell.upper[a] - cell.lower[a])
                .product();
            // The pixels the cell's projection meets, with the overlap lengths.
            let span = |k: usize| {
                let (lo, hi) = (cell.lower[axes[k]], cell.upper[axes[k]]);
                let first = (((lo - lower[k]) / width[k]).floor().max(0.0) as usize).min(n[k] - 1);
                let last = (((hi - lower[k]) / width[k]).ceil().max(1.0) as usize).min(n[k]);
                (first..last).filter_map(move |i| {
                    let a = lower[k] + i as f64 * width[k];
                    let len = hi.min(a + width[k]) - lo.max(a);
                    (len > 0.0).then_some((i, len))
                })
            };
            for (j, ly) in span(1) {
                for (i, lx) in span(0) {
                    covered[j * n[0] + i] += lx * ly * other / column;
                }
            }
        }
        for c in &mut covered {
            *c = c.clamp(0.0, 1.0);
        }
        Some(Self {
            axes,
            lower,
            upper,
            n,
            covered,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boxes::tests::unit;
    use crate::{prove_boxes, CoverSettings};
    use proptest::prelude::*;

    #[test]
    fn with_nothing_proved_the_suggestion_is_the_centre() {
        let d = unit(4);
        let proof = prove_boxes(&d, &[], &CoverSettings::default()).unwrap();
        assert_eq!(suggest_box(&d, &[], &proof), Some(vec![0.5; 4]));
    }

    #[test]
    fn the_suggestion_is_in_the_open_part_and_none_when_complete() {
        // A ball around the low corner: the gap is towards the high corner.
        let d = unit(3);
        let e = [Ellipsoid::ball(&[0.0; 3], 0.9)];
        let proof = prove_boxes(&d, &e, &CoverSettings::default()).unwrap();
        let s = suggest_box(&d, &e, &proof).unwrap();
        assert!(value(&e[0], &s) > 1.0, "{s:?} is covered");
        assert!(s.iter().all(|v| *v > 0.0 && *v < 1.0));
        assert!(
            s.iter().sum::<f64>() > 1.5,
            "{s:?} is not towards the far corner"
        );
        let all = [Ellipsoid::ball(&[0.5; 3], 0.9)];
        let proof = prove_boxes(&d, &all, &CoverSettings::default()).unwrap();
        assert!(proof.complete);
        assert_eq!(suggest_box(&d, &all, &proof), None);
    }

    #[test]
    fn a_tube_from_the_suggestion_moves_the_next_one_away() {
        // A small ball at the first suggestion does not prove its cell; the next suggestion
        // must not be that point again, and `k` suggestions come from distinct cells.
        let d = unit(4);
        let mut es = vec![Ellipsoid::ball(&[0.5; 4], 0.1)];
        let settings = CoverSettings::default();
        let proof = prove_boxes(&d, &es, &settings).unwrap();
        let first = suggest_box(&d, &es, &proof).unwrap();
        es.push(Ellipsoid::ball(&first, 0.1));
        let proof = prove_boxes(&d, &es, &settings).unwrap();
        let next = suggest_boxes(&d, &es, &proof, 5);
        assert_eq!(next.len(), 5);
        assert!(
            next.iter().all(|s| es.iter().all(|e| value(e, s) > 1.0)),
            "{next:?}"
        );
        for (i, a) in next.iter().enumerate() {
            for b in &next[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn a_ball_over_the_low_half_of_x_shows_as_the_left_half_of_the_map() {
        // Covers {x ≤ 0.5} of the unit 3-cube whole, and nothing of x > 0.5 + ε.
        let d = unit(3);
        let e = [Ellipsoid {
            center: vec![0.0, 0.5, 0.5],
            m: vec![
                vec![1.0 / 0.72f64.powi(2), 0.0, 0.0],
                vec![0.0, 1.0 / 2.0f64.powi(2), 0.0],
                vec![0.0, 0.0, 1.0 / 2.0f64.powi(2)],
            ],
        }];
        let proof = prove_boxes(&d, &e, &CoverSettings::default()).unwrap();
        let map = CoverMap::of(&d, &proof, [0, 1], [4, 4]).unwrap();
        for j in 0..4 {
            assert_eq!(map.covered[j * 4], 1.0);
            assert_eq!(map.covered[j * 4 + 1], 1.0);
            assert!(map.covered[j * 4 + 3] < 0.05, "{:?}", map.covered);
        }
        assert!(CoverMap::of(&d, &proof, [0, 0], [4, 4]).is_none());
        assert!(CoverMap::of(&d, &proof, [0, 3], [4, 4]).is_none());
    }

    proptest! {
        /// The map's mean is the proof's covered share, whatever the pixels and axes.
        #[test]
        fn the_map_averages_to_the_covered_share(
            c in prop::collection::vec(prop::collection::vec(-0.2f64..1.2, 3), 1..4),
            r in 0.2f64..0.8,
            nx in 1usize..9, ny in 1usize..9, a in 0usize..3, b in 1usize..3,
        ) {
            let d = BoxDomain { lower: vec![0.0, -1.0, 0.0], upper: vec![1.0, 1.0, 0.5] };
            let es: Vec<Ellipsoid> = c.iter().map(|c| Ellipsoid::ball(c, r)).collect();
            let settings = CoverSettings { max_depth: 4, ..Default::default() };
            let proof = prove_boxes(&d, &es, &settings).unwrap();
            let axes = [a, (a + b) % 3];
            let map = CoverMap::of(&d, &proof, axes, [nx, ny]).unwrap();
            let mean = map.covered.iter().sum::<f64>() / map.covered.len() as f64;
            let share = 1.0 - proof.cells.iter()
                .filter(|(_, v)| *v == Verdict::Unproved)
                .map(|(c, _)| c.volume()).sum::<f64>() / d.root().volume();
            prop_assert!((mean - share).abs() < 1e-9, "{} vs {}", mean, share);
            prop_assert!(map.covered.iter().all(|v| (0.0..=1.0).contains(v)));
            if let Some(s) = suggest_box(&d, &es, &proof) {
                prop_assert!(s.iter().zip(&d.lower).zip(&d.upper).all(|((v, l), u)| l < v && v < u));
            } else {
                prop_assert!(proof.complete);
            }
        }
    }
}
