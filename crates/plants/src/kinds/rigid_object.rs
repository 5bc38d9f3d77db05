//! The rigid object (paper eqs. (8)–(11), DESIGN.md §3): feedback linearization `F = R(θ) w`
//! onto the point mass' core `q = (X, Ẋ, Y, Ẏ)`, with `(θ, θ̇)` as zero dynamics.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::{
    CoreLayout, GameCommand, InputRule, KindEntry, Params, PlantKind, StateCheck, ZeroDynamics,
};
use crate::model::{thrust_map, AxisDrift, Plant, PlantModel};
use crate::scenario::InputBound;
use crate::transform::{check_len, empty, CoreTransform, TransformError};

/// `plant.kind = "rigid-object"`.
pub(super) const ENTRY: KindEntry = KindEntry {
    name: "rigid-object",
    params: &["a", "b", "inertia", "bias", "stiffness", "damping"],
    parse: |p: &dyn Params| {
        Ok(PlantModel::RigidObject(RigidObject {
            a: p.number("a")?,
            b: p.number("b")?,
            inertia: p.positive("inertia")?,
            bias: p.number("bias")?,
            stiffness: p.number("stiffness")?,
            damping: p.number("damping")?,
        }))
    },
};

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

impl CoreTransform for RigidObject {
    fn core_dim(&self) -> usize {
        4
    }
    fn extension_dim(&self) -> usize {
        0
    }
    fn core_state(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("x", x, 6)?;
        Ok(x.rows(0, 4).into_owned())
    }
    /// `F = R(θ) w`, paper eq. (15) inverted (`R` is its own inverse).
    fn plant_input(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        check_len("x", x, 6)?;
        check_len("omega", omega, 2)?;
        let r = thrust_map(x[4]);
        let f = DVector::from_vec(vec![
            r[0][0] * omega[0] + r[0][1] * omega[1],
            r[1][0] * omega[0] + r[1][1] * omega[1],
        ]);
        Ok((f, empty()))
    }
    /// `w = R(θ) F`, paper eq. (15).
    fn core_input(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
        u: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("u", u, 2)?;
        // R(θ) is its own inverse, so the same map takes F to w.
        Ok(self.plant_input(x, z, u)?.0)
    }
    fn plant_state(
        &self,
        _q: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        Err(TransformError::NotFlat("rigid object (θ, θ̇)"))
    }
}

impl PlantKind for RigidObject {
    fn core_layout(&self) -> CoreLayout {
        CoreLayout::Axes(self.axis_drift())
    }
    /// `‖F‖ = ‖w‖` (`R(θ)` is orthogonal): a norm bound is the same bound on `ω`; a box on `F`
    /// holds on the ball inscribed in it, whatever `θ` is.
    fn input_rule(&self, bound: &InputBound) -> Result<InputRule, String> {
        Ok(match bound {
            InputBound::Norm { max } => InputRule::CoreNorm { max: *max },
            InputBound::Box { lower, upper } => InputRule::InscribedBall {
                lower: lower.clone(),
                upper: upper.clone(),
            },
        })
    }
    fn state_check(&self) -> StateCheck {
        StateCheck::CoreOfState {
            what: "q = (X, Ẋ, Y, Ẏ) = x[0..4] for the rigid object",
        }
    }
    fn recorded_input(
        &self,
        x: &DVector<f64>,
        _q: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, &'static str), TransformError> {
        let (f, _) = self.plant_input(x, &empty(), omega)?;
        Ok((f, "R(θ_k) ω_k (F = R(θ) w at the recorded θ)"))
    }
    fn zero_dynamics(&self) -> Option<&dyn ZeroDynamics> {
        Some(self)
    }
    fn game_command(&self) -> GameCommand {
        GameCommand::CoreInput
    }
}

/// `(θ, θ̇)` at state coordinates 4, 5 with `θ̈ = (a F1 − b F2)/I`, `F = R(θ) ω` (paper eq. (10)).
impl ZeroDynamics for RigidObject {
    fn coords(&self) -> [usize; 2] {
        [4, 5]
    }
    fn field(&self, z: [f64; 2], omega: [f64; 2]) -> [f64; 2] {
        let r = thrust_map(z[0]);
        let f1 = r[0][0] * omega[0] + r[0][1] * omega[1];
        let f2 = r[1][0] * omega[0] + r[1][1] * omega[1];
        [z[1], (self.a * f1 - self.b * f2) / self.inertia]
    }
    fn law(&self) -> &'static str {
        "θ̈ = (a F1 − b F2)/I with F = R(θ) ω"
    }
}
