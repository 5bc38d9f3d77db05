//! The α search (DESIGN.md §2.1): grid, then golden-section.

use crate::common::{exact_check, quadrotor_chain, rigid_a_exact, rigid_core};
use playsafe_lmi::{best_tube, solve_tube_with, AlphaSearch, LmiError, SolveOptions, TubeProblem};
use std::time::Instant;

/// Budgets of a nominal whose tightest clearance (0.3) and input margin (0.8) occur at
/// `t = 2 s`, capped by the margins at `t = 0` (0.6 and 1.6):
/// `ρ(α) = min(m₀, m₂ e^{2α})`, the form `min_k margin_k e^{α t_k}` of DESIGN.md §2.1.
fn budgets(alpha: f64) -> Option<(f64, f64)> {
    let g = (2.0 * alpha).exp();
    Some(((0.3 * g).min(0.6), (0.8 * g).min(1.6)))
}

#[test]
fn a_positive_decay_rate_beats_the_paper_tubes() {
    let (a, b, c, pi) = rigid_core();
    let search = AlphaSearch::default();
    let start = Instant::now();
    let (tube, report) = best_tube(&a, &b, &c, &pi, budgets, &search).unwrap();
    let elapsed = start.elapsed().as_secs_f64();
    let (t0, _) = best_tube(&a, &b, &c, &pi, budgets, &AlphaSearch::fixed(0.0)).unwrap();
    eprintln!(
        "α search: {} solves in {:.1} ms ({:.2} ms per solve); best α = {:.4}, τ = {:.5} \
         (α = 0: τ = {:.5})",
        report.solves,
        elapsed * 1e3,
        elapsed * 1e3 / report.solves as f64,
        tube.alpha,
        tube.tau,
        t0.tau
    );
    assert!(tube.alpha > 0.0);
    assert!(tube.tau > 2.0 * t0.tau, "{} vs {}", tube.tau, t0.tau);
    // Every grid point is solved or pruned, then golden-section.
    let grid_solved = search.grid.len() - report.pruned.len();
    assert_eq!(
        report.evaluated.len(),
        grid_solved + search.refine_iterations
    );
    assert_eq!(report.solves, report.evaluated.len());
    // The returned tube is the best evaluated one, and golden-section did not lose the grid's.
    let taus: Vec<f64> = report.evaluated.iter().filter_map(|e| e.1).collect();
    assert!(taus.iter().all(|&t| t <= tube.tau));
    let grid_best = report.evaluated[..grid_solved]
        .iter()
        .filter_map(|e| e.1)
        .fold(0.0, f64::max);
    assert!(tube.tau >= grid_best);
    // Its budgets are the ones at its α, and it re-checks exactly.
    let (ry, ru) = budgets(tube.alpha).unwrap();
    assert_eq!((tube.rho_y, tube.rho_u), (ry, ru));
    exact_check(&rigid_a_exact(), &b, &c, &pi, &tube).unwrap();
}

#[test]
fn fixed_zero_reproduces_the_paper_tubes() {
    let (a, b, c, pi) = rigid_core();
    let (tube, report) = best_tube(&a, &b, &c, &pi, budgets, &AlphaSearch::fixed(0.0)).unwrap();
    assert_eq!(tube.alpha, 0.0);
    assert_eq!(report.evaluated.len(), 1);
    assert_eq!(report.solves, 1);
    // At α = 0 the rigid core's tube is output-bound: τ = ρ_y² (up to the margins).
    assert!((tube.tau - 0.09).abs() < 1e-5 * 0.09, "{}", tube.tau);
    exact_check(&rigid_a_exact(), &b, &c, &pi, &tube).unwrap();
}

