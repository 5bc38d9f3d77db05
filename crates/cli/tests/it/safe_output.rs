//! Issue 18, items 1–3: every file `playsafe` writes goes through the one safe output path
//! (crates/output): links, FIFOs and devices are refused, never replaced; existing datasets
//! are replaced only with `--force`, atomically; a failed or killed run leaves the old file
//! exactly as it was and no temporary file beside it.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{playsafe, repo};

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn mkfifo(path: &Path) {
    let ok = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(ok.success());
}

fn is_fifo(path: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::symlink_metadata(path)
        .map(|m| m.file_type().is_fifo())
        .unwrap_or(false)
}

fn is_link(path: &Path) -> bool {
    std::fs::symlink_metadata(path)
        .map(|m| m.file_type().is_symlink())
        .unwrap_or(false)
}

/// A folder with a FIFO `pipe`, a precious file `real.json` and a link `link.json` to it.
fn hostile_targets() -> (tempfile::TempDir, PathBuf, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    mkfifo(&fifo);
    let real = dir.path().join("real.json");
    std::fs::write(&real, b"precious").unwrap();
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    (dir, fifo, real, link)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn certify_merge_and_shard_refuse_fifos_and_links_before_any_work() {
    let (dir, fifo, real, link) = hostile_targets();
    let runs: Vec<Vec<&str>> = vec![
        vec!["certify", "--scenario", "point-mass", "--out", s(&fifo)],
        vec!["certify", "--scenario", "point-mass", "--out", s(&link)],
        vec![
            "certify",
            "--scenario",
            "point-mass",
            "--shard",
            "0/2",
            "--out",
            s(&link),
        ],
        vec![
            "merge",
            "--scenario",
            "point-mass",
            "--out",
            s(&fifo),
            "no-such.partial.json",
        ],
    ];
    for args in runs {
        let o = playsafe(&args);
        let e = err(&o);
        assert_eq!(code(&o), Some(2), "{args:?}: {e}");
        assert!(
            e.contains("is a FIFO") || e.contains("is a symbolic link"),
            "{args:?}: {e}"
        );
        assert!(e.contains("will not replace it"), "{e}");
    }
    assert!(is_fifo(&fifo));
    assert!(is_link(&link));
    assert_eq!(std::fs::read(&real).unwrap(), b"precious");
    assert_eq!(listing(dir.path()), ["link.json", "pipe", "real.json"]);
}

/// A CSV of plant inputs for `simulate` on rigid-object: `seconds` of a gentle push.
fn push_csv(dir: &Path, seconds: f64) -> PathBuf {
    let csv = dir.join("push.csv");
    std::fs::write(&csv, format!("duration,w1,w2\n{seconds},0.2,-0.3\n")).unwrap();
    csv
}

fn simulate_args<'a>(csv: &'a Path, out: &'a Path, force: bool) -> Vec<&'a str> {
    let mut v = vec![
        "simulate",
        "--scenario",
        "rigid-object",
        "--input-kind",
        "core",
        "--input",
        s(csv),
        "--out",
        s(out),
    ];
    if force {
        v.push("--force");
    }
    v
}

#[test]
fn dataset_writers_refuse_fifos_and_links_even_with_force() {
    let (dir, fifo, real, link) = hostile_targets();
    let csv = push_csv(dir.path(), 0.5);
    for target in [&fifo, &link] {
        for force in [false, true] {
            let o = playsafe(&simulate_args(&csv, target, force));
            let e = err(&o);
            assert_eq!(code(&o), Some(2), "{e}");
            assert!(e.contains("will not replace it"), "{e}");
        }
        let o = playsafe(&[
            "plan",
            "--scenario",
            "point-mass",
            "--force",
            "--out",
            s(target),
        ]);
        assert_eq!(code(&o), Some(2), "{}", err(&o));
    }
    assert!(is_fifo(&fifo) && is_link(&link));
    assert_eq!(std::fs::read(&real).unwrap(), b"precious");
    assert_eq!(
        listing(dir.path()),
        ["link.json", "pipe", "push.csv", "real.json"]
    );
}

/// An existing dataset (a copy of a shipped one) in a fresh folder.
fn existing_dataset(dir: &Path) -> (PathBuf, Vec<u8>) {
    let shipped = repo().join("datasets/rigid-object/external/steer-below.mcap");
    let bytes = std::fs::read(shipped).unwrap();
    let path = dir.join("mine.mcap");
    std::fs::write(&path, &bytes).unwrap();
    (path, bytes)
}

#[test]
fn a_failed_forced_write_leaves_the_old_dataset_and_no_litter() {
    let dir = tempfile::tempdir().unwrap();
    let (out, before) = existing_dataset(dir.path());
    // Bad input: found before anything is written.
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "w1,w2\n1,abc\n").unwrap();
    let o = playsafe(&simulate_args(&bad, &out, true));
    assert_eq!(code(&o), Some(2), "{}", err(&o));
    assert_eq!(std::fs::read(&out).unwrap(), before);
    assert_eq!(listing(dir.path()), ["bad.csv", "mine.mcap"]);
    // Without --force an existing dataset is refused, whatever the input.
    let csv = push_csv(dir.path(), 0.5);
    let o = playsafe(&simulate_args(&csv, &out, false));
    assert_eq!(code(&o), Some(2));
    assert!(err(&o).contains("mine.mcap: exists"), "{}", err(&o));
    assert_eq!(std::fs::read(&out).unwrap(), before);
}

