//! `playsafe certify --blend` and `playsafe compare --blend` (DESIGN.md §2.3).

use playsafe_dataset::{read_file, Replace};
use playsafe_plants::Scenario;

use crate::common::{playsafe, playsafe_in, repo};

fn text(o: &std::process::Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn certify_blend_writes_its_blends_inside_the_root_and_the_checker_binds_them() {
    // A dataset root of its own (no ./datasets there: the built-in scenarios) holding two of
    // the shipped planned trajectories: the first two of the shipped certificate's cover.
    let dir = tempfile::tempdir().unwrap();
    let name = "point-mass-velocity";
    let cert: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join(format!("certificates/{name}.cert.json"))).unwrap(),
    )
    .unwrap();
    let ids: Vec<u64> = cert["trajectories"].as_array().unwrap()[..2]
        .iter()
        .map(|t| t["source"]["episode"].as_u64().unwrap())
        .collect();
    let planned = read_file(repo().join(format!("datasets/{name}/planner/{name}.mcap"))).unwrap();
    let two: Vec<_> = planned
        .episodes
        .into_iter()
        .filter(|e| ids.contains(&e.id()))
        .collect();
    let s = Scenario::resolve(name, &repo().join("datasets")).unwrap();
    std::fs::create_dir_all(dir.path().join("planner")).unwrap();
    playsafe_certify::record::write_dataset(
        &dir.path().join("planner/two.mcap"),
        &s,
        &two,
        Replace::Never,
    )
    .unwrap();
    let blend_into = |blends: &str, cert: &str, extra: &[&str]| {
        let mut args = vec![
            "certify",
            "--scenario",
            name,
            "planner",
            "--blend",
            "--blend-out",
            blends,
            "--out",
            cert,
        ];
        args.extend_from_slice(extra);
        playsafe_in(dir.path(), &args)
    };
    let certify = |extra: &[&str]| blend_into("external/blends.mcap", "c.json", extra);
    let o = certify(&[]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(
        out.contains("round 1:") && out.contains("--blend: "),
        "{out}"
    );
    assert!(out.contains("100.00%"), "{out}");
    let o = playsafe_in(
        dir.path(),
        &["dataset", "info", "--episodes", "external/blends.mcap"],
    );
    assert!(
        text(&o).0.contains("external (playsafe-blend)"),
        "{}",
        text(&o).0
    );
    // The certificate names the blends' dataset relative to the root, and the checker binds
    // the blends like any data.
    let o = playsafe_in(dir.path(), &["check", "--strict", "c.json"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", text(&o).0, text(&o).1);
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("c.json")).unwrap()).unwrap();
    assert!(c["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .any(|t| t["source"]["file"] == "external/blends.mcap"));

    // Again: the blends' dataset exists and is refused without --force, before any work;
    // with --force it is replaced.
    let o = certify(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).0);
    assert!(text(&o).1.contains("exists"), "{}", text(&o).1);
    let o = certify(&["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", text(&o).0, text(&o).1);
    // Outside the dataset root: refused, the certificate could not name it.
    let elsewhere = tempfile::tempdir().unwrap();
    let outside = elsewhere.path().join("b.mcap");
    let o = blend_into(outside.to_str().unwrap(), "c2.json", &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).1.contains("outside the dataset root"),
        "{}",
        text(&o).1
    );
    assert!(!outside.exists() && !dir.path().join("c2.json").exists());
}

#[test]
fn blend_refusals_say_why() {
    // An Init over a heading: its core start is not affine in the offset.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.json");
    let blends = dir.path().join("b.mcap");
    let o = playsafe(&[
        "certify",
        "--scenario",
        "car-heading",
        "--blend",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).0);
    assert!(text(&o).1.contains("over a heading"), "{}", text(&o).1);
    assert!(!out.exists());
    assert!(!repo().join("datasets/car-heading/external").exists());
    // --blend with --until-covered, --force alone, a budget over the limit.
    for (args, says) in [
        (vec!["--blend", "--until-covered"], "cannot be used with"),
        (vec!["--force"], "--force replaces the dataset"),
        (vec!["--blend", "--budget", "1001"], "--budget 1001"),
    ] {
        let mut all = vec![
            "certify",
            "--scenario",
            "point-mass-velocity",
            "--out",
            out.to_str().unwrap(),
            "--blend-out",
            blends.to_str().unwrap(),
        ];
        if !args.contains(&"--blend") {
            all.retain(|a| *a != "--blend-out" && *a != blends.to_str().unwrap());
        }
        all.extend(args);
        let o = playsafe(&all);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {}", text(&o).0);
        assert!(text(&o).1.contains(says), "{all:?}: {}", text(&o).1);
    }
    assert!(!out.exists() && !blends.exists());
}

#[test]
fn compare_blend_shows_the_plays_needed_with_blending() {
    let args = [
        "compare",
        "--scenario",
        "point-mass-velocity",
        "--blend",
        "datasets/point-mass-velocity/planner",
    ];
    let o = playsafe(&args);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}{err}");
    assert!(out.contains("w/ blends"), "{out}");
    let mut json = args.to_vec();
    json.push("--json");
    let o = playsafe(&json);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let src = &v["sources"][0];
    let (without, with) = (
        src["needed"].as_u64().unwrap(),
        src["blended"]["needed"].as_u64().unwrap(),
    );
    assert!(with < without, "{with} with blending, {without} without");
    // Without --blend nothing is measured.
    let o = playsafe(&[
        "compare",
        "--scenario",
        "point-mass-velocity",
        "--json",
        "datasets/point-mass-velocity/planner",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["sources"][0].get("blended").is_none());
}

#[test]
fn shares_say_who_covered_init_as_table_json_and_csv() {
    let cert = "certificates/rigid-object-wide.cert.json";
    let o = playsafe(&["shares", "--cert", cert]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}{err}");
    assert!(out.contains("planner") && out.contains("share"), "{out}");
    let o = playsafe(&["shares", "--cert", cert, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let total: f64 = v["sources"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["share"].as_f64().unwrap())
        .sum();
    assert!((total - 1.0).abs() < 1e-12, "{v}");
    let o = playsafe(&["shares", "--cert", cert, "--csv"]);
    let csv = text(&o).0;
    assert!(
        csv.starts_with("kind,name,trajectories,cells,share,of_init\n"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 3, "{csv}"); // the planner and the operator model
                                                 // A missing certificate: exit 2, named.
    let o = playsafe(&["shares", "--cert", "no/such.cert.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("no/such.cert.json"), "{}", text(&o).1);
}
