//! Property tests: every returned tube satisfies its claims in f64 (plain eigenvalues) and in
//! exact rational arithmetic (DESIGN.md §2.1, §4). Few cases each: an SDP costs ~ms.

use crate::common::{exact_check, quadrotor_chain, rigid_a_exact, rigid_core, rmat};
use nalgebra::{DMatrix, SymmetricEigen};
use playsafe_lmi::{solve_tube, solve_tube_with, LmiError, SolveOptions, Tube, TubeProblem};
use proptest::prelude::*;

fn lmin(m: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new((m + m.transpose()) * 0.5)
        .eigenvalues
        .min()
}

/// The smallest eigenvalue after the congruence with `diag(M)^{-1/2}` (which preserves inertia):
/// the meaningful f64 test for blocks whose entries span many orders of magnitude.
fn scaled_lmin(m: &DMatrix<f64>) -> f64 {
    let d = m.diagonal().map(|x| 1.0 / x.sqrt());
    let s = DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| d[i] * m[(i, j)] * d[j]);
    lmin(&s)
}

fn lmax(m: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new((m + m.transpose()) * 0.5)
        .eigenvalues
        .max()
}

fn block(s: f64, map: &DMatrix<f64>, p: &DMatrix<f64>) -> DMatrix<f64> {
    let (r, n) = map.shape();
    let mut m = DMatrix::zeros(r + n, r + n);
    m.view_mut((0, 0), (r, r))
        .copy_from(&(DMatrix::identity(r, r) * (s * s)));
    m.view_mut((0, r), (r, n)).copy_from(map);
    m.view_mut((r, 0), (n, r)).copy_from(&map.transpose());
    m.view_mut((r, r), (n, n)).copy_from(p);
    m
}

/// The f64 claims of a tube, checked with plain (unscaled) eigenvalues.
fn f64_claims(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    t: &Tube,
) -> Result<(), TestCaseError> {
    let p = &t.p;
    prop_assert!(p == &p.transpose(), "P not symmetric");
    let lp = lmin(p);
    prop_assert!(lp > 0.0, "λmin(P) = {lp}");
    let acl = a + b * &t.k;
    let m = -(acl.transpose() * p + p * &acl + p * (2.0 * t.alpha));
    let lm = lmin(&m);
    prop_assert!(lm > 0.0, "decay λmin = {lm:e}");
    prop_assert!(
        scaled_lmin(&m) > 1e-12,
        "decay scaled λmin = {:e}",
        scaled_lmin(&m)
    );
    prop_assert!(scaled_lmin(&block(t.sigma_y, c, p)) > 1e-12, "output block");
    prop_assert!(
        scaled_lmin(&block(t.sigma_u, &t.k, p)) > 1e-12,
        "input block"
    );
    prop_assert!(t.sigma_y <= t.rho_y && t.sigma_u <= t.rho_u, "budgets");
    let pp = pi.transpose() * p * pi;
    prop_assert!(lmax(&pp) <= 1.0 / t.tau, "ΠᵀPΠ ⪯ I/τ");
    // The claims name the gains: σ² ≥ λmax(M P⁻¹ Mᵀ), computed through the Cholesky factor
    // P = L Lᵀ as λmax(XᵀX) with X = L⁻¹ Mᵀ (a plain inverse is too inaccurate for the
    // ill-conditioned P of random systems).
    let chol = p.clone().cholesky().expect("P ≻ 0");
    let gain = |m: &DMatrix<f64>| {
        let x = chol
            .l()
            .solve_lower_triangular(&m.transpose())
            .expect("L invertible");
        lmax(&(x.transpose() * &x))
    };
    let gy = gain(c);
    let gu = gain(&t.k);
    prop_assert!(
        t.sigma_y.powi(2) >= gy * (1.0 - 1e-9),
        "σ_y² {} vs {gy}",
        t.sigma_y.powi(2)
    );
    prop_assert!(
        t.sigma_u.powi(2) >= gu * (1.0 - 1e-9),
        "σ_u² {} vs {gu}",
        t.sigma_u.powi(2)
    );
    Ok(())
}

