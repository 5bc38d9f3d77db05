//! The planar quadrotor in a constant wind (paper eqs. (32)–(34), DESIGN.md §3): differentially
//! flat with flat output `η = (X, Y)`, `q = (η, η', η'', η''') ∈ R⁸`, `ω = η''''`, through the
//! dynamic extension `z = (u1, u1')` (maps `Ξ`, `Ξ⁻¹`, `Υ`; Errata 2).

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::{CoreLayout, GameCommand, InputRule, KindEntry, Params, PlantKind, StateCheck};
use crate::model::{Plant, PlantModel};
use crate::scenario::InputBound;
use crate::transform::{check_len, CoreTransform, TransformError};

/// `plant.kind = "quadrotor-2d"`.
pub(super) const ENTRY: KindEntry = KindEntry {
    name: "quadrotor-2d",
    params: &["mass", "gravity", "drag", "wind"],
    parse: |p: &dyn Params| {
        let wind = p.pair("wind", "[w_X, w_Y]")?;
        Ok(PlantModel::Quadrotor2d(Quadrotor2d {
            mass: p.positive("mass")?,
            gravity: p.positive("gravity")?,
            drag: p.number("drag")?,
            wind,
        }))
    },
};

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

/// The flat-output derivatives of the quadrotor at one instant, in the specific-force form of
/// DESIGN.md §3: `a = (Ẍ − μ(w_X − Ẋ), Ÿ − μ(w_Y − Ẏ) + g)` and its first derivative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpecificForce {
    /// `a`, the thrust per unit mass as a vector: `u1/m · (−sin θ, cos θ)`.
    pub a: [f64; 2],
    /// `a'`.
    pub da: [f64; 2],
}

impl Quadrotor2d {
    /// Smallest thrust the flat maps accept: `10⁻⁶ m g`. Below it `θ` is numerically undefined.
    pub fn singular_thrust(&self) -> f64 {
        1e-6 * self.mass * self.gravity
    }

    /// `a` and `a'` from `q = (η, η', η'', η''')`.
    pub fn specific_force(&self, q: &DVector<f64>) -> SpecificForce {
        let mu = self.drag;
        let a = [
            q[4] - mu * (self.wind[0] - q[2]),
            q[5] - mu * (self.wind[1] - q[3]) + self.gravity,
        ];
        let da = [q[6] + mu * q[4], q[7] + mu * q[5]];
        SpecificForce { a, da }
    }

    fn check_thrust(&self, a: [f64; 2]) -> Result<f64, TransformError> {
        let thrust = self.mass * a[0].hypot(a[1]);
        let limit = self.singular_thrust();
        // `!(>)` also rejects NaN.
        if !(thrust > limit) {
            return Err(TransformError::ThrustSingular {
                thrust,
                limit,
                accel: a,
            });
        }
        Ok(thrust)
    }

    /// `Ξ`: the plant state `x = (X, Y, θ, Ẋ, Ẏ, θ̇)` of a flat state `q` (paper eq. (19)).
    pub fn xi(&self, q: &DVector<f64>) -> Result<DVector<f64>, TransformError> {
        check_len("q", q, 8)?;
        let SpecificForce { a, da } = self.specific_force(q);
        self.check_thrust(a)?;
        let n2 = a[0] * a[0] + a[1] * a[1];
        let theta = (-a[0]).atan2(a[1]);
        let dtheta = (a[0] * da[1] - da[0] * a[1]) / n2;
        Ok(DVector::from_vec(vec![
            q[0], q[1], theta, q[2], q[3], dtheta,
        ]))
    }

    /// The dynamic-extension state `z = (u1, u1')` along a flat state `q`.
    pub fn extension_state(&self, q: &DVector<f64>) -> Result<DVector<f64>, TransformError> {
        check_len("q", q, 8)?;
        let SpecificForce { a, da } = self.specific_force(q);
        let u1 = self.check_thrust(a)?;
        let na = u1 / self.mass;
        Ok(DVector::from_vec(vec![
            u1,
            self.mass * (a[0] * da[0] + a[1] * da[1]) / na,
        ]))
    }

    /// `Υ`: the plant input `u = (u1, u2)` that makes the flat output follow `q` with
    /// `η'''' = ω` (paper eq. (20)), together with `u1''` for the dynamic extension.
    /// Returns `(u, u1'')`.
    pub fn upsilon(
        &self,
        q: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, f64), TransformError> {
        check_len("q", q, 8)?;
        check_len("omega", omega, 2)?;
        let SpecificForce { a, da } = self.specific_force(q);
        let u1 = self.check_thrust(a)?;
        let mu = self.drag;
        let dda = [omega[0] + mu * q[6], omega[1] + mu * q[7]];
        let n2 = a[0] * a[0] + a[1] * a[1];
        let dn2 = 2.0 * (a[0] * da[0] + a[1] * da[1]);
        let num = a[0] * da[1] - da[0] * a[1];
        let dnum = a[0] * dda[1] - dda[0] * a[1];
        let u2 = (dnum * n2 - num * dn2) / (n2 * n2);
        let na = n2.sqrt();
        let a_da = a[0] * da[0] + a[1] * da[1];
        let dd_norm = (da[0] * da[0] + da[1] * da[1] + a[0] * dda[0] + a[1] * dda[1]) / na
            - a_da * a_da / (na * na * na);
        Ok((DVector::from_vec(vec![u1, u2]), self.mass * dd_norm))
    }
}

