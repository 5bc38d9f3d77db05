//! Symlink-safe folder walks (issue 18): every folder the synthesis side looks into — a dataset
//! folder given to `playsafe dataset info` or `playsafe certify`, the source folders of a
//! scenario, the scenarios of a datasets folder ([`crate::Scenario::discover`]) — is listed
//! here.
//!
//! The policy, as a user who links data into a dataset folder would expect it:
//!
//! * **Symlinks are followed** (a dataset folder may link recordings kept on another disk),
//!   but **each folder is entered once**, by its identity (device and inode), so a link back
//!   up the tree (`self -> .`) or two links to one folder can neither loop nor repeat. A link
//!   to the walked folder itself or to a folder above it is never followed: it would walk the
//!   folder again, or leave it upward.
//! * **Each file is offered once**, by its identity, however many names lead to it (links,
//!   hard links, a folder reached twice). Of several names, one reached without passing a
//!   symlink wins, then the first in path order.
//! * **Only regular files** are offered: a FIFO or a device named `*.mcap` would make a reader
//!   block; a dangling link (or a link loop) leads to nothing and is skipped.
//! * **Sorted**: the result is in path order (component by component), so a walk is
//!   deterministic whatever order the file system lists entries in.
//!
//! A folder that cannot be listed is an error naming it.

use std::collections::{HashMap, HashSet, VecDeque};
use std::fs::Metadata;
use std::path::{Path, PathBuf};

/// A folder could not be listed (or the walked folder is missing).
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot list: {source}", path.display())]
pub struct WalkError {
    /// The folder.
    pub path: PathBuf,
    /// The I/O error.
    pub source: std::io::Error,
}

/// What makes two names the same file: device and inode (the canonical path where the
/// platform has no inodes).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct FileId {
    #[cfg(unix)]
    dev_ino: (u64, u64),
    #[cfg(not(unix))]
    canonical: PathBuf,
}

#[cfg(unix)]
fn file_id(_path: &Path, meta: &Metadata) -> Option<FileId> {
    use std::os::unix::fs::MetadataExt;
    Some(FileId {
        dev_ino: (meta.dev(), meta.ino()),
    })
}

#[cfg(not(unix))]
fn file_id(path: &Path, _meta: &Metadata) -> Option<FileId> {
    std::fs::canonicalize(path)
        .ok()
        .map(|canonical| FileId { canonical })
}

/// The identity of the file or folder at `path` (symlinks followed), if it exists.
fn id_of(path: &Path) -> Option<FileId> {
    std::fs::metadata(path).ok().and_then(|m| file_id(path, &m))
}

/// Remembers files already offered, across several walks: `playsafe certify DIR FILE` offers a
/// file once even when `FILE` lies inside `DIR`.
#[derive(Debug, Default)]
pub struct Seen(HashSet<FileId>);

impl Seen {
    /// Whether `path` names a file not seen before (and marks it seen). A path that does not
    /// exist has no identity and is always new: reading it reports the error.
    pub fn first(&mut self, path: &Path) -> bool {
        match id_of(path) {
            Some(id) => self.0.insert(id),
            None => true,
        }
    }
}

/// The identities of `dir` and of every folder above it (by its canonical path).
fn self_and_ancestors(dir: &Path) -> HashSet<FileId> {
    let mut out = HashSet::new();
    if let Ok(canon) = std::fs::canonicalize(dir) {
        for a in canon.ancestors() {
            if let Some(id) = id_of(a) {
                out.insert(id);
            }
        }
    }
    out
}

