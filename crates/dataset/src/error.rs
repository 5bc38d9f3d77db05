//! Errors of the dataset reader and writer (DESIGN.md §6: "a clear error naming the file,
//! episode and step").

use std::fmt;
use std::path::{Path, PathBuf};

/// An error reading or writing a dataset file.
///
/// Displays as `<file>: episode <e>, step <k>: <what>`, leaving out the episode and step when
/// they are not known, e.g. `datasets/rigid-object/planner/a.mcap: episode 3, step 17: field
/// x[2] is NaN` or `a.mcap: not an MCAP file (bad magic)`.
#[derive(Debug, thiserror::Error)]
#[error("{}: {}{}", .path.display(), Location(*.episode, *.step), .kind)]
pub struct DatasetError {
    /// The file (or, for [`crate::DatasetWriter::new`], the writer's label).
    pub path: PathBuf,
    /// The episode concerned, when known.
    pub episode: Option<u64>,
    /// The step `k` concerned, when known.
    pub step: Option<u64>,
    /// What went wrong.
    pub kind: ErrorKind,
}

impl DatasetError {
    /// An error about `path` with no episode or step.
    pub fn new(path: impl Into<PathBuf>, kind: ErrorKind) -> Self {
        DatasetError {
            path: path.into(),
            episode: None,
            step: None,
            kind,
        }
    }

    /// A copy of this error, for a stream that reports it twice (an I/O error is copied as
    /// its kind and message).
    pub(crate) fn duplicate(&self) -> Self {
        DatasetError {
            path: self.path.clone(),
            episode: self.episode,
            step: self.step,
            kind: self.kind.duplicate(),
        }
    }

    /// Builds the error from a located [`Problem`].
    pub(crate) fn at(path: &Path, problem: Problem) -> Self {
        DatasetError {
            path: path.to_path_buf(),
            episode: problem.episode,
            step: problem.step,
            kind: problem.kind,
        }
    }
}

/// Prints `episode 3, step 17: ` (or the parts that are known).
struct Location(Option<u64>, Option<u64>);

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.0, self.1) {
            (Some(e), Some(k)) => write!(f, "episode {e}, step {k}: "),
            (Some(e), None) => write!(f, "episode {e}: "),
            (None, Some(k)) => write!(f, "step {k}: "),
            (None, None) => Ok(()),
        }
    }
}

/// What went wrong, without the location (see [`DatasetError`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Opening, reading, writing or flushing the file failed.
    #[error("I/O error: {0}")]
    Io(std::io::Error),
    /// The file does not start with the MCAP magic, or is too short to.
    #[error("not an MCAP file ({0})")]
    NotMcap(String),
    /// The MCAP structure is damaged: a CRC mismatch, an unparsable record, a bad length.
    #[error("corrupted MCAP data: {detail}{}", RecoverHint(*.recoverable))]
    Corrupt {
        /// What the MCAP parser reported.
        detail: String,
        /// Strict mode: how many complete episodes precede the damage.
        recoverable: Option<usize>,
    },
    /// The file ends before its footer (the writer did not finish: crash or cut copy).
    #[error("truncated ({detail}): {complete_episodes} complete episodes could be recovered with --recover")]
    Truncated {
        /// What the MCAP parser reported.
        detail: String,
        /// How many complete episodes precede the end of the data.
        complete_episodes: usize,
    },
    /// The `playsafe` metadata record is missing, duplicated or malformed.
    #[error("metadata: {0}")]
    Metadata(String),
    /// The metadata `format` names another version of this format (or another format).
    #[error(
        "unsupported format `{found}`: this reader supports `{}`",
        crate::FORMAT
    )]
    UnsupportedFormat {
        /// The `format` value found in the file.
        found: String,
    },
    /// A schema or channel does not belong to this format: unknown topic, wrong schema name,
    /// wrong message or schema encoding.
    #[error("{0}")]
    Channel(String),
    /// A message is not valid JSON (or a number in it is out of the f64 range).
    #[error("malformed JSON in a {ty} message: {detail}")]
    Json {
        /// The schema name of the message (`playsafe.Sample`, ...).
        ty: &'static str,
        /// serde_json's message, with the offending text.
        detail: String,
    },
    /// A field has a wrong type, length or value.
    #[error("field {field} {problem}")]
    Field {
        /// The field, with an index for array elements (`x[2]`).
        field: String,
        /// What is wrong, including the offending value.
        problem: String,
    },
    /// Messages in the wrong order or inconsistent with each other.
    #[error("{0}")]
    Order(String),
    /// An episode was started but never ended.
    #[error("episode started but never ended ({samples} samples, no end message)")]
    Incomplete {
        /// How many samples were read for it.
        samples: usize,
    },
    /// The MCAP library refused a write.
    #[error("MCAP writer: {0}")]
    Write(String),
    /// The decoded data would take more memory than a [`crate::ReadLimits`] limit allows
    /// (an episode, or all the data held). Reads as e.g. `the episode's decoded messages
    /// would take 268435500 bytes, over the limit of 268435456 bytes per episode (raise it
    /// with PLAYSAFE_MAX_EPISODE_BYTES=<n>)`. (A record or chunk over its limit is damage,
    /// [`ErrorKind::Corrupt`] or [`ErrorKind::Truncated`], whose detail says the same.)
    #[error("{what} {}", crate::limits::over(*.value, *.limit, *.max))]
    TooLarge {
        /// What would be over the limit, e.g. "the episode's decoded messages would take".
        what: String,
        /// The size it would reach, in bytes.
        value: u64,
        /// Which limit.
        limit: crate::Limit,
        /// The limit's value, in bytes.
        max: u64,
    },
}

