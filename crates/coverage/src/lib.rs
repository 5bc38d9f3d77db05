//! Cover proofs of `Init` by the tubes' ellipses (DESIGN.md §2 "Covered initial states", §2.2).
//!
//! Initial states are parametrised by offsets `d ∈ D ⊂ R²`, `D` a box or a disk ([`Domain`]);
//! a box in `p ≥ 3` dimensions is covered by ellipsoids in [`boxes`].
//! Each certified trajectory `i` covers the ellipse
//! `E_i = {d : (d − c_i)ᵀ M_i (d − c_i) ≤ 1}` ([`Ellipse`]; in playsafe `M_i = ΠᵀPΠ / r_0²`).
//! [`prove_cover`] proves `D ⊆ ∪ E_i` by adaptive subdivision of `D`'s bounding box: a cell is
//! proved when its 4 vertices lie in one ellipse (ellipses are convex), a cell of a disk domain is
//! outside when it does not meet the disk, every other cell is split into 4 quadrants down to
//! [`CoverSettings::max_depth`]. The proof is the list of leaf cells with their [`Verdict`]s.
//!
//! [`greedy_cover`] picks a small subset of candidate ellipses whose proof is complete, and
//! [`suggest_next`] names the initial offset a new trajectory should start from.
//!
//! ```
//! use playsafe_coverage::{prove_cover, suggest_next, CoverSettings, Domain, Ellipse};
//!
//! let domain = Domain::Box { lower: [0.0, 0.0], upper: [1.0, 1.0] };
//! let ellipses = [Ellipse::disk([0.3, 0.5], 0.6), Ellipse::disk([0.7, 0.5], 0.6)];
//! let proof = prove_cover(&domain, &ellipses, &CoverSettings::default()).unwrap();
//! assert!(proof.complete && proof.covered_fraction == 1.0);
//! assert_eq!(suggest_next(&domain, &ellipses, &proof), None);
//!
//! let proof = prove_cover(&domain, &ellipses[..1], &CoverSettings::default()).unwrap();
//! assert!(!proof.complete && proof.covered_fraction < 1.0);
//! let next = suggest_next(&domain, &ellipses[..1], &proof).unwrap();
//! assert!(next[0] > 0.8); // the uncovered right-hand side
//! ```
//!
//! # Soundness margins (DESIGN.md §4)
//!
//! The independent checker re-verifies "the cells tile `D`, every vertex is inside its assigned
//! ellipse" in exact rational arithmetic from the f64 numbers written to the certificate. So the
//! f64 tests here are strict by a margin that dominates every rounding error:
//!
//! * a vertex `v` is accepted in `E` only when `q̂ + ROUNDING_SLACK · ŝ ≤ 1 − VERTEX_MARGIN`, where
//!   `q̂` is the f64 value of `(v − c)ᵀ M (v − c)` and `ŝ` the f64 sum of the absolute values of
//!   its three terms (a rigorous bound on its rounding error is `8 u ŝ`, `u = 2⁻⁵³`, far below
//!   `ROUNDING_SLACK · ŝ`; the absolute [`VERTEX_MARGIN`] also absorbs underflow). The exact
//!   value is then `< 1`: every `Covered` vertex passes an exact check. (`M` must be symmetric to
//!   a relative `1e-9`; any asymmetry is added to the allowance, so that the check passes however
//!   the checker reads the off-diagonal entries.)
//! * a cell of a disk domain is `Outside` only when the f64 squared distance from the disk's
//!   centre to the cell exceeds `r² (1 + OUTSIDE_MARGIN)` (the rounding error is below `6 u`
//!   relative), so the exact closed cell does not meet the exact closed disk.
//! * the cells come from halving the bounding box at f64 midpoints that both children share, so
//!   they tile the bounding box exactly (bit-identical shared edges); the bounding box of a disk
//!   is rounded outwards so that it contains the exact disk.
#![warn(missing_docs)]

pub mod boxes;
mod gaps;
mod greedy;
mod prove;
mod suggest;

use serde::{Deserialize, Serialize};

