//! Covers of a box Init in `p ≥ 3` dimensions by ellipsoids (DESIGN.md §2 "Init in p
//! dimensions", §2.2 "Covers in p dimensions").
//!
//! The box is split by halving one axis at a time ([`split`]: a cell at depth `t` along axis
//! `t mod p`, at the f64 midpoint both children share), so the leaves tile the box exactly and
//! the independent checker can rebuild the tree from the root. A cell is covered when its `2^p`
//! vertices lie in one ellipsoid, with the margins of the 2-D test (crate documentation).
//! [`greedy_boxes`] chooses a small set of candidates whose proof is complete and prunes it.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{CoverSettings, CoverageError, Verdict, ROUNDING_SLACK, VERTEX_MARGIN};

/// The most dimensions a box Init may have (`2^p` vertices per cell).
pub const MAX_DIM: usize = 6;

/// The finest cells halve every axis at most this many times (and at most
/// [`CoverSettings::max_depth`] times): `2^-6` of the box's side, so that a proof in 4
/// dimensions stays within a few hundred thousand cells.
pub const MAX_AXIS_DEPTH: u32 = 6;

/// A box `[lower, upper] ⊂ R^p` of Init offsets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxDomain {
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
}

/// A covered ellipsoid `{d : (d − center)ᵀ m (d − center) ≤ 1}`, `m` symmetric positive
/// definite `p × p` (DESIGN.md §2: `m = ΠᵀPΠ / r_0²`, `center = d_i`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ellipsoid {
    /// The centre (the trajectory's initial offset).
    pub center: Vec<f64>,
    /// The shape matrix, by rows.
    pub m: Vec<Vec<f64>>,
}

impl Ellipsoid {
    /// The ball of radius `radius` around `center` (`m = I / radius²`).
    pub fn ball(center: &[f64], radius: f64) -> Self {
        let p = center.len();
        Self {
            center: center.to_vec(),
            m: (0..p)
                .map(|i| {
                    (0..p)
                        .map(|j| if i == j { 1.0 / (radius * radius) } else { 0.0 })
                        .collect()
                })
                .collect(),
        }
    }
}

/// A cell of the subdivision of a [`BoxDomain`]: the closed box `[lower, upper]`, `depth`
/// halvings below the root.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxCell {
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
    /// How many halvings produced the cell.
    pub depth: u32,
}

impl BoxCell {
    /// The volume (f64).
    pub fn volume(&self) -> f64 {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(l, u)| u - l)
            .product()
    }

    /// The `2^p` vertices: bit `i` of the vertex number picks `upper[i]`.
    pub fn vertices(&self) -> impl Iterator<Item = Vec<f64>> + '_ {
        let p = self.lower.len();
        (0..1usize << p).map(move |v| {
            (0..p)
                .map(|i| {
                    if v >> i & 1 == 1 {
                        self.upper[i]
                    } else {
                        self.lower[i]
                    }
                })
                .collect()
        })
    }

    /// The centre.
    pub fn center(&self) -> Vec<f64> {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(l, u)| l + 0.5 * (u - l))
            .collect()
    }
}

/// The halving rule (DESIGN.md §2.2 "Covers in p dimensions"): the cell at depth `t` is split
/// along axis `t mod p` at `m = (lo + hi) / 2` (f64); `None` when `m` is not strictly between
/// the ends (the cell is as thin as f64 allows).
pub fn split(cell: &BoxCell) -> Option<(BoxCell, BoxCell)> {
    let p = cell.lower.len();
    let axis = cell.depth as usize % p;
    let (lo, hi) = (cell.lower[axis], cell.upper[axis]);
    let mid = 0.5 * (lo + hi);
    if !(lo < mid && mid < hi) {
        return None;
    }
    let mut a = cell.clone();
    let mut b = cell.clone();
    a.upper[axis] = mid;
    b.lower[axis] = mid;
    a.depth += 1;
    b.depth += 1;
    Some((a, b))
}

