//! Issue 18, items 5, 7 and 9: sizes and counts an argument or simulate's CSV states are capped
//! before memory is allocated for them (each refusal an exit-2 error naming the argument, the
//! value, the limit and how to proceed); text from files is printed with its control
//! characters escaped; negative numbers reach playsafe's own checks; an I/O error is named
//! once; stated floats print compactly.

use std::path::Path;
use std::process::Output;

use crate::common::{playsafe, playsafe_in, repo};

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exit code")
}

/// Runs playsafe in the repository with its address space limited to 1 GiB (`ulimit -v`), so
/// that an allocation the size of a stated count aborts instead of passing unnoticed.
fn limited(args: &[&str]) -> Output {
    std::process::Command::new("/bin/sh")
        .arg("-c")
        .arg("ulimit -v 1048576 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_playsafe"))
        .args(args)
        .current_dir(repo())
        .env_remove("PLAYSAFE_DATASETS")
        .output()
        .expect("run playsafe")
}

/// Exit 2 with every one of `needles` in the error (and no clap usage error, no panic).
#[track_caller]
fn refused(o: &Output, needles: &[&str]) {
    let (out, err) = text(o);
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(err.starts_with("playsafe: error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn simulate_memory_follows_t_max_not_the_stated_duration() {
    let dir = tempfile::tempdir().unwrap();
    for (i, d) in ["1e12", "1e300"].iter().enumerate() {
        let csv = write(
            dir.path(),
            &format!("long{i}.csv"),
            &format!("duration,F1,F2\n{d},1,0\n"),
        );
        let out = dir.path().join(format!("long{i}.mcap"));
        let o = limited(&[
            "simulate",
            "--scenario",
            "rigid-object",
            "--input",
            &csv,
            "--out",
            out.to_str().unwrap(),
        ]);
        let (stdout, err) = text(&o);
        assert_eq!(code(&o), 0, "{d}: {stdout}\n{err}");
        // Thrust (1, 0) from the centre of Init flies into Goal well before T_max = 15 s.
        assert!(stdout.contains("-> goal after"), "{stdout}");
    }
    // A per-step file longer than T_max: every row is still checked.
    let mut rows = String::from("F1,F2\n");
    rows.push_str(&"0,0\n".repeat(2_000));
    rows.push_str("0,x\n");
    let csv = write(dir.path(), "bad.csv", &rows);
    let o = playsafe(&[
        "simulate",
        "--scenario",
        "rigid-object",
        "--input",
        &csv,
        "--out",
        dir.path().join("bad.mcap").to_str().unwrap(),
    ]);
    refused(&o, &["line 2002", "`x` is not a number"]);
}

#[test]
fn validate_caps_samples_and_substeps() {
    let cert = "certificates/rigid-object.cert.json";
    let o = limited(&["validate", "--cert", cert, "--samples", "100000000000"]);
    refused(&o, &["--samples 100000000000", "1000000", "--seed"]);
    let o = limited(&["validate", "--cert", cert, "--substeps", "1000000000"]);
    refused(&o, &["--substeps 1000000000", "from 10 to 1000"]);
    // Fewer than 10 sub-steps was silently 10: now it is refused.
    let o = playsafe(&["validate", "--cert", cert, "--substeps", "5"]);
    refused(&o, &["--substeps 5", "from 10 to 1000", "h/10"]);
    let o = playsafe(&["validate", "--cert", cert, "--samples", "-1"]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 2, "{err}");
    assert!(!err.contains("unexpected argument"), "{err}");
    // A sampled certificate flies 15 runs per initial state.
    let o = limited(&[
        "validate",
        "--cert",
        "certificates/point-mass.sampled.cert.json",
        "--samples",
        "100000",
    ]);
    refused(
        &o,
        &[
            "--samples 100000",
            "15 runs each",
            "at most 66666",
            "--seed",
        ],
    );
    let o = playsafe(&[
        "report",
        "--cert",
        cert,
        "--validate",
        "2000000",
        "--out",
        "/nonexistent",
    ]);
    refused(&o, &["--validate 2000000", "1000000"]);
}

#[test]
fn plan_caps_its_counts_and_checks_its_settings_first() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.mcap");
    let out = out.to_str().unwrap();
    let plan = |extra: &[&str]| {
        let mut args = vec!["plan", "--scenario", "rigid-object", "--out", out];
        args.extend_from_slice(extra);
        limited(&args)
    };
    refused(
        &plan(&["--count", "1000000000000"]),
        &[
            "--count 1000000000000",
            "limit of 1000 plans",
            "--sweep",
            "--seed",
        ],
    );
    refused(
        &plan(&["--grid", "100"]),
        &["--grid 100", "100 × 100", "1000"],
    );
    refused(
        &plan(&["--sweep", "100000000"]),
        &["--sweep 100000000", "1000000"],
    );
    refused(
        &plan(&["--sweep", "10", "--references", "1000"]),
        &["--references 1000", "1000 × 1000"],
    );
    refused(
        &plan(&["--input-fraction", "-1"]),
        &["--input-fraction -1", "(0, 1]"],
    );
    refused(
        &plan(&["--horizon", "1e300"]),
        &["--horizon 1e300:", "T_max = 15 s"],
    );
    refused(
        &plan(&["--arrival", "0.001"]),
        &["--arrival 0.001:", "at least h = 0.02 s", "T_max = 15 s"],
    );
    refused(
        &plan(&["--arrival", "NaN"]),
        &["--arrival NaN:", "T_max = 15 s"],
    );
    refused(
        &plan(&["--clearance-decay", "NaN"]),
        &["--clearance-decay NaN", "finite"],
    );
    assert!(!dir.path().join("p.mcap").exists());
}

#[test]
fn step_sizes_are_bounded_below() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "in.csv", "duration,F1,F2\n1.0,1,0\n");
    let out = dir.path().join("o.mcap");
    let o = limited(&[
        "simulate",
        "--scenario",
        "rigid-object",
        "--input",
        &csv,
        "--out",
        out.to_str().unwrap(),
        "--rk4-step",
        "1e-12",
    ]);
    refused(&o, &["--rk4-step 1e-12", "h / 10000 = 2e-6 s"]);
    let track = write(dir.path(), "t.csv", "t,X,Y\n0,0.05,-0.05\n0.1,0.05,-0.05\n");
    let o = limited(&[
        "import",
        "--scenario",
        "rigid-object",
        "--flat-output",
        &track,
        "--out",
        out.to_str().unwrap(),
        "--rk4-step",
        "-1",
    ]);
    refused(&o, &["--rk4-step -1", "positive"]);
    assert!(!out.exists());
}

