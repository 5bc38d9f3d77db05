//! The one place where a [`TubeProblem`] becomes the normalised SDP of DESIGN.md §2.1 (module
//! `sdp`: `Q = ρ_y² Q̃`, `Y = ρ_y ρ_u Ỹ`, `B̃ = (ρ_u/ρ_y) B`, budgets `1 − BUDGET_TIGHTENING`,
//! decay tightened by `η` and `δ`, floor `ε`), optionally reduced to one axis (module `axes`).
//!
//! [`crate::solve_tube_with`] goes through [`normalise`]; [`sdp_data`] and [`solve_sdp`] expose
//! exactly those data and their solve alone, e.g. for a side-by-side baseline with another
//! modelling tool (`benches/cvxpy_baseline.sh` at the repository root).

use nalgebra::DMatrix;

use crate::axes::{self, AxisSplit};
use crate::sdp::{self, SdpData, SdpOptimum};
use crate::verify;
use crate::{
    validate_core, validate_scalars, LmiError, SolveOptions, TubeProblem, BUDGET_TIGHTENING,
    DECAY_FLOOR_TIGHTENING, DECAY_TIGHTENING, Q_FLOOR,
};

/// `‖M‖₂`, the largest singular value.
fn spectral_norm(m: &DMatrix<f64>) -> f64 {
    verify::lambda_max(&(m.transpose() * m)).max(0.0).sqrt()
}

/// The normalised SDP of a validated problem, with what is needed to map its solution back.
pub(crate) struct Normalised {
    /// The data handed to Clarabel (one axis's when `split` is `Some`).
    pub data: SdpData,
    /// The axis split the data were reduced with, if any.
    pub split: Option<AxisSplit>,
    /// `ρ_u/ρ_y`, the scale of `B̃ = (ρ_u/ρ_y) B` and of `K = (ρ_u/ρ_y) Ỹ Q̃⁻¹`.
    pub sb: f64,
}

/// Normalises a validated problem (see the module documentation); on one axis when
/// `options.reduce_axes` and the core splits.
pub(crate) fn normalise(
    problem: &TubeProblem,
    options: &SolveOptions,
) -> Result<Normalised, LmiError> {
    let &TubeProblem {
        a,
        b,
        c,
        pi,
        alpha,
        rho_y,
        rho_u,
    } = problem;
    let sb = rho_u / rho_y;
    let bn = b * sb;
    if !sb.is_finite() || bn.iter().any(|v| !v.is_finite()) {
        return Err(LmiError::NonFinite("ρ_u/ρ_y overflows".into()));
    }
    let cc = verify::lambda_max(&(c * c.transpose()));
    let q_scale = if cc > 0.0 { 1.0 / cc } else { 1.0 };
    // The rate scale of the decay LMI's terms (see `DECAY_TIGHTENING`).
    let rate = spectral_norm(a) + 2.0 * alpha + spectral_norm(&bn) / q_scale.sqrt();
    let rate = if rate > 0.0 { rate } else { 1.0 };
    let tight = 1.0 - BUDGET_TIGHTENING;
    let split = if options.reduce_axes {
        axes::split(a, b, c, pi)
    } else {
        None
    };
    // The same margins either way: ‖A‖₂, ‖B̃‖₂ and λmax(C Cᵀ) are those of one axis.
    let (a, b, c, pi) = match &split {
        Some(s) => (s.a1.clone(), &s.b1 * sb, s.c1.clone(), s.pi1.clone()),
        None => (a.clone(), bn, c.clone(), pi.clone()),
    };
    let data = SdpData {
        a,
        b,
        c,
        pi,
        alpha: alpha + DECAY_TIGHTENING * rate,
        delta: DECAY_FLOOR_TIGHTENING * rate * q_scale,
        epsilon: Q_FLOOR * q_scale,
        budget_y: tight,
        budget_u: tight,
        reduced: split.is_some(),
    };
    Ok(Normalised { data, split, sb })
}

/// The exact normalised SDP (DESIGN.md §2.1; normalisation as in [`SdpData`]) that
/// [`crate::solve_tube_with`] hands to Clarabel for `problem` and `options`: the one-axis data
/// when `options.reduce_axes` is set and the core splits into identical axes, else the full
/// data. Its optimum `τ̃` relates to the tube's covered `τ` by `τ ≈ ρ_y² τ̃`; the tube's `τ` is
/// re-measured from the recovered `P` and is slightly larger, since the floor `ε I` of the cover
/// block also enlarges the covered disk (to `ρ_y² (τ̃ + ε)` when `ΠᵀΠ = I`, as for the paper's
/// plants).
///
/// Errors: those of [`crate::solve_tube_with`]'s input checks (dimensions, non-finite data,
/// `α < 0`, `ρ ≤ 0`, `ρ_u/ρ_y` overflowing).
pub fn sdp_data(problem: &TubeProblem, options: &SolveOptions) -> Result<SdpData, LmiError> {
    validate_core(problem.a, problem.b, problem.c, problem.pi)?;
    validate_scalars(problem.alpha, problem.rho_y, problem.rho_u)?;
    Ok(normalise(problem, options)?.data)
}

/// Assembles `data` into Clarabel's conic form and solves it, exactly as
/// [`crate::solve_tube_with`] does (Clarabel's default tolerances, a retry without
/// equilibration on an inaccurate ending), without recovering or verifying a tube.
///
/// Errors: inconsistent dimensions or non-finite data, any Clarabel status other than `Solved`.
pub fn solve_sdp(data: &SdpData) -> Result<SdpOptimum, LmiError> {
    validate_core(&data.a, &data.b, &data.c, &data.pi)?;
    let scalars = [
        ("alpha", data.alpha),
        ("delta", data.delta),
        ("epsilon", data.epsilon),
        ("budget_y", data.budget_y),
        ("budget_u", data.budget_u),
    ];
    for (name, v) in scalars {
        if !v.is_finite() {
            return Err(LmiError::NonFinite(format!("{name} = {v}")));
        }
    }
    sdp::solve(data)
}
