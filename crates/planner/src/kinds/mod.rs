//! What the planner knows of each flat plant kind whose input bound is not a set of core
//! inputs (DESIGN.md §3): one module per kind, each with the band's `constraints` (convex
//! inner approximations in one SCP iteration's program) and its `accelerations` (the route's
//! timing). The point mass and the rigid object need none: their bounds are sets of `ω`.
//! [`crate::scp`] and [`crate::profile`] dispatch on `InputRule` once each.

pub(crate) mod car;
pub(crate) mod quadrotor;
