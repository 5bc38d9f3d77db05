//! `playsafe certify`, `playsafe controller` and `playsafe demo`.

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use nalgebra::DVector;
use playsafe_certify::blend::{certify_blended, BlendData, BlendEvent, BlendOptions};
use playsafe_certify::closed_loop::{summarize, RunOptions};
use playsafe_certify::{
    certify, until_covered, write_certificate, CertifyOptions, Controller, ControllerError,
    NewData, Report, Suggestion,
};
use playsafe_dataset::Replace;
use playsafe_lmi::AlphaSearch;
use playsafe_plants::Scenario;

use crate::dataset_cmd::expand;
use crate::display::{fixed, safe};
use crate::Failure;

/// Arguments of `playsafe certify`.
#[derive(clap::Args)]
pub struct CertifyArgs {
    /// Scenario name or path to a scenario.toml.
    #[arg(long)]
    scenario: String,
    /// Dataset files or folders (default: every .mcap under datasets/<scenario>/).
    files: Vec<PathBuf>,
    /// Fix the decay rate α ≥ 0 instead of searching it (`--alpha 0`: the paper's
    /// non-increasing tubes).
    #[arg(long, allow_negative_numbers = true)]
    alpha: Option<f64>,
    /// Where to write the certificate (default certificates/<scenario>.cert.json).
    #[arg(long)]
    out: Option<PathBuf>,
    /// While Init is not covered, plan a new trajectory from the suggested initial state
    /// and add it, up to --budget new trajectories.
    #[arg(long)]
    until_covered: bool,
    /// Most new trajectories --until-covered may plan (default 20), or blends --blend may
    /// form, the invalid ones included (default 100); at most 1,000.
    #[arg(long, allow_negative_numbers = true)]
    budget: Option<usize>,
    /// While Init is not covered, fill the gaps with blends (convex combinations) of
    /// neighbouring valid trajectories, each validated like any episode on the nonlinear
    /// plant (DESIGN.md §2.3); the valid ones are written to --blend-out and certified with
    /// the data.
    #[arg(long, conflicts_with_all = ["until_covered", "shard", "max_disturbance"])]
    blend: bool,
    /// Dataset the blends of --blend are written to (default
    /// datasets/<scenario>/external/blends.mcap).
    #[arg(long, requires = "blend")]
    blend_out: Option<PathBuf>,
    /// Dataset the new trajectories of --until-covered are written to
    /// (default datasets/<scenario>/planner/suggested.mcap).
    #[arg(long)]
    suggested_out: Option<PathBuf>,
    /// Let --until-covered replace an existing --suggested-out dataset, or --blend an
    /// existing --blend-out (it is rewritten with only this run's new trajectories; without
    /// --force an existing one is refused).
    #[arg(long)]
    force: bool,
    /// Certify only shard I of N: the episodes whose index over all files (in order) is
    /// I mod N, written as a partial certificate to --out (default
    /// certificates/<scenario>.shard-I-of-N.partial.json); `playsafe merge` combines the N
    /// partials and redoes the cover proof.
    #[arg(long, value_name = "I/N", conflicts_with = "until_covered")]
    shard: Option<playsafe_certify::Shard>,
    /// Certify the sampled-data loop (DESIGN.md §4.2) against a disturbance `‖d(t)‖ ≤ D` on
    /// the plant input, in its units (a force on the rigid object, an acceleration on the
    /// point mass): the state sampled every h, the plant input computed there and held.
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    disturbance: Option<f64>,
    /// The state-error bound E of a sampled-data certificate: `‖q̂ − q‖ ≤ E` (and
    /// `|θ̂ − θ| ≤ E` for the rigid object) at every sample (default 0).
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    state_error: Option<f64>,
    /// Find the largest disturbance D (bisection, to 1 %) for which Init is still fully
    /// covered by a sampled-data certificate from the given data, print it and write that
    /// certificate (not with --until-covered: the search does not plan new data at each D).
    #[arg(long, conflicts_with_all = ["disturbance", "shard", "until_covered"])]
    max_disturbance: bool,
    /// Refuse (exit 2) a dataset whose embedded scenario differs from the scenario file;
    /// without it such a dataset is certified against the scenario file, with a warning.
    #[arg(long)]
    strict: bool,
}

