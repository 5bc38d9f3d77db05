//! Exact transforms between each plant and its linear core `dq/dt = A q + c + B ω`
//! (DESIGN.md §2, §3).
//!
//! * point mass: the plant *is* its linear core, `q = x`, `u = ω`;
//! * rigid object (feedback linearization, paper §III): `q = (X, Ẋ, Y, Ẏ)` and `F = R(θ) w`;
//!   `θ` is zero dynamics;
//! * planar quadrotor (differential flatness, paper §IV, Errata 2): flat output `η = (X, Y)`,
//!   `q = (η, η', η'', η''') ∈ R⁸`, `ω = η''''`. The controller is dynamic: its state
//!   `z = (u1, u1')` makes `(x, z) ↔ q` a bijection while `u1 > 0` (maps `Ξ`, `Ξ⁻¹`, `Υ`).

use nalgebra::DVector;

/// Why a transform cannot be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TransformError {
    /// The quadrotor's thrust is (nearly) zero: `θ = atan2(−a_x, a_y)` and the flat maps are
    /// undefined or not smooth there (paper condition (C1), DESIGN.md §2 condition 4).
    #[error(
        "thrust u1 = {thrust:.6e} N is not above {limit:.1e} N: the quadrotor's flat maps Ξ/Υ are \
         singular as u1 → 0 (the required acceleration a = {accel:?} m/s² is free fall), so this \
         state is outside the domain of the flat transform"
    )]
    ThrustSingular {
        /// The thrust `u1 = m‖a‖` at the point.
        thrust: f64,
        /// The smallest thrust the transform accepts.
        limit: f64,
        /// The required specific force `a` of DESIGN.md §3.
        accel: [f64; 2],
    },
    /// The car's speed is (nearly) zero: its heading `θ = atan2(Ẏ, Ẋ)` and the flat maps are
    /// undefined there (DESIGN.md §3).
    #[error(
        "speed v = {speed:.6e} m/s is not above {limit:.1e} m/s: the car's flat maps Ξ/Υ are \
         singular at v = 0 (a standing car's heading is not a function of its path)"
    )]
    SpeedSingular {
        /// `‖(Ẋ, Ẏ)‖` at the point.
        speed: f64,
        /// The smallest speed the transform accepts.
        limit: f64,
    },
    /// The car's speed lies outside the scenario's speed band.
    #[error("speed v = {speed} m/s outside the car's speed band [{}, {}] m/s", band[0], band[1])]
    SpeedOutsideBand {
        /// The speed.
        speed: f64,
        /// `[v_min, v_max]`.
        band: [f64; 2],
    },
    /// A vector of the wrong length was passed.
    #[error("{what} has length {got}, the plant needs {expected}")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length required.
        expected: usize,
    },
    /// The core input is not a function of the plant input alone (dynamic extension).
    #[error("the {0} needs the thrust's second derivative to define ω: give core inputs ω instead of plant inputs")]
    NotStatic(&'static str),
    /// The plant state is not a function of `q` (zero dynamics).
    #[error(
        "the {0} has zero dynamics: its full state is not determined by the linear-core state q"
    )]
    NotFlat(&'static str),
}

/// A plant's exact transform to its linear core (DESIGN.md §2).
pub trait CoreTransform: Send + Sync {
    /// Dimension `N` of the linear-core state `q`.
    fn core_dim(&self) -> usize;
    /// Dimension of the controller's own state `z` (dynamic extension); 0 for static maps.
    fn extension_dim(&self) -> usize;
    /// The linear-core state `q = T(x, z)`.
    fn core_state(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError>;
    /// The plant input `u` and extension derivative `dz/dt` that realise the core input `ω`
    /// at `(x, z)`, so that `q = T(x, z)` obeys `dq/dt = A q + c + B ω` exactly.
    fn plant_input(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
        omega: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), TransformError>;
    /// The core input `ω` that a plant input `u` realises at `(x, z)`, for static transforms
    /// (rigid object: `w = R(θ) F`; point mass: `ω = u`). The quadrotor's `ω = η''''` depends
    /// on `u1''`, which a plant input does not define: it returns [`TransformError::NotStatic`].
    fn core_input(
        &self,
        x: &DVector<f64>,
        z: &DVector<f64>,
        u: &DVector<f64>,
    ) -> Result<DVector<f64>, TransformError>;
    /// The plant and controller state `(x, z)` with `T(x, z) = q` (for flat plants, `Ξ(q)`).
    fn plant_state(&self, q: &DVector<f64>)
        -> Result<(DVector<f64>, DVector<f64>), TransformError>;
    /// The slope `∂q/∂x_i` of `T` in plant coordinate `i` where `T` is affine in `x_i` with a
    /// slope that is not 0/±1 (a column of the offset map `Π`, DESIGN.md §2 "Covered initial
    /// states"): the quadrotor's start velocities. `None` where `T` copies `x_i` into `q`
    /// (found numerically) or is not affine in it.
    fn offset_slope(&self, _coord: usize) -> Option<DVector<f64>> {
        None
    }
}

pub(crate) fn check_len(
    what: &'static str,
    v: &DVector<f64>,
    expected: usize,
) -> Result<(), TransformError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(TransformError::Dimension {
            what,
            got: v.len(),
            expected,
        })
    }
}

