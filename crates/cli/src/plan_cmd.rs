//! `playsafe plan`: valid nominal trajectories from chosen initial states, written as a
//! dataset with source kind `planner`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::anyhow;
use indicatif::{ProgressBar, ProgressStyle};
use playsafe_certify::record::{self, Provenance};
use playsafe_dataset::{Replace, SourceKind};
use playsafe_planner::sweep::{Sweep, SweepSettings, SWEEP_NAME};
use playsafe_planner::{
    grid_offsets, peak_input, plan, random_offsets, Objective, PlanSettings, PLANNER_NAME,
};
use playsafe_plants::Scenario;
use rayon::prelude::*;

use crate::display::num;
use crate::limits::{self, MAX_PLANS, MAX_SWEEP};
use crate::Failure;

/// Arguments of `playsafe plan`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("starts").args(["from", "grid", "count", "sweep"])))]
pub struct PlanArgs {
    /// Scenario name or path to a scenario.toml.
    #[arg(long)]
    scenario: String,
    /// Plan from one initial offset in Init coordinates, e.g. `--from=-0.05,0.1`.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    from: Option<Vec<f64>>,
    /// Plan from an N×N grid over Init (points outside a disk Init are skipped); N ≤ 31
    /// (at most 1,000 plans, see --count).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    grid: Option<usize>,
    /// Plan from N random initial offsets in Init (see --seed); at most 1,000 (every plan is
    /// kept in memory until the dataset is written, ~1 MB each): for more, use --sweep or
    /// several runs with different --seed.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    count: Option<usize>,
    /// Sweep: N random initial offsets (see --seed), each retargeted from the nearest of
    /// --references × --references full plans and validated on the nonlinear plant
    /// (fast enough for 10,000 trajectories; see crates/planner/src/sweep.rs); at most
    /// 1,000,000.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    sweep: Option<usize>,
    /// The grid size R of the full reference plans of --sweep (R ≤ 31).
    #[arg(
        long,
        value_name = "R",
        default_value_t = 5,
        requires = "sweep",
        allow_negative_numbers = true
    )]
    references: usize,
    /// Seed of the random offsets of --count and --sweep.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output dataset (MCAP). Refuses to overwrite an existing file unless --force.
    #[arg(long)]
    out: PathBuf,
    /// `clearance` maximises the room for tubes (default); `energy` minimises input energy.
    #[arg(long, value_enum, default_value = "clearance")]
    objective: ObjectiveArg,
    /// Fraction of the input bound the nominal may use, in (0, 1]; the rest is left to the
    /// feedback.
    #[arg(long, default_value_t = 0.6, allow_negative_numbers = true)]
    input_fraction: f64,
    /// The latest arrival in Goal the search may choose, in seconds, in (0, T_max] (default
    /// 0.8 T_max). By default the planner searches for a near-shortest arrival (within 10 %)
    /// that keeps half the route's clearance and half of Goal's depth for the tube.
    #[arg(long, allow_negative_numbers = true)]
    horizon: Option<f64>,
    /// A fixed arrival time in seconds, in [h, T_max]: no search, the nominal ends in Goal
    /// then (the planner's behaviour before the search: `--arrival` = 0.8 T_max).
    #[arg(long, allow_negative_numbers = true)]
    arrival: Option<f64>,
    /// α₀ ≥ 0 of the clearance weight e^(−α₀ t) (early clearance matters more for shrinking
    /// tubes).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    clearance_decay: f64,
    /// Print every probe of the arrival search (arrival tried, feasible or not, clearance,
    /// goal margin, SCP iterations) under each start.
    #[arg(long)]
    show_search: bool,
    /// Overwrite --out if it exists.
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ObjectiveArg {
    Clearance,
    Energy,
}

