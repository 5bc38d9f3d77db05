//! End-to-end tests of `playsafe import` (issue 6): positions only, from a CSV file or an MCAP
//! dataset, become new nominals recorded as `external` episodes that are exact trajectories of
//! the linear core, close to the data, and certifiable.
//!
//! The round trips take a shipped planner episode, keep only its outputs `y(t)`, import them
//! and compare the imported episode's outputs with the planner's at the same times.

use std::path::{Path, PathBuf};
use std::process::Output;

use nalgebra::DVector;
use playsafe_dataset::{read_file, Episode, Outcome, SourceKind};
use playsafe_flat::{LinearCore, Nominal, Zoh};
use playsafe_plants::Scenario;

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

fn scenario(name: &str) -> Scenario {
    Scenario::resolve(name, &repo().join("datasets")).unwrap()
}

fn planner_dataset(name: &str) -> PathBuf {
    repo().join(format!("datasets/{name}/planner/{name}.mcap"))
}

fn planner_episode(name: &str, id: u64) -> Episode {
    episode_of(&planner_dataset(name), id)
}

fn episode_of(path: &Path, id: u64) -> Episode {
    read_file(path).unwrap().episode(id).unwrap().clone()
}

/// The quadrotor's planner grid at the planner's old fixed arrival, 0.8 `T_max` = 9.6 s, in
/// `dir`: the slow, smooth trajectories these round trips were measured on. (The shipped
/// plans arrive near-shortest, in about 2.2 s; their import is tested in
/// `a_fast_planner_trajectory_imports_within_its_bound`.)
fn slow_quadrotor_plans(dir: &Path) -> PathBuf {
    let out = dir.join("slow-quad.mcap");
    let o = playsafe(&[
        "plan",
        "--scenario",
        "quadrotor-2d",
        "--grid",
        "3",
        "--arrival",
        "9.6",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}{}", text(&o).0, text(&o).1);
    out
}

/// Writes `reference`'s outputs to `<stem>.csv` in `dir` and imports them into `<stem>.mcap`:
/// the exit code, stdout, stderr and the output path.
fn import_outputs(
    dir: &Path,
    scenario: &str,
    reference: &Episode,
    stem: &str,
) -> (i32, String, String, PathBuf) {
    let csv = dir.join(format!("{stem}.csv"));
    write_csv(&csv, reference);
    let out = dir.join(format!("{stem}.mcap"));
    let (c, stdout, err) = import(&[
        "--scenario",
        scenario,
        "--flat-output",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    (c, stdout, err, out)
}

/// Writes the episode's outputs (only) as `t,X,Y` rows, numbers in shortest round-trip form.
fn write_csv(path: &Path, e: &Episode) {
    let mut s = String::from("t,X,Y\n");
    for sample in &e.samples {
        s.push_str(&format!("{},{},{}\n", sample.t, sample.y[0], sample.y[1]));
    }
    std::fs::write(path, s).unwrap();
}

fn import(args: &[&str]) -> (i32, String, String) {
    let mut all = vec!["import"];
    all.extend_from_slice(args);
    let o = playsafe(&all);
    let (out, err) = text(&o);
    (code(&o), out, err)
}

/// Checks an imported episode against the episode whose outputs it was made from, and returns
/// the largest output deviation `max_k ‖y_k − y_ref(t_k)‖` (m).
fn check_imported(name: &str, imported: &Episode, reference: &Episode) -> f64 {
    let s = scenario(name);
    // (1) honest provenance.
    assert_eq!(imported.start.source, SourceKind::External);
    assert_eq!(imported.start.source_name, "playsafe-import");
    let settings = &imported.start.settings;
    for key in [
        "input_file",
        "fit_max_error",
        "fit_rms_error",
        "nominal_vs_spline",
    ] {
        assert!(
            settings.get(key).is_some(),
            "settings lack {key}: {settings}"
        );
    }
    assert_eq!(settings["spline"]["degree"], 5);
    // The same start: d is the first position, x0(d) the same state.
    assert_eq!(imported.start.init_offset, reference.start.init_offset);
    assert_eq!(imported.samples[0].x, reference.samples[0].x);
    // (3) the recorded (q, ω) is a trajectory of the linear core, as certify demands.
    let core = LinearCore::for_plant(&s.plant);
    let q: Vec<DVector<f64>> = imported
        .samples
        .iter()
        .map(|x| DVector::from_vec(x.q.clone()))
        .collect();
    let omega: Vec<DVector<f64>> = imported
        .samples
        .iter()
        .filter_map(|x| x.omega.clone().map(DVector::from_vec))
        .collect();
    let nominal = Nominal::new(&core, s.h, q, omega).unwrap();
    for (k, d) in nominal.defects(&Zoh::new(&core, s.h)).iter().enumerate() {
        let tol = 1e-9 * nominal.q[k + 1].amax().max(1.0);
        assert!(d.amax() <= tol, "{name}: defect {:e} at step {k}", d.amax());
    }
    // (4) it reaches the goal.
    assert_eq!(imported.end.outcome, Outcome::Goal);
    // (2) the outputs against the reference at the same times.
    assert!(imported.samples.len() <= reference.samples.len());
    let mut worst: f64 = 0.0;
    for (a, b) in imported.samples.iter().zip(&reference.samples) {
        assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
        worst = worst.max((a.y[0] - b.y[0]).hypot(a.y[1] - b.y[1]));
    }
    worst
}

fn single_episode(path: &Path) -> Episode {
    let ds = read_file(path).unwrap();
    assert_eq!(ds.episodes.len(), 1);
    ds.episodes[0].clone()
}

/// `playsafe certify` decides: the one imported trajectory is valid, used and covers all of
/// Init, and the independent checker accepts the certificate.
fn certify_and_check(name: &str, dataset: &Path, dir: &Path) {
    let cert = dir.join(format!("{name}.cert.json"));
    let (data, out) = (dataset.to_str().unwrap(), cert.to_str().unwrap());
    let args = ["certify", "--scenario", name, data, "--out", out];
    // Made in `dir`, which holds the dataset: the certificate names it relative to `dir`.
    let o = playsafe_in(dir, &args);
    let (certified, err) = text(&o);
    assert_eq!(code(&o), 0, "{certified}\n{err}");
    let row = certified
        .lines()
        .find(|l| l.starts_with(name))
        .unwrap_or_else(|| panic!("{certified}"));
    let cols: Vec<&str> = row.split_whitespace().collect();
    // offered, valid, used, covered
    assert_eq!(&cols[1..5], ["1", "1", "1", "100.00%"], "{certified}");
    let o = playsafe_in(dir, &["check", "--strict", cert.to_str().unwrap()]);
    let (checked, err) = text(&o);
    assert_eq!(code(&o), 0, "{checked}{err}");
    assert!(checked.contains(": valid (scenario"), "{checked}");
    // Made in the repository, whose ./datasets makes it the dataset root, the dataset is
    // outside the folder a certificate names its data in.
    let o = playsafe(&args);
    let (out, err) = text(&o);
    assert_eq!(code(&o), 2, "{out}\n{err}");
    assert!(err.contains("outside the dataset root"), "{err}");
}

/// CSV round trip of the quadrotor's planner episode 0, then the same from the MCAP directly;
/// the imported dataset certifies and the independent checker accepts the certificate.
#[test]
fn quadrotor_round_trip_from_csv_and_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let slow = slow_quadrotor_plans(dir.path());
    let reference = episode_of(&slow, 0);
    let (c, stdout, err, out) = import_outputs(dir.path(), "quadrotor-2d", &reference, "quad");
    assert_eq!(c, 0, "{err}");
    assert!(
        stdout.contains("481 samples in, 480 steps out") && stdout.contains("outcome goal"),
        "{stdout}"
    );
    let imported = single_episode(&out);
    let error = check_imported("quadrotor-2d", &imported, &reference);
    // Measured: 1.874e-4 m (default smoothing λ = 1e-6 s⁶; the fit's own residual is
    // 1.87e-4 m max, 1.28e-5 m RMS, the nominal is within 1.8e-5 m of the spline).
    // Bound: 6e-4 m.
    assert!(error < 6e-4, "output error {error:e} m");
    assert_eq!(imported.start.settings["input_format"], "csv");

    // The same data read from the planner's MCAP: the same numbers.
    let from_mcap = dir.path().join("quad-from-mcap.mcap");
    let (c, _, err) = import(&[
        "--scenario",
        "quadrotor-2d",
        "--flat-output",
        slow.to_str().unwrap(),
        "--episode",
        "0",
        "--out",
        from_mcap.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let again = single_episode(&from_mcap);
    assert_eq!(again.start.settings["input_format"], "mcap");
    assert_eq!(again.start.settings["input_episode"], 0);
    assert_eq!(again.samples, imported.samples, "CSV and MCAP input differ");
    assert_eq!(check_imported("quadrotor-2d", &again, &reference), error);

    certify_and_check("quadrotor-2d", &out, dir.path());
}

/// The rigid object (a core with drift `v' = 1 − p + 0.1 v + w`, Init moving at Ẏ = 1).
#[test]
fn rigid_object_round_trip_from_csv_and_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let reference = planner_episode("rigid-object", 0);
    let csv = dir.path().join("rigid.csv");
    write_csv(&csv, &reference);
    let out = dir.path().join("rigid.mcap");
    let (c, _, err) = import(&[
        "--scenario",
        "rigid-object",
        "--flat-output",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let imported = single_episode(&out);
    let error = check_imported("rigid-object", &imported, &reference);
    // Measured: 1.432e-3 m, at t = 0.9 s (the planner's held w makes the acceleration jump by
    // 1 m/s² there, which the C⁴ spline with cutoff 10 rad/s rounds off; fit residual 1.39e-3 m
    // max, 2.4e-4 m RMS). Bound: 5e-3 m.
    assert!(error < 5e-3, "output error {error:e} m");
    certify_and_check("rigid-object", &out, dir.path());

    // Every episode of the MCAP, one output episode each.
    let all = dir.path().join("rigid-all.mcap");
    let (c, stdout, err) = import(&[
        "--scenario",
        "rigid-object",
        "--flat-output",
        planner_dataset("rigid-object").to_str().unwrap(),
        "--out",
        all.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let input = read_file(planner_dataset("rigid-object")).unwrap();
    let output = read_file(&all).unwrap();
    assert_eq!(output.episodes.len(), input.episodes.len());
    assert_eq!(stdout.matches("outcome goal").count(), input.episodes.len());
    assert_eq!(output.episodes[0].samples, imported.samples);
    for (a, b) in output.episodes.iter().zip(&input.episodes) {
        let e = check_imported("rigid-object", a, b);
        // Measured over the nine episodes: 1.42e-3 … 2.961e-3 m. Bound: 1e-2 m.
        assert!(e < 1e-2, "episode {}: {e:e} m", b.id());
    }
}

/// Non-uniform sample times and shuffled, named columns are read correctly.
#[test]
fn non_uniform_times_and_named_columns() {
    let dir = tempfile::tempdir().unwrap();
    let reference = episode_of(&slow_quadrotor_plans(dir.path()), 2);
    // Samples k ≡ 0, 3 (mod 4): steps of 0.06 and 0.02 s alternate; a clock that starts at
    // 1000.5 s; a comment line, and the output columns in the order Y, X (matched by name).
    let mut s = String::from("# exported by hand\nt,Y,X\n");
    for (k, sample) in reference.samples.iter().enumerate() {
        if k % 4 == 0 || k % 4 == 3 || k + 1 == reference.samples.len() {
            let t = 1000.5 + sample.t;
            s.push_str(&format!("{t},{},{}\n", sample.y[1], sample.y[0]));
        }
    }
    let csv = dir.path().join("sparse.csv");
    std::fs::write(&csv, s).unwrap();
    let out = dir.path().join("sparse.mcap");
    let (c, _, err) = import(&[
        "--scenario",
        "quadrotor-2d",
        "--flat-output",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    let imported = single_episode(&out);
    assert_eq!(imported.start.settings["input_t0"], 1000.5);
    let error = check_imported("quadrotor-2d", &imported, &reference);
    // Measured: 2.145e-4 m (half the samples, non-uniform steps). Bound: 1e-3 m.
    assert!(error < 1e-3, "output error {error:e} m");
}

/// The shipped quadrotor plans arrive near-shortest (2.2 s, snap at the planner's bound):
/// the smoothing spline follows them less closely, but well within a centimetre.
#[test]
fn a_fast_planner_trajectory_imports_within_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    let reference = planner_episode("quadrotor-2d", 0);
    let (c, stdout, err, out) = import_outputs(dir.path(), "quadrotor-2d", &reference, "fast");
    assert_eq!(c, 0, "{err}");
    assert!(stdout.contains("outcome goal"), "{stdout}");
    let error = check_imported("quadrotor-2d", &single_episode(&out), &reference);
    eprintln!("fast quadrotor plan: output error {error:e} m");
    // Measured: 5.03e-3 m (111 samples over 2.2 s). Bound: 1e-2 m.
    assert!(error < 1e-2, "output error {error:e} m");
}

#[test]
fn bad_input_exits_2_naming_file_row_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    let reference = planner_episode("quadrotor-2d", 0);
    let good = dir.path().join("good.csv");
    write_csv(&good, &reference);
    let rows: Vec<String> = std::fs::read_to_string(&good)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let variant = |name: &str, edit: &dyn Fn(&mut Vec<String>)| -> PathBuf {
        let mut r = rows.clone();
        edit(&mut r);
        let p = dir.path().join(name);
        std::fs::write(&p, r.join("\n") + "\n").unwrap();
        p
    };
    let run = |file: &Path, scen: &str| {
        import(&[
            "--scenario",
            scen,
            "--flat-output",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };

    // NaN in row 4 (line 5 of the file).
    let nan = variant("nan.csv", &|r| r[4] = "0.06,NaN,0.0".into());
    let (c, _, err) = run(&nan, "quadrotor-2d");
    assert_eq!(c, 2, "{err}");
    assert!(
        err.contains("nan.csv") && err.contains("line 5") && err.contains("column `X`: NaN"),
        "{err}"
    );

    // Time going backwards at line 11.
    let back = variant("backwards.csv", &|r| {
        r[10] = format!("0.15,{}", r[10].split_once(',').unwrap().1);
    });
    let (c, _, err) = run(&back, "quadrotor-2d");
    assert_eq!(c, 2, "{err}");
    assert!(
        err.contains("backwards.csv")
            && err.contains("line 11")
            && err.contains("time 0.15 s is not after the previous row's 0.16 s"),
        "{err}"
    );
    // A repeated time is not increasing either.
    let same = variant("repeated.csv", &|r| {
        r[3] = format!("0.02,{}", r[3].split_once(',').unwrap().1);
    });
    let (c, _, err) = run(&same, "quadrotor-2d");
    assert_eq!(c, 2);
    assert!(err.contains("line 4") && err.contains("not after"), "{err}");

    // Starting outside Init (quadrotor: within 0.3 of the origin).
    let far = variant("far.csv", &|r| r[1] = "0,0.5,0.1".into());
    let (c, _, err) = run(&far, "quadrotor-2d");
    assert_eq!(c, 2, "{err}");
    assert!(
        err.contains("far.csv")
            && err.contains("line 2")
            && err.contains("X = 0.5, Y = 0.1")
            && err.contains("outside Init"),
        "{err}"
    );

    // Too few samples, a bad header, a missing file.
    let short = variant("short.csv", &|r| r.truncate(4));
    let (c, _, err) = run(&short, "quadrotor-2d");
    assert_eq!(c, 2);
    assert!(
        err.contains("short.csv") && err.contains("3 sample(s)"),
        "{err}"
    );
    let header = variant("header.csv", &|r| r[0] = "time,X".into());
    let (c, _, err) = run(&header, "quadrotor-2d");
    assert_eq!(c, 2);
    assert!(
        err.contains("header.csv") && err.contains("`t,X,Y`"),
        "{err}"
    );
    let text_value = variant("word.csv", &|r| r[7] = "0.12,abc,0".into());
    let (c, _, err) = run(&text_value, "quadrotor-2d");
    assert_eq!(c, 2);
    assert!(
        err.contains("line 8") && err.contains("`abc` is not a number"),
        "{err}"
    );
    let missing = dir.path().join("missing.csv");
    let (c, _, err) = run(&missing, "quadrotor-2d");
    assert_eq!(c, 2);
    assert!(
        err.contains("missing.csv") && err.contains("cannot open"),
        "{err}"
    );
    // A missing MCAP episode names the ones there are.
    let (c, _, err) = import(&[
        "--scenario",
        "quadrotor-2d",
        "--flat-output",
        planner_dataset("quadrotor-2d").to_str().unwrap(),
        "--episode",
        "17",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 2);
    assert!(
        err.contains("no episode 17") && err.contains("0, 1, 2, 3, 4"),
        "{err}"
    );
    assert!(!out.exists(), "bad input must not leave a file");

    // An existing output is kept unless --force.
    std::fs::write(&out, b"keep").unwrap();
    let (c, _, err) = run(&good, "quadrotor-2d");
    assert_eq!(c, 2);
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
}

/// An imported trajectory that is not valid is recorded and reported, not hidden.
#[test]
fn an_invalid_import_is_recorded_with_its_outcome() {
    let dir = tempfile::tempdir().unwrap();
    // Straight from the start through the unsafe disk at (2.5, 1.5) towards the goal (5, 2),
    // at constant speed 0.6 m/s after a smooth start.
    let mut s = String::from("t,X,Y\n");
    for k in 0..=500 {
        let t = k as f64 * 0.02;
        let ramp = if t < 2.0 { t * t / 4.0 } else { t - 1.0 };
        let (x, y) = (0.6 * ramp, 0.6 * ramp * 0.4);
        s.push_str(&format!("{t},{x},{y}\n"));
    }
    let csv = dir.path().join("straight.csv");
    std::fs::write(&csv, s).unwrap();
    let out = dir.path().join("straight.mcap");
    let (c, stdout, err) = import(&[
        "--scenario",
        "quadrotor-2d",
        "--flat-output",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(
        stdout.contains("outcome unsafe") && stdout.contains("not a valid trajectory"),
        "{stdout}"
    );
    let e = single_episode(&out);
    assert_eq!(e.end.outcome, Outcome::Unsafe);
    assert_eq!(e.start.source, SourceKind::External);
}
