//! The certificate format `playsafe-cert/1` (DESIGN.md §4), as written by playsafe.
//!
//! A certificate lists the scenario (plant kind and parameters, sets, bounds), every used
//! trajectory with its source, nominal samples, goal step, gain `K`, metric `P`, decay `α`,
//! initial radius `r_0`, claimed `σ_y`, `σ_u` and covered ellipse, and the coverage proof
//! (cells → trajectory). The JSON Schema is `certificates/schema/playsafe-cert-1.json`.
//! Floats are written in shortest round-trip form and read back bit-exactly (serde_json with
//! `float_roundtrip`), so the checker sees exactly the dyadic rationals the synthesis used.

use serde::{Deserialize, Serialize};

/// The format identifier.
pub const CERT_FORMAT: &str = "playsafe-cert/1";

/// A whole certificate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Certificate {
    /// Always [`CERT_FORMAT`].
    pub format: String,
    /// The program that wrote it.
    pub generator: Generator,
    /// The scenario the certificate is about.
    pub scenario: CertScenario,
    /// The trajectories whose tubes cover Init.
    pub trajectories: Vec<CertTrajectory>,
    /// How many valid candidate trajectories the cover was chosen from.
    pub candidates_considered: usize,
    /// The cover proof of Init (DESIGN.md §2.2).
    pub coverage: CertCoverage,
    /// The sampled-data loop the certificate covers (DESIGN.md §4.2); absent for a
    /// continuous-time certificate (§4). When present, every trajectory has its
    /// [`CertTrajectory::sampled`] constants.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampled: Option<CertSampled>,
}

/// The sampled-data loop of a robust certificate (DESIGN.md §4.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertSampled {
    /// The control period (s); equal to the scenario's `h`.
    pub period: f64,
    /// How the plant input is held between samples: always `"zero-order"`.
    pub hold: String,
    /// `D`: the disturbance bound `‖δ_d(t)‖ ≤ D` on the plant input, in its units.
    pub disturbance: f64,
    /// `E`: the state-error bound `‖q̂ − q‖ ≤ E` (and `|θ̂ − θ| ≤ E` for the rigid object).
    pub state_error: f64,
    /// `J`: the number of grid points in `[0, h)` on which `μ` is checked.
    pub grid: usize,
}

/// The per-trajectory constants of a sampled tube (DESIGN.md §4.2, the table of claims).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertSampledTube {
    /// `a ≥ 0` with `PA + AᵀP ⪯ 2aP`: `‖Φ(s)‖_{P→P} ≤ e^{as}`.
    pub growth: f64,
    /// `‖BK‖_{P→P}`.
    pub bk_pp: f64,
    /// `‖BK‖_{2→P}`.
    pub bk_2p: f64,
    /// `‖B‖_{2→P}`.
    pub b_2p: f64,
    /// `‖K‖₂`.
    pub k_norm: f64,
    /// `λ ≥ ‖Φ(h) + Γ(h)BK‖_{P→P}`: the contraction per sample.
    pub lambda: f64,
    /// `μ ≥ sup_{s ∈ [0, h]} ‖Φ(s) + Γ(s)BK‖_{P→P}`: the growth between samples.
    pub mu: f64,
    /// `β ≥ h e^{ah} ‖BK‖_{2→P}`: the state-error gain.
    pub beta: f64,
    /// `γ ≥ h e^{ah} ‖B‖_{2→P}`: the mismatch gain.
    pub gamma: f64,
    /// The rigid object's bound on `|θ̇|` over the tube (its zero-dynamics enclosure); absent
    /// for plants without zero dynamics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thetadot_max: Option<f64>,
}

/// Who wrote the certificate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generator {
    /// Program name.
    pub program: String,
    /// Program version.
    pub version: String,
    /// Synthesis options that shaped the result (e.g. a fixed α), as free text.
    pub options: String,
}

