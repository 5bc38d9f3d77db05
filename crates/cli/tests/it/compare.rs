//! `playsafe compare` (issue 9): per-source coverage of Init, as a table and as JSON.

use std::path::{Path, PathBuf};

use playsafe_dataset::{read_file, Episode, Outcome, Replace, SourceKind};
use playsafe_plants::Scenario;

use crate::common::{playsafe, playsafe_in, repo};

#[test]
fn sources_are_compared_as_table_and_json() {
    let args = [
        "compare",
        "--scenario",
        "rigid-object",
        "datasets/rigid-object/planner",
        "datasets/rigid-object/external/steer-below.mcap",
    ];
    let o = playsafe(&args);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.contains("planner (playsafe-planner/astar-scp)"),
        "{out}"
    );
    assert!(out.contains("external (steer.py)"), "{out}");

    let mut json_args = args.to_vec();
    json_args.push("--json");
    let o = playsafe(&json_args);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let sources = v["sources"].as_array().unwrap();
    assert_eq!(sources.len(), 2);
    let planner = &sources[0];
    assert_eq!(planner["episodes"], 9);
    assert_eq!(planner["valid"], 9);
    // One planner tube covers the paper's Init; the coverage curve ends at 1.
    assert_eq!(planner["needed"], 1);
    assert_eq!(planner["curve"].as_array().unwrap().last().unwrap(), 1.0);
    let radii: Vec<f64> = serde_json::from_value(planner["radii"].clone()).unwrap();
    assert!(radii.windows(2).all(|w| w[0] <= w[1]) && radii[0] > 0.1);
    // The single external recording does not cover Init alone.
    let ext = &sources[1];
    assert!(ext["needed"].is_null());
    let f = ext["curve"][0].as_f64().unwrap();
    assert!(0.0 < f && f < 1.0, "{f}");
}

