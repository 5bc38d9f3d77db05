//! The cover proof by adaptive subdivision (DESIGN.md §2.2).

use crate::{
    accept, quad_form, Cell, CoverProof, CoverSettings, CoverageError, Domain, Ellipse, Verdict,
    OUTSIDE_MARGIN,
};

/// An ellipse checked and prepared for fast vertex tests: the quadratic form's coefficients and a
/// conservative axis-aligned bounding box (half-widths `sqrt((M⁻¹)_ii)`, rounded outwards).
#[derive(Clone, Debug)]
pub(crate) struct Prepared {
    /// The centre.
    pub c: [f64; 2],
    /// `M`.
    pub m: [[f64; 2]; 2],
    /// `M[0][0]`.
    pub m00: f64,
    /// `M[0][1] + M[1][0]`.
    pub moff: f64,
    /// `M[1][1]`.
    pub m11: f64,
    /// Lower corner of a box containing the ellipse.
    pub lo: [f64; 2],
    /// Upper corner of a box containing the ellipse.
    pub hi: [f64; 2],
}

impl Prepared {
    /// Checks `e` (finite, symmetric, positive definite) and prepares it.
    pub fn new(index: usize, e: &Ellipse) -> Result<Self, CoverageError> {
        let fields = [
            ("center[0]", e.center[0]),
            ("center[1]", e.center[1]),
            ("m[0][0]", e.m[0][0]),
            ("m[0][1]", e.m[0][1]),
            ("m[1][0]", e.m[1][0]),
            ("m[1][1]", e.m[1][1]),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                return Err(CoverageError::NonFinite {
                    index,
                    field: field.into(),
                    value,
                });
            }
        }
        let [[m00, m01], [m10, m11]] = e.m;
        let npd = |reason: String| Err(CoverageError::NotPositiveDefinite { index, reason });
        if !(m00 > 0.0) {
            return npd(format!("M[0][0] = {m00} ≤ 0"));
        }
        if !(m11 > 0.0) {
            return npd(format!("M[1][1] = {m11} ≤ 0"));
        }
        let scale = (m00 * m11).sqrt();
        if !scale.is_finite() || !(scale > 0.0) {
            return npd(format!("M's diagonal ({m00}, {m11}) is out of f64 range"));
        }
        if (m01 - m10).abs() > 1e-9 * scale {
            return Err(CoverageError::NotSymmetric { index, m01, m10 });
        }
        let s = 0.5 * (m01 + m10);
        let prod = m00 * m11;
        let det = prod - s * s;
        // The f64 determinant is within ~1e-15·M00·M11 of the exact one: demand more.
        if !(det > 1e-14 * prod) {
            return npd(format!(
                "det M = {det} ≤ 1e-14 · M[0][0]·M[1][1] = {} (M = {:?})",
                1e-14 * prod,
                e.m
            ));
        }
        let pad = 1.0 + 1e-6;
        let hx = (m11 / det).sqrt() * pad;
        let hy = (m00 / det).sqrt() * pad;
        let lo = [
            (e.center[0] - hx).next_down(),
            (e.center[1] - hy).next_down(),
        ];
        let hi = [(e.center[0] + hx).next_up(), (e.center[1] + hy).next_up()];
        if !lo.iter().chain(hi.iter()).all(|x| x.is_finite()) {
            return npd(format!(
                "its bounding box is out of f64 range (half-widths {hx}, {hy})"
            ));
        }
        Ok(Prepared {
            c: e.center,
            m: e.m,
            m00,
            moff: m01 + m10,
            m11,
            lo,
            hi,
        })
    }

    /// The margin vertex test (see the crate documentation).
    #[inline]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let (q, allowance) = quad_form(self.c, &self.m, p);
        accept(q, allowance)
    }

    /// The f64 value of the quadratic form at `p`.
    #[inline]
    pub fn value(&self, p: [f64; 2]) -> f64 {
        quad_form(self.c, &self.m, p).0
    }

    /// Whether the bounding box meets the closed cell `[lo, hi]`.
    #[inline]
    pub fn meets(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        self.lo[0] <= hi[0] && lo[0] <= self.hi[0] && self.lo[1] <= hi[1] && lo[1] <= self.hi[1]
    }

    /// The minimum of the quadratic form over the cell `[lo, hi]` (f64): 0 when the centre is in
    /// the cell, else the least of the 4 edges' minima (each a clamped 1-D stationary point).
    pub fn min_value(&self, lo: [f64; 2], hi: [f64; 2]) -> f64 {
        let c = self.c;
        if lo[0] <= c[0] && c[0] <= hi[0] && lo[1] <= c[1] && c[1] <= hi[1] {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for x in [lo[0], hi[0]] {
            let y = (c[1] - self.moff * (x - c[0]) / (2.0 * self.m11)).clamp(lo[1], hi[1]);
            best = best.min(self.value([x, y]));
        }
        for y in [lo[1], hi[1]] {
            let x = (c[0] - self.moff * (y - c[1]) / (2.0 * self.m00)).clamp(lo[0], hi[0]);
            best = best.min(self.value([x, y]));
        }
        best
    }

    /// Whether the ellipse may meet the cell: its bounding box does and the form's minimum over
    /// the cell is not clearly above 1. Only a filter: it decides which ellipses are tried, never
    /// a verdict, so its rounding cannot make a proof unsound.
    #[inline]
    pub fn may_meet(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        self.meets(lo, hi) && !(self.min_value(lo, hi) > 1.0 + 1e-6)
    }

    /// Whether the bounding box contains the cell `[lo, hi]`.
    #[inline]
    pub fn box_contains(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        self.lo[0] <= lo[0] && hi[0] <= self.hi[0] && self.lo[1] <= lo[1] && hi[1] <= self.hi[1]
    }

    /// How many of the cell's 4 vertices pass the margin test (all 4: the cell is covered).
    #[inline]
    pub fn vertices_inside(&self, lo: [f64; 2], hi: [f64; 2]) -> u8 {
        if !self.meets(lo, hi) {
            return 0;
        }
        let v = [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [lo[0], hi[1]],
            [hi[0], hi[1]],
        ];
        v.iter().filter(|&&p| self.contains(p)).count() as u8
    }

    /// Whether the cell's 4 vertices pass the margin test.
    #[inline]
    pub fn contains_cell(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        self.box_contains(lo, hi)
            && self.contains([lo[0], lo[1]])
            && self.contains([hi[0], hi[1]])
            && self.contains([hi[0], lo[1]])
            && self.contains([lo[0], hi[1]])
    }
}