#[test]
fn import_caps_the_span_of_a_track() {
    let dir = tempfile::tempdir().unwrap();
    let mut rows = String::from("t,X,Y\n");
    for i in 0..12 {
        rows.push_str(&format!("{},0.05,-0.05\n", i as f64 * 1e8));
    }
    let track = write(dir.path(), "long.csv", &rows);
    let out = dir.path().join("o.mcap");
    let o = limited(&[
        "import",
        "--scenario",
        "rigid-object",
        "--flat-output",
        &track,
        "--out",
        out.to_str().unwrap(),
        "--knot-spacing",
        "1e6",
    ]);
    refused(
        &o,
        &["long.csv", "span 1.1e9 s", "at most 100000 steps", "split"],
    );
    assert!(!out.exists());
}

#[test]
fn game_and_budget_arguments_are_capped() {
    let o = limited(&[
        "bot",
        "--url",
        "ws://127.0.0.1:1/ws",
        "--players",
        "1000000000000",
    ]);
    refused(&o, &["--players 1000000000000", "limit of 64"]);
    let o = playsafe(&["play", "--scenario", "rigid-object", "--countdown", "1e300"]);
    refused(&o, &["--countdown 1e300:", "3600"]);
    let o = playsafe(&["play", "--scenario", "rigid-object", "--speed", "-2"]);
    refused(&o, &["--speed -2:", "positive"]);
    // Issue 19: who may connect and how many.
    let o = playsafe(&[
        "play",
        "--scenario",
        "rigid-object",
        "--allow-origin",
        "ftp://evil.example",
    ]);
    refused(&o, &["--allow-origin", "http:// or https://"]);
    let o = playsafe(&[
        "play",
        "--scenario",
        "rigid-object",
        "--allow-origin",
        "https://x.org/path",
    ]);
    refused(&o, &["--allow-origin", "without a path"]);
    let o = playsafe(&["play", "--scenario", "rigid-object", "--max-players", "0"]);
    refused(&o, &["--max-players 0", "must be positive"]);
    let o = limited(&[
        "play",
        "--scenario",
        "rigid-object",
        "--max-players",
        "100000000000",
    ]);
    refused(&o, &["--max-players 100000000000", "limit of 10000"]);
    let o = playsafe(&["bot", "--url", "ws://127.0.0.1:1/ws", "--token", "a\"b"]);
    refused(&o, &["--token", "hex digits"]);
    let o = playsafe(&["bot", "--url", "ws://127.0.0.1:1/ws", "--blend"]);
    refused(&o, &["--blend", "--serve"]);
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        "--until-covered",
        "--budget",
        "1000000",
        "/nonexistent.mcap",
    ]);
    refused(&o, &["--budget 1000000", "1000"]);
}

