//! The one safe path by which playsafe writes a file (DESIGN.md §7, issue 18), and its
//! counterpart for reading a user's file ([`open_regular`], [`read_capped`]: regular files
//! only, never blocking on a FIFO, within a size limit).
//!
//! Every file a playsafe command writes — certificates, partial certificates, datasets,
//! reports, repaired recordings — goes through [`OutputFile`]:
//!
//! 1. The target is looked at first, without following links ([`Target::inspect`]). An absent
//!    target is fine; an existing **regular file** is replaced only under
//!    [`Replace::Regular`]; anything else — a symbolic link, a folder, a FIFO, a socket, a
//!    device such as `/dev/null` — is refused, so no command ever replaces a device node or a
//!    link, or writes through one.
//! 2. The bytes go to a temporary file **unique to this process and call**, created with
//!    `O_CREAT | O_EXCL` in the target's own folder (`.<name>.<pid>-<n>.tmp`), so two runs
//!    writing the same target never share a file and the rename stays on one file system.
//! 3. [`OutputFile::commit`] flushes, `fsync`s the temporary file, looks at the target again,
//!    renames the temporary file over it (under [`Replace::Never`] it links it into place
//!    instead, which fails atomically if the target appeared meanwhile) and `fsync`s the
//!    folder. A target is therefore either its old bytes or the complete new ones, never a
//!    mix and never truncated in place, whatever happens to the process or the disk.
//! 4. An [`OutputFile`] dropped without `commit` (an error, a panic unwinding) removes its
//!    temporary file: a failed run leaves the target as it was and no litter beside it. Only a
//!    process killed outright can leave a `.…tmp` file behind, never a damaged target.
//!
//! A replaced regular file keeps its permission bits. The crate depends on nothing but `std`
//! and `libc`, so every playsafe crate that writes or reads a user's file can use it, the
//! stand-alone dataset crate included.

use std::fs::{File, OpenOptions};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Whether an existing target may be replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replace {
    /// Never replace: an existing target (of any kind) is an error, checked when the output
    /// is created and again, atomically, when it is committed.
    Never,
    /// Replace an existing **regular file** (atomically, by rename); refuse any other kind.
    Regular,
}

impl Replace {
    /// [`Replace::Regular`] when `force` (a command's `--force`), else [`Replace::Never`].
    pub fn when(force: bool) -> Self {
        if force {
            Replace::Regular
        } else {
            Replace::Never
        }
    }
}

/// What is at a target path, looked at without following a final symbolic link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Nothing: the output will create it.
    Absent,
    /// A regular file.
    Regular,
    /// Anything else; the text says what ("a symbolic link", "a FIFO", ...).
    Other(&'static str),
}

impl Target {
    /// Looks at `path` with `lstat` (a link is reported as a link, not as what it points to).
    pub fn inspect(path: &Path) -> io::Result<Target> {
        match std::fs::symlink_metadata(path) {
            Ok(meta) => Ok(Self::of(meta.file_type())),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Target::Absent),
            Err(e) => Err(e),
        }
    }

    fn of(t: std::fs::FileType) -> Target {
        if t.is_file() {
            return Target::Regular;
        }
        if t.is_symlink() {
            return Target::Other("a symbolic link");
        }
        if t.is_dir() {
            return Target::Other("a folder");
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if t.is_fifo() {
                return Target::Other("a FIFO");
            }
            if t.is_socket() {
                return Target::Other("a socket");
            }
            if t.is_char_device() || t.is_block_device() {
                return Target::Other("a device");
            }
        }
        Target::Other("not a regular file")
    }
}

/// Why a file could not be written. Every variant names the target; none leaves it changed.
/// Displayed as `<target>: <reason>` ([`OutputError::reason`]).
#[derive(Debug)]
pub enum OutputError {
    /// The target exists and is not a regular file.
    NotRegular {
        /// The target.
        path: PathBuf,
        /// What it is.
        what: &'static str,
    },
    /// The target exists and [`Replace::Never`] was asked for.
    Exists {
        /// The target.
        path: PathBuf,
    },
    /// The target names no file (it ends in `..`, `/` or is empty).
    NoFileName {
        /// The target.
        path: PathBuf,
    },
    /// An I/O step failed; the target is unchanged.
    Io {
        /// The target.
        path: PathBuf,
        /// What was being done ("create a temporary file", "write", "rename into place", ...).
        step: &'static str,
        /// The operating system's reason.
        source: io::Error,
    },
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path().display(), self.reason())
    }
}

impl std::error::Error for OutputError {}