#[test]
fn a_forced_write_killed_mid_file_leaves_the_old_dataset_intact() {
    // The old failure: `--force` truncated the dataset in place, so a full disk lost it. Here
    // the kernel stops the new file at 4 KiB (RLIMIT_FSIZE: SIGXFSZ kills the process), which
    // is what a full disk does to a writer halfway through.
    let dir = tempfile::tempdir().unwrap();
    let (out, before) = existing_dataset(dir.path());
    let csv = push_csv(dir.path(), 3.0);
    let script = "ulimit -f 4 && exec \"$0\" \"$@\"";
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_playsafe"))
        .args(simulate_args(&csv, &out, true))
        .current_dir(repo())
        .env_remove("PLAYSAFE_DATASETS")
        .output()
        .unwrap();
    assert!(!o.status.success(), "the write should have been stopped");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the old dataset must survive a write that dies halfway"
    );
    // The same run without the limit replaces it whole.
    let o = playsafe(&simulate_args(&csv, &out, true));
    assert_eq!(code(&o), Some(0), "{}", err(&o));
    assert_ne!(std::fs::read(&out).unwrap(), before);
    let o = playsafe(&["dataset", "info", s(&out)]);
    assert_eq!(code(&o), Some(0), "{}", err(&o));
}

#[test]
fn concurrent_forced_writes_of_one_dataset_leave_one_whole_file() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = existing_dataset(dir.path());
    let short = push_csv(dir.path(), 0.4);
    let long = dir.path().join("long.csv");
    std::fs::write(&long, "duration,w1,w2\n2.0,-0.1,0.1\n").unwrap();
    let spawn = |csv: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_playsafe"))
            .args(simulate_args(csv, &out, true))
            .current_dir(repo())
            .env_remove("PLAYSAFE_DATASETS")
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let children: Vec<_> = (0..6)
        .map(|i| spawn(if i % 2 == 0 { &short } else { &long }))
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let o = playsafe(&["dataset", "info", s(&out)]);
    assert_eq!(code(&o), Some(0), "a mix of two runs' bytes: {}", err(&o));
    assert_eq!(listing(dir.path()), ["long.csv", "mine.mcap", "push.csv"]);
}

#[test]
fn until_covered_refuses_an_existing_suggested_dataset_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let (suggested, before) = existing_dataset(dir.path());
    let cert = dir.path().join("c.json");
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        "--until-covered",
        "--suggested-out",
        s(&suggested),
        "--out",
        s(&cert),
    ]);
    let e = err(&o);
    assert_eq!(code(&o), Some(2), "{e}");
    assert!(
        e.contains("mine.mcap: exists") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(std::fs::read(&suggested).unwrap(), before);
    assert!(!cert.exists(), "refused before any work");
}

