//! DESIGN.md §4.1: derived fields and the scenario binding. Every mutation is rejected with
//! its reason; benign rewrites (key order, whitespace, float spelling) stay valid.
use playsafe_check::{check_str, CheckOptions, ScenarioBound, ScenarioSource, Verdict};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const CERTS: [&str; 8] = [
    "car-sbend",
    "car-wide",
    "corridors",
    "rigid-object",
    "point-mass",
    "rigid-object-wide",
    "rigid-object-maze",
    "quadrotor-2d",
];

fn load(name: &str) -> Value {
    let p = root().join(format!("certificates/{name}.cert.json"));
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn bound() -> CheckOptions {
    CheckOptions {
        data_root: None,
        scenario: ScenarioSource::Folder(root().join("datasets")),
    }
}

fn check(c: &Value) -> Verdict {
    check_str(&c.to_string(), &bound())
}

fn expect_invalid(c: &Value, words: &[&str], what: &str) {
    match check(c) {
        Verdict::Invalid(e) if words.iter().all(|w| e.contains(w)) => {}
        v => panic!("{what}: expected invalid with {words:?}, got {v:?}"),
    }
}

#[test]
fn shipped_certificates_are_bound_to_their_scenario_files() {
    for name in CERTS {
        match check(&load(name)) {
            Verdict::Valid(b) => match b.scenario {
                ScenarioBound::File { path, sha256 } => {
                    assert!(path.ends_with(format!("{name}/scenario.toml")), "{path:?}");
                    assert_eq!(sha256.len(), 64);
                }
                s => panic!("{name}: {s:?}"),
            },
            v => panic!("{name}: {v:?}"),
        }
    }
}

#[test]
fn a_scenario_file_that_is_not_found_leaves_the_verdict_unbound() {
    let mut c = load("rigid-object");
    c["scenario"]["name"] = json!("no-such-scenario");
    let v = check(&c);
    let Verdict::Valid(b) = &v else {
        panic!("{v:?}")
    };
    assert!(!b.complete());
    let shown = v.to_string();
    assert!(shown.starts_with("valid, with caveats"), "{shown}");
    assert!(
        shown.contains("NOT BOUND") && shown.contains("sha256 "),
        "{shown}"
    );
    // The hash is that of the embedded scenario, whatever its spelling.
    let mut d = load("rigid-object");
    d["scenario"]["name"] = json!("no-such-scenario");
    let pretty = serde_json::to_string_pretty(&d).unwrap();
    let Verdict::Valid(b2) = check_str(&pretty, &bound()) else {
        panic!()
    };
    assert_eq!(b.scenario, b2.scenario);
    // Not a scenario name at all.
    let mut e = load("rigid-object");
    e["scenario"]["name"] = json!("../rigid-object");
    expect_invalid(&e, &["not a scenario name"], "path as name");
    // An explicit --scenario FILE must exist.
    let opts = CheckOptions {
        data_root: None,
        scenario: ScenarioSource::File(root().join("datasets/nope/scenario.toml")),
    };
    assert!(matches!(
        check_str(&load("rigid-object").to_string(), &opts),
        Verdict::Unreadable(_)
    ));
}

#[test]
fn scenario_mutations_are_rejected_with_the_key() {
    let base = load("rigid-object");
    type Mutation = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Mutation, &[&str])> = vec![
        (
            "another scenario's name",
            Box::new(|c| c["scenario"]["name"] = json!("rigid-object-wide")),
            &["scenario.init.domain"],
        ),
        (
            "point-mass's name",
            Box::new(|c| c["scenario"]["name"] = json!("point-mass")),
            &["scenario.plant"],
        ),
        (
            "no unsafe sets",
            Box::new(|c| c["scenario"]["unsafe"] = json!([])),
            &["scenario.unsafe", "0 entries", "1"],
        ),
        (
            "unsafe grown within the margin",
            Box::new(|c| c["scenario"]["unsafe"][0]["radius"] = json!(0.3000001)),
            &["scenario.unsafe[0].radius", "0.3000001"],
        ),
        (
            "unsafe moved",
            Box::new(|c| c["scenario"]["unsafe"][0]["center"][1] = json!(1.01)),
            &["scenario.unsafe[0].center[1]"],
        ),
        (
            "smaller goal",
            Box::new(|c| c["scenario"]["goal"]["radius"] = json!(0.09)),
            &["scenario.goal.radius"],
        ),
        (
            "inertia",
            Box::new(|c| c["scenario"]["plant"]["inertia"] = json!(0.6)),
            &["scenario.plant.inertia"],
        ),
        (
            "a",
            Box::new(|c| c["scenario"]["plant"]["a"] = json!(0.3)),
            &["scenario.plant.a"],
        ),
        (
            "bias",
            Box::new(|c| c["scenario"]["plant"]["bias"] = json!(0.9)),
            &["scenario.plant.bias"],
        ),
        (
            "rigid object relabelled point mass",
            Box::new(|c| {
                let p = c["scenario"]["plant"].as_object_mut().unwrap();
                p.retain(|k, _| !matches!(k.as_str(), "a" | "b" | "inertia"));
                p.insert("kind".into(), json!("point-mass"));
                c["scenario"]["init"]["base_state"] = json!([0.0, 0.0, 0.0, 1.0]);
            }),
            &["scenario.plant"],
        ),
        (
            "h",
            Box::new(|c| c["scenario"]["h"] = json!(0.0200001)),
            &["scenario.h"],
        ),
        (
            "t_max",
            Box::new(|c| c["scenario"]["t_max"] = json!(16.0)),
            &["scenario.t_max"],
        ),
        (
            "input bound",
            Box::new(|c| c["scenario"]["input"]["max"] = json!(2.5)),
            &["scenario.input.max"],
        ),
        (
            "init box",
            Box::new(|c| c["scenario"]["init"]["domain"]["upper"][0] = json!(0.05)),
            &["scenario.init.domain.upper[0]"],
        ),
        (
            "init base state",
            Box::new(|c| c["scenario"]["init"]["base_state"][3] = json!(1.1)),
            &["scenario.init.base_state[3]"],
        ),
    ];
    for (what, m, words) in cases {
        let mut c = base.clone();
        m(&mut c);
        // Without a scenario file the same certificate may be valid about what it embeds (or
        // fail its math): the binding is what rejects it.
        expect_invalid(&c, words, what);
    }
    // The maze: a wall moved, a box re-ordered.
    let maze = load("rigid-object-maze");
    let mut c = maze.clone();
    c["scenario"]["unsafe"][4]["vertices"][2][0] = json!(0.76);
    expect_invalid(&c, &["scenario.unsafe[4].vertices[2][0]"], "maze wall");
    let mut c = maze.clone();
    c["scenario"]["unsafe"].as_array_mut().unwrap().swap(0, 1);
    expect_invalid(&c, &["scenario.unsafe[0]"], "maze walls swapped");
    let mut c = load("quadrotor-2d");
    c["scenario"]["plant"]["wind"][0] = json!(2.5);
    expect_invalid(&c, &["scenario.plant.wind[0]"], "quadrotor wind");
    let mut c = load("quadrotor-2d");
    c["scenario"]["init"]["extension"][0] = json!(9.8);
    // (The math may reject it first: either way it is invalid.)
    assert!(
        matches!(check(&c), Verdict::Invalid(_)),
        "quadrotor extension"
    );
}

