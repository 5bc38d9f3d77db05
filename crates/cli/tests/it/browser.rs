//! The game page in a real browser (issue 8): headless Chromium (Debian's `chromium`, driven by
//! `playwright-core` from npm, `tests/browser/play.mjs`) loads the page served by
//! `playsafe play`, plays an episode with synthetic key presses, and checks that the canvas
//! draws; the episode must then be in the recorded dataset with source `human`.
//!
//! Needs `chromium`, `node` and `tests/browser/node_modules` (`.ci/run` installs them:
//! `scripts/install-browser-test.sh`). Without them the test is skipped with a message on a
//! developer machine, and fails in CI (`CI` set).

use crate::common::repo;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn chromium() -> PathBuf {
    std::env::var_os("PLAYSAFE_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"))
}

fn missing() -> Vec<String> {
    let mut m = Vec::new();
    if !chromium().exists() {
        m.push(format!("chromium ({})", chromium().display()));
    }
    if Command::new("node").arg("--version").output().is_err() {
        m.push("node".into());
    }
    if !repo()
        .join("tests/browser/node_modules/playwright-core")
        .exists()
    {
        m.push("tests/browser/node_modules (npm ci in tests/browser)".into());
    }
    m
}

#[test]
fn headless_chromium_plays_an_episode() {
    let m = missing();
    if !m.is_empty() {
        let msg = format!(
            "browser test needs {}: run scripts/install-browser-test.sh",
            m.join(", ")
        );
        if std::env::var_os("CI").is_some() {
            panic!("{msg}");
        }
        eprintln!("SKIPPED: {msg}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut server = Command::new(env!("CARGO_BIN_EXE_playsafe"))
        .args([
            "play",
            "--scenario",
            "rigid-object",
            "--bind",
            "127.0.0.1:0",
            "--countdown",
            "0.5",
            "--dataset",
        ])
        .arg(dir.path())
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(server.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    std::thread::spawn(move || {
        let mut sink = String::new();
        while out.read_line(&mut sink).map(|n| n > 0).unwrap_or(false) {
            sink.clear();
        }
    });
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("no URL in {line:?}"))
        .to_string();
    let shot = dir.path().join("page.png");
    let run = Command::new("node")
        .arg(repo().join("tests/browser/play.mjs"))
        .arg(&url)
        .arg(&shot)
        .current_dir(repo().join("tests/browser"))
        .output()
        .unwrap();
    let _ = Command::new("kill")
        .args(["-INT", &server.id().to_string()])
        .status();
    let _ = server.wait();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.status.success(), "browser test failed: {text}");
    assert!(text.contains("\"ok\":true"), "{text}");
    let png = std::fs::metadata(&shot).unwrap().len();
    assert!(png > 10_000, "screenshot of {png} bytes");
    // The played episode is recorded, as a human's, under the name the page entered.
    let files: Vec<PathBuf> = std::fs::read_dir(dir.path().join("human"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(files.len(), 1);
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert!(!ds.episodes.is_empty());
    assert_eq!(
        ds.episodes[0].start.source,
        playsafe_dataset::SourceKind::Human
    );
    assert_eq!(ds.episodes[0].start.source_name, "browser-test");
}
