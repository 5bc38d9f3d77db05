//! `playsafe validate`: the certified controller on the nonlinear plant from many initial
//! states (issue 7; the experiment is `playsafe_certify::closed_loop`).
//!
//! A robust certificate (one with a top-level `sampled` object) is flown on the loop it covers,
//! DESIGN.md §4.2 (the experiment is `playsafe_certify::sampled_loop`): the state sampled every
//! `h` with an error `‖q̂ − q‖ ≤ E`, the plant input computed there and held, a disturbance
//! `‖d(t)‖ ≤ D_run` on the plant input from five families (random and bang-bang held per
//! sample; toward-unsafe, away-from-goal and grow-error as feedback at every RK4 stage). Every
//! family runs `--samples` initial states at `D_run = D` — the certificate: any violation is a
//! bug, exit code 1 — and OUTSIDE THE CERTIFICATE at `1.5 D` and `3 D`, where runs may fail and
//! the report says how many and where. `--disturbance` / `--noise` (the stress test of
//! continuous certificates) do not apply there.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::anyhow;
use indicatif::{ProgressBar, ProgressStyle};
use playsafe_certify::closed_loop::{
    initial_states, run_all, summarize, Disturbance, Run, RunOptions, SampleKind, Summary,
};
use playsafe_certify::sampled_loop::{self, CampaignRun, Family, SampledLoop, Setting, Tally};
use playsafe_certify::{read_certificate, Certificate};
use playsafe_plants::Scenario;

use crate::display;
use crate::limits::{MAX_RUNS, MAX_SUBSTEPS, MIN_SUBSTEPS};
use crate::Failure;

/// Arguments of `playsafe validate`.
#[derive(clap::Args)]
#[command(after_long_help = SAMPLED_HELP)]
pub struct ValidateArgs {
    /// The certificate.
    #[arg(long)]
    cert: PathBuf,
    /// Initial states to fly: Init's corners, ~10 % on its boundary, ~10 % just inside the
    /// trajectories' covered ellipses (adversarial), the rest uniform. For a sampled
    /// certificate: the initial states of each disturbance family at each setting (D, 1.5 D,
    /// 3 D), so 15 × N runs. At most 1,000,000 runs in all (every run's result is kept for the
    /// summary); for more, run again with another --seed.
    #[arg(long, default_value_t = 10_000, allow_negative_numbers = true)]
    samples: usize,
    /// Seed of the uniform samples (and of the disturbance and state-error draws).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// RK4 sub-steps per step h, from 10 (every fine step is checked, and the validation's
    /// claims are for a fine step of at most h/10) to 1000; for a sampled certificate, per
    /// control period.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    substeps: usize,
    /// Stress test OUTSIDE the certificate (continuous certificates only): add a uniform input
    /// disturbance in [−σ, σ] to each plant input component, drawn every fine step.
    #[arg(long, value_name = "σ", allow_negative_numbers = true)]
    disturbance: Option<f64>,
    /// Stress test OUTSIDE the certificate (continuous certificates only): the controller sees
    /// the state plus uniform noise in [−σ, σ] per coordinate.
    #[arg(long, value_name = "σ", allow_negative_numbers = true)]
    noise: Option<f64>,
    /// Folder the certificate's dataset paths are resolved against (their SHA-256 is checked
    /// by the independent checker before validating); default: the dataset root, the folder
    /// holding the datasets folder (DESIGN.md §4.1).
    #[arg(long, value_name = "DIR")]
    root: Option<PathBuf>,
}

/// The long help's note on sampled certificates.
const SAMPLED_HELP: &str = "\
A robust certificate (with a `sampled` object, `playsafe certify --disturbance D`) is flown on \
exactly the loop it covers (DESIGN.md §4.2): at each sample t_k = k h the controller reads the \
state with an error ‖q̂ − q‖ ≤ E (and |θ̂ − θ| ≤ E for the rigid object), computes \
ω_k = ω*_k + K (q̂_k − q*_k) and the plant input from it, and holds that input until t_{k+1}; \
the plant feels it plus a disturbance ‖d(t)‖ ≤ D_run. Five disturbance families: random \
(uniform in the D_run-ball, new at each sample), bang-bang (a random diagonal D_run (±1, ±1)/√2 \
at each sample), toward-unsafe, away-from-goal and grow-error (along Bᵀ P e, the core \
acceleration that grows ‖e‖_P fastest), the last three as feedback at every RK4 stage. The \
state error is random in the E-ball or adversarial (−E e/‖e‖), alternating over runs. Each \
family flies --samples initial states at D_run = D (the certificate: any violation is a bug, \
exit code 1) and OUTSIDE THE CERTIFICATE at 1.5 D and 3 D (runs may fail; reported, exit code \
0). One table: family × setting → runs, violations, the worst Goal depth of the output at the \
goal step and the smallest clearance to Unsafe. --disturbance and --noise do not apply.";