/// Mean wall time of `solve_tube_with` over a few solves, and Clarabel's share, in ms.
fn time_solves(problem: &TubeProblem, reduce_axes: bool) -> (f64, f64) {
    let options = SolveOptions { reduce_axes };
    solve_tube_with(problem, &options).unwrap();
    let n = 10;
    let start = Instant::now();
    let clarabel: f64 = (0..n)
        .map(|_| solve_tube_with(problem, &options).unwrap().solve_time)
        .sum();
    (
        start.elapsed().as_secs_f64() / n as f64 * 1e3,
        clarabel / n as f64 * 1e3,
    )
}

#[test]
fn one_solve_timing() {
    let (a, b, c, pi) = rigid_core();
    let rigid = TubeProblem {
        a: &a,
        b: &b,
        c: &c,
        pi: &pi,
        alpha: 0.5,
        rho_y: 0.3,
        rho_u: 0.8,
    };
    let (a8, b8, c8, pi8) = quadrotor_chain();
    let quad = TubeProblem {
        a: &a8,
        b: &b8,
        c: &c8,
        pi: &pi8,
        alpha: 0.5,
        rho_y: 0.3,
        rho_u: 5.0,
    };
    for (name, problem) in [
        ("rigid core, N = 4", &rigid),
        ("quadrotor chain, N = 8", &quad),
    ] {
        for reduce in [true, false] {
            let (wall, clarabel) = time_solves(problem, reduce);
            eprintln!(
                "one solve ({name}, axis reduction {reduce}): {wall:.3} ms wall, \
                 {clarabel:.3} ms in Clarabel"
            );
        }
    }
    let start = Instant::now();
    let quad_budgets = |alpha: f64| {
        let g = (2.0 * alpha).exp();
        Some(((0.3 * g).min(0.6), (5.0 * g).min(10.0)))
    };
    let (tube, report) =
        best_tube(&a8, &b8, &c8, &pi8, quad_budgets, &AlphaSearch::default()).unwrap();
    eprintln!(
        "α search (quadrotor chain): {} solves in {:.1} ms; α = {:.4}, τ = {:.5}",
        report.solves,
        start.elapsed().as_secs_f64() * 1e3,
        tube.alpha,
        tube.tau
    );
}

#[test]
fn missing_budgets_are_skipped() {
    let (a, b, c, pi) = rigid_core();
    let capped = |alpha: f64| if alpha > 0.3 { None } else { budgets(alpha) };
    let (tube, report) = best_tube(&a, &b, &c, &pi, capped, &AlphaSearch::default()).unwrap();
    assert!(tube.alpha <= 0.3);
    for &(alpha, tau) in &report.evaluated {
        assert_eq!(tau.is_none(), alpha > 0.3, "α = {alpha}");
    }
    assert!(report.solves < report.evaluated.len());
}

#[test]
fn search_errors() {
    let (a, b, c, pi) = rigid_core();
    let empty = AlphaSearch {
        grid: vec![],
        ..AlphaSearch::default()
    };
    let bad = |e: LmiError| matches!(e, LmiError::InvalidSearch(_));
    assert!(bad(best_tube(&a, &b, &c, &pi, budgets, &empty).unwrap_err()));
    let nan = AlphaSearch {
        grid: vec![0.0, f64::NAN],
        ..AlphaSearch::default()
    };
    assert!(bad(best_tube(&a, &b, &c, &pi, budgets, &nan).unwrap_err()));
    assert!(bad(best_tube(
        &a,
        &b,
        &c,
        &pi,
        budgets,
        &AlphaSearch::fixed(-1.0)
    )
    .unwrap_err()));
    let none = |_: f64| None;
    let e = best_tube(&a, &b, &c, &pi, none, &AlphaSearch::fixed(0.5)).unwrap_err();
    assert_eq!(e, LmiError::NoBudget { alpha: 0.5 });
    let e = best_tube(&a, &b, &c, &pi, none, &AlphaSearch::default()).unwrap_err();
    assert!(
        matches!(e, LmiError::NoFeasibleAlpha { evaluated: 11, .. }),
        "{e}"
    );
    // Budgets that are invalid (ρ = 0) give errors per α, never tubes.
    let zero = |_: f64| Some((0.0, 1.0));
    let e = best_tube(&a, &b, &c, &pi, zero, &AlphaSearch::default()).unwrap_err();
    assert!(matches!(e, LmiError::NoFeasibleAlpha { .. }), "{e}");
    let e = best_tube(&a, &b, &pi, &pi, budgets, &AlphaSearch::default()).unwrap_err();
    assert!(matches!(e, LmiError::Dimension(_)), "{e}");
}

