use super::*;

fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn writes_a_new_file_and_leaves_nothing_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("a.json");
    write_bytes(&target, b"hello", Replace::Never).unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"hello");
    assert_eq!(listing(dir.path()), ["a.json"]);
    // Folders are never created.
    let err = write_bytes(dir.path().join("sub/a.json"), b"x", Replace::Never).unwrap_err();
    assert!(matches!(err, OutputError::Io { .. }), "{err}");
    assert!(!dir.path().join("sub").exists());
}

#[test]
fn replaces_a_regular_file_only_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("a.json");
    std::fs::write(&target, b"old").unwrap();
    let err = write_bytes(&target, b"new", Replace::Never).unwrap_err();
    assert!(matches!(err, OutputError::Exists { .. }), "{err}");
    assert!(err.to_string().contains("a.json: exists"), "{err}");
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
    write_bytes(&target, b"new", Replace::Regular).unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"new");
    assert_eq!(listing(dir.path()), ["a.json"]);
}

#[cfg(unix)]
#[test]
fn refuses_a_symbolic_link_and_leaves_it_and_its_target_alone() {
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real.json");
    std::fs::write(&real, b"precious").unwrap();
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    for replace in [Replace::Never, Replace::Regular] {
        let err = write_bytes(&link, b"new", replace).unwrap_err();
        assert!(
            matches!(
                err,
                OutputError::NotRegular {
                    what: "a symbolic link",
                    ..
                }
            ),
            "{err}"
        );
    }
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read(&real).unwrap(), b"precious");
    assert_eq!(listing(dir.path()), ["link.json", "real.json"]);
    // A dangling link is refused too (it is not "absent").
    let dangling = dir.path().join("dangling");
    std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
    assert!(write_bytes(&dangling, b"x", Replace::Regular).is_err());
    assert!(!dir.path().join("nowhere").exists());
}

#[cfg(unix)]
#[test]
fn refuses_a_fifo_without_opening_it() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    // Opening a FIFO for writing would block forever with no reader: refusing must not open it.
    let err = write_bytes(&fifo, b"x", Replace::Regular).unwrap_err();
    assert!(
        matches!(err, OutputError::NotRegular { what: "a FIFO", .. }),
        "{err}"
    );
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    let err = create_new(&fifo).unwrap_err();
    assert!(
        matches!(err, OutputError::NotRegular { what: "a FIFO", .. }),
        "{err}"
    );
}

#[test]
fn refuses_a_folder_and_a_name_without_file() {
    let dir = tempfile::tempdir().unwrap();
    let err = write_bytes(dir.path(), b"x", Replace::Regular).unwrap_err();
    assert!(
        matches!(
            err,
            OutputError::NotRegular {
                what: "a folder",
                ..
            }
        ),
        "{err}"
    );
    let slash = PathBuf::from(format!("{}/", dir.path().join("x").display()));
    assert!(matches!(
        write_bytes(&slash, b"x", Replace::Regular).unwrap_err(),
        OutputError::NoFileName { .. }
    ));
    assert!(matches!(
        write_bytes(dir.path().join(".."), b"x", Replace::Regular).unwrap_err(),
        OutputError::NoFileName { .. }
    ));
}

#[test]
fn an_output_dropped_without_commit_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("d.mcap");
    std::fs::write(&target, b"old dataset").unwrap();
    {
        let mut out = OutputFile::create(&target, Replace::Regular).unwrap();
        out.write_all(b"half of a new one").unwrap();
        assert!(out.temporary().exists());
    }
    assert_eq!(std::fs::read(&target).unwrap(), b"old dataset");
    assert_eq!(listing(dir.path()), ["d.mcap"]);
}

#[test]
fn temporary_files_are_unique_per_call() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("c.json");
    let a = OutputFile::create(&target, Replace::Regular).unwrap();
    let b = OutputFile::create(&target, Replace::Regular).unwrap();
    assert_ne!(a.temporary(), b.temporary());
    assert_eq!(a.temporary().parent(), Some(dir.path()));
}

