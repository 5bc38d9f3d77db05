//! Assembly of the synthesis SDP of DESIGN.md §2.1 in Clarabel's conic form and its solution.
//!
//! The program is solved in *normalised* units: with `Q = ρ_y² Q̃`, `Y = ρ_y ρ_u Ỹ` and
//! `B̃ = (ρ_u/ρ_y) B` the constraints of §2.1 become
//!
//! ```text
//! −(A Q̃ + Q̃ Aᵀ + B̃ Ỹ + Ỹᵀ B̃ᵀ + 2 (α + η) Q̃) − δ I ⪰ 0
//! b_y² I − C Q̃ Cᵀ ⪰ 0
//! [b_u² I, Ỹ; Ỹᵀ, Q̃] ⪰ 0
//! Q̃ − τ̃ Π Πᵀ − ε I ⪰ 0      (the cover and floor constraints of §2.1 in one block)
//! ```
//!
//! plus `τ̃ ≥ 0`, with budgets `b_y = b_u = 1` (minus the relative tightening chosen by the
//! caller) and the decay tightened by `η > 0` (a multiple of `Q̃`, see `DECAY_TIGHTENING`) and
//! `δ > 0` (a multiple of `I`, see `DECAY_FLOOR_TIGHTENING`), so that the data handed to the
//! interior-point method is O(1) whatever the physical budgets are. Every matrix constraint is a
//! `PSDTriangleConeT`: Clarabel takes the upper triangle column by column with off-diagonal
//! entries scaled by √2 (DESIGN.md §2.1, clarabel's `example_sdp`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use crate::solve::Policy;
use crate::LmiError;

/// The exact normalised SDP that [`crate::solve_tube_with`] hands to Clarabel (DESIGN.md §2.1,
/// normalised as in the documentation of this module: `Q = ρ_y² Q̃`, `Y = ρ_y ρ_u Ỹ`,
/// `B̃ = (ρ_u/ρ_y) B`):
///
/// ```text
/// maximize τ̃  s.t.  −(A Q̃ + Q̃ Aᵀ + B̃ Ỹ + Ỹᵀ B̃ᵀ + 2 alpha Q̃) − delta I ⪰ 0
///                   budget_y² I − C Q̃ Cᵀ ⪰ 0
///                   [budget_u² I, Ỹ; Ỹᵀ, Q̃] ⪰ 0
///                   Q̃ − τ̃ Π Πᵀ − epsilon I ⪰ 0,  τ̃ ≥ 0
/// ```
///
/// Built by [`crate::sdp_data`], solved alone by [`crate::solve_sdp`]; with the tightenings
/// (`alpha = α + η`, `delta`, `epsilon`, budgets `1 − BUDGET_TIGHTENING`) already applied, so a
/// third-party formulation of exactly these constraints has the same optimum `τ̃`.
#[derive(Clone, Debug, PartialEq)]
pub struct SdpData {
    /// `A`, `N × N` (one axis's `A₁` when `reduced`).
    pub a: DMatrix<f64>,
    /// `B̃ = (ρ_u/ρ_y) B`, `N × m`.
    pub b: DMatrix<f64>,
    /// `C`, `n_y × N`.
    pub c: DMatrix<f64>,
    /// `Π`, `N × p`.
    pub pi: DMatrix<f64>,
    /// The tightened decay rate `α + η` the LMI is imposed with (`η`: [`crate::DECAY_TIGHTENING`]).
    pub alpha: f64,
    /// The absolute tightening `δ > 0` of the decay LMI ([`crate::DECAY_FLOOR_TIGHTENING`]).
    pub delta: f64,
    /// Lower bound `ε > 0` on `Q̃` ([`crate::Q_FLOOR`]).
    pub epsilon: f64,
    /// Normalised output budget `b_y` (`1 −` [`crate::BUDGET_TIGHTENING`]).
    pub budget_y: f64,
    /// Normalised input budget `b_u` (`1 −` [`crate::BUDGET_TIGHTENING`]).
    pub budget_u: f64,
    /// Whether these are the one-axis data of an exact axis reduction (module `axes`); the
    /// optimum `τ̃` is the same as the full core's.
    pub reduced: bool,
}

/// The solution of an [`SdpData`] program, in normalised units.
#[derive(Clone, Debug, PartialEq)]
pub struct SdpOptimum {
    /// `τ̃`, the optimum in normalised units (`τ = ρ_y² τ̃` before the cover is re-measured).
    pub tau: f64,
    /// `Q̃`, `N × N` (symmetric, read from its upper triangle).
    pub q: DMatrix<f64>,
    /// `Ỹ`, `m × N`.
    pub y: DMatrix<f64>,
    /// Clarabel's interior-point iterations (summed over the retry without equilibration).
    pub iterations: u32,
    /// Clarabel's own solve time in seconds (summed likewise).
    pub solve_time: f64,
}

/// Index of the upper-triangle entry `(i, j)`, `i ≤ j`, in column-by-column order.
fn tri(i: usize, j: usize) -> usize {
    debug_assert!(i <= j);
    j * (j + 1) / 2 + i
}

