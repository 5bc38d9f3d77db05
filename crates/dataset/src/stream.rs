//! Streaming the episodes of a dataset from any [`std::io::Read`] (DESIGN.md §6, `FORMAT.md`
//! "Validity rules" and "Crash behaviour").
//!
//! [`EpisodeStream`] reads the source in pieces of 64 KiB (more when a record needs it), walks
//! the records with mcap's sans-io [`LinearReader`] with the data section and summary CRCs
//! checked, opens each chunk itself (the `chunk` module: sizes checked before decompressing,
//! the CRC before any of its records is used), validates each record as it comes, and yields
//! each complete episode as soon as it and every episode started before it are complete.
//! [`crate::read_file`] and [`crate::read_bytes`] are this stream collected, so both apply
//! exactly the same rules and report exactly the same errors.
//!
//! **Memory.** Held are the records' bookkeeping (schemas, channels, the metadata, the id of
//! every episode started so far), the current record or chunk (stored and decompressed), and
//! the episodes started but not yet yielded: for a file written sequentially (as
//! [`crate::DatasetWriter`] does) that is at most one episode; for an interleaved file, the
//! open episodes and the complete ones started after the oldest open one. A file whose
//! metadata record comes after its episodes (allowed, but never written by the reference
//! writer) has its episodes held until the metadata is read. All of it is bounded by
//! [`crate::ReadLimits`] (in [`ReadOptions::limits`]): a record or chunk over
//! `max_record_bytes` is damage, found before it is read in or decompressed; an episode over
//! `max_episode_bytes`, or the bookkeeping and episodes held over `max_file_bytes`, is an
//! [`ErrorKind::TooLarge`] error, found before the message that would pass it is decoded or
//! kept (the `records` module). So a stream holds at most about `max_file_bytes` plus two
//! chunks of `max_record_bytes`.
//!
//! **Late errors.** An error is yielded once, as `Some(Err(_))`, after the episodes that were
//! complete before it was found; then the stream yields `None`. Each episode yielded was
//! complete and valid as far as the file was read, but an error yielded later (invalid content
//! further on, an episode of another scenario, a missing metadata record, and in strict mode
//! damage, a missing footer or an episode never ended) means [`crate::read_file_with`] rejects
//! the *whole file*: a consumer must then treat the file as invalid and discard or roll back
//! what it did with the earlier episodes, in strict mode in particular. In recover mode damage
//! is not an error: the stream ends after the complete episodes before it (exactly the ones
//! `read_file_with` keeps) and reports it in [`StreamSummary::warnings`].
//!
//! **Precedence.** The error yielded is the one `read_file` reports (the file limit aside:
//! `read_file` counts every episode it keeps, a stream only those it holds): the first invalid
//! record, or limit exceeded, in file order; else (strict mode) damage or a missing footer;
//! else a missing metadata record; else, in start order, an episode of another scenario than
//! the metadata's or (strict mode) an incomplete one. So a scenario mismatch found while streaming stops the yielding of
//! episodes at once but is reported after the rest of the file has been checked, and in strict
//! mode damage makes the stream read the rest of the source (without parsing it) to tell a
//! damaged finished file (`corrupted`) from a cut one (`truncated`).

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::chunk::Chunk;
use crate::error::{DatasetError, ErrorKind, Problem};
use crate::input::Input;
use crate::limits::{over, Limit};
use crate::model::{Episode, EpisodeStart, FileMeta};
use crate::reader::ReadOptions;
use crate::records::{Records, Stop};
use crate::METADATA_NAME;

/// The episodes of a dataset, read from `R` one piece at a time and yielded in start order
/// (module docs: what is held in memory, and the late-error rule).
///
/// ```no_run
/// use playsafe_dataset::{EpisodeStream, ReadOptions};
///
/// let path = "datasets/rigid-object/planner/rigid-object.mcap";
/// let mut stream = EpisodeStream::open(path, &ReadOptions::default())?;
/// for episode in &mut stream {
///     let episode = episode?; // an Err here rejects the whole file, episodes already seen too
///     println!("{} {} samples", episode.id(), episode.samples.len());
/// }
/// let summary = stream.finish()?;
/// println!("{} episodes, scenario {}", summary.episodes, summary.meta.scenario_name);
/// # Ok::<(), playsafe_dataset::DatasetError>(())
/// ```
pub struct EpisodeStream<R: Read> {
    input: Input<R>,
    mcap: LinearReader,
    records: Records,
    recover: bool,
    phase: Phase,
    /// A scenario mismatch found while walking: reported once the rest of the file shows no
    /// error that takes precedence. While set, complete episodes are dropped, not yielded.
    deferred: Option<DatasetError>,
    warnings: Vec<String>,
    episodes: usize,
    /// A copy of the error yielded, for [`EpisodeStream::finish`].
    failure: Option<DatasetError>,
    /// The byte offset of the next top-level record (after the magic).
    offset: u64,
    /// The chunk whose records are being handed to `records`.
    chunk: Chunk,
    /// The caller keeps every episode yielded (`read_file`): they stay counted against
    /// [`crate::ReadLimits::max_file_bytes`].
    keep_yielded: bool,
}

