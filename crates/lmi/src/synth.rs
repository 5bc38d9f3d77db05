//! The synthesis pipeline behind [`crate::solve_tube`] (DESIGN.md §2.1): normalise (module
//! `normalise`), solve the SDP, recover `P = Q⁻¹`, `K = Y Q⁻¹`, claim the gains with margin,
//! verify.

use nalgebra::Cholesky;

use crate::normalise::{normalise, Normalised};
use crate::sdp::{self, SdpOptimum};
use crate::verify::{self, check_tube, claimed_gain, ellipsoid_gain, TubeCheck};
use crate::{LmiError, SolveOptions, Tube, TubeProblem, TAU_SHRINK};

/// Largest factor by which `P` may be scaled up after the solve when a claimed gain exceeds its
/// budget (it should not be needed: the budgets are tightened); beyond it the solve is rejected.
const MAX_RESCALE: f64 = 1e-3;

/// Solves a validated problem, normalised (module `normalise`) with `Q = ρ_y² Q̃`,
/// `Y = ρ_y ρ_u Ỹ`, `B̃ = (ρ_u/ρ_y) B` and budgets 1, on one axis when the core splits (module
/// `axes`).
pub(crate) fn solve(problem: &TubeProblem, options: &SolveOptions) -> Result<Tube, LmiError> {
    let Normalised { data, split, sb } = normalise(problem, options)?;
    let sol = sdp::solve(&data)?;
    let sol = match split {
        Some(s) => s.expand(sol),
        None => sol,
    };
    finish(problem, &sol, sb)
}

/// From the solver's `Q̃`, `Ỹ` to a verified tube: `P = Q̃⁻¹/ρ_y²`, `K = (ρ_u/ρ_y) Ỹ Q̃⁻¹`,
/// claimed gains, covered `τ`, f64 verification.
fn finish(problem: &TubeProblem, sol: &SdpOptimum, sb: f64) -> Result<Tube, LmiError> {
    let &TubeProblem {
        a,
        b,
        c,
        pi,
        alpha,
        rho_y,
        rho_u,
    } = problem;
    let chol = Cholesky::new(verify::symmetrised(&sol.q))
        .ok_or_else(|| LmiError::Verification("the solver's Q is not positive definite".into()))?;
    // (X + Xᵀ)/2 is exactly symmetric in floating point, and so is its elementwise scaling.
    let mut p = verify::symmetrised(&chol.inverse()) / (rho_y * rho_y);
    let k = chol.solve(&sol.y.transpose()).transpose() * sb;
    if p.iter().chain(k.iter()).any(|v| !v.is_finite()) {
        return Err(LmiError::Verification("P or K is not finite".into()));
    }

    // Claimed gains; if one exceeds its budget (it should not), shrink the tube by scaling P.
    let mut rescaled = 1.0;
    let (sigma_y, sigma_u) = loop {
        let sy = claimed_gain(ellipsoid_gain(&p, c)?);
        let su = claimed_gain(ellipsoid_gain(&p, &k)?);
        if sy <= rho_y && su <= rho_u {
            break (sy, su);
        }
        let s = ((sy / rho_y).powi(2)).max((su / rho_u).powi(2)) * (1.0 + 1e-9);
        rescaled *= s;
        if !(rescaled <= 1.0 + MAX_RESCALE) {
            return Err(LmiError::Verification(format!(
                "claimed gains σ_y = {sy}, σ_u = {su} exceed the budgets ρ_y = {rho_y}, \
                 ρ_u = {rho_u}"
            )));
        }
        p *= s;
    };

    let lpp = verify::lambda_max(&(pi.transpose() * &p * pi));
    if !(lpp > 0.0) {
        return Err(LmiError::Verification(format!(
            "Πᵀ P Π has no positive eigenvalue ({lpp:e})"
        )));
    }
    let tau = (1.0 - TAU_SHRINK) / lpp;
    // In exact arithmetic Q ⪰ τ_solver ΠΠᵀ gives 1/λmax(Πᵀ Q⁻¹ Π) ≥ τ_solver; a large shortfall
    // means the solver's Q is not what it claims.
    let solver_tau = sol.tau * rho_y * rho_y / rescaled;
    if !(tau >= 0.99 * solver_tau) {
        return Err(LmiError::Verification(format!(
            "covered τ = {tau:e} is far below the solver's τ = {solver_tau:e}"
        )));
    }
    let mut tube = Tube {
        alpha,
        k,
        p,
        tau,
        sigma_y,
        sigma_u,
        rho_y,
        rho_u,
        iterations: sol.iterations,
        solve_time: sol.solve_time,
        check: TubeCheck {
            p: 0.0,
            decay: 0.0,
            output: 0.0,
            input: 0.0,
            cover: 0.0,
        },
    };
    tube.check = check_tube(a, b, c, pi, &tube)?;
    Ok(tube)
}