/// The variable vector `x = [upper triangle of Q̃; Ỹ row by row; τ̃]`.
pub(crate) struct Vars {
    pub n: usize,
    pub nq: usize,
}

impl Vars {
    /// The variables of an `n`-state core.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            nq: n * (n + 1) / 2,
        }
    }
    pub fn q(&self, i: usize, j: usize) -> usize {
        tri(i.min(j), i.max(j))
    }
    pub fn y(&self, l: usize, j: usize) -> usize {
        self.nq + l * self.n + j
    }
    pub fn tau(&self, m: usize) -> usize {
        self.nq + m * self.n
    }
}

/// Rows `A x + s = b` with `s` in a product of PSD triangle cones.
#[derive(Default)]
pub(crate) struct ConeRows {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl ConeRows {
    /// Opens a PSD block of size `n`; returns its first row.
    pub fn block(&mut self, n: usize) -> usize {
        let first = self.b.len();
        self.b.resize(first + n * (n + 1) / 2, 0.0);
        self.cones.push(SupportedConeT::PSDTriangleConeT(n));
        first
    }

    /// The symmetric matrix of the block at `first` gets `coef · x[var]` at `(i, j)` and `(j, i)`.
    pub fn coef(&mut self, first: usize, i: usize, j: usize, var: usize, coef: f64) {
        if coef == 0.0 {
            return;
        }
        let scale = if i == j {
            1.0
        } else {
            std::f64::consts::SQRT_2
        };
        // s = b − A x holds the scaled entry, so the matrix coefficient enters A negated.
        self.rows.push(first + tri(i.min(j), i.max(j)));
        self.cols.push(var);
        self.vals.push(-scale * coef);
    }

    /// The symmetric matrix of the block at `first` gets the constant `v` at `(i, j)`, `(j, i)`.
    pub fn constant(&mut self, first: usize, i: usize, j: usize, v: f64) {
        let scale = if i == j {
            1.0
        } else {
            std::f64::consts::SQRT_2
        };
        self.b[first + tri(i.min(j), i.max(j))] += scale * v;
    }
}

extern "C" {
    /// OpenBLAS's thread-count setter (libopenblas, linked through `openblas-src`).
    fn openblas_set_num_threads(num_threads: std::os::raw::c_int);
    /// OpenBLAS's threading model: 0 sequential, 1 pthreads, 2 OpenMP.
    fn openblas_get_parallel() -> std::os::raw::c_int;
}

/// Whether the OpenBLAS in use is a sequential build, which is not safe to call from several
/// threads at once: Debian's `libopenblas0-serial` gives wrong SDP solutions under concurrent
/// calls (measured: `playsafe certify` on 2 threads then fails its re-derivation check).
static SEQUENTIAL_BLAS: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

/// Serialises the SDP solves when the BLAS is sequential (see [`SEQUENTIAL_BLAS`]).
static SEQUENTIAL_BLAS_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Puts OpenBLAS in single-threaded mode, once per process, and returns whether its build is
/// sequential. The SDPs here are tiny (PSD blocks of order ≤ 10), so BLAS threads only cost
/// spinning and oversubscribe callers that solve many tubes in parallel; no other playsafe
/// crate uses BLAS.
fn single_threaded_blas() -> bool {
    // SAFETY: plain getters/setters of OpenBLAS's global threading state, called once before
    // this crate's first BLAS use; `OnceLock` serialises concurrent first calls.
    *SEQUENTIAL_BLAS.get_or_init(|| unsafe {
        openblas_set_num_threads(1);
        openblas_get_parallel() == 0
    })
}

/// Builds and solves the normalised SDP; only `SolverStatus::Solved` is accepted.
pub(crate) fn solve(sdp: &SdpData) -> Result<SdpOptimum, LmiError> {
    let n = sdp.a.nrows();
    let m = sdp.b.ncols();
    let v = Vars::new(n);
    let (a, b, c, pi) = (&sdp.a, &sdp.b, &sdp.c, &sdp.pi);
    let mut k = ConeRows::default();

    // Decay: −(A Q + Q Aᵀ + B Y + Yᵀ Bᵀ + 2 (α + η) Q) − δ I ⪰ 0.
    let f = k.block(n);
    for col in 0..n {
        for row in 0..=col {
            for j in 0..n {
                // (A Q)_{row,col} = Σ_j A_{row,j} Q_{j,col}; (Q Aᵀ)_{row,col} = Σ_j Q_{row,j} A_{col,j}.
                k.coef(f, row, col, v.q(j, col), -a[(row, j)]);
                k.coef(f, row, col, v.q(row, j), -a[(col, j)]);
            }
            for l in 0..m {
                // (B Y)_{row,col} = Σ_l B_{row,l} Y_{l,col}; (Yᵀ Bᵀ)_{row,col} = Σ_l Y_{l,row} B_{col,l}.
                k.coef(f, row, col, v.y(l, col), -b[(row, l)]);
                k.coef(f, row, col, v.y(l, row), -b[(col, l)]);
            }
            k.coef(f, row, col, v.q(row, col), -2.0 * sdp.alpha);
            if row == col {
                k.constant(f, row, col, -sdp.delta);
            }
        }
    }

    common_blocks(
        &mut k,
        &v,
        sdp.budget_y,
        sdp.budget_u,
        c,
        pi,
        sdp.epsilon,
        m,
    );
    solve_rows(k, &v, m)
}

/// The blocks the continuous (DESIGN.md §2.1) and sampled (§4.2) programs share: output
/// `b_y² I − C Q Cᵀ ⪰ 0`, input `[b_u² I, Y; Yᵀ, Q] ⪰ 0`, cover and floor
/// `Q − τ Π Πᵀ − ε I ⪰ 0`, and `τ ≥ 0`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn common_blocks(
    k: &mut ConeRows,
    v: &Vars,
    budget_y: f64,
    budget_u: f64,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    epsilon: f64,
    m: usize,
) {
    let n = v.n;
    let ny = c.nrows();
    // Output: b_y² I − C Q Cᵀ ⪰ 0.
    let f = k.block(ny);
    for col in 0..ny {
        for row in 0..=col {
            for i in 0..n {
                for j in 0..n {
                    k.coef(f, row, col, v.q(i, j), -c[(row, i)] * c[(col, j)]);
                }
            }
            if row == col {
                k.constant(f, row, col, budget_y * budget_y);
            }
        }
    }

    // Input: [b_u² I, Y; Yᵀ, Q] ⪰ 0.
    let f = k.block(m + n);
    for l in 0..m {
        k.constant(f, l, l, budget_u * budget_u);
        for j in 0..n {
            k.coef(f, l, m + j, v.y(l, j), 1.0);
        }
    }
    for col in 0..n {
        for row in 0..=col {
            k.coef(f, m + row, m + col, v.q(row, col), 1.0);
        }
    }

    // Cover and floor in one block: Q − τ Π Πᵀ − ε I ⪰ 0. It implies both `Q ⪰ τ ΠΠᵀ` and
    // `Q ⪰ ε I`, and costs the covered disk nothing: 1/λmax(Πᵀ Q⁻¹ Π) ≥ τ + ε·(…) ≥ τ.
    let f = k.block(n);
    let ppt = pi * pi.transpose();
    for col in 0..n {
        for row in 0..=col {
            k.coef(f, row, col, v.q(row, col), 1.0);
            k.coef(f, row, col, v.tau(m), -ppt[(row, col)]);
            if row == col {
                k.constant(f, row, col, -epsilon);
            }
        }
    }

    // τ ≥ 0: without it an infeasible floor would show up as a "solved" negative τ.
    let row = k.b.len();
    k.b.push(0.0);
    k.cones.push(SupportedConeT::NonnegativeConeT(1));
    k.rows.push(row);
    k.cols.push(v.tau(m));
    k.vals.push(-1.0);
}