/// What [`EpisodeStream::finish`] reports about a stream read to its end without error.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamSummary {
    /// The path the stream was opened with (names the source in errors).
    pub path: PathBuf,
    /// The file-level metadata.
    pub meta: FileMeta,
    /// What recover mode skipped or dropped, exactly as [`crate::Dataset::warnings`].
    pub warnings: Vec<String>,
    /// How many episodes the stream yielded (including those `finish` read and dropped).
    pub episodes: usize,
    /// How many bytes were read from the source.
    pub bytes: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// The magic is not checked yet.
    Magic,
    /// Walking the records.
    Walk,
    /// The walk ended and the end-of-file checks passed: yield (or drop) what is still held.
    Tail,
    /// Ended or failed.
    Done,
}

/// MCAP-level damage that stopped the record walk.
struct Damage {
    detail: String,
    /// The damage is extra bytes after a complete file, not a missing end.
    after_end: bool,
}

impl EpisodeStream<BufReader<File>> {
    /// Opens the file at `path` for streaming (see [`Self::new`]). An I/O error names the
    /// file.
    pub fn open(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<Self, DatasetError> {
        let path = path.as_ref();
        // A FIFO or device is refused, not read (it would block).
        let file = playsafe_output::open_regular(path)
            .map_err(|e| DatasetError::new(path, ErrorKind::Io(e)))?;
        Ok(Self::new(path, BufReader::new(file), opts))
    }
}

impl<R: Read> EpisodeStream<R> {
    /// Streams the dataset read from `reader`; `path` names the source in errors and in
    /// [`StreamSummary::path`]. Nothing is read before the first call to `next`. What it may
    /// hold is bounded by `opts.limits` (module docs, "Memory").
    pub fn new(path: impl AsRef<Path>, reader: R, opts: &ReadOptions) -> Self {
        // Chunks are emitted whole and opened by `crate::chunk`: the record length limit
        // bounds them as stored, `chunk::open` as decompressed.
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(opts.recover)
            .with_check_finishes_after_end_magic(!opts.recover)
            .with_emit_chunks(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(opts.limits.record_usize());
        EpisodeStream {
            input: Input::new(reader),
            mcap: LinearReader::new_with_options(options),
            records: Records::new(path.as_ref().to_path_buf(), opts.limits),
            recover: opts.recover,
            phase: Phase::Magic,
            deferred: None,
            warnings: Vec::new(),
            episodes: 0,
            failure: None,
            offset: mcap::MAGIC.len() as u64,
            chunk: Chunk::default(),
            keep_yielded: false,
        }
    }

    /// Keeps the episodes yielded counted against [`crate::ReadLimits::max_file_bytes`], for a
    /// caller that keeps them all (`read_file`).
    pub(crate) fn keep_yielded(mut self) -> Self {
        self.keep_yielded = true;
        self
    }

    /// The file-level metadata, once its record has been read (the reference writer puts it
    /// right after the Header, so it is known from the first episode on).
    pub fn meta(&self) -> Option<&FileMeta> {
        self.records.meta.as_ref()
    }

    /// How many bytes were read from the source so far.
    pub fn bytes_read(&self) -> u64 {
        self.input.bytes()
    }

    /// How many episodes are held: started and not yet yielded (for tests of the memory
    /// bound).
    #[doc(hidden)]
    pub fn held(&self) -> usize {
        self.records.held()
    }

    /// The most episodes held at once so far (for tests of the memory bound).
    #[doc(hidden)]
    pub fn held_peak(&self) -> usize {
        self.records.peak()
    }

    /// Ends the stream: the metadata, the warnings and the counts, or the error the stream
    /// yielded. Meant for after the iterator returned `None`; called earlier, it reads,
    /// validates and drops the remaining episodes first.
    pub fn finish(mut self) -> Result<StreamSummary, DatasetError> {
        for item in self.by_ref() {
            item?;
        }
        if let Some(e) = self.failure.take() {
            return Err(e);
        }
        let path = self.records.path().to_path_buf();
        let meta = self
            .records
            .meta
            .take()
            .ok_or_else(|| missing_meta(&path, false))?;
        Ok(StreamSummary {
            path,
            meta,
            warnings: self.warnings,
            episodes: self.episodes,
            bytes: self.input.bytes(),
        })
    }

    fn io_error(&self, e: std::io::Error) -> DatasetError {
        DatasetError::new(self.records.path(), ErrorKind::Io(e))
    }

    /// Runs until the next episode, the end (`Ok(None)`) or an error.
    fn step(&mut self) -> Result<Option<Episode>, DatasetError> {
        loop {
            match self.phase {
                Phase::Done => return Ok(None),
                Phase::Magic => {
                    self.start()?;
                    self.phase = Phase::Walk;
                }
                Phase::Walk => {
                    if let Some(episode) = self.take_ready() {
                        return Ok(Some(episode));
                    }
                    if let Some(damage) = self.advance()? {
                        self.conclude(damage)?;
                        self.phase = Phase::Tail;
                    }
                }
                Phase::Tail => return self.tail(),
            }
        }
    }

    /// Reads and checks the MCAP magic and hands it to the record walk.
    fn start(&mut self) -> Result<(), DatasetError> {
        let mut magic = [0u8; 8];
        let got = self
            .input
            .read_full(&mut magic)
            .map_err(|e| self.io_error(e))?;
        let problem = match got {
            0 => Some("empty file".to_string()),
            n if n < magic.len() => Some(format!("{n} bytes, shorter than the 8-byte MCAP magic")),
            _ if magic != *mcap::MAGIC => Some("bad magic".to_string()),
            _ => None,
        };
        if let Some(p) = problem {
            return Err(DatasetError::new(
                self.records.path(),
                ErrorKind::NotMcap(p),
            ));
        }
        self.mcap.insert(got).copy_from_slice(&magic);
        self.mcap.notify_read(got);
        Ok(())
    }

    /// Takes the first episode in start order off the queue if it is complete and the metadata
    /// is known (while a scenario mismatch is deferred, complete episodes are dropped instead).
    fn take_ready(&mut self) -> Option<Episode> {
        while self.records.meta.is_some() && self.records.front_complete() {
            let p = self.records.pop_front()?;
            if self.deferred.is_some() {
                self.records.release(&p);
                continue;
            }
            if let Err(e) = self.check_scenario(&p.start) {
                self.records.release(&p);
                self.deferred = Some(e);
                continue;
            }
            if !self.keep_yielded {
                self.records.release(&p);
            }
            return p.into_episode();
        }
        None
    }

    /// One step of the record walk (one record, of the file or of the open chunk):
    /// `Ok(Some(damage))` when the walk ended.
    fn advance(&mut self) -> Result<Option<Option<Damage>>, DatasetError> {
        let result = if let Some(record) = self.chunk.next_record() {
            record
                .map_err(Stop::Damage)
                .and_then(|(opcode, data)| self.records.record(opcode, data))
        } else {
            let max = self.records.limits().max_record_bytes;
            let Some(event) = self.mcap.next_event() else {
                return Ok(Some(None));
            };
            match event {
                Err(e) => {
                    return Ok(Some(Some(Damage {
                        after_end: matches!(e, mcap::McapError::BytesAfterEndMagic),
                        detail: mcap_damage(&e, self.offset, max),
                    })))
                }
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    if let Err(e) = self.input.serve(&mut self.mcap, need) {
                        return Err(self.io_error(e));
                    }
                    return Ok(None);
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let at = self.offset;
                    self.offset += 9 + data.len() as u64;
                    if opcode == op::CHUNK {
                        // Its records come from `self.chunk` from the next step on.
                        self.chunk.open(data, at, max).map_err(Stop::Damage)
                    } else {
                        self.records.record(opcode, data)
                    }
                }
            }
        };
        match result {
            Ok(()) => Ok(None),
            Err(Stop::Damage(detail)) => Ok(Some(Some(Damage {
                detail,
                after_end: false,
            }))),
            Err(Stop::Invalid(e)) => Err(e),
        }
    }

