//! Why certification could not run at all (the per-episode reasons are [`crate::Rejected`]),
//! and why a certificate file could not be read. Every variant names the file, episode or
//! shard it is about; the messages are what the CLI prints.

use std::path::PathBuf;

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
    /// A dataset file lies outside the dataset root, so a certificate cannot name it
    /// (DESIGN.md §4.1); the message says which file and root.
    #[error("{0}")]
    OutsideRoot(String),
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
    /// Init varies other than two coordinates where a 2-D Init is needed (DESIGN.md §2.2: the
    /// game, `--until-covered` and the coverage suggestion).
    #[error("Init varies {dim} coordinates; this serves 2-D Inits only (certify, check, compare, validate and the report also take a box Init in 3 or more dimensions and an Init over a car's heading, DESIGN.md §2.2)")]
    InitDimension {
        /// The number of varied coordinates.
        dim: usize,
    },
    /// Init has no start suggestion where one is needed (DESIGN.md §2.2: the game and
    /// `--until-covered` steer to the largest gap, which is defined for a 2-D Init and a box
    /// in `p ≥ 3` dimensions, not for an Init over a heading).
    #[error("Init varies {vary} over a car's heading; this serves 2-D Inits and box Inits in 3 or more dimensions only, which have a suggestion for the next start (certify, check, compare, validate and the report also take an Init over a heading, DESIGN.md §2.2)")]
    NoSuggestion {
        /// The varied coordinates, by name.
        vary: String,
    },
    /// The Init offsets do not map linearly to the linear core (`Π`, DESIGN.md §2), an Init
    /// over a heading breaks its rule, or a command serves 2-D Inits only (the reason).
    #[error("{0}")]
    OffsetMap(String),
    /// The scenario or the options admit no sampled-data certificate (DESIGN.md §4.2).
    #[error("sampled-data certificate: {0}")]
    Sampled(String),
    /// The cover proof failed on its input.
    #[error("coverage: {0}")]
    Coverage(#[from] playsafe_coverage::CoverageError),
    /// A dataset file's bytes changed between the two passes of the survey (or since its
    /// partial certificate).
    #[error("{file}: the file changed since it was surveyed (SHA-256 {now}, surveyed {surveyed})")]
    FileChanged {
        /// The file.
        file: String,
        /// Its SHA-256 now.
        now: String,
        /// Its SHA-256 when surveyed.
        surveyed: String,
    },
    /// An episode that had a tube in the survey has none when re-derived.
    #[error("{episode}: surveyed with a tube, re-derived without: {reason}")]
    TubeLost {
        /// `file#episode`.
        episode: String,
        /// Why it has no tube now.
        reason: String,
    },
    /// An episode's re-derived tube differs from the surveyed one.
    #[error("{file}#{episode}: the re-derived tube differs from the surveyed one")]
    TubeDiffers {
        /// The file.
        file: String,
        /// The episode id.
        episode: u64,
    },
    /// A surveyed episode is no longer in its file.
    #[error("{file}#{episode}: not found again in its file")]
    EpisodeLost {
        /// The file.
        file: String,
        /// The episode id.
        episode: u64,
    },
    /// A survey of one shard was given where all episodes are needed.
    #[error("the survey of shard {shard} is partial: merge all {count} shards first")]
    PartialSurvey {
        /// The shard, `I/N`.
        shard: String,
        /// `N`.
        count: usize,
    },
    /// A partial certificate that is malformed, or partial certificates that cannot be merged.
    #[error(transparent)]
    Partial(#[from] PartialError),
}

/// Why partial certificates (DESIGN.md §4, `playsafe certify --shard`) cannot be read or merged.
#[derive(Debug, thiserror::Error)]
pub enum PartialError {
    /// A partial certificate must hold the survey of exactly one shard.
    #[error("a partial certificate is the survey of one shard (--shard I/N)")]
    NotAShard,
    /// The file could not be read or parsed.
    #[error("{}: {why}", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The I/O or JSON error.
        why: String,
    },
    /// The file has another format tag.
    #[error("{}: format `{found}`, expected `{expected}`", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Its format tag.
        found: String,
        /// The tag expected.
        expected: &'static str,
    },
    /// The file's survey names no shard.
    #[error("{}: a partial certificate without a shard", path.display())]
    NoShard {
        /// The file.
        path: PathBuf,
    },
    /// One partial disagrees with the others (scenario, options, shard count or files).
    #[error("{name}: {why}")]
    Mismatch {
        /// The partial certificate.
        name: String,
        /// What disagrees.
        why: String,
    },
    /// Nothing to merge.
    #[error("no partial certificates to merge")]
    Empty,
    /// Some shards are missing.
    #[error("missing shard(s) {missing} of {count}")]
    Missing {
        /// The missing shard numbers, comma-separated.
        missing: String,
        /// `N`.
        count: usize,
    },
    /// An episode appears in two shards.
    #[error("episode {position} of file {file} appears twice in the shards")]
    Duplicate {
        /// Index of the file.
        file: usize,
        /// Position of the episode in it.
        position: usize,
    },
    /// The shards together read another number of episodes than the files hold.
    #[error("the shards read {offered} episodes (offered or empty), the files hold {total}")]
    Count {
        /// Episodes the shards read: offered, or empty (no step) and not offered.
        offered: usize,
        /// Episodes the files hold.
        total: usize,
    },
}

/// Why a certificate file could not be read ([`crate::read_certificate`]).
#[derive(Debug, thiserror::Error)]
pub enum CertificateError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The file is not a certificate's JSON.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parse error (with line and column).
        source: serde_json::Error,
    },
    /// The file has another format tag.
    #[error("{}: format `{found}`, expected `{expected}`", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Its format tag.
        found: String,
        /// The tag expected.
        expected: &'static str,
    },
}