/// Warns about the datasets among `files` whose embedded scenario differs from `s`'s file,
/// or refuses them (exit 2) when `strict` (issue 18; the rule is `playsafe_certify::embedded`'s:
/// the scenario as a certificate embeds it, not the text). Certification always uses the
/// scenario file.
pub fn embedded_scenarios(s: &Scenario, files: &[PathBuf], strict: bool) -> Result<(), Failure> {
    let differs = playsafe_certify::embedded::embedded_differences(s, files);
    if differs.is_empty() {
        return Ok(());
    }
    let against = s.file.as_ref().map_or_else(
        || format!("the scenario {}", s.name),
        |f| f.display().to_string(),
    );
    let lines: Vec<String> = differs
        .iter()
        .map(|d| {
            crate::display::safe(&format!(
                "{}: recorded with another scenario than {against}: {}",
                d.file.display(),
                d.difference
            ))
            .into_owned()
        })
        .collect();
    if strict {
        return Err(Failure::Input(anyhow!(
            "{}\n{} dataset(s) recorded with another scenario refused (--strict; without it they are certified against {against})",
            lines.join("\n"),
            lines.len()
        )));
    }
    for l in &lines {
        eprintln!("playsafe: warning: {l}; certified against {against} (--strict refuses)");
    }
    Ok(())
}

/// Refuses `target` as an output under `replace` (`playsafe_output::check_target`), exit 2.
pub fn check_target(target: &Path, replace: Replace) -> Result<(), Failure> {
    playsafe_output::check_target(target, replace)
        .map(drop)
        .map_err(|e| Failure::Input(e.into()))
}

/// The default certification options with the dataset reader's limits of the environment
/// ([`crate::limits::read_limits`]).
pub fn base_options() -> Result<CertifyOptions, Failure> {
    Ok(CertifyOptions {
        read_limits: crate::limits::read_limits()?,
        ..CertifyOptions::default()
    })
}

/// The certification options of `--alpha`.
pub fn options(alpha: Option<f64>) -> Result<CertifyOptions, Failure> {
    let mut o = base_options()?;
    if let Some(a) = alpha {
        if !(a >= 0.0 && a.is_finite()) {
            return Err(Failure::Input(anyhow!(
                "--alpha {}: must be a finite number ≥ 0",
                crate::display::num(a)
            )));
        }
        o.alpha = AlphaSearch {
            fixed: Some(a),
            ..AlphaSearch::default()
        };
    }
    Ok(o)
}

fn default_files(scenario: &Scenario, datasets: &Path) -> Vec<PathBuf> {
    vec![datasets.join(&scenario.name)]
}

fn summary(s: &Scenario, r: &Report) -> String {
    let alphas: Vec<f64> = r.certificate.trajectories.iter().map(|t| t.alpha).collect();
    let (lo, hi) = alphas
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let alpha = if alphas.is_empty() {
        "-".into()
    } else if lo == hi {
        fixed(lo, 3)
    } else {
        format!("{}–{}", fixed(lo, 3), fixed(hi, 3))
    };
    format!(
        "{:<21} {:>7} {:>6} {:>5} {:>9.2}% {:>11} {:>11} {:>8.2}",
        s.name,
        r.offered,
        r.valid,
        r.certificate.trajectories.len(),
        100.0 * r.proof.covered_fraction(),
        fixed(r.best_radius, 4),
        alpha,
        r.seconds
    )
}

/// The line that says how many empty episodes (no step, `playsafe_dataset::Episode::is_empty`)
/// a run read and did not count, `None` when there were none: `offered` and `valid` count the
/// other episodes only.
pub fn empty_note(offered: usize, empty: usize) -> Option<String> {
    (empty > 0).then(|| {
        format!(
            "{} episodes read ({empty} empty, no step: not counted; {offered} offered)",
            offered + empty
        )
    })
}

