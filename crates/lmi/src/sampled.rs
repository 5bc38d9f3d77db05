//! The sampled-data tube SDP of DESIGN.md §4.2: the discrete contraction LMI of the loop that
//! samples every `h` and holds its input, with a bound on the disturbance gain.
//!
//! In `Q = P⁻¹`, `Y = K Q`, with `Φ = Φ(h)`, `Γ = Γ(h)` the exact zero-order-hold flow of the
//! core and `r_0 = 1`:
//!
//! ```text
//! maximize τ  s.t.  [λ² Q, (ΦQ + ΓBY)ᵀ; ΦQ + ΓBY, Q] ⪰ 0     ‖Φ + ΓBK‖_{P→P} ≤ λ
//!                   [g² I, Bᵀ; B, Q] ⪰ 0                     ‖B‖_{2→P} ≤ g   (optional)
//!                   ρ_y² I − C Q Cᵀ ⪰ 0                      output clearance
//!                   [ρ_u² I, Y; Yᵀ, Q] ⪰ 0                   input margin
//!                   Q − τ Π Πᵀ − ε I ⪰ 0,  τ ≥ 0             covered disk
//! ```
//!
//! normalised as the continuous program (module `sdp`: `Q = ρ_y² Q̃`, `Y = ρ_y ρ_u Ỹ`,
//! `B̃ = (ρ_u/ρ_y) B`), where the first block becomes
//! `[λ² Q̃, (ΦQ̃ + ΓB̃Ỹ)ᵀ; ΦQ̃ + ΓB̃Ỹ, Q̃] ⪰ 0` and the second `[ρ_u² g² I, B̃ᵀ; B̃, Q̃] ⪰ 0`.
//! `λ` and `g` are tightened by a relative [`SAMPLED_TIGHTENING`] so that the constants the
//! caller derives from the returned `P`, `K` (and claims in a certificate with margin) are
//! below the targets. The caller (crate `certify`) chooses `λ`, `g` and the budgets from the
//! predicted radius recursion and computes the certificate's constants from `P`, `K`.

use nalgebra::{Cholesky, DMatrix};

use crate::sdp::{common_blocks, solve_rows, ConeRows, Vars};
use crate::verify::{self, claimed_gain, ellipsoid_gain, psd_margin};
use crate::{validate_core, LmiError, BUDGET_TIGHTENING, Q_FLOOR, TAU_SHRINK};

/// Relative tightening of `λ` and `g` in the program (DESIGN.md §2.1's "tighten LMIs").
pub const SAMPLED_TIGHTENING: f64 = 1e-6;

/// One sampled-data tube problem (DESIGN.md §4.2) at a fixed `λ` and disturbance gain.
#[derive(Clone, Copy, Debug)]
pub struct SampledProblem<'a> {
    /// `A`, `N × N` (only to detect identical axes, which are solved as one).
    pub a: &'a DMatrix<f64>,
    /// `B`, `N × m`.
    pub b: &'a DMatrix<f64>,
    /// `C`, `n_y × N`.
    pub c: &'a DMatrix<f64>,
    /// `Π`, `N × p`.
    pub pi: &'a DMatrix<f64>,
    /// `Φ(h) = e^{Ah}`, `N × N`.
    pub phi: &'a DMatrix<f64>,
    /// `Γ(h) B = ∫_0^h e^{As} ds B`, `N × m`.
    pub gamma_b: &'a DMatrix<f64>,
    /// The contraction per sample, `0 < λ ≤ 1`.
    pub lambda: f64,
    /// The bound `g` on `‖B‖_{2→P}` (the disturbance gain), or none.
    pub gain_b: Option<f64>,
    /// The output budget `ρ_y > 0`.
    pub rho_y: f64,
    /// The input budget `ρ_u > 0`.
    pub rho_u: f64,
}

