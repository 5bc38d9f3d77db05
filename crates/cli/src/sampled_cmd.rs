//! The sampled-data certificate's commands (DESIGN.md §4.2): the options of `--disturbance` /
//! `--state-error`, `playsafe certify --max-disturbance`, and `playsafe demo`'s sampled part.

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use playsafe_certify::sampled::SampledSpec;
use playsafe_certify::{certify, write_certificate, CertifyOptions, Report};
use playsafe_plants::Scenario;
use playsafe_report::DisturbanceCurve;

use crate::certify_cmd::{check_options, options};
use crate::Failure;

/// The certification options of `--alpha`, and of `--disturbance` / `--state-error` (a
/// sampled-data certificate, DESIGN.md §4.2).
pub fn sampled_options(
    alpha: Option<f64>,
    disturbance: Option<f64>,
    state_error: Option<f64>,
) -> Result<CertifyOptions, Failure> {
    let mut o = options(alpha)?;
    if disturbance.is_some() || state_error.is_some() {
        if alpha.is_some() {
            return Err(Failure::Input(anyhow!(
                "--alpha is for continuous-time certificates; a sampled-data certificate \
                 (--disturbance, --state-error) searches its contraction per sample itself"
            )));
        }
        for (name, v) in [
            ("--disturbance", disturbance),
            ("--state-error", state_error),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
                    return Err(Failure::Input(anyhow!(
                        "{name} {}: must be a number in [0, 1e6]",
                        crate::display::num(v)
                    )));
                }
            }
        }
        o.sampled = Some(SampledSpec::new(
            disturbance.unwrap_or(0.0),
            state_error.unwrap_or(0.0),
        ));
    }
    Ok(o)
}

/// Relative precision of `--max-disturbance`.
pub const MAX_DISTURBANCE_TOLERANCE: f64 = 0.01;

/// The largest `D` (to [`MAX_DISTURBANCE_TOLERANCE`]) whose sampled-data certificate covers Init
/// fully (DESIGN.md §4.2), with that certificate's report; `opts.sampled` ends at that `D`.
/// Coverage shrinks as `D` grows, so the bisection brackets the threshold. Every run's
/// `(D, covered fraction, best covered radius)` is appended to `curve`; `verbose` prints them.
pub fn max_disturbance(
    s: &Scenario,
    files: &[PathBuf],
    opts: &mut CertifyOptions,
    verbose: bool,
    curve: &mut Vec<(f64, f64, f64)>,
) -> Result<(f64, Report), Failure> {
    let e = opts.sampled.map(|x| x.state_error).unwrap_or(0.0);
    let mut at = |d: f64, opts: &mut CertifyOptions| -> Result<Report, Failure> {
        opts.sampled = Some(SampledSpec::new(d, e));
        let r = if verbose {
            crate::scale_cmd::certify(s, files, opts)?
        } else {
            certify(s, files, opts).map_err(|e| Failure::Input(e.into()))?
        };
        if verbose {
            println!(
                "  D = {d:<10.5} covered {:>7.3}%  ({} trajectories, best radius {:.4})",
                100.0 * r.proof.covered_fraction(),
                r.certificate.trajectories.len(),
                r.best_radius
            );
        }
        curve.push((d, r.proof.covered_fraction(), r.best_radius));
        Ok(r)
    };
    let base = at(0.0, opts)?;
    if !base.proof.complete() {
        return Err(Failure::Reported(anyhow!(
            "{}: Init is not fully covered by a sampled-data certificate even with D = 0 \
             ({:.3}% covered)",
            s.name,
            100.0 * base.proof.covered_fraction()
        )));
    }
    let (mut lo, mut best) = (0.0, base);
    let mut hi = 0.05;
    // Grow until coverage breaks (at most up to 1e3: beyond, an input bound is meaningless).
    loop {
        let r = at(hi, opts)?;
        if !r.proof.complete() {
            break;
        }
        (lo, best) = (hi, r);
        hi *= 2.0;
        if hi > 1e3 {
            break;
        }
    }
    while hi - lo > MAX_DISTURBANCE_TOLERANCE * lo.max(1e-6) && lo < 1e3 {
        let mid = 0.5 * (lo + hi);
        let r = at(mid, opts)?;
        if r.proof.complete() {
            (lo, best) = (mid, r);
        } else {
            hi = mid;
        }
    }
    opts.sampled = Some(SampledSpec::new(lo, e));
    best.certificate.generator.options = format!(
        "sampled-data; --max-disturbance: D = {lo} is the largest fully covered D to {} %",
        100.0 * MAX_DISTURBANCE_TOLERANCE
    );
    Ok((lo, best))
}

/// What `playsafe demo` did about a scenario's sampled-data certificate (DESIGN.md §4.2).
pub struct DemoSampled {
    /// The table's `D certified` column: the largest `D`, "none" (not even `D = 0` covers
    /// Init), or "refused: …" (the quadrotor).
    pub column: String,
    /// A sampled certificate that was written but not valid (a failure of the demo).
    pub problem: Option<String>,
    /// The search's runs and the certified `D`, for the report's figure 5; `None` when the
    /// sampled certificate was refused or no `D` covers Init.
    pub curve: Option<DisturbanceCurve>,
    /// A `<name>.sampled.cert.json` of an earlier run, removed because no `D` covers Init
    /// from the data now (it would cite data the demo no longer certifies).
    pub removed: Option<PathBuf>,
}

/// `playsafe demo`'s sampled-data part of one scenario: `--max-disturbance`, the certificate
/// written to `<out_dir>/<name>.sampled.cert.json` and re-checked by the independent checker.
pub fn demo_sampled(
    s: &Scenario,
    files: &[PathBuf],
    out_dir: &Path,
    datasets: &Path,
) -> DemoSampled {
    let root = crate::data_root(datasets);
    let mut opts = CertifyOptions {
        sampled: Some(SampledSpec::new(0.0, 0.0)),
        data_root: Some(root.clone()),
        ..CertifyOptions::default()
    };
    if let Err(why) = playsafe_certify::sampled::refuse(s, &SampledSpec::new(0.0, 0.0)) {
        let short = if why.contains("quadrotor") {
            "refused (flat map)"
        } else {
            "refused"
        };
        return DemoSampled {
            column: short.into(),
            problem: None,
            curve: None,
            removed: None,
        };
    }
    let mut curve = Vec::new();
    let out = out_dir.join(format!("{}.sampled.cert.json", s.name));
    let (d, report) = match max_disturbance(s, files, &mut opts, false, &mut curve) {
        Ok(x) => x,
        Err(_) => {
            // Only a regular file of that name, never a link or a folder.
            let stale = std::fs::symlink_metadata(&out).is_ok_and(|m| m.is_file())
                && std::fs::remove_file(&out).is_ok();
            return DemoSampled {
                column: "none".into(),
                problem: None,
                curve: None,
                removed: stale.then_some(out),
            };
        }
    };
    let curve = Some(DisturbanceCurve::from_runs(Some(d), &curve));
    if let Err(e) = write_certificate(&report.certificate, &out) {
        return DemoSampled {
            column: format!("{d:.4}"),
            problem: Some(e.to_string()),
            curve,
            removed: None,
        };
    }
    let verdict = playsafe_check::check_file(&out, &check_options(Some(root), None, datasets));
    let bound = crate::report_cmd::bound(&verdict);
    DemoSampled {
        column: format!(
            "{d:<7.4} ({} traj., {})",
            report.certificate.trajectories.len(),
            if bound { "valid" } else { "NOT VALID" }
        ),
        problem: (!bound).then(|| verdict.to_string()),
        curve,
        removed: None,
    }
}