const HEADER: &str =
    "scenario              offered  valid  used   covered  best radius     α used  time (s)";
const DEMO_HEADER: &str =
    "scenario              offered  valid  used   covered  best radius     α used  time (s)  checker   (s)   viol. min clear min input  D certified";

/// Closed-loop runs per scenario in `playsafe demo` (`playsafe validate` defaults to 10,000).
pub const DEMO_VALIDATION_SAMPLES: usize = 2_000;

/// `playsafe certify`.
pub fn run(args: CertifyArgs, datasets: &Path) -> Result<(), Failure> {
    let s = Scenario::resolve(&args.scenario, datasets)?;
    let state_error = args.state_error;
    let disturbance = args.disturbance.or((args.max_disturbance).then_some(0.0));
    let mut opts = crate::sampled_cmd::sampled_options(args.alpha, disturbance, state_error)?;
    if args.force && !(args.until_covered || args.blend) {
        return Err(Failure::Input(anyhow!(
            "--force replaces the dataset of --until-covered or --blend; give one of them"
        )));
    }
    let budget = args.budget.unwrap_or(if args.blend { 100 } else { 20 });
    if budget > crate::limits::MAX_BUDGET {
        return Err(crate::limits::over(
            "--budget",
            budget,
            &format!(
                "more than the limit of {} new trajectories of one --until-covered or --blend",
                crate::limits::MAX_BUDGET
            ),
            "run it again (with another --suggested-out or --blend-out) for more",
        ));
    }
    // The certificate names its datasets relative to the dataset root (DESIGN.md §4.1).
    let root = crate::data_root(datasets);
    opts.data_root = Some(root.clone());
    let mut files = expand(&if args.files.is_empty() {
        default_files(&s, datasets)
    } else {
        args.files.clone()
    })?;
    if let Some(extra) = &args.suggested_out {
        files.retain(|f| f != extra);
    }
    let blends = args
        .blend_out
        .clone()
        .unwrap_or_else(|| datasets.join(&s.name).join("external").join("blends.mcap"));
    if args.blend {
        // This run's blends replace the file's: its old blends are not data for new ones.
        files.retain(|f| f != &blends);
    }
    embedded_scenarios(&s, &files, args.strict)?;
    if let Some(shard) = args.shard {
        return crate::scale_cmd::partial(&s, &files, &opts, shard, args.out);
    }
    let out = args.out.clone().unwrap_or_else(|| {
        let kind = if opts.sampled.is_some() {
            ".sampled"
        } else {
            ""
        };
        PathBuf::from("certificates").join(format!("{}{kind}.cert.json", s.name))
    });
    // Refuse a link, FIFO, device or folder as the certificate (or --suggested-out) before
    // any work; an existing suggested dataset needs --force.
    check_target(&out, Replace::Regular)?;
    let suggested = args.suggested_out.clone().unwrap_or_else(|| {
        datasets
            .join(&s.name)
            .join("planner")
            .join("suggested.mcap")
    });
    let suggested_replace = Replace::when(args.force);
    for (on, flag, path) in [
        (args.until_covered, "--suggested-out", &suggested),
        (args.blend, "--blend-out", &blends),
    ] {
        if !on {
            continue;
        }
        check_target(path, suggested_replace)?;
        // The new trajectories are certified too, so the certificate must name their file.
        if !crate::inside(path, &root) {
            return Err(Failure::Input(anyhow!(
                "{flag} {}: outside the dataset root {}, so the certificate could not name it (DESIGN.md §4.1); write it inside the root",
                crate::display::path(path),
                crate::display::path(&root)
            )));
        }
    }
    if args.blend {
        let report = blend_run(&s, &mut files, &opts, budget, &blends, suggested_replace)?;
        write_certificate(&report.certificate, &out).map_err(|e| Failure::Input(e.into()))?;
        print_report(&s, &report);
        println!("wrote {}", out.display());
        return finish(&report);
    }
    let started = std::time::Instant::now();
    let mut report = if args.max_disturbance {
        let (d, report) =
            crate::sampled_cmd::max_disturbance(&s, &files, &mut opts, true, &mut Vec::new())?;
        println!("largest certified disturbance: D = {d} (to 1 %)");
        report
    } else {
        crate::scale_cmd::certify(&s, &files, &opts)?
    };
    // Every episode read, the empty ones too, went through the survey.
    let throughput = crate::scale_cmd::throughput(
        report.offered + report.empty,
        started.elapsed().as_secs_f64(),
    );
    if args.until_covered {
        let planned = until_covered(
            &s,
            &mut report,
            &mut files,
            &opts,
            NewData {
                budget,
                out: &suggested,
                replace: suggested_replace,
            },
            &mut |event| match event {
                Suggestion::Planned {
                    offset,
                    trajectories,
                } => println!(
                    "  planned from the suggested offset {offset:?} ({trajectories} valid new trajectories)"
                ),
                Suggestion::Infeasible { offset, error } => {
                    println!(
                        "  the suggested offset {offset:?} is infeasible: {}",
                        safe(&error.to_string())
                    )
                }
            },
        )
        .map_err(|e| Failure::Input(e.into()))?;
        println!("--until-covered planned {planned} new trajectory(ies)");
    }
    write_certificate(&report.certificate, &out).map_err(|e| Failure::Input(e.into()))?;
    print_report(&s, &report);
    if !args.max_disturbance {
        println!("{throughput}");
    }
    println!("wrote {}", out.display());
    finish(&report)
}