impl OutputError {
    /// The target the error is about.
    pub fn path(&self) -> &Path {
        match self {
            OutputError::NotRegular { path, .. }
            | OutputError::Exists { path }
            | OutputError::NoFileName { path }
            | OutputError::Io { path, .. } => path,
        }
    }

    /// What went wrong, without the target's name (for errors that name the file themselves).
    pub fn reason(&self) -> String {
        match self {
            OutputError::NotRegular { what, .. } => format!(
                "is {what}; playsafe writes only regular files and will not replace it \
                 (name a file that does not exist, or a regular file)"
            ),
            OutputError::Exists { .. } => {
                "exists; not replaced (pass --force to replace it)".into()
            }
            OutputError::NoFileName { .. } => "names a folder, not a file".into(),
            OutputError::Io { step, source, .. } => format!("cannot {step}: {source}"),
        }
    }

    fn io(path: &Path, step: &'static str, source: io::Error) -> Self {
        OutputError::Io {
            path: path.to_path_buf(),
            step,
            source,
        }
    }
}

/// Checks that `target` may be written under `replace` (module docs, step 1).
pub fn check_target(target: &Path, replace: Replace) -> Result<Target, OutputError> {
    let what = Target::inspect(target).map_err(|e| OutputError::io(target, "look at", e))?;
    match (what, replace) {
        (Target::Absent, _) | (Target::Regular, Replace::Regular) => Ok(what),
        (Target::Regular, Replace::Never) => Err(OutputError::Exists {
            path: target.to_path_buf(),
        }),
        (Target::Other(what), _) => Err(OutputError::NotRegular {
            path: target.to_path_buf(),
            what,
        }),
    }
}

/// A file being written to a unique temporary beside its target, put in place by
/// [`OutputFile::commit`] (module docs). Implements [`Write`] and [`Seek`]; wrap it in a
/// `BufWriter` for small writes.
#[derive(Debug)]
pub struct OutputFile {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
    replace: Replace,
}

/// Distinguishes the temporary files of one process.
static SEQUENCE: AtomicU64 = AtomicU64::new(0);

impl OutputFile {
    /// Checks the target (module docs, step 1) and creates a new temporary file beside it (the
    /// folder must exist: an output never creates folders). Nothing at `target` is touched until [`Self::commit`].
    pub fn create(target: impl AsRef<Path>, replace: Replace) -> Result<Self, OutputError> {
        let target = target.as_ref();
        let name = target
            .file_name()
            .filter(|_| !target.as_os_str().to_string_lossy().ends_with('/'))
            .ok_or_else(|| OutputError::NoFileName {
                path: target.to_path_buf(),
            })?;
        let existing = check_target(target, replace)?;
        let dir = folder(target);
        let pid = std::process::id();
        let mut attempt = 0;
        let (tmp, file) = loop {
            let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
            let mut tmp_name = std::ffi::OsString::from(".");
            tmp_name.push(name);
            tmp_name.push(format!(".{pid}-{n}.tmp"));
            let tmp = dir.join(tmp_name);
            match OpenOptions::new().write(true).create_new(true).open(&tmp) {
                Ok(file) => break (tmp, file),
                // Left by a killed process that had this pid: take the next number.
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 1000 => {
                    attempt += 1;
                }
                Err(e) => return Err(OutputError::io(target, "create a temporary file", e)),
            }
        };
        let out = OutputFile {
            target: target.to_path_buf(),
            tmp,
            file: Some(file),
            replace,
        };
        if existing == Target::Regular {
            // Keep the replaced file's permission bits (best effort: a failure here only
            // means the new file gets the default mode).
            if let Ok(meta) = std::fs::metadata(target) {
                let _ = std::fs::set_permissions(&out.tmp, meta.permissions());
            }
        }
        Ok(out)
    }

    /// The target this output will replace or create.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file the bytes go to until [`Self::commit`].
    pub fn temporary(&self) -> &Path {
        &self.tmp
    }

    /// Puts the written bytes in place (module docs, step 3): flush, `fsync`, check the target
    /// again, rename (or, under [`Replace::Never`], link) over it, `fsync` the folder. On error
    /// the target is unchanged and the temporary file is removed.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let target = self.target.clone();
        let mut file = self.file.take().expect("an OutputFile is committed once");
        file.flush()
            .and_then(|()| file.sync_all())
            .map_err(|e| OutputError::io(&target, "write", e))?;
        drop(file);
        // The target may have changed kind since `create` (another process, a user).
        check_target(&target, self.replace)?;
        match self.replace {
            Replace::Regular => std::fs::rename(&self.tmp, &target)
                .map_err(|e| OutputError::io(&target, "rename into place", e))?,
            Replace::Never => match std::fs::hard_link(&self.tmp, &target) {
                Ok(()) => {
                    let _ = std::fs::remove_file(&self.tmp);
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                    return Err(OutputError::Exists {
                        path: target.clone(),
                    });
                }
                // A file system without hard links: the check above is the best there is.
                Err(_) => std::fs::rename(&self.tmp, &target)
                    .map_err(|e| OutputError::io(&target, "rename into place", e))?,
            },
        }
        // Committed: the temporary name is gone, nothing to clean up on drop.
        self.tmp = PathBuf::new();
        sync_folder(&folder(&target)).map_err(|e| OutputError::io(&target, "sync folder", e))
    }

    fn file(&mut self) -> io::Result<&mut File> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("output already committed"))
    }
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file()?.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file()?.flush()
    }
}