/// The solution of a [`SampledProblem`]: `P`, `K` with the claimed `σ_y`, `σ_u` and the covered
/// `τ` (`{δ : ‖Π δ‖_P ≤ 1}` contains the disk of radius `√τ`), as [`crate::Tube`] without `α`.
#[derive(Clone, Debug)]
pub struct SampledTube {
    /// The feedback gain `K`, `m × N`.
    pub k: DMatrix<f64>,
    /// The metric `P ≻ 0`, exactly symmetric.
    pub p: DMatrix<f64>,
    /// `(1 − TAU_SHRINK) / λmax(Πᵀ P Π)`.
    pub tau: f64,
    /// The claimed output gain `≥ sqrt(λmax(C P⁻¹ Cᵀ))`.
    pub sigma_y: f64,
    /// The claimed input gain `≥ sqrt(λmax(K P⁻¹ Kᵀ))`.
    pub sigma_u: f64,
    /// Clarabel's interior-point iterations.
    pub iterations: u32,
}

/// Solves the sampled-data program at the problem's `λ` and `g` (DESIGN.md §4.2).
///
/// Errors: bad dimensions or non-finite data, `λ ∉ (0, 1]`, `g ≤ 0`, `ρ ≤ 0`, any Clarabel
/// status other than `Solved`, or a `P` that is not positive definite with margin.
pub fn solve_sampled(problem: &SampledProblem) -> Result<SampledTube, LmiError> {
    let &SampledProblem {
        a,
        b,
        c,
        pi,
        phi,
        gamma_b,
        lambda,
        gain_b,
        rho_y,
        rho_u,
    } = problem;
    validate_core(phi, b, c, pi)?;
    let n = phi.nrows();
    let m = b.ncols();
    if gamma_b.shape() != (n, m) {
        return Err(LmiError::Dimension(format!(
            "Γ(h)B is {}×{}, need {n}×{m}",
            gamma_b.nrows(),
            gamma_b.ncols()
        )));
    }
    if gamma_b.iter().any(|v| !v.is_finite()) {
        return Err(LmiError::NonFinite("Γ(h)B".into()));
    }
    for (name, v) in [("λ", lambda), ("ρ_y", rho_y), ("ρ_u", rho_u)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(LmiError::InvalidParameter { name, value: v });
        }
    }
    if lambda > 1.0 {
        return Err(LmiError::InvalidParameter {
            name: "λ",
            value: lambda,
        });
    }
    if let Some(g) = gain_b {
        if !(g.is_finite() && g > 0.0) {
            return Err(LmiError::InvalidParameter {
                name: "g",
                value: g,
            });
        }
    }
    let sb = rho_u / rho_y;
    // Identical uncoupled axes (both paper plants): the program is invariant under orthogonal
    // mixing of the axes (as the continuous one, module `axes`), so its one-axis version has
    // the same optimum; the tube is recovered and verified on the full core.
    let split = crate::axes::split(a, b, c, pi).and_then(|s| {
        let phi1 = s.restrict(phi, true)?;
        let gb1 = s.restrict(gamma_b, false)?;
        Some((s, phi1, gb1))
    });
    let sol = match &split {
        Some((s, phi1, gb1)) => s.expand(program(
            &s.b1, &s.c1, &s.pi1, phi1, gb1, lambda, gain_b, rho_y, rho_u,
        )?),
        None => program(b, c, pi, phi, gamma_b, lambda, gain_b, rho_y, rho_u)?,
    };
    let chol = Cholesky::new(verify::symmetrised(&sol.q))
        .ok_or_else(|| LmiError::Verification("the solver's Q is not positive definite".into()))?;
    let p = verify::symmetrised(&chol.inverse()) / (rho_y * rho_y);
    let kk = chol.solve(&sol.y.transpose()).transpose() * sb;
    if p.iter().chain(kk.iter()).any(|v| !v.is_finite()) {
        return Err(LmiError::Verification("P or K is not finite".into()));
    }
    let err = p.map(|x| 8.0 * f64::EPSILON * x.abs());
    psd_margin(&p, &err).map_err(|e| LmiError::Verification(format!("P ≻ 0: {e}")))?;
    let sigma_y = claimed_gain(ellipsoid_gain(&p, c)?);
    let sigma_u = claimed_gain(ellipsoid_gain(&p, &kk)?);
    let lpp = verify::lambda_max(&(pi.transpose() * &p * pi));
    if !(lpp > 0.0) {
        return Err(LmiError::Verification(format!(
            "Πᵀ P Π has no positive eigenvalue ({lpp:e})"
        )));
    }
    Ok(SampledTube {
        k: kk,
        p,
        tau: (1.0 - TAU_SHRINK) / lpp,
        sigma_y,
        sigma_u,
        iterations: sol.iterations,
    })
}

