//! End-to-end tests of the `playsafe` binary: exit codes, error messages that name the file and
//! key, and the shipped data.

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

const SCENARIOS: [&str; 5] = [
    "point-mass",
    "rigid-object",
    "rigid-object-wide",
    "rigid-object-maze",
    "quadrotor-2d",
];

/// The shipped example recordings and the arguments that made them (see the Makefile).
const SHIPPED: [(&str, &str); 3] = [
    ("rigid-object", "core"),
    ("point-mass", "plant"),
    ("quadrotor-2d", "core"),
];

#[test]
fn every_scenario_shows() {
    for s in SCENARIOS {
        let o = playsafe(&["scenario", "show", s]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 0, "{s}: {err}");
        assert!(out.contains(&format!("scenario     {s}")), "{out}");
        assert!(out.contains("linear core"), "{out}");
    }
    let o = playsafe(&["scenario", "list"]);
    let (out, _) = text(&o);
    for s in SCENARIOS {
        assert!(out.contains(s));
    }
}

#[test]
fn a_bad_scenario_file_exits_2_naming_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(repo().join("datasets/rigid-object/scenario.toml")).unwrap();
    let file = dir.path().join("broken.toml");
    std::fs::write(&file, good.replace("radius = 0.3", "radius = -0.3")).unwrap();
    let o = playsafe(&["scenario", "show", file.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 2);
    assert!(
        err.contains("broken.toml") && err.contains("unsafe[0].radius") && err.contains("-0.3"),
        "{err}"
    );
    let o = playsafe(&["scenario", "show", "no-such"]);
    assert_eq!(code(&o), 2);
}

#[test]
fn shipped_datasets_read_back() {
    let o = playsafe(&["dataset", "info", "--episodes", "datasets"]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    for (s, _) in SHIPPED {
        assert!(
            out.contains(&format!("datasets/{s}/external/steer-below.mcap")),
            "{out}"
        );
    }
    assert_eq!(out.matches("1 external (steer.py)").count(), 3, "{out}");
    assert_eq!(out.matches("outcomes   1 goal").count(), 3, "{out}");
}

#[test]
fn shipped_datasets_are_reproduced_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    for (s, kind) in SHIPPED {
        let out = dir.path().join(format!("{s}.mcap"));
        let input = format!("datasets/{s}/external/inputs/steer-below.csv");
        let o = playsafe(&[
            "simulate",
            "--scenario",
            s,
            "--input-kind",
            kind,
            "--name",
            "steer.py",
            "--input",
            &input,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{}", text(&o).1);
        let fresh = std::fs::read(&out).unwrap();
        let shipped =
            std::fs::read(repo().join(format!("datasets/{s}/external/steer-below.mcap"))).unwrap();
        assert!(
            fresh == shipped,
            "{s}: the shipped dataset differs from a fresh `make datasets`; regenerate it"
        );
    }
}

#[test]
fn simulate_round_trips_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("push.csv");
    std::fs::write(
        &csv,
        "# a comment\nduration,w1,w2\n1.0,0.5,-1.5\n0.5,0.0,-1.0\n",
    )
    .unwrap();
    let out = dir.path().join("sub/push.mcap");
    let args = [
        "simulate",
        "--scenario",
        "rigid-object",
        "--input-kind",
        "core",
        "--from=0.05,-0.05",
        "--input",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = playsafe(&args);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    // 1.5 s of inputs at h = 0.02: 75 steps, then the inputs run out.
    assert!(stdout.contains("aborted after 75 steps"), "{stdout}");
    let o = playsafe(&["dataset", "info", "--episodes", out.to_str().unwrap()]);
    let (info, _) = text(&o);
    assert_eq!(code(&o), 0);
    assert!(
        info.contains("1 external (playsafe simulate)") && info.contains("[0.05, -0.05]"),
        "{info}"
    );
    let before = std::fs::read(&out).unwrap();
    let o = playsafe(&args);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("exists"), "{}", text(&o).1);
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the existing file is untouched"
    );
}

