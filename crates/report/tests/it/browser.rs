//! The rigid-object report in a real browser (issue 9): headless Chromium (Debian's
//! `chromium`, driven by `playwright-core` from npm, `tests/browser/report.mjs`) opens
//! `index.html` from disk, checks the four figures are laid out and drawn, and that a
//! full-page screenshot is not blank.
//!
//! Needs `chromium`, `node` and `tests/browser/node_modules` (`scripts/install-browser-test.sh`).
//! Without them the test is skipped with a message on a developer machine, and fails in CI
//! (`CI` set) — the policy of the root `tests/browser.rs`.

use std::path::PathBuf;
use std::process::Command;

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
    if !crate::common::repo()
        .join("tests/browser/node_modules/playwright-core")
        .exists()
    {
        m.push("tests/browser/node_modules (npm ci in tests/browser)".into());
    }
    m
}

/// A `file://` URL of an absolute path (characters a URL path cannot hold percent-encoded).
fn file_url(path: &std::path::Path) -> String {
    let mut url = String::from("file://");
    for b in path.to_string_lossy().bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => {
                url.push(b as char)
            }
            _ => url.push_str(&format!("%{b:02X}")),
        }
    }
    url
}

#[test]
fn headless_chromium_shows_the_report() {
    let m = missing();
    if !m.is_empty() {
        let msg = format!(
            "report browser test needs {}: run scripts/install-browser-test.sh",
            m.join(", ")
        );
        if std::env::var_os("CI").is_some() {
            panic!("{msg}");
        }
        eprintln!("SKIPPED: {msg}");
        return;
    }
    let f = crate::common::full("rigid-object");
    let dir = tempfile::tempdir().unwrap();
    let index = playsafe_report::write_report(&f.input(), &dir.path().join("report")).unwrap();
    let shot = dir.path().join("report.png");
    let run = Command::new("node")
        .arg(crate::common::repo().join("tests/browser/report.mjs"))
        .arg(file_url(&index))
        .arg(&shot)
        .current_dir(crate::common::repo().join("tests/browser"))
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.status.success(), "browser test failed: {text}");
    assert!(text.contains("\"ok\":true"), "{text}");
    assert!(text.contains("\"svgs\":4"), "{text}");
    let png = std::fs::metadata(&shot).unwrap().len();
    assert!(png > 50_000, "screenshot of {png} bytes");
}
