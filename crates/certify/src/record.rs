//! Turning a validated run ([`Rollout`]) into a dataset episode with honest provenance
//! (DESIGN.md §6): shared by `playsafe plan`, `simulate`, `import` and the game; and writing
//! such episodes as a new dataset file ([`create_dataset`], [`write_dataset`]), as `plan`,
//! `simulate`, `import` and `until_covered` do.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use playsafe_dataset::{
    DatasetError, DatasetWriter, Dims, Episode, EpisodeEnd, EpisodeStart, FileMeta, Outcome,
    Replace, Sample, SourceKind,
};
use playsafe_output::OutputFile;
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

/// A dataset file could not be created or written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The folder of the dataset file could not be created.
    #[error("{}: cannot create folder: {error}", .folder.display())]
    Folder {
        /// The folder.
        folder: PathBuf,
        /// Why not.
        error: std::io::Error,
    },
    /// The dataset writer failed (it names the file, episode and step).
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The target may not be written (it exists, or is a link, a FIFO, a device).
    #[error(transparent)]
    Output(#[from] playsafe_output::OutputError),
}

/// Starts a dataset file of `scenario` that becomes `path` (its folder created if needed) when
/// the writer's `commit` succeeds, with the file-level metadata of DESIGN.md §6 (program
/// `playsafe`, this version); episodes are then written one by one. Written through the safe
/// output path (`DatasetWriter::create`): an existing dataset at `path` is replaced only under
/// [`Replace::Regular`], atomically, and is untouched if anything fails before `commit`.
pub fn create_dataset(
    path: &Path,
    scenario: &Scenario,
    replace: Replace,
) -> Result<DatasetWriter<BufWriter<OutputFile>>, RecordError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|error| RecordError::Folder {
            folder: parent.to_path_buf(),
            error,
        })?;
    }
    let meta = FileMeta {
        scenario_name: scenario.name.clone(),
        scenario_toml: scenario.source_text.clone(),
        program: "playsafe".into(),
        version: env!("CARGO_PKG_VERSION").into(),
    };
    Ok(DatasetWriter::create(path, &meta, replace)?)
}

/// Writes `episodes` of `scenario` as the dataset file `path` ([`create_dataset`]): all or
/// nothing.
pub fn write_dataset(
    path: &Path,
    scenario: &Scenario,
    episodes: &[Episode],
    replace: Replace,
) -> Result<(), RecordError> {
    let mut writer = create_dataset(path, scenario, replace)?;
    for e in episodes {
        writer.write_episode(e)?;
    }
    writer.commit()?;
    Ok(())
}
