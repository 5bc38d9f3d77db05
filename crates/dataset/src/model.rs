//! The data model of a playsafe dataset (DESIGN.md §6): episodes made of a start message, the
//! samples `k = 0..K`, and an end message, plus the file-level metadata.
//!
//! These types are plain data. The rules that make them *valid* (dimensions, finite numbers,
//! `t_k = k·h`, zero-order hold) live in the crate's validation module and are applied by both
//! the writer and the reader; see `FORMAT.md`.

use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Who or what produced an episode (DESIGN.md §6: "source kind").
///
/// Never label generated data as [`SourceKind::Human`]: certificates and reports distinguish
/// demonstrations by people from trajectories produced by programs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    /// A person playing the game (JSON `"human"`).
    Human,
    /// A simulated operator, i.e. a model of a person (JSON `"operator-model"`).
    OperatorModel,
    /// The trajectory planner (JSON `"planner"`).
    Planner,
    /// Anything else: another program, an imported recording (JSON `"external"`).
    External,
}

impl SourceKind {
    /// All source kinds, in declaration order.
    pub const ALL: [SourceKind; 4] = [
        SourceKind::Human,
        SourceKind::OperatorModel,
        SourceKind::Planner,
        SourceKind::External,
    ];

    /// The JSON spelling (`"human"`, `"operator-model"`, `"planner"`, `"external"`).
    pub fn as_str(self) -> &'static str {
        match self {
            SourceKind::Human => "human",
            SourceKind::OperatorModel => "operator-model",
            SourceKind::Planner => "planner",
            SourceKind::External => "external",
        }
    }

    /// Parses the JSON spelling; `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

impl fmt::Display for SourceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How an episode ended (DESIGN.md §6: "outcome: goal / unsafe / timeout / aborted").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The output reached the scenario's Goal set (JSON `"goal"`).
    Goal,
    /// The output entered the scenario's Unsafe set (JSON `"unsafe"`).
    Unsafe,
    /// `T_max` elapsed without reaching the goal (JSON `"timeout"`).
    Timeout,
    /// Stopped for any other reason: the player quit, a solver failed (JSON `"aborted"`).
    Aborted,
}

impl Outcome {
    /// All outcomes, in declaration order.
    pub const ALL: [Outcome; 4] = [
        Outcome::Goal,
        Outcome::Unsafe,
        Outcome::Timeout,
        Outcome::Aborted,
    ];

    /// The JSON spelling (`"goal"`, `"unsafe"`, `"timeout"`, `"aborted"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Goal => "goal",
            Outcome::Unsafe => "unsafe",
            Outcome::Timeout => "timeout",
            Outcome::Aborted => "aborted",
        }
    }

    /// Parses the JSON spelling; `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Vector dimensions of one episode's plant (DESIGN.md §2, §3). All must be at least 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Dims {
    /// Length of the plant state `x` (rigid object: 6).
    pub n: usize,
    /// Length of the linear-core state `q` (rigid object: 4, quadrotor: `m(ℓ+1) = 8`).
    pub nq: usize,
    /// Number of outputs `y`, plant inputs `u` and core inputs `ω` (2 in both paper scenarios).
    pub m: usize,
}

/// The first message of an episode (topic `/playsafe/episode/start`, DESIGN.md §6).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeStart {
    /// Episode id, unique within the file; every message of the episode carries it.
    pub episode: u64,
    /// Scenario id (e.g. `rigid-object`); must equal the file's [`FileMeta::scenario_name`].
    pub scenario: String,
    /// Who produced the episode.
    pub source: SourceKind,
    /// Player name, planner name or operator-model name.
    pub source_name: String,
    /// A JSON object: planner settings, operator-model parameters, game settings, etc.
    pub settings: serde_json::Value,
    /// Nominal time step `h` in seconds: sample `k` is at `t_k = k·h` (DESIGN.md §2).
    pub h: f64,
    /// Dimensions of `x`, `q`, `y`/`u`/`ω` for this episode.
    pub dims: Dims,
    /// Initial plant state; must equal sample 0's `x` bit for bit.
    pub x0: Vec<f64>,
    /// The initial offset `d` in the scenario's Init coordinates (DESIGN.md §2, "Covered
    /// initial states"), when the episode was started from a chosen offset.
    pub init_offset: Option<Vec<f64>>,
}