#[test]
fn concurrent_writers_of_one_target_leave_one_whole_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("c.json");
    let contents: Vec<Vec<u8>> = (0..8u8)
        .map(|i| vec![b'a' + i; 200_000 + usize::from(i) * 1000])
        .collect();
    std::thread::scope(|s| {
        for c in &contents {
            let target = &target;
            s.spawn(move || write_bytes(target, c, Replace::Regular).unwrap());
        }
    });
    let got = std::fs::read(&target).unwrap();
    assert!(contents.contains(&got), "a mix of two writers' bytes");
    assert_eq!(listing(dir.path()), ["c.json"]);
}

#[test]
fn never_replace_is_checked_again_at_commit() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("n.mcap");
    let mut out = OutputFile::create(&target, Replace::Never).unwrap();
    out.write_all(b"mine").unwrap();
    std::fs::write(&target, b"someone else's").unwrap();
    let err = out.commit().unwrap_err();
    assert!(matches!(err, OutputError::Exists { .. }), "{err}");
    assert_eq!(std::fs::read(&target).unwrap(), b"someone else's");
    assert_eq!(listing(dir.path()), ["n.mcap"]);
}

#[test]
fn a_target_turned_into_a_link_before_commit_is_not_replaced() {
    #[cfg(unix)]
    {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("t.json");
        std::fs::write(&target, b"old").unwrap();
        let mut out = OutputFile::create(&target, Replace::Regular).unwrap();
        out.write_all(b"new").unwrap();
        std::fs::remove_file(&target).unwrap();
        std::os::unix::fs::symlink("/etc/hostname", &target).unwrap();
        assert!(matches!(
            out.commit().unwrap_err(),
            OutputError::NotRegular { .. }
        ));
        assert!(std::fs::symlink_metadata(&target)
            .unwrap()
            .file_type()
            .is_symlink());
    }
}

#[cfg(unix)]
#[test]
fn a_replaced_file_keeps_its_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("p.json");
    std::fs::write(&target, b"old").unwrap();
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
    write_bytes(&target, b"new", Replace::Regular).unwrap();
    let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
}

#[test]
fn create_new_refuses_an_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("play.mcap");
    let mut f = create_new(&target).unwrap();
    f.write_all(b"episode 1").unwrap();
    drop(f);
    assert!(matches!(
        create_new(&target).unwrap_err(),
        OutputError::Exists { .. }
    ));
    assert_eq!(std::fs::read(&target).unwrap(), b"episode 1");
}

#[test]
fn io_errors_name_the_target_once() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"").unwrap();
    // A file where the folder should be.
    let err = write_bytes(blocker.join("x.json"), b"x", Replace::Regular).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("x.json: cannot"), "{text}");
    assert_eq!(text.matches("os error").count(), 1, "{text}");
}

#[cfg(unix)]
#[test]
fn inputs_must_be_regular_files_within_their_limit() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("c.json");
    std::fs::write(&file, b"0123456789").unwrap();
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(&file, &link).unwrap();
    assert_eq!(read_capped(&file, 10, "a test").unwrap(), b"0123456789");
    // A link to a regular file is read (inputs follow links; only outputs refuse them).
    assert_eq!(read_text_capped(&link, 10, "a test").unwrap(), "0123456789");
    let e = read_capped(&file, 9, "a certificate").unwrap_err();
    assert_eq!(
        e.to_string(),
        "larger than 9 bytes, the limit for a certificate"
    );
    let fifo = dir.path().join("pipe");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    // Would block forever if it were opened for reading without a writer.
    let e = open_regular(&fifo).unwrap_err();
    assert!(
        e.to_string().starts_with("is a FIFO, not a regular file"),
        "{e}"
    );
    let e = read_capped(dir.path(), 100, "a test").unwrap_err();
    assert!(e.to_string().starts_with("is a folder"), "{e}");
    std::fs::write(&file, [0xff, 0xfe]).unwrap();
    assert!(read_text_capped(&file, 10, "a test").is_err());
}
