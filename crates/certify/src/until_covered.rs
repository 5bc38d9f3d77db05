//! Certification until Init is covered (`playsafe certify --until-covered`, DESIGN.md §2.2):
//! while the cover proof is incomplete, plan a nominal from the offset the cover suggests (the
//! deepest point of the largest uncovered region, `playsafe_coverage::suggest`), record it
//! with source kind `planner`, and certify again with it.

use std::path::{Path, PathBuf};

use playsafe_dataset::{Replace, SourceKind};
use playsafe_planner::{plan, PlanError, PlanSettings, PLANNER_NAME};
use playsafe_plants::Scenario;

use crate::record::{self, Provenance, RecordError};
use crate::{certify, CertifyError, CertifyOptions, Report};

/// What [`until_covered`] did with one suggested offset, as it happens.
#[derive(Debug)]
pub enum Suggestion<'a> {
    /// A valid nominal was planned from `offset` and added; `trajectories` planned so far.
    Planned {
        /// The suggested Init offset.
        offset: &'a [f64],
        /// The valid new trajectories so far, this one included.
        trajectories: usize,
    },
    /// No valid nominal from `offset`.
    Infeasible {
        /// The suggested Init offset.
        offset: &'a [f64],
        /// Why the planner failed.
        error: &'a PlanError,
    },
}

/// Why [`until_covered`] stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum UntilCoveredError {
    /// The dataset of the new trajectories could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Certification with the new trajectories failed.
    #[error(transparent)]
    Certify(#[from] CertifyError),
}

/// Where and how much [`until_covered`] may plan.
#[derive(Debug, Clone, Copy)]
pub struct NewData<'a> {
    /// Most planning attempts (infeasible ones count).
    pub budget: usize,
    /// The dataset the new trajectories are written to.
    pub out: &'a Path,
    /// Whether an existing `out` may be replaced ([`Replace::Regular`], `--force`); under
    /// [`Replace::Never`] an existing `out` is an error before any planning.
    pub replace: Replace,
}

/// Plans from the suggested offsets while `report`'s cover of Init is incomplete, up to
/// `new.budget` attempts (and not again from a suggestion the planner failed from: the cover,
/// and so the suggestion, would not change), and returns the number of attempts. A 2-D Init
/// and a box Init in `p ≥ 3` dimensions have suggestions (DESIGN.md §2.2).
///
/// The valid plans (default [`PlanSettings`], settings recorded with `"suggested_by":
/// "coverage"`) are written to the dataset `new.out` (rewritten after each attempt, episodes
/// 0, 1, …, each time whole and atomically through the safe output path); after each attempt
/// with at least one valid plan, `files` gains `out` and `report` becomes the certification
/// of `files` with `opts`. `progress` hears of every attempt.
pub fn until_covered(
    scenario: &Scenario,
    report: &mut Report,
    files: &mut Vec<PathBuf>,
    opts: &CertifyOptions,
    new: NewData,
    progress: &mut dyn FnMut(Suggestion),
) -> Result<usize, UntilCoveredError> {
    let NewData {
        budget,
        out,
        mut replace,
    } = new;
    // An Init over a heading has no suggestion (DESIGN.md §2.2): it is refused.
    crate::tube::suggestable(scenario).map_err(|e| {
        CertifyError::OffsetMap(format!(
            "--until-covered plans from the coverage suggestion: {e}"
        ))
    })?;
    // Fail before any planning if `out` may not be written.
    playsafe_output::check_target(out, replace).map_err(RecordError::from)?;
    let mut episodes = Vec::new();
    let mut planned = 0;
    let mut infeasible: Vec<Vec<f64>> = Vec::new();
    while !report.proof.complete() && planned < budget {
        let Some(d) = report.suggestion.clone() else {
            break;
        };
        // A suggestion the planner already failed from would be planned again and again.
        if infeasible.contains(&d) {
            break;
        }
        planned += 1;
        match plan(scenario, &d, &PlanSettings::default()) {
            Ok(p) => {
                let who = Provenance {
                    source: SourceKind::Planner,
                    name: PLANNER_NAME,
                    settings: serde_json::json!({"planner": PLANNER_NAME, "settings": PlanSettings::default(), "suggested_by": "coverage"}),
                };
                episodes.push(record::episode(
                    scenario,
                    &p.rollout,
                    episodes.len() as u64,
                    &d,
                    who,
                ));
                progress(Suggestion::Planned {
                    offset: &d,
                    trajectories: episodes.len(),
                });
            }
            Err(error) => {
                progress(Suggestion::Infeasible {
                    offset: &d,
                    error: &error,
                });
                infeasible.push(d.clone());
            }
        }
        if episodes.is_empty() {
            continue;
        }
        record::write_dataset(out, scenario, &episodes, replace)?;
        // From now on `out` is this run's own file.
        replace = Replace::Regular;
        let mut all = files.clone();
        if !all.contains(&out.to_path_buf()) {
            all.push(out.to_path_buf());
        }
        *report = certify(scenario, &all, opts)?;
        *files = all;
    }
    Ok(planned)
}
