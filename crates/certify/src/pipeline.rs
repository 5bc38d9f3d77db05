//! The certification pipeline (DESIGN.md §2, §2.1, §2.2, §4): datasets → validated nominals →
//! one tube per nominal (SDP with the α search) → covered ellipses → greedy cover of Init →
//! a certificate.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::DMatrix;
use playsafe_coverage::{greedy_cover, CoverProof, CoverSettings, Domain, Ellipse, Verdict};
use playsafe_flat::{LinearCore, Zoh};
use playsafe_lmi::{best_tube, AlphaSearch, Tube};
use playsafe_plants::{InitDomain, InputRule, Scenario};

use crate::format::{
    CertCell, CertCoverage, CertEllipse, CertInit, CertScenario, CertSource, CertTrajectory,
    Certificate, Generator, CERT_FORMAT,
};
use crate::quadrotor::{coordinate_gains, largest_r0, InputBand, TubeBounds};
use crate::validate::{offset_map, validate, Candidate};

/// The initial radius written to certificates: the SDP normalises `r_0 = 1`; the certificate
/// claims a relative `10⁻⁶` less, a margin for exact re-checking.
pub const R0: f64 = 1.0 - 1e-6;

/// Options of a certification run.
#[derive(Clone, Debug, Default)]
pub struct CertifyOptions {
    /// The α search (`fixed: Some(0.0)` reproduces the paper's non-increasing tubes).
    pub alpha: AlphaSearch,
    /// The cover proof's settings.
    pub cover: CoverSettings,
}

/// Why certification could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum CertifyError {
    /// A dataset file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The error.
        source: std::io::Error,
    },
    /// A dataset file is malformed.
    #[error(transparent)]
    Dataset(#[from] playsafe_dataset::DatasetError),
    /// A dataset belongs to another scenario.
    #[error("{file}: recorded for scenario `{found}`, not `{expected}`")]
    WrongScenario {
        /// The file.
        file: String,
        /// Its scenario.
        found: String,
        /// The scenario being certified.
        expected: String,
    },
    /// The scenario cannot be certified by this pipeline.
    #[error("{0}")]
    Unsupported(String),
    /// The cover proof failed on its input.
    #[error("coverage: {0}")]
    Coverage(#[from] playsafe_coverage::CoverageError),
    /// A dataset changed between the two passes of [`crate::survey`], or a partial
    /// certificate does not match its datasets.
    #[error("{0}")]
    Changed(String),
    /// Partial certificates that cannot be merged, or a malformed one.
    #[error("{0}")]
    Partial(String),
}

/// A nominal that was offered but not used, with the reason.
#[derive(Clone, Debug)]
pub struct Rejected {
    /// `file#episode`.
    pub episode: String,
    /// The first reason.
    pub reason: String,
}

/// The result of [`certify`].
#[derive(Clone, Debug)]
pub struct Report {
    /// The certificate (its coverage may be incomplete).
    pub certificate: Certificate,
    /// The cover proof behind it.
    pub proof: CoverProof,
    /// Episodes offered.
    pub offered: usize,
    /// Episodes that passed validation and got a tube.
    pub valid: usize,
    /// Episodes rejected, with their first reason.
    pub rejected: Vec<Rejected>,
    /// The largest `√τ` (radius of the disk of offsets one tube covers) over all tubes.
    pub best_radius: f64,
    /// Wall time in seconds.
    pub seconds: f64,
    /// The suggested next initial offset when coverage is incomplete.
    pub suggestion: Option<[f64; 2]>,
}

/// The certification domain `D` of a scenario's Init.
pub fn domain(scenario: &Scenario) -> Result<Domain, CertifyError> {
    if scenario.init.dim() != 2 {
        return Err(CertifyError::Unsupported(format!(
            "Init varies {} coordinates; cover proofs are 2-D",
            scenario.init.dim()
        )));
    }
    Ok(match &scenario.init.domain {
        InitDomain::Box { lower, upper } => Domain::Box {
            lower: [lower[0], lower[1]],
            upper: [upper[0], upper[1]],
        },
        InitDomain::Disk { center, radius } => Domain::Disk {
            center: [center[0], center[1]],
            radius: *radius,
        },
    })
}

/// One validated nominal with its tube.
#[derive(Clone, Debug)]
pub struct Tubed {
    /// The nominal.
    pub candidate: Candidate,
    /// Its tube.
    pub tube: Tube,
    /// The goal step for the tube's α.
    pub goal_step: usize,
    /// The initial radius `r_0` claimed: [`R0`], or less where the quadrotor's input band
    /// binds over the tube ([`crate::quadrotor::largest_r0`]).
    pub r0: f64,
    /// Per-coordinate gains `σ_q` (quadrotor only, else empty).
    pub sigma_q: Vec<f64>,
    /// The covered ellipse of Init offsets, `{d : ‖Π (d − d_i)‖_P ≤ r_0}`.
    pub ellipse: Ellipse,
}

/// Validates one episode and synthesises its tube (DESIGN.md §2, §2.1): what [`tubes`] does for
/// every episode, and what the game does live for each finished one.
pub struct Certifier<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its linear core.
    pub core: LinearCore,
    /// The ZOH flow of one step `h`.
    pub zoh: Zoh,
    /// The offset map `Π`.
    pub pi: DMatrix<f64>,
    /// The α search and cover settings.
    pub options: &'a CertifyOptions,
}

