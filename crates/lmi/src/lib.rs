//! `playsafe-lmi`: the tube synthesis SDP of DESIGN.md §2.1 on Clarabel's PSD cones, and the
//! search over the decay rate `α`.
//!
//! For a linear core `dq/dt = A q + c + B ω`, `y = C q` (DESIGN.md §2) and the offset map `Π`
//! (`e(0) = Π δ`), [`solve_tube`] solves, in `Q = P⁻¹`, `Y = K Q` and with `r_0 = 1`,
//!
//! ```text
//! maximize τ  s.t.  −(A Q + Q Aᵀ + B Y + Yᵀ Bᵀ + 2 (α + η) Q) − δ I ⪰ 0  (decay, tightened)
//!                   ρ_y² I − C Q Cᵀ ⪰ 0                             (output clearance)
//!                   [ρ_u² I, Y; Yᵀ, Q] ⪰ 0                          (input margin)
//!                   Q − τ Π Πᵀ − ε I ⪰ 0,  τ ≥ 0                    (covered disk, Q ≻ 0)
//! ```
//!
//! and returns `K = Y Q⁻¹`, `P = Q⁻¹` with the gains `σ_y² = λmax(C P⁻¹ Cᵀ)` and
//! `σ_u² = λmax(K P⁻¹ Kᵀ)` — the projection metric, never the paper's Proposition 3 (DESIGN.md §5,
//! Errata 1). The tube `‖e(t)‖_P ≤ e^{−αt}` then keeps `‖C e‖ ≤ σ_y e^{−αt} ≤ ρ_y e^{−αt}` and
//! `‖K e‖ ≤ σ_u e^{−αt} ≤ ρ_u e^{−αt}`.
//!
//! **Margins for exact re-checking** (DESIGN.md §2.1, §4). The returned floats are re-verified in
//! exact rational arithmetic, so the synthesis leaves room:
//! * the decay LMI is tightened by `2η Q + δ I` (see [`DECAY_TIGHTENING`] and
//!   [`DECAY_FLOOR_TIGHTENING`]), which in the certificate's form becomes
//!   `−((A+BK)ᵀP + P(A+BK) + 2αP) ⪰ 2η P + (δ − r) P²` for a solver residual `r ≪ δ`: a margin
//!   relative to `P` whatever the tube's size, plus one that covers the residual in the tube's
//!   thin directions (where `P` is large and the relative margin alone is too small);
//! * the budgets are solved as `ρ (1 − BUDGET_TIGHTENING)`, so that the gains claimed with the
//!   relative inflation [`verify::SIGMA_INFLATION`] still fit the true budgets;
//! * the returned `P`, `K`, `σ_y`, `σ_u`, `τ` are then verified in f64 with explicit error bounds
//!   ([`verify::check_tube`]); a tube that fails is never returned.
//!
//! [`sdp_data`] gives the exact normalised SDP that [`solve_tube_with`] hands to Clarabel
//! ([`SdpData`]), and [`solve_sdp`] solves it alone (e.g. for a baseline against another
//! modelling tool).
//!
//! [`solve_sampled`] is the sampled-data program of DESIGN.md §4.2 (module `sampled`): the
//! discrete contraction LMI with a disturbance-gain bound.
//!
//! [`best_tube`] searches `α` (grid, then golden-section around the best grid point; the objective
//! is not concave in `α`).

#![warn(missing_docs)]

// Clarabel's SDP support needs BLAS/LAPACK symbols; `openblas-src` (feature "system") provides the
// link directives. Clarabel already pulls it in through `blas-src`, this keeps it explicit.
use openblas_src as _;

mod axes;
mod normalise;
mod sampled;
mod sdp;
mod search;
pub mod solve;
mod synth;
pub mod verify;

pub use normalise::{sdp_data, solve_sdp};
pub use sampled::{solve_sampled, SampledProblem, SampledTube, SAMPLED_TIGHTENING};
pub use sdp::{SdpData, SdpOptimum};
pub use search::{best_tube, AlphaSearch, SearchReport};
pub use verify::{check_tube, claimed_gain, ellipsoid_gain, TubeCheck};

use nalgebra::DMatrix;

/// Relative tightening of the decay LMI (DESIGN.md §2.1, "tighten LMIs by a small multiple of
/// I"): the LMI is imposed at the rate `α + η`, i.e. `−(A Q + Q Aᵀ + B Y + Yᵀ Bᵀ + 2αQ) ⪰ 2η Q`,
/// with `η = DECAY_TIGHTENING · (‖A‖₂ + 2α + ‖B‖₂ (ρ_u/ρ_y) √λmax(C Cᵀ))`, the rate scale of
/// the LMI's terms when `C Q Cᵀ ⪯ ρ_y² I` and `Yᵀ Y ⪯ ρ_u² Q`. Being a multiple of `Q`, it costs `τ`
/// the same small relative amount (`≈ 2η |d ln τ/dα|`, a few 1e-6) however small the tube is,
/// and it becomes `⪰ 2η P` in the certificate's form.
pub const DECAY_TIGHTENING: f64 = 1e-6;

