//! `playsafe compare` (issue 9): per-source coverage of Init, as a table and as JSON.

use crate::common::playsafe;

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
