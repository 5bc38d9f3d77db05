//! The certification pipeline (DESIGN.md §2, §2.1, §2.2, §4): datasets → validated nominals →
//! one tube per nominal (SDP with the α search) → covered ellipses → greedy cover of Init →
//! a certificate. The top of certify's DAG: [`certify`] streams the datasets through the
//! survey and finalizes; [`assemble`] covers tubes already in memory (the live game).

use std::path::PathBuf;
use std::time::Instant;

use playsafe_coverage::{greedy_cover, Ellipse};
use playsafe_plants::Scenario;

use crate::certificate::{build, Report, Tally};
use crate::error::CertifyError;
use crate::survey::{rederive, survey, Survey};
use crate::tube::{domain, CertifyOptions, Rejected, Tubed};

/// Certifies `scenario` from the dataset `files`: the streamed first pass
/// ([`crate::survey::survey`]) over all episodes, then the cover and the certificate
/// ([`finalize`]).
pub fn certify(
    scenario: &Scenario,
    files: &[PathBuf],
    options: &CertifyOptions,
) -> Result<Report, CertifyError> {
    let started = Instant::now();
    let survey = survey(scenario, files, options, None, &|| {})?;
    finalize(scenario, &survey, options, started)
}

/// The cover of Init by the ellipses of `tubed` (all in memory, as the live game keeps them)
/// and the certificate (DESIGN.md §2.2, §4): the greedy set cover picks the trajectories, in a
/// deterministic order. [`certify`] gives the same certificate from the same episodes.
/// `offered` counts the episodes tubed or rejected; the report counts no empty episode
/// ([`Report::empty`] is 0: the caller keeps none).
pub fn assemble(
    scenario: &Scenario,
    tubed: &[Tubed],
    rejected: &[Rejected],
    offered: usize,
    options: &CertifyOptions,
    started: Instant,
) -> Result<Report, CertifyError> {
    let domain = domain(scenario)?;
    let ellipses: Vec<Ellipse> = tubed.iter().map(|t| t.ellipse.clone()).collect();
    let selection = greedy_cover(&domain, &ellipses, &options.cover)?;
    let chosen: Vec<&Tubed> = selection.chosen.iter().map(|&i| &tubed[i]).collect();
    let best_radius = tubed
        .iter()
        .map(|t| t.tube.tau.sqrt() * t.r0)
        .fold(0.0, f64::max);
    let tally = Tally {
        candidates: tubed.len(),
        offered,
        empty: 0,
        best_radius,
        rejected: rejected.to_vec(),
    };
    Ok(build(
        scenario,
        &chosen,
        selection.proof,
        tally,
        options,
        started,
    ))
}

/// The cover of Init by the surveyed ellipses and the certificate (DESIGN.md §2.2, §4): the
/// greedy set cover over the summaries in [`crate::Order`], then the chosen tubes re-derived from the
/// datasets. `survey` must cover all episodes (merge the shards of a partial run first).
pub fn finalize(
    scenario: &Scenario,
    survey: &Survey,
    options: &CertifyOptions,
    started: Instant,
) -> Result<Report, CertifyError> {
    if let Some(s) = survey.shard {
        return Err(CertifyError::PartialSurvey {
            shard: s.to_string(),
            count: s.count,
        });
    }
    let dom = domain(scenario)?;
    let ellipses: Vec<Ellipse> = survey.tubes.iter().map(|t| t.ellipse.clone()).collect();
    let selection = greedy_cover(&dom, &ellipses, &options.cover)?;
    let chosen = rederive(scenario, survey, &selection.chosen, options)?;
    let best_radius = survey.tubes.iter().map(|t| t.radius).fold(0.0, f64::max);
    let rejected = survey
        .rejected
        .iter()
        .map(|r| Rejected {
            episode: r.episode.clone(),
            reason: r.reason.clone(),
        })
        .collect();
    let tally = Tally {
        candidates: survey.tubes.len(),
        offered: survey.offered,
        empty: survey.empty,
        best_radius,
        rejected,
    };
    let chosen: Vec<&Tubed> = chosen.iter().collect();
    Ok(build(
        scenario,
        &chosen,
        selection.proof,
        tally,
        options,
        started,
    ))
}
