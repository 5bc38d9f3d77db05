//! The search over the decay rate `α` (DESIGN.md §2.1): a grid, then golden-section refinement
//! between the neighbours of the best grid point. The covered radius `τ(α)` is not concave in
//! `α` (the budgets `ρ(α) = min_k margin_k e^{α t_k}` grow with `α` while the decay constraint
//! tightens), so the grid is what finds the right basin; golden-section only polishes it.
//!
//! **Pruning.** The output constraint bounds the covered disk without any solve: `Q ⪰ τ ΠΠᵀ`
//! and `C Q Cᵀ ⪯ ρ_y² I` give `τ λmax(CΠ (CΠ)ᵀ) ≤ ρ_y(α)²`. The grid is evaluated in order of
//! this bound, largest first, and a grid point whose bound is at most the best `τ` found so
//! far cannot win and is not solved ([`SearchReport::pruned`]). The result is the same tube
//! (up to exact ties); on the shipped nominals 40–50 % of the grid is pruned.

use nalgebra::DMatrix;

use crate::{solve_tube, validate_core, LmiError, Tube, TubeProblem};

/// How to choose `α` (DESIGN.md §2.1: grid, then golden-section; the objective is not concave
/// in `α`).
#[derive(Clone, Debug, PartialEq)]
pub struct AlphaSearch {
    /// Solve at this `α` only; e.g. `Some(0.0)` reproduces the paper's non-increasing tubes.
    pub fixed: Option<f64>,
    /// The grid of decay rates tried first (any order, `≥ 0`, finite; duplicates ignored).
    pub grid: Vec<f64>,
    /// Golden-section evaluations between the neighbours of the best grid point (`0`: none).
    pub refine_iterations: usize,
}

impl Default for AlphaSearch {
    /// Grid `[0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1, 1.5, 2, 3]` and 12 golden-section steps.
    fn default() -> Self {
        Self {
            fixed: None,
            grid: vec![0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0],
            refine_iterations: 12,
        }
    }
}

impl AlphaSearch {
    /// The search that solves at `α` only.
    pub fn fixed(alpha: f64) -> Self {
        Self {
            fixed: Some(alpha),
            ..Self::default()
        }
    }
}

/// What the α search did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SearchReport {
    /// Every `α` evaluated in order, with its `τ` (`None` if no budgets, infeasible or failed).
    pub evaluated: Vec<(f64, Option<f64>)>,
    /// Number of SDPs solved (evaluations where the budgets existed).
    pub solves: usize,
    /// Grid points not solved because their bound `ρ_y(α)² / λmax(CΠ(CΠ)ᵀ)` could not beat the
    /// best `τ` already found (module docs, "Pruning").
    pub pruned: Vec<f64>,
}

/// Relative slack on the pruning bound, far above the f64 error of `τ` and of the bound.
const PRUNE_SLACK: f64 = 1e-6;

/// The state of a search: the best tube so far and the log.
struct Search<'a, F> {
    a: &'a DMatrix<f64>,
    b: &'a DMatrix<f64>,
    c: &'a DMatrix<f64>,
    pi: &'a DMatrix<f64>,
    budgets: F,
    report: SearchReport,
    best: Option<Tube>,
    last_error: Option<LmiError>,
}

impl<F: Fn(f64) -> Option<(f64, f64)>> Search<'_, F> {
    /// Solves at `alpha`, logs it, keeps the best tube; returns `τ` (`−∞` on failure).
    fn eval(&mut self, alpha: f64) -> f64 {
        let result = match (self.budgets)(alpha) {
            None => Err(LmiError::NoBudget { alpha }),
            Some((rho_y, rho_u)) => {
                self.report.solves += 1;
                solve_tube(&TubeProblem {
                    a: self.a,
                    b: self.b,
                    c: self.c,
                    pi: self.pi,
                    alpha,
                    rho_y,
                    rho_u,
                })
            }
        };
        match result {
            Ok(tube) => {
                let tau = tube.tau;
                self.report.evaluated.push((alpha, Some(tau)));
                if self.best.as_ref().is_none_or(|b| tau > b.tau) {
                    self.best = Some(tube);
                }
                tau
            }
            Err(e) => {
                self.report.evaluated.push((alpha, None));
                self.last_error = Some(e);
                f64::NEG_INFINITY
            }
        }
    }
}