impl CoreTransform for Quadrotor2d {
    fn core_dim(&self) -> usize {
        8
    }
    fn extension_dim(&self) -> usize {
        2
    }
    /// `Ξ⁻¹(x, z)`: with `e(θ) = (−sin θ, cos θ)`, `a = u1/m · e`,
    /// `a' = u1'/m · e + u1/m · θ̇ · e'(θ)`, then `η'' = a + drag − g`, `η''' = a' − μ η''`.
    fn core_state(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("x", x, 6)?;
        check_len("z (u1, u1')", z, 2)?;
        let (u1, du1) = (z[0], z[1]);
        let (s, c) = x[2].sin_cos();
        let e = [-s, c];
        let de = [-c, -s];
        let a = [u1 / self.mass * e[0], u1 / self.mass * e[1]];
        // The thrust is the controller state u1 itself: it must be positive, not only |u1|.
        if !(u1 > self.singular_thrust()) {
            return Err(TransformError::ThrustSingular {
                thrust: u1,
                limit: self.singular_thrust(),
                accel: a,
            });
        }
        let da = [
            du1 / self.mass * e[0] + u1 / self.mass * x[5] * de[0],
            du1 / self.mass * e[1] + u1 / self.mass * x[5] * de[1],
        ];
        let mu = self.drag;
        let ddx = a[0] + mu * (self.wind[0] - x[3]);
        let ddy = a[1] + mu * (self.wind[1] - x[4]) - self.gravity;
        Ok(DVector::from_vec(vec![
            x[0],
            x[1],
            x[3],
            x[4],
            ddx,
            ddy,
            da[0] - mu * ddx,
            da[1] - mu * ddy,
        ]))
    }
    /// `Ẋ` enters `Ξ⁻¹` as `q[2] = Ẋ`, `Ẍ = a_x + μ(w_X − Ẋ)` and `X⃛ = a'_x − μẌ` with `a, a'`
    /// free of `Ẋ`: the slope `e_2 − μ e_4 + μ² e_6` (and `Ẏ`'s `e_3 − μ e_5 + μ² e_7`), the
    /// same as the checker's own model (`crates/check/src/plant/quadrotor.rs`).
    fn offset_slope(&self, coord: usize) -> Option<DVector<f64>> {
        let axis = match coord {
            3 => 0,
            4 => 1,
            _ => return None,
        };
        let mut col = DVector::zeros(8);
        col[2 + axis] = 1.0;
        col[4 + axis] = -self.drag;
        col[6 + axis] = self.drag * self.drag;
        Some(col)
    }
    fn plant_input(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        let q = self.core_state(x, z)?;
        let (u, dd_u1) = self.upsilon(&q, omega)?;
        Ok((u, DVector::from_vec(vec![z[1], dd_u1])))
    }
    fn core_input(
        &self,
        _x: &DVector<f64>,
        _z: &DVector<f64>,
        _u: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        Err(TransformError::NotStatic("planar quadrotor"))
    }
    fn plant_state(
        &self,
        q: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        Ok((self.xi(q)?, self.extension_state(q)?))
    }
}

impl PlantKind for Quadrotor2d {
    fn core_layout(&self) -> CoreLayout {
        CoreLayout::Chain {
            order: 3,
            outputs: 2,
        }
    }
    /// The box on `(thrust, u2)` through the flat maps; a norm bound on `(u1, u2)` mixes a
    /// force with an angular acceleration and is not supported.
    fn input_rule(&self, bound: &InputBound) -> Result<InputRule, String> {
        match bound {
            InputBound::Box { lower, upper } if lower.len() == 2 && upper.len() == 2 => {
                Ok(InputRule::FlatBand {
                    quad: *self,
                    lower: lower.clone(),
                    upper: upper.clone(),
                })
            }
            InputBound::Box { .. } => {
                Err("the quadrotor needs a box input bound on (u1, u2)".into())
            }
            InputBound::Norm { .. } => {
                Err("a norm bound on the quadrotor's (thrust, angular acceleration)".into())
            }
        }
    }
    /// `x = Ξ(q)`; `θ` (coordinate 2) up to whole turns.
    fn state_check(&self) -> StateCheck {
        StateCheck::StateOfCore { angles: &[2] }
    }
    fn recorded_input(
        &self,
        _x: &DVector<f64>,
        q: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, &'static str), TransformError> {
        Ok((self.upsilon(q, omega)?.0, "Υ(q_k, ω_k)"))
    }
    fn game_command(&self) -> GameCommand {
        GameCommand::Velocity
    }
}
