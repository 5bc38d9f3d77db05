//! The integration tests of `playsafe-cli`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod arg_fuzz;
mod bag;
mod blend;
mod browser;
mod certify_sampled;
mod cli;
mod common;
mod compare;
mod datasets;
mod export;
mod game;
mod hostile_args;
mod import;
mod read_limits;
mod safe_output;
mod scene;
mod shard;
mod validate;
mod validate_sampled;