/// `playsafe certify --blend`: certification, blends while the cover is incomplete (with
/// progress), the valid blends written to `out`, certification again.
fn blend_run(
    s: &Scenario,
    files: &mut Vec<PathBuf>,
    opts: &CertifyOptions,
    budget: usize,
    out: &Path,
    replace: Replace,
) -> Result<Report, Failure> {
    let options = BlendOptions {
        budget,
        ..BlendOptions::default()
    };
    let bar = indicatif::ProgressBar::new_spinner().with_style(
        indicatif::ProgressStyle::with_template("{spinner} blending: {msg}, {elapsed} elapsed")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let (mut valid, mut formed) = (0usize, 0usize);
    let blended = certify_blended(
        s,
        files,
        opts,
        &options,
        BlendData { out, replace },
        &mut |event| match event {
            BlendEvent::Round {
                round,
                covered,
                formed,
            } => bar.suspend(|| {
                println!(
                    "  round {round}: {:.3}% of Init covered, {formed} blend(s) formed",
                    100.0 * covered
                )
            }),
            BlendEvent::Formed(b) => {
                formed += 1;
                valid += usize::from(b.tube.is_ok());
                bar.set_message(format!("{valid} valid of {formed} blends"));
            }
        },
    )
    .map_err(|e| Failure::Input(e.into()))?;
    bar.finish_and_clear();
    match &blended.filled {
        None => println!("--blend: Init is covered by the data; no blend formed"),
        Some(f) => {
            let tried = f.blends.len();
            println!(
                "--blend: {} valid of {tried} blend(s) in {} round(s); wrote {} to {}",
                blended.written,
                f.rounds,
                blended.written,
                out.display()
            );
            let mut reasons: Vec<(String, usize)> = Vec::new();
            for b in f.blends.iter().filter_map(|b| b.tube.as_ref().err()) {
                let r = reason_kind(b);
                match reasons.iter_mut().find(|(k, _)| *k == r) {
                    Some(x) => x.1 += 1,
                    None => reasons.push((r, 1)),
                }
            }
            for (r, n) in reasons {
                println!("  {n} blend(s) not valid: {}", safe(&r));
            }
        }
    }
    Ok(blended.report)
}

/// A rejection reason without its numbers (`enters unsafe[0] at t = 1.2 s` → `enters
/// unsafe[0] at t = … s`), to count blends by why they failed.
fn reason_kind(reason: &str) -> String {
    let mut out = String::new();
    let mut in_number = false;
    for c in reason.chars() {
        let numeric = c.is_ascii_digit() || (in_number && (c == '.' || c == 'e' || c == '-'));
        if numeric {
            if !in_number {
                out.push('…');
            }
            in_number = true;
        } else {
            in_number = false;
            out.push(c);
        }
    }
    out
}

/// Prints the summary table row and the first rejections of a certification run.
pub fn print_report(s: &Scenario, r: &Report) {
    println!("{HEADER}");
    println!("{}", summary(s, r));
    if let Some(note) = empty_note(r.offered, r.empty) {
        println!("  {note}");
    }
    for rej in r.rejected.iter().take(20) {
        println!(
            "  not certified: {}: {}",
            safe(&rej.episode),
            safe(&rej.reason)
        );
    }
    if r.rejected.len() > 20 {
        println!("  … and {} more not certified", r.rejected.len() - 20);
    }
}

/// Exit status of a certification run: a reported failure when Init is not fully covered.
pub fn finish(r: &Report) -> Result<(), Failure> {
    if r.proof.complete() {
        return Ok(());
    }
    // In p ≥ 3 dimensions the suggestion is a start in the largest unproved cell.
    let hint = match (&r.suggestion, &r.proof) {
        (Some(d), playsafe_certify::Cover::Boxes(_)) => {
            format!(
                "; the next trajectory should start at offset {d:?}, in the largest uncovered cell"
            )
        }
        (Some(d), _) => format!("; the next trajectory should start at offset {d:?}"),
        _ => String::new(),
    };
    Err(Failure::Reported(anyhow!(
        "Init is not fully covered: {:.3}% uncovered{hint}",
        100.0 * (1.0 - r.proof.covered_fraction())
    )))
}

/// `playsafe demo`: certify every scenario of the datasets folder (its sub-folders with a
/// `scenario.toml`, by name) from its shipped datasets.
pub fn demo(datasets: &Path, out_dir: &Path, reports: &Path) -> Result<(), Failure> {
    // The I/O error is in the message already (`{e:#}` would repeat it).
    let names = Scenario::discover(datasets).map_err(|e| Failure::Input(anyhow!("{e}")))?;
    if names.is_empty() {
        return Err(Failure::Input(anyhow!(
            "{}: no scenarios (no sub-folder holds a scenario.toml)",
            datasets.display()
        )));
    }
    println!("{DEMO_HEADER}");
    let root = crate::data_root(datasets);
    let mut incomplete = Vec::new();
    let mut written = Vec::new();
    for name in &names {
        let s = Scenario::resolve(name, datasets)?;
        let files = expand(&default_files(&s, datasets))?;
        embedded_scenarios(&s, &files, false)?;
        let opts = CertifyOptions {
            data_root: Some(root.clone()),
            ..CertifyOptions::default()
        };
        let report = certify(&s, &files, &opts).map_err(|e| Failure::Input(e.into()))?;
        let out = out_dir.join(format!("{name}.cert.json"));
        write_certificate(&report.certificate, &out).map_err(|e| Failure::Input(e.into()))?;
        // Re-check what was written with the independent exact checker.
        let started = std::time::Instant::now();
        let verdict =
            playsafe_check::check_file(&out, &check_options(Some(root.clone()), None, datasets));
        let secs = started.elapsed().as_secs_f64();
        // Valid and bound to the scenario file and the recorded episodes it cites.
        let bound = crate::report_cmd::bound(&verdict);
        let shown = match &verdict {
            playsafe_check::Verdict::Valid(_) if bound => "valid".to_string(),
            playsafe_check::Verdict::Valid(b) => format!("NOT BOUND: {b}"),
            playsafe_check::Verdict::Invalid(w) => format!("INVALID: {w}"),
            playsafe_check::Verdict::Unreadable(w) => format!("UNREADABLE: {w}"),
        };
        // Fly the certified controller on the nonlinear plant (issue 7).
        let validation = (bound && report.proof.complete()).then(|| {
            let (_, runs) = crate::validate_cmd::fly(
                &report.certificate,
                &s,
                DEMO_VALIDATION_SAMPLES,
                0,
                &RunOptions::default(),
                false,
            );
            summarize(&runs)
        });
        let flown = match &validation {
            Some(v) => format!(
                "{:>6} {:>9.4} {:>9.4}",
                v.violations, v.min_clearance, v.min_input_margin
            ),
            None => format!("{:>6} {:>9} {:>9}", "-", "-", "-"),
        };
        let robust = crate::sampled_cmd::demo_sampled(&s, &files, out_dir, datasets);
        println!(
            "{}  {} {secs:.2}  {flown}  {}",
            summary(&s, &report),
            safe(&shown),
            safe(&robust.column)
        );
        if let Some(note) = empty_note(report.offered, report.empty) {
            println!("  {note}");
        }
        if let Some(gone) = &robust.removed {
            println!(
                "  removed {}: no sampled-data certificate covers Init from these data",
                gone.display()
            );
        }
        if let Some(w) = &robust.problem {
            incomplete.push(format!("{name} (sampled-data certificate: {w})"));
        }
        // The report: one coverage curve per source folder of the scenario (each folder once,
        // sorted: the walk of `playsafe_plants::walk`).
        let sources: Vec<PathBuf> = playsafe_plants::walk::subfolders(&datasets.join(name))
            .unwrap_or_default()
            .into_iter()
            .filter(|p| {
                !expand(std::slice::from_ref(p))
                    .unwrap_or_default()
                    .is_empty()
            })
            .collect();
        let page = crate::report_cmd::build(
            &out,
            &report.certificate,
            &s,
            &sources,
            validation.as_ref(),
            robust.curve.as_ref(),
            &reports.join(name),
            (&verdict, secs),
        )?;
        written.push(page);
        if let Some(v) = validation.filter(|v| v.violations > 0) {
            incomplete.push(format!(
                "{name} ({} of {} closed-loop runs violate the scenario)",
                v.violations, v.runs
            ));
        }
        if !bound {
            incomplete.push(format!("{name} (checker: {shown})"));
        } else if !report.proof.complete() {
            incomplete.push(format!(
                "{name} ({:.2}% covered)",
                100.0 * report.proof.covered_fraction()
            ));
        }
    }
    println!("certificates written to {}", out_dir.display());
    for r in &written {
        println!("report: {}", r.display());
    }
    if !incomplete.is_empty() {
        return Err(Failure::Reported(anyhow!(
            "not certified and validated: {}",
            incomplete.join(", ")
        )));
    }
    Ok(())
}

/// Arguments of `playsafe check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Certificate files.
    #[arg(required = true, value_name = "CERT")]
    certs: Vec<PathBuf>,
    /// The dataset root: the certificate's `source.file` names are resolved inside it
    /// (default: the folder holding the datasets folder — the current folder for
    /// ./datasets) and every cited episode is compared with its recording.
    /// Its `datasets/` folder, if it has one, also holds the scenario files (unless the global
    /// --datasets names their folder).
    #[arg(long, value_name = "DIR", conflicts_with = "no_data")]
    data_root: Option<PathBuf>,
    /// Do not read the cited datasets: the verdict then says "provenance NOT CHECKED".
    #[arg(long)]
    no_data: bool,
    /// Compare the embedded scenario with this scenario file (default:
    /// `<datasets folder>/<name>/scenario.toml`).
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Exit 1 unless every certificate is valid AND bound to its scenario file and its data.
    #[arg(long)]
    strict: bool,
}

