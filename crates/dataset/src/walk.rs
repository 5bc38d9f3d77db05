//! The capped record walk of any MCAP file, for readers of other formats than playsafe's own
//! (a ROS 2 bag, a Foxglove recording: crate `playsafe-bag`): the same reading as
//! [`crate::EpisodeStream`]'s — the source in pieces, mcap's sans-io `LinearReader` with the
//! CRCs checked and the record length capped, each chunk opened by `crate::chunk` (its
//! declared size checked before a byte is decompressed, then its CRC), and every
//! length-prefixed field of the records mcap parses checked to fit before it is parsed — with
//! each record handed to the caller, who needs no other guard to `mcap::parse_record` it.

use std::io::BufReader;
use std::path::Path;

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::chunk::{check_lengths, Chunk};
use crate::error::{DatasetError, ErrorKind};
use crate::input::Input;
use crate::limits::ReadLimits;

/// How a [`walk_records`] ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WalkEnd {
    /// Bytes read from the file.
    pub bytes: u64,
    /// In recover mode, the damage the walk stopped at (or the missing footer of a file whose
    /// writer never finished it); every record before it was handed out. `None`: the file
    /// was whole.
    pub damage: Option<String>,
}

/// Damage (the file's fault: recoverable) or a failure (the caller's error, or I/O).
enum Stop {
    Damage(String),
    Fail(DatasetError),
}

/// Walks the records of the MCAP file at `path`, chunks opened, handing each record other
/// than a Chunk to `f` as `(opcode, body, byte offset of the record or of its chunk)`. An
/// `Err(text)` from `f` stops the walk with that text as the error. Damage (a bad CRC, a
/// record past the end, a chunk over the limits) is an error naming the byte, and so is a
/// file that ends without its footer; with `recover`, the walk stops there instead and says
/// so in [`WalkEnd::damage`] (a recording whose writer was killed is read up to its last
/// whole record or chunk).
pub fn walk_records(
    path: impl AsRef<Path>,
    limits: &ReadLimits,
    recover: bool,
    mut f: impl FnMut(u8, &[u8], u64) -> Result<(), String>,
) -> Result<WalkEnd, DatasetError> {
    let path = path.as_ref();
    let fail = |kind: ErrorKind| DatasetError::new(path, kind);
    let file = playsafe_output::open_regular(path).map_err(|e| fail(ErrorKind::Io(e)))?;
    let mut input = Input::new(BufReader::new(file));
    let mut magic = [0u8; 8];
    let got = input
        .read_full(&mut magic)
        .map_err(|e| fail(ErrorKind::Io(e)))?;
    if got < magic.len() || magic != *mcap::MAGIC {
        return Err(fail(ErrorKind::NotMcap(if got == 0 {
            "empty file".into()
        } else if got < magic.len() {
            format!("{got} bytes, shorter than the 8-byte MCAP magic")
        } else {
            "bad magic".into()
        })));
    }
    let options = LinearReaderOptions::default()
        .with_emit_chunks(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_record_length_limit(limits.record_usize());
    let mut mcap = LinearReader::new_with_options(options);
    mcap.insert(got).copy_from_slice(&magic);
    mcap.notify_read(got);
    let corrupt = |detail: String| {
        fail(ErrorKind::Corrupt {
            detail,
            recoverable: None,
        })
    };
    let mut chunk = Chunk::default();
    let mut offset = mcap::MAGIC.len() as u64;
    let mut footer = false;
    let mut hand = |opcode: u8, body: &[u8], at: u64| -> Result<(), Stop> {
        check_lengths(opcode, body)
            .map_err(|e| Stop::Damage(format!("the record at byte {at} {e}")))?;
        footer |= opcode == op::FOOTER;
        f(opcode, body, at).map_err(|e| Stop::Fail(corrupt(e)))
    };
    let mut walk = || -> Result<(), Stop> {
        loop {
            let at = chunk.at();
            while let Some(record) = chunk.next_record() {
                let (opcode, body) = record.map_err(Stop::Damage)?;
                hand(opcode, body, at)?;
            }
            let Some(event) = mcap.next_event() else {
                return Ok(());
            };
            match event.map_err(|e| Stop::Damage(format!("at byte {offset}: {e}")))? {
                LinearReadEvent::ReadRequest(need) => input
                    .serve(&mut mcap, need)
                    .map_err(|e| Stop::Fail(fail(ErrorKind::Io(e))))?,
                LinearReadEvent::Record { opcode, data } => {
                    let at = offset;
                    offset += 9 + data.len() as u64;
                    if opcode == op::CHUNK {
                        chunk
                            .open(data, at, limits.max_record_bytes)
                            .map_err(Stop::Damage)?;
                    } else {
                        hand(opcode, data, at)?;
                    }
                }
            }
        }
    };
    let damage = match walk() {
        Ok(()) => None,
        Err(Stop::Fail(e)) => return Err(e),
        Err(Stop::Damage(d)) => Some(d),
    };
    let damage = damage.or_else(|| {
        (!footer).then(|| {
            "no footer: the file was not finished (cut short, or its writer was killed)".to_string()
        })
    });
    match damage {
        Some(d) if !recover => Err(corrupt(format!("{d}; --recover reads it up to there"))),
        damage => Ok(WalkEnd {
            bytes: input.bytes(),
            damage,
        }),
    }
}