#[test]
fn an_episode_the_writer_refuses_leaves_no_file_and_the_old_one_intact() {
    // An input so large that the state overflows to NaN: the run is simulated, but the writer
    // refuses the episode. The old writer had already created the file and left a dataset of
    // 0 episodes (or, with --force, had truncated the old one).
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("huge.csv");
    std::fs::write(&csv, "duration,w1,w2\n1,1e308,1e308\n").unwrap();
    let fresh = dir.path().join("fresh.mcap");
    let o = playsafe(&simulate_args(&csv, &fresh, false));
    let e = err(&o);
    assert_eq!(code(&o), Some(2), "{e}");
    assert!(
        e.contains("fresh.mcap: episode 0, step 1") && e.contains("NaN"),
        "{e}"
    );
    assert_eq!(listing(dir.path()), ["huge.csv"]);
    let (old, before) = existing_dataset(dir.path());
    let o = playsafe(&simulate_args(&csv, &old, true));
    assert_eq!(code(&o), Some(2), "{}", err(&o));
    assert_eq!(std::fs::read(&old).unwrap(), before);
    assert_eq!(listing(dir.path()), ["huge.csv", "mine.mcap"]);
}

/// Runs `playsafe` in `dir` and kills it after 30 s (a regression would block on a FIFO).
fn bounded(dir: &Path, args: &[&str]) -> Output {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_playsafe"))
        .args(args)
        .current_dir(dir)
        .env_remove("PLAYSAFE_DATASETS")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            panic!("{args:?} blocked (a FIFO opened as input?)");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn fifos_named_as_inputs_are_refused_not_waited_on() {
    // A project of one's own: datasets/rigid-object/ with the scenario file, and FIFOs where a
    // certificate, a partial, a CSV, a dataset and (in a second project) the scenario file
    // should be.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenario_dir = d.join("datasets/rigid-object");
    std::fs::create_dir_all(&scenario_dir).unwrap();
    std::fs::copy(
        repo().join("datasets/rigid-object/scenario.toml"),
        scenario_dir.join("scenario.toml"),
    )
    .unwrap();
    mkfifo(&d.join("pipe"));
    mkfifo(&scenario_dir.join("pipe.mcap"));
    let runs: Vec<Vec<&str>> = vec![
        vec!["validate", "--cert", "pipe"],
        vec!["controller", "--cert", "pipe", "--x0", "0,0"],
        vec!["report", "--cert", "pipe", "--out", "r"],
        vec!["merge", "--scenario", "rigid-object", "pipe"],
        vec!["dataset", "info", "pipe"],
        vec![
            "simulate",
            "--scenario",
            "rigid-object",
            "--input",
            "pipe",
            "--out",
            "s.mcap",
        ],
        vec![
            "import",
            "--scenario",
            "rigid-object",
            "--flat-output",
            "pipe",
            "--out",
            "i.mcap",
        ],
        vec![
            "certify",
            "--scenario",
            "rigid-object",
            "datasets/rigid-object/pipe.mcap",
            "--out",
            "c.json",
        ],
    ];
    for args in runs {
        let o = bounded(d, &args);
        let e = err(&o);
        assert_eq!(code(&o), Some(2), "{args:?}: {e}");
        assert!(e.contains("is a FIFO, not a regular file"), "{args:?}: {e}");
    }
    // A FIFO as the scenario file.
    let other = d.join("other/datasets/rigid-object");
    std::fs::create_dir_all(&other).unwrap();
    mkfifo(&other.join("scenario.toml"));
    for name in ["rigid-object", "datasets/rigid-object/scenario.toml"] {
        let o = bounded(&d.join("other"), &["scenario", "show", name]);
        let e = err(&o);
        assert_eq!(code(&o), Some(2), "{e}");
        assert!(e.contains("is a FIFO"), "{e}");
    }
}