pub use boxes::{greedy_boxes, prove_boxes, BoxCell, BoxDomain, BoxProof, BoxSelection, Ellipsoid};
pub use gaps::{suggest_box, suggest_boxes, CoverMap, MAX_MAP_SIDE};
pub use greedy::{greedy_cover, Selection};
pub use prove::prove_cover;
pub use suggest::suggest_next;

/// A vertex is accepted inside an ellipse only when its f64 value is at most `1 − VERTEX_MARGIN`
/// (DESIGN.md §2.2, §4: the margin an exact re-check needs; a relative `1e-9` of the level 1).
pub const VERTEX_MARGIN: f64 = 1e-9;

/// Rounding allowance of the vertex test, relative to the sum of the absolute values of the
/// quadratic form's terms (the rigorous f64 error bound is about `1e-15` of that sum).
pub const ROUNDING_SLACK: f64 = 1e-12;

/// A cell is `Outside` a disk domain only when its squared distance to the centre exceeds
/// `r² (1 + OUTSIDE_MARGIN)` (DESIGN.md §2.2, §4).
pub const OUTSIDE_MARGIN: f64 = 1e-9;

/// The domain `D` of initial offsets `d ∈ R²` (DESIGN.md §2 "Covered initial states").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Domain {
    /// The box `[lower, upper]` (componentwise).
    Box {
        /// The lower corner.
        lower: [f64; 2],
        /// The upper corner.
        upper: [f64; 2],
    },
    /// The closed disk `{d : ‖d − center‖ ≤ radius}`.
    Disk {
        /// The centre.
        center: [f64; 2],
        /// The radius (positive).
        radius: f64,
    },
}

impl Domain {
    /// Checks that the domain is finite and not degenerate (DESIGN.md §2.2).
    pub fn validate(&self) -> Result<(), CoverageError> {
        let bad = |reason: String| Err(CoverageError::DegenerateDomain { reason });
        match self {
            Domain::Box { lower, upper } => {
                for k in 0..2 {
                    if !lower[k].is_finite() || !upper[k].is_finite() {
                        return bad(format!(
                            "box bound {k} is not finite: [{}, {}]",
                            lower[k], upper[k]
                        ));
                    }
                    if !(lower[k] < upper[k]) || !(upper[k] - lower[k]).is_finite() {
                        return bad(format!(
                            "box has no width in coordinate {k}: [{}, {}]",
                            lower[k], upper[k]
                        ));
                    }
                }
                Ok(())
            }
            Domain::Disk { center, radius } => {
                if !center[0].is_finite() || !center[1].is_finite() || !radius.is_finite() {
                    return bad(format!(
                        "disk is not finite: center {center:?}, radius {radius}"
                    ));
                }
                // Below 1e-140 the squared radius loses relative accuracy (subnormals).
                if !(*radius >= 1e-140) || *radius > 1e140 {
                    return bad(format!("disk radius {radius} is not in [1e-140, 1e140]"));
                }
                let bb = self.bounding_box();
                if !bb.iter().flatten().all(|x| x.is_finite()) {
                    return bad(format!("disk bounding box is not finite: {bb:?}"));
                }
                Ok(())
            }
        }
    }

    /// The bounding box `[lower, upper]` that the proof's cells tile: the box itself, or for a
    /// disk `center ± radius` rounded outwards (so it contains the exact disk).
    pub fn bounding_box(&self) -> [[f64; 2]; 2] {
        match self {
            Domain::Box { lower, upper } => [*lower, *upper],
            Domain::Disk { center, radius } => [
                [
                    (center[0] - radius).next_down(),
                    (center[1] - radius).next_down(),
                ],
                [
                    (center[0] + radius).next_up(),
                    (center[1] + radius).next_up(),
                ],
            ],
        }
    }

    /// The area of `D` (f64, rounded to nearest).
    pub fn area(&self) -> f64 {
        match self {
            Domain::Box { lower, upper } => (upper[0] - lower[0]) * (upper[1] - lower[1]),
            Domain::Disk { radius, .. } => std::f64::consts::PI * radius * radius,
        }
    }