impl<'a> Certifier<'a> {
    /// The certifier of `scenario`; an error if its Init offsets do not map linearly to the core.
    pub fn new(scenario: &'a Scenario, options: &'a CertifyOptions) -> Result<Self, CertifyError> {
        let core = LinearCore::for_plant(&scenario.plant);
        let zoh = Zoh::new(&core, scenario.h);
        let pi = offset_map(scenario).map_err(CertifyError::Unsupported)?;
        Ok(Self {
            scenario,
            core,
            zoh,
            pi,
            options,
        })
    }

    /// The tube of one episode, or the first reason it has none.
    pub fn tube(
        &self,
        episode: &playsafe_dataset::Episode,
        source: CertSource,
    ) -> Result<Tubed, Rejected> {
        let (scenario, core, zoh, pi, options) =
            (self.scenario, &self.core, &self.zoh, &self.pi, self.options);
        let label = format!("{}#{}", source.file, source.episode);
        let reject = |reason: String| Rejected {
            episode: label.clone(),
            reason,
        };
        let cand = validate(scenario, core, zoh, episode, source).map_err(reject)?;
        let (tube, _) = best_tube(
            &core.a,
            &core.b,
            &core.cy,
            pi,
            |a| cand.budgets(a).map(|b| (b.0, b.1)),
            &options.alpha,
        )
        .map_err(|err| reject(format!("no tube: {err}")))?;
        let goal_step = cand
            .budgets(tube.alpha)
            .map(|b| b.2)
            .ok_or_else(|| reject("no goal step supports the tube".into()))?;
        let rule = scenario
            .plant
            .seam()
            .input_rule(&scenario.input)
            .map_err(reject)?;
        let (r0, sigma_q) = match &rule {
            InputRule::FlatBand { quad, .. } => {
                let band = InputBand::of(&scenario.input).map_err(reject)?;
                let sigma_q = coordinate_gains(&tube.p).map_err(reject)?;
                let bounds = TubeBounds {
                    alpha: tube.alpha,
                    sigma_q: &sigma_q,
                    sigma_u: tube.sigma_u,
                    goal_step,
                };
                let r0 = largest_r0(quad, &band, core, &cand.nominal, &bounds, R0)
                    .map_err(|e| reject(format!("input band over the tube: {e}")))?;
                (r0, sigma_q)
            }
            _ => (R0, Vec::new()),
        };
        // The stated ellipse must lie inside the proved one, exactly (DESIGN.md §4.1: the
        // checker requires `S ⪯ m ⪯ (1 + 1e-9) S`, `S = ΠᵀPΠ / r_0²`): the f64 quotient is
        // within a few ulps of `S`, so a relative 1e-12 more is on the safe side.
        let m = pi.transpose() * &tube.p * pi / (r0 * r0) * (1.0 + ELLIPSE_INFLATION);
        let ellipse = Ellipse {
            center: [cand.d[0], cand.d[1]],
            m: [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]],
        };
        Ok(Tubed {
            candidate: cand,
            tube,
            goal_step,
            r0,
            sigma_q,
            ellipse,
        })
    }
}

