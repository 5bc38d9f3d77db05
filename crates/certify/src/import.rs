//! Importing sampled flat outputs (positions only: a motion-capture log, another planner's
//! trajectory) as new nominals of the scenario's linear core, recorded as dataset episodes with
//! source kind `external` so that certification validates them like any other (DESIGN.md §2,
//! §6; the fit is `playsafe_flat::spline`). `playsafe import` reads the file; this module does
//! the rest.
//!
//! Each [`Track`]'s first position is the Init offset `d` ([`initial_offset`]); the nominal
//! starts exactly at `q0 = T(x0(d), z0)`, follows the smoothing spline of the samples
//! (step-averaged feed-forward plus pole-placement tracking, an exact ZOH trajectory) and is
//! run on the nonlinear plant (`plants::rollout`) before it is recorded, exactly as planned
//! nominals are ([`import`]).

use nalgebra::DVector;
use playsafe_dataset::{Episode, SourceKind};
use playsafe_flat::spline::{self, FitReport, ImportSettings, SplineError, DEGREE, PENALTY_ORDER};
use playsafe_flat::LinearCore;
use playsafe_plants::rollout::{rollout, Drive, Ending, StopAt};
use playsafe_plants::sim::substeps;
use playsafe_plants::transform::TransformError;
use playsafe_plants::{InitDomain, Scenario};

use crate::record::{self, Provenance};

/// One sampled output track: the times and outputs of a CSV file or of one MCAP episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// `FILE` or `FILE, episode E`, for messages.
    pub label: String,
    /// The MCAP episode id, if the track is one (recorded as `input_episode`).
    pub input_episode: Option<u64>,
    /// Sample times (s), strictly increasing, not necessarily uniform.
    pub times: Vec<f64>,
    /// The outputs `y` at those times (the plant's output coordinates, in order).
    pub outputs: Vec<DVector<f64>>,
    /// Where each sample came from (`line 7` or `sample 3`), for messages.
    pub whence: Vec<String>,
}

/// How [`import`] fits, runs and labels the nominals.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportOptions<'a> {
    /// The smoothing spline and the tracking feedback.
    pub settings: ImportSettings,
    /// `InputsEnd`: run the nominal to the end of the data (it may end deep in Goal);
    /// `FirstGoalSample`: stop at the first sample in Goal, like a played run.
    pub stop: StopAt,
    /// Largest RK4 step (s) of the validating nonlinear run; each step `h` is split evenly.
    pub max_step: f64,
    /// Source name recorded with each episode (the source kind is always `external`).
    pub name: &'a str,
    /// The input file as recorded in each episode's settings (`input_file`).
    pub input_file: &'a str,
}

/// One imported track: its recorded episode, how well the fit and the nominal match the data,
/// and what the nonlinear run found.
#[derive(Clone, Debug)]
pub struct ImportedEpisode {
    /// The track's label (`FILE` or `FILE, episode E`).
    pub label: String,
    /// The recorded episode (source kind `external`), whatever its outcome.
    pub episode: Episode,
    /// Fit and tracking errors of the spline and the nominal against the samples.
    pub fit: FitReport,
    /// Why the run is not a valid trajectory of the scenario (`Rollout::is_valid`), if it is not.
    pub invalid: Option<String>,
    /// The nonlinear run left the transform's domain (e.g. the quadrotor's thrust reached 0)
    /// and stopped early.
    pub singular: Option<TransformError>,
}

