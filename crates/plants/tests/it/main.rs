//! The integration tests of `playsafe-plants`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod scenarios;
