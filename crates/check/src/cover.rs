//! The cover proof (DESIGN.md §2.2, §4): the cells tile the box of `D`, and every vertex of a
//! covered cell lies in its trajectory's ellipse, exactly. The parts an Init over a heading
//! (module `heading`) shares — the derived fields, the cells' dimensions, the tiling of an XY
//! box (area and disjointness) and the quadratic forms at vertices — are here.

use crate::exact::{q, D, Q};
use crate::format::{Cell, Cert, Domain, Traj};
use crate::offsets::Pi;
use num_traits::Zero;
use std::collections::HashMap;

type R<T> = Result<T, String>;

/// Checks the cover proof of a 2-D Init (the covered ellipse of a trajectory is
/// `{d : (d − d_i)ᵀ ΠᵀPΠ (d − d_i) ≤ r0²}`, `Π` the offset map of module `offsets`).
pub fn check_coverage(c: &Cert, ids: &HashMap<u64, usize>, pi: &Pi) -> R<()> {
    check_header(c)?;
    // ΠᵀPΠ once per trajectory a cell names.
    let mut forms: HashMap<u64, Form> = HashMap::new();
    let cells = &c.coverage.cells;
    check_dims(cells, 2, false)?;
    let (blo, bhi, disk) = match &c.scenario.init.domain {
        Domain::Box { lower, upper } => ([lower[0], lower[1]], [upper[0], upper[1]], None),
        Domain::Disk { center, radius } => {
            let lo = [center[0] - radius, center[1] - radius];
            let hi = [center[0] + radius, center[1] + radius];
            // The cells must tile their own bounding box, which must contain the disk.
            let mut l = [f64::INFINITY; 2];
            let mut u = [f64::NEG_INFINITY; 2];
            for cell in cells {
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
    let mut tiling = Tiling::new(cells, blo, bhi, "the box of D".into());
    for (n, cell) in cells.iter().enumerate() {
        tiling.add(n)?;
        let (lo, hi) = (&cell.lower, &cell.upper);
        match (cell.verdict.as_str(), cell.trajectory) {
            ("covered", Some(id)) => {
                let t = trajectory(c, ids, n, id)?;
                let form = forms
                    .entry(id)
                    .or_insert_with(|| Form::of_block(&pi.form(&t.p)));
                let r2 = D::of(t.r0).mul(&D::of(t.r0));
                for v in vertices(lo, hi) {
                    let val = form.at(&D::of(v[0]), &D::of(v[1]), &t.init_offset);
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
            (v, t) => return Err(bad_verdict(n, v, t)),
        }
    }
    tiling.finish()
}

/// The error of a cell whose verdict is neither a covered one with its trajectory nor, where
/// allowed, an outside one: "unproved" makes the certificate invalid.
pub fn bad_verdict(n: usize, v: &str, t: Option<u64>) -> String {
    if v == "unproved" {
        format!("Init not fully covered: cell {n} unproved")
    } else {
        format!("coverage: cell {n} has verdict \"{v}\" with trajectory {t:?}")
    }
}

/// The completeness flag and the derived fields (DESIGN.md §4.1): a complete cover covers all
/// of `D`, and the cover was chosen from at least the trajectories it uses.
pub fn check_header(c: &Cert) -> R<()> {
    let cov = &c.coverage;
    if !cov.complete {
        return Err("Init not fully covered: coverage.complete is false".into());
    }
    if cov.cells.is_empty() {
        return Err("Init not fully covered: no cells".into());
    }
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
    Ok(())
}

/// Every cell has `p` entries in `lower` and `upper` (the dimension of Init), and states a
/// `rho` only in an Init over a heading (`heading`), checked before any cell is used.
pub fn check_dims(cells: &[Cell], p: usize, heading: bool) -> R<()> {
    let what = if heading {
        "[X, Y, theta] boxes: Init varies the car's heading".to_string()
    } else {
        format!("{p}-dimensional boxes: Init varies {p} coordinates")
    };
    for (n, cell) in cells.iter().enumerate() {
        if cell.lower.len() != p || cell.upper.len() != p {
            return Err(format!(
                "coverage: cell {n} has {} lower and {} upper entries, need {p} each (the cells are {what})",
                cell.lower.len(),
                cell.upper.len()
            ));
        }
        if !heading && cell.rho.is_some() {
            return Err(format!(
                "coverage: cell {n} states rho, but Init varies no heading (rho belongs to the car's Init over X, Y, theta)"
            ));
        }
    }
    Ok(())
}

/// The trajectory a covered cell names.
pub fn trajectory<'a>(c: &'a Cert, ids: &HashMap<u64, usize>, n: usize, id: u64) -> R<&'a Traj> {
    ids.get(&id)
        .map(|&i| &c.trajectories[i])
        .ok_or_else(|| format!("coverage: cell {n} names unknown trajectory {id}"))
}

/// The four vertices of a cell's first two coordinates (its XY box).
pub fn vertices(lo: &[f64], hi: &[f64]) -> [[f64; 2]; 4] {
    [
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [lo[0], hi[1]],
        [hi[0], hi[1]],
    ]
}

/// The quadratic form `eᵀ M e` of a 2×2 block `M = P[idx][idx]` of an exactly symmetric `P`,
/// evaluated exactly.
pub struct Form {
    m00: D,
    m01x2: D,
    m11: D,
}

impl Form {
    /// The block of `p` at the indices `idx`.
    pub fn of(p: &[Vec<f64>], idx: [usize; 2]) -> Form {
        let m = |i: usize, j: usize| D::of(p[idx[i]][idx[j]]);
        Form::of_block(&[vec![m(0, 0), m(0, 1)], vec![m(1, 0), m(1, 1)]])
    }

    /// The form of a symmetric 2 × 2 matrix `m`.
    pub fn of_block(m: &[Vec<D>]) -> Form {
        Form {
            m00: m[0][0].clone(),
            m01x2: m[0][1].mul(&D::of(2.0)),
            m11: m[1][1].clone(),
        }
    }

    /// `eᵀ M e` for `e = (x − c[0], y − c[1])`.
    pub fn at(&self, x: &D, y: &D, c: &[f64]) -> D {
        let e0 = x.sub(&D::of(c[0]));
        let e1 = y.sub(&D::of(c[1]));
        self.m00
            .mul(&e0)
            .mul(&e0)
            .add(&self.m01x2.mul(&e0).mul(&e1))
            .add(&self.m11.mul(&e1).mul(&e1))
    }
}

/// A tiling of the XY box `[lo, hi]` by the first two coordinates of some cells, checked
/// exactly: each lies in the box and is nonempty, their areas sum to the box's, and their
/// interiors are pairwise disjoint (then they cover the box).
pub struct Tiling<'a> {
    cells: &'a [Cell],
    lo: [f64; 2],
    hi: [f64; 2],
    /// The box, for messages ("the box of D").
    what: String,
    area: D,
    members: Vec<usize>,
}

impl<'a> Tiling<'a> {
    /// An empty tiling of `[lo, hi]` by some of `cells`.
    pub fn new(cells: &'a [Cell], lo: [f64; 2], hi: [f64; 2], what: String) -> Tiling<'a> {
        Tiling {
            cells,
            lo,
            hi,
            what,
            area: D::of(0.0),
            members: Vec::new(),
        }
    }

    /// Adds cell `n`: it must lie in the box and be nonempty.
    pub fn add(&mut self, n: usize) -> R<()> {
        let (lo, hi) = (&self.cells[n].lower, &self.cells[n].upper);
        if !(0..2).all(|i| self.lo[i] <= lo[i] && lo[i] < hi[i] && hi[i] <= self.hi[i]) {
            return Err(format!(
                "coverage: cell {n} [{lo:?}, {hi:?}] empty or outside {}",
                self.what
            ));
        }
        self.area = self.area.add(&side(lo, hi, 0).mul(&side(lo, hi, 1)));
        self.members.push(n);
        Ok(())
    }

    /// The area sum and the disjointness of the cells added.
    pub fn finish(self) -> R<()> {
        let total = side(&self.lo, &self.hi, 0).mul(&side(&self.lo, &self.hi, 1));
        if !self.area.eq(&total) {
            return Err(format!(
                "coverage: cells' total area {} ≠ area of {} {} (gap or overlap in the tiling)",
                self.area.approx(),
                self.what,
                total.approx()
            ));
        }
        disjoint(self.cells, &self.members)
    }
}

fn side(lo: &[f64], hi: &[f64], i: usize) -> D {
    D::of(hi[i]).sub(&D::of(lo[i]))
}

/// The cells `members` have pairwise disjoint XY interiors: a sweep in x over the cells'
/// start and end events, keeping the active y-intervals in an ordered map and checking the
/// neighbours of each inserted interval (O(n log n)).
fn disjoint(cells: &[Cell], members: &[usize]) -> R<()> {
    let key = |x: f64| {
        let b = x.to_bits() as i64;
        if b < 0 {
            b ^ i64::MAX
        } else {
            b
        }
    };
    let mut ev: Vec<(f64, u8, usize)> = Vec::with_capacity(2 * members.len());
    for &i in members {
        ev.push((cells[i].lower[0], 1, i));
        ev.push((cells[i].upper[0], 0, i));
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
