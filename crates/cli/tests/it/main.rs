//! The integration tests of `playsafe-cli`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod common;
mod cli;
mod compare;
mod import;
mod shard;
mod validate;
mod game;
mod browser;
