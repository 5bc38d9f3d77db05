//! The integration tests of `playsafe-lmi`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod common;
mod known_answers;
mod properties;
mod sdp_data;
mod search;