/// A cover proof of a [`BoxDomain`]: leaf cells tiling it, each with its verdict (`Covered`
/// indices refer to the ellipsoid slice proved; there is no `Outside` for a box).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxProof {
    /// The leaves in depth-first order, lower half first.
    pub cells: Vec<(BoxCell, Verdict)>,
    /// `1 − (volume of unproved cells) / volume(D)`, rounded down, in `[0, 1]`; exactly 1
    /// when complete.
    pub covered_fraction: f64,
    /// Whether no cell is unproved.
    pub complete: bool,
    /// Whether the cell cap stopped the subdivision (then cells that a finer split might have
    /// proved are left unproved).
    pub truncated: bool,
}

/// An ellipsoid checked and prepared: its matrix, and a box containing it.
#[derive(Clone, Debug)]
struct Prepared {
    c: Vec<f64>,
    m: Vec<Vec<f64>>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// The inverse's diagonal of a symmetric positive definite `m` (Cholesky), or why not.
fn inverse_diagonal(m: &[Vec<f64>]) -> Result<Vec<f64>, String> {
    let p = m.len();
    let mut l = vec![vec![0.0; p]; p];
    for i in 0..p {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            let a = 0.5 * (m[i][j] + m[j][i]);
            if i == j {
                let d = a - s;
                if !(d > 1e-12 * a.abs()) || !d.is_finite() {
                    return Err(format!("pivot {i} is {d:e}"));
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (a - s) / l[j][j];
            }
        }
    }
    // diag(M⁻¹)_i = ‖L⁻¹ e_i‖² … computed as column norms of L⁻ᵀ: solve L x = e_i.
    let mut diag = vec![0.0; p];
    for (i, di) in diag.iter_mut().enumerate() {
        // Row i of L⁻¹ ... use M⁻¹ = L⁻ᵀ L⁻¹, (M⁻¹)_ii = Σ_k (L⁻¹)_{ki}².
        let mut col = vec![0.0; p];
        col[i] = 1.0 / l[i][i];
        for r in i + 1..p {
            let s: f64 = (i..r).map(|k| l[r][k] * col[k]).sum();
            col[r] = -s / l[r][r];
        }
        *di = col.iter().map(|v| v * v).sum();
    }
    Ok(diag)
}

impl Prepared {
    fn new(index: usize, e: &Ellipsoid, p: usize) -> Result<Self, CoverageError> {
        if e.center.len() != p || e.m.len() != p || e.m.iter().any(|r| r.len() != p) {
            return Err(CoverageError::NotPositiveDefinite {
                index,
                reason: format!("not {p}-dimensional"),
            });
        }
        for (i, v) in e.center.iter().enumerate() {
            if !v.is_finite() {
                return Err(CoverageError::NonFinite {
                    index,
                    field: format!("center[{i}]"),
                    value: *v,
                });
            }
        }
        for (i, row) in e.m.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(CoverageError::NonFinite {
                        index,
                        field: format!("m[{i}][{j}]"),
                        value: *v,
                    });
                }
            }
        }
        for i in 0..p {
            for j in 0..i {
                let scale = (e.m[i][i].abs() * e.m[j][j].abs()).sqrt();
                if (e.m[i][j] - e.m[j][i]).abs() > 1e-9 * scale {
                    return Err(CoverageError::NotSymmetric {
                        index,
                        m01: e.m[j][i],
                        m10: e.m[i][j],
                    });
                }
            }
        }
        let diag = inverse_diagonal(&e.m)
            .map_err(|reason| CoverageError::NotPositiveDefinite { index, reason })?;
        // Half-widths sqrt((M⁻¹)_ii), widened by 1e-6: a cell outside this box has a vertex
        // outside the ellipsoid (the box is a filter only; the vertex test is the proof).
        let half: Vec<f64> = diag.iter().map(|d| d.sqrt() * (1.0 + 1e-6)).collect();
        Ok(Prepared {
            lo: e.center.iter().zip(&half).map(|(c, h)| c - h).collect(),
            hi: e.center.iter().zip(&half).map(|(c, h)| c + h).collect(),
            c: e.center.clone(),
            m: e.m.clone(),
        })
    }

    /// The vertex test with the soundness margin of the 2-D test: the f64 value of
    /// `(d − c)ᵀ M (d − c)` plus an allowance for rounding and asymmetry must be at most
    /// `1 − VERTEX_MARGIN`.
    fn contains(&self, d: &[f64]) -> bool {
        let p = self.c.len();
        let mut a = [0.0f64; MAX_DIM];
        for i in 0..p {
            a[i] = d[i] - self.c[i];
        }
        let (mut sum, mut abs, mut asym) = (0.0, 0.0, 0.0);
        for i in 0..p {
            let t = self.m[i][i] * (a[i] * a[i]);
            sum += t;
            abs += t.abs();
            for j in 0..i {
                let ab = a[i] * a[j];
                let t = (self.m[i][j] + self.m[j][i]) * ab;
                sum += t;
                abs += t.abs();
                asym += (self.m[i][j] - self.m[j][i]).abs() * ab.abs();
            }
        }
        sum + ROUNDING_SLACK * abs + 2.0 * asym <= 1.0 - VERTEX_MARGIN
    }

    /// [`Prepared::contains`] after the cheap test against the filter box.
    fn holds(&self, d: &[f64]) -> bool {
        (0..self.c.len()).all(|i| self.lo[i] <= d[i] && d[i] <= self.hi[i]) && self.contains(d)
    }

    /// Whether the cell lies in the filter box (necessary for being covered).
    fn may_cover(&self, cell: &BoxCell) -> bool {
        (0..self.c.len()).all(|i| self.lo[i] <= cell.lower[i] && cell.upper[i] <= self.hi[i])
    }

    /// Whether the filter box meets the cell (necessary for covering any part of it).
    fn meets(&self, cell: &BoxCell) -> bool {
        (0..self.c.len()).all(|i| self.lo[i] <= cell.upper[i] && cell.lower[i] <= self.hi[i])
    }

    fn covers(&self, cell: &BoxCell) -> bool {
        if !self.may_cover(cell) {
            return false;
        }
        let p = cell.lower.len();
        let mut v = [0.0f64; MAX_DIM];
        (0..1usize << p).all(|bits| {
            for (i, vi) in v.iter_mut().enumerate().take(p) {
                *vi = if bits >> i & 1 == 1 {
                    cell.upper[i]
                } else {
                    cell.lower[i]
                };
            }
            self.contains(&v[..p])
        })
    }
}

