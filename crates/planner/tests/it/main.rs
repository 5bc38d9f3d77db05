//! The integration tests of `playsafe-planner`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod common;
mod plan;
mod shipped_plans;