/// One entry of a listing: its path, whether the entry itself is a symlink, and what it
/// leads to (`None`: a dangling link or a link loop).
fn listing(dir: &Path) -> Result<Vec<(PathBuf, bool, Option<Metadata>)>, WalkError> {
    let err = |source| WalkError {
        path: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(err)? {
        let entry = entry.map_err(err)?;
        let path = entry.path();
        let link = entry.file_type().is_ok_and(|t| t.is_symlink());
        // Follows the link, if it is one; an entry gone since the listing leads to nothing.
        let meta = std::fs::metadata(&path).ok();
        out.push((path, link, meta));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

/// The regular files below `root` (at any depth) whose path `keep` accepts, each once, sorted
/// by path — symlink-safe as the module docs say. `root` itself may be a link to a folder.
pub fn files_below(root: &Path, keep: &dyn Fn(&Path) -> bool) -> Result<Vec<PathBuf>, WalkError> {
    // Folders entered (or never to be entered: the root and those above it).
    let mut entered = self_and_ancestors(root);
    if let Some(id) = id_of(root) {
        entered.insert(id);
    }
    // Per file the best name: (reached through a symlink, path); smaller is better.
    let mut best: HashMap<FileId, (bool, PathBuf)> = HashMap::new();
    // Folders reached without a symlink first, then those behind one (in the order found),
    // so that a folder linked from elsewhere is walked under its own name when it has one.
    let mut plain = vec![root.to_path_buf()];
    let mut linked: VecDeque<PathBuf> = VecDeque::new();
    loop {
        let (dir, via_link) = if let Some(d) = plain.pop() {
            (d, false)
        } else if let Some(d) = linked.pop_front() {
            // Entered once: a folder behind a link is claimed when it is walked.
            match id_of(&d) {
                Some(id) if entered.insert(id.clone()) => (d, true),
                _ => continue,
            }
        } else {
            break;
        };
        for (path, link, meta) in listing(&dir)? {
            let Some(meta) = meta else { continue };
            let Some(id) = file_id(&path, &meta) else {
                continue;
            };
            if meta.is_dir() {
                if link || via_link {
                    linked.push_back(path);
                } else if entered.insert(id) {
                    plain.push(path);
                }
            } else if meta.is_file() && keep(&path) {
                let rank = (link || via_link, path);
                match best.get_mut(&id) {
                    Some(b) if rank < *b => *b = rank,
                    Some(_) => {}
                    None => {
                        best.insert(id, rank);
                    }
                }
            }
        }
    }
    let mut files: Vec<PathBuf> = best.into_values().map(|(_, p)| p).collect();
    files.sort();
    Ok(files)
}

/// The folders directly inside `dir` (a symlink to a folder counts), each folder once — of
/// several names, a real entry before a link, then the first by name —, without `dir` itself
/// or a folder above it; sorted by path.
pub fn subfolders(dir: &Path) -> Result<Vec<PathBuf>, WalkError> {
    let skip = self_and_ancestors(dir);
    let mut best: HashMap<FileId, (bool, PathBuf)> = HashMap::new();
    for (path, link, meta) in listing(dir)? {
        let Some(meta) = meta.filter(Metadata::is_dir) else {
            continue;
        };
        let Some(id) = file_id(&path, &meta).filter(|id| !skip.contains(id)) else {
            continue;
        };
        let rank = (link, path);
        match best.get_mut(&id) {
            Some(b) if rank < *b => *b = rank,
            Some(_) => {}
            None => {
                best.insert(id, rank);
            }
        }
    }
    let mut dirs: Vec<PathBuf> = best.into_values().map(|(_, p)| p).collect();
    dirs.sort();
    Ok(dirs)
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::symlink;

    /// A fresh temporary folder, removed on drop.
    struct Temp(PathBuf);

    impl Temp {
        fn new(tag: &str) -> Self {
            use std::sync::atomic::{AtomicUsize, Ordering};
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "playsafe-walk-{tag}-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            Temp(p)
        }
    }

    impl Drop for Temp {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn mcap(p: &Path) -> bool {
        p.extension().is_some_and(|x| x == "mcap")
    }

    fn names(root: &Path, files: &[PathBuf]) -> Vec<String> {
        files
            .iter()
            .map(|f| f.strip_prefix(root).unwrap().display().to_string())
            .collect()
    }

    #[test]
    fn cycles_and_duplicate_links_give_each_file_once_in_order() {
        let t = Temp::new("cycles");
        let r = &t.0;
        std::fs::create_dir_all(r.join("b/deep")).unwrap();
        std::fs::write(r.join("b/deep/z.mcap"), b"z").unwrap();
        std::fs::write(r.join("a.mcap"), b"a").unwrap();
        std::fs::write(r.join("notes.txt"), b"n").unwrap();
        symlink(".", r.join("self")).unwrap();
        symlink("..", r.join("b/up")).unwrap();
        symlink("a.mcap", r.join("0-alias.mcap")).unwrap();
        symlink("a.mcap", r.join("c-alias.mcap")).unwrap();
        symlink("b", r.join("0-link-to-b")).unwrap();
        symlink("nowhere.mcap", r.join("dangling.mcap")).unwrap();
        symlink("loop.mcap", r.join("loop.mcap")).unwrap();
        std::fs::hard_link(r.join("a.mcap"), r.join("hard.mcap")).unwrap();
        let files = files_below(r, &mcap).unwrap();
        // The real names win over the links, the first of two real names wins.
        assert_eq!(names(r, &files), ["a.mcap", "b/deep/z.mcap"]);
        // Deterministic.
        assert_eq!(files_below(r, &mcap).unwrap(), files);
        // The folders: each once, the real name first, no link to the folder itself.
        assert_eq!(names(r, &subfolders(r).unwrap()), ["b"]);
        assert_eq!(names(r, &subfolders(&r.join("b")).unwrap()), ["b/deep"]);
    }

    #[test]
    fn linked_folders_are_followed_once() {
        let t = Temp::new("linked");
        let (data, root) = (t.0.join("elsewhere"), t.0.join("root"));
        std::fs::create_dir_all(data.join("inner")).unwrap();
        std::fs::create_dir_all(&root).unwrap();
        std::fs::write(data.join("inner/x.mcap"), b"x").unwrap();
        symlink(&data, root.join("human")).unwrap();
        symlink(&data, root.join("human-again")).unwrap();
        // A loop behind the link: inner/back -> the linked folder.
        symlink(&data, data.join("inner/back")).unwrap();
        let files = files_below(&root, &mcap).unwrap();
        assert_eq!(names(&root, &files), ["human/inner/x.mcap"]);
        assert_eq!(names(&root, &subfolders(&root).unwrap()), ["human"]);
    }

    #[test]
    fn special_files_are_not_offered_and_a_missing_folder_is_named() {
        let t = Temp::new("special");
        let r = &t.0;
        let ok = std::process::Command::new("mkfifo")
            .arg(r.join("fifo.mcap"))
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "mkfifo");
        std::fs::write(r.join("real.mcap"), b"r").unwrap();
        assert_eq!(names(r, &files_below(r, &mcap).unwrap()), ["real.mcap"]);
        let e = files_below(&r.join("none"), &mcap).unwrap_err();
        assert!(e.to_string().contains("none: cannot list"), "{e}");
    }

    #[test]
    fn seen_offers_a_file_once_across_walks() {
        let t = Temp::new("seen");
        let r = &t.0;
        std::fs::write(r.join("a.mcap"), b"a").unwrap();
        symlink("a.mcap", r.join("b.mcap")).unwrap();
        let mut seen = Seen::default();
        assert!(seen.first(&r.join("a.mcap")));
        assert!(!seen.first(&r.join("b.mcap")));
        assert!(!seen.first(&r.join("./a.mcap")));
        assert!(seen.first(&r.join("missing.mcap")));
        assert!(seen.first(&r.join("missing.mcap")));
    }
}
