//! The one way the checker opens files: the certificate, the scenario file and the dataset
//! files it cites (DESIGN.md §4.1, "file names are confined to the dataset root").
//!
//! * [`open_regular`] opens only regular files, and never blocks on a FIFO or a device: the
//!   type is checked before the open, the open is non-blocking, and the opened handle is
//!   checked again (the path may have been swapped in between).
//! * [`read_capped`] reads at most a given number of bytes, counted as they are read: the size
//!   a file reports is never trusted (a device reports 0).
//! * [`confine`] resolves a name found inside a certificate against the dataset root, refusing
//!   absolute paths, `..`, and symlinks that leave the root; a name that does not exist is told
//!   apart ([`Confined::Missing`]), because missing data means "provenance not checked", while
//!   an escaping name is invalid.
//!
//! Every error is a message that names the path and says what is wrong.

use std::fs::{File, FileType, OpenOptions};
use std::io::{ErrorKind, Read};
use std::path::{Component, Path, PathBuf};

/// What kind of file a type is, for messages ("a FIFO", "a directory", ...).
fn kind(t: &FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
    }
    if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symlink"
    } else if t.is_file() {
        "a regular file"
    } else {
        "of an unknown type"
    }
}

/// Opens `path` for reading if, and only if, it is a regular file (DESIGN.md §4.1).
///
/// The type is checked on the path first (following symlinks), so a device, FIFO, socket or
/// directory is refused before it is opened; the open itself is non-blocking (`O_NONBLOCK`,
/// `O_NOCTTY` on Unix), and the opened handle is checked again with `fstat`, in case the path
/// was replaced in between. Errors read `PATH: not a regular file (a FIFO)`.
pub fn open_regular(path: &Path) -> Result<File, String> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{shown}: cannot open: {e}"))?;
    if !meta.is_file() {
        return Err(format!(
            "{shown}: not a regular file ({})",
            kind(&meta.file_type())
        ));
    }
    let mut options = OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    let file = options
        .open(path)
        .map_err(|e| format!("{shown}: cannot open: {e}"))?;
    let meta = file
        .metadata()
        .map_err(|e| format!("{shown}: cannot read its type: {e}"))?;
    if !meta.is_file() {
        return Err(format!(
            "{shown}: not a regular file ({}; it changed while being opened)",
            kind(&meta.file_type())
        ));
    }
    // O_NONBLOCK has no effect on reads of a regular file, so it is left set.
    Ok(file)
}

/// Reads the regular file `path` whole, refusing it if it holds more than `max` bytes
/// (DESIGN.md §4.1). The limit counts the bytes actually read (at most `max + 1` are read),
/// never the size the file reports.
pub fn read_capped(path: &Path, max: u64) -> Result<Vec<u8>, String> {
    let shown = path.display();
    let file = open_regular(path)?;
    let too_large = || format!("{shown}: larger than {max} bytes");
    if file.metadata().is_ok_and(|m| m.len() > max) {
        return Err(too_large());
    }
    let mut data = Vec::new();
    file.take(max.saturating_add(1))
        .read_to_end(&mut data)
        .map_err(|e| format!("{shown}: cannot read: {e}"))?;
    if data.len() as u64 > max {
        return Err(too_large());
    }
    Ok(data)
}

/// Where a name found in a certificate leads (see [`confine`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Confined {
    /// The file exists inside the root: its canonical path (no symlinks, no `.` or `..`).
    Ok(PathBuf),
    /// Nothing exists at the name (or the root itself is missing): the path it would have.
    /// The data are not at hand, which is not an error: provenance is then not checked.
    Missing(PathBuf),
}

/// Checks the syntax of a name from a certificate: a relative path of plain components.
fn relative(name: &str) -> Result<PathBuf, String> {
    let refuse = |why: &str| Err(format!("file name {name:?} refused: {why}"));
    if name.is_empty() {
        return refuse("it is empty");
    }
    if name.contains('\0') {
        return refuse("it contains a NUL character");
    }
    if name.contains('\\') {
        return refuse("it contains a backslash (use `/` between folders)");
    }
    let b = name.as_bytes();
    if b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':' {
        return refuse("it starts with a drive letter (it must be relative to the dataset root)");
    }
    let mut rel = PathBuf::new();
    for c in Path::new(name).components() {
        match c {
            Component::Normal(part) => rel.push(part),
            Component::CurDir => {}
            Component::ParentDir => return refuse("it contains `..`"),
            Component::RootDir | Component::Prefix(_) => {
                return refuse("it is absolute (it must be relative to the dataset root)")
            }
        }
    }
    if rel.as_os_str().is_empty() {
        return refuse("it names the dataset root itself, not a file");
    }
    Ok(rel)
}

