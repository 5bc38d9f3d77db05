//! The dataset writer (DESIGN.md §6: "the writer finishes files so that a crash never corrupts
//! data already recorded").
//!
//! Each episode is validated as a whole before anything is written, then written as its own
//! zstd chunk(s), and the chunk is ended and flushed to the OS, so a crash later loses nothing
//! already recorded (`FORMAT.md` "Crash behaviour"). Timestamps come from a simulated clock,
//! so the same episodes always give the same bytes.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use playsafe_output::{OutputError, OutputFile, Replace};

use crate::error::{DatasetError, ErrorKind, Problem};
use crate::model::{Episode, FileMeta};
use crate::schema::{MsgKind, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::{validate, wire, FORMAT, METADATA_NAME};

/// The start of the MCAP Header's `library` string in files written here; readers use it to
/// know that message sequence numbers run 0, 1, 2, ... without gaps.
pub(crate) const LIBRARY_PREFIX: &str = "playsafe-dataset ";

/// Nanoseconds between one episode's last sample and the next episode's start on the
/// simulated clock.
pub const EPISODE_GAP_NS: u64 = 1_000_000_000;

/// Writes a playsafe dataset file (DESIGN.md §6, `FORMAT.md`).
///
/// Three ways to start one:
///
/// * [`DatasetWriter::create`] writes a whole file through `playsafe_output`'s safe path: the
///   episodes go to a unique temporary file beside the target, and only
///   [`DatasetWriter::commit`] puts the finished file in place (atomically, never truncating
///   an existing dataset; links, FIFOs and devices are refused). Dropped without `commit`,
///   the writer leaves the target exactly as it was.
/// * [`DatasetWriter::create_new`] writes a **new** file in place, each episode readable as
///   soon as it is written: for live recordings (a game session), where a crash must keep the
///   episodes recorded so far and no earlier file exists that it could damage.
/// * [`DatasetWriter::new`] writes to any `Write + Seek`.
///
/// Add episodes with [`DatasetWriter::write_episode`] and end with [`DatasetWriter::finish`]
/// (or `commit`). A writer on a plain stream dropped without `finish` also finishes it (best
/// effort, errors ignored); a crash leaves every episode written so far readable with
/// [`crate::ReadOptions`]`{ recover: true, .. }`.
pub struct DatasetWriter<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    label: PathBuf,
    scenario: String,
    channels: [u16; 3],
    episodes: BTreeSet<u64>,
    sequence: u32,
    clock_ns: u64,
}

impl DatasetWriter<BufWriter<OutputFile>> {
    /// Starts a dataset that will be `path` once [`Self::commit`] succeeds (the type's docs):
    /// checks the target under `replace` at once (an existing dataset without
    /// [`Replace::Regular`] is an error naming it, before any work is done) and writes the
    /// header, the `playsafe` metadata record, the schemas and the channels to a temporary
    /// file beside it.
    pub fn create(
        path: impl AsRef<Path>,
        meta: &FileMeta,
        replace: Replace,
    ) -> Result<Self, DatasetError> {
        let path = path.as_ref();
        let out = OutputFile::create(path, replace).map_err(output_error)?;
        Self::with_label(BufWriter::new(out), meta, path)
    }

    /// Finishes the file ([`Self::finish`]) and puts it in place: `fsync`, rename over the
    /// target (or link it into place under [`Replace::Never`]), `fsync` the folder. On error
    /// the target is unchanged.
    pub fn commit(self) -> Result<(), DatasetError> {
        let label = self.label.clone();
        let out = self
            .finish()?
            .into_inner()
            .map_err(|e| DatasetError::new(&label, ErrorKind::Io(e.into_error())))?;
        out.commit().map_err(output_error)
    }
}

