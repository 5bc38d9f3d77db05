//! Floating-point verification of a tube, in the form the exact checker uses (DESIGN.md §2, §4).
//!
//! Every test here is on the numbers a certificate carries — `P`, `K`, `α`, the claimed `σ_y`,
//! `σ_u` — never on the solver's `Q`, `Y`: the checker re-derives everything from `P` and `K`.
//! A matrix `M` is accepted as positive definite when, after the congruence `S = D^{-1/2} M D^{-1/2}`
//! with `D = diag(M)` (which preserves inertia), the smallest eigenvalue of `S` exceeds a
//! rigorous-in-spirit bound on everything f64 could have got wrong: the rounding of forming `M`
//! (an elementwise bound supplied by the caller), the rounding of the scaling, and the backward
//! error of the symmetric eigensolver — times a safety factor. So a matrix that passes here is
//! positive definite in exact arithmetic too, which is what the rational checker verifies.

use nalgebra::{Cholesky, DMatrix, SymmetricEigen};

use crate::{LmiError, Tube};

/// Relative inflation of the claimed gains: `σ_claimed = σ (1 + 1e-6)` (DESIGN.md §2.1, "shrink
/// radii by a relative 1e-6"). It makes `[σ² I, C; Cᵀ, P] ≻ 0` strict with a margin of about
/// `2e-6` relative, far above f64 rounding.
pub const SIGMA_INFLATION: f64 = 1e-6;

/// Safety factor between the diagonally scaled smallest eigenvalue and the f64 error bound.
const SAFETY: f64 = 16.0;

/// Smallest accepted relative margin (diagonally scaled smallest eigenvalue) of every positive
/// definiteness test, on top of the error bounds: keeps the certificate robust against the
/// checker's model differing from ours in the last bits (e.g. `0.1` read as `1/10`).
pub const MIN_RELATIVE_MARGIN: f64 = 1e-12;

/// The gain a certificate claims for an exact gain `sigma`: `σ (1 + SIGMA_INFLATION)`, plus the
/// smallest normal float so that a zero gain is claimed as a (harmless) positive number.
pub fn claimed_gain(sigma: f64) -> f64 {
    sigma * (1.0 + SIGMA_INFLATION) + f64::MIN_POSITIVE
}

