//! The integration tests of `playsafe-check`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod binding;
mod boxes;
mod car;
mod corpus;
mod extra;
mod fuzz;
mod heading;
mod hostile;
mod independence;
mod quadrotor;
mod quadrotor_velocity;
mod sampled;
