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

use crate::model::{thrust_map, PlantModel, PointMass, Quadrotor2d, RigidObject};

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
}

impl PlantModel {
    /// The plant's exact transform to its linear core.
    pub fn transform(&self) -> &dyn CoreTransform {
        match self {
            PlantModel::PointMass(p) => p,
            PlantModel::RigidObject(p) => p,
            PlantModel::Quadrotor2d(p) => p,
        }
    }
}

fn check_len(what: &'static str, v: &DVector<f64>, expected: usize) -> Result<(), TransformError> {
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

fn empty() -> DVector<f64> {
    DVector::zeros(0)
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

#[cfg(test)]
mod tests {
    use super::*;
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