/// Checks that the certificate's dataset files exist and that the certificate is valid (the
/// independent checker with the dataset hashes): validating a controller without a proof
/// would test the wrong thing. The files are resolved against `root`, by default the dataset
/// root of `datasets` (DESIGN.md §4.1).
pub fn precheck(
    path: &Path,
    cert: &Certificate,
    root: Option<&Path>,
    datasets: &Path,
) -> Result<(), Failure> {
    let root = &root.map_or_else(|| crate::data_root(datasets), Path::to_path_buf);
    for t in &cert.trajectories {
        let file = root.join(&t.source.file);
        if !file.is_file() {
            return Err(Failure::Input(anyhow!(
                "{}: trajectory {} names dataset file {} (episode {}), which is missing (paths are resolved against {}; pass --root DIR)",
                path.display(),
                t.id,
                display::safe(&t.source.file),
                t.source.episode,
                root.display()
            )));
        }
    }
    let opts = crate::certify_cmd::check_options(Some(root.to_path_buf()), None, datasets);
    match playsafe_check::check_file(path, &opts) {
        playsafe_check::Verdict::Valid(b) if b.complete() => Ok(()),
        playsafe_check::Verdict::Valid(b) => Err(Failure::Reported(anyhow!(
            "{}: the proof holds but is not bound ({b}); not validating a controller for an unbound certificate",
            path.display()
        ))),
        playsafe_check::Verdict::Invalid(why) => Err(Failure::Reported(anyhow!(
            "{}: the checker rejects the certificate ({why}); not validating a controller without a proof",
            path.display()
        ))),
        playsafe_check::Verdict::Unreadable(why) => Err(Failure::Input(anyhow!(
            "{}: unreadable certificate: {why}",
            path.display()
        ))),
    }
}

/// Reads a certificate and its scenario, and checks the scenario file still says what the
/// certificate was made for.
pub fn load(path: &Path, datasets: &Path) -> Result<(Certificate, Scenario), Failure> {
    let cert = read_certificate(path).map_err(|e| Failure::Input(anyhow!(e)))?;
    let s = Scenario::resolve(&cert.scenario.name, datasets)?;
    if playsafe_certify::cert_scenario(&s) != cert.scenario {
        return Err(Failure::Input(anyhow!(
            "{}: its scenario differs from {}/{}/scenario.toml (edited since certification?)",
            path.display(),
            datasets.display(),
            s.name
        )));
    }
    Ok((cert, s))
}

