//! The certified controller as a usable artefact (DESIGN.md §2, "Controller around a
//! nominal"): pick the trajectory whose covered ellipse contains the initial state, then
//! `ω(t) = ω*_k + K (q(t) − q̄_k(t − t_k))` and the plant input through the transform
//! (rigid object: `F = R(θ) ω`; quadrotor: `u = Υ(q, ω)` with `q = Ξ⁻¹(x, z)`, a dynamic
//! feedback whose own state is `z = (u1, u1')`, started at the scenario's `init.extension`).

use nalgebra::{DMatrix, DVector};
use playsafe_flat::{LinearCore, Zoh};
use playsafe_plants::{CoreTransform, Scenario, TransformError};

use crate::format::{CertTrajectory, Certificate};

/// Why a controller cannot be built or cannot act.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// Certificate and scenario do not belong together.
    #[error("the certificate is for scenario `{cert}`, not `{scenario}`")]
    WrongScenario {
        /// The certificate's scenario.
        cert: String,
        /// The scenario given.
        scenario: String,
    },
    /// The initial state is not an Init state of the scenario.
    #[error("x0 is not in Init: {0}")]
    NotInInit(String),
    /// No trajectory's covered ellipse contains the initial state.
    #[error("no certified trajectory serves the initial offset {0:?} (it is outside every covered ellipse)")]
    Uncovered(Vec<f64>),
    /// The certificate's numbers have the wrong shape.
    #[error("malformed certificate: {0}")]
    Malformed(String),
    /// The plant left the transform's domain.
    #[error("{0}")]
    Transform(String),
}

/// The feedback law of one certified trajectory.
#[derive(Clone, Debug)]
pub struct Controller {
    scenario: Scenario,
    core: LinearCore,
    trajectory: usize,
    d: Vec<f64>,
    h: f64,
    q: Vec<DVector<f64>>,
    omega: Vec<DVector<f64>>,
    k: DMatrix<f64>,
}

fn matrix(
    rows: &[Vec<f64>],
    r: usize,
    c: usize,
    what: &str,
) -> Result<DMatrix<f64>, ControllerError> {
    if rows.len() != r || rows.iter().any(|row| row.len() != c) {
        return Err(ControllerError::Malformed(format!(
            "{what} must be {r} × {c}"
        )));
    }
    Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
}

/// `(d − c)ᵀ M (d − c)` of a certificate ellipse (`+∞` if its shape does not fit `d`).
pub fn ellipse_value(t: &CertTrajectory, d: &[f64]) -> f64 {
    let e = &t.ellipse;
    if e.center.len() != d.len() || e.m.len() != d.len() || e.m.iter().any(|r| r.len() != d.len()) {
        return f64::INFINITY;
    }
    let v: Vec<f64> = d.iter().zip(&e.center).map(|(a, b)| a - b).collect();
    (0..v.len())
        .map(|i| (0..v.len()).map(|j| v[i] * e.m[i][j] * v[j]).sum::<f64>())
        .sum()
}

/// The core input of the sampled-data law at sample `k` (DESIGN.md §4.2):
/// `ω_k = ω*_k + K (q̂ − q*_k)`, relative to the **recorded sample** `q*_k` (not to a
/// continuous nominal), from the measured core state `q̂`.
pub fn sampled_core_input(
    q_star: &DVector<f64>,
    omega_star: &DVector<f64>,
    gain: &DMatrix<f64>,
    q_hat: &DVector<f64>,
) -> DVector<f64> {
    omega_star + gain * (q_hat - q_star)
}

/// The plant input the sampled-data controller computes at a sample and holds on
/// `[t_k, t_{k+1})` (DESIGN.md §4.2), from the measured plant state `x̂` of a static
/// transform: `q̂ = T(x̂)`, `ω_k` of [`sampled_core_input`], and `u_k` by
/// `CoreTransform::plant_input` at `x̂` (`u = ω` for the point mass, `F = R(θ̂) ω` for the
/// rigid object). Returns `(ω_k, u_k)`. The one definition used by the sampled loop
/// ([`crate::sampled_loop`]) and by the exported controller's tests of equality.
pub fn sampled_input(
    transform: &dyn CoreTransform,
    q_star: &DVector<f64>,
    omega_star: &DVector<f64>,
    gain: &DMatrix<f64>,
    x_hat: &DVector<f64>,
) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
    let z = DVector::zeros(0);
    let q_hat = transform.core_state(x_hat, &z)?;
    let omega = sampled_core_input(q_star, omega_star, gain, &q_hat);
    let (u, _) = transform.plant_input(x_hat, &z, &omega)?;
    Ok((omega, u))
}

