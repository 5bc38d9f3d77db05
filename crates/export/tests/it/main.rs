//! Integration tests of the C export (issue 22): equality with the Rust reference, the closed
//! loop under the compiled controller, what the export writes and refuses, and the measured
//! sizes and times.

mod closed_loop;
mod common;
mod equality;
mod measure;
mod output;
