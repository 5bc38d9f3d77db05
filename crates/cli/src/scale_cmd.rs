//! Certification at scale: the progress and throughput of `playsafe certify`, partial
//! certificates of `playsafe certify --shard I/N`, and `playsafe merge` (README "Large
//! datasets and sharding"; `playsafe_certify::survey` and `playsafe_certify::shard`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use playsafe_certify::{finalize, survey, Shard, Survey};
use playsafe_certify::{merge, read_partial, write_partial, PartialCertificate};
use playsafe_certify::{CertifyOptions, Report};
use playsafe_plants::Scenario;

use crate::Failure;

/// The process's peak resident memory (`VmHWM` of /proc/self/status) in MiB, where the OS
/// reports it.
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn spinner(what: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner().with_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} {what} {{pos}} episodes ({{per_sec}}), {{elapsed}} elapsed"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// The first pass with a progress display.
fn surveyed(
    s: &Scenario,
    files: &[PathBuf],
    opts: &CertifyOptions,
    shard: Option<Shard>,
) -> Result<Survey, Failure> {
    // The certificate names each file relative to the dataset root of `opts`
    // (DESIGN.md §4.1; the survey refuses a file outside it).
    let bar = spinner("certifying");
    let result = survey(s, files, opts, shard, &|| bar.inc(1));
    bar.finish_and_clear();
    result.map_err(|e| Failure::Input(e.into()))
}

/// The throughput line printed after a certification run.
pub fn throughput(episodes: usize, seconds: f64) -> String {
    let memory = peak_memory_mib().map_or(String::new(), |m| format!(", peak memory {m:.0} MiB"));
    format!(
        "{episodes} episodes in {seconds:.2} s ({:.0} episodes/s on {} thread{}){memory}",
        episodes as f64 / seconds.max(1e-9),
        rayon::current_num_threads(),
        if rayon::current_num_threads() == 1 {
            ""
        } else {
            "s"
        }
    )
}

/// ` (E empty, no step: not counted)` after the episodes offered, when there are empty
/// episodes (`playsafe_dataset::Episode::is_empty`).
fn empty_clause(empty: usize) -> String {
    if empty == 0 {
        String::new()
    } else {
        format!(" ({empty} empty, no step: not counted)")
    }
}

/// `playsafe certify` without a shard: survey, cover, certificate.
pub fn certify(s: &Scenario, files: &[PathBuf], opts: &CertifyOptions) -> Result<Report, Failure> {
    let started = Instant::now();
    let all = surveyed(s, files, opts, None)?;
    finalize(s, &all, opts, started).map_err(|e| Failure::Input(e.into()))
}

/// `playsafe certify --shard I/N`: the survey of one shard, written as a partial certificate.
pub fn partial(
    s: &Scenario,
    files: &[PathBuf],
    opts: &CertifyOptions,
    shard: Shard,
    out: Option<PathBuf>,
) -> Result<(), Failure> {
    let started = Instant::now();
    let out = out.unwrap_or_else(|| {
        PathBuf::from("certificates").join(format!(
            "{}.shard-{}-of-{}.partial.json",
            s.name, shard.index, shard.count
        ))
    });
    crate::certify_cmd::check_target(&out, playsafe_dataset::Replace::Regular)?;
    let part = surveyed(s, files, opts, Some(shard))?;
    let (offered, empty, valid) = (part.offered, part.empty, part.tubes.len());
    let p = PartialCertificate::new(s, opts, part).map_err(|e| Failure::Input(e.into()))?;
    write_partial(&p, &out).map_err(|e| Failure::Input(e.into()))?;
    println!(
        "shard {shard}: {offered} episodes offered, {valid} valid{}; wrote the partial certificate {}",
        empty_clause(empty),
        out.display()
    );
    println!(
        "{}",
        throughput(offered + empty, started.elapsed().as_secs_f64())
    );
    println!(
        "merge all {} shards with `playsafe merge --scenario {} PARTIAL…`",
        shard.count, s.name
    );
    Ok(())
}

/// Arguments of `playsafe merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Scenario name or path to a scenario.toml (the one the shards certified).
    #[arg(long)]
    scenario: String,
    /// The partial certificates of all shards (`playsafe certify --shard I/N`).
    #[arg(required = true, value_name = "PARTIAL")]
    partials: Vec<PathBuf>,
    /// The α the shards were run with, if fixed (`--alpha` of `playsafe certify`).
    #[arg(long, allow_negative_numbers = true)]
    alpha: Option<f64>,
    /// Where to write the certificate (default certificates/<scenario>.cert.json).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// `playsafe merge`: the partial certificates of all shards → the survey of the whole input →
/// the cover proof, redone, and the certificate. The chosen tubes are re-derived from the
/// datasets (their SHA-256s must match), so the datasets must be readable from here.
pub fn run_merge(args: MergeArgs, datasets: &Path) -> Result<Report, Failure> {
    let s = Scenario::resolve(&args.scenario, datasets)?;
    let mut opts = crate::certify_cmd::options(args.alpha)?;
    // The partials name their files relative to the dataset root; they are re-read from here.
    let root = crate::data_root(datasets);
    opts.data_root = Some(root.clone());
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("certificates").join(format!("{}.cert.json", s.name)));
    crate::certify_cmd::check_target(&out, playsafe_dataset::Replace::Regular)?;
    let started = Instant::now();
    let partials = args
        .partials
        .iter()
        .map(|p| read_partial(p).map_err(|e| Failure::Input(e.into())))
        .collect::<Result<Vec<_>, _>>()?;
    let names: Vec<String> = args
        .partials
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    // A hostile shard count is refused by `merge` itself, before it allocates (issue 18).
    let merged = merge(&s, &opts, &partials, &names).map_err(|e| Failure::Input(e.into()))?;
    let files: Vec<PathBuf> = merged.files.iter().map(|f| root.join(&f.path)).collect();
    crate::certify_cmd::embedded_scenarios(&s, &files, false)?;
    println!(
        "merged {} shards: {} episodes offered, {} valid{}",
        partials.len(),
        merged.offered,
        merged.tubes.len(),
        empty_clause(merged.empty)
    );
    let report = finalize(&s, &merged, &opts, started).map_err(|e| Failure::Input(e.into()))?;
    playsafe_certify::write_certificate(&report.certificate, &out)
        .map_err(|e| Failure::Input(e.into()))?;
    crate::certify_cmd::print_report(&s, &report);
    println!("wrote {}", out.display());
    Ok(report)
}