impl BoxDomain {
    /// The dimension `p`.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Checks the box: `1 ≤ p ≤ MAX_DIM`, finite, with width in every coordinate.
    pub fn validate(&self) -> Result<(), CoverageError> {
        let bad = |reason: String| Err(CoverageError::DegenerateDomain { reason });
        let p = self.lower.len();
        if p == 0 || p > MAX_DIM || self.upper.len() != p {
            return bad(format!(
                "a box of {} and {} bounds (1 to {MAX_DIM} dimensions)",
                self.lower.len(),
                self.upper.len()
            ));
        }
        for k in 0..p {
            let (l, u) = (self.lower[k], self.upper[k]);
            if !l.is_finite() || !u.is_finite() || !(l < u) || !(u - l).is_finite() {
                return bad(format!(
                    "box has no finite width in coordinate {k}: [{l}, {u}]"
                ));
            }
        }
        Ok(())
    }

    /// The root cell.
    pub fn root(&self) -> BoxCell {
        BoxCell {
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            depth: 0,
        }
    }

    /// The volume (f64).
    pub fn volume(&self) -> f64 {
        self.root().volume()
    }
}

fn prepare_all(domain: &BoxDomain, es: &[Ellipsoid]) -> Result<Vec<Prepared>, CoverageError> {
    domain.validate()?;
    es.iter()
        .enumerate()
        .map(|(i, e)| Prepared::new(i, e, domain.dim()))
        .collect()
}

/// Whether `cell` is at the finest resolution of `settings` (every axis halved
/// `min(max_depth, MAX_AXIS_DEPTH)` times).
fn finest(cell: &BoxCell, settings: &CoverSettings) -> bool {
    let per_axis = settings.max_depth.min(MAX_AXIS_DEPTH) as usize;
    cell.depth as usize >= per_axis * cell.lower.len()
}

