//! The dataset reader (DESIGN.md §6: "the reader rejects malformed or inconsistent input with a
//! clear error naming the file, episode and step").
//!
//! The reader streams: [`read_file`], [`read_file_with`] and [`read_bytes`] collect an
//! [`EpisodeStream`], which reads the source in 64 KiB pieces, walks the records with mcap's
//! sans-io `LinearReader` with every CRC checked (chunks before any of their records are used),
//! and holds only the episodes not yet complete (stream module docs). These functions keep
//! every episode, so the [`Dataset`] they return is in memory, up to
//! [`ReadLimits::max_file_bytes`] of decoded data; use [`EpisodeStream`] directly to process a
//! dataset larger than that. Strict mode requires a finished file; recover mode stops quietly
//! at the first damage and keeps every complete episode before it (`FORMAT.md` "Crash
//! behaviour").

use std::io::Read;
use std::path::Path;

use crate::error::DatasetError;
use crate::limits::ReadLimits;
use crate::model::Dataset;
use crate::stream::EpisodeStream;

/// How to read a dataset file. `ReadOptions::default()` reads strictly with
/// [`ReadLimits::DEFAULT`]; write `ReadOptions { recover: true, ..Default::default() }` to
/// recover.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Recover what a crashed or cut writer left: read linearly up to the first damage, keep
    /// every complete episode, drop incomplete ones, and report both in
    /// [`Dataset::warnings`]. Invalid *content* (bad JSON, NaN, wrong order) is still an error.
    pub recover: bool,
    /// How much the file may make the reader hold (records, chunks, episodes, the whole
    /// dataset); [`ReadLimits::from_env`] reads them from the environment.
    pub limits: ReadLimits,
}

/// Reads and validates a dataset file, strictly: any damage or inconsistency is an error.
pub fn read_file(path: impl AsRef<Path>) -> Result<Dataset, DatasetError> {
    read_file_with(path, &ReadOptions::default())
}

/// Reads and validates a dataset file with the given options. The file is streamed
/// ([`EpisodeStream::open`]): its bytes are never all in memory, its episodes are (all of
/// them count against [`ReadLimits::max_file_bytes`]).
pub fn read_file_with(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<Dataset, DatasetError> {
    collect(EpisodeStream::open(path, opts)?)
}

/// Reads a dataset from bytes already in memory (e.g. after hashing them); `path` names the
/// source in errors and in [`Dataset::path`]. The limits apply as for [`read_file_with`].
pub fn read_bytes(
    path: impl AsRef<Path>,
    bytes: &[u8],
    opts: &ReadOptions,
) -> Result<Dataset, DatasetError> {
    collect(EpisodeStream::new(path, bytes, opts))
}

/// Every episode of the stream, then its summary, as a [`Dataset`].
fn collect<R: Read>(stream: EpisodeStream<R>) -> Result<Dataset, DatasetError> {
    let mut stream = stream.keep_yielded();
    let episodes = stream.by_ref().collect::<Result<Vec<_>, _>>()?;
    let summary = stream.finish()?;
    Ok(Dataset {
        path: summary.path,
        meta: summary.meta,
        episodes,
        warnings: summary.warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;

    #[test]
    fn magic_checks() {
        let e = read_bytes("x.mcap", b"", &ReadOptions::default()).unwrap_err();
        assert_eq!(e.to_string(), "x.mcap: not an MCAP file (empty file)");
        let e = read_bytes("x.mcap", b"\x89MC", &ReadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("shorter than the 8-byte MCAP magic"));
        let e = read_bytes(
            "x.mcap",
            b"hello, world, not mcap",
            &ReadOptions {
                recover: true,
                ..Default::default()
            },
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
        let e = read_bytes(
            "x.mcap",
            mcap::MAGIC,
            &ReadOptions {
                recover: true,
                ..Default::default()
            },
        )
        .unwrap_err();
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
