//! A small builder for Clarabel's conic form `min ½ xᵀPx + cᵀx` s.t. `Ax + s = b`, `s ∈ K`,
//! written with affine expressions so the trajectory program reads like its math.
//!
//! Constraints are added as `expr = 0`, `expr ≥ 0` or `‖(e₁, …, e_n)‖ ≤ e₀`; the builder
//! stacks them as zero, nonnegative and second-order cones (in that order).

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use playsafe_lmi::solve::{with_retry, Policy};

/// An affine expression `Σ coef·x[col] + constant`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Affine {
    /// `(column, coefficient)` pairs; a column may repeat (the coefficients add up).
    pub terms: Vec<(usize, f64)>,
    /// The constant.
    pub constant: f64,
}

impl Affine {
    /// The constant expression `c`.
    pub fn constant(c: f64) -> Self {
        Self {
            terms: Vec::new(),
            constant: c,
        }
    }

    /// The expression `coef · x[col]`.
    pub fn var(col: usize, coef: f64) -> Self {
        Self {
            terms: vec![(col, coef)],
            constant: 0.0,
        }
    }

    /// Adds `coef · x[col]`.
    pub fn add(mut self, col: usize, coef: f64) -> Self {
        self.terms.push((col, coef));
        self
    }

    /// Adds a constant.
    pub fn plus(mut self, c: f64) -> Self {
        self.constant += c;
        self
    }

    /// Evaluates the expression at `x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.terms.iter().map(|&(c, v)| v * x[c]).sum::<f64>() + self.constant
    }
}

/// A conic program under construction.
#[derive(Clone, Debug, Default)]
pub struct ConicProgram {
    vars: usize,
    quad: Vec<(usize, f64)>,
    linear: Vec<f64>,
    eq: Vec<Affine>,
    ge: Vec<Affine>,
    soc: Vec<Vec<Affine>>,
}

/// What Clarabel returned.
#[derive(Clone, Debug)]
pub struct ConicSolution {
    /// The primal solution.
    pub x: Vec<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solver time in seconds.
    pub solve_time: f64,
}

/// Clarabel did not return a solution we accept.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// Any status other than `Solved` (we never accept "almost solved").
    #[error(
        "the convex program was not solved: Clarabel status {status} after {iterations} iterations"
    )]
    Status {
        /// Clarabel's status, e.g. `PrimalInfeasible`.
        status: String,
        /// Iterations used.
        iterations: u32,
    },
    /// Clarabel rejected the problem data.
    #[error("Clarabel rejected the problem: {0}")]
    Data(String),
}

impl ConicProgram {
    /// A new program with no variables.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `count` variables and returns the index of the first.
    pub fn add_vars(&mut self, count: usize) -> usize {
        let first = self.vars;
        self.vars += count;
        self.linear.resize(self.vars, 0.0);
        first
    }

    /// Number of variables.
    pub fn vars(&self) -> usize {
        self.vars
    }

    /// Adds `½ w x[col]²` to the objective (`w ≥ 0`).
    pub fn add_square(&mut self, col: usize, w: f64) {
        self.quad.push((col, w));
    }

    /// Adds `c · x[col]` to the objective.
    pub fn add_linear(&mut self, col: usize, c: f64) {
        self.linear[col] += c;
    }

    /// `expr = 0`.
    pub fn eq(&mut self, expr: Affine) {
        self.eq.push(expr);
    }

    /// `expr ≥ 0`.
    pub fn ge(&mut self, expr: Affine) {
        self.ge.push(expr);
    }

    /// `‖(e₁, …, e_n)‖₂ ≤ e₀` for `exprs = [e₀, e₁, …, e_n]`.
    pub fn soc(&mut self, exprs: Vec<Affine>) {
        debug_assert!(exprs.len() >= 2);
        self.soc.push(exprs);
    }

    /// Number of constraint rows.
    pub fn rows(&self) -> usize {
        self.eq.len() + self.ge.len() + self.soc.iter().map(Vec::len).sum::<usize>()
    }

