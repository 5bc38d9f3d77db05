//! The dataset reader (DESIGN.md §6: "the reader rejects malformed or inconsistent input with a
//! clear error naming the file, episode and step").
//!
//! The whole file is read into memory and walked record by record with mcap's sans-io
//! [`LinearReader`], with every CRC checked (chunks before any of their records are used).
//! Strict mode requires a finished file; recover mode stops quietly at the first damage and
//! keeps every complete episode before it (`FORMAT.md` "Crash behaviour").

use std::collections::HashMap;
use std::path::Path;

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{DatasetError, ErrorKind, Problem};
use crate::model::{Dataset, Episode, EpisodeEnd, EpisodeStart, FileMeta, Sample};
use crate::schema::{MsgKind, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::wire::{self, Decoded};
use crate::{validate, FORMAT, METADATA_NAME};

/// How to read a dataset file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Recover what a crashed or cut writer left: read linearly up to the first damage, keep
    /// every complete episode, drop incomplete ones, and report both in
    /// [`Dataset::warnings`]. Invalid *content* (bad JSON, NaN, wrong order) is still an error.
    pub recover: bool,
}

/// Reads and validates a dataset file, strictly: any damage or inconsistency is an error.
pub fn read_file(path: impl AsRef<Path>) -> Result<Dataset, DatasetError> {
    read_file_with(path, &ReadOptions::default())
}

/// Reads and validates a dataset file with the given options.
pub fn read_file_with(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<Dataset, DatasetError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| DatasetError::new(path, ErrorKind::Io(e)))?;
    read_bytes(path, &bytes, opts)
}

/// Reads a dataset from bytes already in memory (e.g. after hashing them); `path` names the
/// source in errors and in [`Dataset::path`].
pub fn read_bytes(
    path: impl AsRef<Path>,
    bytes: &[u8],
    opts: &ReadOptions,
) -> Result<Dataset, DatasetError> {
    let path = path.as_ref();
    check_magic(bytes).map_err(|m| DatasetError::new(path, ErrorKind::NotMcap(m)))?;
    let mut state = State::new(path);
    let damage = state.run(bytes, opts.recover)?;
    state.conclude(bytes, opts.recover, damage)
}

/// Uncompressed records and chunks larger than this (or than the file) are treated as damage:
/// the bound keeps a corrupt length from making the reader allocate without limit.
const MIN_RECORD_LIMIT: usize = 64 << 20;

fn check_magic(bytes: &[u8]) -> Result<(), String> {
    if bytes.is_empty() {
        return Err("empty file".into());
    }
    if bytes.len() < mcap::MAGIC.len() {
        return Err(format!(
            "{} bytes, shorter than the 8-byte MCAP magic",
            bytes.len()
        ));
    }
    if !bytes.starts_with(mcap::MAGIC) {
        return Err("bad magic".into());
    }
    Ok(())
}

/// An episode being read.
struct Pending {
    start: EpisodeStart,
    samples: Vec<Sample>,
    end: Option<EpisodeEnd>,
}

/// MCAP-level damage that stopped the record walk.
struct Damage {
    detail: String,
    /// The damage is extra bytes after a complete file, not a missing end.
    after_end: bool,
}

/// What stopped the record walk early.
enum Stop {
    /// MCAP-level damage (CRC, parse, length, end of file): recoverable.
    Damage(String),
    /// Invalid content: always an error.
    Invalid(DatasetError),
}

struct State<'p> {
    path: &'p Path,
    records: usize,
    /// Written by [`crate::DatasetWriter`] (per the Header's library): message sequence
    /// numbers then run 0, 1, 2, ... and a jump means records were lost.
    own_writer: bool,
    messages: u64,
    data_end: bool,
    footer: bool,
    meta: Option<FileMeta>,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, (MsgKind, mcap::records::Channel)>,
    episodes: Vec<Pending>,
    by_id: HashMap<u64, usize>,
    warnings: Vec<String>,
}

impl<'p> State<'p> {
    fn new(path: &'p Path) -> Self {
        State {
            path,
            records: 0,
            own_writer: false,
            messages: 0,
            data_end: false,
            footer: false,
            meta: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            episodes: Vec::new(),
            by_id: HashMap::new(),
            warnings: Vec::new(),
        }
    }

    fn invalid(&self, p: Problem) -> Stop {
        Stop::Invalid(DatasetError::at(self.path, p))
    }

    fn complete_episodes(&self) -> usize {
        self.episodes.iter().filter(|e| e.end.is_some()).count()
    }