#[test]
fn negative_numbers_get_playsafes_own_message() {
    let cert = "certificates/rigid-object.cert.json";
    for (args, needle) in [
        (
            vec!["certify", "--scenario", "rigid-object", "--alpha", "-1"],
            "--alpha -1: must be a finite number ≥ 0",
        ),
        (
            vec![
                "merge",
                "--scenario",
                "rigid-object",
                "--alpha",
                "-1",
                "x.json",
            ],
            "--alpha -1",
        ),
        (
            vec!["validate", "--cert", cert, "--noise", "-1"],
            "--noise -1",
        ),
        (
            vec!["validate", "--cert", cert, "--disturbance", "-0.5"],
            "--disturbance -0.5",
        ),
        (
            vec![
                "import",
                "--scenario",
                "rigid-object",
                "--flat-output",
                "x.csv",
                "--out",
                "/nonexistent/x.mcap",
                "--smoothing",
                "-1",
            ],
            "--smoothing -1",
        ),
        (
            vec!["play", "--scenario", "rigid-object", "--cap", "-0.5"],
            "--cap -0.5",
        ),
    ] {
        let o = playsafe(&args);
        refused(&o, &[needle]);
    }
}

#[test]
fn an_io_error_is_named_once() {
    for args in [
        vec!["validate", "--cert", "/nonexistent/c.json"],
        vec!["controller", "--cert", "/nonexistent/c.json", "--x0", "1"],
        vec!["merge", "--scenario", "rigid-object", "/nonexistent/p.json"],
        vec![
            "compare",
            "--scenario",
            "rigid-object",
            "/nonexistent/d.mcap",
        ],
        vec![
            "report",
            "--cert",
            "/nonexistent/c.json",
            "--out",
            "/nonexistent/r",
        ],
    ] {
        let o = playsafe(&args);
        let (_, err) = text(&o);
        assert_eq!(code(&o), 2, "{args:?}: {err}");
        assert_eq!(err.matches("os error 2").count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn stated_floats_print_compactly() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "tiny.csv", "duration,F1,F2\n1e-300,1,0\n");
    let o = playsafe(&[
        "simulate",
        "--scenario",
        "rigid-object",
        "--input",
        &csv,
        "--out",
        dir.path().join("o.mcap").to_str().unwrap(),
    ]);
    refused(&o, &["1e-300 s is not a positive multiple"]);
    let (_, err) = text(&o);
    assert!(err.len() < 300, "{err}");
    for args in [
        vec!["certify", "--scenario", "rigid-object", "--alpha", "-1e300"],
        vec!["validate", "--cert", "c.json", "--noise", "-1e300"],
        vec!["play", "--scenario", "rigid-object", "--speed", "1e300"],
    ] {
        let o = playsafe(&args);
        let (_, err) = text(&o);
        assert_eq!(code(&o), 2, "{err}");
        assert!(err.contains("1e300") && err.len() < 300, "{err}");
    }
    // A scenario file stating 5e301 steps is refused (item 5), in a few words.
    let good = std::fs::read_to_string(repo().join("datasets/point-mass/scenario.toml")).unwrap();
    let huge = good.replacen("t_max = 15.0", "t_max = 1e300", 1);
    assert_ne!(
        huge, good,
        "the point mass' t_max changed: update this test"
    );
    let file = write(dir.path(), "huge.toml", &huge);
    let o = limited(&["scenario", "show", &file]);
    refused(&o, &["t_max = 1e300", "5.000e301 steps", "at most 100000"]);
    assert!(text(&o).1.len() < 400, "{}", text(&o).1);
}

/// No control character but the line feed reaches the terminal.
#[track_caller]
fn clean(s: &str) {
    assert!(
        !s.chars()
            .any(|c| (c.is_control() && c != '\n') || ('\u{202a}'..='\u{202e}').contains(&c)),
        "raw control characters in: {s:?}"
    );
}

#[test]
fn names_from_files_are_escaped() {
    // A project of one's own: ./datasets/rigid-object/{scenario.toml, x/<the dataset>}.
    let dir = tempfile::tempdir().unwrap();
    let scenario_dir = dir.path().join("datasets/rigid-object");
    let data = scenario_dir.join("x");
    std::fs::create_dir_all(&data).unwrap();
    let good = std::fs::read_to_string(repo().join("datasets/rigid-object/scenario.toml")).unwrap();
    std::fs::write(scenario_dir.join("scenario.toml"), &good).unwrap();
    let csv = write(dir.path(), "in.csv", "duration,F1,F2\n0.2,0,0\n");
    // A file name, a source name and a scenario description with escape sequences, CR, LF and
    // a bidi override.
    let evil = "evil\u{1b}]0;pwned\u{7}\u{1b}[2J\rname\nline\u{202e}txt";
    let file = data.join("bad\u{1b}[31m\rname.mcap");
    let o = playsafe(&[
        "simulate",
        "--scenario",
        "rigid-object",
        "--input",
        &csv,
        "--out",
        file.to_str().unwrap(),
        "--name",
        evil,
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}\n{err}");
    clean(&out);
    let o = playsafe(&["dataset", "info", "--episodes", data.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    clean(&out);
    clean(&err);
    assert!(out.contains("bad\\x1b[31m\\rname.mcap"), "{out}");
    assert!(
        out.contains("evil\\x1b]0;pwned\\x07\\x1b[2J\\rname\\nline\\u{202e}txt"),
        "{out}"
    );
    // certify names the rejected episode (by its file) and why; compare its folder.
    let o = playsafe_in(
        dir.path(),
        &["certify", "--scenario", "rigid-object", "--out", "c.json"],
    );
    let (out, err) = text(&o);
    clean(&out);
    clean(&err);
    assert!(
        out.contains("not certified: ") && out.contains("\\x1b[31m"),
        "{out}\n{err}"
    );
    let o = playsafe_in(
        dir.path(),
        &["compare", "--scenario", "rigid-object", "datasets"],
    );
    let (out, err) = text(&o);
    clean(&out);
    clean(&err);
    // A scenario's description.
    let toml = good.replacen(
        "description = \"\"\"",
        "description = \"\"\"\\u001b[2J\\rdone\\u202e ",
        1,
    );
    assert_ne!(
        toml, good,
        "no `description = \"\"\"` in the rigid object's scenario"
    );
    let scenario = write(dir.path(), "s.toml", &toml);
    let o = playsafe(&["scenario", "show", &scenario]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    clean(&out);
    assert!(out.contains("\\x1b[2J\\rdone\\u{202e}"), "{out}");
}

#[test]
fn merge_refuses_a_stated_shard_count_without_allocating_it() {
    // A project of one's own with one dataset, certified as shard 0 of 2.
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("datasets/rigid-object/external");
    std::fs::create_dir_all(&data).unwrap();
    for f in ["scenario.toml", "external/steer-below.mcap"] {
        std::fs::copy(
            repo().join("datasets/rigid-object").join(f),
            dir.path().join("datasets/rigid-object").join(f),
        )
        .unwrap();
    }
    let o = playsafe_in(
        dir.path(),
        &[
            "certify",
            "--scenario",
            "rigid-object",
            "--shard",
            "0/2",
            "--out",
            "p0.json",
        ],
    );
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    let p0 = std::fs::read_to_string(dir.path().join("p0.json")).unwrap();
    let big = p0.replacen("\"count\":2", "\"count\":1000000000000000000", 1);
    assert_ne!(big, p0);
    std::fs::write(dir.path().join("big.json"), big).unwrap();
    let big = dir.path().join("big.json");
    let o = limited(&[
        "merge",
        "--scenario",
        "rigid-object",
        "--out",
        dir.path().join("m.json").to_str().unwrap(),
        big.to_str().unwrap(),
    ]);
    refused(
        &o,
        &[
            "missing shard(s) 1/1000000000000000000, 2/1000000000000000000",
            "(999999999999999999 in all) of 1000000000000000000",
        ],
    );
}