/// Golden-section refines between the grid neighbours: with a single grid point and a bracket
/// it cannot leave, it does nothing; with a coarse grid it improves on the grid.
#[test]
fn golden_section_refines_a_coarse_grid() {
    let (a, b, c, pi) = rigid_core();
    let coarse = AlphaSearch {
        fixed: None,
        grid: vec![0.0, 1.0, 2.0],
        refine_iterations: 10,
    };
    let (tube, report) = best_tube(&a, &b, &c, &pi, budgets, &coarse).unwrap();
    let grid_best = report.evaluated[..3]
        .iter()
        .filter_map(|e| e.1)
        .fold(0.0, f64::max);
    assert!(tube.tau > grid_best, "{} vs {grid_best}", tube.tau);
    assert!(tube.alpha > 0.0 && tube.alpha < 2.0);
    let single = AlphaSearch {
        fixed: None,
        grid: vec![0.25],
        refine_iterations: 10,
    };
    let (tube, report) = best_tube(&a, &b, &c, &pi, budgets, &single).unwrap();
    assert_eq!((tube.alpha, report.evaluated.len()), (0.25, 1));
}

/// Pruning by `τ ≤ ρ_y(α)² / λmax(CΠ(CΠ)ᵀ)` skips grid points but never changes the winner:
/// the search's best grid τ equals the best of solving every grid point, and every pruned
/// point's true τ is below it.
#[test]
fn pruned_grid_points_cannot_win() {
    let (a, b, c, pi) = rigid_core();
    // The output budget grows fast with α (a tight clearance early on), the input budget is
    // ample: small α are clearance-bound and prunable once a larger α has been solved.
    let steep = |alpha: f64| Some(((0.05 * (4.0 * alpha).exp()).min(0.6), 1.6));
    for budgets in [&steep as &dyn Fn(f64) -> Option<(f64, f64)>, &budgets] {
        let grid = AlphaSearch {
            refine_iterations: 0,
            ..AlphaSearch::default()
        };
        let (tube, report) = best_tube(&a, &b, &c, &pi, budgets, &grid).unwrap();
        let solve = |alpha: f64| {
            let (rho_y, rho_u) = budgets(alpha).unwrap();
            solve_tube_with(
                &TubeProblem {
                    a: &a,
                    b: &b,
                    c: &c,
                    pi: &pi,
                    alpha,
                    rho_y,
                    rho_u,
                },
                &SolveOptions::default(),
            )
            .ok()
            .map(|t| t.tau)
        };
        let all: Vec<Option<f64>> = grid.grid.iter().map(|&x| solve(x)).collect();
        let best = all.iter().flatten().fold(0.0, |m: f64, &t| m.max(t));
        assert_eq!(tube.tau, best, "pruned {:?}", report.pruned);
        for &x in &report.pruned {
            assert!(solve(x).is_none_or(|t| t <= best), "α = {x}");
        }
        assert_eq!(
            report.evaluated.len() + report.pruned.len(),
            grid.grid.len()
        );
    }
    let (_, report) = best_tube(
        &a,
        &b,
        &c,
        &pi,
        steep,
        &AlphaSearch {
            refine_iterations: 0,
            ..AlphaSearch::default()
        },
    )
    .unwrap();
    assert!(
        !report.pruned.is_empty(),
        "the steep budgets prune: {report:?}"
    );
}