/// The trajectory serving Init offset `d`: the first whose stated ellipse (an ellipsoid in
/// `p ≥ 3` dimensions) contains `d`; for an Init over a heading (no ellipse in `D`, DESIGN.md
/// §2: the stated ellipses are 2-D) the trajectory of the first covered cell of the proof that
/// contains `d`.
pub fn serving<'c>(cert: &'c Certificate, d: &[f64]) -> Option<(usize, &'c CertTrajectory)> {
    let ellipses_in_d = cert
        .trajectories
        .iter()
        .all(|t| t.ellipse.center.len() == d.len());
    if d.len() == 2 || ellipses_in_d {
        return cert
            .trajectories
            .iter()
            .enumerate()
            .find(|(_, t)| ellipse_value(t, d) <= 1.0);
    }
    let id = cert
        .coverage
        .cells
        .iter()
        .find(|c| c.verdict == "covered" && c.contains(d))?
        .trajectory?;
    cert.trajectories
        .iter()
        .enumerate()
        .find(|(_, t)| t.id == id)
}

impl Controller {
    /// The controller serving the initial plant state `x0`: the first certified trajectory
    /// whose covered ellipse contains `x0`'s Init offset ([`serving`]; over a heading, the
    /// trajectory of the proof's cell containing it).
    pub fn from_certificate(
        cert: &Certificate,
        scenario: &Scenario,
        x0: &DVector<f64>,
    ) -> Result<Self, ControllerError> {
        if cert.scenario.name != scenario.name {
            return Err(ControllerError::WrongScenario {
                cert: cert.scenario.name.clone(),
                scenario: scenario.name.clone(),
            });
        }
        let init = &scenario.init;
        if x0.len() != init.base_state.len() {
            return Err(ControllerError::NotInInit(format!(
                "x0 has {} entries, the plant {}",
                x0.len(),
                init.base_state.len()
            )));
        }
        let d: Vec<f64> = init.vary.iter().map(|&i| x0[i]).collect();
        for i in (0..x0.len()).filter(|i| !init.vary.contains(i)) {
            if x0[i] != init.base_state[i] {
                return Err(ControllerError::NotInInit(format!(
                    "x0[{i}] = {} but Init fixes it at {}",
                    x0[i], init.base_state[i]
                )));
            }
        }
        if !init.contains(&d) {
            return Err(ControllerError::NotInInit(format!(
                "offset {d:?} is outside Init"
            )));
        }
        let (id, t) = serving(cert, &d).ok_or_else(|| ControllerError::Uncovered(d.clone()))?;
        let core = LinearCore::for_plant(&scenario.plant);
        let (n, m) = (core.state_dim(), core.input_dim());
        let q =
            t.q.iter()
                .map(|v| DVector::from_vec(v.clone()))
                .collect::<Vec<_>>();
        let omega = t
            .omega
            .iter()
            .map(|v| DVector::from_vec(v.clone()))
            .collect::<Vec<_>>();
        if q.iter().any(|v| v.len() != n)
            || omega.iter().any(|v| v.len() != m)
            || q.len() != omega.len() + 1
            || omega.is_empty()
        {
            return Err(ControllerError::Malformed(format!(
                "trajectory {id}: nominal samples of the wrong size"
            )));
        }
        Ok(Self {
            scenario: scenario.clone(),
            trajectory: id,
            d,
            h: cert.scenario.h,
            q,
            omega,
            k: matrix(&t.k, m, n, "K")?,
            core,
        })
    }

    /// The serving trajectory's index in the certificate.
    pub fn trajectory(&self) -> usize {
        self.trajectory
    }

    /// The initial offset being served.
    pub fn offset(&self) -> &[f64] {
        &self.d
    }

    /// The gain `K`.
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// The nominal state `q̄(t)` (exact between samples) and the held `ω*_k`. Beyond the goal
    /// step the last step's flow is continued; the certificate promises nothing after `t_{k_g}`.
    pub fn nominal(&self, t: f64) -> (DVector<f64>, &DVector<f64>) {
        let k = (t / self.h).floor().max(0.0) as usize;
        self.nominal_at(k, t - k as f64 * self.h)
    }

