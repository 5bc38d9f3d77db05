//! A `Write + Seek` that hashes every byte it passes on (the recorder's incremental SHA-256).
//!
//! `playsafe_dataset::DatasetWriter` builds each chunk in memory (`mcap::WriteOptions::
//! disable_seeking(true)`), so the `mcap` writer only ever *appends* to its output and asks
//! for the position (`stream_position`, i.e. `seek(SeekFrom::Current(0))`) to fill its
//! indexes; it seeks back only inside its own chunk buffer (mcap 0.26 `src/chunk_sink.rs`,
//! `ChunkSink::seek` on `ChunkMode::Buffered`). So the bytes that reach this writer, in order,
//! are the file's bytes, and their running SHA-256 is the file's SHA-256. Any seek that would
//! move the position is refused with an I/O error: it would make the hash wrong, and must
//! never happen silently.

use std::io::{self, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex, PoisonError};

use sha2::{Digest, Sha256};

/// The running hash and length of what a [`HashingWriter`] has passed on.
#[derive(Clone, Default)]
pub(crate) struct Tally {
    hasher: Sha256,
    len: u64,
}

impl Tally {
    /// SHA-256 of the bytes passed on so far, lowercase hex (as
    /// `playsafe_certify::format::sha256_hex` of the same bytes).
    pub(crate) fn sha256_hex(&self) -> String {
        playsafe_certify::format::lower_hex(&self.hasher.clone().finalize())
    }
}

/// A shared view of a [`HashingWriter`]'s [`Tally`], kept by whoever owns the writer's owner
/// (`DatasetWriter` gives no access to its output while it writes).
#[derive(Clone, Default)]
pub(crate) struct TallyHandle(Arc<Mutex<Tally>>);

impl TallyHandle {
    /// A copy of the tally now.
    pub(crate) fn get(&self) -> Tally {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Bytes passed on so far.
    pub(crate) fn len(&self) -> u64 {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).len
    }
}

/// Passes writes to `inner`, hashing exactly the bytes `inner` accepted. Put any buffering
/// (`BufWriter`) *inside* it: then the hash covers the bytes handed to the buffer, which are
/// the file's bytes once the buffer is flushed (`DatasetWriter::write_episode` flushes).
pub(crate) struct HashingWriter<W> {
    inner: W,
    tally: TallyHandle,
}

impl<W> HashingWriter<W> {
    /// Wraps `inner` (assumed empty: a new file) and returns the handle to its tally.
    pub(crate) fn new(inner: W) -> (Self, TallyHandle) {
        let tally = TallyHandle::default();
        (
            HashingWriter {
                inner,
                tally: tally.clone(),
            },
            tally,
        )
    }
}

impl<W: Write> Write for HashingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        let mut t = self.tally.0.lock().unwrap_or_else(PoisonError::into_inner);
        t.hasher.update(&buf[..n]);
        t.len += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl<W> Seek for HashingWriter<W> {
    /// Only seeks that stay where the writer is (`Current(0)`, `Start(len)`, `End(0)`: the
    /// file is only ever appended to) are allowed; anything else is an
    /// [`io::ErrorKind::Unsupported`] error.
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let len = self.tally.len();
        match pos {
            SeekFrom::Current(0) | SeekFrom::End(0) => Ok(len),
            SeekFrom::Start(p) if p == len => Ok(len),
            other => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                format!(
                    "the recorder's hashing writer only appends (asked to seek to {other:?} \
                     at byte {len}); a seek would make the file's SHA-256 wrong"
                ),
            )),
        }
    }

    fn stream_position(&mut self) -> io::Result<u64> {
        Ok(self.tally.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hash and length are those of the bytes accepted, however they were split.
    #[test]
    fn hashes_what_was_written() {
        let (mut w, tally) = HashingWriter::new(Vec::new());
        w.write_all(b"hello ").unwrap();
        assert_eq!(w.stream_position().unwrap(), 6);
        w.write_all(b"world").unwrap();
        w.flush().unwrap();
        assert_eq!(tally.len(), 11);
        assert_eq!(
            tally.get().sha256_hex(),
            playsafe_certify::format::sha256_hex(b"hello world")
        );
        assert_eq!(w.inner, b"hello world");
        // The hash of a copy does not consume the running state.
        w.write_all(b"!").unwrap();
        assert_eq!(
            tally.get().sha256_hex(),
            playsafe_certify::format::sha256_hex(b"hello world!")
        );
    }

    /// A seek that would move is an error, never a silent wrong hash; no-op seeks are fine.
    #[test]
    // `seek(Current(0))` itself is under test (`stream_position` is overridden).
    #[allow(clippy::seek_from_current)]
    fn refuses_seeks_that_move() {
        let (mut w, _) = HashingWriter::new(Vec::new());
        w.write_all(b"abcdef").unwrap();
        assert_eq!(w.seek(SeekFrom::Current(0)).unwrap(), 6);
        assert_eq!(w.seek(SeekFrom::Start(6)).unwrap(), 6);
        assert_eq!(w.seek(SeekFrom::End(0)).unwrap(), 6);
        for bad in [SeekFrom::Start(0), SeekFrom::Current(-1), SeekFrom::End(2)] {
            let e = w.seek(bad).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::Unsupported, "{bad:?}");
            assert!(e.to_string().contains("only appends"), "{e}");
        }
    }

    /// Only the bytes the inner writer accepted are hashed (a short write).
    #[test]
    fn a_short_write_hashes_only_what_was_taken() {
        struct Short(Vec<u8>);
        impl Write for Short {
            fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
                let n = buf.len().min(3);
                self.0.extend_from_slice(&buf[..n]);
                Ok(n)
            }
            fn flush(&mut self) -> io::Result<()> {
                Ok(())
            }
        }
        let (mut w, tally) = HashingWriter::new(Short(Vec::new()));
        assert_eq!(w.write(b"abcdefgh").unwrap(), 3);
        assert_eq!(tally.len(), 3);
        assert_eq!(
            tally.get().sha256_hex(),
            playsafe_certify::format::sha256_hex(b"abc")
        );
    }
}
