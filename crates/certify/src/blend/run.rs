//! `playsafe certify --blend` (DESIGN.md §2.3): certify, blend while the cover is
//! incomplete, write the valid blends, certify again.

use std::path::{Path, PathBuf};
use std::time::Instant;

use playsafe_dataset::{Episode, Replace};
use playsafe_plants::Scenario;

use crate::certificate::Report;
use crate::error::CertifyError;
use crate::pipeline::{certify, finalize};
use crate::record;
use crate::survey::{candidates, survey};
use crate::tube::CertifyOptions;

use super::{fill, BlendEvent, BlendOptions, Filled, Parent};

/// Most valid nominals [`certify_blended`] holds in memory as parents.
pub const MAX_PARENTS: usize = 5_000;

/// Why [`certify_blended`] stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum BlendRunError {
    /// The dataset of the blends could not be written.
    #[error(transparent)]
    Record(#[from] record::RecordError),
    /// Certification failed.
    #[error(transparent)]
    Certify(#[from] CertifyError),
    /// More valid nominals than [`MAX_PARENTS`].
    #[error("{valid} valid nominals: blending holds every one in memory, at most {MAX_PARENTS}; certify a subset of the data (or shards) with --blend")]
    TooMany {
        /// The valid nominals.
        valid: usize,
    },
}

/// Where [`certify_blended`] writes the valid blends.
#[derive(Debug, Clone, Copy)]
pub struct BlendData<'a> {
    /// The dataset file (inside the dataset root, so a certificate can name it).
    pub out: &'a Path,
    /// Whether an existing `out` may be replaced.
    pub replace: Replace,
}

/// What [`certify_blended`] did.
#[derive(Debug)]
pub struct Blended {
    /// The certification of the files, the blends' dataset among them when there is one.
    pub report: Report,
    /// The blending, unless the data covered Init already.
    pub filled: Option<Filled>,
    /// Blends written to the dataset: the valid ones the cover uses.
    pub written: usize,
}

/// `playsafe certify --blend`: certifies `files`; while the cover is incomplete, fills it
/// with blends ([`fill`], every valid nominal of the files a possible parent), writes the
/// valid blends its cover uses (episodes `0, 1, …`, in the order formed) to `data.out`
/// through the safe output path, adds it to
/// `files` and certifies again: the certificate's blends are ordinary episodes of a dataset
/// the checker re-reads.
pub fn certify_blended(
    scenario: &Scenario,
    files: &mut Vec<PathBuf>,
    options: &CertifyOptions,
    opts: &BlendOptions,
    data: BlendData,
    progress: &mut dyn FnMut(BlendEvent),
) -> Result<Blended, BlendRunError> {
    // Refused before any work: an Init over a heading, an `out` that may not be written.
    super::blending_certifier(scenario, options)?;
    playsafe_output::check_target(data.out, data.replace).map_err(record::RecordError::from)?;
    let started = Instant::now();
    let surveyed = survey(scenario, files, options, None, &|| {})?;
    let report = finalize(scenario, &surveyed, options, started)?;
    if report.proof.complete() {
        return Ok(Blended {
            report,
            filled: None,
            written: 0,
        });
    }
    if surveyed.tubes.len() > MAX_PARENTS {
        return Err(BlendRunError::TooMany {
            valid: surveyed.tubes.len(),
        });
    }
    let all: Vec<usize> = (0..surveyed.tubes.len()).collect();
    let pool: Vec<Parent> = candidates(scenario, &surveyed, &all, options)?
        .into_iter()
        .zip(&surveyed.tubes)
        .map(|(candidate, s)| Parent {
            candidate,
            ellipse: s.ellipse.clone(),
            ellipsoid: s.ellipsoid.clone(),
        })
        .collect();
    // (Named as given: the file does not exist yet; the final certification names it.)
    let name = data.out.display().to_string();
    let filled = fill(scenario, &pool, options, opts, &name, progress)?;
    // Only the blends the cover uses are written: the others are not data anyone needs.
    let used: Vec<usize> = filled
        .chosen
        .iter()
        .filter_map(|&i| i.checked_sub(pool.len()))
        .collect();
    let mut episodes: Vec<Episode> = filled
        .valid()
        .enumerate()
        .filter(|(i, _)| used.contains(i))
        .filter_map(|(_, b)| b.episode.clone())
        .collect();
    for (i, e) in episodes.iter_mut().enumerate() {
        e.start.episode = i as u64;
        e.end.episode = i as u64;
    }
    if episodes.is_empty() {
        return Ok(Blended {
            report,
            filled: Some(filled),
            written: 0,
        });
    }
    record::write_dataset(data.out, scenario, &episodes, data.replace)?;
    if !files.iter().any(|f| f == data.out) {
        files.push(data.out.to_path_buf());
    }
    let report = certify(scenario, files, options)?;
    Ok(Blended {
        report,
        filled: Some(filled),
        written: episodes.len(),
    })
}
