//! # playsafe-certify
//!
//! The heart of playsafe (DESIGN.md §2, §2.1, §2.2, §4): from datasets of nominal trajectories
//! to a certified controller covering Init.
//!
//! The modules form a DAG, bottom to top (the private ones are re-exported at the root):
//!
//! * [`consistency`]: the recorded `x`, `y`, `u` of an episode against its `q`, `ω` (part of
//!   validation);
//! * [`validate`]: dataset episode → [`validate::Candidate`] nominal (defects, swept clearance
//!   per step, goal margins, input margins) or the first reason it cannot be certified;
//! * [`band`]: a flat plant's input band over the tube (the quadrotor's `Υ`, the car's speed,
//!   acceleration and steering; interval and mean-value enclosures);
//! * `tube`: tubing — [`Certifier`] validates one episode and synthesises its tube
//!   ([`Tubed`], or [`Rejected`] with the first reason), the α search of `playsafe-lmi`;
//! * `split`: [`Order`] (the cover's deterministic tie-breaking) and [`Shard`] (a slice of the
//!   episodes);
//! * `survey`: certification at scale — datasets streamed, one [`TubeSummary`] per tube
//!   ([`survey()`]), the chosen tubes re-derived in a second pass;
//! * `certificate`: the [`Certificate`] and [`Report`] from the chosen tubes and their cover
//!   proof, and reading and writing certificate files;
//! * `pipeline`: [`certify`] (survey, then [`finalize`]: greedy cover of Init, crate
//!   `playsafe-coverage`, and the certificate) and [`assemble`] (the cover of tubes already in
//!   memory, as the live game keeps them);
//! * `shard`: [`PartialCertificate`]s of deterministic slices and their [`merge`];
//! * `error`: [`CertifyError`], [`PartialError`], [`CertificateError`];
//! * [`format`](mod@format): the certificate format `playsafe-cert/1`;
//! * [`compare`]: how well one source's nominals cover Init (the coverage curve);
//! * [`embedded`]: the scenario a dataset embeds against the scenario file (a difference is
//!   warned about, or refused by `playsafe certify --strict`);
//! * [`closed_loop`]: validation of the certified controller on the nonlinear plant;
//! * [`sampled_loop`]: validation of a robust certificate on the loop it covers (sampled
//!   state with error, held input, bounded disturbance families; DESIGN.md §4.2);
//! * [`controller`]: the certified feedback law for an initial state (dynamic for the
//!   quadrotor);
//! * [`record`]: episodes recorded from rollouts, with their provenance, and dataset files
//!   written from them;
//! * [`import`]: sampled flat outputs of an external source → spline fit → exact ZOH nominal →
//!   the nonlinear run → an `external` episode (`playsafe import`);
//! * [`radii`]: the radii a certificate states for each tube, at the samples and during the
//!   steps (continuous and sampled), for pictures;
//! * [`blend`]: while Init is not covered, blends of neighbouring valid nominals, validated
//!   like any episode (`playsafe certify --blend`, DESIGN.md §2.3);
//! * [`shares`]: each source's (each player's) share of a certificate's cover;
//! * [`until_covered`]: while Init is not covered, plan from the suggested offset, record and
//!   certify again (`playsafe certify --until-covered`; on `playsafe-planner`).
//!
//! Architecture invariant: the chain split/tube → survey → certificate → pipeline → shard has
//! no edge back (a test reads the `use crate::` lines), and nothing here prints.

pub mod band;
pub mod blend;
mod certificate;
pub mod closed_loop;
pub mod compare;
pub mod consistency;
pub mod controller;
pub mod embedded;
mod error;
pub mod format;
pub mod heading;
pub mod import;
mod pipeline;
pub mod radii;
pub mod record;
pub mod sampled;
pub mod sampled_loop;
mod shard;
pub mod shares;
mod split;
mod survey;
mod tube;
pub mod until_covered;
pub mod validate;

pub use certificate::{
    cert_scenario, read_certificate, write_certificate, Cover, Report, MAX_CERTIFICATE_BYTES,
};
pub use controller::{Controller, ControllerError};
pub use error::{CertificateError, CertifyError, PartialError};
pub use format::{Certificate, CERT_FORMAT};
pub use pipeline::{assemble, certify, finalize};
pub use shard::{
    merge, options_key, read_partial, write_partial, PartialCertificate, PARTIAL_FORMAT,
};
pub use split::{Order, Shard};
pub use survey::{survey, RejectedAt, Survey, SurveyedFile, TubeSummary};
pub use tube::{
    box_domain, domain, stated_form, suggestable, Certifier, CertifyOptions, Rejected, Tubed,
    ELLIPSE_INFLATION, MAX_ELLIPSE_INFLATION, R0,
};
pub use until_covered::{until_covered, NewData, Suggestion, UntilCoveredError};

#[cfg(test)]
mod dag {
    /// Each module of the chain with the modules it must not use.
    const FORBIDDEN: &[(&str, &str, &[&str])] = &[
        (
            "split",
            include_str!("split.rs"),
            &["tube", "survey", "certificate", "pipeline", "shard"],
        ),
        (
            "heading",
            include_str!("heading.rs"),
            &["tube", "survey", "certificate", "pipeline", "shard"],
        ),
        (
            "tube",
            include_str!("tube.rs"),
            &["survey", "certificate", "pipeline", "shard"],
        ),
        (
            "survey",
            include_str!("survey.rs"),
            &["certificate", "pipeline", "shard"],
        ),
        (
            "certificate",
            include_str!("certificate.rs"),
            &["survey", "pipeline", "shard"],
        ),
        ("pipeline", include_str!("pipeline.rs"), &["shard"]),
        ("blend", include_str!("blend/mod.rs"), &["shard"]),
        (
            "blend/targets",
            include_str!("blend/targets.rs"),
            &["shard"],
        ),
        ("blend/form", include_str!("blend/form.rs"), &["shard"]),
        ("blend/run", include_str!("blend/run.rs"), &["shard"]),
    ];

    #[test]
    fn the_certify_modules_form_a_chain() {
        for (name, text, forbidden) in FORBIDDEN {
            for line in text.lines().filter(|l| l.contains("crate::")) {
                for f in *forbidden {
                    assert!(
                        !line.contains(&format!("crate::{f}::"))
                            && !line.contains(&format!("crate::{f};")),
                        "{name}.rs uses {f}: {line}"
                    );
                }
            }
        }
    }
}
