//! Fixed-step RK4 simulation of the nonlinear plants (DESIGN.md §3), open loop and through a
//! transform to the linear core.

use nalgebra::DVector;

use crate::model::Plant;
use crate::transform::{CoreTransform, TransformError};

/// One classical fourth-order Runge–Kutta step of `dz/dt = field(z)` with step `dt`.
pub fn rk4_step<F>(field: F, z: &DVector<f64>, dt: f64) -> DVector<f64>
where
    F: Fn(&DVector<f64>) -> DVector<f64>,
{
    let k1 = field(z);
    let k2 = field(&(z + &k1 * (dt / 2.0)));
    let k3 = field(&(z + &k2 * (dt / 2.0)));
    let k4 = field(&(z + &k3 * dt));
    z + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
}

/// Like [`rk4_step`] for a vector field that can fail (e.g. a transform leaving its domain).
pub fn try_rk4_step<F, E>(field: F, z: &DVector<f64>, dt: f64) -> Result<DVector<f64>, E>
where
    F: Fn(&DVector<f64>) -> Result<DVector<f64>, E>,
{
    let k1 = field(z)?;
    let k2 = field(&(z + &k1 * (dt / 2.0)))?;
    let k3 = field(&(z + &k2 * (dt / 2.0)))?;
    let k4 = field(&(z + &k3 * dt))?;
    Ok(z + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0))
}

/// Number of RK4 substeps of length at most `max_dt` that divide a step `h` evenly.
pub fn substeps(h: f64, max_dt: f64) -> usize {
    ((h / max_dt) - 1e-9).ceil().max(1.0) as usize
}

/// Open-loop run of the plant from `x0` with plant inputs `inputs[k]` held on `[k h, (k+1) h)`
/// (zero-order hold), integrated by RK4 with `substeps` steps per `h`. Returns the `K + 1`
/// states at the grid points `t_k = k h`.
pub fn simulate_open_loop(
    plant: &dyn Plant,
    x0: &DVector<f64>,
    inputs: &[DVector<f64>],
    h: f64,
    substeps: usize,
) -> Vec<DVector<f64>> {
    let dt = h / substeps as f64;
    let mut states = Vec::with_capacity(inputs.len() + 1);
    let mut x = x0.clone();
    states.push(x.clone());
    for u in inputs {
        for _ in 0..substeps {
            x = rk4_step(|x| plant.dynamics(x, u), &x, dt);
        }
        states.push(x.clone());
    }
    states
}

/// One grid point of a run driven through a transform: plant state `x`, controller
/// (dynamic-extension) state `z`, and the applied plant input over the following step.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformedSample {
    /// Plant state at `t_k`.
    pub x: DVector<f64>,
    /// Controller extension state at `t_k` (empty for static feedback linearization).
    pub z: DVector<f64>,
}

/// Runs the nonlinear plant driven by linear-core inputs `omegas[k]` (held on each step `h`):
/// at every RK4 stage the plant input is `u = Υ(x, z, ω)` of the transform, so the closed
/// augmented system `(x, z)` is exactly equivalent to the linear core (DESIGN.md §2, §3).
/// Fails if the transform leaves its domain (e.g. the quadrotor's thrust reaching 0).
pub fn simulate_through_transform(
    plant: &dyn Plant,
    transform: &dyn CoreTransform,
    x0: &DVector<f64>,
    z0: &DVector<f64>,
    omegas: &[DVector<f64>],
    h: f64,
    substeps: usize,
) -> Result<Vec<TransformedSample>, TransformError> {
    let n = plant.state_dim();
    let dt = h / substeps as f64;
    let mut state = DVector::zeros(n + z0.len());
    state.rows_mut(0, n).copy_from(x0);
    state.rows_mut(n, z0.len()).copy_from(z0);
    let split = |s: &DVector<f64>| {
        (
            s.rows(0, n).into_owned(),
            s.rows(n, s.len() - n).into_owned(),
        )
    };
    let mut out = Vec::with_capacity(omegas.len() + 1);
    out.push(TransformedSample {
        x: x0.clone(),
        z: z0.clone(),
    });
    for omega in omegas {
        for _ in 0..substeps {
            state = try_rk4_step(
                |s| {
                    let (x, z) = split(s);
                    let (u, zdot) = transform.plant_input(&x, &z, omega)?;
                    let mut d = DVector::zeros(s.len());
                    d.rows_mut(0, n).copy_from(&plant.dynamics(&x, &u));
                    d.rows_mut(n, zdot.len()).copy_from(&zdot);
                    Ok(d)
                },
                &state,
                dt,
            )?;
        }
        let (x, z) = split(&state);
        out.push(TransformedSample { x, z });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RK4 on the harmonic oscillator converges at fourth order.
    #[test]
    fn rk4_is_fourth_order() {
        let field = |z: &DVector<f64>| DVector::from_vec(vec![z[1], -z[0]]);
        let err = |dt: f64| {
            let steps = (1.0 / dt).round() as usize;
            let mut z = DVector::from_vec(vec![1.0, 0.0]);
            for _ in 0..steps {
                z = rk4_step(field, &z, dt);
            }
            ((z[0] - 1f64.cos()).powi(2) + (z[1] + 1f64.sin()).powi(2)).sqrt()
        };
        let ratio = err(0.02) / err(0.01);
        assert!((ratio - 16.0).abs() < 0.5, "ratio {ratio}");
    }

    #[test]
    fn substeps_divide_step() {
        assert_eq!(substeps(0.02, 1e-3), 20);
        assert_eq!(substeps(0.02, 0.0021), 10);
        assert_eq!(substeps(0.001, 0.01), 1);
    }
}