/// The tube with the largest covered disk `τ` over the decay rates of `search`
/// (DESIGN.md §2.1).
///
/// `budgets(α)` returns `(ρ_y(α), ρ_u(α))` — the caller computes them from the nominal,
/// `ρ_y(α) = min_k clearance_k e^{α t_k}`, `ρ_u(α) = min_k (u_max − ‖ω*_k‖) e^{α t_k}` — or `None`
/// when the nominal cannot support any tube at this `α`. With `search.fixed = Some(α)` only that
/// `α` is solved and its own error is returned on failure; otherwise the grid is evaluated, then
/// `refine_iterations` golden-section evaluations between the neighbours of the best grid point,
/// and [`LmiError::NoFeasibleAlpha`] reports a search where nothing was feasible.
pub fn best_tube(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
    budgets: impl Fn(f64) -> Option<(f64, f64)>,
    search: &AlphaSearch,
) -> Result<(Tube, SearchReport), LmiError> {
    validate_core(a, b, c, pi)?;
    let mut s = Search {
        a,
        b,
        c,
        pi,
        budgets,
        report: SearchReport::default(),
        best: None,
        last_error: None,
    };
    let valid = |x: f64| x.is_finite() && x >= 0.0;
    if let Some(alpha) = search.fixed {
        if !valid(alpha) {
            return Err(LmiError::InvalidSearch(format!("fixed α = {alpha}")));
        }
        s.eval(alpha);
        return match (s.best, s.last_error) {
            (Some(t), _) => Ok((t, s.report)),
            (None, Some(e)) => Err(e),
            (None, None) => unreachable!("an evaluation either succeeds or records its error"),
        };
    }
    if search.grid.is_empty() || !search.grid.iter().all(|&x| valid(x)) {
        return Err(LmiError::InvalidSearch(format!(
            "the α grid must be non-empty, finite and ≥ 0: {:?}",
            search.grid
        )));
    }
    let mut grid = search.grid.clone();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    // τ ≤ ρ_y(α)² / λmax(CΠ (CΠ)ᵀ) (module docs): evaluate the grid by that bound, largest
    // first, and skip the points that cannot beat the best τ so far.
    let cp = c * pi;
    let lam = crate::verify::lambda_max(&(&cp * cp.transpose()));
    let bound = |alpha: f64| -> f64 {
        match (s.budgets)(alpha) {
            Some((rho_y, _)) if lam > 0.0 && rho_y.is_finite() => {
                rho_y * rho_y / lam * (1.0 + PRUNE_SLACK)
            }
            _ => f64::INFINITY,
        }
    };
    let bounds: Vec<f64> = grid.iter().map(|&x| bound(x)).collect();
    let mut order: Vec<usize> = (0..grid.len()).collect();
    order.sort_by(|&i, &j| bounds[j].total_cmp(&bounds[i]).then(i.cmp(&j)));
    let mut values = vec![f64::NEG_INFINITY; grid.len()];
    for i in order {
        if s.best.as_ref().is_some_and(|b| bounds[i] <= b.tau) {
            s.report.pruned.push(grid[i]);
            continue;
        }
        values[i] = s.eval(grid[i]);
    }
    let (ibest, &vbest) = values
        .iter()
        .enumerate()
        .max_by(|x, y| x.1.total_cmp(y.1))
        .expect("the grid is non-empty");
    if vbest.is_finite() && search.refine_iterations > 0 {
        let lo = grid[ibest.saturating_sub(1)];
        let hi = grid[(ibest + 1).min(grid.len() - 1)];
        golden_section(&mut s, lo, hi, search.refine_iterations);
    }
    let evaluated = s.report.evaluated.len();
    match s.best {
        Some(t) => Ok((t, s.report)),
        None => Err(LmiError::NoFeasibleAlpha {
            evaluated,
            last: s
                .last_error
                .map_or_else(|| "none".to_string(), |e| e.to_string()),
        }),
    }
}

/// Golden-section maximisation of `τ(α)` on `[lo, hi]` with `evals` evaluations.
fn golden_section<F: Fn(f64) -> Option<(f64, f64)>>(
    s: &mut Search<'_, F>,
    mut lo: f64,
    mut hi: f64,
    evals: usize,
) {
    if !(hi > lo) {
        return;
    }
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let mut f1 = s.eval(x1);
    if evals < 2 {
        return;
    }
    let mut f2 = s.eval(x2);
    for _ in 2..evals {
        if f1 >= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = s.eval(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = s.eval(x2);
        }
    }
}