    /// After the walk: damage, the footer and the metadata, then a deferred scenario mismatch.
    fn conclude(&mut self, damage: Option<Damage>) -> Result<(), DatasetError> {
        let path = self.records.path();
        let fail = |kind: ErrorKind| DatasetError::new(path, kind);
        let complete = self.records.completed;
        match (&damage, self.recover) {
            (Some(Damage { detail, after_end }), false) => {
                // A finished file ends with the end magic; one that does not was cut short.
                let finished = *after_end || {
                    if let Err(e) = self.input.drain() {
                        return Err(fail(ErrorKind::Io(e)));
                    }
                    self.input.ends_with_magic()
                };
                return Err(fail(if finished {
                    ErrorKind::Corrupt {
                        detail: detail.clone(),
                        recoverable: Some(complete),
                    }
                } else {
                    ErrorKind::Truncated {
                        detail: detail.clone(),
                        complete_episodes: complete,
                    }
                }));
            }
            (Some(Damage { detail, .. }), true) => self.warnings.push(format!(
                "stopped reading at damaged or missing data ({detail}); kept the {complete} \
                 complete episodes before it"
            )),
            (None, false) if !self.records.data_end || !self.records.footer => {
                return Err(fail(ErrorKind::Corrupt {
                    detail: "no data end record or footer".into(),
                    recoverable: Some(complete),
                }))
            }
            (None, true) if !self.records.footer => self.warnings.push(
                "the file has no footer (the writer did not finish it); read it up to its last \
                 complete record"
                    .into(),
            ),
            (None, true) if !self.input.ends_with_magic() => self.warnings.push(
                "the file does not end with the MCAP end magic (cut short after its footer?)"
                    .into(),
            ),
            (None, _) => {}
        }
        if self.records.meta.is_none() {
            return Err(missing_meta(path, damage.is_some()));
        }
        match self.deferred.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// After the end-of-file checks: the episodes still held, in start order.
    fn tail(&mut self) -> Result<Option<Episode>, DatasetError> {
        while let Some(p) = self.records.pop_front() {
            self.check_scenario(&p.start)?;
            let (id, samples) = (p.start.episode, p.samples.len());
            if !(self.keep_yielded && p.end.is_some()) {
                self.records.release(&p);
            }
            match p.into_episode() {
                Some(episode) => return Ok(Some(episode)),
                None if self.recover => self.warnings.push(format!(
                    "dropped episode {id}: incomplete ({samples} samples, no end message)"
                )),
                None => {
                    return Err(DatasetError {
                        episode: Some(id),
                        ..DatasetError::new(self.records.path(), ErrorKind::Incomplete { samples })
                    })
                }
            }
        }
        Ok(None)
    }

    /// The episode's scenario must be the metadata's (known when this is called).
    fn check_scenario(&self, start: &EpisodeStart) -> Result<(), DatasetError> {
        let Some(meta) = &self.records.meta else {
            return Ok(());
        };
        if start.scenario == meta.scenario_name {
            return Ok(());
        }
        Err(DatasetError::at(
            self.records.path(),
            Problem::field(
                "scenario",
                format!(
                    "= {:?} but the file's metadata says scenario {:?}",
                    start.scenario, meta.scenario_name
                ),
            )
            .in_episode(Some(start.episode)),
        ))
    }
}

impl<R: Read> Iterator for EpisodeStream<R> {
    type Item = Result<Episode, DatasetError>;

