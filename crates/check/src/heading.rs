//! An Init over a heading (DESIGN.md §2 "Init over a heading", §2.2 "Heading slabs", §4 "The
//! cover, exactly"): the car with `init.vary = [0, 1, 2]` (`X`, `Y`, `θ`) over a 3-D box `D`,
//! the speed `v = base_state[3]` fixed. The start error of trajectory `i` at `d = (X, Y, θ)`
//! is `e(0) = (p, w)`, `p = (X, Y) − q*_0[0..2]`, `w = v (cos θ, sin θ) − q*_0[2..4]`: not
//! linear in `θ`, so the cells are `[X, Y, θ]` boxes whose distinct heading intervals (the
//! slabs) tile the heading range, each slab's cells tile the XY box of `D`, and a covered cell
//! states `ρ`, verified exactly: `wᵀ P_vv w ≤ ρ²` at the four vertices of the interval box `W`
//! of `w` over the cell's heading interval (a convex function's maximum over a box is at a
//! vertex), and `pᵀ P_xy p ≤ (r0 − ρ)²` at the cell's four XY vertices. Then
//! `‖(p, w)‖_P ≤ ‖(p, 0)‖_P + ‖(0, w)‖_P ≤ r0` on the whole cell.

use crate::cover::{self, Form, Tiling};
use crate::exact::D;
use crate::format::{Cell, Cert, Domain};
use crate::interval::{sin_cos, I, MAX_ANGLE};
use crate::plant::Core;
use std::collections::HashMap;
use std::f64::consts::PI;

type R<T> = Result<T, String>;

/// Largest number of heading slabs: eight times the synthesis' finest split (2⁻⁷ of the
/// range, DESIGN.md §2.2).
pub const MAX_SLABS: usize = 1024;

/// The `init.vary` of an Init over a heading: `X`, `Y`, `θ`, in this order.
pub const VARY: [usize; 3] = [0, 1, 2];

/// Whether the scenario's Init varies the car's heading.
pub fn is_heading(core: &Core, vary: &[usize]) -> bool {
    core.kind == "car" && vary == VARY
}

/// The domain of an Init over a heading: a 3-D box with `lower < upper`, its heading range
/// `[θ_lo, θ_hi]` narrower than π and inside the interval `sin`/`cos`' `|θ| ≤ 4`.
pub fn check_domain(dom: &Domain) -> R<()> {
    let Domain::Box { lower, upper } = dom else {
        return Err(
            "Init over a heading (the car's init.vary [0, 1, 2]: X, Y, theta): the domain must be a 3-dimensional box, not a disk".into(),
        );
    };
    if lower.len() != 3 || upper.len() != 3 {
        return Err(format!(
            "Init over a heading (the car's init.vary [0, 1, 2]: X, Y, theta): the domain box has {} lower and {} upper entries, need 3 each",
            lower.len(),
            upper.len()
        ));
    }
    if let Some(i) = (0..3).find(|&i| !(lower[i] < upper[i])) {
        return Err(format!(
            "Init domain: lower[{i}] = {} must be below upper[{i}] = {}",
            lower[i], upper[i]
        ));
    }
    let (lo, hi) = (lower[2], upper[2]);
    if D::of(PI).le(&D::of(hi).sub(&D::of(lo))) {
        return Err(format!(
            "Init over a heading: the θ range [{lo}, {hi}] is π or wider (refused)"
        ));
    }
    if !(-MAX_ANGLE <= lo && hi <= MAX_ANGLE) {
        return Err(format!(
            "Init over a heading: the θ range [{lo}, {hi}] leaves |θ| ≤ {MAX_ANGLE} (interval sin/cos)"
        ));
    }
    Ok(())
}

/// One heading slab: its interval, the enclosures of `v cos θ` and `v sin θ` over it, and
/// its cells.
struct Slab {
    lo: f64,
    hi: f64,
    vc: I,
    vs: I,
    cells: Vec<usize>,
}

