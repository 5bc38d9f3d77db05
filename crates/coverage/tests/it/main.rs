//! The integration tests of `playsafe-coverage`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod boxes;
mod common;
mod greedy;
mod props;
mod prove;