    /// Whether `d ∈ D` (plain f64 test, no margin).
    pub fn contains(&self, d: [f64; 2]) -> bool {
        match self {
            Domain::Box { lower, upper } => (0..2).all(|k| lower[k] <= d[k] && d[k] <= upper[k]),
            Domain::Disk { center, radius } => {
                let (x, y) = (d[0] - center[0], d[1] - center[1]);
                x * x + y * y <= radius * radius
            }
        }
    }
}

/// A covered ellipse `{d : (d − center)ᵀ m (d − center) ≤ 1}`, `m` symmetric positive definite
/// (DESIGN.md §2 "Covered initial states": `m = ΠᵀPΠ / r_0²`, `center = d_i`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ellipse {
    /// The centre `c` (the trajectory's initial offset `d_i`).
    pub center: [f64; 2],
    /// The shape matrix `M` (rows).
    pub m: [[f64; 2]; 2],
}

/// The f64 value `q̂` of `aᵀ M a`, `a = d − c`, and an allowance that bounds, with a wide
/// margin, how far the exact value can exceed `q̂` — whether the exact check reads the
/// off-diagonal term as `M[0][1] + M[1][0]`, `2 M[0][1]` or `2 M[1][0]`: `ROUNDING_SLACK` times
/// the sum of the terms' absolute values plus `2 |M[0][1] − M[1][0]| |a₀ a₁|`.
#[inline]
pub(crate) fn quad_form(c: [f64; 2], m: &[[f64; 2]; 2], d: [f64; 2]) -> (f64, f64) {
    let a = d[0] - c[0];
    let b = d[1] - c[1];
    let ab = a * b;
    let t0 = m[0][0] * (a * a);
    let t1 = (m[0][1] + m[1][0]) * ab;
    let t2 = m[1][1] * (b * b);
    let asym = (m[0][1] - m[1][0]).abs() * ab.abs();
    let allowance = ROUNDING_SLACK * (t0.abs() + t1.abs() + t2.abs()) + 2.0 * asym;
    (t0 + t1 + t2, allowance)
}

/// The vertex test with the soundness margin (see the crate documentation).
#[inline]
pub(crate) fn accept(q: f64, allowance: f64) -> bool {
    q + allowance <= 1.0 - VERTEX_MARGIN
}

impl Ellipse {
    /// The disk `{d : ‖d − center‖ ≤ radius}` as an ellipse (`M = I / radius²`).
    pub fn disk(center: [f64; 2], radius: f64) -> Self {
        let k = 1.0 / (radius * radius);
        Ellipse {
            center,
            m: [[k, 0.0], [0.0, k]],
        }
    }

    /// The f64 value of `(d − c)ᵀ M (d − c)` (`≤ 1` inside the ellipse; DESIGN.md §2.2).
    pub fn value(&self, d: [f64; 2]) -> f64 {
        quad_form(self.center, &self.m, d).0
    }

    /// Whether `d` is inside the ellipse with the soundness margin: `value ≤ 1 − VERTEX_MARGIN`
    /// up to a rounding allowance, so that the exact value is `< 1` (DESIGN.md §2.2, §4).
    pub fn contains(&self, d: [f64; 2]) -> bool {
        let (q, allowance) = quad_form(self.center, &self.m, d);
        accept(q, allowance)
    }

    /// The area `π / sqrt(det M)`; NaN when `M` is not positive definite.
    pub fn area(&self) -> f64 {
        let m = &self.m;
        let s = 0.5 * (m[0][1] + m[1][0]);
        let det = m[0][0] * m[1][1] - s * s;
        if m[0][0] > 0.0 && det > 0.0 {
            std::f64::consts::PI / det.sqrt()
        } else {
            f64::NAN
        }
    }

    /// Checks the ellipse numbers: finite, `M` symmetric (relative `1e-9`) and positive definite
    /// with a determinant that f64 resolves. `index` names the ellipse in the error.
    pub fn validate(&self, index: usize) -> Result<(), CoverageError> {
        prove::Prepared::new(index, self).map(|_| ())
    }
}

/// A cell of the subdivision: the closed box `[lower, upper]` at subdivision `depth` (0 = the
/// bounding box of `D`; DESIGN.md §2.2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The lower corner.
    pub lower: [f64; 2],
    /// The upper corner.
    pub upper: [f64; 2],
    /// How many halvings produced the cell.
    pub depth: u32,
}