/// The proof by `es`; with `quit_early`, it stops at the first unproved cell (then only
/// `complete = false` is meaningful: pruning asks no more).
fn prove_prepared(
    domain: &BoxDomain,
    es: &[Prepared],
    settings: &CoverSettings,
    quit_early: bool,
) -> BoxProof {
    let mut cells = Vec::new();
    let mut stack = vec![domain.root()];
    let mut truncated = false;
    while let Some(cell) = stack.pop() {
        if quit_early && cells.last().is_some_and(|(_, v)| *v == Verdict::Unproved) {
            return BoxProof {
                cells,
                covered_fraction: 0.0,
                complete: false,
                truncated,
            };
        }
        if let Some(j) = es.iter().position(|e| e.covers(&cell)) {
            cells.push((cell, Verdict::Covered(j)));
            continue;
        }
        let reachable = es.iter().any(|e| e.meets(&cell));
        let room = cells.len() + stack.len() + 2 <= settings.max_cells;
        truncated |= reachable && !room && !finest(&cell, settings);
        match split(&cell) {
            Some((a, b)) if reachable && room && !finest(&cell, settings) => {
                stack.push(b);
                stack.push(a);
            }
            _ => cells.push((cell, Verdict::Unproved)),
        }
    }
    let total = domain.volume();
    let unproved: f64 = cells
        .iter()
        .filter(|(_, v)| *v == Verdict::Unproved)
        .map(|(c, _)| c.volume())
        .sum();
    let complete = unproved == 0.0 && cells.iter().all(|(_, v)| *v != Verdict::Unproved);
    let covered_fraction = if complete {
        1.0
    } else {
        // Rounded down: a lower bound of the covered share.
        ((1.0 - unproved / total) * (1.0 - 1e-12)).clamp(0.0, 1.0)
    };
    BoxProof {
        cells,
        covered_fraction,
        complete,
        truncated,
    }
}

/// Proves `D ⊆ ∪ E_i` by the subdivision of DESIGN.md §2.2 "Covers in p dimensions"; the
/// first ellipsoid (in slice order) containing a cell's vertices is assigned to it. When the
/// cell cap stops the subdivision, the proof is redone with fewer halvings per axis
/// ([`prove_best`]).
pub fn prove_boxes(
    domain: &BoxDomain,
    ellipsoids: &[Ellipsoid],
    settings: &CoverSettings,
) -> Result<BoxProof, CoverageError> {
    let es = prepare_all(domain, ellipsoids)?;
    Ok(prove_best(domain, &es, settings))
}

/// The proof at the settings' depth, or, when the cell cap stops it (the subdivision is depth
/// first, so a truncated proof has explored one corner of `D` to the finest cells and left the
/// rest whole), the one with the largest covered share among the proofs with 1 to
/// `depth − 1` halvings per axis: a coarser subdivision spends the cells evenly (DESIGN.md
/// §2.2 "Covers in p dimensions", the cell budget).
fn prove_best(domain: &BoxDomain, es: &[Prepared], settings: &CoverSettings) -> BoxProof {
    let mut best = prove_prepared(domain, es, settings, false);
    let mut depth = settings.max_depth.min(MAX_AXIS_DEPTH);
    while best.truncated && depth > 1 {
        depth -= 1;
        let coarser = prove_prepared(
            domain,
            es,
            &CoverSettings {
                max_depth: depth,
                ..*settings
            },
            false,
        );
        let done = !coarser.truncated;
        if coarser.covered_fraction > best.covered_fraction || coarser.complete {
            best = coarser;
        }
        if done {
            break;
        }
    }
    best
}

/// The result of [`greedy_boxes`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxSelection {
    /// The chosen candidates (indices into the candidate slice), in pick order.
    pub chosen: Vec<usize>,
    /// The proof of the chosen ellipsoids; its `Covered` indices are positions in `chosen`.
    pub proof: BoxProof,
    /// How many candidates meet the box at all.
    pub candidates_considered: usize,
}