/// Flies `n` initial states with a progress bar; returns the runs and their kinds.
pub fn fly(
    cert: &Certificate,
    s: &Scenario,
    n: usize,
    seed: u64,
    options: &RunOptions,
    show_progress: bool,
) -> (Vec<(SampleKind, Vec<f64>)>, Vec<Run>) {
    let states = initial_states(cert, s, n, seed);
    let bar = if show_progress {
        ProgressBar::new(states.len() as u64)
    } else {
        ProgressBar::hidden()
    }
    .with_style(
        ProgressStyle::with_template(
            "validating {bar:30} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let runs = run_all(cert, s, &states, options, &|| bar.inc(1));
    bar.finish_and_clear();
    (states, runs)
}

/// Runs `playsafe validate`.
pub fn run(args: ValidateArgs, datasets: &Path) -> Result<(), Failure> {
    samples(args.samples, "--samples")?;
    if args.substeps < MIN_SUBSTEPS || args.substeps > MAX_SUBSTEPS {
        return Err(Failure::Input(anyhow!(
            "--substeps {}: must be from {MIN_SUBSTEPS} to {MAX_SUBSTEPS} (every fine step h/N is checked; \
             validation claims a fine step of at most h/{MIN_SUBSTEPS}, and beyond h/{MAX_SUBSTEPS} only the time grows)",
            args.substeps
        )));
    }
    for (name, v) in [("--disturbance", args.disturbance), ("--noise", args.noise)] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Failure::Input(anyhow!(
                "{name} {}: must be a finite σ ≥ 0",
                num(v)
            )));
        }
    }
    let (cert, s) = load(&args.cert, datasets)?;
    if cert.sampled.is_some() {
        return run_sampled(&args, &cert, &s, datasets);
    }
    precheck(&args.cert, &cert, args.root.as_deref(), datasets)?;
    let disturbance = (args.disturbance.is_some() || args.noise.is_some()).then(|| Disturbance {
        input: args.disturbance.unwrap_or(0.0),
        noise: args.noise.unwrap_or(0.0),
    });
    let options = RunOptions {
        substeps: args.substeps,
        disturbance,
        seed: args.seed,
    };
    let started = Instant::now();
    let (states, runs) = fly(&cert, &s, args.samples, args.seed, &options, true);
    let secs = started.elapsed().as_secs_f64();
    let mut kinds: BTreeMap<SampleKind, usize> = BTreeMap::new();
    for (k, _) in &states {
        *kinds.entry(*k).or_default() += 1;
    }
    let summary = summarize(&runs);
    println!(
        "validated {} on the nonlinear {} plant: {} runs ({}), RK4 at h/{} = {} s",
        args.cert.display(),
        s.plant.plant().kind(),
        summary.runs,
        kinds
            .iter()
            .map(|(k, n)| format!("{n} {}", format!("{k:?}").to_lowercase()))
            .collect::<Vec<_>>()
            .join(", "),
        options.substeps,
        num(s.h / options.substeps as f64)
    );
    if let Some(d) = disturbance {
        println!(
            "STRESS TEST OUTSIDE THE CERTIFICATE: input disturbance ±{}, measurement noise ±{}",
            d.input, d.noise
        );
    }
    print_summary(&summary);
    println!("time: {secs:.1} s");
    let bad: Vec<(&(SampleKind, Vec<f64>), &Run)> = states
        .iter()
        .zip(&runs)
        .filter(|(_, r)| r.violation.is_some())
        .collect();
    for ((kind, d), r) in bad.iter().take(10) {
        println!(
            "  violation: {kind:?} start {d:?} (trajectory {}): {}",
            r.trajectory
                .map(|t| t.to_string())
                .unwrap_or_else(|| "-".into()),
            r.violation
                .as_ref()
                .map(|v| v.to_string())
                .unwrap_or_default()
        );
    }
    if bad.len() > 10 {
        println!("  … and {} more", bad.len() - 10);
    }
    if !bad.is_empty() && disturbance.is_none() {
        return Err(Failure::Reported(anyhow!(
            "{} of {} runs violate the scenario although the certificate is valid: report this as a bug",
            bad.len(),
            runs.len()
        )));
    }
    Ok(())
}

/// Prints the aggregate lines of a validation.
pub fn print_summary(s: &Summary) {
    println!("violations: {} of {}", s.violations, s.runs);
    println!(
        "min clearance to Unsafe: {:.4} m; min input margin: {:.4}",
        s.min_clearance, s.min_input_margin
    );
    if let Some([lo, med, p90, hi]) = s.goal_time {
        println!(
            "time to Goal: min {lo:.2} s, median {med:.2} s, 90th percentile {p90:.2} s, max {hi:.2} s"
        );
    }
    if let Some((lo, hi)) = s.zero_dynamics {
        println!("zero dynamics θ: [{lo:.4}, {hi:.4}] rad");
    }
}

/// The multiples of the certificate's `D` a sampled certificate is flown at: the certificate,
/// then outside it.
const SCALES: [f64; 3] = [1.0, 1.5, 3.0];

