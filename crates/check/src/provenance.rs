//! Data binding (DESIGN.md §4.1): with the dataset files at hand, each certified trajectory's
//! `h`, `q*`, `ω*`, episode id, source kind and name equal the recorded episode's bit for bit,
//! and the file's SHA-256 is the one the certificate states.
//!
//! The checker reads the MCAP files itself (format: `crates/dataset/FORMAT.md`), with as little
//! as the binding needs (module `walk`): the messages of `/playsafe/episode/start` and
//! `/playsafe/sample`, of which only the fields compared here are parsed. Each file is read
//! once, in pieces: the SHA-256 is computed over exactly the bytes read, and samples are
//! compared as they come, so memory does not grow with the file (one record or chunk at a
//! time, plus a counter per cited episode). Files are checked in parallel.
//!
//! A SHA-256 mismatch is reported without the hash of the file read: the checker must not be a
//! hash oracle for files it was pointed at.

mod walk;

use crate::files::{self, Confined};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use walk::Topic;

/// Largest record, and largest chunk (compressed or uncompressed), accepted in a dataset file.
pub const MAX_RECORD_BYTES: usize = 64 << 20;
/// Largest dataset file read (bytes actually read).
pub const MAX_FILE_BYTES: u64 = 8 << 30;

/// What one certified trajectory says about its source (DESIGN.md §4.1), filled by the caller
/// from the certificate's trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Cited<'a> {
    /// The trajectory's `id`, named in errors.
    pub id: u64,
    /// `source.file`, relative to the dataset root.
    pub file: &'a str,
    /// `source.sha256`: the file's SHA-256, lowercase hex.
    pub sha256: &'a str,
    /// `source.episode`: the recorded episode's id.
    pub episode: u64,
    /// `source.kind`: `human`, `operator-model`, `planner` or `external`.
    pub kind: &'a str,
    /// `source.name`: the episode's `source_name`.
    pub name: &'a str,
    /// The nominal step `h`.
    pub h: f64,
    /// The nominal `q*_k`, `k = 0..q.len()`.
    pub q: &'a [Vec<f64>],
    /// The nominal `ω*_k`, `k = 0..omega.len()`.
    pub omega: &'a [Vec<f64>],
}

/// The outcome of [`check_provenance`] when nothing stated is false (DESIGN.md §4.1).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Provenance {
    /// Every cited file was read and every trajectory matches its recorded episode.
    Checked {
        /// Distinct files read.
        files: usize,
        /// Trajectories checked.
        trajectories: usize,
    },
    /// Some cited files do not exist under the root (names as cited, in certificate order):
    /// provenance was not checked. The files that exist were checked and matched.
    Missing {
        /// The names not found.
        files: Vec<String>,
    },
}