/// Assembles and solves the normalised program (module docs) for one set of data.
#[allow(clippy::too_many_arguments)]
fn program(
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    phi: &DMatrix<f64>,
    gamma_b: &DMatrix<f64>,
    lambda: f64,
    gain_b: Option<f64>,
    rho_y: f64,
    rho_u: f64,
) -> Result<crate::sdp::SdpOptimum, LmiError> {
    let n = phi.nrows();
    let m = b.ncols();
    let sb = rho_u / rho_y;
    let bn = b * sb;
    let gbn = gamma_b * sb;
    let cc = verify::lambda_max(&(c * c.transpose()));
    let q_scale = if cc > 0.0 { 1.0 / cc } else { 1.0 };
    let tight = 1.0 - BUDGET_TIGHTENING;
    let lt = lambda * (1.0 - SAMPLED_TIGHTENING);
    let v = Vars::new(n);
    let mut k = ConeRows::default();

    // Contraction: [λ² Q̃ − δ I, (ΦQ̃ + ΓB̃Ỹ)ᵀ; ΦQ̃ + ΓB̃Ỹ, Q̃] ⪰ 0.
    let delta = 1e-9 * q_scale;
    let f = k.block(2 * n);
    for col in 0..n {
        for row in 0..=col {
            k.coef(f, row, col, v.q(row, col), lt * lt);
            k.coef(f, n + row, n + col, v.q(row, col), 1.0);
            if row == col {
                k.constant(f, row, col, -delta);
            }
        }
    }
    for i in 0..n {
        for j in 0..n {
            // (ΦQ̃ + ΓB̃Ỹ)_{ij} at (n + i, j): Σ_l Φ_il Q̃_lj + Σ_m (ΓB̃)_im Ỹ_mj.
            for l in 0..n {
                k.coef(f, j, n + i, v.q(l, j), phi[(i, l)]);
            }
            for l in 0..m {
                k.coef(f, j, n + i, v.y(l, j), gbn[(i, l)]);
            }
        }
    }

    // Disturbance gain: [ρ_u² g² I, B̃ᵀ; B̃, Q̃] ⪰ 0.
    if let Some(g) = gain_b {
        let gt = g * (1.0 - SAMPLED_TIGHTENING) * rho_u;
        let f = k.block(m + n);
        for l in 0..m {
            k.constant(f, l, l, gt * gt);
            for i in 0..n {
                k.constant(f, l, m + i, bn[(i, l)]);
            }
        }
        for col in 0..n {
            for row in 0..=col {
                k.coef(f, m + row, m + col, v.q(row, col), 1.0);
            }
        }
    }

    common_blocks(&mut k, &v, tight, tight, c, pi, Q_FLOOR * q_scale, m);
    solve_rows(k, &v, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A double integrator per axis sampled at h: the program is feasible at a λ below 1 and
    /// the returned `P`, `K` contract by `λ` per sample in f64.
    #[test]
    fn double_integrator_contracts_per_sample() {
        let h = 0.02;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let pi = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        let phi = DMatrix::from_row_slice(2, 2, &[1.0, h, 0.0, 1.0]);
        let gamma_b = DMatrix::from_row_slice(2, 1, &[h * h / 2.0, h]);
        let lambda = 0.99;
        let problem = |gain: f64| SampledProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            phi: &phi,
            gamma_b: &gamma_b,
            lambda,
            gain_b: Some(gain),
            rho_y: 0.5,
            rho_u: 2.0,
        };
        let t = solve_sampled(&problem(50.0)).unwrap();
        let m = &phi + &gamma_b * &t.k;
        // λ² P − Mᵀ P M ⪰ 0 (f64, with a tiny tolerance).
        let lmi = &t.p * (lambda * lambda) - m.transpose() * &t.p * &m;
        let eig = nalgebra::SymmetricEigen::new(lmi).eigenvalues.min();
        assert!(eig > -1e-9 * t.p.norm(), "{eig}");
        // ‖B‖_{2→P} ≤ g.
        let g2 = (b.transpose() * &t.p * &b)[(0, 0)];
        assert!(g2.sqrt() <= 50.0, "{}", g2.sqrt());
        assert!(t.tau > 0.0 && t.sigma_y <= 0.5 && t.sigma_u <= 2.0);
        // A stricter disturbance gain costs coverage.
        let t2 = solve_sampled(&problem(10.0)).unwrap();
        assert!(t2.tau <= t.tau * (1.0 + 1e-6));
    }

    /// Two identical axes are solved as one (module `axes`): the same optimum as the full
    /// program, to the solver's accuracy.
    #[test]
    fn the_axis_reduction_keeps_the_optimum() {
        let h = 0.02;
        let mut a = DMatrix::zeros(4, 4);
        let mut phi = DMatrix::identity(4, 4);
        let mut b = DMatrix::zeros(4, 2);
        let mut gb = DMatrix::zeros(4, 2);
        let mut c = DMatrix::zeros(2, 4);
        for ax in 0..2 {
            a[(2 * ax, 2 * ax + 1)] = 1.0;
            phi[(2 * ax, 2 * ax + 1)] = h;
            b[(2 * ax + 1, ax)] = 1.0;
            gb[(2 * ax, ax)] = h * h / 2.0;
            gb[(2 * ax + 1, ax)] = h;
            c[(ax, 2 * ax)] = 1.0;
        }
        let pi = c.transpose();
        let full = program(&b, &c, &pi, &phi, &gb, 0.99, Some(40.0), 0.5, 2.0).unwrap();
        let t = solve_sampled(&SampledProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            phi: &phi,
            gamma_b: &gb,
            lambda: 0.99,
            gain_b: Some(40.0),
            rho_y: 0.5,
            rho_u: 2.0,
        })
        .unwrap();
        let tau_full = full.tau * 0.25; // τ = ρ_y² τ̃
        assert!(
            (t.tau - tau_full).abs() <= 1e-4 * tau_full,
            "{} vs {tau_full}",
            t.tau
        );
        // K couples no axes.
        assert_eq!((t.k[(0, 2)], t.k[(1, 0)]), (0.0, 0.0));
    }

    #[test]
    fn rejects_bad_parameters() {
        let one = DMatrix::from_element(1, 1, 1.0);
        let p = |lambda: f64, rho_y: f64| SampledProblem {
            a: &one,
            b: &one,
            c: &one,
            pi: &one,
            phi: &one,
            gamma_b: &one,
            lambda,
            gain_b: None,
            rho_y,
            rho_u: 1.0,
        };
        assert!(matches!(
            solve_sampled(&p(1.5, 1.0)),
            Err(LmiError::InvalidParameter { name: "λ", .. })
        ));
        assert!(matches!(
            solve_sampled(&p(0.9, -1.0)),
            Err(LmiError::InvalidParameter { name: "ρ_y", .. })
        ));
        assert!(matches!(
            solve_sampled(&p(f64::NAN, 1.0)),
            Err(LmiError::InvalidParameter { .. })
        ));
    }
}