/// Resolves `name`, a file named inside a certificate, against the dataset root `root`
/// (DESIGN.md §4.1).
///
/// Refused (`Err`): an empty name, NUL, backslashes, drive letters, absolute paths, any `..`
/// component (`.` components are dropped), and a name whose canonical path (all symlinks
/// resolved) is not inside the canonical root. When nothing exists at the name (or the root
/// does not exist, or a symlink on the way dangles), the answer is [`Confined::Missing`]:
/// the data are not at hand. Other I/O errors (e.g. permission denied) are `Err`.
/// The file's type is not checked here: open it with [`open_regular`].
pub fn confine(root: &Path, name: &str) -> Result<Confined, String> {
    let rel = relative(name)?;
    let missing =
        |e: &std::io::Error| matches!(e.kind(), ErrorKind::NotFound | ErrorKind::NotADirectory);
    let root_canon = match std::fs::canonicalize(root) {
        Ok(p) => p,
        Err(e) if missing(&e) => return Ok(Confined::Missing(root.join(&rel))),
        Err(e) => return Err(format!("{}: cannot resolve: {e}", root.display())),
    };
    let joined = root_canon.join(&rel);
    match std::fs::canonicalize(&joined) {
        Ok(p) if p.starts_with(&root_canon) && p != root_canon => Ok(Confined::Ok(p)),
        Ok(p) => Err(format!(
            "file name {name:?} refused: it leads to {}, outside the dataset root {} \
             (through a symlink)",
            p.display(),
            root_canon.display()
        )),
        Err(e) if missing(&e) => Ok(Confined::Missing(joined)),
        Err(e) => Err(format!("{}: cannot resolve: {e}", joined.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::symlink;
    use std::time::{Duration, Instant};

    fn fifo(path: &Path) {
        let ok = std::process::Command::new("mkfifo")
            .arg(path)
            .status()
            .expect("mkfifo")
            .success();
        assert!(ok, "mkfifo {}", path.display());
    }

    #[test]
    fn devices_are_refused() {
        for dev in ["/dev/null", "/dev/zero"] {
            let e = open_regular(Path::new(dev)).unwrap_err();
            assert_eq!(e, format!("{dev}: not a regular file (a character device)"));
            assert!(read_capped(Path::new(dev), 100).is_err());
        }
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.mcap");
        fifo(&path);
        let t = Instant::now();
        let e = open_regular(&path).unwrap_err();
        assert!(e.ends_with("not a regular file (a FIFO)"), "{e}");
        assert!(read_capped(&path, 10).is_err());
        assert!(t.elapsed() < Duration::from_secs(2));
    }

    #[test]
    fn directories_and_missing_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = open_regular(dir.path()).unwrap_err();
        assert!(e.ends_with("not a regular file (a directory)"), "{e}");
        let e = open_regular(&dir.path().join("none")).unwrap_err();
        assert!(e.contains("none: cannot open"), "{e}");
    }

    #[test]
    fn reads_are_capped_by_the_bytes_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ten");
        std::fs::write(&path, b"0123456789").unwrap();
        let e = read_capped(&path, 5).unwrap_err();
        assert!(e.ends_with("ten: larger than 5 bytes"), "{e}");
        assert_eq!(read_capped(&path, 10).unwrap(), b"0123456789");
        assert_eq!(read_capped(&path, u64::MAX).unwrap().len(), 10);
        // The cap counts what is read: /dev/zero is refused by type before that, but a
        // regular file that grows would still stop at max + 1 bytes.
    }

    #[test]
    fn names_are_confined_to_the_root() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("root");
        std::fs::create_dir_all(root.join("sub")).unwrap();
        std::fs::write(root.join("sub/a.mcap"), b"a").unwrap();
        std::fs::write(dir.path().join("outside"), b"o").unwrap();
        symlink("sub/a.mcap", root.join("inside-link")).unwrap();
        symlink("../outside", root.join("out-link")).unwrap();
        symlink("/etc", root.join("etc")).unwrap();
        symlink("nowhere", root.join("dangling")).unwrap();
        let canon = std::fs::canonicalize(root.join("sub/a.mcap")).unwrap();
        for ok in ["sub/a.mcap", "./sub/./a.mcap", "sub//a.mcap", "inside-link"] {
            assert_eq!(confine(&root, ok), Ok(Confined::Ok(canon.clone())), "{ok}");
        }
        for bad in [
            "../x",
            "/etc/passwd",
            "a/../../x",
            "sub/../sub/a.mcap",
            "../../../../etc/shadow",
            "",
            ".",
            "a\0b",
            "C:\\x",
            "c:x",
            "sub\\a.mcap",
        ] {
            let e = confine(&root, bad).unwrap_err();
            assert!(e.contains("refused"), "{bad:?}: {e}");
        }
        for bad in ["out-link", "etc/passwd"] {
            let e = confine(&root, bad).unwrap_err();
            assert!(e.contains("outside the dataset root"), "{bad}: {e}");
        }
        let gone = std::fs::canonicalize(&root).unwrap().join("sub/none.mcap");
        assert_eq!(confine(&root, "sub/none.mcap"), Ok(Confined::Missing(gone)));
        assert!(matches!(
            confine(&root, "dangling"),
            Ok(Confined::Missing(_))
        ));
        assert!(matches!(
            confine(&root, "sub/a.mcap/x"),
            Ok(Confined::Missing(_))
        ));
        assert!(matches!(
            confine(&dir.path().join("no-root"), "a.mcap"),
            Ok(Confined::Missing(_))
        ));
        let e = confine(&root, "sub").map(|c| match c {
            Confined::Ok(p) => open_regular(&p).unwrap_err(),
            Confined::Missing(_) => unreachable!(),
        });
        assert!(e.unwrap().ends_with("(a directory)"));
    }

    /// Issue 18, item 6: the checker walks no folders, it resolves names; a name through a
    /// link back up the tree resolves to the one file, and a link loop is an error at once.
    #[test]
    fn symlink_cycles_resolve_or_fail_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("root");
        std::fs::create_dir_all(&root).unwrap();
        std::fs::write(root.join("a.mcap"), b"a").unwrap();
        symlink(".", root.join("self")).unwrap();
        symlink("loop-b", root.join("loop-a")).unwrap();
        symlink("loop-a", root.join("loop-b")).unwrap();
        let canon = std::fs::canonicalize(root.join("a.mcap")).unwrap();
        let deep = format!("{}a.mcap", "self/".repeat(30));
        let t = Instant::now();
        assert_eq!(confine(&root, &deep), Ok(Confined::Ok(canon)));
        let e = confine(&root, "loop-a").unwrap_err();
        assert!(e.contains("cannot resolve"), "{e}");
        assert!(t.elapsed() < Duration::from_secs(2));
    }
}
