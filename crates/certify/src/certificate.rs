//! Building the certificate (DESIGN.md §4, format `playsafe-cert/1`) from the chosen tubes
//! and their cover proof, and reading and writing certificate files.

use std::path::Path;
use std::time::Instant;

use nalgebra::DMatrix;
use playsafe_coverage::{BoxProof, CoverProof, Ellipse, Verdict};
use playsafe_plants::{InitDomain, Scenario};

use crate::error::CertificateError;
use crate::format::{
    CertCell, CertCoverage, CertEllipse, CertInit, CertScenario, CertTrajectory, Certificate,
    Generator, CERT_FORMAT,
};
use crate::heading::HeadingProof;
use crate::tube::{domain, CertifyOptions, Rejected, Tubed};

/// The cover proof of a certification run (DESIGN.md §2.2).
#[derive(Clone, Debug)]
pub enum Cover {
    /// The cover of a 2-D Init by the trajectories' ellipses.
    Plane(CoverProof),
    /// The cover of an Init over a heading, slab by slab (§2.2 "Heading slabs").
    Heading(HeadingProof),
    /// The cover of a box Init in `p ≥ 3` dimensions by ellipsoids (§2.2 "Covers in p
    /// dimensions").
    Boxes(BoxProof),
}

impl Cover {
    /// Whether every point of Init is proved covered.
    pub fn complete(&self) -> bool {
        match self {
            Cover::Plane(p) => p.complete,
            Cover::Heading(p) => p.complete,
            Cover::Boxes(p) => p.complete,
        }
    }

    /// The covered share of Init (a lower bound; by volume over a heading).
    pub fn covered_fraction(&self) -> f64 {
        match self {
            Cover::Plane(p) => p.covered_fraction,
            Cover::Heading(p) => p.covered_fraction,
            Cover::Boxes(p) => p.covered_fraction,
        }
    }

    /// The 2-D proof, if Init is 2-D.
    pub fn plane(&self) -> Option<&CoverProof> {
        match self {
            Cover::Plane(p) => Some(p),
            Cover::Heading(_) | Cover::Boxes(_) => None,
        }
    }
}

/// The result of [`crate::certify`].
#[derive(Clone, Debug)]
pub struct Report {
    /// The certificate (its coverage may be incomplete).
    pub certificate: Certificate,
    /// The cover proof behind it.
    pub proof: Cover,
    /// Episodes offered: the non-empty episodes read, each valid or rejected.
    pub offered: usize,
    /// Empty episodes read (no step, `playsafe_dataset::Episode::is_empty`): not offered,
    /// neither valid nor rejected, and not in the certificate file, which records only the
    /// candidates of the cover. `offered + empty` episodes were read.
    pub empty: usize,
    /// Episodes that passed validation and got a tube.
    pub valid: usize,
    /// Episodes rejected, with their first reason.
    pub rejected: Vec<Rejected>,
    /// The largest `√τ` (radius of the disk of offsets one tube covers) over all tubes.
    pub best_radius: f64,
    /// Wall time in seconds.
    pub seconds: f64,
    /// The suggested next initial offset when coverage is incomplete.
    /// In `p ≥ 3` dimensions, the point of the largest unproved cell farthest outside every
    /// ellipsoid (`playsafe_coverage::suggest_box`, DESIGN.md §2.2 "Suggestions in p
    /// dimensions"); none for an Init over a heading.
    pub suggestion: Option<Vec<f64>>,
}

/// The counts of a certification run that the certificate and report carry.
pub(crate) struct Tally {
    /// Valid episodes (candidates of the cover).
    pub candidates: usize,
    /// Episodes offered (not the empty ones).
    pub offered: usize,
    /// Empty episodes read and not offered.
    pub empty: usize,
    /// The largest covered radius `√τ r_0`.
    pub best_radius: f64,
    /// The episodes without a tube.
    pub rejected: Vec<Rejected>,
}

