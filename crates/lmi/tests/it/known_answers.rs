//! Known answers of the synthesis SDP (DESIGN.md §2.1), derived by hand, and input/solver errors.

use nalgebra::DMatrix;
use playsafe_lmi::{
    check_tube, ellipsoid_gain, solve_tube, LmiError, Tube, TubeProblem, BUDGET_TIGHTENING,
    DECAY_FLOOR_TIGHTENING, DECAY_TIGHTENING, TAU_SHRINK,
};

fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

fn solve(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    alpha: f64,
    rho_y: f64,
    rho_u: f64,
) -> Result<Tube, LmiError> {
    solve_tube(&TubeProblem {
        a,
        b,
        c,
        pi,
        alpha,
        rho_y,
        rho_u,
    })
}

/// `ẋ = a x + b u`, `C = Π = 1`. With `Q = q`, `Y = y` the SDP reads
/// `2(a+α) q + 2 b y ≤ 0`, `q ≤ ρ_y²`, `y² ≤ ρ_u² q`, `τ ≤ q`. The best `y = −sign(b) ρ_u √q`
/// gives `(a+α) √q ≤ |b| ρ_u`, so `τ* = min(ρ_y², b² ρ_u² / (a+α)²)` for `a + α > 0`, and
/// `τ* = ρ_y²` for `a + α ≤ 0` (then `y = 0` or any small `y` works).
fn scalar_tau(a: f64, b: f64, alpha: f64, rho_y: f64, rho_u: f64) -> f64 {
    let s = a + alpha;
    if s > 0.0 {
        (rho_y * rho_y).min(b * b * rho_u * rho_u / (s * s))
    } else {
        rho_y * rho_y
    }
}

/// The exact optimum of the *tightened* scalar program `solve_tube` solves (see
/// `DECAY_TIGHTENING`, `DECAY_FLOOR_TIGHTENING`, `BUDGET_TIGHTENING`, `TAU_SHRINK`): in
/// normalised units (`q = ρ_y² q̃`, `b̃ = |b| ρ_u/ρ_y`, budgets `β = 1 − BUDGET_TIGHTENING`) the
/// constraints are `2(a + α + η) q̃ − 2 b̃ β √q̃ + δ ≤ 0` and `q̃ ≤ β²`, with
/// `η = DECAY_TIGHTENING r`, `δ = DECAY_FLOOR_TIGHTENING r`, `r = |a| + 2α + b̃`.
fn scalar_tau_tightened(a: f64, b: f64, alpha: f64, rho_y: f64, rho_u: f64) -> f64 {
    let beta = 1.0 - BUDGET_TIGHTENING;
    let bt = (b * rho_u / rho_y).abs();
    let r = a.abs() + 2.0 * alpha + bt;
    let (eta, delta) = (DECAY_TIGHTENING * r, DECAY_FLOOR_TIGHTENING * r);
    let s = a + alpha + eta;
    let q = if s > 0.0 {
        // The larger root in √q̃ of 2 s q̃ − 2 b̃ β √q̃ + δ = 0.
        let x =
            (2.0 * bt * beta + (4.0 * bt * bt * beta * beta - 8.0 * s * delta).sqrt()) / (4.0 * s);
        (x * x).min(beta * beta)
    } else {
        beta * beta
    };
    rho_y * rho_y * q * (1.0 - TAU_SHRINK)
}

fn rel(x: f64, y: f64) -> f64 {
    (x - y).abs() / y.abs()
}

#[test]
fn scalar_system_known_answers() {
    let one = m(1, 1, &[1.0]);
    // (a, b, α, ρ_y, ρ_u): input-bound, output-bound, stable, marginal, negative b, large α.
    let cases = [
        (1.0, 1.0, 0.0, 1.0, 0.5),
        (1.0, 1.0, 0.0, 0.3, 2.0),
        (-1.0, 2.0, 0.5, 0.7, 0.1),
        (-2.0, 1.0, 0.5, 0.4, 0.3),
        (0.0, 1.0, 0.0, 0.25, 1.0),
        (0.5, -3.0, 1.0, 2.0, 0.2),
        (0.2, 0.5, 3.0, 0.05, 0.8),
        (-0.3, 1.0, 0.3, 1.5, 1.0),
    ];
    for (a, b, alpha, ry, ru) in cases {
        let t = solve(&m(1, 1, &[a]), &m(1, 1, &[b]), &one, &one, alpha, ry, ru).unwrap();
        // The untightened answer, to the cost of the margins (≤ ~1e-5 relative) ...
        let want = scalar_tau(a, b, alpha, ry, ru);
        assert!(
            rel(t.tau, want) < 1.5e-5 && t.tau < want,
            "a={a} b={b} α={alpha} ρ=({ry},{ru}): τ = {} vs {want}",
            t.tau
        );
        // ... and the tightened program's answer to the solver's accuracy.
        let exact = scalar_tau_tightened(a, b, alpha, ry, ru);
        assert!(
            rel(t.tau, exact) < 1e-7,
            "a={a} b={b} α={alpha} ρ=({ry},{ru}): τ = {} vs tightened {exact}",
            t.tau
        );
        // The gains of a scalar tube: σ_y = 1/√p, σ_u = |k|/√p.
        let p = t.p[(0, 0)];
        assert!(rel(t.sigma_y, 1.0 / p.sqrt()) < 2e-6);
        assert!(rel(t.sigma_u, t.k[(0, 0)].abs() / p.sqrt()) < 2e-6);
        // The decay is at least α: a + b k + α < 0.
        assert!(a + b * t.k[(0, 0)] + alpha < 0.0);
        assert!(t.sigma_y <= ry && t.sigma_u <= ru);
        assert!(t.check.decay > 0.0);
    }
}