/// Absolute part of the decay tightening, `δ I` on top of `2η Q`: in the normalised units of a
/// solve (`Q = ρ_y² Q̃`, `Y = ρ_y ρ_u Ỹ`, `B̃ = (ρ_u/ρ_y) B`),
/// `δ = DECAY_FLOOR_TIGHTENING · (‖A‖₂ + 2α + ‖B̃‖₂/√s) · s`, `s = 1/λmax(C Cᵀ)`: about 50× the
/// LMI residual Clarabel leaves at its default tolerances. In the directions where `Q` is small,
/// `2ηQ` alone can fall below that residual, which `P = Q⁻¹` then magnifies; `δ` covers it. It
/// costs `τ` a relative ~`1e-7 ρ_y²/τ` (and Clarabel's absolute gap tolerance another
/// `1e-8 ρ_y²/τ`): negligible unless the tube is far smaller than the output budget.
pub const DECAY_FLOOR_TIGHTENING: f64 = 1e-7;

/// Relative tightening of both budgets in the SDP: it is solved with `ρ (1 − 2e-6)`, which leaves
/// room for the claimed gains' inflation [`verify::SIGMA_INFLATION`] (1e-6) and, beyond it, 1e-6
/// for the solver's residuals (≈ 1e-8) and rounding. It costs `τ` a relative ≤ 4e-6.
pub const BUDGET_TIGHTENING: f64 = 2e-6;

/// Lower bound `Q ⪰ ε I` relative to the output scale `1/λmax(C Cᵀ)` in normalised units.
pub const Q_FLOOR: f64 = 1e-6;

/// Relative shrink of the reported `τ` below `1/λmax(Πᵀ P Π)`, covering f64 eigenvalue error.
pub const TAU_SHRINK: f64 = 1e-8;

/// One tube synthesis problem (DESIGN.md §2.1) at a fixed decay rate.
#[derive(Clone, Copy, Debug)]
pub struct TubeProblem<'a> {
    /// `A`, `N × N`.
    pub a: &'a DMatrix<f64>,
    /// `B`, `N × m`.
    pub b: &'a DMatrix<f64>,
    /// `C`, `n_y × N` (`n_y = m` for the paper's plants).
    pub c: &'a DMatrix<f64>,
    /// `Π`, `N × p`: the initial error is `e(0) = Π δ` for an initial offset `δ ∈ R^p`.
    pub pi: &'a DMatrix<f64>,
    /// The decay rate `α ≥ 0` of `‖e‖_P`.
    pub alpha: f64,
    /// The output budget `ρ_y(α) > 0` (clearance, DESIGN.md §2.1).
    pub rho_y: f64,
    /// The input budget `ρ_u(α) > 0` (input margin, DESIGN.md §2.1).
    pub rho_u: f64,
}

/// A certified tube (DESIGN.md §2): with `r_0 = 1`, `‖e(t)‖_P ≤ e^{−αt}`,
/// `‖C e‖ ≤ σ_y e^{−αt}`, `‖K e‖ ≤ σ_u e^{−αt}`.
#[derive(Clone, Debug)]
pub struct Tube {
    /// The decay rate `α` (exactly the f64 the problem was solved for).
    pub alpha: f64,
    /// The feedback gain `K`, `m × N` (`ω = ω* + K e`).
    pub k: DMatrix<f64>,
    /// The metric `P ≻ 0`, `N × N`, exactly symmetric.
    pub p: DMatrix<f64>,
    /// `Q ⪰ τ Π Πᵀ`: the covered offset set `{δ : ‖Π δ‖_P ≤ 1}` contains the disk of radius
    /// `√τ`. Reported as `(1 − TAU_SHRINK) / λmax(Πᵀ P Π)` for the returned `P`.
    pub tau: f64,
    /// The claimed output gain, `≥ sqrt(λmax(C P⁻¹ Cᵀ))` with margin, `≤ ρ_y`.
    pub sigma_y: f64,
    /// The claimed input gain, `≥ sqrt(λmax(K P⁻¹ Kᵀ))` with margin, `≤ ρ_u`.
    pub sigma_u: f64,
    /// The output budget the tube was synthesised for.
    pub rho_y: f64,
    /// The input budget the tube was synthesised for.
    pub rho_u: f64,
    /// Clarabel's interior-point iterations.
    pub iterations: u32,
    /// Clarabel's solve time in seconds.
    pub solve_time: f64,
    /// The f64 verification margins of the returned numbers.
    pub check: TubeCheck,
}

