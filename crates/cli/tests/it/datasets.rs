//! Issue 18, items 6, 8 and 9: folder walks that neither loop nor repeat a file through
//! symlinks, the scenario a dataset embeds against the scenario file, the datasets folder
//! (`./datasets` whenever it exists) and certificates that name their data relative to the
//! dataset root whatever `$PLAYSAFE_DATASETS` says.

use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{playsafe, repo};

/// Runs `playsafe` in `dir` with `PLAYSAFE_DATASETS` set to `datasets` (or unset), killed and
/// failed after `limit`: a walk that loops fails the test instead of hanging it.
fn run(dir: &Path, datasets: Option<&Path>, args: &[&str], limit: Duration) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_playsafe"));
    cmd.args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    match datasets {
        Some(d) => cmd.env("PLAYSAFE_DATASETS", d),
        None => cmd.env_remove("PLAYSAFE_DATASETS"),
    };
    let mut child = cmd.spawn().expect("run playsafe");
    let started = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().expect("output");
            panic!(
                "playsafe {args:?} still running after {limit:?}\n{}",
                String::from_utf8_lossy(&o.stdout)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const LIMIT: Duration = Duration::from_secs(120);

/// `<project>/datasets/rigid-object/` with the shipped scenario file and the shipped
/// operator-model recording (one episode covers Init), plus hostile links: `self -> .`,
/// `up -> ..`, a second name for the recording and a linked copy of the folder.
fn project(project: &Path) -> PathBuf {
    let scen = project.join("datasets/rigid-object");
    let data = scen.join("operator-model");
    std::fs::create_dir_all(&data).unwrap();
    let shipped = repo().join("datasets/rigid-object");
    std::fs::copy(shipped.join("scenario.toml"), scen.join("scenario.toml")).unwrap();
    std::fs::copy(
        shipped.join("operator-model/operator-model.mcap"),
        data.join("operator-model.mcap"),
    )
    .unwrap();
    symlink(".", data.join("self")).unwrap();
    symlink("..", data.join("up")).unwrap();
    symlink("operator-model.mcap", data.join("again.mcap")).unwrap();
    symlink("operator-model", scen.join("linked")).unwrap();
    symlink(".", project.join("datasets/self")).unwrap();
    project.join("datasets")
}

#[test]
fn symlink_cycles_neither_hang_nor_repeat_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let datasets = project(dir.path());
    // `dataset info` of the folder: the one file, once, under its real name.
    let o = run(
        dir.path(),
        None,
        &["dataset", "info", datasets.to_str().unwrap()],
        LIMIT,
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    let files: Vec<&str> = out.lines().filter(|l| l.starts_with("file ")).collect();
    assert_eq!(files.len(), 1, "{out}");
    assert!(
        files[0].ends_with("rigid-object/operator-model/operator-model.mcap"),
        "{out}"
    );
    // A folder and a file in it, and the file by a second name: still once.
    let data = datasets.join("rigid-object/operator-model");
    let o = run(
        dir.path(),
        None,
        &[
            "dataset",
            "info",
            data.to_str().unwrap(),
            data.join("again.mcap").to_str().unwrap(),
            data.join("operator-model.mcap").to_str().unwrap(),
        ],
        LIMIT,
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert_eq!(out.lines().filter(|l| l.starts_with("file ")).count(), 1);
    // `certify` of the scenario (its default files: the folder, walked) in the project, whose
    // ./datasets it uses: the file's 8 episodes offered once, Init covered, and the checker
    // binds the certificate.
    let o = run(
        dir.path(),
        None,
        &[
            "certify",
            "--scenario",
            "rigid-object",
            "--strict",
            "--out",
            "c.json",
        ],
        LIMIT,
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    let row = out
        .lines()
        .find(|l| l.starts_with("rigid-object"))
        .unwrap_or_else(|| panic!("{out}"));
    let cols: Vec<&str> = row.split_whitespace().collect();
    assert_eq!((cols[1], cols[4]), ("8", "100.00%"), "{out}");
    assert!(!err.contains("warning"), "{err}");
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("c.json")).unwrap()).unwrap();
    assert_eq!(
        cert["trajectories"][0]["source"]["file"],
        "datasets/rigid-object/operator-model/operator-model.mcap"
    );
    let o = run(dir.path(), None, &["check", "--strict", "c.json"], LIMIT);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    // `scenario list`: the linked `self` is not a second scenario folder.
    let o = run(dir.path(), None, &["scenario", "list"], LIMIT);
    let (out, _) = text(&o);
    assert_eq!(
        out.lines()
            .filter(|l| l.trim_start().starts_with("rigid-object"))
            .count(),
        1,
        "{out}"
    );
}

/// Item 9: a project's own `./datasets` is used although it has no `rigid-object` folder.
#[test]
fn a_local_datasets_folder_is_used_whatever_it_holds() {
    let dir = tempfile::tempdir().unwrap();
    let mine = dir.path().join("datasets/my-robot");
    std::fs::create_dir_all(&mine).unwrap();
    let shipped =
        std::fs::read_to_string(repo().join("datasets/point-mass/scenario.toml")).unwrap();
    std::fs::write(
        mine.join("scenario.toml"),
        shipped.replace("name = \"point-mass\"", "name = \"my-robot\""),
    )
    .unwrap();
    let o = run(dir.path(), None, &["scenario", "list"], LIMIT);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("my-robot"), "{out}");
    assert!(!out.contains("rigid-object"), "{out}");
    // Without ./datasets: the scenarios built into playsafe.
    let elsewhere = tempfile::tempdir().unwrap();
    let o = run(elsewhere.path(), None, &["scenario", "list"], LIMIT);
    assert!(text(&o).0.contains("rigid-object"), "{}", text(&o).0);
}