/// Runs `playsafe plan`.
pub fn run(args: PlanArgs, datasets: &std::path::Path) -> Result<(), Failure> {
    let scenario = Scenario::resolve(&args.scenario, datasets)?;
    // Refuse at once (before any work) an existing dataset without --force, and always a
    // link, FIFO, device or folder; the file is written whole and renamed into place at the end.
    let replace = Replace::when(args.force);
    crate::certify_cmd::check_target(&args.out, replace)?;
    check_args(&args, &scenario)?;
    if let Some(n) = args.sweep {
        return sweep(&args, &scenario, n);
    }
    let starts = match (&args.from, args.grid, args.count) {
        (Some(d), _, _) => vec![d.clone()],
        (_, Some(n), _) if n >= 1 => grid_offsets(&scenario, n),
        (_, _, Some(n)) if n >= 1 => random_offsets(&scenario, n, args.seed),
        (None, None, None) => vec![scenario.init.center()],
        _ => {
            return Err(Failure::Input(anyhow!(
                "--grid and --count need a positive number"
            )))
        }
    };
    if let Some(d) = starts.iter().find(|d| !scenario.init.contains(d)) {
        return Err(Failure::Input(anyhow!(
            "the initial offset {d:?} (coordinates {}) is outside Init",
            scenario.init.vary_names.join(", ")
        )));
    }
    let settings = settings(&args);
    let started = Instant::now();
    let bar = ProgressBar::new(starts.len() as u64).with_style(
        ProgressStyle::with_template(
            "planning {bar:30} {pos}/{len} starts, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let results: Vec<_> = starts
        .par_iter()
        .map(|d| {
            let t = Instant::now();
            let r = plan(&scenario, d, &settings);
            bar.inc(1);
            (r, t.elapsed().as_secs_f64())
        })
        .collect();
    bar.finish_and_clear();

    let mut episodes = Vec::new();
    let mut infeasible = Vec::new();
    for (d, (result, secs)) in starts.iter().zip(&results) {
        match result {
            Ok(p) => {
                let id = episodes.len() as u64;
                println!(
                    "start {d:?}: planned, arrives at {:.2} s ({} steps; route bound {:.2} s, {} probes), clearance {:.4} m, goal margin {:.4} m, peak |ω| {:.3}, {} SCP iterations, {secs:.2} s",
                    p.arrival,
                    p.nominal.steps(),
                    p.route.bound,
                    p.probes.len(),
                    p.rollout.min_clearance,
                    p.scp.goal_margin,
                    peak_input(&p.nominal.omega),
                    p.scp.iterations,
                );
                if args.show_search {
                    for probe in &p.probes {
                        let m = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
                        println!(
                            "  probe: arrival {:.2} s {}, clearance {} m, goal margin {} m, {} SCP iterations",
                            probe.arrival,
                            if probe.feasible { "feasible" } else { "not feasible" },
                            m(probe.clearance),
                            m(probe.goal_margin),
                            probe.iterations
                        );
                    }
                }
                let info = serde_json::json!({
                    "planner": PLANNER_NAME,
                    "settings": settings,
                    "waypoints": p.waypoints,
                    "scp_iterations": p.scp.iterations,
                    "arrival": p.arrival,
                    "route": p.route,
                    "probes": p.probes,
                    "clearance": p.rollout.min_clearance,
                    "goal_margin": p.scp.goal_margin,
                    "tracking_error": p.tracking_error,
                });
                let who = Provenance {
                    source: SourceKind::Planner,
                    name: PLANNER_NAME,
                    settings: info,
                };
                episodes.push(record::episode(&scenario, &p.rollout, id, d, who));
            }
            Err(e) => {
                println!("start {d:?}: {e}");
                infeasible.push(format!("{d:?}"));
            }
        }
    }
    if !episodes.is_empty() {
        record::write_dataset(&args.out, &scenario, &episodes, replace)?;
    }
    println!(
        "planned {} of {} start(s) in {:.1} s{}",
        episodes.len(),
        starts.len(),
        started.elapsed().as_secs_f64(),
        if episodes.is_empty() {
            String::new()
        } else {
            format!("; wrote {}", args.out.display())
        }
    );
    if !infeasible.is_empty() {
        return Err(Failure::Reported(anyhow!(
            "{} of {} start(s) infeasible: {}",
            infeasible.len(),
            starts.len(),
            infeasible.join(", ")
        )));
    }
    Ok(())
}

/// Checks the numbers of `args` before any work: the counts against [`MAX_PLANS`] and
/// [`MAX_SWEEP`], the settings against their ranges (exit 2, not one "infeasible" per start).
fn check_args(args: &PlanArgs, scenario: &Scenario) -> Result<(), Failure> {
    let more = "for more trajectories, use --sweep N (written batch by batch) or several runs \
                with --count and different --seed";
    let kept = "plans (each is kept in memory until the dataset is written, ~1 MB each)";
    if let Some(n) = args.count {
        limits::count("--count", n, MAX_PLANS, kept, more)?;
    }
    if let Some(n) = args.grid {
        let starts = n.saturating_mul(n);
        if n == 0 || starts > MAX_PLANS {
            return Err(limits::over(
                "--grid",
                n,
                &format!("{n} × {n} starts; must be positive and at most {MAX_PLANS} {kept}"),
                more,
            ));
        }
    }
    if let Some(n) = args.sweep {
        limits::count(
            "--sweep",
            n,
            MAX_SWEEP,
            "starts of one sweep (each is an episode of the output)",
            "split it into several runs with different --seed and --out",
        )?;
        let r = args.references;
        if r == 0 || r.saturating_mul(r) > MAX_PLANS {
            return Err(limits::over(
                "--references",
                r,
                &format!(
                    "{r} × {r} reference plans; must be positive and at most {MAX_PLANS} {kept}"
                ),
                "give a smaller R (the default 5 serves 10,000 starts)",
            ));
        }
    }
    let f = args.input_fraction;
    if !(f > 0.0 && f <= 1.0) {
        return Err(Failure::Input(anyhow!(
            "--input-fraction {}: must be in (0, 1]",
            num(f)
        )));
    }
    if let Some(t) = args.horizon {
        if !(t > 0.0 && t <= scenario.t_max + 1e-9) {
            return Err(Failure::Input(anyhow!(
                "--horizon {}: must be positive and at most T_max = {} s",
                num(t),
                num(scenario.t_max)
            )));
        }
    }
    if let Some(t) = args.arrival {
        if !(t >= scenario.h && t <= scenario.t_max + 1e-9) {
            return Err(Failure::Input(anyhow!(
                "--arrival {}: must be at least h = {} s and at most T_max = {} s",
                num(t),
                num(scenario.h),
                num(scenario.t_max)
            )));
        }
    }
    let a = args.clearance_decay;
    if !(a.is_finite() && a >= 0.0) {
        return Err(Failure::Input(anyhow!(
            "--clearance-decay {}: must be a finite number ≥ 0",
            num(a)
        )));
    }
    Ok(())
}

fn settings(args: &PlanArgs) -> PlanSettings {
    PlanSettings {
        objective: match args.objective {
            ObjectiveArg::Clearance => Objective::Clearance,
            ObjectiveArg::Energy => Objective::Energy,
        },
        input_fraction: args.input_fraction,
        horizon: args.horizon,
        arrival: args.arrival,
        clearance_decay: args.clearance_decay,
        ..PlanSettings::default()
    }
}

/// Episodes retargeted in parallel between two writes: bounds memory whatever N is.
const SWEEP_BATCH: usize = 512;

/// `playsafe plan --sweep N`: the references in full, then N retargeted starts, written batch
/// by batch as they are validated (memory stays bounded; a crash keeps every written batch).
fn sweep(args: &PlanArgs, scenario: &Scenario, n: usize) -> Result<(), Failure> {
    if n == 0 || args.references == 0 {
        return Err(Failure::Input(anyhow!(
            "--sweep and --references need a positive number"
        )));
    }
    let started = Instant::now();
    let settings = SweepSettings {
        references: args.references,
        plan: settings(args),
        ..SweepSettings::default()
    };
    let sweep = Sweep::new(scenario, &settings).map_err(|e| Failure::Reported(e.into()))?;
    println!(
        "planned {} of {} references in {:.1} s",
        sweep.references.len(),
        sweep.references.len() + sweep.failed_references.len(),
        started.elapsed().as_secs_f64()
    );
    for (d, e) in &sweep.failed_references {
        println!("  reference {d:?}: {e}");
    }
    let starts = random_offsets(scenario, n, args.seed);
    let mut writer = record::create_dataset(&args.out, scenario, Replace::when(args.force))?;
    let bar = ProgressBar::new(n as u64).with_style(
        ProgressStyle::with_template(
            "sweep {bar:30} {pos}/{len} starts, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let (mut written, mut failed) = (0u64, Vec::new());
    for batch in starts.chunks(SWEEP_BATCH) {
        let results: Vec<_> = batch
            .par_iter()
            .map(|d| {
                let r = sweep.retarget(d);
                bar.inc(1);
                r
            })
            .collect();
        for (d, r) in batch.iter().zip(results) {
            match r {
                Ok(r) => {
                    let reference = &sweep.references[r.reference];
                    let who = Provenance {
                        source: SourceKind::Planner,
                        name: SWEEP_NAME,
                        settings: serde_json::json!({
                            "planner": SWEEP_NAME,
                            "settings": settings,
                            "reference_start": reference.d,
                            "seed": args.seed,
                            "clearance": r.rollout.min_clearance,
                        }),
                    };
                    let e = record::episode(scenario, &r.rollout, written, d, who);
                    writer.write_episode(&e)?;
                    written += 1;
                }
                Err(e) => failed.push(format!("{d:?}: {e}")),
            }
        }
    }
    writer.commit()?;
    bar.finish_and_clear();
    println!(
        "sweep: {written} of {n} start(s) valid in {:.1} s; wrote {}",
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    for f in failed.iter().take(10) {
        println!("  not valid: {f}");
    }
    if failed.len() > 10 {
        println!("  … and {} more not valid", failed.len() - 10);
    }
    Ok(())
}