/// The decoupled two-axis system (two copies of a scalar system, `C = Π = I₂`) must give the
/// scalar `τ`: the SDP is invariant under the axis swap, so an optimal `Q` may be taken
/// `q I₂`, and the output/input constraints then read as in one axis.
#[test]
fn decoupled_axes_give_the_scalar_answer() {
    for (a, b, alpha, ry, ru) in [(1.0, 1.0, 0.2, 1.0, 0.5), (-0.5, 2.0, 0.7, 0.3, 0.9)] {
        let a2 = m(2, 2, &[a, 0.0, 0.0, a]);
        let b2 = m(2, 2, &[b, 0.0, 0.0, b]);
        let i2 = DMatrix::identity(2, 2);
        let t = solve(&a2, &b2, &i2, &i2, alpha, ry, ru).unwrap();
        let want = scalar_tau(a, b, alpha, ry, ru);
        assert!(rel(t.tau, want) < 1.5e-5, "τ = {} vs {want}", t.tau);
        check_tube(&a2, &b2, &i2, &i2, &t).unwrap();
    }
}

/// Double integrator `p' = v, v' = u`, `y = p`, `Π = e₁`, `α = 0`: `τ* = ρ_y²` whatever `ρ_u`.
///
/// With `Q = [q₁ q₁₂; q₁₂ q₂]`, `Y = [y₁ y₂]` the decay LMI is
/// `[2 q₁₂, q₂ + y₁; q₂ + y₁, 2 y₂] ⪯ 0`. Take `y₁ = −q₂`, small `q₁₂ < 0`, `y₂ < 0`, `q₂ > 0`:
/// then `Y Q⁻¹ Yᵀ ≈ q₂ + y₂²/q₁ → 0` fits any input budget and the covered
/// `τ = q₁ − q₁₂²/q₂ → q₁ = ρ_y²`: only the output budget binds (the supremum is approached by
/// ever slower, flatter tubes, so the margins cost a little more than in the scalar case).
#[test]
fn double_integrator_only_output_binds() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let c = m(1, 2, &[1.0, 0.0]);
    let pi = c.transpose();
    for (ry, ru) in [(0.3, 1.0), (0.3, 0.05), (1.0, 0.2)] {
        let t = solve(&a, &b, &c, &pi, 0.0, ry, ru).unwrap();
        let want = ry * ry;
        assert!(
            rel(t.tau, want) < 1e-4 && t.tau < want,
            "ρ = ({ry}, {ru}): τ = {} vs {want}",
            t.tau
        );
        check_tube(&a, &b, &c, &pi, &t).unwrap();
    }
}

/// With a decay rate the double integrator's input budget binds too: `τ` grows with `ρ_u`.
#[test]
fn double_integrator_with_decay_is_input_limited() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let c = m(1, 2, &[1.0, 0.0]);
    let pi = c.transpose();
    let t1 = solve(&a, &b, &c, &pi, 1.0, 1.0, 0.2).unwrap();
    let t2 = solve(&a, &b, &c, &pi, 1.0, 1.0, 0.4).unwrap();
    assert!(t1.tau < t2.tau && t2.tau < 1.0, "{} {}", t1.tau, t2.tau);
    // Scaling: (ρ_y, ρ_u) → (s ρ_y, s ρ_u) scales τ by s² (the SDP is homogeneous).
    let t3 = solve(&a, &b, &c, &pi, 1.0, 2.0, 0.4).unwrap();
    assert!(rel(t3.tau, 4.0 * t1.tau) < 1e-5, "{} {}", t3.tau, t1.tau);
}