/// The checker's options as the CLI resolves them: data under `root` (None: not read), the
/// scenario file given or `<scenarios>/<name>/scenario.toml`.
pub fn check_options(
    root: Option<PathBuf>,
    scenario: Option<PathBuf>,
    scenarios: &Path,
) -> playsafe_check::CheckOptions {
    playsafe_check::CheckOptions {
        data_root: root,
        scenario: match scenario {
            Some(f) => playsafe_check::ScenarioSource::File(f),
            None => playsafe_check::ScenarioSource::Folder(scenarios.to_path_buf()),
        },
    }
}

/// `playsafe check CERT…`; `scenarios` is the datasets folder, `explicit` whether `--datasets`
/// named it.
pub fn check(args: CheckArgs, scenarios: &Path, explicit: bool) -> Result<(), Failure> {
    // An explicit data root also holds the scenario files the certificate names.
    let scenarios = match &args.data_root {
        Some(root) if !explicit && root.join("datasets").is_dir() => root.join("datasets"),
        _ => scenarios.to_path_buf(),
    };
    // By default the dataset root of the datasets folder (DESIGN.md §4.1), where `certify`
    // named the files from.
    let root = (!args.no_data).then(|| {
        args.data_root
            .clone()
            .unwrap_or_else(|| crate::data_root(&scenarios))
    });
    let opts = check_options(root, args.scenario.clone(), &scenarios);
    let (mut invalid, mut unreadable, mut caveats) = (0, 0, 0);
    for c in &args.certs {
        let v = playsafe_check::check_file(c, &opts);
        println!("{}: {}", crate::display::path(c), safe(&v.to_string()));
        match v {
            playsafe_check::Verdict::Valid(b) if !b.complete() => caveats += 1,
            playsafe_check::Verdict::Valid(_) => {}
            playsafe_check::Verdict::Invalid(_) => invalid += 1,
            playsafe_check::Verdict::Unreadable(_) => unreadable += 1,
        }
    }
    if unreadable > 0 {
        return Err(Failure::Input(anyhow!(
            "{unreadable} certificate(s) unreadable"
        )));
    }
    if invalid > 0 {
        return Err(Failure::Reported(anyhow!(
            "{invalid} certificate(s) invalid"
        )));
    }
    if args.strict && caveats > 0 {
        return Err(Failure::Reported(anyhow!(
            "{caveats} certificate(s) valid but not bound to their scenario file and data (--strict)"
        )));
    }
    Ok(())
}

