//! `playsafe import`: reads sampled flat outputs (positions only: a motion-capture log, another
//! planner's trajectory) and records the nominals that `playsafe_certify::import` fits to them
//! as dataset episodes with source kind `external`, so that `playsafe certify` validates them
//! like any other (DESIGN.md §2, §6).
//!
//! Input: a CSV file with a header `t,<output>,<output>` and one row per sample (times strictly
//! increasing, not necessarily uniform), or an MCAP dataset whose episodes' `(t, y)` are used
//! (one output episode per input episode); every error names the file and the row or sample.

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use nalgebra::DVector;
use playsafe_certify::import::{import, output_names, ImportOptions, Track};
use playsafe_certify::record;
use playsafe_dataset::{Episode, Replace};
use playsafe_flat::spline::ImportSettings;
use playsafe_flat::{SplineSettings, Tracking};
use playsafe_plants::rollout::StopAt;
use playsafe_plants::Scenario;

use crate::display::{num, safe};
use crate::limits::{MAX_IMPORT_SAMPLES, MAX_IMPORT_STEPS};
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
    /// per sample, or an MCAP dataset (the outputs y and times t of its episodes). At most
    /// 1,000,000 CSV rows, and each track spans at most 100,000 steps h (2,000 s at h = 0.02 s).
    #[arg(
        long = "flat-output",
        value_name = "FILE",
        required_unless_present = "bag",
        conflicts_with = "bag"
    )]
    flat_output: Option<PathBuf>,
    /// A robot bag (MCAP, e.g. a ROS 2 bag): the poses of --topic (ROS 2's
    /// nav_msgs/msg/Odometry, geometry_msgs/msg/PoseStamped, PoseWithCovarianceStamped,
    /// TransformStamped, or the --child-frame transforms of a tf2_msgs/msg/TFMessage topic;
    /// Foxglove's foxglove.PoseInFrame, or one pose of a foxglove.PosesInFrame, in protobuf or
    /// JSON; JSON without a schema by its position fields), timed by their header stamps; a
    /// file or a rosbag2 directory;
    /// `playsafe dataset info --bag FILE` lists its topics.
    #[arg(long, value_name = "FILE.mcap", requires = "topic")]
    bag: Option<PathBuf>,
    /// The topic of --bag to import.
    #[arg(long)]
    topic: Option<String>,
    /// With --bag on a tf2_msgs/msg/TFMessage topic: the robot's frame (child_frame_id).
    #[arg(long, value_name = "FRAME", requires = "bag")]
    child_frame: Option<String>,
    /// With --bag on a foxglove.PosesInFrame topic: the index of the robot's pose in each
    /// message (needed when a message holds more than one).
    #[arg(
        long,
        value_name = "I",
        requires = "bag",
        allow_negative_numbers = true
    )]
    pose_index: Option<usize>,
    /// With --bag: the topic of episode markers (std_msgs/msg/Bool: true starts, false stops;
    /// std_msgs/msg/String or JSON `data`: start/stop, begin/end, on/off, engage/disengage):
    /// one track per episode, the poses logged between a start and its stop.
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    episodes_from: Option<String>,
    /// With --bag: where the scenario's origin lies in the bag's frame and the direction of
    /// its X axis, `X,Y` or `X,Y,THETA` (m, rad): a pose at p is imported at R(−θ)(p − (X, Y)).
    #[arg(
        long,
        value_name = "X,Y[,THETA]",
        requires = "bag",
        allow_hyphen_values = true
    )]
    origin: Option<String>,
    /// With --bag: start a new track (episode) wherever two poses are more than this many
    /// seconds apart (default: one track).
    #[arg(
        long,
        value_name = "SECONDS",
        requires = "bag",
        allow_negative_numbers = true
    )]
    split_gap: Option<f64>,
    /// With --bag: read a damaged or unfinished bag (its recorder was killed) up to the damage,
    /// with a warning; without it such a bag is refused.
    #[arg(long, requires = "bag")]
    recover: bool,
    /// Output dataset (MCAP). Refuses to overwrite an existing file unless --force.
    #[arg(long)]
    out: PathBuf,
    /// Smoothing λ (s⁶) of the quintic smoothing spline: the weight of ∫ s'''² dt against the
    /// time-weighted squared residuals; it filters like 1/(1 + λ ω⁶), cutoff λ^(-1/6) rad/s
    /// (the default 1e-6 is 10 rad/s); 0 is a plain least-squares fit on the knot grid, for
    /// noise-free data.
    #[arg(long, default_value_t = SplineSettings::default().smoothing, allow_negative_numbers = true)]
    smoothing: f64,
    /// Largest knot spacing of the spline (s), positive; at most 1,000,000 knot intervals
    /// over the samples.
    #[arg(long, default_value_t = SplineSettings::default().knot_spacing, allow_negative_numbers = true)]
    knot_spacing: f64,
    /// For an MCAP input: import only the episode with this id (default: every episode).
    #[arg(long, value_name = "ID", conflicts_with = "bag")]
    episode: Option<u64>,
    /// Source name recorded with each episode (the source kind is always `external`).
    #[arg(long, default_value = "playsafe-import")]
    name: String,
    /// `end`: run the nominal to the end of the data, like `playsafe plan` (the nominal may
    /// end deep in Goal); `goal`: stop at the first sample in Goal, like a played run.
    #[arg(long, value_enum, default_value = "end")]
    stop_at: StopArg,
    /// Largest RK4 step (s) of the validating nonlinear run; each step h is split evenly. From
    /// h/10,000 to h.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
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