/// Why a track cannot be imported; each message names the track and, where there is one, the
/// sample (`FILE: line 2: …`).
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// Init varies a state coordinate that is not an output.
    #[error(
        "{label}: the scenario's Init varies {name}, which is not an output: sampled outputs \
         cannot say where it starts"
    )]
    NotAnOutput {
        /// The track.
        label: String,
        /// The state coordinate.
        name: String,
    },
    /// The first sample disagrees with an output coordinate that Init fixes.
    #[error("{label}: {at}: the first sample has {name} = {value}, but Init fixes it at {fixed}")]
    FixedOutput {
        /// The track.
        label: String,
        /// The first sample (`line 2`, `sample 0`).
        at: String,
        /// The output coordinate.
        name: String,
        /// Its value in the first sample.
        value: f64,
        /// Its value in Init.
        fixed: f64,
    },
    /// The first sample is not in Init.
    #[error("{label}: {at}: the first sample, {position}, is outside Init: {init}")]
    OutsideInit {
        /// The track.
        label: String,
        /// The first sample.
        at: String,
        /// `X = 0.5, Y = 0`.
        position: String,
        /// How Init is described (`(X, Y) in the box from … to …`).
        init: String,
    },
    /// The initial state `x0(d)` has no linear-core state.
    #[error("{label}: the initial state x0(d) = {x0:?}: {error}")]
    InitialState {
        /// The track.
        label: String,
        /// The initial state.
        x0: Vec<f64>,
        /// The transform's error.
        error: TransformError,
    },
    /// The spline fit or the nominal that follows it failed.
    #[error("{label}: {}{error}", .at.as_ref().map(|a| format!("{a}: ")).unwrap_or_default())]
    Fit {
        /// The track.
        label: String,
        /// The sample concerned, if the error names one.
        at: Option<String>,
        /// The fit's error.
        error: SplineError,
    },
    /// The nonlinear run could not be made.
    #[error("{label}: {error}")]
    Rollout {
        /// The track.
        label: String,
        /// The rollout's error.
        error: String,
    },
}

/// The plant's output names (`X`, `Y`), from its state names.
pub fn output_names(scenario: &Scenario) -> Vec<&'static str> {
    let plant = scenario.plant.plant();
    let names = plant.state_names();
    plant.output_coords().iter().map(|&i| names[i]).collect()
}

/// Imports every track (DESIGN.md §2, §6): the Init offset of its first position, the spline
/// fit and the exact nominal from `q0`, the nonlinear run, the `external` episode (ids 0, 1, …
/// in track order). The first track that cannot be imported is the error; nothing is written.
pub fn import(
    scenario: &Scenario,
    tracks: &[Track],
    opts: &ImportOptions,
) -> Result<Vec<ImportedEpisode>, ImportError> {
    let core = LinearCore::for_plant(&scenario.plant);
    let transform = scenario.transform();
    let rk4_step = scenario.h / substeps(scenario.h, opts.max_step) as f64;
    let mut imported = Vec::with_capacity(tracks.len());
    for track in tracks {
        let d = initial_offset(scenario, track)?;
        let x0 = scenario.init.state(&d);
        let q0 = transform
            .core_state(&x0, &scenario.init.extension)
            .map_err(|error| ImportError::InitialState {
                label: track.label.clone(),
                x0: x0.as_slice().to_vec(),
                error,
            })?;
        let fit = spline::import(
            &core,
            &track.times,
            &track.outputs,
            &q0,
            scenario.h,
            &opts.settings,
        )
        .map_err(|error| ImportError::Fit {
            label: track.label.clone(),
            at: error.sample().and_then(|i| track.whence.get(i)).cloned(),
            error,
        })?;
        let nominal = &fit.nominal;
        let run = rollout(
            scenario,
            &d,
            Drive::Core(&nominal.omega),
            opts.max_step,
            opts.stop,
        )
        .map_err(|error| ImportError::Rollout {
            label: track.label.clone(),
            error,
        })?;
        let tracking_error = run.tracking_error(&nominal.q);
        let r = &fit.report;
        let tracking = &opts.settings.tracking;
        let info = serde_json::json!({
            "program": "playsafe import",
            "input_file": opts.input_file,
            "input_format": if track.input_episode.is_some() { "mcap" } else { "csv" },
            "input_episode": track.input_episode,
            "input_samples": r.samples,
            "input_t0": fit.spline.start(),
            "spline": {
                "degree": DEGREE,
                "penalty_order": PENALTY_ORDER,
                "smoothing": fit.spline.smoothing(),
                "knot_spacing": fit.spline.knot_spacing(),
            },
            "tracking_poles": [-tracking.slowest, -tracking.fastest],
            "fit_max_error": r.max_residual,
            "fit_rms_error": r.rms_residual,
            "nominal_vs_spline": r.max_nominal_vs_spline,
            "nominal_vs_data": r.max_nominal_vs_data,
            "tracking_error": tracking_error,
            "stop_at": match opts.stop { StopAt::InputsEnd => "end", StopAt::FirstGoalSample => "goal" },
            "rk4_step": rk4_step,
        });
        let episode = record::episode(
            scenario,
            &run,
            imported.len() as u64,
            &d,
            Provenance {
                source: SourceKind::External,
                name: opts.name,
                settings: info,
            },
        );
        imported.push(ImportedEpisode {
            label: track.label.clone(),
            episode,
            fit: fit.report,
            invalid: run.is_valid(scenario).err(),
            singular: match run.ending {
                Ending::Singular(e) => Some(e),
                _ => None,
            },
        });
    }
    Ok(imported)
}

