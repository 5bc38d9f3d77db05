//! `playsafe import`: a new nominal of the scenario's linear core fitted to sampled flat outputs
//! (positions only: a motion-capture log, another planner's trajectory), recorded as a dataset
//! episode with source kind `external` so that `playsafe certify` validates it like any other
//! (DESIGN.md §2, §6; the fit is `playsafe_flat::spline`).
//!
//! Input: a CSV file with a header `t,<output>,<output>` and one row per sample (times strictly
//! increasing, not necessarily uniform), or an MCAP dataset whose episodes' `(t, y)` are used
//! (one output episode per input episode). The first sample's position is the Init offset `d`;
//! the nominal starts exactly at `q0 = T(x0(d), z0)` and is run on the nonlinear plant
//! (`plants::rollout`) before it is recorded, exactly as `playsafe plan` records its plans.

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use nalgebra::DVector;
use playsafe_dataset::SourceKind;
use playsafe_flat::spline::{self, ImportSettings, DEGREE, PENALTY_ORDER};
use playsafe_flat::{LinearCore, SplineSettings, Tracking};
use playsafe_plants::rollout::{rollout, Drive, Ending, StopAt};
use playsafe_plants::sim::substeps;
use playsafe_plants::{InitDomain, Scenario};

use crate::record::{self, Provenance};
use crate::Failure;