#[test]
fn bad_sources_are_clear_errors() {
    let o = playsafe(&["compare", "--scenario", "rigid-object", "datasets/nope"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("datasets/nope"));
    let o = playsafe(&[
        "compare",
        "--scenario",
        "rigid-object",
        "datasets/point-mass/planner",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("point-mass"));
}

#[test]
fn the_report_command_writes_a_self_contained_page() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let o = playsafe(&[
        "report",
        "--cert",
        "certificates/rigid-object.cert.json",
        "--sources",
        "datasets/rigid-object/planner",
        "datasets/rigid-object/operator-model",
        "--validate",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(html.matches("<svg").count(), 4, "four figures inline");
    assert!(html.contains("operator-model (operator-model-0)"));
    assert!(html.contains("valid"));
    for f in ["scene.svg", "coverage.svg", "radius.svg", "curves.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    let o = playsafe(&[
        "report",
        "--cert",
        "nope.json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// A 0-step aborted `human` episode like those the game used to record on every connect,
/// hello, start and disconnect (issue 19): the sample `k = 0` of `like` only.
fn empty_episode(like: &Episode, id: u64) -> Episode {
    let mut e = like.clone();
    e.samples.truncate(1);
    e.samples[0].u = None;
    e.samples[0].omega = None;
    e.start.episode = id;
    e.start.source = SourceKind::Human;
    e.start.source_name = "visitor".into();
    e.end.episode = id;
    e.end.steps = 0;
    e.end.outcome = Outcome::Aborted;
    e
}

/// A project folder whose `datasets/point-mass/planner/p.mcap` holds `episodes`.
fn project(episodes: &[Episode]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = dir.path().join("datasets/point-mass");
    std::fs::create_dir_all(&scenarios).unwrap();
    std::fs::copy(
        repo().join("datasets/point-mass/scenario.toml"),
        scenarios.join("scenario.toml"),
    )
    .unwrap();
    let s = Scenario::resolve("point-mass", &repo().join("datasets")).unwrap();
    let file = scenarios.join("planner/p.mcap");
    playsafe_certify::record::write_dataset(&file, &s, episodes, Replace::Never).unwrap();
    dir
}

fn run(dir: &Path, args: &[&str]) -> String {
    let o = playsafe_in(dir, args);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{args:?}: {out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// The certificate without the datasets' SHA-256s (the files differ by their empty episodes).
fn without_hashes(cert: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cert).unwrap()).unwrap();
    for t in v["trajectories"].as_array_mut().unwrap() {
        t["source"]["sha256"] = serde_json::Value::Null;
    }
    v
}

#[test]
fn compare_and_certify_count_empty_episodes_apart() {
    let planner = read_file(repo().join("datasets/point-mass/planner/point-mass.mcap"))
        .unwrap()
        .episodes;
    let n = planner.len();
    // Empty episodes before, between and after the planner's: 2 per planner episode, 1 more.
    let mut mixed = Vec::new();
    for (i, p) in planner.iter().enumerate() {
        mixed.push(empty_episode(p, 1000 + 2 * i as u64));
        mixed.push(p.clone());
        mixed.push(empty_episode(p, 1001 + 2 * i as u64));
    }
    mixed.push(empty_episode(&planner[0], 999));
    let empty = 2 * n + 1;
    let (clean_dir, mixed_dir) = (project(&planner), project(&mixed));
    let source = "datasets/point-mass/planner";

    // compare: the table has an `empty` column and a line saying how many; the JSON the
    // `empty` field; episodes and the valid fraction are over the planner's episodes only.
    let table = run(
        mixed_dir.path(),
        &["compare", "--scenario", "point-mass", source],
    );
    let header = table.lines().nth(1).unwrap();
    let cols: Vec<&str> = header.split_whitespace().collect();
    assert_eq!(
        cols[..4],
        ["source", "episodes", "empty", "valid"],
        "{table}"
    );
    let row = table
        .lines()
        .find(|l| l.starts_with("planner ("))
        .unwrap_or_else(|| panic!("{table}"));
    let nums: Vec<&str> = row.split(')').nth(1).unwrap().split_whitespace().collect();
    assert_eq!(
        nums[..3],
        [n.to_string().as_str(), &empty.to_string(), "100%"],
        "{table}"
    );
    assert!(
        table.contains(&format!("{empty} empty episode(s) (no step) skipped")),
        "{table}"
    );
    let clean_table = run(
        clean_dir.path(),
        &["compare", "--scenario", "point-mass", source],
    );
    assert!(!clean_table.contains("skipped"), "{clean_table}");

    let json = |dir: &Path| -> serde_json::Value {
        let out = run(
            dir,
            &["compare", "--scenario", "point-mass", source, "--json"],
        );
        serde_json::from_str(&out).unwrap()
    };
    let (clean, with_empty) = (json(clean_dir.path()), json(mixed_dir.path()));
    let (a, b) = (&clean["sources"][0], &with_empty["sources"][0]);
    assert_eq!((&a["episodes"], &a["empty"]), (&n.into(), &0.into()));
    assert_eq!((&b["episodes"], &b["empty"]), (&n.into(), &empty.into()));
    for key in [
        "label",
        "valid",
        "rejections",
        "radii",
        "alphas",
        "curve",
        "needed",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }

    // certify: the summary says how many episodes were empty, `offered` and the throughput
    // line count the others; the certificate is the one without the empty episodes.
    let args = ["certify", "--scenario", "point-mass", "--out", "c.json"];
    let out = run(mixed_dir.path(), &args);
    let row = out
        .lines()
        .find(|l| l.starts_with("point-mass"))
        .unwrap_or_else(|| panic!("{out}"));
    let cols: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(
        (cols[1], cols[2]),
        (n.to_string().as_str(), n.to_string().as_str()),
        "{out}"
    );
    let note = format!(
        "  {} episodes read ({empty} empty, no step: not counted; {n} offered)",
        n + empty
    );
    assert!(out.lines().any(|l| l == note), "{out}");
    assert!(!out.contains("not certified"), "{out}");
    assert!(
        out.contains(&format!("\n{} episodes in ", n + empty)),
        "{out}"
    );
    let clean_out = run(clean_dir.path(), &args);
    assert!(!clean_out.contains("episodes read"), "{clean_out}");
    let certs: Vec<PathBuf> = [&clean_dir, &mixed_dir]
        .iter()
        .map(|d| d.path().join("c.json"))
        .collect();
    assert_eq!(without_hashes(&certs[0]), without_hashes(&certs[1]));
    // The checker binds the certificate to the file with the empty episodes.
    let checked = run(mixed_dir.path(), &["check", "--strict", "c.json"]);
    assert!(checked.contains("c.json: valid"), "{checked}");

    // Sharded: each shard counts its own empty episodes, and the merge adds them up.
    let mut parts = Vec::new();
    for i in 0..2 {
        let part = format!("s{i}.json");
        let shard = format!("{i}/2");
        let out = run(
            mixed_dir.path(),
            &[
                "certify",
                "--scenario",
                "point-mass",
                "--shard",
                &shard,
                "--out",
                &part,
            ],
        );
        assert!(out.contains("empty, no step: not counted)"), "{out}");
        parts.push(part);
    }
    let mut merge = vec!["merge", "--scenario", "point-mass", "--out", "m.json"];
    merge.extend(parts.iter().map(String::as_str));
    let out = run(mixed_dir.path(), &merge);
    assert!(
        out.contains(&format!(
            "{n} episodes offered, {n} valid ({empty} empty, no step: not counted)"
        )),
        "{out}"
    );
    assert!(out.lines().any(|l| l == note), "{out}");
    assert_eq!(
        std::fs::read_to_string(mixed_dir.path().join("m.json")).unwrap(),
        std::fs::read_to_string(&certs[1]).unwrap()
    );
}