/// Rewrites that do not change what the certificate says.
#[test]
fn benign_rewrites_stay_valid() {
    for name in ["rigid-object", "quadrotor-2d"] {
        let c = load(name);
        let compact = c.to_string();
        let pretty = serde_json::to_string_pretty(&c).unwrap();
        // Keys in reverse order, at every level.
        fn reorder(v: &Value, out: &mut String) {
            match v {
                Value::Object(m) => {
                    out.push('{');
                    for (i, (k, x)) in m.iter().rev().enumerate() {
                        if i > 0 {
                            out.push_str(" ,\n ");
                        }
                        out.push_str(&json!(k).to_string());
                        out.push_str(" : ");
                        reorder(x, out);
                    }
                    out.push('}');
                }
                Value::Array(a) => {
                    out.push('[');
                    for (i, x) in a.iter().enumerate() {
                        if i > 0 {
                            out.push(',');
                        }
                        reorder(x, out);
                    }
                    out.push(']');
                }
                // Other spellings of the same binary64: 1.0 → 1, 0.25 → 2.5e-1.
                Value::Number(n) => match n.as_f64() {
                    Some(x) if x == x.trunc() && x.abs() < 1e6 => {
                        out.push_str(&format!("{}", x as i64))
                    }
                    Some(x) => out.push_str(&format!("{x:e}")),
                    None => out.push_str(&n.to_string()),
                },
                other => out.push_str(&other.to_string()),
            }
        }
        let mut odd = String::new();
        reorder(&c, &mut odd);
        for (what, text) in [("compact", compact), ("pretty", pretty), ("reordered", odd)] {
            let v = check_str(&text, &bound());
            assert!(
                matches!(&v, Verdict::Valid(b) if matches!(b.scenario, ScenarioBound::File { .. })),
                "{name} {what}: {v:?}"
            );
        }
    }
}

