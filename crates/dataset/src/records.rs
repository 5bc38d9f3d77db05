//! The record-level state of the dataset reader: what the records read so far say (Header,
//! schemas, channels, the `playsafe` metadata record, messages), validated record by record
//! (`FORMAT.md` "Validity rules" 1–7), and the episodes started but not yet handed out.
//!
//! [`crate::EpisodeStream`] drives it: it feeds the records mcap's `LinearReader` yields (and
//! those of the chunks it opens), takes complete episodes off the front of the queue in start
//! order, and applies the end-of-file rules itself. Episodes already handed out are remembered
//! by id only (with their start number), so a duplicate id or a message after an episode's end
//! is still an error.
//!
//! **Limits.** What is held is counted against [`crate::ReadLimits`] as it is added
//! ([`Usage`]): each episode's decoded messages against `max_episode_bytes`, and the episodes
//! held plus the bookkeeping (schemas, channels, the metadata, the ids seen) against
//! `max_file_bytes`. A message is checked before it is decoded, by an upper bound of what
//! decoding it can allocate ([`limits::json_bound`]), and after, by its decoded size.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};

use mcap::records::{op, Record};

use crate::error::{DatasetError, ErrorKind, Problem};
use crate::limits::{self, Limit, ReadLimits, Usage};
use crate::model::{Episode, EpisodeEnd, EpisodeStart, FileMeta, Sample};
use crate::schema::{MsgKind, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::wire::{self, Decoded};
use crate::{validate, FORMAT, METADATA_NAME};

/// An episode being read (or complete and waiting for the episodes started before it).
pub(crate) struct Pending {
    pub start: EpisodeStart,
    pub samples: Vec<Sample>,
    pub end: Option<EpisodeEnd>,
    /// Its decoded size so far, counted in [`Records::usage`] while it is held.
    pub bytes: u64,
}

impl Pending {
    /// The episode, if its end message was read.
    pub fn into_episode(self) -> Option<Episode> {
        let end = self.end?;
        Some(Episode {
            start: self.start,
            samples: self.samples,
            end,
        })
    }
}

/// What stopped the record walk early.
pub(crate) enum Stop {
    /// MCAP-level damage (CRC, parse, length, end of file): recoverable.
    Damage(String),
    /// Invalid content: always an error.
    Invalid(DatasetError),
}

/// The state built from the records read so far.
pub(crate) struct Records {
    path: PathBuf,
    records: usize,
    /// Written by [`crate::DatasetWriter`] (per the Header's library): message sequence
    /// numbers then run 0, 1, 2, ... and a jump means records were lost.
    own_writer: bool,
    messages: u64,
    /// A Data End record was read.
    pub data_end: bool,
    /// A Footer record was read.
    pub footer: bool,
    /// The `playsafe` metadata record, once read.
    pub meta: Option<FileMeta>,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, (MsgKind, mcap::records::Channel)>,
    /// Episodes started and not yet taken, in start order; the front one is start number
    /// `front` (the first start message read is number 0).
    open: VecDeque<Pending>,
    front: u64,
    /// Every episode id started so far and its start number: below `front` it was taken off
    /// the queue, which only happens to complete episodes (or at the end of the file).
    by_id: HashMap<u64, u64>,
    /// How many end messages were accepted (complete episodes, taken or not).
    pub completed: usize,
    /// The most episodes held in `open` at once.
    peak: usize,
    /// What is held, against the limits.
    usage: Usage,
}

/// The bytes counted for a schema besides its strings and data (the map entry).
const SCHEMA_BYTES: u64 = 128;
/// The bytes counted for a channel besides its strings (the map entry).
const CHANNEL_BYTES: u64 = 256;
/// The bytes counted for each key-value pair of a string map besides the strings (its share
/// of a B-tree node).
const PAIR_BYTES: u64 = 128;

impl Records {
    pub fn new(path: PathBuf, limits: ReadLimits) -> Self {
        Records {
            path,
            records: 0,
            own_writer: false,
            messages: 0,
            data_end: false,
            footer: false,
            meta: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            open: VecDeque::new(),
            front: 0,
            by_id: HashMap::new(),
            completed: 0,
            peak: 0,
            usage: Usage::new(limits),
        }
    }

    /// The limits read under.
    pub fn limits(&self) -> &ReadLimits {
        &self.usage.limits
    }

    /// Stops counting an episode taken off the queue against the file limit (dropped, or
    /// handed to a caller that keeps it on its own account).
    pub fn release(&mut self, p: &Pending) {
        self.usage.release(p.bytes);
    }

    /// The file named in errors.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many episodes are held (started and not yet taken).
    pub fn held(&self) -> usize {
        self.open.len()
    }

    /// The most episodes held at once so far.
    pub fn peak(&self) -> usize {
        self.peak
    }

    /// Whether the first episode in start order is complete.
    pub fn front_complete(&self) -> bool {
        self.open.front().is_some_and(|p| p.end.is_some())
    }

    /// Takes the first episode in start order off the queue (complete or not).
    pub fn pop_front(&mut self) -> Option<Pending> {
        let p = self.open.pop_front()?;
        self.front += 1;
        Some(p)
    }

    fn invalid(&self, p: Problem) -> Stop {
        Stop::Invalid(DatasetError::at(&self.path, p))
    }

    /// Counts `bytes` of bookkeeping (`what`: "schema 3", ...) against the file limit.
    fn hold(&mut self, bytes: u64, what: &dyn Fn() -> String) -> Result<(), Stop> {
        self.usage
            .add(bytes, Some(what))
            .map_err(|k| self.invalid(Problem::new(k)))
    }

    /// Handles one record as yielded by the linear reader.
    pub fn record(&mut self, opcode: u8, data: &[u8]) -> Result<(), Stop> {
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
        // mcap's parser reserves the length a string states before reading it.
        crate::chunk::check_lengths(opcode, data)
            .map_err(|e| Stop::Damage(format!("a record {e}")))?;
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
                self.message(header.channel_id, header.sequence, &data)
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
        if let Some(old) = self.schemas.get(&h.id) {
            if old.0 != h.name || old.1 != h.encoding || old.2 != data {
                return Err(self.invalid(Problem::new(ErrorKind::Channel(format!(
                    "schema id {} is defined twice, differently ({:?} and {:?})",
                    h.id, old.0, h.name
                )))));
            }
            return Ok(());
        }
        let bytes = SCHEMA_BYTES + (h.name.len() + h.encoding.len() + data.len()) as u64;
        self.hold(bytes, &|| format!("schema {}", h.id))?;
        self.schemas
            .insert(h.id, (h.name, h.encoding, data.to_vec()));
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
            return Ok(());
        }
        let bytes = CHANNEL_BYTES
            + (c.topic.len() + c.message_encoding.len()) as u64
            + map_bytes(&c.metadata);
        self.hold(bytes, &|| format!("channel {}", c.id))?;
        self.channels.insert(c.id, (kind, c));
        Ok(())
    }

    fn metadata(&mut self, mut m: BTreeMap<String, String>) -> Result<(), Stop> {
        let bad = |msg: String| Problem::new(ErrorKind::Metadata(msg));
        if self.meta.is_some() {
            return Err(self.invalid(bad(format!("two metadata records named {METADATA_NAME:?}"))));
        }
        self.hold(map_bytes(&m), &|| {
            format!("the {METADATA_NAME:?} metadata record")
        })?;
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

    fn message(&mut self, channel_id: u16, sequence: u32, data: &[u8]) -> Result<(), Stop> {
        let Some(&(kind, _)) = self.channels.get(&channel_id) else {
            return Err(self.invalid(Problem::new(ErrorKind::Channel(format!(
                "a message on channel id {channel_id}, which is not defined before it"
            )))));
        };
        self.check_decode(kind, sequence, data).map_err(|k| {
            let (episode, step) = wire::locate(kind, data);
            self.invalid(Problem::new(k).in_episode(episode).at_step(step))
        })?;
        let decoded = wire::decode(kind, data).map_err(|p| self.invalid(p))?;
        self.apply(decoded).map_err(|p| self.invalid(p))
    }

    /// Before a message is decoded: what decoding it can allocate must fit in an episode and
    /// in what is left of the file limit (module docs).
    fn check_decode(&self, kind: MsgKind, sequence: u32, data: &[u8]) -> Result<(), ErrorKind> {
        let limits = &self.usage.limits;
        let file_left = self.usage.file_left();
        let budget = limits.max_episode_bytes.min(file_left);
        let bound = limits::json_bound(data, budget);
        if bound <= budget {
            return Ok(());
        }
        let message = format!(
            "a {} message ({} bytes, sequence number {sequence})",
            kind.schema_name(),
            data.len()
        );
        Err(if bound > limits.max_episode_bytes {
            ErrorKind::TooLarge {
                what: format!("{message} could take up to"),
                value: bound,
                limit: Limit::Episode,
                max: limits.max_episode_bytes,
            }
        } else {
            ErrorKind::TooLarge {
                what: format!("the decoded data held, with {message}, could take up to"),
                value: self.usage.total.saturating_add(bound),
                limit: Limit::File,
                max: limits.max_file_bytes,
            }
        })
    }

    /// Counts `bytes` more of episode `p` (at `usage`), or the limit's error for it.
    fn grow(usage: &mut Usage, p: &mut Pending, bytes: u64) -> Result<(), Problem> {
        let max = usage.limits.max_episode_bytes;
        let episode = p.bytes.saturating_add(bytes);
        if episode > max {
            return Err(Problem::new(ErrorKind::TooLarge {
                what: "the episode's decoded messages would take".into(),
                value: episode,
                limit: Limit::Episode,
                max,
            }));
        }
        usage.add(bytes, None).map_err(Problem::new)?;
        p.bytes = episode;
        Ok(())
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
                let mut p = Pending {
                    start,
                    samples: Vec::new(),
                    end: None,
                    bytes: 0,
                };
                // The id stays in `by_id` after the episode is handed out: counted apart.
                self.usage
                    .add(limits::ID_BYTES, None)
                    .map_err(|k| Problem::new(k).in_episode(Some(id)))?;
                let bytes = limits::start_bytes(&p.start);
                Self::grow(&mut self.usage, &mut p, bytes).map_err(|e| e.in_episode(Some(id)))?;
                self.by_id.insert(id, self.front + self.open.len() as u64);
                self.open.push_back(p);
                self.peak = self.peak.max(self.open.len());
            }
            Decoded::Sample { episode, sample } => {
                let p = Self::pending(&self.by_id, self.front, &mut self.open, episode, "sample")
                    .map_err(|p| p.at_step(Some(sample.k)))?;
                let Some(p) = p.filter(|p| p.end.is_none()) else {
                    return Err(Problem::order(format!(
                        "sample k = {} after the episode's end message",
                        sample.k
                    ))
                    .in_episode(Some(episode))
                    .at_step(Some(sample.k)));
                };
                let expected = p.samples.len() as u64;
                validate::check_sample(&p.start, expected, p.samples.last(), &sample)?;
                // The sample vector grows by doubling, counted (and reserved) here.
                let (len, capacity) = (p.samples.len(), p.samples.capacity());
                let grow_to = if len < capacity {
                    capacity
                } else {
                    (2 * capacity).max(4)
                };
                let bytes = limits::sample_bytes(&sample)
                    + (grow_to - capacity) as u64 * limits::SAMPLE_SLOT_BYTES;
                Self::grow(&mut self.usage, p, bytes)
                    .map_err(|e| e.in_episode(Some(episode)).at_step(Some(sample.k)))?;
                p.samples.reserve_exact(grow_to - len);
                p.samples.push(sample);
            }
            Decoded::End(end) => {
                let episode = end.episode;
                let p = Self::pending(
                    &self.by_id,
                    self.front,
                    &mut self.open,
                    episode,
                    "end message",
                )?;
                let Some(p) = p.filter(|p| p.end.is_none()) else {
                    return Err(Problem::order("a second end message").in_episode(Some(episode)));
                };
                validate::check_end(&p.start, &p.samples, &end)?;
                p.end = Some(end);
                self.completed += 1;
            }
        }
        Ok(())
    }

    /// The episode `episode` as held, `None` if it was already taken off the queue (it had
    /// ended), or an error if it never started.
    fn pending<'a>(
        by_id: &HashMap<u64, u64>,
        front: u64,
        open: &'a mut VecDeque<Pending>,
        episode: u64,
        what: &str,
    ) -> Result<Option<&'a mut Pending>, Problem> {
        let Some(&number) = by_id.get(&episode) else {
            return Err(Problem::order(format!(
                "{what} for an episode that has not started (no start message before it)"
            ))
            .in_episode(Some(episode)));
        };
        Ok(number
            .checked_sub(front)
            .and_then(|i| open.get_mut(i as usize)))
    }
}

/// The bytes counted for a string map (channel or record metadata).
fn map_bytes(m: &BTreeMap<String, String>) -> u64 {
    m.iter()
        .map(|(k, v)| PAIR_BYTES + (k.len() + v.len()) as u64)
        .sum()
}
