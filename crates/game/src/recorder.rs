//! The game's recorder (issue 19): every finished episode written to a dataset file
//! (DESIGN.md §6, `FORMAT.md`) and reported with the SHA-256 the live certificate binds it to
//! (DESIGN.md §4.1, `CertSource.sha256`; the `end` message of `PROTOCOL.md` names the file),
//! at a cost per episode that does not grow with the file.
//!
//! * [`Recordings`] is the synchronous core: one open file per source kind, under
//!   `<dataset_dir>/<kind>/`, each a **new** file written in place so that every episode is
//!   readable (`ReadOptions { recover: true, .. }`) as soon as it is recorded, as
//!   `DatasetWriter::create_new` does. The bytes are hashed as they are written, so an
//!   episode's hash costs a copy of the running SHA-256 state, not a re-read of the file. A file
//!   that reaches [`RecorderConfig::rotate_bytes`] is finished (summary and footer) and the next
//!   episode of that kind starts a new one.
//! * [`Recorder`] is the async front the server uses: one writer thread owning a
//!   [`Recordings`], fed through a bounded queue, so that no tokio worker thread ever waits for
//!   the disk and a burst of episodes waits for a free slot instead of growing memory.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use playsafe_certify::format::CertSource;
use playsafe_dataset::{DatasetWriter, Episode, ErrorKind, FileMeta, SourceKind};

mod front;
mod hashing;
#[cfg(test)]
mod tests;

pub use front::Recorder;
use hashing::{HashingWriter, TallyHandle};

/// The default [`RecorderConfig::rotate_bytes`]: a new file once the current one holds at
/// least 64 MiB.
pub const DEFAULT_ROTATE_BYTES: u64 = 64 << 20;

/// The default [`RecorderConfig::queue`]: episodes that may wait to be written.
pub const DEFAULT_QUEUE: usize = 64;

/// How many names (`…-<n>.mcap`, `…-<n+1>.mcap`, …) a new file tries before giving up when
/// the names are taken.
const NAME_ATTEMPTS: u32 = 1000;

/// Where and how the game records (DESIGN.md §6 for the files, `PROTOCOL.md` for the `end`
/// message that names them).
#[derive(Clone, Debug)]
pub struct RecorderConfig {
    /// The scenario's recording folder: files go to
    /// `<dataset_dir>/<kind>/play-<unix ms>-<pid>-<n>.mcap`, `<kind>` the source kind's
    /// spelling (`human`, `operator-model`), `<n>` counting the files of this run.
    pub dataset_dir: PathBuf,
    /// The file-level metadata of every file (scenario name and text, program, version).
    pub meta: FileMeta,
    /// The dataset root (DESIGN.md §4.1): [`CertSource::file`] names each file relative to it
    /// (`playsafe_certify::format::source_file`), or as its path when it is outside.
    pub data_root: PathBuf,
    /// A file at least this big is finished (summary and footer) before the next episode of
    /// its kind, which starts a new file ([`DEFAULT_ROTATE_BYTES`]).
    pub rotate_bytes: u64,
    /// How many episodes may wait for the [`Recorder`]'s writer thread ([`DEFAULT_QUEUE`];
    /// at least 1).
    pub queue: usize,
}

/// One recorded episode: the file it is in and the certificate's source record for it.
#[derive(Clone, Debug)]
pub struct Recorded {
    /// The file, as written (under [`RecorderConfig::dataset_dir`]).
    pub path: PathBuf,
    /// The live certificate's source record (DESIGN.md §4.1): `file` relative to the dataset
    /// root, `sha256` of the file's bytes right after this episode was written and flushed
    /// (what the file hashes to until the next episode of its kind, or its footer, is
    /// written), the episode id, the source kind and the player's name.
    pub source: CertSource,
}

/// The hashed output of one open file.
type Output = HashingWriter<BufWriter<File>>;

/// One open dataset file.
struct OpenFile {
    path: PathBuf,
    /// [`CertSource::file`] for it, computed once when the file is created.
    cert_file: String,
    writer: DatasetWriter<Output>,
    tally: TallyHandle,
    /// Its place in [`Recordings::files`].
    index: usize,
}

/// A recording file once finished (footer written): its SHA-256 changed from the one its
/// episodes were reported with, so a live certificate citing it is rebound to this one
/// (`Live::rebind`, DESIGN.md §4.1).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Finished {
    /// The file.
    pub path: PathBuf,
    /// The file as certificates cite it ([`CertSource::file`]).
    pub file: String,
    /// SHA-256 of the finished file's bytes, lowercase hex.
    pub sha256: String,
}

/// The synchronous recorder (the module's docs): one open file per source kind, each written
/// with an incremental SHA-256 of its bytes, rotated past [`RecorderConfig::rotate_bytes`].
///
/// Dropped without [`Recordings::finish`], each open file is still finished on a best-effort
/// basis (the `mcap` writer's own drop); a crash leaves every recorded episode readable with
/// `ReadOptions { recover: true, .. }`.
pub struct Recordings {
    config: RecorderConfig,
    open: HashMap<SourceKind, OpenFile>,
    /// Every file created this run, in creation order.
    files: Vec<PathBuf>,
    /// The files finished so far (on rotation, then on finish), with their final hashes.
    finished: Vec<Finished>,
    /// The `<n>` of the next file's name.
    next_n: u64,
    /// Unix time in milliseconds, for file names (replaceable in tests).
    clock: fn() -> u128,
}

fn unix_ms() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis())
        .unwrap_or(0)
}

