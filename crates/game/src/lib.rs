//! `playsafe-game`: the game of the paper's §II (issue 8). People play the plant in a browser
//! (or the operator model plays it over the same protocol); the server simulates the nonlinear
//! plant authoritatively, records every episode and certifies finished ones live.
//!
//! The protocol is in `PROTOCOL.md` beside this crate.

pub mod access;
pub mod addrs;
pub mod bot;
pub mod live;
mod player;
pub mod protocol;
pub mod recorder;
pub mod repair;
pub mod server;
pub mod session;

pub use server::{serve, Game, GameConfig, ServerLimits};
