//! Consistency of a recorded episode (FORMAT.md §4–§6): the recorded plant state `x`, output
//! `y` and plant input `u` must be what the linear-core state `q` and core input `ω` say.
//!
//! A nominal is certified from `(q, ω)` alone, but a reader of the dataset, a replaying tool
//! and every report take `x`, `y`, `u` at their word. So [`crate::validate::validate`] rejects an
//! episode whose records disagree, naming the field, the step and both values.
//!
//! Per sample `k` ([`check_sample`]):
//!
//! * every recorded number is finite and at most [`MAX_MAGNITUDE`] in size (SI units: a
//!   value like `1e300` is no state of these plants);
//! * the plant state: point mass `q = x`; rigid object `q = (X, Ẋ, Y, Ẏ) = x[0..4]`; quadrotor
//!   `x = Ξ(q)` (θ modulo 2π). The quadrotor's `Ξ⁻¹` needs the dynamic extension's state
//!   `(u1, u1')`, which is not recorded; it follows from `q`, so the direction checked is `Ξ`;
//! * `y_k = C q_k`;
//! * the plant input at `t_k` (what the recorder, [`crate::record::episode`], writes: the
//!   input of the first RK4 stage of step `k`): point mass `u = ω`; rigid object
//!   `F = R(θ_k) ω_k`; quadrotor `u = Υ(q_k, ω_k)`.
//!
//! Per step (the rigid object's zero dynamics, [`check_zero_dynamics`]): `θ, θ̇` are not in `q`.
//! A wrong `θ` shows in the input check through `R(θ)`; `θ̇` does not show anywhere else. So the
//! recorded `(θ, θ̇)` at `t_{k+1}` must be the plant's own `(θ, θ̇)` dynamics,
//! `θ̈ = (a F1 − b F2)/I` with `F(t) = R(θ(t)) ω_k` (ω held, the force turning with the body),
//! integrated over the step from the recorded `(θ_k, θ̇_k)` (RK4, [`ZERO_DYNAMICS_SUBSTEPS`]
//! substeps).
//!
//! Every residual is relative: `|recorded − expected| / max(1, |expected|)` per component. The
//! tolerances are far above what the shipped datasets show (rounding, and the recorder's own
//! RK4 error for `θ̇`; measured by `crates/certify/tests/it/consistency.rs`) and far below any
//! error that matters.

use nalgebra::DVector;
use playsafe_dataset::{Episode, Sample};
use playsafe_flat::LinearCore;
use playsafe_plants::{Scenario, StateCheck, ZeroDynamics};

/// Largest recorded value accepted in any field (SI units: m, m/s, …, N).
pub const MAX_MAGNITUDE: f64 = 1e6;
/// Largest relative residual of `y` against `C q` (the shipped data: exactly 0).
pub const OUTPUT_TOLERANCE: f64 = 1e-12;
/// Largest relative residual of the plant state against `q` (point mass and rigid object: `q`
/// against `T(x)`, shipped data exactly 0; quadrotor: `x` against `Ξ(q)`, rounding only).
pub const STATE_TOLERANCE: f64 = 1e-9;
/// Largest relative residual of `u` against the plant input of `(x, ω)` (rounding only).
pub const INPUT_TOLERANCE: f64 = 1e-9;
/// Largest relative residual of the rigid object's `(θ, θ̇)` at `t_{k+1}` against the zero
/// dynamics integrated over step `k` (the recorder's RK4 error, even at one RK4 step per `h`).
pub const ZERO_DYNAMICS_TOLERANCE: f64 = 1e-6;
/// RK4 substeps per step `h` of the zero-dynamics integration.
pub const ZERO_DYNAMICS_SUBSTEPS: usize = 8;

