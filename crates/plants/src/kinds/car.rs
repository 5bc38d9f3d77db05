//! The car: a kinematic bicycle (DESIGN.md §3, issue 21), differentially flat with flat output
//! `η = (X, Y)`, `q = (X, Y, Ẋ, Ẏ)`, `ω = (Ẍ, Ÿ)` — a static flat map, no dynamic extension.
//!
//! `x = (X, Y, θ, v)`, `u = (a, δ)`: `Ẋ = v cos θ`, `Ẏ = v sin θ`, `θ̇ = v tan δ / L`, `v̇ = a`.
//! `q = T(x) = (X, Y, v cos θ, v sin θ)`; `Ξ(q)`: `θ = atan2(Ẏ, Ẋ)`, `v = ‖(Ẋ, Ẏ)‖`;
//! `Υ(q, ω)`: `a = (ẊẌ + ẎŸ)/v`, `tan δ = L (ẊŸ − ẎẌ)/v³`. The maps are singular at `v = 0`
//! (the heading of a standing car is not a function of its flat output), so a scenario fixes a
//! speed band `0 < v_min ≤ v ≤ v_max` that the certificate proves along the whole tube.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use super::{
    CoreLayout, GameCommand, Heading, InputRule, KindEntry, Params, PlantKind, StateCheck,
};
use crate::model::{Plant, PlantModel};
use crate::scenario::InputBound;
use crate::transform::{check_len, empty, CoreTransform, TransformError};

/// `plant.kind = "car"`.
pub(super) const ENTRY: KindEntry = KindEntry {
    name: "car",
    params: &["wheelbase", "speed"],
    parse: |p: &dyn Params| {
        let speed = p.pair("speed", "[v_min, v_max]")?;
        if !(speed[0] > 0.0 && speed[0] < speed[1]) {
            return Err(p.reject(
                "speed",
                &format!("{speed:?}"),
                "must be [v_min, v_max] with 0 < v_min < v_max (m/s): the car's flat map is \
                 singular at v = 0",
            ));
        }
        Ok(PlantModel::Car(Car {
            wheelbase: p.positive("wheelbase")?,
            speed,
        }))
    },
};

/// Kinematic bicycle with wheelbase `L` and speed band `[v_min, v_max]` (SI units, radians).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Car {
    /// `L`, the distance between the axles (m).
    pub wheelbase: f64,
    /// `[v_min, v_max]` (m/s), `0 < v_min < v_max`: the speeds the flat map is used at.
    pub speed: [f64; 2],
}

impl Plant for Car {
    fn kind(&self) -> &'static str {
        "car"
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
        &["X", "Y", "theta", "v"]
    }
    /// `f(x, 0) = (v cos θ, v sin θ, 0, 0)`.
    fn drift(&self, x: &DVector<f64>) -> DVector<f64> {
        let (s, c) = x[2].sin_cos();
        DVector::from_vec(vec![x[3] * c, x[3] * s, 0.0, 0.0])
    }
    /// The car is not control-affine (`θ̇ = v tan δ / L`): this is `∂f/∂u` at `u = 0`; the
    /// exact field is [`Plant::dynamics`].
    fn input_matrix(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let mut g = DMatrix::zeros(4, 2);
        g[(3, 0)] = 1.0;
        g[(2, 1)] = x[3] / self.wheelbase;
        g
    }
    fn dynamics(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let (s, c) = x[2].sin_cos();
        DVector::from_vec(vec![
            x[3] * c,
            x[3] * s,
            x[3] * u[1].tan() / self.wheelbase,
            u[0],
        ])
    }
    fn output(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![x[0], x[1]])
    }
    fn output_coords(&self) -> &'static [usize] {
        &[0, 1]
    }
}

impl Car {
    /// Smallest speed the flat maps accept: `10⁻⁶ v_min`. Below it `θ` is numerically undefined.
    pub fn singular_speed(&self) -> f64 {
        1e-6 * self.speed[0]
    }

    /// `T(x) = (X, Y, v cos θ, v sin θ)` without the speed-band check of
    /// [`CoreTransform::core_state`].
    fn flat_state(x: &DVector<f64>) -> DVector<f64> {
        let (s, c) = x[2].sin_cos();
        DVector::from_vec(vec![x[0], x[1], x[3] * c, x[3] * s])
    }

    fn check_speed(&self, q: &DVector<f64>) -> Result<f64, TransformError> {
        let v = q[2].hypot(q[3]);
        // `!(>)` also rejects NaN.
        if !(v > self.singular_speed()) {
            return Err(TransformError::SpeedSingular {
                speed: v,
                limit: self.singular_speed(),
            });
        }
        Ok(v)
    }