/// Checks the cover proof of an Init over a heading.
pub fn check_coverage(c: &Cert, ids: &HashMap<u64, usize>) -> R<()> {
    cover::check_header(c)?;
    let cells = &c.coverage.cells;
    cover::check_dims(cells, 3, true)?;
    let Domain::Box { lower, upper } = &c.scenario.init.domain else {
        return Err("Init over a heading: the domain must be a box".into());
    };
    let v = c.scenario.init.base_state[3];
    let slabs = slabs(cells, [lower[2], upper[2]], v)?;
    let (blo, bhi) = ([lower[0], lower[1]], [upper[0], upper[1]]);
    for s in &slabs {
        let what = format!("the XY box of D in the heading slab [{}, {}]", s.lo, s.hi);
        let mut tiling = Tiling::new(cells, blo, bhi, what);
        // The peak of wᵀ P_vv w over W, per trajectory: the same for every cell of the slab.
        let mut peaks: HashMap<u64, (D, [f64; 2])> = HashMap::new();
        for &n in &s.cells {
            tiling.add(n)?;
            let cell = &cells[n];
            match (cell.verdict.as_str(), cell.trajectory) {
                ("covered", Some(id)) => {
                    let t = cover::trajectory(c, ids, n, id)?;
                    let peak = match peaks.get(&id) {
                        Some(p) => p,
                        None => {
                            let p = w_peak(s.vc, s.vs, &t.p, &t.q[0])
                                .map_err(|e| format!("coverage: cell {n}, trajectory {id}: {e}"))?;
                            peaks.entry(id).or_insert(p)
                        }
                    };
                    check_cell(n, cell, s, id, t.r0, &t.p, &t.q[0], peak)?;
                }
                ("outside", None) => {
                    return Err(format!(
                        "coverage: cell {n} \"outside\" but D is a box (an Init over a heading)"
                    ))
                }
                (v, t) => return Err(cover::bad_verdict(n, v, t)),
            }
        }
        tiling.finish()?;
    }
    Ok(())
}

/// The distinct heading intervals of the cells, which must tile `[θ_lo, θ_hi] = th` exactly
/// (sorted by their lower end: the first starts at `θ_lo`, each next one where the previous
/// ends, the last ends at `θ_hi`; so two different intervals never overlap), with their
/// cells and the enclosures of `v (cos θ, sin θ)` over each.
fn slabs(cells: &[Cell], th: [f64; 2], v: f64) -> R<Vec<Slab>> {
    // `+ 0.0` makes −0 and +0 one key.
    let mut by: Vec<(f64, f64, usize)> = cells
        .iter()
        .enumerate()
        .map(|(n, c)| (c.lower[2] + 0.0, c.upper[2] + 0.0, n))
        .collect();
    by.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut out: Vec<Slab> = Vec::new();
    for (lo, hi, n) in by {
        match out.last_mut() {
            Some(s) if s.lo == lo && s.hi == hi => s.cells.push(n),
            _ => {
                if out.len() == MAX_SLABS {
                    return Err(format!(
                        "coverage: more than {MAX_SLABS} distinct heading intervals (slabs)"
                    ));
                }
                out.push(Slab {
                    lo,
                    hi,
                    vc: I::nan(),
                    vs: I::nan(),
                    cells: vec![n],
                });
            }
        }
    }
    let ivs: Vec<(f64, f64, usize)> = out.iter().map(|s| (s.lo, s.hi, s.cells[0])).collect();
    tile_headings(&ivs, th)?;
    for s in &mut out {
        // Inside [θ_lo, θ_hi] ⊂ [−4, 4] now, so sin_cos encloses it.
        let (sn, cs) = sin_cos(I::new(s.lo, s.hi)).ok_or_else(|| {
            format!(
                "coverage: heading slab [{}, {}] outside |θ| ≤ {MAX_ANGLE}",
                s.lo, s.hi
            )
        })?;
        s.vc = I::pt(v) * cs;
        s.vs = I::pt(v) * sn;
    }
    Ok(out)
}

/// Distinct intervals `(lo, hi, a cell of it)`, sorted by `lo` (then `hi`), tile `th` exactly.
fn tile_headings(ivs: &[(f64, f64, usize)], th: [f64; 2]) -> R<()> {
    let range = format!("the θ range [{}, {}] of D", th[0], th[1]);
    let mut end = th[0];
    let mut prev: Option<(f64, f64, usize)> = None;
    for &(lo, hi, n) in ivs {
        if !(lo < hi) {
            return Err(format!(
                "coverage: cell {n} has an empty heading interval [{lo}, {hi}]"
            ));
        }
        if lo < th[0] || hi > th[1] {
            return Err(format!(
                "coverage: cell {n}'s heading interval [{lo}, {hi}] reaches outside {range}"
            ));
        }
        match prev {
            None if lo > end => {
                return Err(format!(
                    "coverage: the heading slabs start at {lo} (cell {n}), above the start of {range}: a gap"
                ))
            }
            Some((a, b, m)) if lo > end => {
                return Err(format!(
                    "coverage: a gap between the heading slabs [{a}, {b}] (cell {m}) and [{lo}, {hi}] (cell {n})"
                ))
            }
            Some((a, b, m)) if lo < end => {
                return Err(format!(
                    "coverage: the heading slabs [{a}, {b}] (cell {m}) and [{lo}, {hi}] (cell {n}) overlap"
                ))
            }
            _ => {}
        }
        end = hi;
        prev = Some((lo, hi, n));
    }
    if end != th[1] {
        return Err(format!(
            "coverage: the heading slabs end at {end}, below the end of {range}: a gap"
        ));
    }
    Ok(())
}

