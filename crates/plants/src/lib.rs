//! # playsafe-plants
//!
//! The nonlinear plants of playsafe and everything that is specific to one plant
//! (DESIGN.md §3):
//!
//! * [`kinds`]: the plant seam, one file per plant kind (its model, transform, scenario
//!   parameters and the facts the planner, the synthesis and the game need), dispatched by
//!   [`PlantModel`] alone;
//! * [`model`]: the plant models `dx/dt = f(x) + g(x) u`, `y = h(x)` behind the [`Plant`] trait
//!   (rigid object, paper eqs. (8)–(11); point mass; planar quadrotor, eqs. (32)–(34));
//! * [`transform`]: each plant's exact transform to its linear core (feedback linearization
//!   `F = R(θ) w`; the quadrotor's flat maps `Ξ`, `Υ` with the dynamic extension `(u1, u1')`);
//! * [`sim`]: fixed-step RK4 simulation, open loop or driven through a transform;
//! * [`rollout`]: a run from Init with Goal, Unsafe, `T_max` and the input bound checked at
//!   every RK4 substep — how every trajectory is validated independently of its producer;
//! * [`scenario`] and [`geometry`]: scenario files (Init, Goal, Unsafe, input bound, `h`,
//!   `T_max`) and the convex output-space sets they are made of;
//! * [`walk`]: symlink-safe folder walks (each folder entered once, each file offered once,
//!   sorted), shared by every command that looks for dataset files or scenarios.
//!
//! The linear core itself (`A`, `B`, `c`, `C`, exact discretisation, nominal trajectories)
//! lives in the `playsafe-flat` crate, which depends on this one.

pub mod geometry;
pub mod kinds;
pub mod model;
pub mod rollout;
pub mod scenario;
pub mod sim;
pub mod transform;
pub mod walk;

pub use geometry::{ConvexPolygon, Point, Region};
pub use kinds::{CoreLayout, GameCommand, Heading, InputRule, PlantKind, StateCheck, ZeroDynamics};
pub use model::{Car, Plant, PlantModel, PointMass, Quadrotor2d, RigidObject};
pub use scenario::{InitDomain, InitSet, InputBound, Scenario, ScenarioError};
pub use transform::{CoreTransform, TransformError};