/// One sample of an episode (topic `/playsafe/sample`).
///
/// Sample `k` holds the state at `t_k = k·h` and, for `k < K`, the core input `ω_k`, held
/// constant on `[t_k, t_{k+1})` (zero-order hold), and the plant input `u_k` *at* `t_k`. The
/// hold is on `ω`: along the step the plant input is the plant's transform of the current state
/// and `ω_k` (rigid object `F(t) = R(θ(t)) ω_k`; quadrotor `Υ(q(t), ω_k)` with the dynamic
/// extension; point mass `u = ω_k`), so a replaying tool holds `ω_k`, not `u_k` (`FORMAT.md`
/// §6). The terminal sample `k = K` has no inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Step index, `0..=K`, consecutive.
    pub k: u64,
    /// Time in seconds since the episode start; equals `k·h` to within `1e-9·max(1, |t|)`.
    pub t: f64,
    /// Plant state at `t_k` (length `n`), SI units as defined by the scenario's plant.
    pub x: Vec<f64>,
    /// Linear-core state at `t_k` (length `nq`, DESIGN.md §2).
    pub q: Vec<f64>,
    /// Output `y = C q` at `t_k` (length `m`).
    pub y: Vec<f64>,
    /// Plant input at `t_k`, the plant input of `(x_k, ω_k)` (length `m`; not held over the
    /// step, see the type's docs); `None` exactly at the terminal sample.
    pub u: Option<Vec<f64>>,
    /// Core input `ω_k`, held on `[t_k, t_{k+1})` (length `m`); `None` exactly at the terminal
    /// sample.
    pub omega: Option<Vec<f64>>,
}

/// The last message of an episode (topic `/playsafe/episode/end`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeEnd {
    /// Episode id, equal to the start message's.
    pub episode: u64,
    /// How the episode ended.
    pub outcome: Outcome,
    /// `K`, the number of input steps; the episode has `K + 1` samples.
    pub steps: u64,
}

/// A complete episode: start, samples `k = 0..=K`, end.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The start message.
    pub start: EpisodeStart,
    /// The `K + 1` samples, in order of `k`.
    pub samples: Vec<Sample>,
    /// The end message.
    pub end: EpisodeEnd,
}

impl Episode {
    /// The episode id.
    pub fn id(&self) -> u64 {
        self.start.episode
    }

    /// `K`, the number of input steps.
    pub fn steps(&self) -> u64 {
        self.end.steps
    }

    /// Whether the episode is **empty**: it has no step, only the sample `k = 0` at most
    /// (`samples.len() ≤ 1`). Such an episode records no trajectory — a game session that was
    /// opened, started or closed without a single step (issue 19) — so it can never get a tube:
    /// certification and `playsafe compare` skip it, count it apart from the episodes they
    /// offer (it is neither valid nor rejected) and say how many there were. This is the one
    /// definition of "empty" they use.
    pub fn is_empty(&self) -> bool {
        self.samples.len() <= 1
    }
}

/// File-level metadata, stored in the MCAP metadata record named `playsafe`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileMeta {
    /// Scenario id (e.g. `rigid-object`); every episode's `scenario` must equal it.
    pub scenario_name: String,
    /// The scenario file's full text (TOML), so a dataset is self-describing.
    pub scenario_toml: String,
    /// Name of the program that wrote the file (e.g. `playsafe`).
    pub program: String,
    /// Version of that program.
    pub version: String,
}

/// A dataset file read back by [`crate::read_file`]: metadata plus complete episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The file it was read from.
    pub path: PathBuf,
    /// The file-level metadata.
    pub meta: FileMeta,
    /// Complete episodes, in the order of their start messages.
    pub episodes: Vec<Episode>,
    /// What recover mode skipped or dropped (empty for a clean strict read).
    pub warnings: Vec<String>,
}

impl Dataset {
    /// The episode with the given id, if present.
    pub fn episode(&self, id: u64) -> Option<&Episode> {
        self.episodes.iter().find(|e| e.id() == id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_without_a_step_is_empty() {
        let sample = |k: u64, last: bool| Sample {
            k,
            t: k as f64 * 0.1,
            x: vec![0.0],
            q: vec![0.0],
            y: vec![0.0],
            u: (!last).then(|| vec![0.0]),
            omega: (!last).then(|| vec![0.0]),
        };
        let mut e = Episode {
            start: EpisodeStart {
                episode: 0,
                scenario: "s".into(),
                source: SourceKind::Human,
                source_name: "p".into(),
                settings: serde_json::json!({}),
                h: 0.1,
                dims: Dims { n: 1, nq: 1, m: 1 },
                x0: vec![0.0],
                init_offset: None,
            },
            samples: vec![sample(0, true)],
            end: EpisodeEnd {
                episode: 0,
                outcome: Outcome::Aborted,
                steps: 0,
            },
        };
        assert!(e.is_empty());
        e.samples.clear();
        assert!(e.is_empty());
        e.samples = vec![sample(0, false), sample(1, true)];
        e.end.steps = 1;
        assert!(!e.is_empty());
    }

    #[test]
    fn serde_names_match_as_str() {
        for k in SourceKind::ALL {
            let json = serde_json::to_string(&k).unwrap();
            assert_eq!(json, format!("\"{}\"", k.as_str()));
            assert_eq!(SourceKind::from_name(k.as_str()), Some(k));
        }
        for o in Outcome::ALL {
            let json = serde_json::to_string(&o).unwrap();
            assert_eq!(json, format!("\"{}\"", o.as_str()));
            assert_eq!(Outcome::from_name(o.as_str()), Some(o));
        }
        assert_eq!(SourceKind::OperatorModel.as_str(), "operator-model");
        assert_eq!(SourceKind::from_name("Human"), None);
        assert_eq!(Outcome::from_name(""), None);
    }
}