    /// Solves with Clarabel under [`Policy::PLANNER`]; only status `Solved` is accepted.
    pub fn solve(&self) -> Result<ConicSolution, SolveError> {
        let n = self.vars;
        // Rows of A x + s = b: for an expression e = a·x + c held in a cone, s = e means
        // A-row = −a and b = c.
        let rows: Vec<&Affine> = self
            .eq
            .iter()
            .chain(&self.ge)
            .chain(self.soc.iter().flatten())
            .collect();
        let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
        let mut b = Vec::with_capacity(rows.len());
        for (r, e) in rows.iter().enumerate() {
            for &(c, v) in &e.terms {
                triplets.push((c, r, -v));
            }
            b.push(e.constant);
        }
        let a = csc(rows.len(), n, triplets);
        let p = csc(n, n, self.quad.iter().map(|&(c, w)| (c, c, w)).collect());
        let mut cones = Vec::new();
        if !self.eq.is_empty() {
            cones.push(SupportedConeT::ZeroConeT(self.eq.len()));
        }
        if !self.ge.is_empty() {
            cones.push(SupportedConeT::NonnegativeConeT(self.ge.len()));
        }
        for s in &self.soc {
            cones.push(SupportedConeT::SecondOrderConeT(s.len()));
        }
        // An inaccurate end (AlmostSolved, InsufficientProgress, …) is retried once without
        // equilibration, which often rescues badly scaled iterations; infeasibility is final.
        let out = with_retry(&p, &self.linear, &a, &b, &cones, Policy::PLANNER)
            .map_err(SolveError::Data)?;
        match (out.x, out.attempts.last()) {
            (Some(x), Some(last)) => Ok(ConicSolution {
                x,
                iterations: last.iterations,
                solve_time: last.solve_time,
            }),
            (_, Some(last)) => Err(SolveError::Status {
                status: format!("{:?}", last.status),
                iterations: last.iterations,
            }),
            (_, None) => Err(SolveError::Data("no solve ran".into())),
        }
    }
}

/// Column-compressed matrix from `(col, row, value)` triplets, duplicates summed.
fn csc(m: usize, n: usize, mut t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    t.sort_by_key(|a| (a.0, a.1));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(t.len());
    let mut nzval: Vec<f64> = Vec::with_capacity(t.len());
    let mut last: Option<(usize, usize)> = None;
    for (c, r, v) in t {
        if last == Some((c, r)) {
            if let Some(x) = nzval.last_mut() {
                *x += v;
            }
            continue;
        }
        last = Some((c, r));
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min (x−1)² + (y−2)² s.t. x + y ≤ 1: the projection of (1, 2) on the half-plane, (0, 1).
    #[test]
    fn projection_onto_a_halfplane() {
        let mut p = ConicProgram::new();
        let x = p.add_vars(2);
        p.add_square(x, 2.0);
        p.add_square(x + 1, 2.0);
        p.add_linear(x, -2.0);
        p.add_linear(x + 1, -4.0);
        p.ge(Affine::constant(1.0).add(x, -1.0).add(x + 1, -1.0));
        let s = p.solve().unwrap();
        assert!(
            (s.x[0] - 0.0).abs() < 1e-6 && (s.x[1] - 1.0).abs() < 1e-6,
            "{:?}",
            s.x
        );
    }

    /// max x + y s.t. ‖(x, y)‖ ≤ 2: (√2, √2).
    #[test]
    fn second_order_cone() {
        let mut p = ConicProgram::new();
        let x = p.add_vars(2);
        p.add_linear(x, -1.0);
        p.add_linear(x + 1, -1.0);
        p.soc(vec![
            Affine::constant(2.0),
            Affine::var(x, 1.0),
            Affine::var(x + 1, 1.0),
        ]);
        let s = p.solve().unwrap();
        let r = 2f64.sqrt();
        assert!(
            (s.x[0] - r).abs() < 1e-6 && (s.x[1] - r).abs() < 1e-6,
            "{:?}",
            s.x
        );
    }

    #[test]
    fn infeasible_programs_are_reported() {
        let mut p = ConicProgram::new();
        let x = p.add_vars(1);
        p.ge(Affine::var(x, 1.0).plus(-2.0)); // x ≥ 2
        p.ge(Affine::var(x, -1.0).plus(1.0)); // x ≤ 1
        p.eq(Affine::var(x, 0.0));
        let e = p.solve().unwrap_err();
        assert!(e.to_string().contains("Infeasible"), "{e}");
    }
}