/// The tolerances of the checks: [`Tolerances::CERTIFY`] for certification,
/// [`Tolerances::MEASURE`] to measure residuals without rejecting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Largest `|value|` (non-finite values are always rejected).
    pub magnitude: f64,
    /// `y` against `C q`.
    pub output: f64,
    /// Plant state against `q`.
    pub state: f64,
    /// `u` against the plant input of `(x, ω)`.
    pub input: f64,
    /// The rigid object's `(θ, θ̇)` against its zero dynamics.
    pub zero_dynamics: f64,
}

impl Tolerances {
    /// What certification requires.
    pub const CERTIFY: Self = Self {
        magnitude: MAX_MAGNITUDE,
        output: OUTPUT_TOLERANCE,
        state: STATE_TOLERANCE,
        input: INPUT_TOLERANCE,
        zero_dynamics: ZERO_DYNAMICS_TOLERANCE,
    };
    /// Accepts every finite record: for measuring [`Residuals`].
    pub const MEASURE: Self = Self {
        magnitude: f64::INFINITY,
        output: f64::INFINITY,
        state: f64::INFINITY,
        input: f64::INFINITY,
        zero_dynamics: f64::INFINITY,
    };
}

/// The largest residual of each check over what was checked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residuals {
    /// Largest `|value|` recorded.
    pub magnitude: f64,
    /// `y` against `C q`.
    pub output: f64,
    /// Plant state against `q`.
    pub state: f64,
    /// `u` against the plant input of `(x, ω)`.
    pub input: f64,
    /// `(θ, θ̇)` against the zero dynamics (0 for plants without zero dynamics).
    pub zero_dynamics: f64,
}

impl Residuals {
    /// The componentwise maximum.
    pub fn max(&self, other: &Residuals) -> Residuals {
        Residuals {
            magnitude: self.magnitude.max(other.magnitude),
            output: self.output.max(other.output),
            state: self.state.max(other.state),
            input: self.input.max(other.input),
            zero_dynamics: self.zero_dynamics.max(other.zero_dynamics),
        }
    }
}

/// The relative residual `|r − e| / max(1, |e|)` of one component (`∞` for NaN).
fn relative(r: f64, e: f64) -> f64 {
    let res = (r - e).abs() / e.abs().max(1.0);
    if res.is_nan() {
        f64::INFINITY
    } else {
        res
    }
}

/// The largest relative residual of `recorded` against `expected`, and its component.
fn residual(recorded: &[f64], expected: &[f64]) -> (f64, usize) {
    recorded
        .iter()
        .zip(expected)
        .map(|(&r, &e)| relative(r, e))
        .enumerate()
        .fold((0.0, 0), |a, (i, r)| if r > a.0 { (r, i) } else { a })
}

