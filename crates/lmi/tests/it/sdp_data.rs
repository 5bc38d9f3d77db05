//! `sdp_data` / `solve_sdp` (the normalised tube SDP of DESIGN.md §2.1, exported for the CVXPY
//! baseline) agree with `solve_tube_with`, reduced and full, and reject bad data.

use crate::common::rigid_core;
use nalgebra::DMatrix;
use playsafe_lmi::{
    sdp_data, solve_sdp, solve_tube_with, LmiError, SolveOptions, TubeProblem, TAU_SHRINK,
};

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