/// Checks every trajectory's source against the dataset files under `root` (DESIGN.md §4.1).
///
/// Each name in `cited` is confined to `root` ([`files::confine`]: a name leaving it is an
/// error); each file is opened only if it is a regular file, and read once, however many
/// names lead to it. `Err` is the first failure in certificate order: a refused name, an
/// unreadable or malformed file, a SHA-256 that does not match, or a trajectory whose episode,
/// source kind, source name, `h`, `q*` or `ω*` differs from the recording (with the step, the
/// index and both values). Files that do not exist give [`Provenance::Missing`], once every
/// file that exists was checked.
pub fn check_provenance(root: &Path, cited: &[Cited]) -> Result<Provenance, String> {
    let mut errors: Vec<(usize, String)> = Vec::new();
    let mut missing: Vec<String> = Vec::new();
    // Per canonical path: the name first seen for it and the trajectories citing it.
    let mut groups: Vec<(PathBuf, &str, Vec<usize>)> = Vec::new();
    let mut group_of: HashMap<&str, Option<usize>> = HashMap::new();
    let mut by_path: HashMap<PathBuf, usize> = HashMap::new();
    for (i, c) in cited.iter().enumerate() {
        let g = *group_of
            .entry(c.file)
            .or_insert_with(|| match files::confine(root, c.file) {
                Ok(Confined::Ok(path)) => Some(*by_path.entry(path.clone()).or_insert_with(|| {
                    groups.push((path, c.file, Vec::new()));
                    groups.len() - 1
                })),
                Ok(Confined::Missing(_)) => {
                    missing.push(c.file.to_string());
                    None
                }
                Err(e) => {
                    errors.push((i, format!("trajectory {}: {e}", c.id)));
                    None
                }
            });
        if let Some(g) = g {
            groups[g].2.push(i);
        }
    }
    let results: Vec<Result<(), (usize, String)>> = groups
        .par_iter()
        .map(|(path, name, trajs)| check_file(path, name, trajs, cited))
        .collect();
    errors.extend(results.into_iter().filter_map(Result::err));
    if let Some((_, e)) = errors.into_iter().min_by_key(|(i, _)| *i) {
        return Err(e);
    }
    Ok(if missing.is_empty() {
        Provenance::Checked {
            files: groups.len(),
            trajectories: cited.len(),
        }
    } else {
        Provenance::Missing { files: missing }
    })
}

/// Checks the trajectories `trajs` (positions in `cited`, ascending) against the file at the
/// canonical `path`, named `name` in messages: `Err((position, message))` is the first failure.
fn check_file(
    path: &Path,
    name: &str,
    trajs: &[usize],
    cited: &[Cited],
) -> Result<(), (usize, String)> {
    let fail = |i: usize, msg: String| (i, format!("trajectory {}: {msg}", cited[i].id));
    let first = trajs[0];
    let file = files::open_regular(path).map_err(|e| fail(first, e))?;
    let mut scan = Scan::new(name, cited, trajs);
    let sha = walk::walk(name, file, |topic, data| scan.message(topic, data))
        .map_err(|e| fail(first, e))?;
    for &i in trajs {
        if let Some(e) = scan.verdict(i) {
            return Err(fail(i, e));
        }
        if cited[i].sha256 != sha {
            return Err(fail(
                i,
                format!("the SHA-256 of {name} does not match the certificate"),
            ));
        }
    }
    Ok(())
}

/// The fields of an episode start message the binding needs (others are ignored).
#[derive(Deserialize)]
struct Start {
    episode: u64,
    source: String,
    source_name: String,
    h: f64,
}

/// The fields of a sample message the binding needs (others are ignored).
#[derive(Deserialize)]
struct Sample {
    episode: u64,
    k: u64,
    q: Vec<f64>,
    omega: Option<Vec<f64>>,
}

/// A cited episode, as far as it was read.
struct Episode {
    /// The trajectories citing it (positions in `cited`).
    trajs: Vec<usize>,
    started: bool,
    /// Samples read so far (the next `k` expected).
    samples: u64,
}

/// One pass over one file.
struct Scan<'c, 'a> {
    name: &'c str,
    cited: &'c [Cited<'a>],
    episodes: HashMap<u64, Episode>,
    /// The first difference found for a trajectory (by position).
    differs: HashMap<usize, String>,
}

/// The first difference between a cited and a recorded vector.
fn differ(field: &str, cert: &[f64], rec: &[f64]) -> Option<String> {
    if cert.len() != rec.len() {
        return Some(format!(
            "{field} has {} entries in the certificate, {} recorded",
            cert.len(),
            rec.len()
        ));
    }
    let i = (0..cert.len()).find(|&i| cert[i].to_bits() != rec[i].to_bits())?;
    Some(format!(
        "{field}[{i}] = {} in the certificate, {} recorded",
        cert[i], rec[i]
    ))
}