/// The scenario, as the checker needs it (DESIGN.md §1, §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertScenario {
    /// Scenario name.
    pub name: String,
    /// Plant kind and parameters, e.g. `{"kind": "rigid-object", "a": 0.25, …}`.
    pub plant: serde_json::Value,
    /// Nominal step `h` (s).
    pub h: f64,
    /// Deadline `T_max` (s).
    pub t_max: f64,
    /// The set of initial states.
    pub init: CertInit,
    /// `GoalOutput`: `{"shape": "disk", "center", "radius"}` or `{"shape": "polygon", "vertices"}`.
    pub goal: serde_json::Value,
    /// `UnsafeOutput`, a list of sets of the same form as `goal`.
    #[serde(rename = "unsafe")]
    pub unsafe_sets: Vec<serde_json::Value>,
    /// The input bound: `{"kind": "norm", "max"}` or `{"kind": "box", "lower", "upper"}`.
    pub input: serde_json::Value,
}

/// Init: `x0(d)` = `base_state` with `x[vary[j]] = d_j`, `d ∈ domain`; the controller's
/// extension state starts at `extension`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertInit {
    /// Indices into `x` of the varied coordinates.
    pub vary: Vec<usize>,
    /// `{"shape": "box", "lower", "upper"}` or `{"shape": "disk", "center", "radius"}`.
    pub domain: serde_json::Value,
    /// The full initial state with the fixed coordinates set (varied ones 0).
    pub base_state: Vec<f64>,
    /// Dynamic-extension state at the start (empty for static transforms).
    pub extension: Vec<f64>,
}

/// Where a trajectory came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertSource {
    /// Dataset file, relative to the dataset root (the folder holding the datasets folder,
    /// DESIGN.md §4.1); see [`source_file`].
    pub file: String,
    /// SHA-256 of the file, lowercase hex.
    pub sha256: String,
    /// Episode id in that file.
    pub episode: u64,
    /// Source kind: `human`, `operator-model`, `planner` or `external`.
    pub kind: String,
    /// Player, planner or model name.
    pub name: String,
}

/// One certified trajectory (DESIGN.md §2: the tube around a nominal).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertTrajectory {
    /// Index of this trajectory in the certificate.
    pub id: usize,
    /// Its dataset episode.
    pub source: CertSource,
    /// The Init offset `d_i` the nominal starts from.
    pub init_offset: Vec<f64>,
    /// `q*_0 … q*_{k_g}`.
    pub q: Vec<Vec<f64>>,
    /// `ω*_0 … ω*_{k_g − 1}`, each held on its step.
    pub omega: Vec<Vec<f64>>,
    /// The goal step `k_g` (`t_{k_g} ≤ T_max`).
    pub goal_step: usize,
    /// Feedback gain `K` (`m × N`): `ω = ω*_k + K (q − q̄_k)`.
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// Contraction metric `P` (`N × N`, symmetric positive definite).
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
    /// Decay rate `α ≥ 0`: `(A+BK)ᵀP + P(A+BK) + 2αP ⪯ 0`.
    pub alpha: f64,
    /// Initial radius `r_0`: the tube starts as `{e : ‖e‖_P ≤ r_0}`.
    pub r0: f64,
    /// Claimed `σ_y` with `σ_y² ≥ λmax(C P⁻¹ Cᵀ)`.
    pub sigma_y: f64,
    /// Claimed `σ_u` with `σ_u² ≥ λmax(K P⁻¹ Kᵀ)`.
    pub sigma_u: f64,
    /// Per-coordinate state gains `σ_q,i ≥ sqrt((P⁻¹)_ii)`: `|e_i| ≤ r σ_q,i` on the tube
    /// `‖e‖_P ≤ r` (checked as `[σ_q,i², e_iᵀ; e_i, P] ⪰ 0`). Written for the quadrotor, whose
    /// input band is checked over the tube's box (DESIGN.md §2 conditions 3–4); omitted for
    /// the other plants.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sigma_q: Vec<f64>,
    /// The covered initial offsets `{d : (d − c)ᵀ M (d − c) ≤ 1}`, `M = ΠᵀPΠ / r_0²`.
    pub ellipse: CertEllipse,
    /// The sampled tube's constants (DESIGN.md §4.2), present exactly when the certificate
    /// has [`Certificate::sampled`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampled: Option<CertSampledTube>,
}

/// An ellipse of Init offsets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertEllipse {
    /// Centre `c` (the nominal's offset).
    pub center: Vec<f64>,
    /// `M` (symmetric positive definite).
    pub m: Vec<Vec<f64>>,
}