/// DESIGN.md §5 Errata 1: for `P = [1 0.9; 0.9 1]`, `C = [1 0]` the paper's `sqrt(C P Cᵀ)` is 1,
/// but `|y|` reaches `sqrt(C P⁻¹ Cᵀ) = 1/√0.19 ≈ 2.294` on `{qᵀ P q ≤ 1}`.
#[test]
fn errata_one_output_gain_is_the_projection() {
    let p = m(2, 2, &[1.0, 0.9, 0.9, 1.0]);
    let c = m(1, 2, &[1.0, 0.0]);
    let sigma = ellipsoid_gain(&p, &c).unwrap();
    assert!((sigma - 1.0 / 0.19f64.sqrt()).abs() < 1e-12);
    assert!((sigma - 2.294).abs() < 1e-3);
    // Brute force over the boundary: q = L⁻ᵀ (cos θ, sin θ).
    let chol = p.clone().cholesky().unwrap();
    let mut best: f64 = 0.0;
    for i in 0..20000 {
        let th = i as f64 * std::f64::consts::TAU / 20000.0;
        let z = m(2, 1, &[th.cos(), th.sin()]);
        let q = chol.l().transpose().solve_upper_triangular(&z).unwrap();
        best = best.max(q[0].abs());
    }
    assert!((best - sigma).abs() < 1e-6, "{best} vs {sigma}");
    let paper = (&c * &p * c.transpose())[(0, 0)].sqrt();
    assert!(paper < 0.5 * sigma);
    // A tube with this P claims σ_y ≥ the projection gain, never the paper's value: the scalar
    // tube's σ_y already checks 1/√p; here the claimed gain for P must exceed 2.29.
    assert!(playsafe_lmi::claimed_gain(sigma) > 2.29);
}

#[test]
fn input_errors_are_reported() {
    let one = m(1, 1, &[1.0]);
    let a = m(1, 1, &[1.0]);
    let bad = |e: LmiError| {
        matches!(
            e,
            LmiError::InvalidParameter { .. } | LmiError::NonFinite(_) | LmiError::Dimension(_)
        )
    };
    assert!(bad(solve(&a, &one, &one, &one, 0.0, 0.0, 1.0).unwrap_err()));
    assert!(bad(
        solve(&a, &one, &one, &one, 0.0, f64::NAN, 1.0).unwrap_err()
    ));
    assert!(bad(solve(&a, &one, &one, &one, 0.0, 1.0, -1.0).unwrap_err()));
    assert!(bad(solve(&a, &one, &one, &one, -0.1, 1.0, 1.0).unwrap_err()));
    assert!(bad(
        solve(&a, &one, &one, &one, f64::INFINITY, 1.0, 1.0).unwrap_err()
    ));
    let nan = m(1, 1, &[f64::NAN]);
    assert!(bad(
        solve(&nan, &one, &one, &one, 0.0, 1.0, 1.0).unwrap_err()
    ));
    let wide = m(1, 2, &[1.0, 0.0]);
    assert!(bad(
        solve(&a, &wide.transpose(), &one, &one, 0.0, 1.0, 1.0).unwrap_err()
    ));
    assert!(bad(solve(&a, &one, &wide, &one, 0.0, 1.0, 1.0).unwrap_err()));
    let empty = DMatrix::<f64>::zeros(1, 0);
    assert!(bad(
        solve(&a, &one, &one, &empty, 0.0, 1.0, 1.0).unwrap_err()
    ));
    println!(
        "{}",
        solve(&a, &one, &one, &one, 0.0, 0.0, 1.0).unwrap_err()
    );
}

/// Problems Clarabel cannot solve come back as status errors, never as tubes.
#[test]
fn solver_failures_are_errors() {
    let one = m(1, 1, &[1.0]);
    let zero = m(1, 1, &[0.0]);
    // Unstable and uncontrollable: no Q > 0 with 2 a q ≤ −δ.
    let e = solve(&one, &zero, &one, &one, 0.0, 1.0, 1.0).unwrap_err();
    assert!(matches!(e, LmiError::Solver { .. }), "{e}");
    // Stable but Π = 0 and no output: τ unbounded.
    let e = solve(&m(1, 1, &[-1.0]), &one, &zero, &zero, 0.0, 1.0, 1.0).unwrap_err();
    assert!(matches!(e, LmiError::Solver { .. }), "{e}");
    eprintln!("{e}");
}

#[test]
fn budget_tightening_is_small() {
    // The tube is a hair inside the budgets, not at them.
    let one = m(1, 1, &[1.0]);
    let t = solve(&m(1, 1, &[-1.0]), &one, &one, &one, 0.0, 0.5, 10.0).unwrap();
    assert!(t.sigma_y <= 0.5 && t.sigma_y >= 0.5 * (1.0 - 2.0 * BUDGET_TIGHTENING));
}