/// How `D` is described in messages.
fn describe_init(scenario: &Scenario) -> String {
    let names = scenario.init.vary_names.join(", ");
    match &scenario.init.domain {
        InitDomain::Box { lower, upper } => {
            format!("({names}) in the box from {lower:?} to {upper:?}")
        }
        InitDomain::Disk { center, radius } => {
            format!("({names}) within {radius} of {center:?}")
        }
    }
}

/// The Init offset `d` of a track: its first position. Init must vary output coordinates only,
/// and outputs Init fixes must match the first sample (to 1e-9).
pub fn initial_offset(scenario: &Scenario, track: &Track) -> Result<Vec<f64>, ImportError> {
    let plant = scenario.plant.plant();
    let out = plant.output_coords();
    let names = plant.state_names();
    let y0 = &track.outputs[0];
    let at = &track.whence[0];
    let mut d = Vec::with_capacity(scenario.init.dim());
    for (&v, name) in scenario.init.vary.iter().zip(&scenario.init.vary_names) {
        match out.iter().position(|&o| o == v) {
            Some(j) => d.push(y0[j]),
            None => {
                return Err(ImportError::NotAnOutput {
                    label: track.label.clone(),
                    name: name.clone(),
                })
            }
        }
    }
    for (j, &o) in out.iter().enumerate() {
        let fixed = scenario.init.base_state[o];
        if !scenario.init.vary.contains(&o) && (y0[j] - fixed).abs() > 1e-9 {
            return Err(ImportError::FixedOutput {
                label: track.label.clone(),
                at: at.clone(),
                name: names[o].to_string(),
                value: y0[j],
                fixed,
            });
        }
    }
    if !scenario.init.contains(&d) {
        let pos: Vec<String> = scenario
            .init
            .vary_names
            .iter()
            .zip(&d)
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        return Err(ImportError::OutsideInit {
            label: track.label.clone(),
            at: at.clone(),
            position: pos.join(", "),
            init: describe_init(scenario),
        });
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn scenario(name: &str) -> Scenario {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
        Scenario::resolve(name, &dir).unwrap()
    }

    fn track(y0: [f64; 2]) -> Track {
        Track {
            label: "f.csv".into(),
            input_episode: None,
            times: vec![0.0],
            outputs: vec![DVector::from_row_slice(&y0)],
            whence: vec!["line 2".into()],
        }
    }

    #[test]
    fn the_first_position_is_the_init_offset() {
        let s = scenario("rigid-object");
        assert_eq!(
            initial_offset(&s, &track([0.05, -0.1])).unwrap(),
            vec![0.05, -0.1]
        );
        let e = initial_offset(&s, &track([0.5, 0.0])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv: line 2: the first sample, X = 0.5, Y = 0, is outside Init: (X, Y) in the box \
             from [-0.1, -0.1] to [0.1, 0.1]"
        );
        let q = scenario("quadrotor-2d");
        let e = initial_offset(&q, &track([0.3, 0.3])).unwrap_err();
        assert!(e.to_string().contains("within 0.3 of [0.0, 0.0]"), "{e}");
    }
}
