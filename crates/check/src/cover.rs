//! The cover proof (DESIGN.md §2.2): the cells tile the box of `D`, and every vertex of a
//! covered cell lies in its trajectory's ellipse, exactly.

use crate::exact::{q, D, Q};
use crate::format::{self, Cert, Domain};
use num_traits::Zero;

type R<T> = Result<T, String>;

/// Checks the cover proof; `vq` are the `q` indices of the two varied coordinates (the
/// covered ellipse of a trajectory is `{d : (d − d_i)ᵀ P[vq][vq] (d − d_i) ≤ r0²}`).
pub fn check_coverage(
    c: &Cert,
    ids: &std::collections::HashMap<u64, usize>,
    vq: [usize; 2],
) -> R<()> {
    let cov = &c.coverage;
    if !cov.complete {
        return Err("Init not fully covered: coverage.complete is false".into());
    }
    if cov.cells.is_empty() {
        return Err("Init not fully covered: no cells".into());
    }
    // Derived fields (DESIGN.md §4.1): a complete cover covers all of D, and the cover was
    // chosen from at least the trajectories it uses.
    if cov.covered_fraction != 1.0 {
        return Err(format!(
            "coverage.covered_fraction = {} but the cover is complete (it must be 1)",
            cov.covered_fraction
        ));
    }
    if c.candidates_considered < c.trajectories.len() as u64 {
        return Err(format!(
            "candidates_considered = {} is less than the {} trajectories used",
            c.candidates_considered,
            c.trajectories.len()
        ));
    }
    let (blo, bhi, disk) = match &c.scenario.init.domain {
        Domain::Box { lower, upper } => ([lower[0], lower[1]], [upper[0], upper[1]], None),
        Domain::Disk { center, radius } => {
            let lo = [center[0] - radius, center[1] - radius];
            let hi = [center[0] + radius, center[1] + radius];
            // The cells must tile their own bounding box, which must contain the disk.
            let mut l = [f64::INFINITY; 2];
            let mut u = [f64::NEG_INFINITY; 2];
            for cell in &cov.cells {
                for i in 0..2 {
                    l[i] = l[i].min(cell.lower[i]);
                    u[i] = u[i].max(cell.upper[i]);
                }
            }
            for i in 0..2 {
                if q(l[i]) > q(center[i]) - q(*radius) || q(u[i]) < q(center[i]) + q(*radius) {
                    return Err(format!("coverage: cells' bounding box {l:?}–{u:?} does not contain the disk D (≈ {lo:?}–{hi:?})"));
                }
            }
            (l, u, Some((center, *radius)))
        }
    };
    let mut area = D::of(0.0);
    for (n, cell) in cov.cells.iter().enumerate() {
        let (lo, hi) = (cell.lower, cell.upper);
        if !(0..2).all(|i| blo[i] <= lo[i] && lo[i] < hi[i] && hi[i] <= bhi[i]) {
            return Err(format!(
                "coverage: cell {n} [{lo:?}, {hi:?}] empty or outside the box of D"
            ));
        }
        area = area.add(
            &D::of(hi[0])
                .sub(&D::of(lo[0]))
                .mul(&D::of(hi[1]).sub(&D::of(lo[1]))),
        );
        match (cell.verdict.as_str(), cell.trajectory) {
            ("covered", Some(id)) => {
                let t = ids
                    .get(&id)
                    .map(|&i| &c.trajectories[i])
                    .ok_or_else(|| format!("coverage: cell {n} names unknown trajectory {id}"))?;
                let m = |i: usize, j: usize| D::of(t.p[vq[i]][vq[j]]);
                let (m00, m01, m11) = (m(0, 0), m(0, 1).mul(&D::of(2.0)), m(1, 1));
                let r2 = D::of(t.r0).mul(&D::of(t.r0));
                for v in [
                    [lo[0], lo[1]],
                    [hi[0], lo[1]],
                    [lo[0], hi[1]],
                    [hi[0], hi[1]],
                ] {
                    let e0 = D::of(v[0]).sub(&D::of(t.init_offset[0]));
                    let e1 = D::of(v[1]).sub(&D::of(t.init_offset[1]));
                    let val = m00
                        .mul(&e0)
                        .mul(&e0)
                        .add(&m01.mul(&e0).mul(&e1))
                        .add(&m11.mul(&e1).mul(&e1));
                    if !val.le(&r2) {
                        return Err(format!(
                            "coverage: vertex {v:?} of cell {n} outside the ellipse of trajectory {id}: (v−c)ᵀ ΠᵀPΠ (v−c) = {} > r0² = {}",
                            val.approx(),
                            r2.approx()
                        ));
                    }
                }
            }
            ("outside", None) => {
                let Some((center, radius)) = disk else {
                    return Err(format!("coverage: cell {n} \"outside\" but D is a box"));
                };
                let near = |i: usize| -> Q {
                    let cq = q(center[i]);
                    if cq < q(lo[i]) {
                        q(lo[i]) - cq
                    } else if cq > q(hi[i]) {
                        cq - q(hi[i])
                    } else {
                        Q::zero()
                    }
                };
                let (a, b) = (near(0), near(1));
                if &a * &a + &b * &b <= q(radius) * q(radius) {
                    return Err(format!(
                        "coverage: cell {n} marked outside meets the disk D"
                    ));
                }
            }
            ("unproved", _) => return Err(format!("Init not fully covered: cell {n} unproved")),
            (v, t) => {
                return Err(format!(
                    "coverage: cell {n} has verdict \"{v}\" with trajectory {t:?}"
                ))
            }
        }
    }
    let total = D::of(bhi[0])
        .sub(&D::of(blo[0]))
        .mul(&D::of(bhi[1]).sub(&D::of(blo[1])));
    if !area.eq(&total) {
        return Err(format!(
            "coverage: cells' total area {} ≠ area of the box of D {} (gap or overlap in the tiling)",
            area.approx(),
            total.approx()
        ));
    }
    disjoint(&cov.cells)
}

/// Cells have pairwise disjoint interiors: a sweep in x over the cells' start and end
/// events, keeping the active y-intervals in an ordered map and checking the neighbours of
/// each inserted interval (O(n log n)).
fn disjoint(cells: &[format::Cell]) -> R<()> {
    let key = |x: f64| {
        let b = x.to_bits() as i64;
        if b < 0 {
            b ^ i64::MAX
        } else {
            b
        }
    };
    let mut ev: Vec<(f64, u8, usize)> = Vec::with_capacity(2 * cells.len());
    for (i, c) in cells.iter().enumerate() {
        ev.push((c.lower[0], 1, i));
        ev.push((c.upper[0], 0, i));
    }
    ev.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut active: std::collections::BTreeMap<i64, usize> = std::collections::BTreeMap::new();
    for (_, kind, i) in ev {
        let (lo, hi) = (cells[i].lower[1], cells[i].upper[1]);
        if kind == 0 {
            active.remove(&key(lo));
            continue;
        }
        if let Some((_, &j)) = active.range(..=key(lo)).next_back() {
            if cells[j].upper[1] > lo {
                return Err(format!("coverage: cells {j} and {i} overlap"));
            }
        }
        if let Some((_, &j)) = active.range(key(lo)..).next() {
            if cells[j].lower[1] < hi {
                return Err(format!("coverage: cells {j} and {i} overlap"));
            }
        }
        active.insert(key(lo), i);
    }
    Ok(())
}
