//! What a verdict is bound to (DESIGN.md §4.1): the scenario file the certificate names and
//! the recorded episodes it cites. A certificate whose math holds is *valid*; the verdict also
//! says whether its scenario was compared with a scenario file and its data with the recorded
//! episodes, and when not, why — it never reads as plain *valid* when either is missing.

use crate::format::{Scenario, Traj};
use crate::provenance::{self, Cited, Provenance};
use crate::scenario;
use std::fmt;
use std::path::{Path, PathBuf};

type R<T> = Result<T, String>;

/// Where the scenario a certificate names is looked up.
#[derive(Clone, Debug, Default)]
pub enum ScenarioSource {
    /// Not looked up: the verdict says the scenario is unbound.
    #[default]
    None,
    /// This scenario file (`playsafe check --scenario FILE`); it must exist.
    File(PathBuf),
    /// `<folder>/<name>/scenario.toml`, `name` the certificate's scenario name; when that file
    /// does not exist the verdict says the scenario is unbound.
    Folder(PathBuf),
}

/// Options of a check.
#[derive(Clone, Debug, Default)]
pub struct CheckOptions {
    /// The dataset root: every `source.file` is resolved inside it (confined: no absolute
    /// names, no `..`, no symlink out of it) and each cited episode compared with the
    /// recording bit for bit. `None`: provenance is not checked.
    pub data_root: Option<PathBuf>,
    /// Where the named scenario's file is found.
    pub scenario: ScenarioSource,
}

/// The scenario part of a valid verdict.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ScenarioBound {
    /// The embedded scenario equals this scenario file's.
    File {
        /// The scenario file.
        path: PathBuf,
        /// SHA-256 of the embedded scenario's canonical form.
        sha256: String,
    },
    /// No scenario file was compared: the proof is about the embedded scenario only.
    Unbound {
        /// The scenario name the certificate gives.
        name: String,
        /// SHA-256 of the embedded scenario's canonical form.
        sha256: String,
        /// Why no file was compared.
        why: String,
    },
}

/// The data part of a valid verdict.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DataBound {
    /// Every cited episode equals its recording bit for bit and every file's SHA-256 matches.
    Checked {
        /// Dataset files read.
        files: usize,
        /// Trajectories compared.
        trajectories: usize,
    },
    /// Provenance was not checked (no data root, or files missing), and why.
    NotChecked(String),
}

/// What a valid certificate was bound to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Binding {
    /// The scenario.
    pub scenario: ScenarioBound,
    /// The data.
    pub data: DataBound,
}

impl Binding {
    /// Whether both the scenario and the provenance were checked.
    pub fn complete(&self) -> bool {
        matches!(self.scenario, ScenarioBound::File { .. })
            && matches!(self.data, DataBound::Checked { .. })
    }
}

impl fmt::Display for Binding {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match &self.scenario {
            ScenarioBound::File { path, .. } => write!(f, "scenario {}", path.display())?,
            ScenarioBound::Unbound { name, sha256, why } => write!(
                f,
                "scenario NOT BOUND ({why}): the proof is about the embedded scenario \"{name}\", sha256 {sha256}"
            )?,
        }
        match &self.data {
            DataBound::Checked {
                files,
                trajectories,
            } => {
                let t = if *trajectories == 1 {
                    "trajectory"
                } else {
                    "trajectories"
                };
                let d = if *files == 1 {
                    "dataset file"
                } else {
                    "dataset files"
                };
                write!(
                    f,
                    "; provenance checked ({trajectories} {t} in {files} {d})"
                )
            }
            DataBound::NotChecked(why) => write!(f, "; provenance NOT CHECKED ({why})"),
        }
    }
}

/// The verdict on one certificate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Every condition of the proof holds; what it was bound to.
    Valid(Binding),
    /// The first failed condition, with trajectory, step and numbers, or the first key where
    /// the certificate disagrees with its scenario file or its data.
    Invalid(String),
    /// The input is not a readable `playsafe-cert/1` certificate (or its scenario file is not
    /// a readable scenario).
    Unreadable(String),
}

impl Verdict {
    /// Whether the proof holds (bound or not).
    pub fn is_valid(&self) -> bool {
        matches!(self, Verdict::Valid(_))
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            Verdict::Valid(b) if b.complete() => write!(f, "valid ({b})"),
            Verdict::Valid(b) => write!(f, "valid, with caveats: {b}"),
            Verdict::Invalid(e) => write!(f, "invalid: {e}"),
            Verdict::Unreadable(e) => write!(f, "unreadable: {e}"),
        }
    }
}

/// Compares the embedded scenario with its file (DESIGN.md §4.1). `Ok(Ok(bound))`, or
/// `Ok(Err(difference))` (the certificate is invalid), or `Err` (the scenario file is not
/// readable).
pub fn bind_scenario(s: &Scenario, source: &ScenarioSource) -> R<Result<ScenarioBound, String>> {
    let embedded = serde_json::to_value(s).map_err(|e| e.to_string())?;
    let sha256 = scenario::sha256(&embedded);
    let unbound = |why: String| {
        Ok(Ok(ScenarioBound::Unbound {
            name: s.name.clone(),
            sha256: sha256.clone(),
            why,
        }))
    };
    let path = match source {
        ScenarioSource::None => return unbound("no scenario file given".into()),
        ScenarioSource::File(p) => p.clone(),
        ScenarioSource::Folder(dir) => {
            let ok = !s.name.is_empty()
                && s.name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
            if !ok {
                return Ok(Err(format!(
                    "scenario.name {:?} is not a scenario name (lowercase letters, digits and '-')",
                    s.name
                )));
            }
            let p = dir.join(&s.name).join("scenario.toml");
            if std::fs::symlink_metadata(&p).is_err() {
                return unbound(format!("no scenario file {}", p.display()));
            }
            p
        }
    };
    let file = scenario::load(&path)?;
    Ok(scenario::compare(&embedded, &file)
        .map(|()| ScenarioBound::File {
            path: path.clone(),
            sha256,
        })
        .map_err(|e| format!("{e} ({})", path.display())))
}

/// Compares each trajectory with its recorded episode (DESIGN.md §4.1), when a data root is
/// given: `Err` is an invalid certificate (a difference, a name escaping the root, a file that
/// is not a regular file, a hash mismatch).
pub fn bind_data(trajectories: &[Traj], h: f64, opts: &CheckOptions) -> R<DataBound> {
    let Some(root) = &opts.data_root else {
        return Ok(DataBound::NotChecked(
            "dataset files not read: no dataset root".into(),
        ));
    };
    let cited: Vec<Cited> = trajectories
        .iter()
        .map(|t| Cited {
            id: t.id,
            file: &t.source.file,
            sha256: &t.source.sha256,
            episode: t.source.episode,
            kind: &t.source.kind,
            name: &t.source.name,
            h,
            q: &t.q,
            omega: &t.omega,
        })
        .collect();
    Ok(match provenance::check_provenance(root, &cited)? {
        Provenance::Checked {
            files,
            trajectories,
        } => DataBound::Checked {
            files,
            trajectories,
        },
        Provenance::Missing { files } => DataBound::NotChecked(format!(
            "{} dataset file(s) not found under {}: {}",
            files.len(),
            shown(root),
            files.join(", ")
        )),
    })
}

fn shown(p: &Path) -> String {
    if p.as_os_str().is_empty() || p == Path::new(".") {
        "the current folder".into()
    } else {
        p.display().to_string()
    }
}
