//! `playsafe validate`: the certified controller on the nonlinear plant from many initial
//! states (issue 7; the experiment is `playsafe_certify::closed_loop`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::anyhow;
use indicatif::{ProgressBar, ProgressStyle};
use playsafe_certify::closed_loop::{
    initial_states, run_all, summarize, Disturbance, Run, RunOptions, SampleKind, Summary,
};
use playsafe_certify::{read_certificate, Certificate};
use playsafe_plants::Scenario;

use crate::Failure;

/// Arguments of `playsafe validate`.
#[derive(clap::Args)]
pub struct ValidateArgs {
    /// The certificate.
    #[arg(long)]
    cert: PathBuf,
    /// Initial states to fly: Init's corners, ~10 % on its boundary, ~10 % just inside the
    /// trajectories' covered ellipses (adversarial), the rest uniform.
    #[arg(long, default_value_t = 10_000)]
    samples: usize,
    /// Seed of the uniform samples (and of the disturbance draws).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// RK4 sub-steps per step h (at least 10).
    #[arg(long, default_value_t = 10)]
    substeps: usize,
    /// Stress test OUTSIDE the certificate: add a uniform input disturbance in [−σ, σ] to each
    /// plant input component, drawn every fine step.
    #[arg(long, value_name = "σ")]
    disturbance: Option<f64>,
    /// Stress test OUTSIDE the certificate: the controller sees the state plus uniform noise
    /// in [−σ, σ] per coordinate.
    #[arg(long, value_name = "σ")]
    noise: Option<f64>,
    /// Folder the certificate's dataset paths are resolved against (their SHA-256 is checked
    /// by the independent checker before validating).
    #[arg(long, default_value = ".", value_name = "DIR")]
    root: PathBuf,
}

/// Checks that the certificate's dataset files exist and that the certificate is valid (the
/// independent checker with the dataset hashes): validating a controller without a proof
/// would test the wrong thing.
pub fn precheck(
    path: &Path,
    cert: &Certificate,
    root: &Path,
    datasets: &Path,
) -> Result<(), Failure> {
    for t in &cert.trajectories {
        let file = root.join(&t.source.file);
        if !file.is_file() {
            return Err(Failure::Input(anyhow!(
                "{}: trajectory {} names dataset file {} (episode {}), which is missing (paths are resolved against {}; pass --root DIR)",
                path.display(),
                t.id,
                t.source.file,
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
    if args.samples == 0 {
        return Err(Failure::Input(anyhow!("--samples must be positive")));
    }
    for (name, v) in [("--disturbance", args.disturbance), ("--noise", args.noise)] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Failure::Input(anyhow!(
                "{name} {v}: must be a finite σ ≥ 0"
            )));
        }
    }
    let (cert, s) = load(&args.cert, datasets)?;
    precheck(&args.cert, &cert, &args.root, datasets)?;
    let disturbance = (args.disturbance.is_some() || args.noise.is_some()).then(|| Disturbance {
        input: args.disturbance.unwrap_or(0.0),
        noise: args.noise.unwrap_or(0.0),
    });
    let options = RunOptions {
        substeps: args.substeps.max(10),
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
        s.h / options.substeps as f64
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
