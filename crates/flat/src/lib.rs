//! # playsafe-flat
//!
//! The linear core `dq/dt = A q + c + B ω`, `y = C q` that every playsafe plant is transformed
//! into (DESIGN.md §2):
//!
//! * [`LinearCore`]: `(A, B, c, C)` per plant and chains of integrators of any order;
//! * [`Zoh`]: exact zero-order-hold discretisation `Φ(h)`, `Γ(h)` by one matrix exponential of
//!   the augmented matrix;
//! * [`Nominal`]: a nominal trajectory `(q*_k, ω*_k)` with its one-step defects;
//! * [`blend`]: convex combinations of nominals on one grid, and [`blend::settle`], a nominal
//!   continued to rest (DESIGN.md §2.3);
//! * [`spline`]: smoothing splines of sampled flat outputs and the exact nominal that follows
//!   them ([`spline::import`]), for trajectories known only by their outputs.
//!
//! The plant-side maps (`x ↦ q`, `F = R(θ) w`, the quadrotor's `Ξ`, `Υ`) are in
//! `playsafe-plants`; the tests in `tests/it/exactness.rs` prove that the two agree.

pub mod blend;
pub mod core;
pub mod nominal;
pub mod spline;
pub mod zoh;

pub use crate::core::LinearCore;
pub use nominal::{Nominal, NominalError};
pub use spline::{FitReport, FlatSpline, ImportSettings, SplineError, SplineSettings, Tracking};
pub use zoh::Zoh;