    /// The next complete episode in start order; `Some(Err(_))` once on error, then `None`.
    fn next(&mut self) -> Option<Self::Item> {
        match self.step() {
            Ok(Some(episode)) => {
                self.episodes += 1;
                Some(Ok(episode))
            }
            Ok(None) => {
                self.phase = Phase::Done;
                None
            }
            Err(e) => {
                self.phase = Phase::Done;
                self.failure = Some(e.duplicate());
                Some(Err(e))
            }
        }
    }
}

/// After `None` (or an `Err`), the stream only ever yields `None`.
impl<R: Read> std::iter::FusedIterator for EpisodeStream<R> {}

fn missing_meta(path: &Path, damaged: bool) -> DatasetError {
    let where_ = if damaged { " before the damage" } else { "" };
    DatasetError::new(
        path,
        ErrorKind::Metadata(format!(
            "no metadata record named {METADATA_NAME:?}{where_} (is this a playsafe dataset?)"
        )),
    )
}

/// mcap's error as the damage's description, naming the limit and how to raise it where a
/// length is over [`crate::ReadLimits::max_record_bytes`]. `at` is where the record being read
/// starts.
fn mcap_damage(e: &mcap::McapError, at: u64, max: u64) -> String {
    match e {
        mcap::McapError::RecordTooLarge { opcode, len } => format!(
            "the record at byte {at} (opcode {opcode:#04x}) states a length of {}",
            over(*len, Limit::Record, max)
        ),
        mcap::McapError::ChunkTooLarge(len) => format!(
            "the chunk at byte {at} states a length of {}",
            over(*len, Limit::Record, max)
        ),
        e => e.to_string(),
    }
}