/// Runs `playsafe import`.
pub fn run(args: ImportArgs, datasets: &Path) -> Result<(), Failure> {
    let scenario = Scenario::resolve(&args.scenario, datasets)?;
    // Refuse at once (before any work) an existing dataset without --force, and always a
    // link, FIFO, device or folder; the file is written whole and renamed into place at the end.
    let replace = Replace::when(args.force);
    crate::certify_cmd::check_target(&args.out, replace)?;
    crate::limits::rk4_step(args.rk4_step, scenario.h)?;
    if !(args.smoothing.is_finite() && args.smoothing >= 0.0) {
        return Err(Failure::Input(anyhow!(
            "--smoothing {}: must be a finite number ≥ 0",
            num(args.smoothing)
        )));
    }
    if !(args.knot_spacing.is_finite() && args.knot_spacing > 0.0) {
        return Err(Failure::Input(anyhow!(
            "--knot-spacing {}: must be a positive number of seconds",
            num(args.knot_spacing)
        )));
    }
    if args.topic.is_some() && args.bag.is_none() {
        return Err(Failure::Input(anyhow!(
            "--topic names a topic of --bag FILE.mcap (a robot bag); --flat-output is read whole"
        )));
    }
    let (tracks, input) = match (&args.bag, &args.flat_output) {
        (Some(bag), _) => {
            let origin = match &args.origin {
                Some(o) => crate::bag_cmd::Origin::parse(o)?,
                None => crate::bag_cmd::Origin([0.0; 3]),
            };
            let topic = args.topic.as_deref().expect("clap: --bag requires --topic");
            let tracks = crate::bag_cmd::tracks(&crate::bag_cmd::BagTopic {
                path: bag,
                topic,
                pick: playsafe_bag::Pick {
                    child_frame: args.child_frame.as_deref(),
                    pose_index: args.pose_index,
                },
                origin,
                split_gap: args.split_gap,
                episodes_from: args.episodes_from.as_deref(),
                recover: args.recover,
            })?;
            (tracks, bag)
        }
        (None, Some(file)) => (read_tracks(file, &scenario, args.episode)?, file),
        (None, None) => unreachable!("clap: --flat-output or --bag"),
    };
    for t in &tracks {
        check_span(t, scenario.h)?;
    }
    let input_file = input.display().to_string();
    let opts = ImportOptions {
        settings: ImportSettings {
            spline: SplineSettings {
                smoothing: args.smoothing,
                knot_spacing: args.knot_spacing,
            },
            tracking: Tracking::default(),
        },
        stop: match args.stop_at {
            StopArg::End => StopAt::InputsEnd,
            StopArg::Goal => StopAt::FirstGoalSample,
        },
        max_step: args.rk4_step,
        name: &args.name,
        input_file: &input_file,
    };

    // Everything is computed before anything is written: bad input leaves no file.
    let imported = import(&scenario, &tracks, &opts).map_err(|e| Failure::Input(e.into()))?;
    let episodes: Vec<Episode> = imported.iter().map(|i| i.episode.clone()).collect();
    record::write_dataset(&args.out, &scenario, &episodes, replace)?;
    let mut failures = Vec::new();
    for i in &imported {
        let (r, episode) = (&i.fit, &i.episode);
        println!(
            "episode {} ({}): {} samples in, {} steps out ({:.2} s); fit max {:.3e} m, RMS {:.3e} m; \
             nominal vs spline {:.3e} m, vs data {:.3e} m; outcome {}",
            episode.id(),
            safe(&i.label),
            r.samples,
            episode.steps(),
            episode.steps() as f64 * scenario.h,
            r.max_residual,
            r.rms_residual,
            r.max_nominal_vs_spline,
            r.max_nominal_vs_data,
            episode.end.outcome,
        );
        if let Some(why) = &i.invalid {
            println!("  not a valid trajectory of the scenario: {why}");
        }
        if let Some(e) = &i.singular {
            failures.push(format!(
                "{}: the nonlinear run stopped at t = {:.3} s: {e}",
                safe(&i.label),
                episode.steps() as f64 * scenario.h
            ));
        }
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

/// Refuses a track spanning more than [`MAX_IMPORT_STEPS`] steps `h` before the nominal and its
/// nonlinear run (one sample per step, kept in memory) are computed.
fn check_span(track: &Track, h: f64) -> Result<(), Failure> {
    let (Some(first), Some(last)) = (track.times.first(), track.times.last()) else {
        return Ok(());
    };
    let span = last - first;
    if span / h > MAX_IMPORT_STEPS {
        return Err(Failure::Input(anyhow!(
            "{}: the samples span {} s, {} steps of h = {} s; at most {} steps ({} s) are imported \
             as one nominal (it and its nonlinear run are kept in memory): split the data into \
             shorter tracks",
            safe(&track.label),
            num(span),
            num((span / h).floor()),
            num(h),
            MAX_IMPORT_STEPS,
            num(MAX_IMPORT_STEPS * h)
        )));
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
    let n = playsafe_output::open_regular(path)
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
        .from_reader(
            playsafe_output::open_regular(path)
                .with_context(|| format!("{file}: cannot open the flat-output file"))?,
        );
    let headers = reader
        .headers()
        .with_context(|| format!("{file}: cannot read the header row"))?
        .clone();
    let names: Vec<&str> = headers.iter().collect();
    if names.len() != m + 1 || !matches!(names[0], "t" | "time") {
        return Err(Failure::Input(anyhow!(
            "{file}: the header is `{}`; expected a time column `t` and {m} output columns, e.g. `t,{}`",
            safe(&names.join(",")),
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
        if row >= MAX_IMPORT_SAMPLES {
            return Err(Failure::Input(anyhow!(
                "{file}: more than {MAX_IMPORT_SAMPLES} sample rows, the limit of one import; \
                 split the file into shorter tracks"
            )));
        }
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
                    "{file}: {at}, column `{}`: `{}` is not a number",
                    safe(names[col]),
                    safe(field)
                )
            })?;
            if !v.is_finite() {
                return Err(Failure::Input(anyhow!(
                    "{file}: {at}, column `{}`: {v} is not finite",
                    safe(names[col])
                )));
            }
            values.push(v);
        }
        let t = values[0];
        if let Some(&prev) = times.last() {
            if !(t > prev) {
                return Err(Failure::Input(anyhow!(
                    "{file}: {at}, column `{}`: time {} s is not after the previous row's {} s \
                     (times must increase strictly)",
                    safe(names[0]),
                    num(t),
                    num(prev)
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
    let read = playsafe_dataset::ReadOptions {
        limits: crate::limits::read_limits()?,
        ..Default::default()
    };
    let ds = playsafe_dataset::read_file_with(path, &read)?;
    if ds.meta.scenario_name != scenario.name {
        eprintln!(
            "playsafe: note: {} was recorded for scenario {}; importing its outputs into {}",
            safe(&file),
            safe(&ds.meta.scenario_name),
            scenario.name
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
