//! The MCAP walk of the data binding (DESIGN.md §4.1, format: `crates/dataset/FORMAT.md` §1,
//! §3): the smallest reader that hands over the JSON messages of the episode start and sample
//! channels, in file order, and the SHA-256 of exactly the bytes read.
//!
//! The mcap crate's sans-io `LinearReader` walks the file records, checking the magics, the
//! data section and summary CRCs, that nothing follows the end magic, and that no record is
//! over [`MAX_RECORD_BYTES`]. It hands chunks over whole (`emit_chunks`): they are decompressed
//! here to exactly their declared size, at most [`MAX_RECORD_BYTES`] (a chunk holding more or
//! less than it declares is damage: the crate would skip the excess as padding), their CRC is
//! checked, and their records are walked. Only Channel and Message records are parsed; the
//! summary section (after Data End) repeats the data section and is skipped.

use super::{MAX_FILE_BYTES, MAX_RECORD_BYTES};
use mcap::records::{op, Channel, ChunkHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::fs::File;
use std::io::{ErrorKind, Read};

/// How much is read from a file at a time (more when a record needs it).
const PIECE: usize = 64 << 10;
pub(super) const START_TOPIC: &str = "/playsafe/episode/start";
pub(super) const SAMPLE_TOPIC: &str = "/playsafe/sample";

/// What a channel carries.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Topic {
    /// `/playsafe/episode/start`.
    Start,
    /// `/playsafe/sample`.
    Sample,
    /// Anything else (not read).
    Other,
}

/// Reads `file` (named `name` in errors) once, handing each message of the start and sample
/// channels to `on` in file order; returns the SHA-256 (lowercase hex) of the bytes read, or
/// the first problem (the file's or `on`'s).
pub(super) fn walk(
    name: &str,
    file: File,
    on: impl FnMut(Topic, &[u8]) -> Result<(), String>,
) -> Result<String, String> {
    Walk {
        name,
        channels: HashMap::new(),
        data_end: false,
        on,
    }
    .read(file)
}

struct Walk<'n, F> {
    name: &'n str,
    channels: HashMap<u16, Topic>,
    /// The Data End record was read: what follows is the summary section.
    data_end: bool,
    on: F,
}

