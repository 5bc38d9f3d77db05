//! The nonlinear plant models `dx/dt = f(x) + g(x) u`, `y = h(x)` (DESIGN.md §1, §3).

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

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

/// Point mass: the rigid object's linear core used directly as the plant.
/// `x = (X, Ẋ, Y, Ẏ)`, `u = ω = w`, `y = (X, Y)` (DESIGN.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PointMass {
    /// Constant force field term of each axis (see [`AxisDrift`]).
    pub bias: f64,
    /// Restoring coefficient of each axis.
    pub stiffness: f64,
    /// Velocity coefficient of each axis.
    pub damping: f64,
}

impl PointMass {
    /// The per-axis drift.
    pub fn axis_drift(&self) -> AxisDrift {
        AxisDrift {
            bias: self.bias,
            stiffness: self.stiffness,
            damping: self.damping,
        }
    }
}

impl Plant for PointMass {
    fn kind(&self) -> &'static str {
        "point-mass"
    }
    fn state_dim(&self) -> usize {
        4
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["X", "Xdot", "Y", "Ydot"]
    }
    fn drift(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![
            x[1],
            self.axis_drift().accel(x[0], x[1]),
            x[3],
            self.axis_drift().accel(x[2], x[3]),
        ])
    }
    fn input_matrix(&self, _x: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    }
    fn output(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![x[0], x[2]])
    }
    fn output_coords(&self) -> &'static [usize] {
        &[0, 2]
    }
}

/// Rigid object pushed by two off-centre thrusters, paper eqs. (8)–(11).
/// `x = (X, Ẋ, Y, Ẏ, θ, θ̇)`, `u = F = (F1, F2)`, `y = (X, Y)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RigidObject {
    /// Lever arm of thruster 1 (paper `a`).
    pub a: f64,
    /// Lever arm of thruster 2 (paper `b`).
    pub b: f64,
    /// Moment of inertia (paper `I`).
    pub inertia: f64,
    /// Constant force field term of each translational axis (paper: 1).
    pub bias: f64,
    /// Restoring coefficient of each translational axis (paper: 1).
    pub stiffness: f64,
    /// Velocity coefficient of each translational axis (paper: 0.1).
    pub damping: f64,
}

impl RigidObject {
    /// The per-axis drift of the translational axes.
    pub fn axis_drift(&self) -> AxisDrift {
        AxisDrift {
            bias: self.bias,
            stiffness: self.stiffness,
            damping: self.damping,
        }
    }
}

/// The rotation-like matrix `R(θ) = [−sin θ, cos θ; cos θ, sin θ]` of paper eq. (15).
/// It is symmetric and orthogonal, so `R = Rᵀ = R⁻¹` and `w = R(θ) F ⇔ F = R(θ) w`.
pub fn thrust_map(theta: f64) -> [[f64; 2]; 2] {
    let (s, c) = theta.sin_cos();
    [[-s, c], [c, s]]
}

impl Plant for RigidObject {
    fn kind(&self) -> &'static str {
        "rigid-object"
    }
    fn state_dim(&self) -> usize {
        6
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["X", "Xdot", "Y", "Ydot", "theta", "thetadot"]
    }
    fn drift(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![
            x[1],
            self.axis_drift().accel(x[0], x[1]),
            x[3],
            self.axis_drift().accel(x[2], x[3]),
            x[5],
            0.0,
        ])
    }
    fn input_matrix(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let r = thrust_map(x[4]);
        let mut g = DMatrix::zeros(6, 2);
        g[(1, 0)] = r[0][0];
        g[(1, 1)] = r[0][1];
        g[(3, 0)] = r[1][0];
        g[(3, 1)] = r[1][1];
        g[(5, 0)] = self.a / self.inertia;
        g[(5, 1)] = -self.b / self.inertia;
        g
    }
    fn output(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![x[0], x[2]])
    }
    fn output_coords(&self) -> &'static [usize] {
        &[0, 2]
    }
}

/// Planar quadrotor in a constant wind, paper eqs. (32)–(34).
/// `x = (X, Y, θ, Ẋ, Ẏ, θ̇)`, `u = (u1, u2)` (thrust, angular acceleration), `y = (X, Y)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quadrotor2d {
    /// Mass `m`.
    pub mass: f64,
    /// Gravitational acceleration `g`.
    pub gravity: f64,
    /// Friction coefficient `μ` of the wind drag.
    pub drag: f64,
    /// Wind velocity `(w_X, w_Y)`.
    pub wind: [f64; 2],
}

impl Plant for Quadrotor2d {
    fn kind(&self) -> &'static str {
        "quadrotor-2d"
    }
    fn state_dim(&self) -> usize {
        6
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        2
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["X", "Y", "theta", "Xdot", "Ydot", "thetadot"]
    }
    fn drift(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![
            x[3],
            x[4],
            x[5],
            self.drag * (self.wind[0] - x[3]),
            self.drag * (self.wind[1] - x[4]) - self.gravity,
            0.0,
        ])
    }
    fn input_matrix(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let (s, c) = x[2].sin_cos();
        let mut g = DMatrix::zeros(6, 2);
        g[(3, 0)] = -s / self.mass;
        g[(4, 0)] = c / self.mass;
        g[(5, 1)] = 1.0;
        g
    }
    fn output(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![x[0], x[1]])
    }
    fn output_coords(&self) -> &'static [usize] {
        &[0, 1]
    }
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
}

impl PlantModel {
    /// The model as a [`Plant`] trait object.
    pub fn plant(&self) -> &dyn Plant {
        match self {
            PlantModel::PointMass(p) => p,
            PlantModel::RigidObject(p) => p,
            PlantModel::Quadrotor2d(p) => p,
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