impl Cell {
    /// The 4 vertices (lower-left, lower-right, upper-left, upper-right).
    pub fn vertices(&self) -> [[f64; 2]; 4] {
        let (l, u) = (self.lower, self.upper);
        [[l[0], l[1]], [u[0], l[1]], [l[0], u[1]], [u[0], u[1]]]
    }

    /// The area (f64).
    pub fn area(&self) -> f64 {
        (self.upper[0] - self.lower[0]) * (self.upper[1] - self.lower[1])
    }

    /// The centre.
    pub fn center(&self) -> [f64; 2] {
        [
            self.lower[0] + 0.5 * (self.upper[0] - self.lower[0]),
            self.lower[1] + 0.5 * (self.upper[1] - self.lower[1]),
        ]
    }
}

/// What the proof says about a leaf cell (DESIGN.md §2.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Verdict {
    /// All 4 vertices lie in this ellipse (an index into the ellipse slice), so the cell does.
    Covered(usize),
    /// The cell does not meet the disk domain.
    Outside,
    /// Not proved at the finest resolution (or no ellipse reaches the cell at all).
    Unproved,
}

/// Settings of [`prove_cover`] (DESIGN.md §2.2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoverSettings {
    /// The deepest subdivision level (cells of `2^-max_depth` of the bounding box's side).
    pub max_depth: u32,
    /// Safety cap on the number of leaf cells; exceeding it is an error.
    pub max_cells: usize,
}

impl Default for CoverSettings {
    fn default() -> Self {
        CoverSettings {
            max_depth: 12,
            max_cells: 200_000,
        }
    }
}

/// A cover proof: leaf cells tiling the bounding box of `D`, each with its verdict
/// (DESIGN.md §2.2, §4 "the coverage proof (cells → trajectory)").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoverProof {
    /// The leaf cells and their verdicts (`Covered` indices refer to the ellipse slice proved).
    pub cells: Vec<(Cell, Verdict)>,
    /// A certified lower bound on the covered fraction of `D`:
    /// `1 − (area of unproved cells)/area(D)`, rounded down, clamped to `[0, 1]`; exactly 1 when
    /// the proof is complete.
    pub covered_fraction: f64,
    /// The total area of the unproved cells (f64 sum).
    pub unproved_area: f64,
    /// Whether no cell is unproved: then `D` is covered.
    pub complete: bool,
}

impl CoverProof {
    /// The unproved cells.
    pub fn unproved(&self) -> impl Iterator<Item = &Cell> {
        self.cells
            .iter()
            .filter(|(_, v)| *v == Verdict::Unproved)
            .map(|(c, _)| c)
    }
}

/// Why a cover proof could not be attempted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoverageError {
    /// An ellipse holds a NaN or infinite number.
    #[error("ellipse {index}: {field} is not finite ({value})")]
    NonFinite {
        /// The ellipse's index in the slice.
        index: usize,
        /// Which number (`center[0]`, `m[1][0]`, …).
        field: String,
        /// The number.
        value: f64,
    },
    /// An ellipse's matrix is not symmetric positive definite.
    #[error("ellipse {index}: M is not positive definite: {reason}")]
    NotPositiveDefinite {
        /// The ellipse's index in the slice.
        index: usize,
        /// Why.
        reason: String,
    },
    /// An ellipse's matrix is not symmetric.
    #[error("ellipse {index}: M is not symmetric (M[0][1] = {m01}, M[1][0] = {m10})")]
    NotSymmetric {
        /// The ellipse's index in the slice.
        index: usize,
        /// `M[0][1]`.
        m01: f64,
        /// `M[1][0]`.
        m10: f64,
    },
    /// The domain is empty, degenerate or not finite.
    #[error("degenerate domain: {reason}")]
    DegenerateDomain {
        /// Why.
        reason: String,
    },
    /// The proof needs more leaf cells than [`CoverSettings::max_cells`].
    #[error("cover proof needs more than {cap} cells (CoverSettings::max_cells)")]
    CellCapExceeded {
        /// The cap.
        cap: usize,
    },
}