/// The largest `wᵀ P_vv w` (`P_vv = P[2..4][2..4]`) over the four vertices of
/// `W = (vc − q0[2], vs − q0[3])` (outward rounded, its bounds taken as exact rationals), and
/// the vertex where.
fn w_peak(vc: I, vs: I, p: &[Vec<f64>], q0: &[f64]) -> R<(D, [f64; 2])> {
    let wc = vc - I::pt(q0[2]);
    let ws = vs - I::pt(q0[3]);
    if ![wc.lo, wc.hi, ws.lo, ws.hi].iter().all(|x| x.is_finite()) {
        return Err(format!(
            "no finite enclosure of w = v (cos θ, sin θ) − q*_0[2..4]: {wc:?} × {ws:?}"
        ));
    }
    let form = Form::of(p, [2, 3]);
    let mut best: Option<(D, [f64; 2])> = None;
    for w in [
        [wc.lo, ws.lo],
        [wc.hi, ws.lo],
        [wc.lo, ws.hi],
        [wc.hi, ws.hi],
    ] {
        let val = form.at(&D::of(w[0]), &D::of(w[1]), &[0.0, 0.0]);
        if best.as_ref().is_none_or(|b| b.0.le(&val)) {
            best = Some((val, w));
        }
    }
    best.ok_or_else(|| "no vertex".into())
}

/// A covered cell `n` of slab `s`, assigned to trajectory `id` (`r0`, `P`, `q*_0`), whose `W`
/// peaks at `peak`: `0 ≤ ρ < r0`, `peak ≤ ρ²` and `pᵀ P_xy p ≤ (r0 − ρ)²` at its XY vertices.
#[allow(clippy::too_many_arguments)]
fn check_cell(
    n: usize,
    cell: &Cell,
    s: &Slab,
    id: u64,
    r0: f64,
    p: &[Vec<f64>],
    q0: &[f64],
    peak: &(D, [f64; 2]),
) -> R<()> {
    let rho = cell.rho.ok_or_else(|| {
        format!("coverage: covered cell {n} states no rho (an Init over a heading needs one on every covered cell)")
    })?;
    if !(rho.is_finite() && 0.0 <= rho && rho < r0) {
        return Err(format!(
            "coverage: cell {n}: rho = {rho} must satisfy 0 ≤ rho < r0 = {r0} of trajectory {id}"
        ));
    }
    let rho2 = D::of(rho).mul(&D::of(rho));
    if !peak.0.le(&rho2) {
        return Err(format!(
            "coverage: cell {n} (heading slab [{}, {}]): rho = {rho} too small for trajectory {id}: w = v (cos θ, sin θ) − q*_0[2..4] reaches wᵀ P_vv w = {} > rho² = {} at the vertex w = {:?} of its enclosure",
            s.lo,
            s.hi,
            peak.0.approx(),
            rho2.approx(),
            peak.1
        ));
    }
    let shrunk = D::of(r0).sub(&D::of(rho));
    let bound = shrunk.mul(&shrunk);
    let form = Form::of(p, [0, 1]);
    for v in cover::vertices(&cell.lower, &cell.upper) {
        let val = form.at(&D::of(v[0]), &D::of(v[1]), &q0[..2]);
        if !val.le(&bound) {
            return Err(format!(
                "coverage: vertex {v:?} of cell {n} (heading slab [{}, {}]) outside the shrunk ellipse of trajectory {id}: pᵀ P_xy p = {} > (r0 − rho)² = {} (r0 = {r0}, rho = {rho})",
                s.lo,
                s.hi,
                val.approx(),
                bound.approx()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
