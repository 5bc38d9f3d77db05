//! Clarabel's solve-and-retry loop, shared by the tube SDP (`sdp`) and the planner's SOCPs
//! (`playsafe_planner::conic`).
//!
//! [`with_retry`] solves `min ½ xᵀPx + qᵀx` s.t. `Ax + s = b`, `s ∈ K` with Clarabel's
//! default tolerances, at most twice:
//!
//! 1. with Clarabel's defaults (equilibration on), quiet, at most [`MAX_ITER`] iterations;
//! 2. if that attempt is not accepted and the [`Policy`] says so, once more with the same
//!    settings but equilibration off, which rescues most inaccurate endings of badly scaled
//!    programs.
//!
//! Only `SolverStatus::Solved` is ever accepted, never "almost solved". The two callers differ
//! in two settings of their [`Policy`], kept as they were when each had its own loop:
//!
//! * [`Policy::TUBE_SDP`] (the tube SDP): a `Solved` answer counts only when every entry of
//!   `x` is finite, and the retry follows an inaccurate ending only ([`Retry::Inaccurate`]);
//! * [`Policy::PLANNER`] (the planner's SOCPs): any `Solved` answer counts, and the retry
//!   follows anything but a certificate of infeasibility ([`Retry::UnlessInfeasible`]).
//!
//! The [`Outcome`] lists every attempt, so each caller reports iterations and statuses its way
//! (the tube SDP sums them over both attempts, the planner gives the last attempt's).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Clarabel's iteration limit in each attempt (its own default is 200 as well; set
/// explicitly so that a change of Clarabel's default does not change the solutions).
pub const MAX_ITER: u32 = 200;

/// After which endings a first attempt that was not accepted is retried without equilibration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Retry {
    /// After an inaccurate ending only: `AlmostSolved`, `AlmostPrimalInfeasible`,
    /// `AlmostDualInfeasible`, `MaxIterations`, `MaxTime`, `NumericalError`,
    /// `InsufficientProgress`. Not after a certificate of infeasibility (`PrimalInfeasible`,
    /// `DualInfeasible`), a `Solved` with a non-finite `x`, `Unsolved` or
    /// `CallbackTerminated`.
    Inaccurate,
    /// After anything but a certificate of infeasibility (`PrimalInfeasible`,
    /// `DualInfeasible`).
    UnlessInfeasible,
}

impl Retry {
    /// Whether an attempt that ended with `status` and was not accepted is retried.
    pub fn after(self, status: SolverStatus) -> bool {
        match self {
            Retry::Inaccurate => matches!(
                status,
                SolverStatus::AlmostSolved
                    | SolverStatus::AlmostPrimalInfeasible
                    | SolverStatus::AlmostDualInfeasible
                    | SolverStatus::MaxIterations
                    | SolverStatus::MaxTime
                    | SolverStatus::NumericalError
                    | SolverStatus::InsufficientProgress
            ),
            Retry::UnlessInfeasible => !matches!(
                status,
                SolverStatus::PrimalInfeasible | SolverStatus::DualInfeasible
            ),
        }
    }
}

/// Which answers [`with_retry`] accepts and when it retries (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Policy {
    /// Whether a `Solved` answer is accepted only when every entry of its `x` is finite
    /// (otherwise any `Solved` answer is).
    pub finite_only: bool,
    /// When an attempt that was not accepted is retried without equilibration.
    pub retry: Retry,
}

impl Policy {
    /// The tube SDP's policy: finite `Solved` answers only, retry after an inaccurate ending.
    pub const TUBE_SDP: Policy = Policy {
        finite_only: true,
        retry: Retry::Inaccurate,
    };
    /// The planner's policy: any `Solved` answer, retry after anything but infeasibility.
    pub const PLANNER: Policy = Policy {
        finite_only: false,
        retry: Retry::UnlessInfeasible,
    };

    /// Whether an attempt that ended with `status` and primal solution `x` is accepted.
    pub fn accepts(&self, status: SolverStatus, x: &[f64]) -> bool {
        status == SolverStatus::Solved && (!self.finite_only || x.iter().all(|v| v.is_finite()))
    }
}

/// One Clarabel run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attempt {
    /// Whether Clarabel equilibrated the data (`true` in the first attempt, `false` in the
    /// retry).
    pub equilibrate: bool,
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Whether the attempt was accepted under the [`Policy`] (then it is the last one).
    pub accepted: bool,
    /// Interior-point iterations of this attempt.
    pub iterations: u32,
    /// Clarabel's own solve time of this attempt, in seconds.
    pub solve_time: f64,
}

/// What [`with_retry`] returns when Clarabel took the problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The attempts in order: one or two; only the last can be accepted.
    pub attempts: Vec<Attempt>,
    /// The accepted attempt's primal solution, `None` if no attempt was accepted.
    pub x: Option<Vec<f64>>,
}

impl Outcome {
    /// Iterations summed over the attempts.
    pub fn iterations(&self) -> u32 {
        self.attempts.iter().map(|a| a.iterations).sum()
    }

    /// Solve time summed over the attempts, in seconds.
    pub fn solve_time(&self) -> f64 {
        self.attempts.iter().fold(0.0, |t, a| t + a.solve_time)
    }
}

/// Solves `min ½ xᵀPx + qᵀx` s.t. `Ax + s = b`, `s ∈ cones` under `policy` (see the module
/// documentation). `P` is the upper triangle (Clarabel's convention).
///
/// Errors: Clarabel's settings or setup error (dimensions, data) as its `Debug` text; an
/// error in the retry's setup is returned as well.
pub fn with_retry(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    policy: Policy,
) -> Result<Outcome, String> {
    let mut attempts = Vec::new();
    for equilibrate in [true, false] {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(MAX_ITER)
            .equilibrate_enable(equilibrate)
            .build()
            .map_err(|e| format!("{e:?}"))?;
        let mut solver =
            DefaultSolver::new(p, q, a, b, cones, settings).map_err(|e| format!("{e:?}"))?;
        solver.solve();
        let status = solver.solution.status;
        let accepted = policy.accepts(status, &solver.solution.x);
        attempts.push(Attempt {
            equilibrate,
            status,
            accepted,
            iterations: solver.info.iterations,
            solve_time: solver.info.solve_time,
        });
        if accepted {
            return Ok(Outcome {
                attempts,
                x: Some(std::mem::take(&mut solver.solution.x)),
            });
        }
        if !policy.retry.after(status) {
            break;
        }
    }
    Ok(Outcome { attempts, x: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policies_retry_as_documented() {
        use SolverStatus::*;
        let all = [
            Unsolved,
            Solved,
            PrimalInfeasible,
            DualInfeasible,
            AlmostSolved,
            AlmostPrimalInfeasible,
            AlmostDualInfeasible,
            MaxIterations,
            MaxTime,
            NumericalError,
            InsufficientProgress,
            CallbackTerminated,
        ];
        for s in all {
            let infeasible = matches!(s, PrimalInfeasible | DualInfeasible);
            assert_eq!(Retry::UnlessInfeasible.after(s), !infeasible, "{s:?}");
            let final_ = infeasible || matches!(s, Solved | Unsolved | CallbackTerminated);
            assert_eq!(Retry::Inaccurate.after(s), !final_, "{s:?}");
        }
        let nan = [0.0, f64::NAN];
        assert!(!Policy::TUBE_SDP.accepts(Solved, &nan));
        assert!(Policy::PLANNER.accepts(Solved, &nan));
        assert!(Policy::TUBE_SDP.accepts(Solved, &[1.0]));
        assert!(!Policy::PLANNER.accepts(AlmostSolved, &[1.0]));
    }
}