    /// `q̄_k(s)` and `ω*_k` on step `k` at `s ∈ [0, h]` (for integrators that keep the step
    /// index explicit, so that `s = h` stays on step `k`).
    pub fn nominal_at(&self, k: usize, s: f64) -> (DVector<f64>, &DVector<f64>) {
        let last = self.omega.len() - 1;
        let (k, s) = if k > last {
            (last, s + (k - last) as f64 * self.h)
        } else {
            (k, s)
        };
        (
            Zoh::new(&self.core, s).apply(&self.q[k], &self.omega[k]),
            &self.omega[k],
        )
    }

    /// The core input `ω(t) = ω*_k + K (q − q̄_k(t − t_k))`.
    pub fn core_input(&self, t: f64, q: &DVector<f64>) -> DVector<f64> {
        let (qbar, w) = self.nominal(t);
        w + &self.k * (q - qbar)
    }

    /// The plant input for plant state `x` at time `t` (static transforms: rigid object
    /// `F = R(θ) ω`, point mass `u = ω`).
    pub fn input(&self, t: f64, x: &DVector<f64>) -> Result<DVector<f64>, ControllerError> {
        let transform = self.scenario.transform();
        if transform.extension_dim() > 0 {
            return Err(ControllerError::Transform(
                "this plant's controller is dynamic: use Controller::dynamic_input".into(),
            ));
        }
        let z = DVector::zeros(0);
        let q = transform
            .core_state(x, &z)
            .map_err(|e| ControllerError::Transform(e.to_string()))?;
        let w = self.core_input(t, &q);
        transform
            .plant_input(x, &z, &w)
            .map(|(u, _)| u)
            .map_err(|e| ControllerError::Transform(e.to_string()))
    }

    /// The controller's own initial state `z(0)`: the scenario's `init.extension` (empty for
    /// static transforms).
    pub fn initial_extension(&self) -> DVector<f64> {
        self.scenario.init.extension.clone()
    }

    /// The dynamic feedback (any plant; needed for the quadrotor): at plant state `x` and
    /// controller state `z`, `q = Ξ⁻¹(x, z)`, `ω = ω*_k + K (q − q̄_k)`, and the plant input
    /// `u` with the controller's state derivative `dz/dt` (`(u1', u1'')` for the quadrotor),
    /// such that `q` obeys the linear core exactly (DESIGN.md §2, §3).
    pub fn dynamic_input(
        &self,
        t: f64,
        x: &DVector<f64>,
        z: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), ControllerError> {
        let k = (t / self.h).floor().max(0.0) as usize;
        self.dynamic_input_at(k, t - k as f64 * self.h, x, z)
    }

    /// [`Controller::dynamic_input`] on step `k` at `s ∈ [0, h]` into it.
    pub fn dynamic_input_at(
        &self,
        k: usize,
        s: f64,
        x: &DVector<f64>,
        z: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), ControllerError> {
        let (qbar, w) = self.nominal_at(k, s);
        self.dynamic_input_from(x, z, &qbar, w)
    }

    /// `q̄_k(s)` and `ω*_k` with the ZOH flow `zoh` of duration `s` precomputed (closed-loop
    /// validation evaluates the same few stage times on every step). `k` is clamped to the
    /// last step.
    pub fn nominal_with(&self, k: usize, zoh: &Zoh) -> (DVector<f64>, &DVector<f64>) {
        let k = k.min(self.omega.len() - 1);
        (zoh.apply(&self.q[k], &self.omega[k]), &self.omega[k])
    }

    /// The dynamic feedback for a given nominal point: `q = Ξ⁻¹(x, z)`,
    /// `ω = ω* + K (q − q̄)`, and the plant input with `dz/dt`.
    pub fn dynamic_input_from(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
        qbar: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), ControllerError> {
        let transform = self.scenario.transform();
        let q = transform
            .core_state(x, z)
            .map_err(|e| ControllerError::Transform(e.to_string()))?;
        let w = omega + &self.k * (q - qbar);
        transform
            .plant_input(x, z, &w)
            .map_err(|e| ControllerError::Transform(e.to_string()))
    }
}
