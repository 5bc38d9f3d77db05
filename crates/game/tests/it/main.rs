//! The integration tests of `playsafe-game`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod access;
mod bot;
mod common;
mod four_d;
mod live_blend;
mod load;
mod protocol;