/// Checks and prepares every ellipse.
pub(crate) fn prepare_all(ellipses: &[Ellipse]) -> Result<Vec<Prepared>, CoverageError> {
    ellipses
        .iter()
        .enumerate()
        .map(|(i, e)| Prepared::new(i, e))
        .collect()
}

/// The domain, checked, with its bounding box and the margin tests.
#[derive(Clone, Debug)]
pub(crate) struct Geom {
    /// The domain.
    pub domain: Domain,
    /// The bounding box's lower corner.
    pub lo: [f64; 2],
    /// The bounding box's upper corner.
    pub hi: [f64; 2],
    /// For a disk: its centre and f64 squared radius.
    pub disk: Option<([f64; 2], f64)>,
    /// The area of the domain.
    pub area: f64,
}

impl Geom {
    /// Checks the domain.
    pub fn new(domain: &Domain) -> Result<Self, CoverageError> {
        domain.validate()?;
        let [lo, hi] = domain.bounding_box();
        let disk = match domain {
            Domain::Box { .. } => None,
            Domain::Disk { center, radius } => Some((*center, radius * radius)),
        };
        Ok(Geom {
            domain: domain.clone(),
            lo,
            hi,
            disk,
            area: domain.area(),
        })
    }

    /// The root cell (the bounding box).
    pub fn root(&self) -> Cell {
        Cell {
            lower: self.lo,
            upper: self.hi,
            depth: 0,
        }
    }