/// `sqrt(λmax(M P⁻¹ Mᵀ))`, the largest `‖M e‖` over the ellipsoid `{eᵀ P e ≤ 1}`.
///
/// With `M = C` this is the output gain `σ_y` of DESIGN.md §2 — the projection metric
/// `(C P⁻¹ Cᵀ)⁻¹`, **not** the paper's `C P Cᵀ` (Proposition 3 is false, DESIGN.md §5 Errata 1);
/// with `M = K` it is the input gain `σ_u`. Computed through the Cholesky factor of `P`
/// (`M P⁻¹ Mᵀ = (L⁻¹ Mᵀ)ᵀ (L⁻¹ Mᵀ)`), so no explicit inverse is formed.
pub fn ellipsoid_gain(p: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<f64, LmiError> {
    if !p.is_square() || m.ncols() != p.nrows() {
        return Err(LmiError::Dimension(format!(
            "gain of a {}×{} map over a {}×{} metric",
            m.nrows(),
            m.ncols(),
            p.nrows(),
            p.ncols()
        )));
    }
    if p.iter().chain(m.iter()).any(|v| !v.is_finite()) {
        return Err(LmiError::NonFinite("gain: P or the map".into()));
    }
    let chol = Cholesky::new(p.clone())
        .ok_or_else(|| LmiError::Verification("P is not positive definite".into()))?;
    let w = chol
        .l()
        .solve_lower_triangular(&m.transpose())
        .ok_or_else(|| LmiError::Verification("singular Cholesky factor of P".into()))?;
    let g = w.transpose() * &w;
    Ok(lambda_max(&g).max(0.0).sqrt())
}

/// The largest eigenvalue of a symmetric matrix (`0` for an empty one).
pub(crate) fn lambda_max(m: &DMatrix<f64>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    let s = symmetrised(m);
    SymmetricEigen::new(s).eigenvalues.max()
}

/// `(M + Mᵀ)/2`.
pub(crate) fn symmetrised(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Certifies `M ≻ 0` for the exact matrix `M_true` with `|M_true − m| ≤ err` elementwise.
///
/// Returns the relative margin (the smallest eigenvalue of the unit-diagonal scaling of `m`) or
/// a description of why it could not be certified.
pub fn psd_margin(m: &DMatrix<f64>, err: &DMatrix<f64>) -> Result<f64, String> {
    let n = m.nrows();
    if !m.is_square() || err.shape() != m.shape() || n == 0 {
        return Err("shape mismatch".into());
    }
    if m.iter().chain(err.iter()).any(|v| !v.is_finite()) {
        return Err("non-finite entries".into());
    }
    let mut s = DMatrix::zeros(n, n);
    let mut d = vec![0.0; n];
    for i in 0..n {
        let mii = m[(i, i)];
        if !(mii - err[(i, i)] > 0.0) {
            return Err(format!(
                "diagonal entry {i} is {mii:e} (bound {:e})",
                err[(i, i)]
            ));
        }
        d[i] = 1.0 / mii.sqrt();
    }
    let mut err_scaled = 0.0;
    for j in 0..n {
        for i in 0..n {
            // Symmetrise exactly: a certificate stores a symmetric matrix.
            let mij = 0.5 * (m[(i, j)] + m[(j, i)]);
            let asym = 0.5 * (m[(i, j)] - m[(j, i)]).abs();
            s[(i, j)] = d[i] * mij * d[j];
            let e = d[i] * (err[(i, j)].max(err[(j, i)]) + asym) * d[j];
            err_scaled += e * e;
        }
    }
    let err_scaled = err_scaled.sqrt();
    let s_norm = s.norm();
    // Rounding of the scaling (a few ulps per entry) and the backward error of the QR-based
    // symmetric eigensolver (a modest multiple of n·ε·‖S‖).
    let eig_err = (4.0 + 16.0 * n as f64) * f64::EPSILON * s_norm;
    let lmin = SymmetricEigen::new(s).eigenvalues.min();
    let need = SAFETY * (err_scaled + eig_err) + MIN_RELATIVE_MARGIN;
    if lmin > need {
        Ok(lmin)
    } else {
        Err(format!(
            "smallest scaled eigenvalue {lmin:e} does not exceed the error bound {need:e}"
        ))
    }
}

/// `−((A+BK)ᵀ P + P (A+BK) + 2 α P)` in f64 and an elementwise bound on its rounding error
/// relative to the exact value the checker computes from the same floats (DESIGN.md §4).
pub fn decay_matrix(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    p: &DMatrix<f64>,
    alpha: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let m = b.ncols();
    let acl = a + b * k;
    let w = acl.transpose() * p;
    let mut mat = -(&w + w.transpose() + p * (2.0 * alpha));
    mat = symmetrised(&mat);
    let abs_acl = a.abs() + b.abs() * k.abs();
    let g = abs_acl.transpose() * p.abs();
    let gamma = (n + m + 8) as f64 * f64::EPSILON;
    let err = (&g + g.transpose() + p.abs() * (2.0 * alpha)) * gamma;
    (mat, err)
}

/// `[s² I, M; Mᵀ, P]` and its rounding bound (only the `s²` diagonal is rounded).
fn gain_block(p: &DMatrix<f64>, map: &DMatrix<f64>, s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (r, n) = map.shape();
    let mut blk = DMatrix::zeros(r + n, r + n);
    let mut err = DMatrix::zeros(r + n, r + n);
    let s2 = s * s;
    for i in 0..r {
        blk[(i, i)] = s2;
        err[(i, i)] = f64::EPSILON * s2;
        for j in 0..n {
            blk[(i, r + j)] = map[(i, j)];
            blk[(r + j, i)] = map[(i, j)];
        }
    }
    blk.view_mut((r, r), (n, n)).copy_from(p);
    (blk, err)
}

/// Margins of a verified tube (each a diagonally scaled smallest eigenvalue; all positive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeCheck {
    /// `P ≻ 0`.
    pub p: f64,
    /// `−((A+BK)ᵀP + P(A+BK) + 2αP) ≻ 0`.
    pub decay: f64,
    /// `[σ_y² I, C; Cᵀ, P] ≻ 0`.
    pub output: f64,
    /// `[σ_u² I, K; Kᵀ, P] ≻ 0`.
    pub input: f64,
    /// `I/τ − Πᵀ P Π ≻ 0` (the disk of radius √τ of offsets is covered).
    pub cover: f64,
}

/// Verifies every claim of a tube in f64 with error bounds (DESIGN.md §2, §2.1, §4): `P ≻ 0`,
/// the decay LMI, the claimed gains `[σ² I, C; Cᵀ, P] ⪰ 0` (and with `K`), the budgets
/// `σ_y ≤ ρ_y`, `σ_u ≤ ρ_u`, and the covered disk `Πᵀ P Π ⪯ I/τ`.
pub fn check_tube(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    tube: &Tube,
) -> Result<TubeCheck, LmiError> {
    let n = a.nrows();
    if tube.p.shape() != (n, n) || tube.k.shape() != (b.ncols(), n) {
        return Err(LmiError::Dimension(format!(
            "tube with P {:?} and K {:?} for a core of order {n} with {} inputs",
            tube.p.shape(),
            tube.k.shape(),
            b.ncols()
        )));
    }
    let fail = |what: &str, why: String| LmiError::Verification(format!("{what}: {why}"));
    let zeros = DMatrix::zeros(n, n);
    let p_margin = psd_margin(&tube.p, &zeros).map_err(|e| fail("P ≻ 0", e))?;
    let (dm, de) = decay_matrix(a, b, &tube.k, &tube.p, tube.alpha);
    let decay = psd_margin(&dm, &de).map_err(|e| fail("decay LMI", e))?;
    let (ob, oe) = gain_block(&tube.p, c, tube.sigma_y);
    let output = psd_margin(&ob, &oe).map_err(|e| fail("[σ_y² I, C; Cᵀ, P] ⪰ 0", e))?;
    let (ib, ie) = gain_block(&tube.p, &tube.k, tube.sigma_u);
    let input = psd_margin(&ib, &ie).map_err(|e| fail("[σ_u² I, K; Kᵀ, P] ⪰ 0", e))?;
    if !(tube.sigma_y <= tube.rho_y) || !(tube.sigma_u <= tube.rho_u) {
        return Err(fail(
            "budgets",
            format!(
                "σ_y = {} vs ρ_y = {}, σ_u = {} vs ρ_u = {}",
                tube.sigma_y, tube.rho_y, tube.sigma_u, tube.rho_u
            ),
        ));
    }
    if !(tube.tau > 0.0) || !tube.tau.is_finite() {
        return Err(fail("covered disk", format!("τ = {}", tube.tau)));
    }
    let pp = pi.transpose() * &tube.p * pi;
    let np = pp.nrows();
    let cover_m = DMatrix::identity(np, np) * (1.0 / tube.tau) - &pp;
    let cover_e = (pi.abs().transpose() * tube.p.abs() * pi.abs())
        * ((n + 4) as f64 * f64::EPSILON)
        + DMatrix::identity(np, np) * (f64::EPSILON / tube.tau);
    let cover = psd_margin(&cover_m, &cover_e).map_err(|e| fail("Πᵀ P Π ⪯ I/τ", e))?;
    Ok(TubeCheck {
        p: p_margin,
        decay,
        output,
        input,
        cover,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// DESIGN.md §5 Errata 1: the paper's `sqrt(C P Cᵀ)` claims 1, the true gain is ≈ 2.294.
    #[test]
    fn errata_one_gain() {
        let p = DMatrix::from_row_slice(2, 2, &[1.0, 0.9, 0.9, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let g = ellipsoid_gain(&p, &c).unwrap();
        assert!((g - (1.0f64 / 0.19).sqrt()).abs() < 1e-12, "{g}");
        let paper = (&c * &p * c.transpose())[(0, 0)].sqrt();
        assert!((paper - 1.0).abs() < 1e-15 && g > 2.29);
    }

    #[test]
    fn psd_margin_rejects_indefinite_and_singular() {
        let z = DMatrix::zeros(2, 2);
        let ind = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(psd_margin(&ind, &z).is_err());
        let sing = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        assert!(psd_margin(&sing, &z).is_err());
        let pd = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        assert!((psd_margin(&pd, &z).unwrap() - 0.5).abs() < 1e-12);
        let nan = DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]);
        assert!(psd_margin(&nan, &z).is_err());
    }
}