/// The MCAP magic bytes at the start of every MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Arguments of `playsafe import`.
#[derive(clap::Args)]
pub struct ImportArgs {
    /// Scenario name or path to a scenario.toml.
    #[arg(long)]
    scenario: String,
    /// The sampled outputs: a CSV file with a header row `t,X,Y` (time in seconds, then the
    /// plant's outputs; columns named after the outputs may come in any order) and one row
    /// per sample, or an MCAP dataset (the outputs y and times t of its episodes).
    #[arg(long = "flat-output", value_name = "FILE")]
    flat_output: PathBuf,
    /// Output dataset (MCAP). Refuses to overwrite an existing file unless --force.
    #[arg(long)]
    out: PathBuf,
    /// Smoothing λ (s⁶) of the quintic smoothing spline: the weight of ∫ s'''² dt against the
    /// time-weighted squared residuals; it filters like 1/(1 + λ ω⁶), cutoff λ^(-1/6) rad/s
    /// (the default 1e-6 is 10 rad/s); 0 is a plain least-squares fit on the knot grid, for
    /// noise-free data.
    #[arg(long, default_value_t = SplineSettings::default().smoothing)]
    smoothing: f64,
    /// Largest knot spacing of the spline (s).
    #[arg(long, default_value_t = SplineSettings::default().knot_spacing)]
    knot_spacing: f64,
    /// For an MCAP input: import only the episode with this id (default: every episode).
    #[arg(long, value_name = "ID")]
    episode: Option<u64>,
    /// Source name recorded with each episode (the source kind is always `external`).
    #[arg(long, default_value = "playsafe-import")]
    name: String,
    /// `end`: run the nominal to the end of the data, like `playsafe plan` (the nominal may
    /// end deep in Goal); `goal`: stop at the first sample in Goal, like a played run.
    #[arg(long, value_enum, default_value = "end")]
    stop_at: StopArg,
    /// Largest RK4 step (s) of the validating nonlinear run; each step h is split evenly.
    #[arg(long, default_value_t = 1e-3)]
    rk4_step: f64,
    /// Overwrite --out if it exists.
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum StopArg {
    End,
    Goal,
}

/// One sampled output track: the times and outputs of a CSV file or of one MCAP episode.
struct Track {
    /// `FILE` or `FILE, episode E`, for messages.
    label: String,
    /// The MCAP episode id, if any.
    input_episode: Option<u64>,
    times: Vec<f64>,
    outputs: Vec<DVector<f64>>,
    /// Where each sample came from (`line 7` or `sample 3`), for messages.
    whence: Vec<String>,
}

/// Runs `playsafe import`.
pub fn run(args: ImportArgs, datasets: &Path) -> Result<(), Failure> {
    let scenario = Scenario::resolve(&args.scenario, datasets)?;
    if args.out.exists() && !args.force {
        return Err(Failure::Input(anyhow!(
            "{}: exists; pass --force to overwrite it",
            args.out.display()
        )));
    }
    if !(args.rk4_step > 0.0 && args.rk4_step <= scenario.h) {
        return Err(Failure::Input(anyhow!(
            "--rk4-step {} must be positive and at most h = {}",
            args.rk4_step,
            scenario.h
        )));
    }
    let settings = ImportSettings {
        spline: SplineSettings {
            smoothing: args.smoothing,
            knot_spacing: args.knot_spacing,
        },
        tracking: Tracking::default(),
    };
    if !(args.smoothing.is_finite() && args.smoothing >= 0.0) {
        return Err(Failure::Input(anyhow!(
            "--smoothing {}: must be a finite number ≥ 0",
            args.smoothing
        )));
    }
    if !(args.knot_spacing.is_finite() && args.knot_spacing > 0.0) {
        return Err(Failure::Input(anyhow!(
            "--knot-spacing {}: must be a positive number of seconds",
            args.knot_spacing
        )));
    }
    let tracks = read_tracks(&args.flat_output, &scenario, args.episode)?;
    let core = LinearCore::for_plant(&scenario.plant);
    let transform = scenario.transform();
    let stop = match args.stop_at {
        StopArg::End => StopAt::InputsEnd,
        StopArg::Goal => StopAt::FirstGoalSample,
    };
    let rk4_step = scenario.h / substeps(scenario.h, args.rk4_step) as f64;

    // Everything is computed before anything is written: bad input leaves no file.
    let mut episodes = Vec::new();
    let mut lines = Vec::new();
    let mut failures = Vec::new();
    for track in &tracks {
        let d = initial_offset(&scenario, track).map_err(Failure::Input)?;
        let x0 = scenario.init.state(&d);
        let q0 = transform
            .core_state(&x0, &scenario.init.extension)
            .map_err(|e| {
                anyhow!(
                    "{}: the initial state x0(d) = {:?}: {e}",
                    track.label,
                    x0.as_slice()
                )
            })?;
        let imported = spline::import(
            &core,
            &track.times,
            &track.outputs,
            &q0,
            scenario.h,
            &settings,
        )
        .map_err(|e| match e.sample().and_then(|i| track.whence.get(i)) {
            Some(at) => anyhow!("{}: {at}: {e}", track.label),
            None => anyhow!("{}: {e}", track.label),
        })?;
        let nominal = &imported.nominal;
        let run = rollout(
            &scenario,
            &d,
            Drive::Core(&nominal.omega),
            args.rk4_step,
            stop,
        )
        .map_err(|e| anyhow!("{}: {e}", track.label))?;
        let tracking_error = run
            .samples
            .iter()
            .zip(&nominal.q)
            .map(|(s, q)| (&s.q - q).amax())
            .fold(0.0, f64::max);
        let r = &imported.report;
        let info = serde_json::json!({
            "program": "playsafe import",
            "input_file": args.flat_output.display().to_string(),
            "input_format": if track.input_episode.is_some() { "mcap" } else { "csv" },
            "input_episode": track.input_episode,
            "input_samples": r.samples,
            "input_t0": imported.spline.start(),
            "spline": {
                "degree": DEGREE,
                "penalty_order": PENALTY_ORDER,
                "smoothing": imported.spline.smoothing(),
                "knot_spacing": imported.spline.knot_spacing(),
            },
            "tracking_poles": [-settings.tracking.slowest, -settings.tracking.fastest],
            "fit_max_error": r.max_residual,
            "fit_rms_error": r.rms_residual,
            "nominal_vs_spline": r.max_nominal_vs_spline,
            "nominal_vs_data": r.max_nominal_vs_data,
            "tracking_error": tracking_error,
            "stop_at": match args.stop_at { StopArg::End => "end", StopArg::Goal => "goal" },
            "rk4_step": rk4_step,
        });
        let id = episodes.len() as u64;
        let episode = record::episode(
            &scenario,
            &run,
            id,
            &d,
            Provenance {
                source: SourceKind::External,
                name: &args.name,
                settings: info,
            },
        );
        let mut line = format!(
            "episode {id} ({}): {} samples in, {} steps out ({:.2} s); fit max {:.3e} m, RMS {:.3e} m; \
             nominal vs spline {:.3e} m, vs data {:.3e} m; outcome {}",
            track.label,
            r.samples,
            episode.steps(),
            episode.steps() as f64 * scenario.h,
            r.max_residual,
            r.rms_residual,
            r.max_nominal_vs_spline,
            r.max_nominal_vs_data,
            episode.end.outcome,
        );
        if let Err(why) = run.is_valid(&scenario) {
            line.push_str(&format!(
                "\n  not a valid trajectory of the scenario: {why}"
            ));
        }
        if let Ending::Singular(e) = &run.ending {
            failures.push(format!(
                "{}: the nonlinear run stopped at t = {:.3} s: {e}",
                track.label,
                episode.steps() as f64 * scenario.h
            ));
        }
        lines.push(line);
        episodes.push(episode);
    }
    record::write_dataset(&args.out, &scenario, &episodes)?;
    for line in &lines {
        println!("{line}");
    }
    println!(
        "wrote {} episode(s) to {}",
        episodes.len(),
        args.out.display()
    );
    if !failures.is_empty() {
        return Err(Failure::Reported(anyhow!("{}", failures.join("\n"))));
    }
    Ok(())
}

/// Reads the tracks of a CSV or MCAP file (told apart by the MCAP magic bytes).
fn read_tracks(
    path: &Path,
    scenario: &Scenario,
    episode: Option<u64>,
) -> Result<Vec<Track>, Failure> {
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|e| anyhow!("{}: cannot open the flat-output file: {e}", path.display()))?;
    if &head[..n] == MCAP_MAGIC {
        read_mcap(path, scenario, episode)
    } else {
        if episode.is_some() {
            return Err(Failure::Input(anyhow!(
                "{}: --episode applies to MCAP input only; this is read as CSV",
                path.display()
            )));
        }
        Ok(vec![read_csv(path, scenario)?])
    }
}

