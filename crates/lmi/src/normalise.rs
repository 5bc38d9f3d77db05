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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{solve_tube_with, TAU_SHRINK};

    /// The rigid object's core (DESIGN.md §2, eq. (17)), states `(p_x, v_x, p_y, v_y)`.
    fn rigid_core() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let mut a = DMatrix::zeros(4, 4);
        let mut b = DMatrix::zeros(4, 2);
        let mut c = DMatrix::zeros(2, 4);
        for ax in 0..2 {
            a[(2 * ax, 2 * ax + 1)] = 1.0;
            a[(2 * ax + 1, 2 * ax)] = -1.0;
            a[(2 * ax + 1, 2 * ax + 1)] = 0.1;
            b[(2 * ax + 1, ax)] = 1.0;
            c[(ax, 2 * ax)] = 1.0;
        }
        let pi = c.transpose();
        (a, b, c, pi)
    }

    fn rel(x: f64, y: f64) -> f64 {
        (x - y).abs() / y.abs()
    }

    #[test]
    fn solve_sdp_reproduces_solve_tube() {
        let (a, b, c, pi) = rigid_core();
        for (alpha, rho_y, rho_u) in [(0.3, 0.4, 1.5), (0.0, 0.25, 0.6), (1.0, 0.8, 3.0)] {
            let p = TubeProblem {
                a: &a,
                b: &b,
                c: &c,
                pi: &pi,
                alpha,
                rho_y,
                rho_u,
            };
            let mut taus = Vec::new();
            for reduce_axes in [true, false] {
                let o = SolveOptions { reduce_axes };
                let data = sdp_data(&p, &o).unwrap();
                assert_eq!(data.reduced, reduce_axes);
                assert_eq!(data.a.nrows(), if reduce_axes { 2 } else { 4 });
                let opt = solve_sdp(&data).unwrap();
                let tube = solve_tube_with(&p, &o).unwrap();
                assert_eq!(opt.iterations, tube.iterations);
                // The tube's τ is re-measured as (1 − TAU_SHRINK)/λmax(Πᵀ P Π); the cover block
                // `Q̃ ⪰ τ̃ ΠΠᵀ + ε I` with `ΠᵀΠ = I` covers `τ̃ + ε`, not `τ̃`: here ε = 1e-6 is
                // a relative 1e-6/τ̃ of τ̃, the same order as the tolerance, so it is added.
                let covered = (opt.tau + data.epsilon) * rho_y * rho_y * (1.0 - TAU_SHRINK);
                assert!(
                    rel(covered, tube.tau) <= 1e-6,
                    "α = {alpha}, reduce = {reduce_axes}: (τ̃ + ε) ρ_y² = {covered} vs τ = {}",
                    tube.tau
                );
                let scaled = opt.tau * rho_y * rho_y;
                assert!(
                    rel(scaled, tube.tau) <= 1e-6 + data.epsilon / opt.tau,
                    "τ̃ ρ_y² = {scaled} vs τ = {}",
                    tube.tau
                );
                taus.push(opt.tau);
            }
            assert!(rel(taus[0], taus[1]) <= 1e-6, "reduced vs full: {taus:?}");
        }
    }

    #[test]
    fn solve_sdp_rejects_bad_data() {
        let (a, b, c, pi) = rigid_core();
        let p = TubeProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            alpha: 0.3,
            rho_y: 0.4,
            rho_u: 1.5,
        };
        let mut data = sdp_data(&p, &SolveOptions::default()).unwrap();
        data.delta = f64::NAN;
        assert!(matches!(solve_sdp(&data), Err(LmiError::NonFinite(_))));
        data.delta = 1e-7;
        data.b = DMatrix::zeros(3, 1);
        assert!(matches!(solve_sdp(&data), Err(LmiError::Dimension(_))));
        let bad = TubeProblem { rho_y: -1.0, ..p };
        assert!(sdp_data(&bad, &SolveOptions::default()).is_err());
    }
}
