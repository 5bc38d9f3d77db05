//! The integration tests of `playsafe-certify`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod blend;
mod certify;
mod common;
mod consistency;
mod heading;
mod merge_hostile;
mod quadrotor;
mod quadrotor_velocity;
mod sampled;
mod seam;
mod velocity;