    /// Whether the closed cell certainly does not meet the closed disk domain, with
    /// [`OUTSIDE_MARGIN`]: `dist²(centre, cell) > r² (1 + OUTSIDE_MARGIN)` in f64.
    pub fn outside(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        let Some((c, r2)) = self.disk else {
            return false;
        };
        let dx = c[0] - c[0].clamp(lo[0], hi[0]);
        let dy = c[1] - c[1].clamp(lo[1], hi[1]);
        dx * dx + dy * dy > r2 * (1.0 + OUTSIDE_MARGIN)
    }

    /// Whether the cell lies inside the domain (f64, no margin: only a heuristic).
    pub fn cell_inside(&self, lo: [f64; 2], hi: [f64; 2]) -> bool {
        let Some((c, r2)) = self.disk else {
            return true;
        };
        let dx = (c[0] - lo[0]).abs().max((hi[0] - c[0]).abs());
        let dy = (c[1] - lo[1]).abs().max((hi[1] - c[1]).abs());
        dx * dx + dy * dy <= r2
    }

    /// Whether the point is in the domain (f64, no margin).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        self.domain.contains(p)
    }
}

/// The point where the cell `[lo, hi]` is halved, `lo + (hi − lo)/2` per coordinate, shared
/// bit-identically by the children; `None` when f64 cannot split it strictly.
pub(crate) fn split_point(lo: [f64; 2], hi: [f64; 2]) -> Option<[f64; 2]> {
    let mx = lo[0] + 0.5 * (hi[0] - lo[0]);
    let my = lo[1] + 0.5 * (hi[1] - lo[1]);
    (lo[0] < mx && mx < hi[0] && lo[1] < my && my < hi[1]).then_some([mx, my])
}

/// Whether an unproved leaf is at the finest resolution (no subdivision could prove it except by
/// one ellipse containing it whole).
pub(crate) fn at_resolution(cell: &Cell, settings: &CoverSettings) -> bool {
    cell.depth >= settings.max_depth || split_point(cell.lower, cell.upper).is_none()
}

/// Proves that the ellipses cover `domain` by adaptive subdivision (DESIGN.md §2.2).
///
/// Starts from the bounding box of `D` and splits cells into 4 quadrants at shared f64 midpoints.
/// A cell is `Covered(i)` when its 4 vertices pass the margin test of ellipse `i` (the ellipse
/// that covered most of the parent's vertices is tried first, then every ellipse whose bounding
/// box contains the cell), `Outside` when it certainly misses a disk domain, and `Unproved` when
/// it reaches `settings.max_depth`, cannot be split in f64, or no ellipse reaches it (then it is
/// certainly not covered; for a disk domain such a cell is still split while it
/// crosses the disk's boundary, to bound the uncovered area tightly).
///
/// The leaves tile the bounding box exactly. Errors on a degenerate domain, an invalid ellipse
/// (naming it), or when more than `settings.max_cells` leaves would be needed.
pub fn prove_cover(
    domain: &Domain,
    ellipses: &[Ellipse],
    settings: &CoverSettings,
) -> Result<CoverProof, CoverageError> {
    let geom = Geom::new(domain)?;
    let prepared = prepare_all(ellipses)?;
    prove_prepared(&geom, &prepared, settings)
}

/// A pending cell of the subdivision.
struct Work {
    cell: Cell,
    /// Ellipses that may meet the cell ([`Prepared::may_meet`]).
    cands: Vec<u32>,
    /// The ellipse to try first.
    hint: Option<u32>,
}

