//! Integration tests of the C and the `no_std` Rust export (issue 22): equality with the Rust
//! reference, the closed loop under the compiled controller, the bare-metal build, what the
//! export writes and refuses, and the measured sizes and times.

mod bare_metal;
mod closed_loop;
mod common;
mod equality;
mod firmware;
mod measure;
mod output;
mod rust_build;
mod rust_crate;