impl DatasetWriter<BufWriter<File>> {
    /// Creates `path` as a **new** file (it must not exist: `O_CREAT | O_EXCL`, links refused)
    /// and writes the header, the `playsafe` metadata record, the schemas and the channels,
    /// flushed to the OS; every episode is then readable as soon as
    /// [`Self::write_episode`] returns (the type's docs).
    pub fn create_new(path: impl AsRef<Path>, meta: &FileMeta) -> Result<Self, DatasetError> {
        let path = path.as_ref();
        let file = playsafe_output::create_new(path).map_err(output_error)?;
        Self::with_label(BufWriter::new(file), meta, path)
    }
}

/// An [`OutputError`] as the dataset error naming the same file.
fn output_error(e: OutputError) -> DatasetError {
    let kind = match &e {
        OutputError::Io { source, .. } => source.kind(),
        OutputError::Exists { .. } => std::io::ErrorKind::AlreadyExists,
        _ => std::io::ErrorKind::InvalidInput,
    };
    DatasetError::new(
        e.path(),
        ErrorKind::Io(std::io::Error::new(kind, e.reason())),
    )
}

impl<W: Write + Seek> DatasetWriter<W> {
    /// Starts a dataset on `w` (errors are labelled `<stream>`); see [`Self::create`].
    pub fn new(w: W, meta: &FileMeta) -> Result<Self, DatasetError> {
        Self::with_label(w, meta, "<stream>")
    }

