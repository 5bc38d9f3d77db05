//! `playsafe dataset info` and the file side of `playsafe simulate`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use playsafe_dataset::{EpisodeStream, ReadOptions, Replace, SourceKind};
use playsafe_plants::rollout::Ending;
use playsafe_plants::Scenario;

use crate::display::{self, safe};
use crate::simulate::{read_inputs, simulate};
use crate::{Failure, SimulateArgs};

/// Expands folders into the `*.mcap` files below them, keeping files as given: each file once
/// (however many names or arguments lead to it), the files of a folder sorted, symlinks
/// followed without cycles (`playsafe_plants::walk`). A folder without any is an error.
pub(crate) fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, Failure> {
    let mcap = |p: &Path| p.extension().is_some_and(|x| x == "mcap");
    let mut seen = playsafe_plants::walk::Seen::default();
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let found = playsafe_plants::walk::files_below(p, &mcap)
                .map_err(|e| Failure::Input(anyhow!("{}", crate::display::safe(&e.to_string()))))?;
            if found.is_empty() {
                return Err(Failure::Input(anyhow!(
                    "{}: no .mcap files in this folder",
                    crate::display::path(p)
                )));
            }
            out.extend(found.into_iter().filter(|f| seen.first(f)));
        } else if seen.first(p) {
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn fmt_range(v: &mut [f64], unit: &str) -> String {
    if v.is_empty() {
        return "-".into();
    }
    v.sort_by(f64::total_cmp);
    let med = v[v.len() / 2];
    format!(
        "min {}{unit}, median {}{unit}, max {}{unit}",
        display::fixed(v[0], 2),
        display::fixed(med, 2),
        display::fixed(v[v.len() - 1], 2)
    )
}

/// What `dataset info` keeps of one episode (a few dozen bytes: the file is streamed, so a
/// large dataset is summarised in the memory of one episode, DESIGN.md §6).
struct Row {
    id: u64,
    source: String,
    name: String,
    outcome: String,
    steps: u64,
    h: f64,
    offset: Option<Vec<f64>>,
}

/// Streams the dataset at `path` into its rows, the metadata and the recover-mode warnings.
fn rows(
    path: &Path,
    opts: &ReadOptions,
) -> Result<(playsafe_dataset::StreamSummary, Vec<Row>), playsafe_dataset::DatasetError> {
    let mut stream = EpisodeStream::open(path, opts)?;
    let mut rows = Vec::new();
    for e in &mut stream {
        let e = e?;
        rows.push(Row {
            id: e.id(),
            source: e.start.source.to_string(),
            name: e.start.source_name.clone(),
            outcome: e.end.outcome.to_string(),
            steps: e.steps(),
            h: e.start.h,
            offset: e.start.init_offset.clone(),
        });
    }
    Ok((stream.finish()?, rows))
}

/// `playsafe dataset info FILE…`: prints a summary per file; a file that cannot be read is
/// reported and makes the exit code 2 after the others are printed. Files are streamed
/// (episodes summarised and dropped as they are read), within the reader's limits
/// (`PLAYSAFE_MAX_*_BYTES`, crates/dataset/FORMAT.md).
pub fn info(paths: &[PathBuf], list_episodes: bool, recover: bool) -> Result<(), Failure> {
    let files = expand(paths)?;
    let opts = ReadOptions {
        recover,
        limits: crate::limits::read_limits()?,
    };
    let mut bad = 0usize;
    for (i, path) in files.iter().enumerate() {
        if i > 0 {
            println!();
        }
        let (summary, rows) = match rows(path, &opts) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("playsafe: error: {}", display::safe_lines(&e.to_string()));
                bad += 1;
                continue;
            }
        };
        let meta = &summary.meta;
        println!("file       {}", display::path(path));
        println!(
            "scenario   {}   (written by {} {})",
            safe(&meta.scenario_name),
            safe(&meta.program),
            safe(&meta.version)
        );
        let total_steps: u64 = rows.iter().map(|e| e.steps).sum();
        println!("episodes   {} ({} steps in all)", rows.len(), total_steps);
        let mut sources: BTreeMap<String, usize> = BTreeMap::new();
        let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
        let mut durations = Vec::new();
        let mut steps_h = BTreeMap::new();
        for e in &rows {
            *sources
                .entry(format!("{} ({})", e.source, safe(&e.name)))
                .or_default() += 1;
            *outcomes.entry(e.outcome.clone()).or_default() += 1;
            durations.push(e.steps as f64 * e.h);
            steps_h.insert(e.h.to_bits(), e.h);
        }
        let join = |m: &BTreeMap<String, usize>| {
            m.iter()
                .map(|(k, v)| format!("{v} {k}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        println!("sources    {}", join(&sources));
        println!("outcomes   {}", join(&outcomes));
        println!("durations  {}", fmt_range(&mut durations, " s"));
        let hs: Vec<String> = steps_h
            .values()
            .map(|h| format!("{} s", display::num(*h)))
            .collect();
        println!("step h     {}", hs.join(", "));
        for w in &summary.warnings {
            println!("warning    {}", safe(w));
        }
        if list_episodes {
            println!(
                "{:>8}  {:<15} {:<24} {:<8} {:>6} {:>9}  start offset",
                "episode", "source", "name", "outcome", "steps", "duration"
            );
            for e in &rows {
                let offset = e
                    .offset
                    .as_ref()
                    .map(|d| format!("{d:?}"))
                    .unwrap_or_else(|| "-".into());
                println!(
                    "{:>8}  {:<15} {:<24} {:<8} {:>6} {:>8}s  {offset}",
                    e.id,
                    e.source,
                    safe(&e.name),
                    e.outcome,
                    e.steps,
                    display::fixed(e.steps as f64 * e.h, 2)
                );
            }
        }
    }
    if bad > 0 {
        return Err(Failure::Input(anyhow!(
            "{bad} of {} file(s) could not be read",
            files.len()
        )));
    }
    Ok(())
}

/// `playsafe simulate`: runs every input file as one episode and writes them to `--out`.
pub fn simulate_cmd(args: SimulateArgs, datasets: &Path) -> Result<(), Failure> {
    let scenario = Scenario::resolve(&args.scenario, datasets)?;
    let source = match SourceKind::from_name(&args.source) {
        Some(k @ (SourceKind::External | SourceKind::Planner)) => k,
        Some(k) => {
            return Err(Failure::Input(anyhow!(
                "--source {k}: simulated runs are not {k} data; use `external` or `planner`"
            )))
        }
        None => {
            return Err(Failure::Input(anyhow!(
                "--source {}: unknown source kind; use `external` or `planner`",
                args.source
            )))
        }
    };
    crate::limits::rk4_step(args.rk4_step, scenario.h)?;
    // Refuse at once (before any work) an existing dataset without --force, and always a
    // link, FIFO, device or folder; the file is written whole and renamed into place at the end.
    let replace = Replace::when(args.force);
    crate::certify_cmd::check_target(&args.out, replace)?;
    let d = args.from.clone().unwrap_or_else(|| scenario.init.center());
    let m = scenario.plant.plant().input_dim();
    // Run everything first, so that bad input never leaves a half-written file.
    let mut runs = Vec::new();
    for (id, path) in args.inputs.iter().enumerate() {
        // The run stops at T_max: the inputs after step T_max / h are never applied.
        let inputs = read_inputs(path, m, scenario.h, scenario.max_steps() + 1)?;
        let (run, episode) = simulate(
            &scenario,
            id as u64,
            &d,
            &inputs,
            args.input_kind,
            args.rk4_step,
            source,
            &args.name,
            &path.display().to_string(),
        )
        .with_context(|| format!("{}", path.display()))?;
        runs.push((path, run, episode));
    }
    let episodes: Vec<_> = runs.iter().map(|(_, _, e)| e.clone()).collect();
    playsafe_certify::record::write_dataset(&args.out, &scenario, &episodes, replace)?;
    let mut failures = Vec::new();
    for (path, run, e) in &runs {
        println!(
            "episode {}: {} -> {} after {} steps ({:.2} s)",
            e.id(),
            display::path(path),
            e.end.outcome,
            e.steps(),
            e.steps() as f64 * scenario.h
        );
        let (margin, t) = run.min_input_margin;
        if margin < 0.0 {
            println!(
                "  warning: the input bound is exceeded, by {} at t = {t:.3} s",
                display::fixed(-margin, 4)
            );
        } else if margin.is_finite() {
            println!(
                "  smallest input margin {} (t = {t:.3} s)",
                display::fixed(margin, 4)
            );
        }
        if let Ending::Singular(f) = &run.ending {
            failures.push(format!(
                "{}: stopped at t = {:.3} s: {f}",
                path.display(),
                e.steps() as f64 * scenario.h
            ));
        }
    }
    println!(
        "wrote {} episode(s) to {}",
        runs.len(),
        display::path(&args.out)
    );
    if !failures.is_empty() {
        return Err(Failure::Reported(anyhow!("{}", failures.join("\n"))));
    }
    Ok(())
}
