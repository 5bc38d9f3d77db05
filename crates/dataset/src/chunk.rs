//! Chunks, opened by the reader itself (`FORMAT.md` §1 "Chunks" and "Limits"), and the check
//! that a record's length-prefixed fields fit in it before mcap parses it.
//!
//! mcap's `LinearReader` emits each Chunk record whole (`emit_chunks`) and [`Chunk::open`]
//! does the rest, so that every size is checked before work is done: the declared uncompressed
//! size against [`crate::ReadLimits::max_record_bytes`] before a byte is decompressed, then a
//! decompression into a buffer with room for that size (reused from chunk to chunk) that fails
//! if the data holds more, then the size decompressed against the size declared, then the CRC (when non-zero) before any
//! record of the chunk is used. [`Chunk::next_record`] then hands out its records one at a
//! time, so the stream yields each episode as soon as it is complete, as it does outside
//! chunks. (mcap's own chunk reading decompresses as much as a chunk declares, however large,
//! when its CRC is 0, and ignores data beyond the declared size, so a chunk declaring 0 bytes
//! read as empty.)
//!
//! mcap's record parser reserves the length a string field states before reading it, so
//! [`check_lengths`] first walks the fields of the record types the reader parses and checks
//! that each one fits in the record.

use mcap::records::{op, Record};

use crate::limits::{over, Limit};

/// The fixed part of a Chunk record before its `compression` string: message start and end
/// time, uncompressed size, uncompressed CRC.
const CHUNK_FIXED: usize = 8 + 8 + 8 + 4;

/// The records of the chunk being read: its decompressed bytes (the buffer is reused from
/// chunk to chunk) and how far they were handed out.
#[derive(Default)]
pub(crate) struct Chunk {
    records: Vec<u8>,
    pos: usize,
    /// The chunk's byte offset in the file, for errors.
    at: u64,
    /// The zstd context, made at the first compressed chunk.
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

impl Chunk {
    /// Opens the Chunk record `body` found at byte `at` of the file, after every check of the
    /// module docs (`max`: the largest uncompressed size allowed); an `Err` is the damage's
    /// description. Its records then come from [`Self::next_record`].
    pub fn open(&mut self, body: &[u8], at: u64, max: u64) -> Result<(), String> {
        self.records.clear();
        self.pos = 0;
        self.at = at;
        let chunk = |what: String| format!("the chunk at byte {at} {what}");
        check_lengths(op::CHUNK, body).map_err(chunk)?;
        let (header, data) = match mcap::parse_record(op::CHUNK, body) {
            Ok(Record::Chunk { header, data }) => (header, data),
            Ok(_) => unreachable!("a chunk opcode parses as a chunk"),
            Err(e) => return Err(chunk(format!("is malformed: {e}"))),
        };
        let declared = header.uncompressed_size;
        if declared > max {
            return Err(chunk(format!(
                "declares {}",
                over(declared, Limit::Record, max)
            )));
        }
        // `declared <= max`, a limit on what may be allocated, so it fits in memory's sizes.
        let size = usize::try_from(declared).map_err(|_| chunk("is too large".into()))?;
        match header.compression.as_str() {
            "" => {
                if data.len() != size {
                    return Err(chunk(format!(
                        "is not compressed but holds {} bytes of records where it declares \
                         {declared} uncompressed",
                        data.len()
                    )));
                }
                self.records.extend_from_slice(&data);
            }
            "zstd" => {
                // Room for `size` bytes (or as many as the largest chunk before): more data
                // fails to fit, or decompresses to another size than declared.
                self.records.reserve_exact(size);
                let zstd = match &mut self.zstd {
                    Some(z) => z,
                    None => self.zstd.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| chunk(format!("cannot be decompressed: {e}")))?,
                    ),
                };
                let got = zstd
                    .decompress_to_buffer(&data, &mut self.records)
                    .map_err(|e| {
                        chunk(format!(
                            "does not decompress to the {declared} bytes it declares: {e}"
                        ))
                    })?;
                if got != size {
                    return Err(chunk(format!(
                        "decompresses to {got} bytes where it declares {declared}"
                    )));
                }
            }
            "lz4" => {
                // At most one byte more than declared is decompressed: more is damage.
                self.records.reserve_exact(size);
                let mut frame = std::io::Read::take(
                    lz4_flex::frame::FrameDecoder::new(&data[..]),
                    declared.saturating_add(1),
                );
                let got =
                    std::io::Read::read_to_end(&mut frame, &mut self.records).map_err(|e| {
                        chunk(format!(
                            "does not decompress (lz4) to the {declared} bytes it declares: {e}"
                        ))
                    })?;
                if got != size {
                    self.records.clear();
                    return Err(chunk(format!(
                        "decompresses to {}{got} bytes where it declares {declared}",
                        if got > size { "more than " } else { "" }
                    )));
                }
            }
            other => {
                return Err(chunk(format!(
                    "has compression {other:?}; this reader reads \"zstd\", \"lz4\" and \
                     uncompressed (\"\") chunks"
                )))
            }
        }
        if header.uncompressed_crc != 0 {
            let calculated = crc32fast::hash(&self.records);
            if calculated != header.uncompressed_crc {
                self.records.clear();
                return Err(chunk(format!(
                    "has a bad CRC (saved {:08x}, calculated {calculated:08x})",
                    header.uncompressed_crc
                )));
            }
        }
        Ok(())
    }

    /// The byte offset in the file of the chunk being read.
    pub fn at(&self) -> u64 {
        self.at
    }

    /// The next record of the open chunk as `(opcode, body)`, `None` once all were handed
    /// out; an `Err` (damage: a record that does not fit in the chunk) ends the chunk.
    pub fn next_record(&mut self) -> Option<Result<(u8, &[u8]), String>> {
        let rest = &self.records[self.pos..];
        let (&opcode, after) = rest.split_first()?;
        let fits = after.split_first_chunk::<8>().and_then(|(len, body)| {
            let len = usize::try_from(u64::from_le_bytes(*len)).ok()?;
            (len <= body.len()).then_some(len)
        });
        let Some(len) = fits else {
            self.pos = self.records.len();
            return Some(Err(format!(
                "the chunk at byte {}: a record (opcode {opcode:#04x}) in it runs past its end",
                self.at
            )));
        };
        let body = self.pos + 9;
        self.pos = body + len;
        Some(Ok((opcode, &self.records[body..body + len])))
    }
}

