//! The nonlinear plant models `dx/dt = f(x) + g(x) u`, `y = h(x)` (DESIGN.md §1, §3).

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::kinds::PlantKind;
pub use crate::kinds::{Car, PointMass, Quadrotor2d, RigidObject};
use crate::transform::CoreTransform;

/// A control-affine plant `dx/dt = f(x) + g(x) u`, `y = h(x)` (DESIGN.md §1).
pub trait Plant: Send + Sync {
    /// Plant kind as written in scenario files, e.g. `"rigid-object"`.
    fn kind(&self) -> &'static str;
    /// State dimension `n`.
    fn state_dim(&self) -> usize;
    /// Input dimension `m` (equal to the output dimension for every playsafe plant).
    fn input_dim(&self) -> usize;
    /// Output dimension (the dimension of `y`).
    fn output_dim(&self) -> usize;
    /// Names of the state coordinates, used by scenario files (`init.vary`, `init.fixed`).
    fn state_names(&self) -> &'static [&'static str];
    /// The drift `f(x)`.
    fn drift(&self, x: &DVector<f64>) -> DVector<f64>;
    /// The input matrix `g(x)` (`n × m`).
    fn input_matrix(&self, x: &DVector<f64>) -> DMatrix<f64>;
    /// The output `y = h(x)`.
    fn output(&self, x: &DVector<f64>) -> DVector<f64>;
    /// Indices `i` with `y_j = x_{i_j}`: every playsafe plant's output selects coordinates.
    fn output_coords(&self) -> &'static [usize];
    /// The vector field `f(x) + g(x) u`.
    fn dynamics(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        self.drift(x) + self.input_matrix(x) * u
    }
}

/// The per-axis linear drift `p'' = bias − stiffness·p + damping·p'` shared by the rigid object
/// (paper eqs. (8)–(9): bias 1, stiffness 1, damping 0.1) and the point mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisDrift {
    /// Constant force field term (paper: 1).
    pub bias: f64,
    /// Restoring coefficient (paper: 1, entering as `−p`).
    pub stiffness: f64,
    /// Velocity coefficient (paper: 0.1, destabilising since positive).
    pub damping: f64,
}

impl AxisDrift {
    /// Acceleration of one axis at position `p`, velocity `v`, without input.
    pub fn accel(&self, p: f64, v: f64) -> f64 {
        self.bias - self.stiffness * p + self.damping * v
    }
}

/// The rotation-like matrix `R(θ) = [−sin θ, cos θ; cos θ, sin θ]` of paper eq. (15).
/// It is symmetric and orthogonal, so `R = Rᵀ = R⁻¹` and `w = R(θ) F ⇔ F = R(θ) w`.
pub fn thrust_map(theta: f64) -> [[f64; 2]; 2] {
    let (s, c) = theta.sin_cos();
    [[-s, c], [c, s]]
}

/// A plant with its parameters, as named in a scenario's `[plant]` table (DESIGN.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PlantModel {
    /// See [`PointMass`].
    PointMass(PointMass),
    /// See [`RigidObject`].
    RigidObject(RigidObject),
    /// See [`Quadrotor2d`].
    #[serde(rename = "quadrotor-2d")]
    Quadrotor2d(Quadrotor2d),
    /// See [`Car`].
    Car(Car),
}

impl PlantModel {
    /// The model as a [`Plant`] trait object.
    pub fn plant(&self) -> &dyn Plant {
        self.seam()
    }

    /// The plant's exact transform to its linear core (DESIGN.md §2).
    pub fn transform(&self) -> &dyn CoreTransform {
        self.seam()
    }

    /// The plant's seam: the facts of its kind (core layout, input rule, state check, zero
    /// dynamics, game command; [`crate::kinds`]). The one `match` on the plant kind.
    pub fn seam(&self) -> &dyn PlantKind {
        match self {
            PlantModel::PointMass(p) => p,
            PlantModel::RigidObject(p) => p,
            PlantModel::Quadrotor2d(p) => p,
            PlantModel::Car(p) => p,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn thrust_map_is_symmetric_orthogonal_involution(theta in -10.0..10.0f64) {
            let r = thrust_map(theta);
            prop_assert_eq!(r[0][1], r[1][0]);
            for i in 0..2 {
                for j in 0..2 {
                    let rr: f64 = (0..2).map(|k| r[i][k] * r[k][j]).sum();
                    let id = if i == j { 1.0 } else { 0.0 };
                    prop_assert!((rr - id).abs() < 1e-15);
                }
            }
        }
    }

    #[test]
    fn rigid_object_matches_paper_equations() {
        let p = RigidObject {
            a: 0.25,
            b: 0.25,
            inertia: 0.5,
            bias: 1.0,
            stiffness: 1.0,
            damping: 0.1,
        };
        let x = DVector::from_vec(vec![0.3, -0.2, 0.7, 1.1, 0.4, -0.5]);
        let u = DVector::from_vec(vec![0.8, -1.3]);
        let dx = p.dynamics(&x, &u);
        let (s, c) = 0.4f64.sin_cos();
        // eq. (8)
        assert!((dx[1] - (-0.8 * s + -1.3 * c + 1.0 - 0.3 + 0.1 * -0.2)).abs() < 1e-15);
        // eq. (9)
        assert!((dx[3] - (0.8 * c + -1.3 * s + 1.0 - 0.7 + 0.1 * 1.1)).abs() < 1e-15);
        // eq. (10)
        assert!((dx[5] - (0.8 * 0.25 / 0.5 - -1.3 * 0.25 / 0.5)).abs() < 1e-15);
        assert_eq!(dx[4], -0.5);
    }

    #[test]
    fn quadrotor_matches_paper_equations() {
        let p = Quadrotor2d {
            mass: 1.0,
            gravity: 9.81,
            drag: 0.1,
            wind: [2.0, 0.0],
        };
        let x = DVector::from_vec(vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
        let u = DVector::from_vec(vec![9.0, 0.7]);
        let dx = p.dynamics(&x, &u);
        assert!((dx[3] - (0.1 * (2.0 - 0.4) - 9.0 * 0.3f64.sin())).abs() < 1e-15);
        assert!((dx[4] - (0.1 * (0.0 - 0.5) - 9.81 + 9.0 * 0.3f64.cos())).abs() < 1e-15);
        assert_eq!(dx[5], 0.7);
    }
}
