//! The certification pipeline (DESIGN.md §2, §2.1, §2.2, §4): datasets → validated nominals →
//! one tube per nominal (SDP with the α search) → covered ellipses → greedy cover of Init →
//! a certificate. The top of certify's DAG: [`certify`] streams the datasets through the
//! survey and finalizes; [`assemble`] covers tubes already in memory (the live game).

use std::path::PathBuf;
use std::time::Instant;

use playsafe_coverage::{greedy_boxes, greedy_cover, Ellipse, Ellipsoid};
use playsafe_plants::Scenario;

use crate::certificate::{build, Cover, Report, Tally};
use crate::error::CertifyError;
use crate::heading::{heading_cover, HeadingInit, HeadingTube};
use crate::survey::{rederive, survey, Survey};
use crate::tube::{box_domain, domain, CertifyOptions, Rejected, Tubed};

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
    let ellipses: Vec<Ellipse> = tubed.iter().map(|t| t.ellipse.clone()).collect();
    let heading = HeadingInit::of(scenario).map_err(CertifyError::OffsetMap)?;
    let tubes: Vec<Option<HeadingTube>> = tubed
        .iter()
        .map(|t| {
            heading
                .as_ref()
                .map(|h| HeadingTube::new(&t.tube.p, &t.candidate.nominal.q[0], t.r0, h))
        })
        .collect();
    let ellipsoids: Vec<Option<Ellipsoid>> = tubed.iter().map(|t| t.ellipsoid.clone()).collect();
    let sets = Sets {
        ellipses: &ellipses,
        ellipsoids: &ellipsoids,
        tubes: &tubes,
    };
    let (picked, proof) = choose(scenario, heading.as_ref(), &sets, options)?;
    let chosen: Vec<&Tubed> = picked.iter().map(|&i| &tubed[i]).collect();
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
    Ok(build(scenario, &chosen, proof, tally, options, started))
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
    let ellipses: Vec<Ellipse> = survey.tubes.iter().map(|t| t.ellipse.clone()).collect();
    let heading = HeadingInit::of(scenario).map_err(CertifyError::OffsetMap)?;
    let tubes: Vec<Option<HeadingTube>> = survey.tubes.iter().map(|t| t.heading.clone()).collect();
    let ellipsoids: Vec<Option<Ellipsoid>> =
        survey.tubes.iter().map(|t| t.ellipsoid.clone()).collect();
    let sets = Sets {
        ellipses: &ellipses,
        ellipsoids: &ellipsoids,
        tubes: &tubes,
    };
    let (picked, proof) = choose(scenario, heading.as_ref(), &sets, options)?;
    let chosen = rederive(scenario, survey, &picked, options)?;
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
    Ok(build(scenario, &chosen, proof, tally, options, started))
}

/// What each candidate covers: its 2-D ellipse, its ellipsoid (an Init in `p ≥ 3`
/// dimensions), its heading data (an Init over a heading).
pub(crate) struct Sets<'a> {
    /// The covered ellipses (2-D; the first two coordinates' block in `p ≥ 3` dimensions).
    pub ellipses: &'a [Ellipse],
    /// The covered ellipsoids of an Init in `p ≥ 3` dimensions.
    pub ellipsoids: &'a [Option<Ellipsoid>],
    /// The heading data of an Init over a heading.
    pub tubes: &'a [Option<HeadingTube>],
}

/// Chooses the trajectories of the cover and proves it: the greedy cover of a 2-D Init by the
/// ellipses, of a box Init in `p ≥ 3` dimensions by the ellipsoids, or the slab-by-slab cover
/// of an Init over a heading (DESIGN.md §2.2), whose tubes must all carry their heading data.
/// Returns candidate indices in pick order.
pub(crate) fn choose(
    scenario: &Scenario,
    heading: Option<&HeadingInit>,
    sets: &Sets<'_>,
    options: &CertifyOptions,
) -> Result<(Vec<usize>, Cover), CertifyError> {
    if let Some(domain) = box_domain(scenario)? {
        let ellipsoids: Vec<Ellipsoid> = sets
            .ellipsoids
            .iter()
            .cloned()
            .collect::<Option<_>>()
            .ok_or_else(|| {
                CertifyError::OffsetMap(format!(
                    "a surveyed tube lacks the {}-D ellipsoid an Init in {} dimensions needs (a partial certificate from before such Inits? survey it again)",
                    domain.dim(),
                    domain.dim()
                ))
            })?;
        let selection = greedy_boxes(&domain, &ellipsoids, &options.cover)?;
        return Ok((selection.chosen, Cover::Boxes(selection.proof)));
    }
    let Some(h) = heading else {
        let selection = greedy_cover(&domain(scenario)?, sets.ellipses, &options.cover)?;
        return Ok((selection.chosen, Cover::Plane(selection.proof)));
    };
    let tubes: Vec<HeadingTube> = sets
        .tubes
        .iter()
        .cloned()
        .collect::<Option<_>>()
        .ok_or_else(|| {
            CertifyError::OffsetMap(
                "a surveyed tube lacks the heading data an Init over a heading needs (a partial certificate from before heading Inits? survey it again)".into(),
            )
        })?;
    let (chosen, proof) = heading_cover(h, sets.ellipses, &tubes, &options.cover)?;
    Ok((chosen, Cover::Heading(proof)))
}