impl Recordings {
    /// A recorder for `config`; nothing is created until the first episode.
    pub fn new(config: RecorderConfig) -> Self {
        Recordings {
            config,
            open: HashMap::new(),
            files: Vec::new(),
            finished: Vec::new(),
            next_n: 0,
            clock: unix_ms,
        }
    }

    /// Records `episode` of source `kind` (which must be the episode's own source kind): written
    /// and flushed to the OS when this returns, so it is readable from the file at once
    /// (`ReadOptions { recover: true, .. }`), and reported with the file's SHA-256 at that
    /// moment ([`Recorded::source`]). A file already at [`RecorderConfig::rotate_bytes`] is
    /// finished first and the episode starts the next one. An invalid episode writes nothing
    /// (the file stays usable); an I/O failure closes the file, and the next episode of that
    /// kind starts a new one. The error text names the file (or the folder that could not be
    /// made).
    pub fn record(&mut self, kind: SourceKind, episode: &Episode) -> Result<Recorded, String> {
        if episode.start.source != kind {
            // Never file an episode under another source kind's folder.
            return Err(format!(
                "{}: episode {} is labelled {}, not {kind}",
                self.config.dataset_dir.join(kind.to_string()).display(),
                episode.id(),
                episode.start.source
            ));
        }
        let full = self
            .open
            .get(&kind)
            .is_some_and(|f| f.tally.len() >= self.config.rotate_bytes);
        if full {
            if let Some(f) = self.open.remove(&kind) {
                self.finished.extend(close(f));
            }
        }
        if !self.open.contains_key(&kind) {
            let f = self.open_file(kind)?;
            self.open.insert(kind, f);
        }
        let f = self.open.get_mut(&kind).expect("opened above");
        let before = f.tally.len();
        if let Err(e) = f.writer.write_episode(episode) {
            let broken =
                matches!(e.kind, ErrorKind::Io(_) | ErrorKind::Write(_)) || f.tally.len() != before;
            if broken {
                if let Some(f) = self.open.remove(&kind) {
                    self.finished.extend(close(f));
                }
            }
            return Err(e.to_string());
        }
        Ok(Recorded {
            path: f.path.clone(),
            source: CertSource {
                file: f.cert_file.clone(),
                sha256: f.tally.get().sha256_hex(),
                episode: episode.id(),
                kind: kind.to_string(),
                name: episode.start.source_name.clone(),
            },
        })
    }

    /// Finishes every open file (summary and footer) and returns every file written this run,
    /// rotated ones too, in creation order. A file that cannot be finished is reported on
    /// stderr as `<file>: could not finish: <e>` (its episodes stay recoverable) and still
    /// listed.
    pub fn finish(self) -> Vec<PathBuf> {
        self.finish_bound().0
    }

    /// [`Recordings::finish`], also returning every file finished this run with the SHA-256
    /// of its finished bytes ([`Finished`]; a file that could not be finished is not among
    /// them).
    pub fn finish_bound(mut self) -> (Vec<PathBuf>, Vec<Finished>) {
        let mut open: Vec<OpenFile> = self.open.drain().map(|(_, f)| f).collect();
        open.sort_by_key(|f| f.index);
        for f in open {
            self.finished.extend(close(f));
        }
        (
            std::mem::take(&mut self.files),
            std::mem::take(&mut self.finished),
        )
    }

    /// Creates the next file for `kind`: `<dataset_dir>/<kind>/play-<ms>-<pid>-<n>.mcap`, a new
    /// file (`O_EXCL`); a name that is taken is skipped, never replaced.
    fn open_file(&mut self, kind: SourceKind) -> Result<OpenFile, String> {
        let dir = self.config.dataset_dir.join(kind.to_string());
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let stamp = (self.clock)();
        let pid = std::process::id();
        let mut attempt = 0;
        let (path, file) = loop {
            let path = dir.join(format!("play-{stamp}-{pid}-{}.mcap", self.next_n));
            self.next_n += 1;
            attempt += 1;
            match playsafe_output::create_new(&path) {
                Ok(file) => break (path, file),
                Err(playsafe_output::OutputError::Exists { .. }) if attempt < NAME_ATTEMPTS => {}
                Err(e) => return Err(e.to_string()),
            }
        };
        let (out, tally) = HashingWriter::new(BufWriter::new(file));
        // On error the new file stays (empty or with a partial header), listed so that the
        // caller knows of it.
        self.files.push(path.clone());
        let writer =
            DatasetWriter::with_label(out, &self.config.meta, &path).map_err(|e| e.to_string())?;
        Ok(OpenFile {
            cert_file: cert_file(&path, &self.config.data_root),
            path,
            writer,
            tally,
            index: self.files.len() - 1,
        })
    }
}

/// [`CertSource::file`] for `path`: relative to the dataset root, or the path as is when it
/// is outside (as the server has always done; `playsafe play` refuses a recording folder
/// outside the root when it writes a live certificate).
fn cert_file(path: &Path, data_root: &Path) -> String {
    playsafe_certify::format::source_file(path, data_root)
        .unwrap_or_else(|_| path.to_path_buf())
        .display()
        .to_string()
}

/// Finishes `f` (summary and footer), reporting a failure on stderr; the finished file and
/// the SHA-256 of all its bytes (the footer passes through the same hasher).
fn close(f: OpenFile) -> Option<Finished> {
    match f.writer.finish() {
        Ok(_) => Some(Finished {
            sha256: f.tally.get().sha256_hex(),
            path: f.path,
            file: f.cert_file,
        }),
        Err(e) => {
            eprintln!("{}: could not finish: {e}", f.path.display());
            None
        }
    }
}