/// Solves `max τ` over the assembled rows; only `SolverStatus::Solved` is accepted.
pub(crate) fn solve_rows(k: ConeRows, v: &Vars, m: usize) -> Result<SdpOptimum, LmiError> {
    let n = v.n;
    let nvars = v.tau(m) + 1;
    // A sequential OpenBLAS build is not thread-safe: solve one SDP at a time then.
    let _serial = single_threaded_blas().then(|| {
        SEQUENTIAL_BLAS_LOCK
            .lock()
            .unwrap_or_else(|e| e.into_inner())
    });
    let nrows = k.b.len();
    let amat = CscMatrix::new_from_triplets(nrows, nvars, k.rows, k.cols, k.vals);
    let pmat = CscMatrix::zeros((nvars, nvars));
    let mut cost = vec![0.0; nvars];
    cost[v.tau(m)] = -1.0;
    // Clarabel with its defaults first; on an inaccurate ending (not on a certificate of
    // infeasibility) once more without equilibration, which rescues most of those.
    let out = crate::solve::with_retry(&pmat, &cost, &amat, &k.b, &k.cones, Policy::TUBE_SDP)
        .map_err(LmiError::Setup)?;
    let (iterations, solve_time) = (out.iterations(), out.solve_time());
    match out.x {
        Some(x) => {
            let q = DMatrix::from_fn(n, n, |i, j| x[v.q(i, j)]);
            let y = DMatrix::from_fn(m, n, |l, j| x[v.y(l, j)]);
            Ok(SdpOptimum {
                q,
                y,
                tau: x[v.tau(m)],
                iterations,
                solve_time,
            })
        }
        None => {
            let statuses: Vec<String> = out
                .attempts
                .iter()
                .map(|a| {
                    if a.status == SolverStatus::Solved {
                        "Solved with a non-finite solution".to_string()
                    } else {
                        format!("{:?}", a.status)
                    }
                })
                .collect();
            Err(LmiError::Solver {
                status: statuses.join("; without equilibration: "),
                iterations,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_index_is_column_by_column() {
        let order: Vec<usize> = (0..3)
            .flat_map(|j| (0..=j).map(move |i| tri(i, j)))
            .collect();
        assert_eq!(order, vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(tri(1, 2), 4);
    }
}