    /// Like [`Self::new`], naming the output `label` in errors.
    pub fn with_label(
        w: W,
        meta: &FileMeta,
        label: impl Into<PathBuf>,
    ) -> Result<Self, DatasetError> {
        let label = label.into();
        if meta.scenario_name.is_empty() {
            return Err(DatasetError::new(
                label,
                ErrorKind::Metadata("scenario_name is empty".into()),
            ));
        }
        let mcap_err = |e: mcap::McapError| DatasetError::new(&label, write_error(e));
        let options = mcap::WriteOptions::new()
            .profile("")
            .library(format!(
                "{LIBRARY_PREFIX}{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .compression(Some(mcap::Compression::Zstd))
            // Single-threaded zstd: output bytes do not depend on the machine's core count.
            .compression_threads(0)
            // Build each chunk in memory and write it whole, never a half chunk.
            .disable_seeking(true);
        let mut mcap = mcap::Writer::with_options(w, options).map_err(mcap_err)?;
        let metadata: BTreeMap<String, String> = [
            ("format", FORMAT),
            ("scenario", meta.scenario_name.as_str()),
            ("scenario_toml", meta.scenario_toml.as_str()),
            ("program", meta.program.as_str()),
            ("version", meta.version.as_str()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        mcap.write_metadata(&Metadata {
            name: METADATA_NAME.into(),
            metadata,
        })
        .map_err(mcap_err)?;
        let mut channels = [0u16; 3];
        for (slot, kind) in channels.iter_mut().zip(MsgKind::ALL) {
            let schema = mcap
                .add_schema(
                    kind.schema_name(),
                    SCHEMA_ENCODING,
                    kind.schema().as_bytes(),
                )
                .map_err(mcap_err)?;
            *slot = mcap
                .add_channel(schema, kind.topic(), MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        mcap.flush().map_err(mcap_err)?;
        Ok(DatasetWriter {
            mcap,
            label,
            scenario: meta.scenario_name.clone(),
            channels,
            episodes: BTreeSet::new(),
            sequence: 0,
            clock_ns: 0,
        })
    }

    /// How many episodes were written.
    pub fn episodes_written(&self) -> usize {
        self.episodes.len()
    }

    /// Validates `episode` (the rules of `FORMAT.md` "Validity rules", plus: its scenario is the
    /// file's, its id is new in this file) and, only if valid, writes it and flushes it to the
    /// OS in complete chunks. An invalid episode writes nothing and the writer stays usable.
    pub fn write_episode(&mut self, episode: &Episode) -> Result<(), DatasetError> {
        let id = episode.start.episode;
        let fail = |p: Problem| DatasetError::at(&self.label, p.in_episode(Some(id)));
        validate::check_episode(episode).map_err(fail)?;
        if episode.start.scenario != self.scenario {
            return Err(fail(Problem::field(
                "scenario",
                format!(
                    "= {:?} but this file is for scenario {:?}",
                    episode.start.scenario, self.scenario
                ),
            )));
        }
        if self.episodes.contains(&id) {
            return Err(fail(Problem::order(format!(
                "duplicate episode id {id}: already written to this file"
            ))));
        }
        // Encode everything before writing anything.
        let mut messages = Vec::with_capacity(episode.samples.len() + 2);
        messages.push((
            MsgKind::Start,
            0.0,
            wire::encode_start(&episode.start).map_err(fail)?,
        ));
        for s in &episode.samples {
            let data = wire::encode_sample(id, s).map_err(|p| fail(p.at_step(Some(s.k))))?;
            messages.push((MsgKind::Sample, s.t, data));
        }
        let t_end = episode.samples.last().map_or(0.0, |s| s.t);
        messages.push((
            MsgKind::End,
            t_end,
            wire::encode_end(&episode.end).map_err(fail)?,
        ));

        let base = self.clock_ns;
        for (kind, t, data) in &messages {
            let time = base.saturating_add(seconds_to_ns(*t));
            let header = MessageHeader {
                channel_id: self.channels[kind_index(*kind)],
                sequence: self.sequence,
                log_time: time,
                publish_time: time,
            };
            self.sequence = self.sequence.wrapping_add(1);
            self.mcap
                .write_to_known_channel(&header, data)
                .map_err(|e| {
                    DatasetError::at(
                        &self.label,
                        Problem::new(write_error(e)).in_episode(Some(id)),
                    )
                })?;
        }
        self.mcap.flush().map_err(|e| {
            DatasetError::at(
                &self.label,
                Problem::new(write_error(e)).in_episode(Some(id)),
            )
        })?;
        self.episodes.insert(id);
        self.clock_ns = base
            .saturating_add(seconds_to_ns(t_end))
            .saturating_add(EPISODE_GAP_NS);
        Ok(())
    }

    /// Writes the summary and footer, flushes, and returns the underlying writer.
    pub fn finish(mut self) -> Result<W, DatasetError> {
        let label = self.label.clone();
        self.mcap
            .finish()
            .map_err(|e| DatasetError::new(&label, write_error(e)))?;
        let mut w = self.mcap.into_inner();
        w.flush()
            .map_err(|e| DatasetError::new(&label, ErrorKind::Io(e)))?;
        Ok(w)
    }
}

fn kind_index(kind: MsgKind) -> usize {
    match kind {
        MsgKind::Start => 0,
        MsgKind::Sample => 1,
        MsgKind::End => 2,
    }
}

/// `t` seconds (finite, ≥ 0 after validation) as nanoseconds, rounded, saturating.
pub(crate) fn seconds_to_ns(t: f64) -> u64 {
    // `as` saturates for out-of-range floats and maps NaN to 0.
    (t * 1e9).round() as u64
}

fn write_error(e: mcap::McapError) -> ErrorKind {
    match e {
        mcap::McapError::Io(io) => ErrorKind::Io(io),
        other => ErrorKind::Write(other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_to_ns_rounds_and_saturates() {
        assert_eq!(seconds_to_ns(0.0), 0);
        assert_eq!(seconds_to_ns(0.1 * 3.0), 300_000_000);
        assert_eq!(seconds_to_ns(1.5e-9), 2);
        assert_eq!(seconds_to_ns(1e300), u64::MAX);
    }

    #[test]
    fn empty_scenario_name_is_refused() {
        let meta = FileMeta {
            scenario_name: String::new(),
            scenario_toml: String::new(),
            program: "p".into(),
            version: "v".into(),
        };
        let err = DatasetWriter::new(std::io::Cursor::new(Vec::new()), &meta)
            .err()
            .expect("refused");
        assert_eq!(
            err.to_string(),
            "<stream>: metadata: scenario_name is empty"
        );
    }
}