impl<F: FnMut(Topic, &[u8]) -> Result<(), String>> Walk<'_, F> {
    /// A file-level problem.
    fn bad(&self, what: impl std::fmt::Display) -> String {
        format!("{}: {what}", self.name)
    }

    /// Reads the whole file; returns its SHA-256 (lowercase hex) or a file-level problem.
    fn read(&mut self, mut file: File) -> Result<String, String> {
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_check_finishes_after_end_magic(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(MAX_RECORD_BYTES);
        let mut reader = LinearReader::new_with_options(options);
        let mut sha = Sha256::new();
        let mut total = 0u64;
        let name = self.name;
        // Reads one piece into `buf`, hashing exactly what was read.
        let mut piece = |file: &mut File, buf: &mut [u8]| -> Result<usize, String> {
            let got = loop {
                match file.read(buf) {
                    Ok(n) => break n,
                    Err(e) if e.kind() == ErrorKind::Interrupted => {}
                    Err(e) => return Err(format!("{name}: cannot read: {e}")),
                }
            };
            sha.update(&buf[..got]);
            total += got as u64;
            if total > MAX_FILE_BYTES {
                return Err(format!("{name}: larger than {MAX_FILE_BYTES} bytes"));
            }
            Ok(got)
        };
        while let Some(event) = reader.next_event() {
            match event {
                Err(e) => return Err(self.bad(format!("malformed MCAP: {e}"))),
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let got = piece(&mut file, reader.insert(need.max(PIECE)))?;
                    reader.notify_read(got);
                }
                Ok(LinearReadEvent::Record { opcode, data }) => self.record(opcode, data, false)?,
            }
        }
        // The walk ends at the end of the file; hash anything left all the same.
        let mut rest = [0u8; 4096];
        while piece(&mut file, &mut rest)? > 0 {}
        Ok(format!("{:x}", sha.finalize()))
    }

    /// Handles one record (file-level, or from inside a chunk).
    fn record(&mut self, opcode: u8, data: &[u8], in_chunk: bool) -> Result<(), String> {
        if self.data_end {
            return Ok(());
        }
        match opcode {
            op::DATA_END if !in_chunk => self.data_end = true,
            op::CHANNEL | op::MESSAGE | op::CHUNK => {
                let record = mcap::parse_record(opcode, data).map_err(|e| {
                    self.bad(format!(
                        "malformed MCAP: record with opcode {opcode:#04x}: {e}"
                    ))
                })?;
                match record {
                    Record::Channel(c) => self.channel(c)?,
                    Record::Message { header, data } => self.message(header.channel_id, &data)?,
                    Record::Chunk { .. } if in_chunk => {
                        return Err(self.bad("malformed MCAP: a chunk inside a chunk"))
                    }
                    Record::Chunk { header, data } => self.chunk(&header, &data)?,
                    _ => {}
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Decompresses a chunk to exactly its declared size, checks its CRC, walks its records.
    fn chunk(&mut self, header: &ChunkHeader, data: &[u8]) -> Result<(), String> {
        let size = header.uncompressed_size;
        if size > MAX_RECORD_BYTES as u64 {
            return Err(self.bad(format!(
                "a chunk declares {size} uncompressed bytes, more than the {MAX_RECORD_BYTES} \
                 accepted"
            )));
        }
        let inflated;
        let body: &[u8] = match header.compression.as_str() {
            "" => data,
            "zstd" => {
                let mut out = Vec::with_capacity(size as usize);
                zstd::stream::read::Decoder::with_buffer(data)
                    .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                    .map_err(|e| self.bad(format!("malformed MCAP: a zstd chunk: {e}")))?;
                inflated = out;
                &inflated
            }
            other => {
                return Err(self.bad(format!(
                    "a chunk compressed with {other:?} (only zstd and uncompressed chunks are \
                     read)"
                )))
            }
        };
        if body.len() as u64 != size {
            let held = if body.len() as u64 > size {
                "more".to_string()
            } else {
                body.len().to_string()
            };
            return Err(self.bad(format!(
                "damaged chunk: it declares {size} uncompressed bytes and holds {held}"
            )));
        }
        if header.uncompressed_crc != 0 && crc32fast::hash(body) != header.uncompressed_crc {
            return Err(self.bad("damaged chunk: its CRC does not match its content"));
        }
        let mut rest = body;
        while !rest.is_empty() {
            let Some((head, tail)) = rest.split_first_chunk::<9>() else {
                return Err(self.bad("damaged chunk: it ends inside a record header"));
            };
            let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
            let Some(len) = usize::try_from(len).ok().filter(|&l| l <= tail.len()) else {
                return Err(self.bad("damaged chunk: a record runs past the chunk's end"));
            };
            self.record(head[0], &tail[..len], true)?;
            rest = &tail[len..];
        }
        Ok(())
    }

    fn channel(&mut self, c: Channel) -> Result<(), String> {
        let topic = match c.topic.as_str() {
            START_TOPIC => Topic::Start,
            SAMPLE_TOPIC => Topic::Sample,
            _ => Topic::Other,
        };
        if topic != Topic::Other && c.message_encoding != "json" {
            return Err(self.bad(format!(
                "channel {:?} has message encoding {:?}, expected \"json\"",
                c.topic, c.message_encoding
            )));
        }
        match self.channels.insert(c.id, topic) {
            Some(old) if old != topic => Err(self.bad(format!(
                "channel id {} is defined twice, with different topics",
                c.id
            ))),
            _ => Ok(()),
        }
    }

    fn message(&mut self, channel: u16, data: &[u8]) -> Result<(), String> {
        let Some(&topic) = self.channels.get(&channel) else {
            return Err(self.bad(format!(
                "a message on channel id {channel}, which is not defined before it"
            )));
        };
        match topic {
            Topic::Other => Ok(()),
            _ => (self.on)(topic, data),
        }
    }
}