/// Checks that each length-prefixed field of a record the reader parses (Header, Schema,
/// Channel, Metadata, Chunk) fits in `body`, walking the fields as mcap's parser reads them;
/// other records pass. An `Err` describes the field that does not fit.
pub(crate) fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut f = Fields { body, at: 0 };
    let result = match opcode {
        op::HEADER => f.string().and_then(|()| f.string()),
        op::SCHEMA => f
            .skip(2)
            .and_then(|()| f.string())
            .and_then(|()| f.string()),
        op::CHANNEL => f
            .skip(4)
            .and_then(|()| f.string())
            .and_then(|()| f.string())
            .and_then(|()| f.string_map()),
        op::METADATA => f.string().and_then(|()| f.string_map()),
        op::CHUNK => f.skip(CHUNK_FIXED).and_then(|()| f.string()),
        _ => Ok(()),
    };
    result.map_err(|field| {
        format!(
            "(record with opcode {opcode:#04x}) has a {field} longer than the {} bytes of the \
             record",
            body.len()
        )
    })
}

/// A cursor over a record's fields.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn left(&self) -> usize {
        self.body.len() - self.at
    }

    fn skip(&mut self, n: usize) -> Result<(), &'static str> {
        if n > self.left() {
            return Err("fixed field");
        }
        self.at += n;
        Ok(())
    }

    fn u32(&mut self) -> Result<u32, &'static str> {
        let at = self.at;
        self.skip(4).map_err(|_| "length field")?;
        let bytes: [u8; 4] = self.body[at..at + 4].try_into().expect("four bytes");
        Ok(u32::from_le_bytes(bytes))
    }

    /// A `u32` length and that many bytes.
    fn string(&mut self) -> Result<(), &'static str> {
        let len = self.u32()? as usize;
        self.skip(len).map_err(|_| "string")
    }

    /// A `u32` byte length, then key and value strings until that many bytes are read.
    fn string_map(&mut self) -> Result<(), &'static str> {
        let len = self.u32()? as usize;
        let start = self.at;
        while self.at - start < len {
            self.string()?;
            self.string()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &[u8]) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    #[test]
    fn lengths_that_fit_pass_and_others_do_not() {
        let mut header = string(b"");
        header.extend(string(b"lib"));
        assert_eq!(check_lengths(op::HEADER, &header), Ok(()));
        let mut bad = string(b"");
        bad.extend(u32::MAX.to_le_bytes());
        let e = check_lengths(op::HEADER, &bad).unwrap_err();
        assert!(e.contains("has a string longer than the 8 bytes"), "{e}");
        assert!(check_lengths(op::HEADER, &[1, 0]).is_err());

        let mut meta = string(b"playsafe");
        let mut map = string(b"k");
        map.extend(string(b"v"));
        meta.extend((map.len() as u32).to_le_bytes());
        meta.extend(&map);
        assert_eq!(check_lengths(op::METADATA, &meta), Ok(()));
        let n = meta.len();
        meta[n - 5] = 200; // the value's length
        assert!(check_lengths(op::METADATA, &meta).is_err());
        assert_eq!(check_lengths(op::MESSAGE, &[]), Ok(()), "not checked");
    }

    fn chunk(uncompressed: u64, crc: u32, compression: &str, data: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        v.extend(0u64.to_le_bytes());
        v.extend(0u64.to_le_bytes());
        v.extend(uncompressed.to_le_bytes());
        v.extend(crc.to_le_bytes());
        v.extend(string(compression.as_bytes()));
        v.extend((data.len() as u64).to_le_bytes());
        v.extend(data);
        v
    }

    fn handed_out(c: &mut Chunk) -> Vec<Result<(u8, Vec<u8>), String>> {
        std::iter::from_fn(|| c.next_record().map(|r| r.map(|(op, b)| (op, b.to_vec())))).collect()
    }

    #[test]
    fn sizes_are_checked_before_and_after_decompressing() {
        let records = [0x80u8, 1, 0, 0, 0, 0, 0, 0, 0, 7];
        let crc = crc32fast::hash(&records);
        let z = zstd::bulk::compress(&records, 3).unwrap();
        let mut c = Chunk::default();
        c.open(&chunk(10, crc, "zstd", &z), 5, 10).unwrap();
        assert_eq!(handed_out(&mut c), vec![Ok((0x80, vec![7]))]);
        c.open(&chunk(10, 0, "", &records), 5, 10).unwrap();
        assert_eq!(handed_out(&mut c), vec![Ok((0x80, vec![7]))]);

        let mut e = |uncompressed, crc, compression, data: &[u8], max| {
            c.open(&chunk(uncompressed, crc, compression, data), 5, max)
                .unwrap_err()
        };
        assert_eq!(
            e(1 << 32, 0, "zstd", &z, 10),
            "the chunk at byte 5 declares 4294967296 bytes, over the limit of 10 bytes per \
             record or chunk (raise it with PLAYSAFE_MAX_RECORD_BYTES=<n>)"
        );
        // Declared 0 with data inside: the reused buffer has room, the size differs.
        let m = e(0, 0, "zstd", &z, 10);
        assert!(
            m.contains("decompresses to 10 bytes where it declares 0"),
            "{m}"
        );
        let m = e(11, 0, "zstd", &z, 100);
        assert!(
            m.contains("decompresses to 10 bytes where it declares 11"),
            "{m}"
        );
        let m = e(9, 0, "", &records, 100);
        assert!(
            m.contains("holds 10 bytes of records where it declares 9"),
            "{m}"
        );
        let m = e(10, crc ^ 1, "zstd", &z, 100);
        assert!(m.contains("bad CRC"), "{m}");
        let m = e(10, 0, "lz4", &z, 100);
        assert!(m.contains("does not decompress (lz4)"), "{m}");
        let m = e(10, 0, "lz3", &z, 100);
        assert!(m.contains("compression \"lz3\""), "{m}");

        // lz4 (the frame format): read, and checked like zstd.
        let mut w = lz4_flex::frame::FrameEncoder::new(Vec::new());
        std::io::Write::write_all(&mut w, &records).unwrap();
        let l = w.finish().unwrap();
        let mut fresh = Chunk::default();
        fresh.open(&chunk(10, crc, "lz4", &l), 5, 10).unwrap();
        assert_eq!(handed_out(&mut fresh), vec![Ok((0x80, vec![7]))]);
        let m = e(9, 0, "lz4", &l, 100);
        assert!(
            m.contains("decompresses to more than 10 bytes where it declares 9"),
            "{m}"
        );
        let m = e(11, 0, "lz4", &l, 100);
        assert!(
            m.contains("decompresses to 10 bytes where it declares 11"),
            "{m}"
        );
        let m = e(10, 0, "lz4", &l[..l.len() / 2], 100);
        assert!(m.contains("does not decompress (lz4)"), "{m}");
        let m = e(10, crc ^ 1, "lz4", &l, 100);
        assert!(m.contains("bad CRC"), "{m}");

        // A fresh buffer has no room: the data does not fit.
        let m = Chunk::default()
            .open(&chunk(0, 0, "zstd", &z), 5, 10)
            .unwrap_err();
        assert!(
            m.contains("does not decompress to the 0 bytes it declares"),
            "{m}"
        );

        c.open(&chunk(9, 0, "", &records[..9]), 5, 10).unwrap();
        let cut = handed_out(&mut c);
        assert_eq!(cut.len(), 1);
        assert!(cut[0].as_ref().unwrap_err().contains("runs past its end"));
    }
}