/// Arguments of `playsafe controller`.
#[derive(clap::Args)]
pub struct ControllerArgs {
    /// The certificate.
    #[arg(long)]
    cert: PathBuf,
    /// The initial plant state x0 (all n coordinates), e.g. `--x0=0.05,0,-0.02,1,0,0`.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    x0: Vec<f64>,
}

/// `playsafe controller`: which trajectory serves x0, and the feedback law.
pub fn controller(args: ControllerArgs, datasets: &Path) -> Result<(), Failure> {
    // The scenario file must still say what the certificate was made for.
    let (cert, s) = crate::validate_cmd::load(&args.cert, datasets)?;
    let x0 = DVector::from_vec(args.x0.clone());
    let c = Controller::from_certificate(&cert, &s, &x0).map_err(|e| match e {
        ControllerError::Uncovered(_) => Failure::Reported(e.into()),
        _ => Failure::Input(e.into()),
    })?;
    let t = &cert.trajectories[c.trajectory()];
    println!("x0 = {:?} (Init offset {:?})", args.x0, c.offset());
    println!(
        "served by trajectory {} ({} episode {} of {}), α = {}, goal step {} (t = {:.2} s)",
        t.id,
        safe(&t.source.kind),
        t.source.episode,
        safe(&t.source.file),
        crate::display::num(t.alpha),
        t.goal_step,
        t.goal_step as f64 * cert.scenario.h
    );
    println!("feedback: ω(t) = ω*_k + K (q(t) − q̄_k(t − k h)),  K =");
    for row in c.gain().row_iter() {
        println!(
            "  [{} ]",
            row.iter()
                .map(|v| format!("{:>12}", fixed(*v, 5)))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    let z0 = c.initial_extension();
    if !z0.is_empty() {
        println!(
            "dynamic feedback: q = Ξ⁻¹(x, z), u = Υ(q, ω), controller state z = (u1, u1') from z(0) = {:?}",
            z0.as_slice()
        );
    }
    let (u0, _) = c
        .dynamic_input(0.0, &x0, &z0)
        .map_err(|e| Failure::Reported(e.into()))?;
    println!("plant input at t = 0: {:?}", u0.as_slice());
    Ok(())
}