impl<'c, 'a> Scan<'c, 'a> {
    fn new(name: &'c str, cited: &'c [Cited<'a>], trajs: &[usize]) -> Self {
        let mut episodes: HashMap<u64, Episode> = HashMap::new();
        for &i in trajs {
            let e = episodes.entry(cited[i].episode).or_insert(Episode {
                trajs: Vec::new(),
                started: false,
                samples: 0,
            });
            e.trajs.push(i);
        }
        Scan {
            name,
            cited,
            episodes,
            differs: HashMap::new(),
        }
    }

    /// Handles one start or sample message.
    fn message(&mut self, topic: Topic, data: &[u8]) -> Result<(), String> {
        let bad =
            |what: &str, e: serde_json::Error| format!("{}: an invalid {what}: {e}", self.name);
        match topic {
            Topic::Start => match serde_json::from_slice::<Start>(data) {
                Ok(s) => self.start(s),
                Err(e) => Err(bad("episode start message", e)),
            },
            Topic::Sample => match serde_json::from_slice::<Sample>(data) {
                Ok(s) => self.sample(s),
                Err(e) => Err(bad("sample message", e)),
            },
            Topic::Other => Ok(()),
        }
    }

    fn start(&mut self, s: Start) -> Result<(), String> {
        let Some(ep) = self.episodes.get_mut(&s.episode) else {
            return Ok(());
        };
        let at = format!("{} episode {}", self.name, s.episode);
        if ep.started {
            return Err(format!("{at}: a second start message for the episode"));
        }
        ep.started = true;
        for &i in &ep.trajs {
            let c = &self.cited[i];
            let differs = if s.source != c.kind {
                format!(
                    "source kind {:?} in the certificate, {:?} recorded",
                    c.kind, s.source
                )
            } else if s.source_name != c.name {
                format!(
                    "source name {:?} in the certificate, {:?} recorded",
                    c.name, s.source_name
                )
            } else if s.h.to_bits() != c.h.to_bits() {
                format!("h = {} in the certificate, {} recorded", c.h, s.h)
            } else {
                continue;
            };
            self.differs.entry(i).or_insert(format!("{at}: {differs}"));
        }
        Ok(())
    }

    fn sample(&mut self, s: Sample) -> Result<(), String> {
        let Some(ep) = self.episodes.get_mut(&s.episode) else {
            return Ok(());
        };
        let at = format!("{} episode {}, step {}", self.name, s.episode, s.k);
        if !ep.started {
            return Err(format!("{at}: a sample before the episode's start message"));
        }
        if s.k != ep.samples {
            return Err(format!(
                "{at}: sample k = {} where k = {} was expected (k must run 0, 1, 2, ...)",
                s.k, ep.samples
            ));
        }
        ep.samples += 1;
        let k = s.k as usize; // < ep.samples ≤ the number of messages read
        for &i in &ep.trajs {
            let c = &self.cited[i];
            let q = c.q.get(k).and_then(|q| differ("q", q, &s.q));
            let omega = c.omega.get(k).and_then(|w| match &s.omega {
                Some(o) => differ("omega", w, o),
                None => Some(format!(
                    "omega is null in the recording (its terminal sample), the certificate \
                     gives omega = {w:?}"
                )),
            });
            if let Some(d) = q.or(omega) {
                self.differs.entry(i).or_insert(format!("{at}: {d}"));
            }
        }
        Ok(())
    }

    /// After the file was read: the first thing wrong with trajectory `i`, if any.
    fn verdict(&self, i: usize) -> Option<String> {
        if let Some(d) = self.differs.get(&i) {
            return Some(d.clone());
        }
        let c = &self.cited[i];
        let ep = &self.episodes[&c.episode];
        let cited = c.q.len().max(c.omega.len()) as u64;
        if !ep.started {
            Some(format!(
                "{}: episode {} is not in the file",
                self.name, c.episode
            ))
        } else if ep.samples < cited {
            Some(format!(
                "{} episode {}: the recording has {} samples, the certificate cites {cited}",
                self.name, c.episode, ep.samples
            ))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests;