/// The plant's output names (`X`, `Y`), from its state names.
fn output_names(scenario: &Scenario) -> Vec<&'static str> {
    let plant = scenario.plant.plant();
    let names = plant.state_names();
    plant.output_coords().iter().map(|&i| names[i]).collect()
}

/// Reads `t,<out>,<out>` rows. Output columns named after the plant's outputs are matched by
/// name; otherwise they are taken in order.
fn read_csv(path: &Path, scenario: &Scenario) -> Result<Track, Failure> {
    let file = path.display().to_string();
    let outputs_named = output_names(scenario);
    let m = outputs_named.len();
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("{file}: cannot open the flat-output file"))?;
    let headers = reader
        .headers()
        .with_context(|| format!("{file}: cannot read the header row"))?
        .clone();
    let names: Vec<&str> = headers.iter().collect();
    if names.len() != m + 1 || !matches!(names[0], "t" | "time") {
        return Err(Failure::Input(anyhow!(
            "{file}: the header is `{}`; expected a time column `t` and {m} output columns, e.g. `t,{}`",
            names.join(","),
            outputs_named.join(",")
        )));
    }
    // column of output j
    let mut column: Vec<usize> = (1..=m).collect();
    let by_name: Option<Vec<usize>> = outputs_named
        .iter()
        .map(|o| names.iter().position(|n| n == o))
        .collect();
    if let Some(cols) = by_name {
        column = cols;
    }
    let mut times = Vec::new();
    let mut outputs = Vec::new();
    let mut whence = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("{file}: row {}: malformed CSV", row + 1))?;
        let line = record.position().map_or(row as u64 + 2, |p| p.line());
        let at = format!("line {line}");
        if record.len() != names.len() {
            return Err(Failure::Input(anyhow!(
                "{file}: {at}: {} columns, the header has {}",
                record.len(),
                names.len()
            )));
        }
        let mut values = Vec::with_capacity(record.len());
        for (col, field) in record.iter().enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                anyhow!(
                    "{file}: {at}, column `{}`: `{field}` is not a number",
                    names[col]
                )
            })?;
            if !v.is_finite() {
                return Err(Failure::Input(anyhow!(
                    "{file}: {at}, column `{}`: {v} is not finite",
                    names[col]
                )));
            }
            values.push(v);
        }
        let t = values[0];
        if let Some(&prev) = times.last() {
            if !(t > prev) {
                return Err(Failure::Input(anyhow!(
                    "{file}: {at}, column `{}`: time {t} s is not after the previous row's {prev} s \
                     (times must increase strictly)",
                    names[0]
                )));
            }
        }
        times.push(t);
        outputs.push(DVector::from_iterator(m, column.iter().map(|&c| values[c])));
        whence.push(at);
    }
    if times.is_empty() {
        return Err(Failure::Input(anyhow!("{file}: no sample rows")));
    }
    Ok(Track {
        label: file,
        input_episode: None,
        times,
        outputs,
        whence,
    })
}

