//! `playsafe report`: a static HTML report of a certificate (issue 9; crate `playsafe-report`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::anyhow;
use playsafe_certify::closed_loop::{RunOptions, Summary};
use playsafe_certify::compare::SourceStats;
use playsafe_certify::Certificate;
use playsafe_plants::Scenario;
use playsafe_report::{write_report, DisturbanceCurve, ReportInput};

use crate::Failure;

/// Arguments of `playsafe report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// The certificate.
    #[arg(long)]
    cert: PathBuf,
    /// Dataset files or folders to compare as sources (one coverage curve each).
    #[arg(long, num_args = 1.., value_name = "DATASET")]
    sources: Vec<PathBuf>,
    /// Closed-loop validation runs to include (0: none; at most 1,000,000).
    #[arg(long, default_value_t = 500)]
    validate: usize,
    /// Output folder (index.html and the figures).
    #[arg(long)]
    out: PathBuf,
}

/// The checker's verdict on a certificate file and its time. The dataset files are resolved
/// against the dataset root of `datasets` (DESIGN.md §4.1) and the scenario is `s`'s file.
pub fn verdict(cert_path: &Path, s: &Scenario, datasets: &Path) -> (playsafe_check::Verdict, f64) {
    let started = Instant::now();
    let root = crate::data_root(datasets);
    let opts = crate::certify_cmd::check_options(Some(root), s.file.clone(), datasets);
    let v = playsafe_check::check_file(cert_path, &opts);
    (v, started.elapsed().as_secs_f64())
}

/// Whether a verdict is valid and bound to the scenario file and the data.
pub fn bound(v: &playsafe_check::Verdict) -> bool {
    matches!(v, playsafe_check::Verdict::Valid(b) if b.complete())
}

/// Writes the report of `cert` (at `cert_path`, with the checker's `verdict` and its time) to
/// `out`, comparing `sources` and including `validation` and the sampled-data certificate's
/// disturbance search `disturbance` (DESIGN.md §4.2; `None`: no such section).
#[allow(clippy::too_many_arguments)]
pub fn build(
    cert_path: &Path,
    cert: &Certificate,
    s: &Scenario,
    sources: &[PathBuf],
    validation: Option<&Summary>,
    disturbance: Option<&DisturbanceCurve>,
    out: &Path,
    (verdict, check_seconds): (&playsafe_check::Verdict, f64),
) -> Result<PathBuf, Failure> {
    let verdict = verdict.to_string();
    let stats: Vec<SourceStats> = crate::compare_cmd::stats(
        s,
        sources,
        &crate::certify_cmd::base_options()?,
        Some(&playsafe_certify::blend::BlendOptions::default()),
    )?;
    let input = ReportInput {
        certificate: cert,
        cert_path,
        scenario: s,
        verdict: &verdict,
        check_seconds,
        sources: &stats,
        validation,
        disturbance,
    };
    write_report(&input, out).map_err(|e| Failure::Input(anyhow!(e)))
}

/// Runs `playsafe report`.
pub fn run(args: ReportArgs, datasets: &Path) -> Result<(), Failure> {
    if args.validate > 0 {
        crate::validate_cmd::samples(args.validate, "--validate")?;
    }
    let (cert, s) = crate::validate_cmd::load(&args.cert, datasets)?;
    let (checked, seconds) = verdict(&args.cert, &s, datasets);
    let validation = (args.validate > 0 && bound(&checked)).then(|| {
        let (_, runs) =
            crate::validate_cmd::fly(&cert, &s, args.validate, 0, &RunOptions::default(), true);
        playsafe_certify::closed_loop::summarize(&runs)
    });
    let index = build(
        &args.cert,
        &cert,
        &s,
        &args.sources,
        validation.as_ref(),
        None,
        &args.out,
        (&checked, seconds),
    )?;
    println!("report written to {}", index.display());
    Ok(())
}
