//! Reading the source of an [`crate::EpisodeStream`] in pieces, for mcap's sans-io
//! `LinearReader`: each read request is served with at least the bytes it asks for (or all that
//! is left), short reads and `Interrupted` are handled, and the length and last 8 bytes of what
//! was read are kept for the end-magic check.

use std::io::Read;

use mcap::sans_io::LinearReader;

/// How much is read from the source at a time.
const PIECE: usize = 64 << 10;

/// The source, read in pieces, with what is needed about the bytes seen.
pub(crate) struct Input<R> {
    inner: R,
    /// The piece buffer (allocated on first use).
    piece: Vec<u8>,
    seen: Seen,
    /// The source reported its end.
    eof: bool,
}

/// The length and the last bytes of what was read.
struct Seen {
    bytes: u64,
    /// The last 8 bytes read (right-aligned while fewer were read).
    tail: [u8; 8],
}

impl Seen {
    fn note(&mut self, data: &[u8]) {
        self.bytes += data.len() as u64;
        let n = data.len().min(self.tail.len());
        self.tail.copy_within(n.., 0);
        let keep = self.tail.len() - n;
        self.tail[keep..].copy_from_slice(&data[data.len() - n..]);
    }
}

impl<R: Read> Input<R> {
    pub(crate) fn new(inner: R) -> Self {
        Input {
            inner,
            piece: Vec::new(),
            seen: Seen {
                bytes: 0,
                tail: [0; 8],
            },
            eof: false,
        }
    }

    /// One `read` into `buf`, retrying on `Interrupted`; `Ok(0)` at the end of the source
    /// (and from then on).
    fn read_some(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.eof {
            return Ok(0);
        }
        loop {
            match self.inner.read(buf) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(0);
                }
                Ok(n) => {
                    self.seen.note(&buf[..n]);
                    return Ok(n);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// Reads one piece into the piece buffer; returns its length (0 at the end).
    fn read_piece(&mut self) -> std::io::Result<usize> {
        let mut piece = std::mem::take(&mut self.piece);
        if piece.is_empty() {
            piece = vec![0; PIECE];
        }
        let n = self.read_some(&mut piece);
        self.piece = piece;
        n
    }

    /// Fills `buf` as far as the source allows; returns how much was read.
    pub(crate) fn read_full(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut got = 0;
        while got < buf.len() {
            match self.read_some(&mut buf[got..])? {
                0 => break,
                n => got += n,
            }
        }
        Ok(got)
    }

    /// Serves a read request of the linear reader: hands it at least `need` bytes, or all that
    /// is left (none tells it the source ended).
    pub(crate) fn serve(&mut self, mcap: &mut LinearReader, need: usize) -> std::io::Result<()> {
        let mut given = 0;
        while given < need.max(1) {
            let n = self.read_piece()?;
            if n == 0 {
                break;
            }
            mcap.insert(n).copy_from_slice(&self.piece[..n]);
            mcap.notify_read(n);
            given += n;
        }
        if given == 0 {
            mcap.notify_read(0);
        }
        Ok(())
    }

    /// Reads the rest of the source, keeping only its length and last bytes.
    pub(crate) fn drain(&mut self) -> std::io::Result<()> {
        while self.read_piece()? > 0 {}
        Ok(())
    }

    /// How many bytes were read from the source.
    pub(crate) fn bytes(&self) -> u64 {
        self.seen.bytes
    }

    /// Whether the source, read to its end, ends with the MCAP end magic after more than the
    /// two magics.
    pub(crate) fn ends_with_magic(&self) -> bool {
        self.seen.bytes > 2 * mcap::MAGIC.len() as u64 && self.seen.tail == *mcap::MAGIC
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seen_keeps_the_last_eight_bytes() {
        let mut seen = Seen {
            bytes: 0,
            tail: [0; 8],
        };
        seen.note(b"ab");
        assert_eq!(&seen.tail, b"\0\0\0\0\0\0ab");
        seen.note(b"");
        seen.note(b"cdefg");
        assert_eq!(&seen.tail, b"\0abcdefg");
        seen.note(b"0123456789");
        assert_eq!(&seen.tail, b"23456789");
        seen.note(b"x");
        assert_eq!((&seen.tail, seen.bytes), (b"3456789x", 18));
    }

    /// Hands out three bytes per read.
    struct Dribble<'a>(&'a [u8]);

    impl Read for Dribble<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = buf.len().min(self.0.len()).min(3);
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    #[test]
    fn a_request_is_served_in_full_from_short_reads() {
        let data: Vec<u8> = (0..20).collect();
        let mut input = Input::new(Dribble(&data));
        let mut mcap = LinearReader::new();
        input.serve(&mut mcap, 10).unwrap();
        assert_eq!(input.seen.bytes, 12, "four reads of three bytes");
        input.serve(&mut mcap, 1).unwrap();
        assert_eq!(input.seen.bytes, 15);
        input.drain().unwrap();
        assert!(input.eof);
        assert_eq!(input.seen.bytes, 20);
        assert_eq!(input.seen.tail, data[12..]);
        assert!(!input.ends_with_magic());
    }
}
