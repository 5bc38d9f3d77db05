//! Greedy choice of a small subset of trajectories whose ellipses cover `D` (DESIGN.md §2.2).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use crate::prove::{at_resolution, prepare_all, prove_prepared, Geom, Prepared};
use crate::{Cell, CoverProof, CoverSettings, CoverageError, Domain, Ellipse};

/// The result of [`greedy_cover`] (DESIGN.md §2.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// The chosen candidates (indices into the candidate slice), in pick order.
    pub chosen: Vec<usize>,
    /// The cover proof of the chosen ellipses; its `Covered` indices are positions in `chosen`.
    pub proof: CoverProof,
    /// How many candidates could contribute at all (they may meet the bounding box of `D`).
    pub candidates_considered: usize,
}

/// At most this many pick-and-prove rounds.
const MAX_ROUNDS: usize = 64;
/// Side of the sample grid of the root cell (finer cells get proportionally fewer, at least 4).
const ROOT_SAMPLES: usize = 200;
/// At most this many chosen ellipses are tried for removal after a complete cover.
const MAX_PRUNE: usize = 64;

/// Something to cover: a sample point of a coarse uncovered cell, or a finest-resolution cell
/// that only an ellipse containing it whole can prove.
#[derive(Clone, Copy, Debug)]
enum Elem {
    Point([f64; 2]),
    Cell([f64; 2], [f64; 2]),
}

/// The elements of one round, sorted by their lower x coordinate.
struct Elements {
    key: Vec<f64>,
    elem: Vec<Elem>,
    weight: Vec<f64>,
}

impl Elements {
    /// Elements for the unproved cells `pending`.
    fn build(geom: &Geom, pending: &[Cell], settings: &CoverSettings) -> Self {
        let mut items: Vec<(f64, Elem, f64)> = Vec::new();
        for cell in pending {
            let (lo, hi) = (cell.lower, cell.upper);
            if at_resolution(cell, settings) {
                items.push((lo[0], Elem::Cell(lo, hi), cell.area()));
                continue;
            }
            let k = (ROOT_SAMPLES >> cell.depth.min(31)).max(4);
            let w = cell.area() / (k * k) as f64;
            for i in 0..k {
                let x = lo[0] + (i as f64 + 0.5) / k as f64 * (hi[0] - lo[0]);
                for j in 0..k {
                    let y = lo[1] + (j as f64 + 0.5) / k as f64 * (hi[1] - lo[1]);
                    if geom.contains([x, y]) {
                        items.push((x, Elem::Point([x, y]), w));
                    }
                }
            }
        }
        items.sort_by(|a, b| a.0.total_cmp(&b.0));
        Elements {
            key: items.iter().map(|t| t.0).collect(),
            elem: items.iter().map(|t| t.1).collect(),
            weight: items.iter().map(|t| t.2).collect(),
        }
    }

    /// The indices of the elements that `e` covers (among those not yet `covered`).
    fn covered_by<'a>(
        &'a self,
        e: &'a Prepared,
        covered: &'a [bool],
    ) -> impl Iterator<Item = usize> + 'a {
        let start = self.key.partition_point(|&k| k < e.lo[0]);
        let end = self.key.partition_point(|&k| k <= e.hi[0]);
        (start..end).filter(move |&i| {
            !covered[i]
                && match self.elem[i] {
                    Elem::Point(p) => e.lo[1] <= p[1] && p[1] <= e.hi[1] && e.contains(p),
                    Elem::Cell(lo, hi) => e.contains_cell(lo, hi),
                }
        })
    }

    /// The uncovered weight that `e` would cover.
    fn gain(&self, e: &Prepared, covered: &[bool]) -> f64 {
        self.covered_by(e, covered).map(|i| self.weight[i]).sum()
    }
}

/// A heap entry: larger gain first, then smaller index.
struct Entry {
    gain: f64,
    j: usize,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        self.gain
            .total_cmp(&other.gain)
            .then_with(|| other.j.cmp(&self.j))
    }
}