/// Relative inflation of the stated ellipse matrix `m` over the f64 `ΠᵀPΠ / r_0²`, so that the
/// stated covered set lies exactly inside the proved one despite rounding.
pub const ELLIPSE_INFLATION: f64 = 1e-12;

/// Certifies `scenario` from the dataset `files`: the streamed first pass
/// ([`crate::survey::survey`]) over all episodes, then the cover and the certificate
/// ([`crate::survey::finalize`]).
pub fn certify(
    scenario: &Scenario,
    files: &[PathBuf],
    options: &CertifyOptions,
) -> Result<Report, CertifyError> {
    let started = Instant::now();
    let survey = crate::survey::survey(scenario, files, options, None, &|| {})?;
    crate::survey::finalize(scenario, &survey, options, started)
}

/// The cover of Init by the ellipses of `tubed` (all in memory, as the live game keeps them)
/// and the certificate (DESIGN.md §2.2, §4): the greedy set cover picks the trajectories, in a
/// deterministic order. [`certify`] gives the same certificate from the same episodes.
pub fn assemble(
    scenario: &Scenario,
    tubed: Vec<Tubed>,
    rejected: Vec<Rejected>,
    offered: usize,
    options: &CertifyOptions,
    started: Instant,
) -> Result<Report, CertifyError> {
    let domain = domain(scenario)?;
    let ellipses: Vec<Ellipse> = tubed.iter().map(|t| t.ellipse.clone()).collect();
    let selection = greedy_cover(&domain, &ellipses, &options.cover)?;
    let chosen: Vec<&Tubed> = selection.chosen.iter().map(|&i| &tubed[i]).collect();
    let best_radius = tubed
        .iter()
        .map(|t| t.tube.tau.sqrt() * t.r0)
        .fold(0.0, f64::max);
    let tally = Tally {
        candidates: tubed.len(),
        offered,
        best_radius,
        rejected,
    };
    Ok(build(
        scenario,
        &chosen,
        selection.proof,
        tally,
        options,
        started,
    ))
}

/// The counts of a certification run that the certificate and report carry.
pub(crate) struct Tally {
    /// Valid episodes (candidates of the cover).
    pub candidates: usize,
    /// Episodes offered.
    pub offered: usize,
    /// The largest covered radius `√τ r_0`.
    pub best_radius: f64,
    /// The episodes without a tube.
    pub rejected: Vec<Rejected>,
}

