//! A rosbag2 bag directory (what `ros2 bag record` writes: `metadata.yaml` and the storage
//! files) as the MCAP files to read, in order.
//!
//! `ros2 bag record` names its files `<bag>_<N>.mcap`, `N` from 0, a new one each time
//! `--max-bag-size` or `--max-bag-duration` is reached; they are read in the order of `N` (the
//! order of `metadata.yaml`'s `relative_file_paths`). A directory of SQLite storage (`.db3`,
//! the default before ROS 2 Iron) is refused with how to convert it.

use std::path::{Path, PathBuf};

use crate::BagError;

/// The most storage files one bag directory may have.
pub const MAX_FILES: usize = 10_000;

fn bad(path: &Path, why: String) -> BagError {
    BagError::Bag {
        file: path.display().to_string(),
        why,
    }
}

/// The split number `N` of `<bag>_<N>.mcap` (`None`: no number; such files sort after).
fn split_number(name: &str) -> Option<u64> {
    let stem = name.strip_suffix(".mcap")?;
    let (_, n) = stem.rsplit_once('_')?;
    n.parse().ok()
}

/// The MCAP files of the bag at `path`: the file itself, or for a directory its `.mcap`
/// files in split order (module docs).
pub fn files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    let meta = std::fs::metadata(path).map_err(|e| bad(path, format!("cannot read it: {e}")))?;
    if !meta.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let entries = std::fs::read_dir(path)
        .map_err(|e| bad(path, format!("cannot list the directory: {e}")))?;
    let mut mcap: Vec<(Option<u64>, String)> = Vec::new();
    let mut db3 = 0usize;
    for entry in entries {
        let entry = entry.map_err(|e| bad(path, format!("cannot list the directory: {e}")))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".db3") {
            db3 += 1;
        }
        if !name.ends_with(".mcap") || !entry.path().is_file() {
            continue;
        }
        if mcap.len() == MAX_FILES {
            return Err(bad(
                path,
                format!("more than {MAX_FILES} .mcap files, the most one bag may have"),
            ));
        }
        mcap.push((split_number(&name), name));
    }
    if mcap.is_empty() {
        return Err(bad(
            path,
            if db3 > 0 {
                "a rosbag2 bag in SQLite storage (.db3): playsafe reads MCAP bags; convert it with `ros2 bag convert` (output storage_id: mcap) or record with `ros2 bag record -s mcap` (the default since ROS 2 Iron)".into()
            } else {
                "a directory with no .mcap file (a rosbag2 bag directory holds metadata.yaml and <bag>_0.mcap)".into()
            },
        ));
    }
    // Numbered files in split order, then any others by name.
    mcap.sort_by(|a, b| match (a.0, b.0) {
        (Some(x), Some(y)) => x.cmp(&y).then_with(|| a.1.cmp(&b.1)),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.1.cmp(&b.1),
    });
    Ok(mcap.into_iter().map(|(_, n)| path.join(n)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_gives_its_mcap_files_in_split_order() {
        let dir = tempfile::tempdir().unwrap();
        for n in [
            "run_10.mcap",
            "run_2.mcap",
            "run_0.mcap",
            "extra.mcap",
            "metadata.yaml",
        ] {
            std::fs::write(dir.path().join(n), b"").unwrap();
        }
        let names: Vec<String> = files(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            ["run_0.mcap", "run_2.mcap", "run_10.mcap", "extra.mcap"]
        );
        let one = dir.path().join("run_0.mcap");
        assert_eq!(files(&one).unwrap(), vec![one.clone()]);
    }

    #[test]
    fn sqlite_and_empty_directories_are_refused_with_what_to_do() {
        let dir = tempfile::tempdir().unwrap();
        let e = files(dir.path()).unwrap_err().to_string();
        assert!(e.contains("no .mcap file"), "{e}");
        std::fs::write(dir.path().join("bag_0.db3"), b"").unwrap();
        let e = files(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("SQLite") && e.contains("ros2 bag convert"),
            "{e}"
        );
        let e = files(&dir.path().join("nope")).unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("cannot read it"), "{e}");
    }
}