/// [`prove_cover`] on checked input.
pub(crate) fn prove_prepared(
    geom: &Geom,
    ellipses: &[Prepared],
    settings: &CoverSettings,
) -> Result<CoverProof, CoverageError> {
    let root = geom.root();
    let cands: Vec<u32> = (0..ellipses.len() as u32)
        .filter(|&j| ellipses[j as usize].may_meet(root.lower, root.upper))
        .collect();
    let mut stack = vec![Work {
        cell: root,
        cands,
        hint: None,
    }];
    let mut cells: Vec<(Cell, Verdict)> = Vec::new();
    let leaf = |cells: &mut Vec<(Cell, Verdict)>, cell: Cell, v: Verdict| {
        if cells.len() >= settings.max_cells {
            return Err(CoverageError::CellCapExceeded {
                cap: settings.max_cells,
            });
        }
        cells.push((cell, v));
        Ok(())
    };
    while let Some(Work { cell, cands, hint }) = stack.pop() {
        let (lo, hi) = (cell.lower, cell.upper);
        if geom.outside(lo, hi) {
            leaf(&mut cells, cell, Verdict::Outside)?;
            continue;
        }
        if let Some(h) = hint {
            if ellipses[h as usize].contains_cell(lo, hi) {
                leaf(&mut cells, cell, Verdict::Covered(h as usize))?;
                continue;
            }
        }
        let mut best: Option<(u8, u32)> = None;
        let mut covered = None;
        for &j in &cands {
            let e = &ellipses[j as usize];
            let n = e.vertices_inside(lo, hi);
            if n == 4 && e.box_contains(lo, hi) {
                covered = Some(j);
                break;
            }
            if n > 0 && best.is_none_or(|(bn, _)| n > bn) {
                best = Some((n, j));
            }
        }
        if let Some(j) = covered {
            leaf(&mut cells, cell, Verdict::Covered(j as usize))?;
            continue;
        }
        let keep_splitting = !cands.is_empty() || !geom.cell_inside(lo, hi);
        let mid = split_point(lo, hi);
        let (Some(mid), true, true) = (mid, keep_splitting, cell.depth < settings.max_depth) else {
            leaf(&mut cells, cell, Verdict::Unproved)?;
            continue;
        };
        let hint = best.map(|(_, j)| j).or(hint);
        let depth = cell.depth + 1;
        // Children SW, SE, NW, NE; pushed in reverse so that they are proved in that order.
        let children = [
            ([lo[0], lo[1]], [mid[0], mid[1]]),
            ([mid[0], lo[1]], [hi[0], mid[1]]),
            ([lo[0], mid[1]], [mid[0], hi[1]]),
            ([mid[0], mid[1]], [hi[0], hi[1]]),
        ];
        for &(clo, chi) in children.iter().rev() {
            let sub: Vec<u32> = cands
                .iter()
                .copied()
                .filter(|&j| ellipses[j as usize].may_meet(clo, chi))
                .collect();
            let hint = hint.filter(|h| sub.contains(h));
            stack.push(Work {
                cell: Cell {
                    lower: clo,
                    upper: chi,
                    depth,
                },
                cands: sub,
                hint,
            });
        }
    }
    Ok(finish(geom, cells))
}

/// Assembles the proof and its certified lower bound on the covered fraction.
pub(crate) fn finish(geom: &Geom, cells: Vec<(Cell, Verdict)>) -> CoverProof {
    let mut unproved_area = 0.0;
    let mut n_unproved = 0usize;
    for (c, v) in &cells {
        if *v == Verdict::Unproved {
            unproved_area += c.area();
            n_unproved += 1;
        }
    }
    let complete = n_unproved == 0;
    let covered_fraction = if complete {
        1.0
    } else {
        // Round the uncovered area up and D's area down (each f64 product or sum errs by at
        // most 2⁻⁵³ relative), so that the fraction is a lower bound.
        let n = n_unproved as f64;
        let upper = unproved_area * (1.0 + 2.3e-16 * (2.0 * n + 8.0));
        let lower = geom.area * (1.0 - 1e-15);
        let f = 1.0 - upper / lower - 1e-15;
        if f.is_nan() {
            0.0
        } else {
            f.clamp(0.0, 1.0)
        }
    };
    CoverProof {
        cells,
        covered_fraction,
        unproved_area,
        complete,
    }
}
