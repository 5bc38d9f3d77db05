//! `playsafe compare`: how well trajectories from different sources cover Init (issue 9).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use playsafe_certify::blend::BlendOptions;
use playsafe_certify::compare::{compare_source_with, SourceStats};
use playsafe_certify::CertifyOptions;
use playsafe_plants::Scenario;

use crate::dataset_cmd::expand;
use crate::display::fixed;
use crate::Failure;

/// Arguments of `playsafe compare`.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// The scenario.
    #[arg(long)]
    scenario: String,
    /// One dataset file or folder per source (e.g. datasets/S/planner datasets/S/operator-model).
    #[arg(required = true, value_name = "DATASET")]
    sources: Vec<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Also measure the plays each source needs with blending (DESIGN.md §2.3): for prefixes
    /// of its plays in greedy order, the cover by them and the valid blends formed from them.
    #[arg(long)]
    blend: bool,
}

/// Compares each source of `paths` on `scenario`.
pub fn stats(
    s: &Scenario,
    paths: &[PathBuf],
    options: &CertifyOptions,
    blend: Option<&BlendOptions>,
) -> Result<Vec<SourceStats>, Failure> {
    paths
        .iter()
        .map(|p| {
            let files = expand(std::slice::from_ref(p))?;
            if files.is_empty() {
                return Err(Failure::Input(anyhow!(
                    "{}: no .mcap dataset files",
                    p.display()
                )));
            }
            compare_source_with(s, &files, options, blend).map_err(|e| Failure::Input(e.into()))
        })
        .collect()
}

fn curve_text(curve: &[f64]) -> String {
    let shown: Vec<String> = curve
        .iter()
        .take(6)
        .map(|f| format!("{:.0}%", 100.0 * f))
        .collect();
    let more = if curve.len() > 6 { ", …" } else { "" };
    if shown.is_empty() {
        "-".into()
    } else {
        format!("{}{more}", shown.join(", "))
    }
}

/// Plays needed with blending: `-` when not measured, `> N` when even all `N` plays fall short.
fn blended_text(st: &SourceStats) -> String {
    match &st.blended {
        None => "-".into(),
        Some(b) => match b.needed {
            Some(n) => n.to_string(),
            None => format!("> {}", b.points.last().map_or(0, |p| p.plays)),
        },
    }
}

/// The comparison as a plain-text table. *episodes* are the episodes offered, *empty* the
/// empty episodes (no step) skipped, not among them; *valid* is the valid fraction of the
/// episodes offered.
pub fn table(s: &Scenario, stats: &[SourceStats]) -> String {
    let mut out = format!(
        "{}: {} source(s)\n{:<44} {:>8} {:>6} {:>6} {:>24} {:>8} {:>7} {:>9}  {:<28} {:>7}\n",
        s.name,
        stats.len(),
        "source",
        "episodes",
        "empty",
        "valid",
        "radius median [min–max]",
        "α med.",
        "needed",
        "w/ blends",
        "coverage after 1, 2, … tubes",
        "time"
    );
    for st in stats {
        let q = |v: &[f64], p: f64| SourceStats::quantile(v, p);
        let radius = match (q(&st.radii, 0.5), st.radii.first(), st.radii.last()) {
            (Some(m), Some(lo), Some(hi)) => {
                format!("{} [{}–{}]", fixed(m, 4), fixed(*lo, 3), fixed(*hi, 3))
            }
            _ => "-".into(),
        };
        let alpha = q(&st.alphas, 0.5).map_or("-".into(), |a| fixed(a, 3));
        let label: String = crate::display::safe(&st.label).chars().take(44).collect();
        out += &format!(
            "{:<44} {:>8} {:>6} {:>5.0}% {:>24} {:>8} {:>7} {:>9}  {:<28} {:>6.1}s\n",
            label,
            st.episodes,
            st.empty,
            100.0 * st.valid_fraction(),
            radius,
            alpha,
            st.needed.map_or("-".into(), |n| n.to_string()),
            blended_text(st),
            curve_text(&st.curve),
            st.seconds
        );
    }
    let empty: usize = stats.iter().map(|st| st.empty).sum();
    if empty > 0 {
        out += &format!(
            "{empty} empty episode(s) (no step) skipped: not among the episodes, not in the valid fraction\n"
        );
    }
    out
}

/// Runs `playsafe compare`.
pub fn run(args: CompareArgs, datasets: &Path) -> Result<(), Failure> {
    let s = Scenario::resolve(&args.scenario, datasets)?;
    // A source recorded with another scenario is compared on the scenario file, and said so.
    crate::certify_cmd::embedded_scenarios(&s, &expand(&args.sources)?, false)?;
    let blend = args.blend.then(BlendOptions::default);
    let stats = stats(
        &s,
        &args.sources,
        &crate::certify_cmd::base_options()?,
        blend.as_ref(),
    )?;
    if args.json {
        let v = serde_json::json!({"scenario": s.name, "sources": stats});
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| anyhow!("{e}"))?
        );
    } else {
        print!("{}", table(&s, &stats));
    }
    Ok(())
}

/// Arguments of `playsafe shares`.
#[derive(clap::Args)]
pub struct SharesArgs {
    /// The certificate.
    #[arg(long)]
    cert: PathBuf,
    /// Print JSON instead of the table.
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// Print CSV instead of the table.
    #[arg(long)]
    csv: bool,
}

/// Runs `playsafe shares`: who covered Init, per source and per player.
pub fn shares(args: SharesArgs) -> Result<(), Failure> {
    let cert =
        playsafe_certify::read_certificate(&args.cert).map_err(|e| Failure::Input(e.into()))?;
    let shares = playsafe_certify::shares::shares(&cert);
    if args.json {
        let v = serde_json::json!({
            "certificate": args.cert.display().to_string(),
            "scenario": cert.scenario.name,
            "complete": cert.coverage.complete,
            "covered_fraction": cert.coverage.covered_fraction,
            "sources": shares,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| anyhow!("{e}"))?
        );
    } else if args.csv {
        print!("{}", playsafe_certify::shares::csv(&shares));
    } else {
        println!(
            "{}: {} trajectories, {:.2}% of Init covered{}",
            crate::display::path(&args.cert),
            cert.trajectories.len(),
            100.0 * cert.coverage.covered_fraction,
            if cert.coverage.complete {
                ""
            } else {
                " (incomplete)"
            }
        );
        println!(
            "{:<16} {:<32} {:>12} {:>7} {:>8} {:>9}",
            "kind", "name", "trajectories", "cells", "share", "of Init"
        );
        for s in &shares {
            let name: String = crate::display::safe(&s.name).chars().take(32).collect();
            println!(
                "{:<16} {:<32} {:>12} {:>7} {:>7.2}% {:>8.2}%",
                s.kind,
                name,
                s.trajectories,
                s.cells,
                100.0 * s.share,
                100.0 * s.of_init
            );
        }
    }
    Ok(())
}