fn matrix(r: usize, c: usize, lo: f64, hi: f64) -> impl Strategy<Value = DMatrix<f64>> {
    prop::collection::vec(lo..hi, r * c).prop_map(move |v| DMatrix::from_row_slice(r, c, &v))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// The rigid object's core (exact `A` with `1/10` in the exact re-check), random `α`, `ρ`,
    /// with and without the axis reduction: same `τ`, all claims hold.
    #[test]
    fn rigid_core_tubes_hold(alpha in 0.0..3.0f64, rho_y in 0.02..1.0f64, rho_u in 0.05..2.0f64) {
        let (a, b, c, pi) = rigid_core();
        let problem = TubeProblem { a: &a, b: &b, c: &c, pi: &pi, alpha, rho_y, rho_u };
        let t = solve_tube(&problem).unwrap();
        f64_claims(&a, &b, &c, &pi, &t)?;
        exact_check(&rigid_a_exact(), &b, &c, &pi, &t).map_err(TestCaseError::fail)?;
        let full = solve_tube_with(&problem, &SolveOptions { reduce_axes: false }).unwrap();
        f64_claims(&a, &b, &c, &pi, &full)?;
        exact_check(&rmat(&a), &b, &c, &pi, &full).map_err(TestCaseError::fail)?;
        // Equal up to the solver's tolerances (relative, and absolute 1e-8 in units of ρ_y²).
        let tol = 1e-5 * full.tau + 2e-8 * rho_y * rho_y;
        prop_assert!((t.tau - full.tau).abs() <= tol, "{} vs {}", t.tau, full.tau);
    }

    /// Random single-input systems of order 2 or 3 (stable or not), output the first state.
    #[test]
    fn random_small_systems(
        n in 2usize..4,
        a in matrix(3, 3, -2.0, 2.0),
        b in matrix(3, 1, -1.5, 1.5),
        alpha in 0.0..2.0f64,
        rho_y in 0.05..2.0f64,
        rho_u in 0.05..3.0f64,
    ) {
        let a = a.view((0, 0), (n, n)).into_owned();
        let b = b.view((0, 0), (n, 1)).into_owned();
        let mut c = DMatrix::zeros(1, n);
        c[(0, 0)] = 1.0;
        let pi = c.transpose();
        match solve_tube(&TubeProblem { a: &a, b: &b, c: &c, pi: &pi, alpha, rho_y, rho_u }) {
            Ok(t) => {
                f64_claims(&a, &b, &c, &pi, &t)?;
                exact_check(&rmat(&a), &b, &c, &pi, &t).map_err(TestCaseError::fail)?;
            }
            // Possible for unlucky draws (e.g. nearly unobservable): an error, never a tube.
            Err(e) => prop_assert!(
                matches!(e, LmiError::Solver { .. } | LmiError::Verification(_)),
                "{e}"
            ),
        }
    }

    /// Random coupled 4-state, 2-input systems (no axis structure: the full SDP).
    #[test]
    fn random_coupled_systems(
        a in matrix(4, 4, -1.0, 1.0),
        b in matrix(4, 2, -1.0, 1.0),
        alpha in 0.0..1.5f64,
        rho_y in 0.1..1.0f64,
        rho_u in 0.2..2.0f64,
    ) {
        let c = DMatrix::identity(2, 4);
        let pi = c.transpose();
        match solve_tube(&TubeProblem { a: &a, b: &b, c: &c, pi: &pi, alpha, rho_y, rho_u }) {
            Ok(t) => {
                f64_claims(&a, &b, &c, &pi, &t)?;
                exact_check(&rmat(&a), &b, &c, &pi, &t).map_err(TestCaseError::fail)?;
            }
            Err(e) => prop_assert!(
                matches!(e, LmiError::Solver { .. } | LmiError::Verification(_)),
                "{e}"
            ),
        }
    }
}

/// The quadrotor's flat core (DESIGN.md §2: chain of 4 integrators per axis, interleaved,
/// `N = 8`): tubes hold exactly, with and without the axis reduction.
#[test]
fn quadrotor_chain_tubes_hold() {
    let (a, b, c, pi) = quadrotor_chain();
    for (alpha, rho_y, rho_u) in [(0.0, 0.3, 5.0), (0.5, 0.5, 10.0), (1.0, 0.6, 20.0)] {
        let problem = TubeProblem {
            a: &a,
            b: &b,
            c: &c,
            pi: &pi,
            alpha,
            rho_y,
            rho_u,
        };
        let t = solve_tube(&problem).unwrap();
        let full = solve_tube_with(&problem, &SolveOptions { reduce_axes: false }).unwrap();
        for tube in [&t, &full] {
            f64_claims(&a, &b, &c, &pi, tube).unwrap();
            exact_check(&rmat(&a), &b, &c, &pi, tube).unwrap();
        }
        assert!(
            (t.tau - full.tau).abs() <= 1e-5 * full.tau,
            "{} vs {}",
            t.tau,
            full.tau
        );
    }
}
