//! The integration tests of `playsafe-report`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod browser;
mod car;
mod common;
mod disturbance;
mod heading;
mod report;
mod velocity;