impl ErrorKind {
    fn duplicate(&self) -> Self {
        match self {
            ErrorKind::Io(e) => ErrorKind::Io(std::io::Error::new(e.kind(), e.to_string())),
            ErrorKind::NotMcap(s) => ErrorKind::NotMcap(s.clone()),
            ErrorKind::Corrupt {
                detail,
                recoverable,
            } => ErrorKind::Corrupt {
                detail: detail.clone(),
                recoverable: *recoverable,
            },
            ErrorKind::Truncated {
                detail,
                complete_episodes,
            } => ErrorKind::Truncated {
                detail: detail.clone(),
                complete_episodes: *complete_episodes,
            },
            ErrorKind::Metadata(s) => ErrorKind::Metadata(s.clone()),
            ErrorKind::UnsupportedFormat { found } => ErrorKind::UnsupportedFormat {
                found: found.clone(),
            },
            ErrorKind::Channel(s) => ErrorKind::Channel(s.clone()),
            ErrorKind::Json { ty, detail } => ErrorKind::Json {
                ty,
                detail: detail.clone(),
            },
            ErrorKind::Field { field, problem } => ErrorKind::Field {
                field: field.clone(),
                problem: problem.clone(),
            },
            ErrorKind::Order(s) => ErrorKind::Order(s.clone()),
            ErrorKind::Incomplete { samples } => ErrorKind::Incomplete { samples: *samples },
            ErrorKind::Write(s) => ErrorKind::Write(s.clone()),
            ErrorKind::TooLarge {
                what,
                value,
                limit,
                max,
            } => ErrorKind::TooLarge {
                what: what.clone(),
                value: *value,
                limit: *limit,
                max: *max,
            },
        }
    }
}

struct RecoverHint(Option<usize>);

impl fmt::Display for RecoverHint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(n) => write!(
                f,
                "; {n} complete episodes before the damage could be recovered with --recover"
            ),
            None => Ok(()),
        }
    }
}

/// An error located in an episode and step, before the file name is attached.
#[derive(Debug)]
pub(crate) struct Problem {
    pub episode: Option<u64>,
    pub step: Option<u64>,
    pub kind: ErrorKind,
}

impl Problem {
    pub fn new(kind: ErrorKind) -> Self {
        Problem {
            episode: None,
            step: None,
            kind,
        }
    }

    pub fn field(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Problem::new(ErrorKind::Field {
            field: field.into(),
            problem: problem.into(),
        })
    }

    pub fn order(msg: impl Into<String>) -> Self {
        Problem::new(ErrorKind::Order(msg.into()))
    }

    /// Sets the episode unless one is already set.
    pub fn in_episode(mut self, episode: Option<u64>) -> Self {
        self.episode = self.episode.or(episode);
        self
    }

    /// Sets the step unless one is already set.
    pub fn at_step(mut self, step: Option<u64>) -> Self {
        self.step = self.step.or(step);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_includes_file_episode_step() {
        let e = DatasetError {
            path: "datasets/rigid-object/planner/a.mcap".into(),
            episode: Some(3),
            step: Some(17),
            kind: ErrorKind::Field {
                field: "x[2]".into(),
                problem: "is NaN".into(),
            },
        };
        assert_eq!(
            e.to_string(),
            "datasets/rigid-object/planner/a.mcap: episode 3, step 17: field x[2] is NaN"
        );
        let e = DatasetError::new("a.mcap", ErrorKind::NotMcap("bad magic".into()));
        assert_eq!(e.to_string(), "a.mcap: not an MCAP file (bad magic)");
        let e = DatasetError {
            episode: Some(2),
            ..DatasetError::new("b.mcap", ErrorKind::Incomplete { samples: 4 })
        };
        assert_eq!(
            e.to_string(),
            "b.mcap: episode 2: episode started but never ended (4 samples, no end message)"
        );
    }

    #[test]
    fn truncated_and_corrupt_mention_recover() {
        let e = DatasetError::new(
            "c.mcap",
            ErrorKind::Truncated {
                detail: "no footer".into(),
                complete_episodes: 3,
            },
        );
        assert_eq!(
            e.to_string(),
            "c.mcap: truncated (no footer): 3 complete episodes could be recovered with --recover"
        );
        let e = DatasetError::new(
            "c.mcap",
            ErrorKind::Corrupt {
                detail: "chunk CRC".into(),
                recoverable: Some(1),
            },
        );
        assert!(e
            .to_string()
            .ends_with("1 complete episodes before the damage could be recovered with --recover"));
        let e = DatasetError::new(
            "c.mcap",
            ErrorKind::UnsupportedFormat {
                found: "playsafe-dataset/2".into(),
            },
        );
        assert_eq!(
            e.to_string(),
            "c.mcap: unsupported format `playsafe-dataset/2`: this reader supports `playsafe-dataset/1`"
        );
    }

    #[test]
    fn duplicate_displays_the_same() {
        let io = std::io::Error::from_raw_os_error(2);
        let e = DatasetError {
            episode: Some(1),
            step: Some(2),
            ..DatasetError::new("d.mcap", ErrorKind::Io(io))
        };
        let d = e.duplicate();
        assert_eq!(d.to_string(), e.to_string());
        assert!(
            matches!(d.kind, ErrorKind::Io(ref io) if io.kind() == std::io::ErrorKind::NotFound)
        );
        let e = DatasetError::new(
            "d.mcap",
            ErrorKind::Json {
                ty: "playsafe.Sample",
                detail: "eof".into(),
            },
        );
        assert_eq!(e.duplicate().to_string(), e.to_string());
    }

    #[test]
    fn problem_keeps_first_location() {
        let p = Problem::field("t", "bad")
            .at_step(Some(4))
            .at_step(Some(9))
            .in_episode(Some(1));
        assert_eq!((p.episode, p.step), (Some(1), Some(4)));
    }
}
