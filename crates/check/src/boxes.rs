//! The cover proof of a box Init in `p ≥ 3` dimensions (DESIGN.md §2 "Init in p dimensions",
//! §2.2 "Covers in p dimensions"), exactly: the cells are the leaves of the halving tree of
//! the Init box — rebuilt here from the root, a cell at depth `t` split along axis `t mod p` at
//! the f64 midpoint `(lo + hi)/2` — so they tile the box with no gap and no overlap; and every
//! vertex of a covered cell satisfies `(v − d_i)ᵀ ΠᵀPΠ (v − d_i) ≤ r_0²` in exact arithmetic.

use std::collections::HashMap;

use crate::cover::{bad_verdict, check_dims, check_header, trajectory};
use crate::exact::D;
use crate::format::{Cell, Cert, Domain};
use crate::offsets::Pi;

type R<T> = Result<T, String>;

/// The most coordinates an Init may vary (`2^p` vertices per cell).
pub const MAX_DIM: usize = 6;

/// The exact bits of a box, as the key of a cell.
fn key(lower: &[f64], upper: &[f64]) -> Vec<u64> {
    lower.iter().chain(upper).map(|v| v.to_bits()).collect()
}

/// Checks that `cells` are exactly the leaves of the halving tree of `[lower, upper]`.
fn check_tree(cells: &[Cell], lower: &[f64], upper: &[f64]) -> R<()> {
    let p = lower.len();
    let mut index: HashMap<Vec<u64>, (usize, bool)> = HashMap::with_capacity(cells.len());
    for (n, c) in cells.iter().enumerate() {
        if index.insert(key(&c.lower, &c.upper), (n, false)).is_some() {
            return Err(format!("coverage: cell {n} is listed twice"));
        }
    }
    // A binary tree with L leaves has 2L − 1 nodes: visiting more means some cell is not a
    // leaf of the halving tree.
    let budget = 2 * cells.len() + 1;
    let mut visited = 0usize;
    let mut stack: Vec<(Vec<f64>, Vec<f64>, usize)> = vec![(lower.to_vec(), upper.to_vec(), 0)];
    while let Some((lo, hi, depth)) = stack.pop() {
        visited += 1;
        if visited > budget {
            return Err(
                "coverage: the cells are not the leaves of the Init box's halving tree (DESIGN.md §2.2 \"Covers in p dimensions\"): a gap".into(),
            );
        }
        if let Some(entry) = index.get_mut(&key(&lo, &hi)) {
            entry.1 = true;
            continue;
        }
        let axis = depth % p;
        let mid = 0.5 * (lo[axis] + hi[axis]);
        if !(lo[axis] < mid && mid < hi[axis]) {
            return Err(format!(
                "coverage: the halving tree reaches the box [{lo:?}, {hi:?}], which no cell is and which cannot be halved: a gap in the tiling"
            ));
        }
        let (mut hi_a, mut lo_b) = (hi.clone(), lo.clone());
        hi_a[axis] = mid;
        lo_b[axis] = mid;
        stack.push((lo_b, hi, depth + 1));
        stack.push((lo, hi_a, depth + 1));
    }
    match index.values().find(|(_, used)| !used) {
        Some((n, _)) => Err(format!(
            "coverage: cell {n} [{:?}, {:?}] is not a leaf of the Init box's halving tree (an overlap or a stray cell)",
            cells[*n].lower, cells[*n].upper
        )),
        None => Ok(()),
    }
}

/// Checks the cover proof of a box Init in `p = Π.len() ≥ 3` dimensions (trajectory `i`
/// covers `{d : (d − d_i)ᵀ ΠᵀPΠ (d − d_i) ≤ r_0²}`, `Π` the offset map of module `offsets`).
pub fn check_coverage(c: &Cert, ids: &HashMap<u64, usize>, pi: &Pi) -> R<()> {
    check_header(c)?;
    let p = pi.len();
    // ΠᵀPΠ once per trajectory a cell names (not once per cell).
    let mut forms: HashMap<u64, Vec<Vec<D>>> = HashMap::new();
    let cells = &c.coverage.cells;
    check_dims(cells, p, false)?;
    let Domain::Box { lower, upper } = &c.scenario.init.domain else {
        return Err(format!("coverage: an Init in {p} dimensions must be a box"));
    };
    check_tree(cells, lower, upper)?;
    for (n, cell) in cells.iter().enumerate() {
        match (cell.verdict.as_str(), cell.trajectory) {
            ("covered", Some(id)) => {
                let t = trajectory(c, ids, n, id)?;
                let m = forms.entry(id).or_insert_with(|| pi.form(&t.p));
                let r2 = D::of(t.r0).mul(&D::of(t.r0));
                for v in 0..1usize << p {
                    let e: Vec<D> = (0..p)
                        .map(|i| {
                            let x = if v >> i & 1 == 1 {
                                cell.upper[i]
                            } else {
                                cell.lower[i]
                            };
                            D::of(x).sub(&D::of(t.init_offset[i]))
                        })
                        .collect();
                    let mut val = D::of(0.0);
                    for i in 0..p {
                        for j in 0..p {
                            val = val.add(&m[i][j].mul(&e[i]).mul(&e[j]));
                        }
                    }
                    if !val.le(&r2) {
                        let x: Vec<f64> = (0..p)
                            .map(|i| {
                                if v >> i & 1 == 1 {
                                    cell.upper[i]
                                } else {
                                    cell.lower[i]
                                }
                            })
                            .collect();
                        return Err(format!(
                            "coverage: vertex {x:?} of cell {n} outside the ellipsoid of trajectory {id}: (v−c)ᵀ ΠᵀPΠ (v−c) = {} > r0² = {}",
                            val.approx(),
                            r2.approx()
                        ));
                    }
                }
            }
            (v, t) => return Err(bad_verdict(n, v, t)),
        }
    }
    Ok(())
}