/// One lazy-greedy weighted set cover of `els` by the unchosen candidates.
fn round(
    prep: &[Prepared],
    considered: &[usize],
    is_chosen: &[bool],
    els: &Elements,
) -> Vec<usize> {
    use rayon::prelude::*;
    let mut covered = vec![false; els.elem.len()];
    // The first gains are the bulk of the work with many candidates: computed in parallel
    // (the values, and so the picks, are the same as sequentially).
    let mut heap: BinaryHeap<Entry> = considered
        .par_iter()
        .filter(|&&j| !is_chosen[j])
        .map(|&j| Entry {
            gain: els.gain(&prep[j], &covered),
            j,
        })
        .filter(|e| e.gain > 0.0)
        .collect::<Vec<_>>()
        .into();
    let mut uncovered = els.elem.len();
    let mut picks = Vec::new();
    while let Some(Entry { j, .. }) = heap.pop() {
        if uncovered == 0 {
            // Nothing left to gain: every remaining candidate would be popped for nothing.
            break;
        }
        // Gains only shrink as elements get covered: a stale gain is an upper bound.
        let gain = els.gain(&prep[j], &covered);
        if !(gain > 0.0) {
            continue;
        }
        if heap.peek().is_some_and(|next| next.gain > gain) {
            heap.push(Entry { gain, j });
            continue;
        }
        let newly: Vec<usize> = els.covered_by(&prep[j], &covered).collect();
        uncovered -= newly.len();
        for i in newly {
            covered[i] = true;
        }
        picks.push(j);
    }
    picks
}

/// Greedy set cover (DESIGN.md §2.2: "choose a minimal subset of trajectories whose ellipses
/// cover Init; greedy is fine").
///
/// Rounds: the still-unproved part of `D` (at first all of it) is turned into weighted elements —
/// a grid of sample points (200 × 200 on the whole bounding box, proportionally fewer on smaller
/// cells) for coarse unproved cells, and the cell itself for cells at the finest resolution
/// (only an ellipse containing such a cell whole can prove it); the candidates are picked
/// greedily by the uncovered weight they add (lazy greedy); then the chosen set is proved with
/// [`prove_cover`](crate::prove_cover)'s subdivision. Stops when the proof is complete or no
/// candidate adds anything. A complete selection is then pruned: chosen ellipses (latest first,
/// at most 64 tries) whose removal keeps the proof complete are dropped.
///
/// Returns the chosen indices in pick order and the proof of the chosen set, whose `Covered`
/// indices refer to positions in `chosen`. Errors as [`prove_cover`](crate::prove_cover) does,
/// naming an invalid candidate by its index in `candidates`.
pub fn greedy_cover(
    domain: &Domain,
    candidates: &[Ellipse],
    settings: &CoverSettings,
) -> Result<Selection, CoverageError> {
    let geom = Geom::new(domain)?;
    let prep = prepare_all(candidates)?;
    let root = geom.root();
    let considered: Vec<usize> = (0..prep.len())
        .filter(|&j| prep[j].may_meet(root.lower, root.upper))
        .collect();
    let subset =
        |chosen: &[usize]| -> Vec<Prepared> { chosen.iter().map(|&j| prep[j].clone()).collect() };
    let mut chosen: Vec<usize> = Vec::new();
    let mut is_chosen = vec![false; prep.len()];
    let mut pending = vec![root];
    let mut proof: Option<CoverProof> = None;
    for _ in 0..MAX_ROUNDS {
        let els = Elements::build(&geom, &pending, settings);
        let picks = round(&prep, &considered, &is_chosen, &els);
        if picks.is_empty() {
            break;
        }
        for j in picks {
            is_chosen[j] = true;
            chosen.push(j);
        }
        let p = prove_prepared(&geom, &subset(&chosen), settings)?;
        let complete = p.complete;
        pending = p.unproved().copied().collect();
        proof = Some(p);
        if complete {
            break;
        }
    }
    let mut proof = match proof {
        Some(p) => p,
        None => prove_prepared(&geom, &subset(&chosen), settings)?,
    };
    if proof.complete {
        let mut tried = 0;
        let mut k = chosen.len();
        while k > 0 && tried < MAX_PRUNE && chosen.len() > 1 {
            k -= 1;
            tried += 1;
            let mut without = chosen.clone();
            without.remove(k);
            // A smaller set may need more cells than the cap: then keep the ellipse.
            if let Ok(p) = prove_prepared(&geom, &subset(&without), settings) {
                if p.complete {
                    chosen = without;
                    proof = p;
                }
            }
        }
    }
    Ok(Selection {
        chosen,
        proof,
        candidates_considered: considered.len(),
    })
}