/// Wraps an angle difference into `(−π, π]`.
fn wrap(d: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = d.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

/// The name of component `i` of the recorded field `field`, e.g. `x[5] (thetadot)`.
fn component(scenario: &Scenario, field: &str, i: usize) -> String {
    let names = scenario.plant.plant().state_names();
    match (field, names.get(i)) {
        ("x", Some(name)) => format!("x[{i}] ({name})"),
        _ => format!("{field}[{i}]"),
    }
}

/// Checks every sample and (rigid object) every step of `episode` against `tol`; returns the
/// largest residuals, or the first disagreement. `core` is the scenario's linear core; the
/// episode's dimensions must already match the plant (checked again, as an error).
pub fn check_episode(
    scenario: &Scenario,
    core: &LinearCore,
    episode: &Episode,
    tol: &Tolerances,
) -> Result<Residuals, String> {
    let mut out = Residuals::default();
    for s in &episode.samples {
        out = out.max(&check_sample(scenario, core, s, tol)?);
    }
    out.zero_dynamics = check_zero_dynamics(scenario, episode, tol)?;
    Ok(out)
}

/// The per-sample checks of the module docs for one sample.
pub fn check_sample(
    scenario: &Scenario,
    core: &LinearCore,
    s: &Sample,
    tol: &Tolerances,
) -> Result<Residuals, String> {
    let k = s.k;
    let plant = scenario.plant.plant();
    let (n, nq, m) = (plant.state_dim(), core.state_dim(), core.input_dim());
    let fields: [(&str, Option<&Vec<f64>>, usize); 5] = [
        ("x", Some(&s.x), n),
        ("q", Some(&s.q), nq),
        ("y", Some(&s.y), core.output_dim()),
        ("u", s.u.as_ref(), m),
        ("omega", s.omega.as_ref(), m),
    ];
    let mut out = Residuals::default();
    for (field, v, len) in fields {
        let Some(v) = v else { continue };
        if v.len() != len {
            return Err(format!(
                "step {k}: recorded {field} has length {}, the {} needs {len}",
                v.len(),
                plant.kind()
            ));
        }
        for (i, &value) in v.iter().enumerate() {
            if !value.is_finite() {
                return Err(format!(
                    "step {k}: recorded {} = {value} is not a finite number",
                    component(scenario, field, i)
                ));
            }
            out.magnitude = out.magnitude.max(value.abs());
            if !(value.abs() <= tol.magnitude) {
                return Err(format!(
                    "step {k}: recorded {} = {value:e} is not a plausible value (|{field}| must \
                     not exceed {:e} in SI units)",
                    component(scenario, field, i),
                    tol.magnitude
                ));
            }
        }
    }
    if s.u.is_some() != s.omega.is_some() {
        return Err(format!(
            "step {k}: recorded u and omega must both be present or both be null"
        ));
    }

    // The plant state against q.
    let q = DVector::from_column_slice(&s.q);
    let x = DVector::from_column_slice(&s.x);
    let seam = scenario.plant.seam();
    match seam.state_check() {
        StateCheck::CoreOfState { what } => {
            let tx = &s.x[..s.q.len().min(s.x.len())];
            let (r, i) = residual(&s.q, tx);
            out.state = r;
            if !(r <= tol.state) {
                return Err(format!(
                    "step {k}: recorded q[{i}] = {:?} ≠ {} = {:?} (q must be the linear-core \
                     state T(x) of x: {what}; recorded q = {:?}, x = {:?})",
                    s.q[i],
                    component(scenario, "x", i),
                    tx[i],
                    s.q,
                    s.x
                ));
            }
        }
        StateCheck::StateOfCore { angles } => {
            let (xi, _) = seam
                .plant_state(&q)
                .map_err(|e| format!("step {k}: recorded q = {:?}: {e}", s.q))?;
            let mut worst = (0.0, 0);
            for i in 0..n {
                let r = if angles.contains(&i) {
                    // θ is an angle: Ξ gives it in (−π, π], the plant may have turned further.
                    relative(xi[i] + wrap(s.x[i] - xi[i]), xi[i])
                } else {
                    relative(s.x[i], xi[i])
                };
                if r > worst.0 {
                    worst = (r, i);
                }
            }
            let (r, i) = worst;
            out.state = r;
            if !(r <= tol.state) {
                return Err(format!(
                    "step {k}: recorded {} = {:?} ≠ Ξ(q)[{i}] = {:?} (x must be the plant state \
                     Ξ(q) of q; recorded x = {:?}, Ξ(q) = {:?})",
                    component(scenario, "x", i),
                    s.x[i],
                    xi[i],
                    s.x,
                    xi.as_slice()
                ));
            }
        }
    }

    // y = C q.
    let cq = core.output(&q);
    let (r, _) = residual(&s.y, cq.as_slice());
    out.output = r;
    if !(r <= tol.output) {
        return Err(format!(
            "step {k}: recorded y = {:?} ≠ C q = {:?} (y must be the output of q)",
            s.y,
            cq.as_slice()
        ));
    }

    // The plant input at t_k.
    let (Some(u), Some(omega)) = (&s.u, &s.omega) else {
        return Ok(out);
    };
    let w = DVector::from_column_slice(omega);
    let (expected, what) = seam
        .recorded_input(&x, &q, &w)
        .map_err(|e| format!("step {k}: recorded q = {:?}: {e}", s.q))?;
    let (r, _) = residual(u, expected.as_slice());
    out.input = r;
    if !(r <= tol.input) {
        return Err(format!(
            "step {k}: recorded u = {u:?} ≠ {what} = {:?} (u must be the plant input at t_k \
             that realises ω; ω = {omega:?})",
            expected.as_slice()
        ));
    }
    Ok(out)
}

/// The zero dynamics' `(θ, θ̇)` after a step `h` from `z` with `ω` held (RK4, `substeps`).
pub fn integrate_zero_dynamics(
    p: &dyn ZeroDynamics,
    z: [f64; 2],
    omega: [f64; 2],
    h: f64,
    substeps: usize,
) -> [f64; 2] {
    let dt = h / substeps as f64;
    let add = |z: [f64; 2], d: [f64; 2], s: f64| [z[0] + s * d[0], z[1] + s * d[1]];
    let mut z = z;
    for _ in 0..substeps {
        let k1 = p.field(z, omega);
        let k2 = p.field(add(z, k1, dt / 2.0), omega);
        let k3 = p.field(add(z, k2, dt / 2.0), omega);
        let k4 = p.field(add(z, k3, dt), omega);
        for i in 0..2 {
            z[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    z
}

/// The zero-dynamics check of the module docs: the largest residual, or the first step whose
/// recorded `(θ, θ̇)` the dynamics do not reach. 0 for plants without zero dynamics. The
/// samples must have passed [`check_sample`] (lengths, finite values).
pub fn check_zero_dynamics(
    scenario: &Scenario,
    episode: &Episode,
    tol: &Tolerances,
) -> Result<f64, String> {
    let Some(p) = scenario.plant.seam().zero_dynamics() else {
        return Ok(0.0);
    };
    let [c0, c1] = p.coords();
    let n = scenario.plant.plant().state_dim();
    let mut worst: f64 = 0.0;
    for pair in episode.samples.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let Some(omega) = &a.omega else { break };
        if a.x.len() != n || b.x.len() != n || omega.len() != 2 {
            return Err(format!(
                "step {}: recorded x or ω has the wrong length",
                a.k
            ));
        }
        let next = integrate_zero_dynamics(
            p,
            [a.x[c0], a.x[c1]],
            [omega[0], omega[1]],
            scenario.h,
            ZERO_DYNAMICS_SUBSTEPS,
        );
        let (r, i) = residual(&[b.x[c0], b.x[c1]], &next);
        worst = worst.max(r);
        if !(r <= tol.zero_dynamics) {
            return Err(format!(
                "step {}: recorded {} = {:?} ≠ {:?}, the zero dynamics integrated over step {} \
                 from the recorded (θ, θ̇) = {:?} (θ, θ̇ must follow {}, ω_k = {omega:?} held)",
                b.k,
                component(scenario, "x", [c0, c1][i]),
                b.x[[c0, c1][i]],
                next[i],
                a.k,
                [a.x[c0], a.x[c1]],
                p.law()
            ));
        }
    }
    Ok(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{episode, Provenance};
    use playsafe_dataset::SourceKind;
    use playsafe_plants::rollout::{rollout, Drive, StopAt};
    use playsafe_plants::{Plant, PlantModel};
    use std::path::Path;

    fn scenario(name: &str) -> Scenario {
        let datasets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
        Scenario::resolve(name, &datasets).unwrap()
    }

    /// A short recorded run of `scenario` under a smooth ω, as the recorder writes it.
    fn recorded(s: &Scenario, steps: usize, max_dt: f64) -> Episode {
        let base = match s.plant {
            PlantModel::Quadrotor2d(_) => 0.0,
            _ => -1.0,
        };
        let omega: Vec<DVector<f64>> = (0..steps)
            .map(|k| {
                let t = k as f64 * s.h;
                DVector::from_vec(vec![base + 0.5 * (3.0 * t).sin(), 0.8 * (2.0 * t).cos()])
            })
            .collect();
        let run = rollout(
            s,
            &[0.05, -0.05],
            Drive::Core(&omega),
            max_dt,
            StopAt::InputsEnd,
        )
        .unwrap();
        assert_eq!(run.samples.len(), steps + 1, "{:?}", run.ending);
        episode(
            s,
            &run,
            0,
            &[0.05, -0.05],
            Provenance {
                source: SourceKind::External,
                name: "test",
                settings: serde_json::json!({}),
            },
        )
    }

    fn check(s: &Scenario, e: &Episode) -> Result<Residuals, String> {
        check_episode(s, &LinearCore::for_plant(&s.plant), e, &Tolerances::CERTIFY)
    }

    #[test]
    fn recorded_runs_are_consistent_even_at_one_rk4_step_per_h() {
        for name in ["point-mass", "rigid-object", "quadrotor-2d"] {
            let s = scenario(name);
            for max_dt in [1e-3, s.h] {
                let r = check(&s, &recorded(&s, 100, max_dt)).unwrap();
                assert!(r.output == 0.0 && r.input < 1e-15, "{name}: {r:?}");
                assert!(r.state < 1e-12, "{name}: {r:?}");
                assert!(
                    r.zero_dynamics < ZERO_DYNAMICS_TOLERANCE / 100.0,
                    "{name}: {r:?}"
                );
            }
        }
    }

    #[test]
    fn each_field_is_named_when_it_disagrees() {
        let s = scenario("rigid-object");
        let base = recorded(&s, 60, 1e-3);
        let reason = |f: &dyn Fn(&mut Episode)| {
            let mut e = base.clone();
            f(&mut e);
            check(&s, &e).unwrap_err()
        };
        let r = reason(&|e| e.samples[17].y[0] += 5.0);
        assert!(
            r.starts_with("step 17: recorded y = [") && r.contains("≠ C q = ["),
            "{r}"
        );
        assert!(r.contains("(y must be the output of q)"), "{r}");
        let r = reason(&|e| e.samples[5].x[1] = 1e300);
        assert!(r.starts_with("step 5: recorded x[1] (Xdot) = 1e300"), "{r}");
        let r = reason(&|e| e.samples[5].x[3] = -1e7);
        assert!(r.contains("x[3] (Ydot)") && r.contains("plausible"), "{r}");
        let r = reason(&|e| e.samples[5].x[0] = f64::NAN);
        assert!(r.contains("x[0] (X) = NaN is not a finite number"), "{r}");
        let r = reason(&|e| e.samples[9].q[2] += 1e-3);
        assert!(
            r.starts_with("step 9: recorded q[2] = ") && r.contains("x[2] (Y)"),
            "{r}"
        );
        let r = reason(&|e| e.samples[9].x[1] += 1e-6);
        assert!(
            r.starts_with("step 9: recorded q[1] = ") && r.contains("x[1] (Xdot)"),
            "{r}"
        );
        // θ̇ is only checkable through the zero dynamics.
        let r = reason(&|e| e.samples[17].x[5] += 0.1);
        assert!(r.starts_with("step 17: recorded x[5] (thetadot) = "), "{r}");
        assert!(r.contains("zero dynamics integrated over step 16"), "{r}");
        // A wrong θ turns R(θ): the input check sees it first.
        let r = reason(&|e| e.samples[17].x[4] += 0.1);
        assert!(
            r.starts_with("step 17: recorded u = [") && r.contains("R(θ_k) ω_k"),
            "{r}"
        );
        // ... and at the terminal sample, where there is no input, the zero dynamics do.
        let last = base.samples.len() - 1;
        let r = reason(&|e| e.samples[last].x[4] += 1e-4);
        assert!(
            r.contains(&format!("step {last}: recorded x[4] (theta)")),
            "{r}"
        );
        // u rotated by 90° (‖u‖ kept) or scaled.
        let r = reason(&|e| {
            let u = e.samples[30].u.as_mut().unwrap();
            *u = vec![-u[1], u[0]];
        });
        assert!(r.starts_with("step 30: recorded u = "), "{r}");
        let r = reason(&|e| {
            e.samples[30]
                .u
                .as_mut()
                .unwrap()
                .iter_mut()
                .for_each(|v| *v *= 1.001)
        });
        assert!(r.starts_with("step 30: recorded u = "), "{r}");
    }

    #[test]
    fn point_mass_and_quadrotor_fields_are_named() {
        let s = scenario("point-mass");
        let base = recorded(&s, 40, 1e-3);
        let mut e = base.clone();
        e.samples[3].u.as_mut().unwrap()[0] += 1e-3;
        let r = check(&s, &e).unwrap_err();
        assert!(
            r.starts_with("step 3: recorded u = ") && r.contains("u = ω"),
            "{r}"
        );
        let mut e = base.clone();
        e.samples[3].x[3] -= 0.5;
        let r = check(&s, &e).unwrap_err();
        assert!(r.contains("q[3]") && r.contains("x[3] (Ydot)"), "{r}");

        let s = scenario("quadrotor-2d");
        let base = recorded(&s, 40, 1e-3);
        let mut e = base.clone();
        e.samples[7].x[5] += 0.1;
        let r = check(&s, &e).unwrap_err();
        assert!(r.starts_with("step 7: recorded x[5] (thetadot) = "), "{r}");
        assert!(r.contains("≠ Ξ(q)[5]"), "{r}");
        let mut e = base.clone();
        e.samples[7].u.as_mut().unwrap()[0] *= 1.01;
        let r = check(&s, &e).unwrap_err();
        assert!(
            r.starts_with("step 7: recorded u = ") && r.contains("Υ(q_k, ω_k)"),
            "{r}"
        );
        let mut e = base.clone();
        e.samples[7].y[1] -= 5.0;
        let r = check(&s, &e).unwrap_err();
        assert!(r.starts_with("step 7: recorded y = "), "{r}");
        // θ one turn further is the same attitude.
        let mut e = base.clone();
        e.samples[7].x[2] += std::f64::consts::TAU;
        check(&s, &e).unwrap();
        e.samples[7].x[2] += 0.01;
        let r = check(&s, &e).unwrap_err();
        assert!(r.contains("x[2] (theta)"), "{r}");
    }

    /// The scalar zero-dynamics field is the plant model's own `θ`, `θ̇` rows.
    #[test]
    fn zero_dynamics_field_is_the_plant_model() {
        let s = scenario("rigid-object");
        let PlantModel::RigidObject(p) = &s.plant else {
            unreachable!()
        };
        for (theta, thetadot, w) in [(0.3, -0.7, [1.2, -0.4]), (-2.0, 0.1, [0.0, 2.0])] {
            let x = DVector::from_vec(vec![0.1, 0.2, 0.3, 0.4, theta, thetadot]);
            let w = DVector::from_vec(w.to_vec());
            let (f, _) = s
                .transform()
                .plant_input(&x, &DVector::zeros(0), &w)
                .unwrap();
            let dx = p.dynamics(&x, &f);
            let z = p.field([theta, thetadot], [w[0], w[1]]);
            assert!((z[0] - dx[4]).abs() < 1e-15 && (z[1] - dx[5]).abs() < 1e-15);
        }
    }

    #[test]
    fn wrap_is_into_minus_pi_pi() {
        use std::f64::consts::{PI, TAU};
        assert_eq!(wrap(0.25), 0.25);
        assert!((wrap(TAU + 0.25) - 0.25).abs() < 1e-15);
        assert!((wrap(-TAU - 0.25) + 0.25).abs() < 1e-15);
        assert!((wrap(PI + 0.5) - (0.5 - PI)).abs() < 1e-15);
    }
}
