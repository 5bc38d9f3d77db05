//! The point mass (DESIGN.md §3): the rigid object's linear core used directly as the plant,
//! `q = x`, `u = ω`.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::{CoreLayout, GameCommand, InputRule, KindEntry, Params, PlantKind, StateCheck};
use crate::model::{AxisDrift, Plant, PlantModel};
use crate::scenario::InputBound;
use crate::transform::{check_len, empty, CoreTransform, TransformError};

/// `plant.kind = "point-mass"`.
pub(super) const ENTRY: KindEntry = KindEntry {
    name: "point-mass",
    params: &["bias", "stiffness", "damping"],
    parse: |p: &dyn Params| {
        Ok(PlantModel::PointMass(PointMass {
            bias: p.number("bias")?,
            stiffness: p.number("stiffness")?,
            damping: p.number("damping")?,
        }))
    },
};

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

impl CoreTransform for PointMass {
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
        check_len("x", x, 4)?;
        Ok(x.clone())
    }
    fn plant_input(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        check_len("x", x, 4)?;
        check_len("omega", omega, 2)?;
        Ok((omega.clone(), empty()))
    }
    fn core_input(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
        u: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("x", x, 4)?;
        check_len("u", u, 2)?;
        Ok(u.clone())
    }
    fn plant_state(
        &self,
        q: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        check_len("q", q, 4)?;
        Ok((q.clone(), empty()))
    }
}

impl PlantKind for PointMass {
    fn core_layout(&self) -> CoreLayout {
        CoreLayout::Axes(self.axis_drift())
    }
    /// `u = ω`: both bounds are bounds on `ω` as they stand.
    fn input_rule(&self, bound: &InputBound) -> Result<InputRule, String> {
        Ok(match bound {
            InputBound::Norm { max } => InputRule::CoreNorm { max: *max },
            InputBound::Box { lower, upper } => InputRule::CoreBox {
                lower: lower.clone(),
                upper: upper.clone(),
            },
        })
    }
    fn state_check(&self) -> StateCheck {
        StateCheck::CoreOfState {
            what: "q = x for the point mass",
        }
    }
    fn recorded_input(
        &self,
        _x: &DVector<f64>,
        _q: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, &'static str), TransformError> {
        Ok((omega.clone(), "ω (u = ω for the point mass)"))
    }
    fn game_command(&self) -> GameCommand {
        GameCommand::CoreInput
    }
}