impl Seek for OutputFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.file()?.seek(pos)
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        self.file = None;
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `target` through an [`OutputFile`] (module docs).
pub fn write_bytes(
    target: impl AsRef<Path>,
    bytes: &[u8],
    replace: Replace,
) -> Result<(), OutputError> {
    let mut out = OutputFile::create(target, replace)?;
    let target = out.target.clone();
    out.write_all(bytes)
        .map_err(|e| OutputError::io(&target, "write", e))?;
    out.commit()
}

/// Creates `target` as a **new** file (`O_CREAT | O_EXCL`, which also refuses an existing
/// link) for writing in place: for recordings that must be readable, episode by episode, while
/// they are written (a game session), where nothing existed that a crash could damage.
pub fn create_new(target: impl AsRef<Path>) -> Result<File, OutputError> {
    let target = target.as_ref();
    check_target(target, Replace::Never)?;
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(target)
        .map_err(|e| match e.kind() {
            io::ErrorKind::AlreadyExists => OutputError::Exists {
                path: target.to_path_buf(),
            },
            _ => OutputError::io(target, "create", e),
        })
}

/// Creates the folder that will hold `target` (and its parents) if missing: for callers that
/// choose the target's folder themselves (`certificates/`), since outputs never create folders.
pub fn create_folder_of(target: impl AsRef<Path>) -> Result<(), OutputError> {
    let target = target.as_ref();
    std::fs::create_dir_all(folder(target))
        .map_err(|e| OutputError::io(target, "create its folder", e))
}

/// The folder holding `target` (`.` for a bare file name).
fn folder(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `fsync`s a folder so a rename in it survives a power loss. File systems that cannot sync a
/// folder (it is then a no-op for them) are not an error.
fn sync_folder(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        match File::open(dir).and_then(|d| d.sync_all()) {
            Err(e) if matches!(e.raw_os_error(), Some(22) | Some(95)) => Ok(()), // EINVAL, EOPNOTSUPP
            other => other,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

#[cfg(test)]
mod tests;

/// Opens the user's file `path` for reading if, and only if, it is a regular file (symlinks
/// followed): a FIFO, socket, device or folder named as an input is refused before it is
/// opened (a FIFO without a writer would block the command forever), the open is
/// non-blocking, and the handle is checked again with `fstat` in case the path changed in
/// between. The error's message does not repeat the path (callers name the file).
pub fn open_regular(path: impl AsRef<Path>) -> io::Result<File> {
    let path = path.as_ref();
    let refuse = |what: &str| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("is {what}, not a regular file; playsafe reads only regular files"),
        )
    };
    let meta = std::fs::metadata(path)?;
    if let Target::Other(what) = Target::of(meta.file_type()) {
        return Err(refuse(what));
    }
    let mut options = OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    let file = options.open(path)?;
    if let Target::Other(what) = Target::of(file.metadata()?.file_type()) {
        return Err(refuse(what));
    }
    Ok(file)
}

/// Reads the regular file `path` ([`open_regular`]) whole, refusing it if it holds more than
/// `max` bytes: the limit counts the bytes read (at most `max + 1`), not the size the file
/// states. `what` names the kind of file in the error ("a certificate").
pub fn read_capped(path: impl AsRef<Path>, max: u64, what: &str) -> io::Result<Vec<u8>> {
    use std::io::Read;
    let file = open_regular(path)?;
    let too_large = || {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than {max} bytes, the limit for {what}"),
        )
    };
    if file.metadata().is_ok_and(|m| m.len() > max) {
        return Err(too_large());
    }
    let mut data = Vec::new();
    file.take(max.saturating_add(1)).read_to_end(&mut data)?;
    if data.len() as u64 > max {
        return Err(too_large());
    }
    Ok(data)
}

/// [`read_capped`] as UTF-8 text.
pub fn read_text_capped(path: impl AsRef<Path>, max: u64, what: &str) -> io::Result<String> {
    String::from_utf8(read_capped(path, max, what)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "is not UTF-8 text"))
}