/// The certificate and report from the chosen tubes (in pick order) and their cover proof.
pub(crate) fn build(
    scenario: &Scenario,
    chosen: &[&Tubed],
    proof: CoverProof,
    tally: Tally,
    options: &CertifyOptions,
    started: Instant,
) -> Report {
    let chosen_ellipses: Vec<Ellipse> = chosen.iter().map(|t| t.ellipse.clone()).collect();
    let suggestion = domain(scenario)
        .ok()
        .and_then(|d| playsafe_coverage::suggest_next(&d, &chosen_ellipses, &proof));
    let certificate = Certificate {
        format: CERT_FORMAT.into(),
        generator: Generator {
            program: "playsafe".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            options: match options.alpha.fixed {
                Some(a) => format!("alpha fixed at {a}"),
                None => "alpha searched".into(),
            },
        },
        scenario: cert_scenario(scenario),
        trajectories: chosen
            .iter()
            .enumerate()
            .map(|(id, t)| cert_trajectory(id, t))
            .collect(),
        candidates_considered: tally.candidates,
        coverage: cert_coverage(&proof),
    };
    Report {
        certificate,
        proof,
        offered: tally.offered,
        valid: tally.candidates,
        rejected: tally.rejected,
        best_radius: tally.best_radius,
        seconds: started.elapsed().as_secs_f64(),
        suggestion,
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn json<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// The scenario part of a certificate.
pub fn cert_scenario(s: &Scenario) -> CertScenario {
    let domain = match &s.init.domain {
        InitDomain::Box { lower, upper } => {
            serde_json::json!({"shape": "box", "lower": lower, "upper": upper})
        }
        InitDomain::Disk { center, radius } => {
            serde_json::json!({"shape": "disk", "center": center, "radius": radius})
        }
    };
    let input = match &s.input {
        playsafe_plants::InputBound::Norm { max } => {
            serde_json::json!({"kind": "norm", "max": max})
        }
        playsafe_plants::InputBound::Box { lower, upper } => {
            serde_json::json!({"kind": "box", "lower": lower, "upper": upper})
        }
    };
    CertScenario {
        name: s.name.clone(),
        plant: json(&s.plant),
        h: s.h,
        t_max: s.t_max,
        init: CertInit {
            vary: s.init.vary.clone(),
            domain,
            base_state: s.init.base_state.as_slice().to_vec(),
            extension: s.init.extension.as_slice().to_vec(),
        },
        goal: json(&s.goal),
        unsafe_sets: s.unsafe_sets.iter().map(json).collect(),
        input,
    }
}

fn cert_trajectory(id: usize, t: &Tubed) -> CertTrajectory {
    let k_g = t.goal_step;
    let nominal = &t.candidate.nominal;
    CertTrajectory {
        id,
        source: t.candidate.source.clone(),
        init_offset: t.candidate.d.clone(),
        q: nominal.q[..=k_g]
            .iter()
            .map(|q| q.as_slice().to_vec())
            .collect(),
        omega: nominal.omega[..k_g]
            .iter()
            .map(|w| w.as_slice().to_vec())
            .collect(),
        goal_step: k_g,
        k: rows(&t.tube.k),
        p: rows(&t.tube.p),
        alpha: t.tube.alpha,
        r0: t.r0,
        sigma_y: t.tube.sigma_y,
        sigma_u: t.tube.sigma_u,
        sigma_q: t.sigma_q.clone(),
        ellipse: CertEllipse {
            center: t.ellipse.center.to_vec(),
            m: t.ellipse.m.iter().map(|r| r.to_vec()).collect(),
        },
    }
}

fn cert_coverage(proof: &CoverProof) -> CertCoverage {
    CertCoverage {
        covered_fraction: proof.covered_fraction,
        complete: proof.complete,
        cells: proof
            .cells
            .iter()
            .map(|(cell, verdict)| {
                let (v, trajectory) = match verdict {
                    Verdict::Covered(i) => ("covered", Some(*i)),
                    Verdict::Outside => ("outside", None),
                    Verdict::Unproved => ("unproved", None),
                };
                CertCell {
                    lower: cell.lower,
                    upper: cell.upper,
                    verdict: v.into(),
                    trajectory,
                }
            })
            .collect(),
    }
}

/// Writes a certificate as pretty JSON (floats in shortest round-trip form).
pub fn write_certificate(cert: &Certificate, path: &Path) -> std::io::Result<()> {
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let text = serde_json::to_string_pretty(cert).map_err(std::io::Error::other)?;
    // Write to a temporary file and rename, so a crash never leaves half a certificate.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n")?;
    std::fs::rename(&tmp, path)
}

/// Reads a certificate written by [`write_certificate`].
pub fn read_certificate(path: &Path) -> Result<Certificate, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let cert: Certificate =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if cert.format != CERT_FORMAT {
        return Err(format!(
            "{}: format `{}`, expected `{CERT_FORMAT}`",
            path.display(),
            cert.format
        ));
    }
    Ok(cert)
}