#[test]
fn ellipse_mutations_are_rejected() {
    let base = load("rigid-object");
    let m = |c: &Value, i: usize, j: usize| {
        c["trajectories"][0]["ellipse"]["m"][i][j].as_f64().unwrap()
    };
    let scaled = |f: f64| {
        let mut c = base.clone();
        for i in 0..2 {
            for j in 0..2 {
                c["trajectories"][0]["ellipse"]["m"][i][j] = json!(m(&base, i, j) * f);
            }
        }
        c
    };
    expect_invalid(&scaled(0.5), &["ellipse.m", "not inside"], "m × 0.5");
    expect_invalid(&scaled(0.9), &["ellipse.m", "not inside"], "m × 0.9");
    expect_invalid(&scaled(1.1), &["ellipse.m", "smaller"], "m × 1.1");
    // The synthesis inflates m by a relative 1e-12 over the f64 quotient; 2e-12 less is out.
    expect_invalid(
        &scaled(1.0 - 2e-12),
        &["ellipse.m", "not inside"],
        "m × (1 − 2e-12)",
    );
    let mut c = base.clone();
    let (a, d) = (m(&base, 0, 0), m(&base, 1, 1));
    c["trajectories"][0]["ellipse"]["m"] = json!([[a, 0.5 * a], [0.5 * a, d]]);
    expect_invalid(&c, &["ellipse.m"], "rotated m");
    c["trajectories"][0]["ellipse"]["m"] = json!([[a, 0.0], [0.0, -d]]);
    expect_invalid(&c, &["ellipse.m"], "indefinite m");
    c["trajectories"][0]["ellipse"]["m"] = json!([[a, 1e-3], [0.0, d]]);
    expect_invalid(&c, &["ellipse.m"], "asymmetric m");
    c["trajectories"][0]["ellipse"]["m"] = json!([[a, 0.0]]);
    expect_invalid(&c, &["ellipse.m must be 2×2"], "1×2 m");
    // P := 2P keeps the tube's LMIs but shrinks the proved ellipse by √2.
    let mut c = base.clone();
    for row in c["trajectories"][0]["P"].as_array_mut().unwrap() {
        for x in row.as_array_mut().unwrap() {
            *x = json!(x.as_f64().unwrap() * 2.0);
        }
    }
    expect_invalid(&c, &["ellipse.m", "not inside"], "P := 2P");
    // The centre.
    let mut c = base.clone();
    c["trajectories"][0]["ellipse"]["center"][0] = json!(0.01);
    expect_invalid(&c, &["ellipse center"], "centre moved");
}

#[test]
fn other_derived_fields_are_checked() {
    let mut c = load("point-mass");
    c["coverage"]["covered_fraction"] = json!(0.5);
    expect_invalid(&c, &["covered_fraction"], "covered fraction");
    let mut c = load("point-mass");
    c["candidates_considered"] = json!(0);
    expect_invalid(&c, &["candidates_considered"], "candidates");
}
