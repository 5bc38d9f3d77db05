//! The playsafe MCAP trajectory format: writer and reader (DESIGN.md §6).
//!
//! A dataset file is an MCAP file holding episodes of one scenario. Each episode is a start
//! message, the samples `k = 0..=K` (state at `t_k = k·h`, the core input `ω_k` held on
//! `[t_k, t_{k+1})` and the plant input `u_k` at `t_k`), and an end message; the file's `playsafe` metadata record carries the scenario file and the
//! program version. `FORMAT.md` next to this crate is the full specification, written so that a
//! recorder can be implemented in any language.
//!
//! * [`DatasetWriter`] validates each episode before writing it and flushes it in complete
//!   chunks, so a crash never corrupts what was already recorded. Output bytes depend only on
//!   the episodes (simulated clock), so a file's SHA-256 is reproducible.
//! * [`read_file`] rejects damaged, truncated or inconsistent files with a [`DatasetError`]
//!   naming the file, episode, step, field and value; [`read_file_with`] and
//!   [`ReadOptions::recover`] keep the complete episodes of a crashed recording.
//! * [`EpisodeStream`] yields the episodes of a file (or any `std::io::Read`) one at a time, in
//!   start order, holding only the episodes not yet complete, so a dataset larger than memory
//!   can be processed; `read_file` is this stream collected.
//! * [`ReadLimits`] (in [`ReadOptions::limits`]; [`ReadLimits::from_env`]) bound what a file
//!   can make the reader allocate: each record and chunk, each decoded episode, and the
//!   decoded data held. Sizes a file states are checked before anything is allocated or
//!   decompressed for them, so a small hostile file cannot make the reader take gigabytes.

#![warn(missing_docs)]

mod chunk;
mod error;
mod input;
mod limits;
mod model;
mod reader;
mod records;
mod schema;
mod stream;
mod validate;
mod walk;
mod wire;
mod writer;

pub use error::{DatasetError, ErrorKind};
pub use limits::{Limit, LimitEnvError, ReadLimits};
pub use model::{
    Dataset, Dims, Episode, EpisodeEnd, EpisodeStart, FileMeta, Outcome, Sample, SourceKind,
};
pub use playsafe_output::Replace;
pub use reader::{read_bytes, read_file, read_file_with, ReadOptions};
pub use schema::{
    EPISODE_END_SCHEMA, EPISODE_START_SCHEMA, MESSAGE_ENCODING, SAMPLE_SCHEMA, SCHEMA_ENCODING,
    SCHEMA_END, SCHEMA_SAMPLE, SCHEMA_START, TOPIC_END, TOPIC_SAMPLE, TOPIC_START,
};
pub use stream::{EpisodeStream, StreamSummary};
pub use validate::T_TOL;
pub use walk::{walk_records, WalkEnd};
pub use writer::{DatasetWriter, EPISODE_GAP_NS};

/// The format identifier stored under the metadata key `format`.
pub const FORMAT: &str = "playsafe-dataset/1";

/// The name of the file-level MCAP metadata record.
pub const METADATA_NAME: &str = "playsafe";