/// The certificate and report from the chosen tubes (in pick order) and their cover proof.
pub(crate) fn build(
    scenario: &Scenario,
    chosen: &[&Tubed],
    proof: Cover,
    tally: Tally,
    options: &CertifyOptions,
    started: Instant,
) -> Report {
    let chosen_ellipses: Vec<Ellipse> = chosen.iter().map(|t| t.ellipse.clone()).collect();
    let suggestion = match (domain(scenario), crate::tube::box_domain(scenario), &proof) {
        (Ok(d), _, Cover::Plane(p)) => {
            playsafe_coverage::suggest_next(&d, &chosen_ellipses, p).map(|d| d.to_vec())
        }
        (_, Ok(Some(d)), Cover::Boxes(p)) => {
            let es: Vec<playsafe_coverage::Ellipsoid> =
                chosen.iter().filter_map(|t| t.ellipsoid.clone()).collect();
            playsafe_coverage::suggest_box(&d, &es, p)
        }
        _ => None,
    };
    let certificate = Certificate {
        format: CERT_FORMAT.into(),
        generator: Generator {
            program: "playsafe".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            options: match (&options.sampled, options.alpha.fixed) {
                (Some(s), _) => format!(
                    "sampled-data (DESIGN.md §4.2): D = {}, E = {}; λ and the floor searched",
                    s.disturbance, s.state_error
                ),
                (None, Some(a)) => format!("alpha fixed at {a}"),
                (None, None) => "alpha searched".into(),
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
        sampled: options.sampled.as_ref().map(|s| s.cert(scenario.h)),
    };
    Report {
        certificate,
        proof,
        offered: tally.offered,
        empty: tally.empty,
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
        ellipse: match &t.ellipsoid {
            Some(e) => CertEllipse {
                center: e.center.clone(),
                m: e.m.clone(),
            },
            None => CertEllipse {
                center: t.ellipse.center.to_vec(),
                m: t.ellipse.m.iter().map(|r| r.to_vec()).collect(),
            },
        },
        sampled: t.sampled.clone(),
    }
}

fn cert_coverage(cover: &Cover) -> CertCoverage {
    let proof = match cover {
        Cover::Plane(p) => p,
        Cover::Heading(h) => {
            return CertCoverage {
                covered_fraction: h.covered_fraction,
                complete: h.complete,
                cells: h.cells(),
            }
        }
        Cover::Boxes(b) => {
            return CertCoverage {
                covered_fraction: b.covered_fraction,
                complete: b.complete,
                cells: b
                    .cells
                    .iter()
                    .map(|(cell, v)| cert_cell(&cell.lower, &cell.upper, v))
                    .collect(),
            }
        }
    };
    CertCoverage {
        covered_fraction: proof.covered_fraction,
        complete: proof.complete,
        cells: proof
            .cells
            .iter()
            .map(|(cell, verdict)| cert_cell(&cell.lower, &cell.upper, verdict))
            .collect(),
    }
}

/// A certificate cell of a 2-D or `p`-D proof (trajectory ids are positions in pick order).
fn cert_cell(lower: &[f64], upper: &[f64], verdict: &Verdict) -> CertCell {
    let (v, trajectory) = match verdict {
        Verdict::Covered(i) => ("covered", Some(*i)),
        Verdict::Outside => ("outside", None),
        Verdict::Unproved => ("unproved", None),
    };
    CertCell {
        lower: lower.to_vec(),
        upper: upper.to_vec(),
        verdict: v.into(),
        trajectory,
        rho: None,
    }
}

/// Writes a certificate as pretty JSON (floats in shortest round-trip form) through the safe
/// output path (`playsafe_output`: its folder created if needed, a unique temporary file,
/// `fsync`, rename). An existing regular file is replaced atomically; a link, FIFO, device or
/// folder at `path` is refused and left alone. The error names `path`.
pub fn write_certificate(
    cert: &Certificate,
    path: &Path,
) -> Result<(), playsafe_output::OutputError> {
    write_json(
        path,
        serde_json::to_string_pretty(cert),
        "serialise the certificate",
    )
}

/// Writes serialised JSON and a newline to `path` through the safe output path (its folder
/// created if needed, an existing regular file replaced atomically); a serialisation error is
/// reported as the step `step` on `path`. Shared by certificates and partial certificates.
pub(crate) fn write_json(
    path: &Path,
    json: serde_json::Result<String>,
    step: &'static str,
) -> Result<(), playsafe_output::OutputError> {
    let text = json.map_err(|e| playsafe_output::OutputError::Io {
        path: path.to_path_buf(),
        step,
        source: std::io::Error::other(e),
    })?;
    playsafe_output::create_folder_of(path)?;
    playsafe_output::write_bytes(
        path,
        (text + "\n").as_bytes(),
        playsafe_output::Replace::Regular,
    )
}

/// The largest certificate file [`read_certificate`] reads (the independent checker's limit,
/// `playsafe_check::MAX_BYTES`, too): a regular file of at most 64 MiB.
pub const MAX_CERTIFICATE_BYTES: u64 = 64 << 20;

/// Reads a certificate written by [`write_certificate`] (the synthesis' own reader; the
/// independent checker parses certificates itself): a regular file (a FIFO is refused, not
/// waited on) of at most [`MAX_CERTIFICATE_BYTES`].
pub fn read_certificate(path: &Path) -> Result<Certificate, CertificateError> {
    let text = playsafe_output::read_text_capped(path, MAX_CERTIFICATE_BYTES, "a certificate")
        .map_err(|source| CertificateError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let cert: Certificate =
        serde_json::from_str(&text).map_err(|source| CertificateError::Json {
            path: path.to_path_buf(),
            source,
        })?;
    if cert.format != CERT_FORMAT {
        return Err(CertificateError::Format {
            path: path.to_path_buf(),
            found: cert.format,
            expected: CERT_FORMAT,
        });
    }
    Ok(cert)
}