/// Why no tube was returned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LmiError {
    /// Matrix dimensions do not fit together.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A NaN or infinite input.
    #[error("non-finite input: {0}")]
    NonFinite(String),
    /// A scalar parameter outside its range (`α ≥ 0`, `ρ_y, ρ_u > 0`).
    #[error("invalid parameter {name} = {value}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// Clarabel rejected the problem data or settings.
    #[error("Clarabel rejected the problem: {0}")]
    Setup(String),
    /// Any Clarabel status other than `Solved` (never "almost solved", DESIGN.md §2.1).
    #[error("the tube SDP was not solved: Clarabel status {status} after {iterations} iterations")]
    Solver {
        /// Clarabel's status, e.g. `PrimalInfeasible`, `AlmostSolved`, `MaxIterations`.
        status: String,
        /// Iterations used.
        iterations: u32,
    },
    /// The solver's answer failed the f64 verification of `P`, `K`, `σ_y`, `σ_u` or `τ`.
    #[error("tube verification failed: {0}")]
    Verification(String),
    /// The caller's budgets admit no tube at this `α`.
    #[error("no budgets at α = {alpha}")]
    NoBudget {
        /// The decay rate.
        alpha: f64,
    },
    /// The α search settings are unusable.
    #[error("invalid α search: {0}")]
    InvalidSearch(String),
    /// No α of the search gave a tube.
    #[error("no α among {evaluated} evaluated gave a tube; last failure: {last}")]
    NoFeasibleAlpha {
        /// Number of α values evaluated.
        evaluated: usize,
        /// The last failure, rendered.
        last: String,
    },
}

/// Checks dimensions and finiteness of the core `(A, B, C, Π)`.
pub(crate) fn validate_core(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
) -> Result<(), LmiError> {
    let n = a.nrows();
    let dims = format!(
        "A {}×{}, B {}×{}, C {}×{}, Π {}×{}",
        a.nrows(),
        a.ncols(),
        b.nrows(),
        b.ncols(),
        c.nrows(),
        c.ncols(),
        pi.nrows(),
        pi.ncols()
    );
    let ok = n >= 1
        && a.ncols() == n
        && b.nrows() == n
        && b.ncols() >= 1
        && c.ncols() == n
        && c.nrows() >= 1
        && pi.nrows() == n
        && pi.ncols() >= 1;
    if !ok {
        return Err(LmiError::Dimension(dims));
    }
    for (name, m) in [("A", a), ("B", b), ("C", c), ("Π", pi)] {
        if m.iter().any(|v| !v.is_finite()) {
            return Err(LmiError::NonFinite(format!(
                "{name} has a NaN or infinite entry"
            )));
        }
    }
    Ok(())
}

/// Checks `α ≥ 0`, `ρ_y > 0`, `ρ_u > 0`, all finite.
pub(crate) fn validate_scalars(alpha: f64, rho_y: f64, rho_u: f64) -> Result<(), LmiError> {
    for (name, v) in [("α", alpha), ("ρ_y", rho_y), ("ρ_u", rho_u)] {
        if !v.is_finite() {
            return Err(LmiError::NonFinite(format!("{name} = {v}")));
        }
    }
    if !(alpha >= 0.0) {
        return Err(LmiError::InvalidParameter {
            name: "α",
            value: alpha,
        });
    }
    for (name, v) in [("ρ_y", rho_y), ("ρ_u", rho_u)] {
        if !(v > 0.0) {
            return Err(LmiError::InvalidParameter { name, value: v });
        }
    }
    Ok(())
}

/// Solves the synthesis SDP of DESIGN.md §2.1 at the problem's `α` and returns a tube whose
/// `P`, `K`, `σ_y`, `σ_u`, `τ` passed the f64 verification [`verify::check_tube`].
///
/// Errors: bad dimensions or non-finite data, `α < 0`, `ρ ≤ 0`, any Clarabel status other than
/// `Solved`, or a solution that fails verification.
pub fn solve_tube(problem: &TubeProblem) -> Result<Tube, LmiError> {
    solve_tube_with(problem, &SolveOptions::default())
}

/// Options of [`solve_tube_with`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SolveOptions {
    /// Solve cores made of `g` identical, uncoupled axes with one input, output and offset each
    /// (both paper plants, states by axis or interleaved) as one axis; default `true`. Exact:
    /// the SDP is invariant under orthogonal mixing of the axes, so it has an optimum
    /// `Q = I_g ⊗ Q₁`, `Y = I_g ⊗ Y₁`, and the one-axis SDP has the same optimum (~6× faster
    /// for the paper's cores). The tube is verified on the full core either way.
    pub reduce_axes: bool,
}

impl Default for SolveOptions {
    /// Axis reduction on.
    fn default() -> Self {
        Self { reduce_axes: true }
    }
}

/// [`solve_tube`] with options (DESIGN.md §2.1).
pub fn solve_tube_with(problem: &TubeProblem, options: &SolveOptions) -> Result<Tube, LmiError> {
    validate_core(problem.a, problem.b, problem.c, problem.pi)?;
    validate_scalars(problem.alpha, problem.rho_y, problem.rho_u)?;
    synth::solve(problem, options)
}