    /// Walks all records. `Ok(Some(damage))` when MCAP-level damage stopped the walk.
    fn run(&mut self, bytes: &[u8], recover: bool) -> Result<Option<Damage>, DatasetError> {
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(recover)
            .with_check_finishes_after_end_magic(!recover)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(MIN_RECORD_LIMIT.max(bytes.len()));
        let mut reader = LinearReader::new_with_options(options);
        let mut rest = bytes;
        while let Some(event) = reader.next_event() {
            match event {
                Err(e) => {
                    return Ok(Some(Damage {
                        after_end: matches!(e, mcap::McapError::BytesAfterEndMagic),
                        detail: e.to_string(),
                    }))
                }
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.max(1).min(rest.len());
                    let (now, later) = rest.split_at(n);
                    reader.insert(n).copy_from_slice(now);
                    reader.notify_read(n);
                    rest = later;
                }
                Ok(LinearReadEvent::Record { opcode, data }) => match self.record(opcode, data) {
                    Ok(()) => {}
                    Err(Stop::Damage(detail)) => {
                        return Ok(Some(Damage {
                            detail,
                            after_end: false,
                        }))
                    }
                    Err(Stop::Invalid(e)) => return Err(e),
                },
            }
        }
        Ok(None)
    }

    fn record(&mut self, opcode: u8, data: &[u8]) -> Result<(), Stop> {
        self.records += 1;
        if self.records == 1 && opcode != op::HEADER {
            return Err(Stop::Damage(format!(
                "the first record is not a Header (opcode {opcode:#04x})"
            )));
        }
        if self.data_end {
            // The summary section repeats what the data section said; its CRC was checked.
            if opcode == op::FOOTER {
                self.footer = true;
            }
            return Ok(());
        }
        // Only parse the record types this format uses; others (indexes, attachments, private
        // records) are skipped unparsed.
        if !matches!(
            opcode,
            op::HEADER | op::SCHEMA | op::CHANNEL | op::MESSAGE | op::METADATA
        ) {
            match opcode {
                op::DATA_END => self.data_end = true,
                op::FOOTER => self.footer = true,
                _ => {}
            }
            return Ok(());
        }
        let record = mcap::parse_record(opcode, data)
            .map_err(|e| Stop::Damage(format!("record with opcode {opcode:#04x}: {e}")))?;
        match record {
            Record::Header(_) if self.records > 1 => {
                Err(Stop::Damage("a second Header record".into()))
            }
            Record::Header(h) => {
                self.own_writer = h.library.starts_with(crate::writer::LIBRARY_PREFIX);
                Ok(())
            }
            Record::Schema { header, data } => self.schema(header, &data),
            Record::Channel(channel) => self.channel(channel),
            Record::Message { header, data } => {
                let expected = self.messages as u32; // sequence numbers wrap at 2^32
                if self.own_writer && header.sequence != expected {
                    return Err(Stop::Damage(format!(
                        "message sequence number {} where {expected} was expected: records \
                         are missing",
                        header.sequence
                    )));
                }
                self.messages += 1;
                self.message(header.channel_id, &data)
            }
            Record::Metadata(m) if m.name == METADATA_NAME => self.metadata(m.metadata),
            _ => Ok(()),
        }
    }

    fn schema(&mut self, h: mcap::records::SchemaHeader, data: &[u8]) -> Result<(), Stop> {
        if h.id == 0 {
            return Err(self.invalid(Problem::new(ErrorKind::Channel(format!(
                "schema {:?} has id 0, which MCAP reserves for \"no schema\"",
                h.name
            )))));
        }
        let entry = (h.name, h.encoding, data.to_vec());
        if let Some(old) = self.schemas.get(&h.id) {
            if *old != entry {
                return Err(self.invalid(Problem::new(ErrorKind::Channel(format!(
                    "schema id {} is defined twice, differently ({:?} and {:?})",
                    h.id, old.0, entry.0
                )))));
            }
        }
        self.schemas.insert(h.id, entry);
        Ok(())
    }

    fn channel(&mut self, c: mcap::records::Channel) -> Result<(), Stop> {
        let bad = |msg: String| Problem::new(ErrorKind::Channel(msg));
        let Some(kind) = MsgKind::from_topic(&c.topic) else {
            return Err(self.invalid(bad(format!(
                "channel {} has unknown topic {:?} (expected {:?}, {:?} or {:?})",
                c.id,
                c.topic,
                MsgKind::Start.topic(),
                MsgKind::Sample.topic(),
                MsgKind::End.topic()
            ))));
        };
        if c.message_encoding != MESSAGE_ENCODING {
            return Err(self.invalid(bad(format!(
                "channel {:?} has message encoding {:?}, expected {MESSAGE_ENCODING:?}",
                c.topic, c.message_encoding
            ))));
        }
        if c.schema_id == 0 {
            return Err(self.invalid(bad(format!(
                "channel {:?} has no schema, expected schema {:?}",
                c.topic,
                kind.schema_name()
            ))));
        }
        let Some((name, encoding, _)) = self.schemas.get(&c.schema_id) else {
            return Err(self.invalid(bad(format!(
                "channel {:?} refers to schema id {}, which is not defined before it",
                c.topic, c.schema_id
            ))));
        };
        if name != kind.schema_name() {
            return Err(self.invalid(bad(format!(
                "channel {:?} has schema {:?}, expected {:?}",
                c.topic,
                name,
                kind.schema_name()
            ))));
        }
        if encoding != SCHEMA_ENCODING {
            return Err(self.invalid(bad(format!(
                "schema {:?} of channel {:?} has encoding {:?}, expected {SCHEMA_ENCODING:?}",
                name, c.topic, encoding
            ))));
        }
        if let Some((_, old)) = self.channels.get(&c.id) {
            if *old != c {
                return Err(self.invalid(bad(format!(
                    "channel id {} is defined twice, differently ({:?} and {:?})",
                    c.id, old.topic, c.topic
                ))));
            }
        }
        self.channels.insert(c.id, (kind, c));
        Ok(())
    }

    fn metadata(&mut self, mut m: std::collections::BTreeMap<String, String>) -> Result<(), Stop> {
        let bad = |msg: String| Problem::new(ErrorKind::Metadata(msg));
        if self.meta.is_some() {
            return Err(self.invalid(bad(format!("two metadata records named {METADATA_NAME:?}"))));
        }
        let format = m.remove("format").ok_or_else(|| {
            self.invalid(bad(format!(
                "the {METADATA_NAME:?} record has no key \"format\""
            )))
        })?;
        if format != FORMAT {
            return Err(self.invalid(Problem::new(ErrorKind::UnsupportedFormat { found: format })));
        }
        let mut take = |key: &str| {
            m.remove(key)
                .ok_or_else(|| bad(format!("the {METADATA_NAME:?} record has no key {key:?}")))
        };
        let meta = (|| {
            Ok::<_, Problem>(FileMeta {
                scenario_name: take("scenario")?,
                scenario_toml: take("scenario_toml")?,
                program: take("program")?,
                version: take("version")?,
            })
        })()
        .map_err(|p| self.invalid(p))?;
        if let Some(key) = m.keys().next() {
            return Err(self.invalid(bad(format!(
                "the {METADATA_NAME:?} record has an unknown key {key:?}"
            ))));
        }
        if meta.scenario_name.is_empty() {
            return Err(self.invalid(bad("the scenario name is empty".into())));
        }
        self.meta = Some(meta);
        Ok(())
    }

    fn message(&mut self, channel_id: u16, data: &[u8]) -> Result<(), Stop> {
        let Some((kind, _)) = self.channels.get(&channel_id) else {
            return Err(self.invalid(Problem::new(ErrorKind::Channel(format!(
                "a message on channel id {channel_id}, which is not defined before it"
            )))));
        };
        let decoded = wire::decode(*kind, data).map_err(|p| self.invalid(p))?;
        self.apply(decoded).map_err(|p| self.invalid(p))
    }

    fn apply(&mut self, decoded: Decoded) -> Result<(), Problem> {
        match decoded {
            Decoded::Start(start) => {
                let id = start.episode;
                validate::check_start(&start)?;
                if self.by_id.contains_key(&id) {
                    return Err(Problem::order(format!(
                        "duplicate episode id {id}: a start message for it came earlier"
                    ))
                    .in_episode(Some(id)));
                }
                self.by_id.insert(id, self.episodes.len());
                self.episodes.push(Pending {
                    start,
                    samples: Vec::new(),
                    end: None,
                });
            }
            Decoded::Sample { episode, sample } => {
                let p = self
                    .pending(episode, "sample")
                    .map_err(|p| p.at_step(Some(sample.k)))?;
                if p.end.is_some() {
                    return Err(Problem::order(format!(
                        "sample k = {} after the episode's end message",
                        sample.k
                    ))
                    .in_episode(Some(episode))
                    .at_step(Some(sample.k)));
                }
                let expected = p.samples.len() as u64;
                validate::check_sample(&p.start, expected, p.samples.last(), &sample)?;
                p.samples.push(sample);
            }
            Decoded::End(end) => {
                let episode = end.episode;
                let p = self.pending(episode, "end message")?;
                if p.end.is_some() {
                    return Err(Problem::order("a second end message").in_episode(Some(episode)));
                }
                validate::check_end(&p.start, &p.samples, &end)?;
                p.end = Some(end);
            }
        }
        Ok(())
    }

    fn pending(&mut self, episode: u64, what: &str) -> Result<&mut Pending, Problem> {
        let found = self
            .by_id
            .get(&episode)
            .and_then(|&i| self.episodes.get_mut(i));
        found.ok_or_else(|| {
            Problem::order(format!(
                "{what} for an episode that has not started (no start message before it)"
            ))
            .in_episode(Some(episode))
        })
    }

    /// After the walk: damage, metadata and episode completeness, in that order.
    fn conclude(
        mut self,
        bytes: &[u8],
        recover: bool,
        damage: Option<Damage>,
    ) -> Result<Dataset, DatasetError> {
        let fail = |kind: ErrorKind| DatasetError::new(self.path, kind);
        // A finished file ends with the end magic; one that does not was cut short.
        let ends_with_magic = bytes.len() > 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
        match (&damage, recover) {
            (Some(Damage { detail, after_end }), false) => {
                let complete = self.complete_episodes();
                return Err(fail(if ends_with_magic || *after_end {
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
                "stopped reading at damaged or missing data ({detail}); kept the {} complete \
                 episodes before it",
                self.complete_episodes()
            )),
            (None, false) if !self.data_end || !self.footer => {
                return Err(fail(ErrorKind::Corrupt {
                    detail: "no data end record or footer".into(),
                    recoverable: Some(self.complete_episodes()),
                }))
            }
            (None, true) if !self.footer => self.warnings.push(
                "the file has no footer (the writer did not finish it); read it up to its last \
                 complete record"
                    .into(),
            ),
            (None, true) if !ends_with_magic => self.warnings.push(
                "the file does not end with the MCAP end magic (cut short after its footer?)"
                    .into(),
            ),
            (None, _) => {}
        }
        let Some(meta) = self.meta.take() else {
            let where_ = if damage.is_some() {
                " before the damage"
            } else {
                ""
            };
            return Err(fail(ErrorKind::Metadata(format!(
                "no metadata record named {METADATA_NAME:?}{where_} (is this a playsafe dataset?)"
            ))));
        };
        let mut episodes = Vec::with_capacity(self.episodes.len());
        for p in std::mem::take(&mut self.episodes) {
            let id = p.start.episode;
            if p.start.scenario != meta.scenario_name {
                return Err(DatasetError::at(
                    self.path,
                    Problem::field(
                        "scenario",
                        format!(
                            "= {:?} but the file's metadata says scenario {:?}",
                            p.start.scenario, meta.scenario_name
                        ),
                    )
                    .in_episode(Some(id)),
                ));
            }
            match p.end {
                Some(end) => episodes.push(Episode {
                    start: p.start,
                    samples: p.samples,
                    end,
                }),
                None if recover => self.warnings.push(format!(
                    "dropped episode {id}: incomplete ({} samples, no end message)",
                    p.samples.len()
                )),
                None => {
                    return Err(DatasetError {
                        episode: Some(id),
                        ..fail(ErrorKind::Incomplete {
                            samples: p.samples.len(),
                        })
                    })
                }
            }
        }
        Ok(Dataset {
            path: self.path.to_path_buf(),
            meta,
            episodes,
            warnings: self.warnings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magic_checks() {
        let e = read_bytes("x.mcap", b"", &ReadOptions::default()).unwrap_err();
        assert_eq!(e.to_string(), "x.mcap: not an MCAP file (empty file)");
        let e = read_bytes("x.mcap", b"\x89MC", &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("shorter than the 8-byte MCAP magic"));
        let e = read_bytes(
            "x.mcap",
            b"hello, world, not mcap",
            &ReadOptions { recover: true },
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "x.mcap: not an MCAP file (bad magic)");
    }

    #[test]
    fn magic_alone_is_truncated() {
        let e = read_bytes("x.mcap", mcap::MAGIC, &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(
                e.kind,
                ErrorKind::Truncated {
                    complete_episodes: 0,
                    ..
                }
            ),
            "{e}"
        );
        let e = read_bytes("x.mcap", mcap::MAGIC, &ReadOptions { recover: true }).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Metadata(_)), "{e}");
    }

    #[test]
    fn missing_file_is_an_io_error_naming_it() {
        let e = read_file("/nonexistent/dir/a.mcap").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/dir/a.mcap: I/O error"),
            "{e}"
        );
    }
}