/// Something to cover in a greedy round: a sample point of a coarse unproved cell, or a finest
/// cell that only an ellipsoid containing it whole proves.
enum Elem {
    Point(Vec<f64>),
    Cell(BoxCell),
}

/// Sample points of `cell`: its centre, and for a coarse cell (some axis halved fewer than
/// twice) a grid of `3^p` interior points.
fn samples(cell: &BoxCell) -> Vec<Vec<f64>> {
    let p = cell.lower.len();
    let mut out = vec![cell.center()];
    if cell.depth as usize >= 2 * p {
        return out;
    }
    out.extend(interior_grid(cell));
    out
}

/// The `3^p` interior points `lower + (t + ½)/3 · (upper − lower)`, `t ∈ {0, 1, 2}^p`, of
/// `cell` (the greedy choice's sample points, and the candidates of a suggested start).
pub(crate) fn interior_grid(cell: &BoxCell) -> impl Iterator<Item = Vec<f64>> + '_ {
    let p = cell.lower.len();
    (0..3usize.pow(p as u32)).map(move |k| {
        let mut idx = k;
        (0..p)
            .map(|i| {
                let t = (idx % 3) as f64;
                idx /= 3;
                cell.lower[i] + (t + 0.5) / 3.0 * (cell.upper[i] - cell.lower[i])
            })
            .collect()
    })
}

fn elements(proof: &BoxProof, settings: &CoverSettings) -> Vec<(Elem, f64)> {
    let mut out = Vec::new();
    for (cell, v) in &proof.cells {
        if *v != Verdict::Unproved {
            continue;
        }
        if finest(cell, settings) {
            out.push((Elem::Cell(cell.clone()), cell.volume()));
            continue;
        }
        let pts = samples(cell);
        let w = cell.volume() / pts.len() as f64;
        out.extend(pts.into_iter().map(|p| (Elem::Point(p), w)));
    }
    out
}

/// At most this many pick-and-prove rounds.
const MAX_ROUNDS: usize = 64;
/// At most this many chosen ellipsoids are tried for removal after a complete cover.
const MAX_PRUNE: usize = 64;