/// Reads the `(t, y)` of the episodes of an MCAP dataset (all, or the one with id `only`).
fn read_mcap(path: &Path, scenario: &Scenario, only: Option<u64>) -> Result<Vec<Track>, Failure> {
    let file = path.display().to_string();
    let ds = playsafe_dataset::read_file(path)?;
    if ds.meta.scenario_name != scenario.name {
        eprintln!(
            "playsafe: note: {file} was recorded for scenario {}; importing its outputs into {}",
            ds.meta.scenario_name, scenario.name
        );
    }
    let m = output_names(scenario).len();
    let chosen: Vec<_> = match only {
        Some(id) => match ds.episode(id) {
            Some(e) => vec![e],
            None => {
                let ids: Vec<String> = ds.episodes.iter().map(|e| e.id().to_string()).collect();
                return Err(Failure::Input(anyhow!(
                    "{file}: no episode {id}; the file has episode(s) {}",
                    if ids.is_empty() {
                        "(none)".into()
                    } else {
                        ids.join(", ")
                    }
                )));
            }
        },
        None => ds.episodes.iter().collect(),
    };
    if chosen.is_empty() {
        return Err(Failure::Input(anyhow!("{file}: no episodes")));
    }
    let mut tracks = Vec::new();
    for e in chosen {
        let label = format!("{file}, episode {}", e.id());
        let mut times = Vec::with_capacity(e.samples.len());
        let mut outputs = Vec::with_capacity(e.samples.len());
        let mut whence = Vec::with_capacity(e.samples.len());
        for s in &e.samples {
            if s.y.len() != m {
                return Err(Failure::Input(anyhow!(
                    "{label}, sample {}: y has {} values, the {} has {m} outputs",
                    s.k,
                    s.y.len(),
                    scenario.plant.plant().kind()
                )));
            }
            times.push(s.t);
            outputs.push(DVector::from_vec(s.y.clone()));
            whence.push(format!("sample {}", s.k));
        }
        tracks.push(Track {
            label,
            input_episode: Some(e.id()),
            times,
            outputs,
            whence,
        });
    }
    Ok(tracks)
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
/// and outputs Init fixes must match the first sample.
fn initial_offset(scenario: &Scenario, track: &Track) -> Result<Vec<f64>, anyhow::Error> {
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
                return Err(anyhow!(
                    "{}: the scenario's Init varies {name}, which is not an output: sampled \
                     outputs cannot say where it starts",
                    track.label
                ))
            }
        }
    }
    for (j, &o) in out.iter().enumerate() {
        let fixed = scenario.init.base_state[o];
        if !scenario.init.vary.contains(&o) && (y0[j] - fixed).abs() > 1e-9 {
            return Err(anyhow!(
                "{}: {at}: the first sample has {} = {}, but Init fixes it at {fixed}",
                track.label,
                names[o],
                y0[j]
            ));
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
        return Err(anyhow!(
            "{}: {at}: the first sample, {}, is outside Init: {}",
            track.label,
            pos.join(", "),
            describe_init(scenario)
        ));
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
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
