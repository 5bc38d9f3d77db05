//! The game page in a real browser (issues 8, 19): headless Chromium (Debian's `chromium`,
//! driven by `playwright-core` from npm, `tests/browser/play.mjs`) loads the page served by
//! `playsafe play`, checks that the course is drawn before Play is pressed, plays an episode
//! with synthetic key presses (recorded) and one without input (not recorded), and checks that
//! the canvas draws; when play.mjs asks, the server is killed (SIGKILL) and the page must say
//! that the connection was lost and offer Reconnect. The episode played must then be the only
//! one in the recorded dataset (read in recover mode: the killed server left no footer), with
//! source `human`.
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
    play_in_browser("rigid-object", "--kill-check");
}

/// The game on an Init over start velocities as well as positions (issue 23): the page gets a
/// 4-D start and the map of the 4-D cover and draws it (play.mjs `--map-check`).
#[test]
fn headless_chromium_plays_a_four_dimensional_init() {
    play_in_browser("point-mass-velocity", "--map-check");
}

/// Runs play.mjs with `check` against `playsafe play --scenario scenario`.
fn play_in_browser(scenario: &str, check: &str) {
    let killing = check == "--kill-check";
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
            scenario,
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
    let mut node = Command::new("node")
        .arg(repo().join("tests/browser/play.mjs"))
        .arg(&url)
        .arg(&shot)
        .arg(check)
        .current_dir(repo().join("tests/browser"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut node_err = node.stderr.take().unwrap();
    let errors = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut node_err, &mut s);
        s
    });
    // play.mjs prints PLAYSAFE-KILL-SERVER-NOW once it has played; the server is then killed
    // (SIGKILL: no close frame, the page sees close code 1006) while the page stays open.
    let mut text = String::new();
    let mut killed = false;
    for l in BufReader::new(node.stdout.take().unwrap()).lines() {
        let Ok(l) = l else { break };
        if l.trim() == "PLAYSAFE-KILL-SERVER-NOW" && !killed {
            server.kill().unwrap();
            killed = true;
        }
        text.push_str(&l);
        text.push('\n');
    }
    let status = node.wait().unwrap();
    if !killed {
        let _ = server.kill();
    }
    let _ = server.wait();
    text.push_str(&errors.join().unwrap_or_default());
    assert!(status.success(), "browser test failed: {text}");
    assert!(text.contains("\"ok\":true"), "{text}");
    assert!(
        killed || !killing,
        "play.mjs never asked for the server to be killed: {text}"
    );
    let tags: &[&str] = if killing {
        &["", "-start", "-running", "-empty", "-lost"]
    } else {
        &["", "-start", "-running", "-empty", "-map"]
    };
    for tag in tags {
        let p = dir.path().join(format!("page{tag}.png"));
        let png = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(png > 10_000, "screenshot {} of {png} bytes", p.display());
        if let Some(keep) = std::env::var_os("PLAYSAFE_BROWSER_SHOTS") {
            let _ = std::fs::create_dir_all(&keep);
            let _ = std::fs::copy(&p, PathBuf::from(keep).join(p.file_name().unwrap()));
        }
    }
    // The played episode is recorded, as a human's, under the name the page entered.
    let files: Vec<PathBuf> = std::fs::read_dir(dir.path().join("human"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(files.len(), 1);
    let recover = playsafe_dataset::ReadOptions {
        recover: true,
        ..Default::default()
    };
    let ds = playsafe_dataset::read_file_with(&files[0], &recover).unwrap();
    // The episode without input was not recorded.
    assert_eq!(ds.episodes.len(), 1, "{text}");
    assert_eq!(
        ds.episodes[0].start.source,
        playsafe_dataset::SourceKind::Human
    );
    assert_eq!(ds.episodes[0].start.source_name, "browser-test");
}