/// Chooses a small subset of `candidates` whose ellipsoids cover `domain` (DESIGN.md §2.2):
/// greedily by the uncovered weight each adds, proved after every round, then pruned latest
/// first. When no candidate adds anything the cover stays incomplete (the proof says where).
pub fn greedy_boxes(
    domain: &BoxDomain,
    candidates: &[Ellipsoid],
    settings: &CoverSettings,
) -> Result<BoxSelection, CoverageError> {
    let prepared = prepare_all(domain, candidates)?;
    let root = domain.root();
    let considered = prepared.iter().filter(|e| e.meets(&root)).count();
    let mut chosen: Vec<usize> = Vec::new();
    let subset = |chosen: &[usize]| -> Vec<Prepared> {
        chosen.iter().map(|&j| prepared[j].clone()).collect()
    };
    // Rounds prove at a growing depth (2, 3, … halvings per axis, up to the settings'): a
    // coarse proof says where to look at a fraction of the cost, and a complete coarse proof
    // is a complete proof (its covered cells are proved whatever the depth).
    let full = settings.max_depth.min(MAX_AXIS_DEPTH);
    let at = |depth: u32| CoverSettings {
        max_depth: depth,
        ..*settings
    };
    let mut depth = full.min(2);
    let mut proof = prove_prepared(domain, &[], &at(depth), false);
    for _ in 0..MAX_ROUNDS {
        if proof.complete {
            break;
        }
        let elems = elements(&proof, settings);
        let mut covered = vec![false; elems.len()];
        let mut added = false;
        loop {
            let gains: Vec<f64> = prepared
                .par_iter()
                .enumerate()
                .map(|(j, e)| {
                    if chosen.contains(&j) {
                        return 0.0;
                    }
                    elems
                        .iter()
                        .zip(&covered)
                        .filter(|(_, c)| !**c)
                        .filter(|((el, _), _)| match el {
                            Elem::Point(p) => e.holds(p),
                            Elem::Cell(c) => e.covers(c),
                        })
                        .map(|((_, w), _)| *w)
                        .sum()
                })
                .collect();
            let best =
                gains
                    .iter()
                    .enumerate()
                    .fold(None::<(usize, f64)>, |acc, (j, &g)| match acc {
                        Some((_, bg)) if bg >= g => acc,
                        _ if g > 0.0 => Some((j, g)),
                        _ => acc,
                    });
            let Some((j, _)) = best else { break };
            chosen.push(j);
            added = true;
            for (k, (el, _)) in elems.iter().enumerate() {
                if !covered[k] {
                    covered[k] = match el {
                        Elem::Point(p) => prepared[j].holds(p),
                        Elem::Cell(c) => prepared[j].covers(c),
                    };
                }
            }
            if covered.iter().all(|c| *c) {
                break;
            }
        }
        if !added && depth >= full {
            break;
        }
        depth = (depth + 1).min(full);
        proof = prove_best(domain, &subset(&chosen), &at(depth));
    }
    if proof.complete {
        // Prune: drop chosen ellipsoids, latest first, whose removal keeps the proof complete.
        let mut k = chosen.len();
        let mut tried = 0;
        while k > 0 && tried < MAX_PRUNE && chosen.len() > 1 {
            k -= 1;
            tried += 1;
            let mut fewer = chosen.clone();
            fewer.remove(k);
            // Stopped at the first unproved cell, or complete (then the whole proof).
            let p = prove_prepared(domain, &subset(&fewer), settings, true);
            if p.complete {
                chosen = fewer;
                proof = p;
            }
        }
    }
    Ok(BoxSelection {
        chosen,
        proof,
        candidates_considered: considered,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn ball(c: &[f64], r: f64) -> Ellipsoid {
        Ellipsoid::ball(c, r)
    }

    /// The unit box `[0, 1]^p`.
    pub(crate) fn unit(p: usize) -> BoxDomain {
        BoxDomain {
            lower: vec![0.0; p],
            upper: vec![1.0; p],
        }
    }

    #[test]
    fn a_ball_around_the_box_covers_it_in_one_cell() {
        let d = unit(4);
        let proof = prove_boxes(&d, &[ball(&[0.5; 4], 1.01)], &CoverSettings::default()).unwrap();
        assert!(proof.complete);
        assert_eq!(proof.cells.len(), 1);
        assert_eq!(proof.covered_fraction, 1.0);
    }

    #[test]
    fn the_halving_rule_cycles_the_axes_and_tiles_exactly() {
        let mut cell = unit(3).root();
        for t in 0..6 {
            let (a, b) = split(&cell).unwrap();
            let axis = t % 3;
            assert_eq!(a.upper[axis], b.lower[axis]);
            assert_eq!(a.volume() + b.volume(), cell.volume());
            cell = b;
        }
        assert_eq!(cell.lower, vec![0.75; 3]);
        let thin = BoxCell {
            lower: vec![1.0, 0.0, 0.0],
            upper: vec![1.0f64.next_up(), 1.0, 1.0],
            depth: 0,
        };
        assert!(split(&thin).is_none());
    }

    #[test]
    fn balls_at_the_corners_need_subdivision_and_leave_no_gap() {
        // 8 balls of radius 0.9 centred at the corners of the unit cube cover it.
        let d = unit(3);
        let es: Vec<Ellipsoid> = (0..8)
            .map(|v| {
                let c: Vec<f64> = (0..3).map(|i| f64::from((v >> i) & 1)).collect();
                ball(&c, 0.9)
            })
            .collect();
        let proof = prove_boxes(&d, &es, &CoverSettings::default()).unwrap();
        assert!(proof.complete, "{}", proof.covered_fraction);
        assert!(proof.cells.len() >= 8);
        let vol: f64 = proof.cells.iter().map(|(c, _)| c.volume()).sum();
        assert!((vol - 1.0).abs() < 1e-12);
        for (cell, v) in &proof.cells {
            let Verdict::Covered(j) = v else { panic!() };
            for x in cell.vertices() {
                let r2: f64 = x
                    .iter()
                    .zip(&es[*j].center)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum();
                assert!(r2 < 0.81);
            }
        }
    }

    #[test]
    fn too_few_balls_leave_an_honest_unproved_part() {
        let d = unit(3);
        let proof = prove_boxes(&d, &[ball(&[0.0; 3], 0.9)], &CoverSettings::default()).unwrap();
        assert!(!proof.complete);
        assert!(proof.covered_fraction > 0.0 && proof.covered_fraction < 0.4);
    }

    #[test]
    fn greedy_picks_a_small_cover_and_prunes_it() {
        let d = unit(3);
        let mut cands: Vec<Ellipsoid> = (0..8)
            .map(|v| {
                let c: Vec<f64> = (0..3).map(|i| f64::from((v >> i) & 1)).collect();
                ball(&c, 0.9)
            })
            .collect();
        // A big one that alone covers: greedy takes it first, pruning keeps it alone.
        cands.push(ball(&[0.5; 3], 0.9));
        let sel = greedy_boxes(&d, &cands, &CoverSettings::default()).unwrap();
        assert!(sel.proof.complete);
        assert_eq!(sel.chosen, vec![8]);
        // Without it, the corners are needed.
        let sel = greedy_boxes(&d, &cands[..8], &CoverSettings::default()).unwrap();
        assert!(sel.proof.complete);
        assert!(
            sel.chosen.len() >= 2 && sel.chosen.len() <= 8,
            "{:?}",
            sel.chosen
        );
        // Nothing reaches: incomplete, nothing chosen.
        let far = [ball(&[5.0; 3], 0.5)];
        let sel = greedy_boxes(&d, &far, &CoverSettings::default()).unwrap();
        assert!(!sel.proof.complete && sel.chosen.is_empty());
        assert_eq!(sel.candidates_considered, 0);
    }

    #[test]
    fn bad_ellipsoids_and_boxes_are_refused() {
        let d = unit(3);
        let mut e = ball(&[0.5; 3], 1.0);
        e.m[1][1] = -1.0;
        assert!(matches!(
            prove_boxes(&d, &[e], &CoverSettings::default()),
            Err(CoverageError::NotPositiveDefinite { .. })
        ));
        let mut e = ball(&[0.5; 3], 1.0);
        e.center[2] = f64::NAN;
        assert!(matches!(
            prove_boxes(&d, &[e], &CoverSettings::default()),
            Err(CoverageError::NonFinite { .. })
        ));
        let flat = BoxDomain {
            lower: vec![0.0, 0.0, 1.0],
            upper: vec![1.0, 1.0, 1.0],
        };
        assert!(prove_boxes(&flat, &[], &CoverSettings::default()).is_err());
        assert!(prove_boxes(&unit(2), &[ball(&[0.5; 3], 1.0)], &CoverSettings::default()).is_err());
    }

    #[test]
    fn the_cell_cap_truncates_soundly() {
        let d = unit(4);
        let es = [ball(&[0.0; 4], 1.2)];
        let settings = CoverSettings {
            max_depth: 12,
            max_cells: 300,
        };
        let prepared = prepare_all(&d, &es).unwrap();
        let deep = prove_prepared(&d, &prepared, &settings, false);
        assert!(deep.truncated && !deep.complete);
        assert!(deep.cells.len() <= 302);
        // The proof given is the coarser one that spends the cells evenly, and proves more.
        let proof = prove_boxes(&d, &es, &settings).unwrap();
        assert!(!proof.complete && proof.cells.len() <= 302);
        assert!(
            proof.covered_fraction > deep.covered_fraction + 0.1,
            "{} vs {}",
            proof.covered_fraction,
            deep.covered_fraction
        );
        for p in [&deep, &proof] {
            let vol: f64 = p.cells.iter().map(|(c, _)| c.volume()).sum();
            assert!((vol - 1.0).abs() < 1e-12);
            // Every covered cell is covered.
            for (c, v) in &p.cells {
                if let Verdict::Covered(j) = v {
                    assert!(prepared[*j].covers(c));
                }
            }
        }
    }
}