    /// `Ξ`: the plant state `x = (X, Y, θ, v)` of a flat state `q = (X, Y, Ẋ, Ẏ)`.
    pub fn xi(&self, q: &DVector<f64>) -> Result<DVector<f64>, TransformError> {
        check_len("q", q, 4)?;
        let v = self.check_speed(q)?;
        Ok(DVector::from_vec(vec![q[0], q[1], q[3].atan2(q[2]), v]))
    }

    /// `Υ`: the plant input `u = (a, δ)` that makes the flat output follow `q` with
    /// `(Ẍ, Ÿ) = ω`: `a = (Ẋ ω0 + Ẏ ω1)/v`, `δ = atan(L (Ẋ ω1 − Ẏ ω0)/v³)`.
    pub fn upsilon(
        &self,
        q: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("q", q, 4)?;
        check_len("omega", omega, 2)?;
        let v = self.check_speed(q)?;
        let a = (q[2] * omega[0] + q[3] * omega[1]) / v;
        let tan_delta = self.wheelbase * (q[2] * omega[1] - q[3] * omega[0]) / (v * v * v);
        Ok(DVector::from_vec(vec![a, tan_delta.atan()]))
    }
}

impl CoreTransform for Car {
    fn core_dim(&self) -> usize {
        4
    }
    fn extension_dim(&self) -> usize {
        0
    }
    /// `q = (X, Y, v cos θ, v sin θ)`; a speed outside the band is outside the domain the
    /// scenario certifies (and a speed near 0 outside the flat map's).
    fn core_state(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("x", x, 4)?;
        let v = x[3];
        if !(self.speed[0] <= v && v <= self.speed[1]) {
            return Err(TransformError::SpeedOutsideBand {
                speed: v,
                band: self.speed,
            });
        }
        Ok(Self::flat_state(x))
    }
    fn plant_input(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        check_len("x", x, 4)?;
        Ok((self.upsilon(&Self::flat_state(x), omega)?, empty()))
    }
    /// `ω = (a cos θ − v² sin θ tan δ / L, a sin θ + v² cos θ tan δ / L)`.
    fn core_input(
        &self,
        x: &DVector<f64>,
        _z: &DVector<f64>,
        u: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError> {
        check_len("x", x, 4)?;
        check_len("u", u, 2)?;
        let (s, c) = x[2].sin_cos();
        let lat = x[3] * x[3] * u[1].tan() / self.wheelbase;
        Ok(DVector::from_vec(vec![
            u[0] * c - lat * s,
            u[0] * s + lat * c,
        ]))
    }
    fn plant_state(
        &self,
        q: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError> {
        Ok((self.xi(q)?, empty()))
    }
}

impl PlantKind for Car {
    fn core_layout(&self) -> CoreLayout {
        CoreLayout::Chain {
            order: 1,
            outputs: 2,
        }
    }
    /// The box on `(a, δ)` through the flat map, with the speed band (DESIGN.md §3): the
    /// planner plans on convex inner approximations, the synthesis proves the band over the
    /// tube. A norm bound on `(a, δ)` mixes an acceleration with an angle and is refused.
    fn input_rule(&self, bound: &InputBound) -> Result<InputRule, String> {
        match bound {
            InputBound::Box { lower, upper } if lower.len() == 2 && upper.len() == 2 => {
                let half_pi = std::f64::consts::FRAC_PI_2;
                if !(lower[0] < 0.0 && 0.0 < upper[0]) {
                    return Err(format!(
                        "the car's acceleration band [{}, {}] must contain 0 in its interior \
                         (m/s²)",
                        lower[0], upper[0]
                    ));
                }
                if !(-half_pi < lower[1] && lower[1] < 0.0 && 0.0 < upper[1] && upper[1] < half_pi)
                {
                    return Err(format!(
                        "the car's steering band [{}, {}] must satisfy −π/2 < δ_lo < 0 < δ_hi < \
                         π/2 (radians)",
                        lower[1], upper[1]
                    ));
                }
                Ok(InputRule::CarBand {
                    car: *self,
                    lower: [lower[0], lower[1]],
                    upper: [upper[0], upper[1]],
                })
            }
            InputBound::Box { .. } => Err("the car needs a box input bound on (a, δ)".into()),
            InputBound::Norm { .. } => Err(
                "a norm bound on the car's (acceleration, steering angle) mixes units: give a box"
                    .into(),
            ),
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
        Ok((self.upsilon(q, omega)?, "Υ(q_k, ω_k) = (a, δ)"))
    }
    fn game_command(&self) -> GameCommand {
        GameCommand::Velocity
    }
    /// `q = (X, Y, v cos θ, v sin θ)`: an Init may vary `(X, Y, θ)`.
    fn heading(&self) -> Option<Heading> {
        Some(Heading {
            positions: [0, 1],
            theta: 2,
            speed: 3,
            velocity: [2, 3],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn car() -> Car {
        Car {
            wheelbase: 0.5,
            speed: [0.5, 2.0],
        }
    }

    proptest! {
        /// `T ∘ Ξ = id` on the speed band, and `Υ` inverts the core input map.
        #[test]
        fn flat_maps_are_inverse(
            pos in proptest::collection::vec(-5.0..5.0f64, 2),
            theta in -3.0..3.0f64,
            v in 0.5..2.0f64,
            u in proptest::collection::vec(-1.0..1.0f64, 2),
        ) {
            let p = car();
            let x = DVector::from_vec(vec![pos[0], pos[1], theta, v]);
            let q = p.core_state(&x, &empty()).unwrap();
            let (back, _) = p.plant_state(&q).unwrap();
            prop_assert!((back - &x).amax() < 1e-12);
            let u = DVector::from_vec(u);
            let w = p.core_input(&x, &empty(), &u).unwrap();
            let (u2, _) = p.plant_input(&x, &empty(), &w).unwrap();
            prop_assert!((u2 - &u).amax() < 1e-12);
        }

        /// `d/dt T(x) = (Ẋ, Ẏ, ω)` along the plant's field: the core is a double integrator.
        #[test]
        fn the_core_is_a_double_integrator(
            theta in -3.0..3.0f64,
            v in 0.5..2.0f64,
            u in proptest::collection::vec(-1.0..1.0f64, 2),
        ) {
            let p = car();
            let x = DVector::from_vec(vec![0.3, -0.1, theta, v]);
            let u = DVector::from_vec(u);
            let dx = p.dynamics(&x, &u);
            let eps = 1e-6;
            let q = |x: &DVector<f64>| {
                let (s, c) = x[2].sin_cos();
                DVector::from_vec(vec![x[0], x[1], x[3] * c, x[3] * s])
            };
            let dq = (q(&(&x + &dx * eps)) - q(&(&x - &dx * eps))) / (2.0 * eps);
            let w = p.core_input(&x, &empty(), &u).unwrap();
            let q0 = q(&x);
            prop_assert!((dq[0] - q0[2]).abs() < 1e-8 && (dq[1] - q0[3]).abs() < 1e-8);
            prop_assert!((dq[2] - w[0]).abs() < 1e-7 && (dq[3] - w[1]).abs() < 1e-7);
        }
    }

    #[test]
    fn the_maps_are_singular_at_rest_and_the_band_is_enforced() {
        let p = car();
        let q = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0]);
        let err = p.xi(&q).unwrap_err();
        assert!(matches!(err, TransformError::SpeedSingular { .. }), "{err}");
        assert!(err.to_string().contains("v = 0"), "{err}");
        let w = DVector::from_vec(vec![0.0, 0.0]);
        assert!(p.upsilon(&q, &w).is_err());
        let slow = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.2]);
        let err = p.core_state(&slow, &empty()).unwrap_err();
        assert!(err.to_string().contains("speed band"), "{err}");
        let nan = DVector::from_vec(vec![f64::NAN; 4]);
        assert!(p.xi(&nan).is_err());
        assert!(p.core_state(&nan, &empty()).is_err());
    }

    #[test]
    fn a_turn_by_hand() {
        // Driving along +X at 1 m/s, lateral acceleration 0.5 m/s²: curvature 0.5, so
        // tan δ = L κ = 0.25, and a = 0.
        let p = car();
        let q = DVector::from_vec(vec![0.0, 0.0, 1.0, 0.0]);
        let u = p.upsilon(&q, &DVector::from_vec(vec![0.0, 0.5])).unwrap();
        assert!(
            u[0].abs() < 1e-15 && (u[1] - 0.25f64.atan()).abs() < 1e-15,
            "{u}"
        );
        let bound = InputBound::Box {
            lower: vec![-1.0, -0.5],
            upper: vec![1.0, 0.5],
        };
        assert!(matches!(
            p.input_rule(&bound),
            Ok(InputRule::CarBand { .. })
        ));
        let wide = InputBound::Box {
            lower: vec![-1.0, -2.0],
            upper: vec![1.0, 0.5],
        };
        assert!(p.input_rule(&wide).unwrap_err().contains("π/2"));
        assert!(p.input_rule(&InputBound::Norm { max: 1.0 }).is_err());
    }
}
