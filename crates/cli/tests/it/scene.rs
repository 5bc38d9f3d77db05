//! `playsafe export-scene` (issue 24): a certificate as a Foxglove scene. The file is listed by
//! playsafe's own bag reader (`dataset info --bag`); with `PLAYSAFE_PYTHON` set (CI: a venv with
//! `mcap`, `mcap-protobuf-support` and `mcap-ros2-support`) every message is decoded by those
//! readers (`tests/bags/read_scene.py`) and compared with the certificate: each nominal's path
//! is `C q*_k` stamped `k h`, each tube's disk at step k has the diameter `2 σ_y r_k` the
//! certificate states, and the sets and the verdict are there. Bad input gets exit 2 and
//! leaves an existing file alone.

use std::path::Path;
use std::process::Output;

use playsafe_flat::LinearCore;
use playsafe_plants::Scenario;
use serde_json::Value;

use crate::common::{playsafe, repo};

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn export(cert: &Path, out: &Path, force: bool) -> Output {
    let datasets = repo().join("datasets");
    let mut args = vec![
        "--datasets",
        datasets.to_str().unwrap(),
        "export-scene",
        "--cert",
        cert.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    if force {
        args.push("--force");
    }
    playsafe(&args)
}

fn certificate(name: &str) -> (std::path::PathBuf, Value) {
    let path = repo().join("certificates").join(name);
    let cert = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    (path, cert)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The number before `word` (singular or plural) in `s` ("259 frames" → 259).
fn count_before(s: &str, word: &str) -> usize {
    let stem = |w: &str| w.trim_end_matches(',').trim_end_matches('s').to_string();
    let words: Vec<&str> = s.split_whitespace().collect();
    let i = words.iter().position(|w| stem(w) == stem(word)).unwrap();
    words[i - 1].parse().unwrap()
}

#[test]
fn a_scene_is_listed_by_playsafes_own_bag_reader() {
    let dir = tempfile::tempdir().unwrap();
    let (path, cert) = certificate("point-mass.sampled.cert.json");
    let out = dir.path().join("scene.mcap");
    let o = export(&path, &out, false);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("checker: valid"), "{stdout}");
    let frames = count_before(&stdout, "frames");
    let trajectories = cert["trajectories"].as_array().unwrap();
    assert_eq!(count_before(&stdout, "tubes"), trajectories.len());

    let o = playsafe(&["dataset", "info", "--bag", out.to_str().unwrap()]);
    let (info, err) = text(&o);
    assert!(o.status.success(), "{info}{err}");
    let row = |topic: &str| {
        info.lines()
            .find(|l| l.split_whitespace().next() == Some(topic))
            .unwrap_or_else(|| panic!("{topic} not listed:\n{info}"))
            .to_string()
    };
    let scene = row("/playsafe/scene");
    assert!(scene.contains("foxglove.SceneUpdate (protobuf)"), "{scene}");
    // The statics, then one update per frame.
    assert!(
        scene
            .split_whitespace()
            .any(|w| w == (frames + 1).to_string()),
        "{scene}"
    );
    for t in trajectories {
        let r = row(&format!("/playsafe/nominal_{}", t["id"]));
        assert!(r.contains("nav_msgs/msg/Path (ros2msg)"), "{r}");
        assert!(r.contains("cdr"), "{r}");
    }
}

/// What `read_scene.py` found in the scene of certificate `name`, with the certificate.
fn read_back(python: &str, name: &str) -> (Value, Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let (path, cert) = certificate(name);
    let out = dir.path().join("scene.mcap");
    let o = export(&path, &out, false);
    assert!(o.status.success(), "{name}: {:?}", text(&o));
    let o = std::process::Command::new(python)
        .arg(repo().join("tests/bags/read_scene.py"))
        .arg(&out)
        .output()
        .expect("run read_scene.py");
    assert!(
        o.status.success(),
        "{name}: the Python readers refused the scene: {}",
        text(&o).1
    );
    let found = serde_json::from_slice(&o.stdout).unwrap();
    let sha = playsafe_certify::format::sha256_hex(&std::fs::read(&path).unwrap());
    (found, cert, sha)
}

/// `C q` for the plant of `scenario`.
fn output(c: &nalgebra::DMatrix<f64>, q: &[Value]) -> (f64, f64) {
    let y = |row: usize| (0..q.len()).map(|j| c[(row, j)] * f(&q[j])).sum::<f64>();
    (y(0), y(1))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

/// Checks the decoded scene `found` against `cert`; `radius(t, k)` is the tube radius (in
/// `‖·‖_P`) the certificate states for trajectory `t` at step `k`.
fn agrees(
    name: &str,
    found: &Value,
    cert: &Value,
    sha: &str,
    radius: &dyn Fn(&Value, usize) -> f64,
) {
    let s = Scenario::resolve(
        cert["scenario"]["name"].as_str().unwrap(),
        &repo().join("datasets"),
    )
    .unwrap();
    let c = LinearCore::for_plant(&s.plant).cy;
    let h = f(&cert["scenario"]["h"]);
    assert!(
        found["library"]
            .as_str()
            .unwrap()
            .starts_with("playsafe export-scene"),
        "{name}"
    );
    let meta = &found["metadata"]["playsafe"];
    assert_eq!(meta["certificate_sha256"], sha, "{name}");
    assert!(
        meta["checker"].as_str().unwrap().starts_with("valid"),
        "{name}: {meta}"
    );
    assert_eq!(
        found["schemas"]["/playsafe/scene"],
        serde_json::json!(["foxglove.SceneUpdate", "protobuf", "protobuf"]),
        "{name}"
    );

    let frames = found["scene"].as_array().unwrap();
    let statics: Vec<&str> = frames[0]["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    let unsafe_sets = cert["scenario"]["unsafe"].as_array().unwrap().len();
    for i in 0..unsafe_sets {
        assert!(
            statics.contains(&format!("unsafe/{i}").as_str()),
            "{name}: {statics:?}"
        );
    }
    for id in ["goal", "init", "verdict"] {
        assert!(
            statics.contains(&id),
            "{name}: {id} missing from {statics:?}"
        );
    }
    for e in frames[0]["entities"].as_array().unwrap() {
        assert_eq!(e["frame_id"], "playsafe", "{name}");
        for t in e["triangles"].as_array().unwrap() {
            assert_eq!(
                t["points"].as_array().unwrap().len() % 3,
                0,
                "{name}: {}",
                e["id"]
            );
        }
    }

    let trajectories = cert["trajectories"].as_array().unwrap();
    assert_eq!(
        found["paths"].as_object().unwrap().len(),
        trajectories.len(),
        "{name}"
    );
    let mut disks = 0;
    for t in trajectories {
        let id = &t["id"];
        assert!(
            statics.contains(&format!("tube/{id}/band").as_str()),
            "{name}: no band of {id}"
        );
        let topic = format!("/playsafe/nominal_{id}");
        assert_eq!(
            found["schemas"][&topic],
            serde_json::json!(["nav_msgs/msg/Path", "ros2msg", "cdr"]),
            "{name}"
        );
        let poses = found["paths"][&topic]["poses"].as_array().unwrap();
        let q = t["q"].as_array().unwrap();
        let kg = t["goal_step"].as_u64().unwrap() as usize;
        assert_eq!(poses.len(), kg + 1, "{name}: {topic}");
        for (k, p) in poses.iter().enumerate() {
            let (x, y) = output(&c, q[k].as_array().unwrap());
            let at = p["position"].as_array().unwrap();
            assert!(
                close(f(&at[0]), x, 1e-12) && close(f(&at[1]), y, 1e-12),
                "{name}: {topic} pose {k}: {at:?} vs ({x}, {y})"
            );
            assert!(
                (f(&p["stamp"]) - k as f64 * h).abs() < 1e-8,
                "{name}: {topic} stamp {k}"
            );
            let o = p["orientation"].as_array().unwrap();
            let norm: f64 = o.iter().map(|v| f(v) * f(v)).sum();
            assert!(
                close(norm, 1.0, 1e-12),
                "{name}: {topic} pose {k} orientation {o:?}"
            );
        }
        // The tube's disk at each frame: centred on C q_k, diameter 2 σ_y r_k.
        let sigma_y = f(&t["sigma_y"]);
        for frame in &frames[1..] {
            for e in frame["entities"].as_array().unwrap() {
                if e["id"] != format!("tube/{id}/now").as_str() {
                    continue;
                }
                let k: usize = e["metadata"]["step"].as_str().unwrap().parse().unwrap();
                let disk = &e["cylinders"][0];
                let (x, y) = output(&c, q[k].as_array().unwrap());
                assert!(
                    close(f(&disk["center"][0]), x, 1e-12)
                        && close(f(&disk["center"][1]), y, 1e-12),
                    "{name}: {e}"
                );
                let want = 2.0 * sigma_y * radius(t, k);
                for d in 0..2 {
                    assert!(
                        close(f(&disk["size"][d]), want, 1e-12),
                        "{name}: tube {id} step {k}: {} vs {want}",
                        disk["size"][d]
                    );
                }
                assert!(close(f(&e["time"]), k as f64 * h, 1e-9), "{name}: {e}");
                disks += 1;
            }
        }
    }
    assert!(disks > 0, "{name}: no tube disk found");
}

#[test]
fn the_python_readers_decode_the_scene_and_it_says_what_the_certificate_says() {
    let Ok(python) = std::env::var("PLAYSAFE_PYTHON") else {
        eprintln!("SKIPPED: PLAYSAFE_PYTHON is not set (a python with mcap-protobuf-support and mcap-ros2-support)");
        return;
    };
    // Continuous time: r_k = r_0 e^{−α k h} (DESIGN.md §2).
    let (found, cert, sha) = read_back(&python, "point-mass.cert.json");
    let h = f(&cert["scenario"]["h"]);
    let continuous = |t: &Value, k: usize| f(&t["r0"]) * (-f(&t["alpha"]) * k as f64 * h).exp();
    agrees("point-mass", &found, &cert, &sha, &continuous);

    // Sampled (DESIGN.md §4.2): the recursion the certificate states, from r_0.
    let name = "rigid-object.sampled.cert.json";
    let (found, json, sha) = read_back(&python, name);
    let path = repo().join("certificates").join(name);
    let typed = playsafe_certify::read_certificate(&path).unwrap();
    let s = Scenario::resolve(&typed.scenario.name, &repo().join("datasets")).unwrap();
    let radii: Vec<Vec<f64>> = typed
        .trajectories
        .iter()
        .map(|t| {
            playsafe_certify::radii::tube_radii(&typed, t, &s)
                .unwrap()
                .at_sample
        })
        .collect();
    let sampled = |t: &Value, k: usize| {
        let i = typed
            .trajectories
            .iter()
            .position(|c| Some(c.id as u64) == t["id"].as_u64())
            .unwrap();
        assert_eq!(radii[i][0], f(&t["r0"]));
        radii[i][k]
    };
    agrees("rigid-object.sampled", &found, &json, &sha, &sampled);
}

#[test]
fn bad_input_is_refused_and_an_existing_file_is_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (cert, _) = certificate("point-mass.cert.json");
    let out = dir.path().join("scene.mcap");
    std::fs::write(&out, b"keep me").unwrap();
    let o = export(&cert, &out, false);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(text(&o).1.contains("--force"), "{}", text(&o).1);
    assert_eq!(std::fs::read(&out).unwrap(), b"keep me");

    // Not a certificate: exit 2 naming the file, and nothing written.
    let bad = dir.path().join("bad.cert.json");
    std::fs::write(&bad, b"{\"format\": ").unwrap();
    let fresh = dir.path().join("fresh.mcap");
    let o = export(&bad, &fresh, false);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(text(&o).1.contains("bad.cert.json"), "{}", text(&o).1);
    assert!(!fresh.exists());

    // A certificate whose scenario does not exist.
    let mut json: Value = serde_json::from_str(&std::fs::read_to_string(&cert).unwrap()).unwrap();
    json["scenario"]["name"] = "no-such-world".into();
    std::fs::write(&bad, json.to_string()).unwrap();
    let o = export(&bad, &fresh, false);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(text(&o).1.contains("no-such-world"), "{}", text(&o).1);
    assert!(!fresh.exists());

    // With --force the file is replaced by a scene.
    let o = export(&cert, &out, true);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(&std::fs::read(&out).unwrap()[..8], b"\x89MCAP0\r\n");
}
