//! Turning a validated run ([`Rollout`]) into a dataset episode with honest provenance
//! (DESIGN.md §6): shared by `playsafe plan`, `simulate`, `import` and the game.

use playsafe_dataset::{Dims, Episode, EpisodeEnd, EpisodeStart, Outcome, Sample, SourceKind};
use playsafe_plants::rollout::{Ending, Rollout};
use playsafe_plants::Scenario;

/// Who made an episode and how.
pub struct Provenance<'a> {
    /// Honest source kind.
    pub source: SourceKind,
    /// Program, planner or person name.
    pub name: &'a str,
    /// Settings recorded with the episode (a JSON object).
    pub settings: serde_json::Value,
}

/// The dataset outcome of a run.
pub fn outcome(scenario: &Scenario, run: &Rollout) -> Outcome {
    match run.ending {
        Ending::Goal => Outcome::Goal,
        Ending::Unsafe { .. } => Outcome::Unsafe,
        Ending::Timeout => Outcome::Timeout,
        Ending::InputsEnd if run.ends_in_goal(scenario) => Outcome::Goal,
        Ending::InputsEnd | Ending::Singular(_) => Outcome::Aborted,
    }
}

/// The episode `id` recording `run`, started from the Init offset `d`.
pub fn episode(scenario: &Scenario, run: &Rollout, id: u64, d: &[f64], who: Provenance) -> Episode {
    let transform = scenario.transform();
    let plant = scenario.plant.plant();
    let samples: Vec<Sample> = run
        .samples
        .iter()
        .enumerate()
        .map(|(k, s)| Sample {
            k: k as u64,
            t: k as f64 * run.h,
            x: s.x.as_slice().to_vec(),
            q: s.q.as_slice().to_vec(),
            y: s.y.to_vec(),
            u: s.inputs.as_ref().map(|(u, _)| u.as_slice().to_vec()),
            omega: s.inputs.as_ref().map(|(_, w)| w.as_slice().to_vec()),
        })
        .collect();
    let steps = samples.len().saturating_sub(1) as u64;
    Episode {
        start: EpisodeStart {
            episode: id,
            scenario: scenario.name.clone(),
            source: who.source,
            source_name: who.name.to_string(),
            settings: who.settings,
            h: run.h,
            dims: Dims {
                n: plant.state_dim(),
                nq: transform.core_dim(),
                m: plant.input_dim(),
            },
            x0: samples.first().map(|s| s.x.clone()).unwrap_or_default(),
            init_offset: Some(d.to_vec()),
        },
        samples,
        end: EpisodeEnd {
            episode: id,
            outcome: outcome(scenario, run),
            steps,
        },
    }
}
