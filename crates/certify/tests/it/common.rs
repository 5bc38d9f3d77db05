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
pub fn closed_loop(s: &Scenario, cert: &playsafe_certify::Certificate, d: &[f64]) -> ClosedLoop {
    use playsafe_certify::closed_loop::{run, RunOptions};
    let r = run(cert, s, d, &RunOptions::default());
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

/// The shipped datasets folder.
#[allow(dead_code)]
pub fn datasets() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

/// A shipped scenario by name.
#[allow(dead_code)]
pub fn scenario(name: &str) -> Scenario {
    Scenario::resolve(name, &datasets()).unwrap()
}

/// The shipped planner dataset of a scenario.
#[allow(dead_code)]
pub fn planner_file(name: &str) -> std::path::PathBuf {
    datasets()
        .join(name)
        .join("planner")
        .join(format!("{name}.mcap"))
}

/// Every shipped dataset file of a scenario, in `playsafe demo`'s order (sorted paths: the
/// greedy cover breaks ties by order).
#[allow(dead_code)]
pub fn scenario_files(name: &str) -> Vec<std::path::PathBuf> {
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(datasets().join(name))
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_dir())
        .flat_map(|e| {
            std::fs::read_dir(e.path())
                .unwrap()
                .flatten()
                .map(|f| f.path())
        })
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    files
}

/// The matrix of a certificate's rows.
#[allow(dead_code)]
pub fn mat(rows: &[Vec<f64>]) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// `‖q(x0(d)) − q*_0‖_P / r_0` of the trajectory serving the Init offset `d` (by the
/// certified controller's own choice), on the full core state: a start tested directly on the
/// transform, not through the cover proof.
#[allow(dead_code)]
pub fn start_ratio(s: &Scenario, c: &playsafe_certify::Certificate, d: &[f64]) -> f64 {
    let (_, t) = playsafe_certify::controller::serving(c, d)
        .unwrap_or_else(|| panic!("{d:?} is served by no trajectory"));
    let q = s
        .transform()
        .core_state(&s.init.state(d), &s.init.extension)
        .unwrap();
    let n = t.q[0].len();
    let e: Vec<f64> = (0..n).map(|i| q[i] - t.q[0][i]).collect();
    let v: f64 = (0..n)
        .map(|i| (0..n).map(|j| e[i] * t.p[i][j] * e[j]).sum::<f64>())
        .sum();
    v.sqrt() / t.r0
}