pub(crate) fn empty() -> DVector<f64> {
    DVector::zeros(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Quadrotor2d;
    use proptest::prelude::*;

    fn quad() -> Quadrotor2d {
        Quadrotor2d {
            mass: 1.0,
            gravity: 9.81,
            drag: 0.1,
            wind: [2.0, 0.0],
        }
    }

    proptest! {
        /// `Ξ⁻¹ ∘ (Ξ, z) = id` wherever the thrust is positive.
        #[test]
        fn flat_maps_are_inverse(q in proptest::collection::vec(-3.0..3.0f64, 8)) {
            let p = quad();
            let q = DVector::from_vec(q);
            let (x, z) = p.plant_state(&q).unwrap();
            let back = p.core_state(&x, &z).unwrap();
            prop_assert!((back - &q).amax() < 1e-12);
        }

        /// `Υ` agrees with a finite difference of `Ξ` along `q' = A q + B ω`.
        #[test]
        fn upsilon_is_the_derivative_of_xi(
            q in proptest::collection::vec(-2.0..2.0f64, 8),
            w in proptest::collection::vec(-2.0..2.0f64, 2),
        ) {
            let p = quad();
            let q = DVector::from_vec(q);
            let w = DVector::from_vec(w);
            let flow = |s: f64| {
                // Exact chain-integrator flow for constant ω: a quartic in s.
                let mut out = q.clone();
                for i in 0..2 {
                    let (p0, v0, a0, j0) = (q[i], q[2 + i], q[4 + i], q[6 + i]);
                    out[i] = p0 + v0 * s + a0 * s * s / 2.0 + j0 * s.powi(3) / 6.0 + w[i] * s.powi(4) / 24.0;
                    out[2 + i] = v0 + a0 * s + j0 * s * s / 2.0 + w[i] * s.powi(3) / 6.0;
                    out[4 + i] = a0 + j0 * s + w[i] * s * s / 2.0;
                    out[6 + i] = j0 + w[i] * s;
                }
                out
            };
            let eps = 1e-4;
            let (u, dd_u1) = p.upsilon(&q, &w).unwrap();
            let th = |s: f64| p.xi(&flow(s)).unwrap()[5];
            let u1 = |s: f64| p.extension_state(&flow(s)).unwrap()[1];
            let fd_u2 = (th(eps) - th(-eps)) / (2.0 * eps);
            let fd_u1dd = (u1(eps) - u1(-eps)) / (2.0 * eps);
            prop_assert!((u[1] - fd_u2).abs() < 1e-5 * (1.0 + u[1].abs()));
            prop_assert!((dd_u1 - fd_u1dd).abs() < 1e-5 * (1.0 + dd_u1.abs()));
        }
    }

    #[test]
    fn hover_state_maps_to_rest() {
        let p = quad();
        let x = DVector::from_vec(vec![0.1, -0.2, 0.020384535910188902, 0.0, 0.0, 0.0]);
        let z = DVector::from_vec(vec![9.812038524180386, 0.0]);
        let q = p.core_state(&x, &z).unwrap();
        assert!(q.rows(2, 6).amax() < 1e-14, "{q}");
    }

    #[test]
    fn upsilon_fails_clearly_in_free_fall() {
        let p = quad();
        // Ÿ = −g with the wind drag cancelled: a = 0, the thrust vanishes.
        let q = DVector::from_vec(vec![0.0, 0.0, 2.0, 0.0, 0.0, -9.81, 0.0, 0.0]);
        let w = DVector::from_vec(vec![0.0, 0.0]);
        let err = p.upsilon(&q, &w).unwrap_err();
        assert!(matches!(err, TransformError::ThrustSingular { .. }));
        assert!(err.to_string().contains("singular as u1 → 0"), "{err}");
        assert!(p.xi(&q).is_err());
        // Approaching the singularity from above still works, then fails.
        let mut near = q.clone();
        near[5] += 1e-3;
        assert!(p.upsilon(&near, &w).is_ok());
        near[5] = -9.81 + 1e-7;
        assert!(p.upsilon(&near, &w).is_err());
        let z = DVector::from_vec(vec![0.0, 0.0]);
        assert!(p.core_state(&DVector::zeros(6), &z).is_err());
        let nan = DVector::from_vec(vec![f64::NAN; 8]);
        assert!(p.xi(&nan).is_err());
    }

    #[test]
    fn dimension_errors_are_reported() {
        let p = quad();
        let err = p.xi(&DVector::zeros(6)).unwrap_err();
        assert_eq!(err.to_string(), "q has length 6, the plant needs 8");
    }
}