/// The cover proof: cells tiling the bounding box of `D`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertCoverage {
    /// Fraction of `D` proved covered (a lower bound; 1 when complete).
    pub covered_fraction: f64,
    /// Whether every cell is covered or outside `D`.
    pub complete: bool,
    /// The cells.
    pub cells: Vec<CertCell>,
}

/// One cell of the cover proof.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertCell {
    /// Lower corner, one entry per varied coordinate of `d` (`p = 2`: a rectangle of `D`;
    /// `p = 3` for an Init over a heading, `[X, Y, θ]`, DESIGN.md §2.2 "Heading slabs").
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
    /// `"covered"` (all four vertices in the ellipse of `trajectory`), `"outside"` (the cell
    /// does not meet a disk `D`) or `"unproved"`.
    pub verdict: String,
    /// The covering trajectory's `id` for `"covered"` cells.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub trajectory: Option<usize>,
    /// For a covered cell of an Init over a heading: `ρ ≥ ‖(0, w)‖_P` over the cell's heading
    /// interval (`w` the velocity part of the start error), so that its XY vertices lie in
    /// the trajectory's ellipse shrunk to `r_0 − ρ` (DESIGN.md §2 "Init over a heading").
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub rho: Option<f64>,
}

impl CertCell {
    /// Whether `d` (of the cell's dimension) lies in the closed cell.
    pub fn contains(&self, d: &[f64]) -> bool {
        d.len() == self.lower.len()
            && self.lower.len() == self.upper.len()
            && d.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(v, (lo, hi))| lo <= v && v <= hi)
    }
}

/// Lowercase hex of `bytes`, two digits a byte (how certificates write SHA-256 digests).
pub fn lower_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of `bytes` in lowercase hex, as [`CertSource::sha256`] records a dataset file (and
/// a partial certificate its scenario text).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    lower_hex(&Sha256::digest(bytes))
}

/// The name a certificate gives the dataset file at `path` (DESIGN.md §4.1): relative to the
/// dataset root `root` (the folder that holds the datasets folder; the checker resolves names
/// inside it), without `.`, `..` or symlinks (both sides canonical), and with `/` between
/// folders. A file outside the root is an error that says so: a certificate never names an
/// absolute path, nor one that depends on the folder it was made in.
pub fn source_file(
    path: &std::path::Path,
    root: &std::path::Path,
) -> Result<std::path::PathBuf, String> {
    let shown = if root.as_os_str().is_empty() {
        std::path::Path::new(".")
    } else {
        root
    };
    let canonical = shown
        .canonicalize()
        .map_err(|e| format!("the dataset root {}: {e}", shown.display()))?;
    let full = path
        .canonicalize()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    full.strip_prefix(&canonical)
        .map(std::path::Path::to_path_buf)
        .map_err(|_| {
            format!(
                "{}: outside the dataset root {}: a certificate names its datasets relative to the folder that holds the datasets folder (DESIGN.md §4.1), so keep the data inside it (or choose the datasets folder with --datasets or $PLAYSAFE_DATASETS)",
                path.display(),
                canonical.display()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_hex_is_lowercase_hex_of_the_digest() {
        // FIPS 180-2's examples.
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(lower_hex(&[0x00, 0x0f, 0xa0, 0xff]), "000fa0ff");
    }

    #[test]
    fn source_file_is_relative_to_the_root_whatever_the_current_folder() {
        let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let file = repo.join("datasets/rigid-object/scenario.toml");
        // Absolute, relative with `..`: the same name.
        let want = std::path::PathBuf::from("datasets/rigid-object/scenario.toml");
        assert_eq!(source_file(&file, &repo), Ok(want.clone()));
        assert_eq!(
            source_file(&file, &repo.canonicalize().unwrap()),
            Ok(want.clone())
        );
        let e = source_file(&file, &repo.join("datasets/point-mass")).unwrap_err();
        assert!(e.contains("outside the dataset root"), "{e}");
        let e = source_file(&repo.join("no-such-file.mcap"), &repo).unwrap_err();
        assert!(e.contains("no-such-file.mcap"), "{e}");
    }
}
