//! The certified controller closed on the nonlinear plant, with a panic on any violation.

use playsafe_plants::Scenario;

/// What [`closed_loop`] measured.
#[allow(dead_code)]
pub struct ClosedLoop {
    /// Largest `‖Ξ⁻¹(x, z) − q̄(t)‖_∞` over the run: the nonlinear plant against the flat
    /// (linear-core) prediction of the tube's centre.
    pub max_core_error: f64,
    /// Smallest distance of the output to Unsafe.
    pub clearance: f64,
}

/// Closes the loop on the nonlinear plant from offset `d` with the certified controller (the
/// library's closed-loop validation: RK4 at h/10 on the plant and the controller state with
/// stage-exact times, every fine step checked) and panics unless the run is safe, keeps the
/// input bound and is in Goal at the goal step.
#[allow(dead_code)]
pub fn closed_loop(s: &Scenario, cert: &playsafe_certify::Certificate, d: [f64; 2]) -> ClosedLoop {
    use playsafe_certify::closed_loop::{run, RunOptions};
    let r = run(cert, s, &d, &RunOptions::default());
    assert!(
        r.violation.is_none(),
        "{}: from {d:?}: {:?}",
        s.name,
        r.violation
    );
    assert!(
        s.goal.contains(r.end_output),
        "{}: in Goal at the goal step from {d:?}: {:?}",
        s.name,
        r.end_output
    );
    ClosedLoop {
        max_core_error: r.max_core_error,
        clearance: r.min_clearance,
    }
}
