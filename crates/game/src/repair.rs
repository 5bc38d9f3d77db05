//! Crash repair of game recordings (issue 8): a killed server leaves its recording files
//! without a footer; the next `playsafe play` on the same folder finishes them.

use std::path::{Path, PathBuf};

use playsafe_dataset::{DatasetWriter, SourceKind};

/// Finishes the recordings a killed server left in `<dataset_dir>/{human,operator-model}/`
/// (no footer): each is read in recover mode — every complete episode kept, the one running
/// at the crash dropped — and rewritten as a finished file (written beside it, then renamed
/// over it, so a second crash cannot lose more). Returns one line per repaired file.
pub fn repair_recordings(dataset_dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for kind in [SourceKind::Human, SourceKind::OperatorModel] {
        let dir = dataset_dir.join(kind.to_string());
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        // Only the regular files the server wrote: never a symlink (repairing through one
        // would replace the link, not what it points to), a FIFO or a folder.
        let mut files: Vec<PathBuf> = entries
            .flatten()
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .map(|e| e.path())
            .filter(|p| {
                p.extension().is_some_and(|x| x == "mcap")
                    && p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("play-"))
            })
            .collect();
        files.sort();
        for file in files {
            if playsafe_dataset::read_file(&file).is_ok() {
                continue;
            }
            let opts = playsafe_dataset::ReadOptions {
                recover: true,
                ..Default::default()
            };
            let line = match playsafe_dataset::read_file_with(&file, &opts) {
                Ok(ds) => rewrite(&file, &ds).map_or_else(
                    |e| format!("{}: could not repair: {e}", file.display()),
                    |()| {
                        format!(
                            "{}: repaired after a crash, {} complete episode(s) kept",
                            file.display(),
                            ds.episodes.len()
                        )
                    },
                ),
                Err(e) => format!("{}: left as it is (not recoverable: {e})", file.display()),
            };
            out.push(line);
        }
    }
    out
}

fn rewrite(file: &Path, ds: &playsafe_dataset::Dataset) -> Result<(), String> {
    // The safe output path: a unique temporary beside the file, renamed over it only whole.
    let mut w = DatasetWriter::create(file, &ds.meta, playsafe_dataset::Replace::Regular)
        .map_err(|e| e.to_string())?;
    for e in &ds.episodes {
        w.write_episode(e).map_err(|e| e.to_string())?;
    }
    w.commit().map_err(|e| e.to_string())
}
