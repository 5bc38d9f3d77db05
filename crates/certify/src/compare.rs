//! Comparing trajectory sources (issue 9): how well the nominals of one source — people, the
//! operator model, the planner, an external tool — cover Init, measured by certifying each
//! source's datasets alone (DESIGN.md §2, §2.2).

use std::path::PathBuf;
use std::time::Instant;

use playsafe_coverage::{greedy_cover, prove_cover, Ellipse};
use playsafe_plants::Scenario;
use serde::Serialize;

use crate::error::CertifyError;
use crate::survey::survey;
use crate::tube::{domain, CertifyOptions};

/// The comparison numbers of one source.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SourceStats {
    /// `kind (name)`, from the episodes' source kinds and names.
    pub label: String,
    /// The dataset files.
    pub files: Vec<String>,
    /// Episodes offered.
    pub episodes: usize,
    /// Episodes that got a tube.
    pub valid: usize,
    /// The first rejection reasons (up to 5), for the curious.
    pub rejections: Vec<String>,
    /// Radii of the disks of Init offsets the tubes cover, sorted ascending.
    pub radii: Vec<f64>,
    /// Decay rates of the tubes, sorted ascending.
    pub alphas: Vec<f64>,
    /// The coverage curve: the certified covered fraction of Init after the greedy cover's
    /// first `1, 2, …` trajectories (best first).
    pub curve: Vec<f64>,
    /// Trajectories the greedy cover needs for full coverage, if it gets there.
    pub needed: Option<usize>,
    /// Wall time of the certification, seconds.
    pub seconds: f64,
}

impl SourceStats {
    /// The valid fraction of the episodes.
    pub fn valid_fraction(&self) -> f64 {
        if self.episodes == 0 {
            0.0
        } else {
            self.valid as f64 / self.episodes as f64
        }
    }

    /// The `p`-quantile (`0 ≤ p ≤ 1`, nearest rank) of sorted values.
    pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
        if sorted.is_empty() {
            return None;
        }
        let i = ((sorted.len() - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize;
        Some(sorted[i])
    }
}

fn label_of(kinds: &[(String, String)]) -> String {
    let mut seen: Vec<String> = Vec::new();
    for (kind, name) in kinds {
        let l = format!("{kind} ({name})");
        if !seen.contains(&l) {
            seen.push(l);
        }
    }
    match seen.len() {
        0 => "empty".into(),
        1..=2 => seen.join(", "),
        n => format!("{}, … ({n} sources)", seen[..2].join(", ")),
    }
}

/// Certifies one source's `files` alone and measures it.
pub fn compare_source(
    scenario: &Scenario,
    files: &[PathBuf],
    options: &CertifyOptions,
) -> Result<SourceStats, CertifyError> {
    let started = Instant::now();
    let dom = domain(scenario)?;
    let surveyed = survey(scenario, files, options, None, &|| {})?;
    let ellipses: Vec<Ellipse> = surveyed.tubes.iter().map(|t| t.ellipse.clone()).collect();
    let selection = greedy_cover(&dom, &ellipses, &options.cover)?;
    let mut curve = Vec::with_capacity(selection.chosen.len());
    for n in 1..=selection.chosen.len() {
        let first: Vec<Ellipse> = selection.chosen[..n]
            .iter()
            .map(|&i| ellipses[i].clone())
            .collect();
        curve.push(prove_cover(&dom, &first, &options.cover)?.covered_fraction);
    }
    let mut radii: Vec<f64> = surveyed.tubes.iter().map(|t| t.radius).collect();
    radii.sort_by(f64::total_cmp);
    let mut alphas: Vec<f64> = surveyed.tubes.iter().map(|t| t.alpha).collect();
    alphas.sort_by(f64::total_cmp);
    let mut kinds: Vec<(String, String)> = surveyed
        .tubes
        .iter()
        .map(|t| (t.source.kind.clone(), t.source.name.clone()))
        .collect();
    if kinds.is_empty() {
        // No valid episode: label by the files' episodes anyway.
        kinds = files
            .iter()
            .filter_map(|f| {
                let read = playsafe_dataset::ReadOptions {
                    limits: options.read_limits,
                    ..Default::default()
                };
                playsafe_dataset::EpisodeStream::open(f, &read).ok()
            })
            .flat_map(|s| s.filter_map(Result::ok))
            .map(|e| (e.start.source.to_string(), e.start.source_name))
            .collect();
    }
    let (rejected, offered) = (&surveyed.rejected, surveyed.offered);
    Ok(SourceStats {
        label: label_of(&kinds),
        files: files.iter().map(|f| f.display().to_string()).collect(),
        episodes: offered,
        valid: surveyed.tubes.len(),
        rejections: rejected
            .iter()
            .take(5)
            .map(|r| format!("{}: {}", r.episode, r.reason))
            .collect(),
        radii,
        alphas,
        needed: selection.proof.complete.then_some(selection.chosen.len()),
        curve,
        seconds: started.elapsed().as_secs_f64(),
    })
}
