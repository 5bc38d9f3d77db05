//! # playsafe-certify
//!
//! The heart of playsafe (DESIGN.md §2, §2.1, §2.2, §4): from datasets of nominal trajectories
//! to a certified controller covering Init.
//!
//! * [`validate`]: dataset episode → [`validate::Candidate`] nominal (defects, swept clearance
//!   per step, goal margins, input margins) or the first reason it cannot be certified;
//! * [`consistency`]: the recorded `x`, `y`, `u` of an episode against its `q`, `ω` (part of
//!   validation);
//! * [`pipeline`]: tubes for every valid nominal (crate `playsafe-lmi`, with the α search),
//!   the greedy cover of Init (crate `playsafe-coverage`) and the [`Certificate`];
//! * [`survey`]: certification at scale — datasets streamed, one compact summary per tube, the
//!   chosen tubes re-derived in a second pass;
//! * [`shard`]: partial certificates of deterministic slices of the episodes and their merge;
//! * [`format`]: the certificate format `playsafe-cert/1`;
//! * [`quadrotor`]: the planar quadrotor's input band over the tube (`Υ` by intervals);
//! * [`compare`]: how well one source's nominals cover Init (the coverage curve);
//! * [`closed_loop`]: validation of the certified controller on the nonlinear plant;
//! * [`controller`]: the certified feedback law for an initial state (dynamic for the
//!   quadrotor).

pub mod closed_loop;
pub mod compare;
pub mod consistency;
pub mod controller;
pub mod format;
pub mod pipeline;
pub mod quadrotor;
pub mod record;
pub mod shard;
pub mod survey;
pub mod validate;

pub use controller::{Controller, ControllerError};
pub use format::{Certificate, CERT_FORMAT};
pub use pipeline::{
    certify, read_certificate, write_certificate, CertifyError, CertifyOptions, Report,
};