#[test]
fn simulate_rejects_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mcap");
    let out = out.to_str().unwrap();
    let write = |name: &str, body: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, body).unwrap();
        p.to_str().unwrap().to_string()
    };
    let cases: Vec<(Vec<String>, &[&str])> = vec![
        (
            vec![write("nan.csv", "w1,w2\n1,2\n1,abc\n")],
            &["nan.csv", "line 3", "`abc` is not a number"],
        ),
        (
            vec![write("inf.csv", "w1,w2\n1,inf\n")],
            &["inf.csv", "line 2", "not finite"],
        ),
        (
            vec![write("cols.csv", "w1,w2,w3\n1,2,3\n")],
            &["cols.csv", "3 columns"],
        ),
        (
            vec![write("ragged.csv", "w1,w2\n1,2\n1\n")],
            &["ragged.csv", "line 3"],
        ),
        (
            vec![write("dur.csv", "duration,w1,w2\n0.013,1,2\n")],
            &["dur.csv", "multiple of the step"],
        ),
        (
            vec![write("empty.csv", "w1,w2\n")],
            &["empty.csv", "no input rows"],
        ),
        (
            vec!["/nonexistent/in.csv".to_string()],
            &["/nonexistent/in.csv"],
        ),
    ];
    for (inputs, needles) in cases {
        let mut args = vec!["simulate", "--scenario", "rigid-object", "--out", out];
        for i in &inputs {
            args.extend(["--input", i.as_str()]);
        }
        let o = playsafe(&args);
        let (_, err) = text(&o);
        assert_eq!(code(&o), 2, "{err}");
        for n in needles {
            assert!(err.contains(n), "`{err}` should mention `{n}`");
        }
        assert!(!Path::new(out).exists(), "nothing written for bad input");
    }
    let good = write("good.csv", "w1,w2\n0,0\n");
    let o = playsafe(&[
        "simulate",
        "--scenario",
        "rigid-object",
        "--input",
        &good,
        "--out",
        out,
        "--source",
        "human",
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("not human data"), "{}", text(&o).1);
    let o = playsafe(&[
        "simulate",
        "--scenario",
        "rigid-object",
        "--input",
        &good,
        "--out",
        out,
        "--from=0.5,0",
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("outside Init"), "{}", text(&o).1);
    let o = playsafe(&[
        "simulate",
        "--scenario",
        "quadrotor-2d",
        "--input",
        &good,
        "--out",
        out,
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("--input-kind core"), "{}", text(&o).1);
    assert!(!Path::new(out).exists());
}

#[test]
fn a_run_into_the_quadrotor_singularity_is_reported_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    // Without wind, a constant negative vertical snap drives the required thrust through zero
    // (free fall) within a second, with θ ≡ 0.
    let quad = std::fs::read_to_string(repo().join("datasets/quadrotor-2d/scenario.toml")).unwrap();
    let calm = quad
        .replace("wind = [2.0, 0.0]", "wind = [0.0, 0.0]")
        .replace("theta = 0.020384535910188902", "theta = 0.0")
        .replace(
            "extension = [9.812038524180386, 0.0]",
            "extension = [9.81, 0.0]",
        );
    assert_ne!(calm, quad);
    let scenario = dir.path().join("calm.toml");
    std::fs::write(&scenario, calm).unwrap();
    let csv = dir.path().join("drop.csv");
    std::fs::write(&csv, "duration,s1,s2\n3.0,0,-40\n").unwrap();
    let out = dir.path().join("drop.mcap");
    let o = playsafe(&[
        "simulate",
        "--scenario",
        scenario.to_str().unwrap(),
        "--input-kind",
        "core",
        "--input",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 1, "{stdout}{err}");
    assert!(err.contains("singular as u1 → 0"), "{err}");
    assert!(stdout.contains("aborted"), "{stdout}");
    let o = playsafe(&["dataset", "info", out.to_str().unwrap()]);
    assert_eq!(
        code(&o),
        0,
        "the steps before the singularity are recorded: {}",
        text(&o).1
    );
}

#[test]
fn dataset_info_rejects_damaged_files_and_recovers_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"this is not an MCAP file").unwrap();
    let o = playsafe(&["dataset", "info", junk.to_str().unwrap()]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("junk.mcap"), "{}", text(&o).1);

    let shipped =
        std::fs::read(repo().join("datasets/rigid-object/external/steer-below.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &shipped[..shipped.len() - 40]).unwrap();
    let o = playsafe(&["dataset", "info", cut.to_str().unwrap()]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("cut.mcap"), "{}", text(&o).1);
    let o = playsafe(&["dataset", "info", "--recover", cut.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(
        out.contains("episodes   1"),
        "the finished episode survives: {out}"
    );

    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = playsafe(&["dataset", "info", empty.to_str().unwrap()]);
    assert_eq!(code(&o), 2);
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(code(&playsafe(&["frobnicate"])), 2);
    assert_eq!(code(&playsafe(&["simulate"])), 2);
    let o = playsafe(&["--help"]);
    assert_eq!(code(&o), 0);
    assert!(text(&o).0.contains("simulate"));
}

#[test]
fn plan_writes_planner_episodes_and_reports_infeasible_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plans.mcap");
    let o = playsafe(&[
        "plan",
        "--scenario",
        "point-mass",
        "--count",
        "2",
        "--seed",
        "7",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}{err}");
    assert!(stdout.contains("planned 2 of 2 start(s)"), "{stdout}");
    let o = playsafe(&["dataset", "info", out.to_str().unwrap()]);
    let (info, _) = text(&o);
    assert!(
        info.contains("2 planner (playsafe-planner/astar-scp)") && info.contains("2 goal"),
        "{info}"
    );

    // Goal walled off: reported, exit 1, nothing written.
    let text_of =
        std::fs::read_to_string(repo().join("datasets/point-mass/scenario.toml")).unwrap();
    let ring = "[[unsafe]]\nshape = \"box\"\nlower = [1.6, -0.4]\nupper = [2.4, -0.3]\n\
                [[unsafe]]\nshape = \"box\"\nlower = [1.6, 0.3]\nupper = [2.4, 0.4]\n\
                [[unsafe]]\nshape = \"box\"\nlower = [1.6, -0.4]\nupper = [1.7, 0.4]\n\
                [[unsafe]]\nshape = \"box\"\nlower = [2.3, -0.4]\nupper = [2.4, 0.4]\n\n[input]";
    let walled = dir.path().join("walled.toml");
    std::fs::write(&walled, text_of.replace("[input]", ring)).unwrap();
    let out2 = dir.path().join("none.mcap");
    let o = playsafe(&[
        "plan",
        "--scenario",
        walled.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 1, "{stdout}{err}");
    assert!(
        stdout.contains("infeasible: no collision-free path"),
        "{stdout}"
    );
    assert!(err.contains("1 of 1 start(s) infeasible"), "{err}");
    assert!(!out2.exists());

    // Bad usage: outside Init, two kinds of starts, an existing output.
    let o = playsafe(&[
        "plan",
        "--scenario",
        "point-mass",
        "--from=0.5,0",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("outside Init"), "{}", text(&o).1);
    let o = playsafe(&[
        "plan",
        "--scenario",
        "point-mass",
        "--grid",
        "2",
        "--count",
        "3",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2);
    let o = playsafe(&[
        "plan",
        "--scenario",
        "point-mass",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("exists"));
}

/// Issue 20: the arrival is reported with its route bound, `--arrival` fixes it,
/// `--show-search` lists the probes, and a failure says which set and which bound.
#[test]
fn plan_reports_the_arrival_and_explains_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.mcap");
    let out_s = out.to_str().unwrap();
    let o = playsafe(&[
        "plan",
        "--scenario",
        "rigid-object",
        "--show-search",
        "--out",
        out_s,
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}{err}");
    for part in [
        "planned, arrives at ",
        "route bound 1.79 s",
        "  probe: arrival ",
        " feasible",
    ] {
        assert!(stdout.contains(part), "missing {part:?}: {stdout}");
    }
    let o = playsafe(&[
        "plan",
        "--scenario",
        "rigid-object",
        "--arrival",
        "6",
        "--force",
        "--out",
        out_s,
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}{err}");
    assert!(stdout.contains("arrives at 6.00 s (300 steps;"), "{stdout}");

    let none = dir.path().join("none.mcap");
    let o = playsafe(&[
        "plan",
        "--scenario",
        "corridors",
        "--arrival",
        "20",
        "--out",
        none.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 1, "{stdout}{err}");
    for part in [
        "infeasible: no collision-free trajectory arriving by 20.00 s",
        "[[unsafe]] table: box [",
        "in the passage between Unsafe sets",
        "the input is at its bound",
    ] {
        assert!(stdout.contains(part), "missing {part:?}: {stdout}");
    }
    assert!(!none.exists());
}

#[test]
fn shipped_planner_datasets_come_from_the_documented_command() {
    // datasets/README.md: `playsafe plan --scenario S --grid 3 --out datasets/S/planner/S.mcap`.
    let dir = tempfile::tempdir().unwrap();
    for s in [
        "point-mass",
        "quadrotor-2d",
        "rigid-object",
        "rigid-object-wide",
        "rigid-object-maze",
        "corridors",
        "car-sbend",
        "car-wide",
        "car-heading",
        "point-mass-velocity",
        "rigid-object-velocity",
        "quadrotor-velocity",
    ] {
        let out = dir.path().join(format!("{s}.mcap"));
        let o = playsafe(&[
            "plan",
            "--scenario",
            s,
            "--grid",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{}", text(&o).1);
        let fresh = std::fs::read(&out).unwrap();
        let shipped = std::fs::read(repo().join(format!("datasets/{s}/planner/{s}.mcap"))).unwrap();
        assert!(fresh == shipped, "{s}: the shipped planner dataset differs from a fresh run; regenerate it (make datasets)");
    }
}

#[test]
fn certify_controller_and_demo_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let cert = dir.path().join("ro.cert.json");
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        "--out",
        cert.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(
        out.contains("100.00%") && out.contains("rigid-object"),
        "{out}"
    );

    // One trajectory with the paper's α = 0 does not cover Init: exit 1 with the fraction.
    let partial = dir.path().join("partial.cert.json");
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        "--alpha",
        "0",
        "datasets/rigid-object/external",
        "--out",
        partial.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 1, "{out}{err}");
    assert!(
        err.contains("not fully covered")
            && err.contains("% uncovered")
            && err.contains("next trajectory should start"),
        "{err}"
    );
    assert!(partial.exists(), "the partial certificate is still written");

    // The controller for an Init state.
    let o = playsafe(&[
        "controller",
        "--cert",
        cert.to_str().unwrap(),
        "--x0=0.05,0,-0.05,1,0,0",
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(
        out.contains("served by trajectory 0") && out.contains("plant input at t = 0"),
        "{out}"
    );
    let o = playsafe(&[
        "controller",
        "--cert",
        cert.to_str().unwrap(),
        "--x0=0.5,0,0,1,0,0",
    ]);
    assert_eq!(code(&o), 2, "outside Init is bad input");
    assert!(text(&o).1.contains("outside Init"), "{}", text(&o).1);
    let o = playsafe(&[
        "controller",
        "--cert",
        partial.to_str().unwrap(),
        "--x0=0.1,0,0.1,1,0,0",
    ]);
    assert_eq!(
        code(&o),
        1,
        "an uncovered state is a reported failure: {}",
        text(&o).1
    );

    // Bad datasets and bad α.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"junk").unwrap();
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        junk.to_str().unwrap(),
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("junk.mcap"));
    let o = playsafe(&[
        "certify",
        "--scenario",
        "rigid-object",
        "--alpha=-1",
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2);

    // The demo writes every certificate and prints the table. Its reports go to a temporary
    // folder too (never over the repository's reports/, issue 18), and each names the
    // certificate where it was written.
    let certs = dir.path().join("certs");
    let reports = dir.path().join("reports");
    let o = playsafe(&[
        "demo",
        "--out",
        certs.to_str().unwrap(),
        "--reports",
        reports.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    for s in [
        "point-mass",
        "rigid-object",
        "rigid-object-wide",
        "rigid-object-maze",
    ] {
        assert!(certs.join(format!("{s}.cert.json")).exists());
        let page = std::fs::read_to_string(reports.join(s).join("index.html")).unwrap();
        let named = format!(
            "<code>{}</code>",
            certs.join(format!("{s}.cert.json")).display()
        );
        assert!(page.contains(&named), "{s}: {named}");
        assert!(
            out.lines()
                .any(|l| l.starts_with(s) && l.contains("100.00%")),
            "{out}"
        );
    }
}

#[test]
fn until_covered_plans_suggested_starts_until_init_is_covered() {
    // Made in a folder of its own (the dataset root, DESIGN.md §4.1: no ./datasets there, so
    // the built-in scenarios and the current folder) holding the data and the new dataset.
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("external")).unwrap();
    std::fs::copy(
        repo().join("datasets/rigid-object/external/steer-below.mcap"),
        dir.path().join("external/steer-below.mcap"),
    )
    .unwrap();
    let certify = |budget: &str, suggested: &str| {
        playsafe_in(
            dir.path(),
            &[
                "certify",
                "--scenario",
                "rigid-object",
                "--alpha",
                "0",
                "external",
                "--until-covered",
                "--budget",
                budget,
                "--suggested-out",
                suggested,
                "--out",
                "c.json",
            ],
        )
    };
    // One trajectory with α = 0 covers a disk of radius 0.1 at most: more are needed.
    let o = certify("12", "suggested.mcap");
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(
        out.contains("planned from the suggested offset") && out.contains("100.00%"),
        "{out}"
    );
    let extra = dir.path().join("suggested.mcap");
    let o = playsafe(&["dataset", "info", extra.to_str().unwrap()]);
    assert!(
        text(&o).0.contains("planner (playsafe-planner/astar-scp)"),
        "{}",
        text(&o).0
    );
    // The certificate names the new dataset relative to the root, and the checker binds it.
    let o = playsafe_in(dir.path(), &["check", "--strict", "c.json"]);
    assert_eq!(code(&o), 0, "{}{}", text(&o).0, text(&o).1);
    // With a budget of 1 it cannot finish: exit 1.
    let o = certify("1", "s2.mcap");
    assert_eq!(code(&o), 1, "{}", text(&o).0);
    // A new dataset outside the dataset root is refused before any planning.
    let elsewhere = tempfile::tempdir().unwrap();
    let outside = elsewhere.path().join("s3.mcap");
    let o = certify("1", outside.to_str().unwrap());
    assert_eq!(code(&o), 2, "{}", text(&o).0);
    assert!(
        text(&o).1.contains("outside the dataset root"),
        "{}",
        text(&o).1
    );
    assert!(!outside.exists());
}

#[test]
fn check_accepts_the_shipped_certificates_and_rejects_a_forgery() {
    let certs: Vec<String> = [
        "point-mass",
        "rigid-object",
        "rigid-object-wide",
        "rigid-object-maze",
    ]
    .iter()
    .map(|s| format!("certificates/{s}.cert.json"))
    .collect();
    let mut args = vec!["check", "--data-root", "."];
    args.extend(certs.iter().map(String::as_str));
    let o = playsafe(&args);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert_eq!(out.matches(": valid").count(), 4, "{out}");

    // A forged certificate: the tube claims a faster decay than its LMI allows.
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(repo().join("certificates/rigid-object.cert.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
    let alpha = v["trajectories"][0]["alpha"].as_f64().unwrap();
    v["trajectories"][0]["alpha"] = serde_json::json!(alpha * 1.01);
    let forged = dir.path().join("forged.json");
    std::fs::write(&forged, serde_json::to_string(&v).unwrap()).unwrap();
    let o = playsafe(&["check", forged.to_str().unwrap()]);
    assert_eq!(code(&o), 1, "{}", text(&o).0);
    assert!(text(&o).0.contains("invalid:"), "{}", text(&o).0);
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "{\"format\": ").unwrap();
    let o = playsafe(&["check", junk.to_str().unwrap()]);
    assert_eq!(code(&o), 2, "{}", text(&o).0);
}

/// DESIGN.md §4.1 from the command line: a certificate bound to its scenario file and its
/// data is `valid (…)`; edited, it is invalid with the key or the episode named; elsewhere it
/// is valid only with caveats; `controller` refuses a certificate whose scenario changed.
#[test]
fn check_binds_the_scenario_file_and_the_data() {
    let good = std::fs::read_to_string(repo().join("certificates/rigid-object.cert.json")).unwrap();
    let o = playsafe(&["check", "--strict", "certificates/rigid-object.cert.json"]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(
        out.contains(": valid (scenario datasets/rigid-object/scenario.toml; provenance checked (1 trajectory in 1 dataset file))"),
        "{out}"
    );
    let dir = tempfile::tempdir().unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
        f(&mut v);
        let p = dir.path().join("edited.json");
        std::fs::write(&p, v.to_string()).unwrap();
        p
    };
    type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
    let cases: [(Edit, &str); 4] = [
        (
            &|v| v["scenario"]["unsafe"][0]["radius"] = serde_json::json!(0.31),
            "invalid: scenario.unsafe[0].radius: the certificate says 0.31, the scenario file 0.3",
        ),
        (
            &|v| v["trajectories"][0]["source"]["kind"] = serde_json::json!("human"),
            "source kind \"human\" in the certificate, \"operator-model\" recorded",
        ),
        (
            &|v| v["trajectories"][0]["source"]["file"] = serde_json::json!("/etc/passwd"),
            "absolute",
        ),
        (
            &|v| v["trajectories"][0]["source"]["episode"] = serde_json::json!(999),
            "episode 999 is not in the file",
        ),
    ];
    for (f, want) in cases {
        let p = edit(f);
        let o = playsafe(&["check", p.to_str().unwrap()]);
        let (out, err) = text(&o);
        assert_eq!(code(&o), 1, "{want}: {out}{err}");
        assert!(out.contains(want), "{want}: {out}");
    }
    // A scenario edited by hand: the controller refuses to serve from it.
    let p = edit(&|v| v["scenario"]["goal"]["radius"] = serde_json::json!(0.2));
    let o = playsafe(&[
        "controller",
        "--cert",
        p.to_str().unwrap(),
        "--x0=0,0,0,1,0,0",
    ]);
    assert_eq!(code(&o), 2, "{}", text(&o).0);
    assert!(
        text(&o).1.contains("its scenario differs"),
        "{}",
        text(&o).1
    );
    // Without the data: valid, with the caveat said; --strict makes it a failure.
    let o = playsafe(&["check", "--no-data", "certificates/rigid-object.cert.json"]);
    assert_eq!(code(&o), 0);
    assert!(
        text(&o).0.contains("valid, with caveats") && text(&o).0.contains("provenance NOT CHECKED")
    );
    let o = playsafe(&[
        "check",
        "--no-data",
        "--strict",
        "certificates/rigid-object.cert.json",
    ]);
    assert_eq!(code(&o), 1);
    // Another scenario file given explicitly.
    let o = playsafe(&[
        "check",
        "--scenario",
        "datasets/rigid-object-wide/scenario.toml",
        "certificates/rigid-object.cert.json",
    ]);
    assert_eq!(code(&o), 1);
    assert!(
        text(&o).0.contains("invalid: scenario.name"),
        "{}",
        text(&o).0
    );
}

/// `check --data-root DIR` is where the cited data are; the global `--datasets DIR` is, as for
/// every command, the folder of the scenario files: the two are set apart.
#[test]
fn check_takes_the_data_root_and_the_scenario_folder_apart() {
    let cert = "certificates/rigid-object.cert.json";
    let o = playsafe(&[
        "--datasets",
        "/nonexistent",
        "check",
        "--data-root",
        ".",
        cert,
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(
        out.contains(
            "scenario NOT BOUND (no scenario file /nonexistent/rigid-object/scenario.toml)"
        ) && out.contains("provenance checked (1 trajectory in 1 dataset file)"),
        "{out}"
    );
    let dir = tempfile::tempdir().unwrap();
    let o = playsafe(&[
        "check",
        "--datasets",
        "datasets",
        "--data-root",
        dir.path().to_str().unwrap(),
        cert,
    ]);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 0, "{out}{err}");
    assert!(
        out.contains(
            ": valid, with caveats: scenario datasets/rigid-object/scenario.toml; provenance NOT \
             CHECKED"
        ),
        "{out}"
    );
}

/// An Init over a heading (DESIGN.md §2.2) is certified and checked; the commands that serve
/// 2-D Inits only refuse it, saying so, before any work.
#[test]
fn two_d_only_commands_refuse_a_heading_init_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cert = dir.path().join("h.cert.json");
    let o = playsafe(&["play", "--scenario", "car-heading"]);
    assert_eq!(code(&o), 2);
    assert!(text(&o).1.contains("not playable") && text(&o).1.contains("over a car's heading"));
    let o = playsafe(&[
        "certify",
        "--scenario",
        "car-heading",
        "--until-covered",
        "--out",
        cert.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2);
    assert!(text(&o)
        .1
        .contains("--until-covered plans from the coverage suggestion"));
    assert!(!cert.exists());
    let o = playsafe(&["check", "certificates/car-heading.cert.json"]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    // An Init in 4 dimensions has a suggestion (DESIGN.md §2.2 "Suggestions in p
    // dimensions"): the game plays it, and says how far the players got.
    let o = playsafe(&[
        "bot",
        "--serve",
        "--scenario",
        "point-mass-velocity",
        "--dataset",
        dir.path().join("pmv").to_str().unwrap(),
        "--speed",
        "200",
        "--until-covered",
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
    assert!(
        text(&o)
            .0
            .contains("Init not covered after 1 episode of all players"),
        "{}",
        text(&o).0
    );
    let o = playsafe(&["check", "certificates/point-mass-velocity.cert.json"]);
    assert_eq!(code(&o), 0, "{}", text(&o).1);
}