/// Item 9: with `$PLAYSAFE_DATASETS` far from the current folder, the certificate names its
/// data relative to the folder holding the datasets folder — never by an absolute path — and
/// `playsafe check` in the same setting resolves them there.
#[test]
fn playsafe_datasets_paths_do_not_leak_into_certificates() {
    let lab = tempfile::tempdir().unwrap();
    let datasets = project(lab.path());
    let work = tempfile::tempdir().unwrap();
    let o = run(
        work.path(),
        Some(&datasets),
        &["certify", "--scenario", "rigid-object", "--out", "c.json"],
        LIMIT,
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    let raw = std::fs::read_to_string(work.path().join("c.json")).unwrap();
    let cert: serde_json::Value = serde_json::from_str(&raw).unwrap();
    assert_eq!(
        cert["trajectories"][0]["source"]["file"],
        "datasets/rigid-object/operator-model/operator-model.mcap"
    );
    let lab_path = lab.path().canonicalize().unwrap();
    assert!(!raw.contains(lab_path.to_str().unwrap()), "{raw}");
    let o = run(
        work.path(),
        Some(&datasets),
        &["check", "--strict", "c.json"],
        LIMIT,
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(out.contains("provenance checked"), "{out}");
    // An explicit file outside the dataset root is refused with the root named.
    let stray = work.path().join("stray.mcap");
    std::fs::copy(
        repo().join("datasets/rigid-object/operator-model/operator-model.mcap"),
        &stray,
    )
    .unwrap();
    let o = run(
        work.path(),
        Some(&datasets),
        &[
            "certify",
            "--scenario",
            "rigid-object",
            stray.to_str().unwrap(),
            "--out",
            "d.json",
        ],
        LIMIT,
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}{err}");
    assert!(err.contains("outside the dataset root"), "{err}");
    assert!(!work.path().join("d.json").exists());
}

/// Item 8: a dataset recorded under another scenario text is certified against the scenario
/// file with a warning that names the file and the key; `--strict` refuses it (exit 2).
#[test]
fn an_embedded_scenario_that_differs_is_said_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = repo().join("datasets/rigid-object");
    let text_of = std::fs::read_to_string(shipped.join("scenario.toml")).unwrap();
    let changed = text_of.replacen("radius = 0.3", "radius = 0.31", 1);
    assert_ne!(changed, text_of);
    let moved = dir.path().join("moved.toml");
    std::fs::write(&moved, changed).unwrap();
    // Reformatted only (a comment): the same scenario, no warning.
    let same = dir.path().join("same.toml");
    std::fs::write(&same, format!("# my copy\n{text_of}")).unwrap();
    let input = shipped.join("external/inputs/steer-below.csv");
    for (toml, out) in [(&moved, "moved.mcap"), (&same, "same.mcap")] {
        let o = run(
            dir.path(),
            None,
            &[
                "simulate",
                "--scenario",
                toml.to_str().unwrap(),
                "--input-kind",
                "core",
                "--name",
                "steer.py",
                "--input",
                input.to_str().unwrap(),
                "--out",
                out,
            ],
            LIMIT,
        );
        assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    }
    let certify = |file: &str, strict: bool| {
        let mut args = vec!["certify", "--scenario", "rigid-object", file];
        args.extend(["--out", "c.json"]);
        if strict {
            args.push("--strict");
        }
        run(dir.path(), None, &args, LIMIT)
    };
    let o = certify("moved.mcap", false);
    let (out, err) = text(&o);
    assert_ne!(o.status.code(), Some(2), "{out}{err}");
    assert!(
        err.contains("warning: moved.mcap: recorded with another scenario than")
            && err.contains(
                "unsafe[0].radius: the dataset's scenario says 0.31, the scenario file 0.3"
            ),
        "{err}"
    );
    std::fs::remove_file(dir.path().join("c.json")).unwrap();
    let o = certify("moved.mcap", true);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}{err}");
    assert!(
        err.contains("moved.mcap") && err.contains("--strict"),
        "{err}"
    );
    assert!(!dir.path().join("c.json").exists());
    let o = certify("same.mcap", true);
    let (out, err) = text(&o);
    assert_ne!(o.status.code(), Some(2), "{out}{err}");
    assert!(!err.contains("another scenario"), "{err}");
    // The shipped datasets embed their shipped scenarios: no warning, --strict passes.
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        "--strict",
        "--out",
        dir.path().join("shipped.json").to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(!err.contains("warning"), "{err}");
}