/// `playsafe validate` of a sampled certificate (DESIGN.md §4.2): every disturbance family at
/// `D` and at the multiples of [`SCALES`] outside it.
fn run_sampled(
    args: &ValidateArgs,
    cert: &Certificate,
    s: &Scenario,
    datasets: &Path,
) -> Result<(), Failure> {
    if args.disturbance.is_some() || args.noise.is_some() {
        return Err(Failure::Input(anyhow!(
            "{}: a sampled certificate is validated on its own loop (D, E) and outside it at 1.5 D and 3 D; --disturbance and --noise are the stress test of continuous certificates",
            args.cert.display()
        )));
    }
    let lp = SampledLoop::new(cert, s, args.substeps)
        .map_err(|e| Failure::Input(anyhow!("{}: {e}", args.cert.display())))?;
    precheck(&args.cert, cert, args.root.as_deref(), datasets)?;
    let sampled = lp.sampled().clone();
    let scales: &[f64] = if sampled.disturbance > 0.0 {
        &SCALES
    } else {
        &SCALES[..1]
    };
    let per_state = Family::ALL.len() * scales.len();
    if args.samples.saturating_mul(per_state) > MAX_RUNS {
        return Err(crate::limits::over(
            "--samples",
            args.samples,
            &format!(
                "{per_state} runs each (the disturbance families × settings of a sampled certificate), \
                 more than the limit of {MAX_RUNS} runs of one validation (every run's result is kept)"
            ),
            &format!(
                "give at most {} and run again with another --seed for more",
                MAX_RUNS / per_state
            ),
        ));
    }
    let settings = sampled_loop::settings(&lp, scales);
    let states = initial_states(cert, s, args.samples, args.seed);
    let total = states.len() * Family::ALL.len() * settings.len();
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template(
            "validating {bar:30} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let runs = sampled_loop::campaign(&lp, &states, &settings, args.seed, &|| bar.inc(1));
    bar.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let mut kinds: BTreeMap<SampleKind, usize> = BTreeMap::new();
    for (k, _) in &states {
        *kinds.entry(*k).or_default() += 1;
    }
    println!(
        "validated {} on the nonlinear {} plant, the sampled loop of DESIGN.md §4.2: period h = {} s, zero-order hold of the plant input, disturbance D = {}, state error E = {}",
        args.cert.display(),
        s.plant.plant().kind(),
        sampled.period,
        num(sampled.disturbance),
        num(sampled.state_error)
    );
    println!(
        "{} initial states ({}) × {} disturbance families × {} settings = {} runs, RK4 at h/{} = {} s; state error random in the E-ball and adversarial (−E e/‖e‖), alternating over runs",
        states.len(),
        kinds
            .iter()
            .map(|(k, n)| format!("{n} {}", format!("{k:?}").to_lowercase()))
            .collect::<Vec<_>>()
            .join(", "),
        Family::ALL.len(),
        settings.len(),
        runs.len(),
        lp.substeps(),
        num(s.h / lp.substeps() as f64)
    );
    if settings.len() == 1 {
        println!("D = 0: no disturbance to scale, so no runs outside the certificate");
    }
    let tallies = sampled_loop::tally(&runs, settings.len());
    print_sampled_table(&settings, &tallies);
    let certified: Vec<&CampaignRun> = runs
        .iter()
        .filter(|r| settings[r.setting].certified())
        .collect();
    let plain: Vec<Run> = certified.iter().map(|r| r.run.run.clone()).collect();
    let summary = summarize(&plain);
    println!(
        "at D = {} (the certificate): violations: {} of {}",
        num(sampled.disturbance),
        summary.violations,
        summary.runs
    );
    println!(
        "min clearance to Unsafe: {:.4} m; min commanded input margin: {:.4}",
        summary.min_clearance, summary.min_input_margin
    );
    if let Some([lo, med, p90, hi]) = summary.goal_time {
        println!(
            "time to Goal: min {lo:.2} s, median {med:.2} s, 90th percentile {p90:.2} s, max {hi:.2} s"
        );
    }
    if let Some((lo, hi)) = summary.zero_dynamics {
        println!("zero dynamics θ: [{lo:.4}, {hi:.4}] rad");
    }
    for (i, setting) in settings.iter().enumerate().filter(|(_, s)| !s.certified()) {
        let here: Vec<&Tally> = tallies.iter().filter(|t| t.setting == i).collect();
        let failed: usize = here.iter().map(|t| t.violations).sum();
        let n: usize = here.iter().map(|t| t.runs).sum();
        let first = here
            .iter()
            .filter_map(|t| t.first_failure)
            .min()
            .map(|j| format!("; first: {}", describe(&runs[j], &states)))
            .unwrap_or_default();
        println!(
            "OUTSIDE THE CERTIFICATE at {} D = {}: {failed} of {n} runs failed{first}",
            setting.scale,
            num(setting.disturbance)
        );
    }
    println!("time: {secs:.1} s");
    let bad: Vec<&&CampaignRun> = certified
        .iter()
        .filter(|r| r.run.run.violation.is_some())
        .collect();
    for r in bad.iter().take(10) {
        println!("  violation at D: {}", describe(r, &states));
    }
    if bad.len() > 10 {
        println!("  … and {} more", bad.len() - 10);
    }
    if !bad.is_empty() {
        return Err(Failure::Reported(anyhow!(
            "{} of {} runs at the certified disturbance D = {} violate the scenario although the certificate is valid: report this as a bug",
            bad.len(),
            certified.len(),
            num(sampled.disturbance)
        )));
    }
    Ok(())
}

/// One run in words: family, start (kind and offset), trajectory, state-error kind and what
/// was violated where.
fn describe(r: &CampaignRun, states: &[(SampleKind, Vec<f64>)]) -> String {
    let run = &r.run;
    format!(
        "{} at D_run = {}, {:?} start {:?} (trajectory {}, state error {}): {}",
        run.exposure.family,
        num(run.exposure.disturbance),
        states[r.state].0,
        run.run.d,
        run.run
            .trajectory
            .map(|t| t.to_string())
            .unwrap_or_else(|| "-".into()),
        run.exposure.noise.name(),
        run.run
            .violation
            .as_ref()
            .map(|v| v.to_string())
            .unwrap_or_else(|| "no violation".into())
    )
}

/// The table family × setting → runs, violations, worst Goal depth at the goal step, smallest
/// clearance to Unsafe.
fn print_sampled_table(settings: &[Setting], tallies: &[Tally]) {
    const CELL: usize = 30;
    let mut head = format!("{:<16}", "");
    let mut cols = format!("{:<16}", "family");
    for s in settings {
        let label = if s.certified() {
            format!("D = {} (certified)", num(s.disturbance))
        } else {
            format!("{} D = {} (OUTSIDE)", s.scale, num(s.disturbance))
        };
        head += &format!("  {label:<CELL$}");
        cols += &format!(
            "  {:>6} {:>5} {:>8} {:>8}",
            "runs", "viol", "goal", "unsafe"
        );
    }
    println!("{}", head.trim_end());
    println!("{cols}");
    let cell = |runs: usize, viol: usize, goal: f64, clear: f64| {
        let m = |v: f64| {
            if v.is_finite() {
                format!("{v:.4}")
            } else {
                "-".into()
            }
        };
        format!("  {runs:>6} {viol:>5} {:>8} {:>8}", m(goal), m(clear))
    };
    for family in Family::ALL {
        let mut line = format!("{:<16}", family.name());
        for i in 0..settings.len() {
            if let Some(t) = tallies
                .iter()
                .find(|t| t.setting == i && t.family == family)
            {
                line += &cell(t.runs, t.violations, t.goal_margin, t.unsafe_margin);
            }
        }
        println!("{line}");
    }
    let mut line = format!("{:<16}", "all");
    for i in 0..settings.len() {
        let here: Vec<&Tally> = tallies.iter().filter(|t| t.setting == i).collect();
        line += &cell(
            here.iter().map(|t| t.runs).sum(),
            here.iter().map(|t| t.violations).sum(),
            here.iter()
                .map(|t| t.goal_margin)
                .fold(f64::INFINITY, f64::min),
            here.iter()
                .map(|t| t.unsafe_margin)
                .fold(f64::INFINITY, f64::min),
        );
    }
    println!("{line}");
    println!(
        "(goal: the worst depth of the output in Goal at the goal step t_kg over the runs that flew to it, m, negative outside; unsafe: the smallest clearance to Unsafe, m)"
    );
}

/// Checks a number of closed-loop runs (`--samples`, `playsafe report --validate`) against
/// `1..=`[`MAX_RUNS`].
pub fn samples(n: usize, arg: &str) -> Result<(), Failure> {
    crate::limits::count(
        arg,
        n,
        MAX_RUNS,
        "runs of one validation (every run's result is kept for the summary)",
        "run again with another --seed for more",
    )
}

/// The shortest decimal form of `v` that reads back within a relative `1e-9` (so that
/// `1.5 × 0.2` prints as `0.3`); [`display::num`] outside `[1e-4, 1e9)`.
fn num(v: f64) -> String {
    if !(v == 0.0 || (1e-4..1e9).contains(&v.abs())) {
        return display::num(v);
    }
    (0..=15)
        .map(|p| format!("{v:.p$}"))
        .find(|t| {
            t.parse::<f64>()
                .is_ok_and(|r| (r - v).abs() <= 1e-9 * v.abs())
        })
        .unwrap_or_else(|| v.to_string())
}
