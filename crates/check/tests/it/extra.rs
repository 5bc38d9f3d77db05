//! A disk-shaped Init with "outside" cells, and the dataset hashes.
use playsafe_check::{check_file, check_str, CheckOptions, DataBound, Verdict};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn base() -> Value {
    let p = root().join("certificates/rigid-object.cert.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Init = the disk of radius 0.15 around 0, the cells an 8×8 grid of [−0.2, 0.2]²; cells
/// clearly away from the disk are "outside", the rest "covered" by trajectory 0.
fn disk_cert(mark_all_outside_far: bool) -> Value {
    let mut c = base();
    c["scenario"]["init"]["domain"] =
        json!({"shape": "disk", "center": [0.0, 0.0], "radius": 0.15});
    let xs: Vec<f64> = (0..=8).map(|i| -0.2 + 0.05 * f64::from(i)).collect();
    let mut cells = Vec::new();
    for i in 0..8 {
        for j in 0..8 {
            let (lo, hi) = ([xs[i], xs[j]], [xs[i + 1], xs[j + 1]]);
            let near = |k: usize| 0f64.clamp(lo[k], hi[k]);
            let d = near(0).hypot(near(1));
            let outside = mark_all_outside_far && d > 0.16;
            cells.push(if outside {
                json!({"lower": lo, "upper": hi, "verdict": "outside"})
            } else {
                json!({"lower": lo, "upper": hi, "verdict": "covered", "trajectory": 0})
            });
        }
    }
    c["coverage"]["cells"] = Value::Array(cells);
    c
}

fn check(c: &Value) -> Verdict {
    check_str(&c.to_string(), &CheckOptions::default())
}

#[test]
fn disk_domain_with_outside_cells() {
    assert!(matches!(check(&disk_cert(true)), Verdict::Valid(_)));
    assert!(matches!(check(&disk_cert(false)), Verdict::Valid(_)));
    // An "outside" cell that meets the disk.
    let mut c = disk_cert(true);
    let cells = c["coverage"]["cells"].as_array_mut().unwrap();
    let k = cells
        .iter()
        .position(|c| {
            let (lo, hi) = (&c["lower"], &c["upper"]);
            (0..2).all(|i| lo[i].as_f64().unwrap() <= 0.0 && 0.0 <= hi[i].as_f64().unwrap())
        })
        .unwrap();
    cells[k] =
        json!({"lower": cells[k]["lower"], "upper": cells[k]["upper"], "verdict": "outside"});
    let v = check(&c);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("meets the disk")),
        "{v:?}"
    );
    // Cells whose bounding box does not contain the disk.
    let mut c = base();
    c["scenario"]["init"]["domain"] =
        json!({"shape": "disk", "center": [0.0, 0.0], "radius": 0.15});
    let v = check(&c);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("does not contain the disk")),
        "{v:?}"
    );
    // "outside" cells are not allowed for a box D.
    let mut c = base();
    c["coverage"]["cells"][0] =
        json!({"lower": [-0.1, -0.1], "upper": [0.1, 0.1], "verdict": "outside"});
    let v = check(&c);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("D is a box")),
        "{v:?}"
    );
}

#[test]
fn dataset_hashes() {
    let opts = CheckOptions {
        data_root: Some(root()),
        ..Default::default()
    };
    for name in [
        "car-sbend",
        "car-wide",
        "corridors",
        "rigid-object",
        "point-mass",
        "rigid-object-wide",
        "rigid-object-maze",
    ] {
        let path = root().join(format!("certificates/{name}.cert.json"));
        let v = check_file(&path, &opts);
        assert!(
            matches!(&v, Verdict::Valid(b) if matches!(b.data, DataBound::Checked { .. })),
            "{name}: {v:?}"
        );
    }
    // A dataset root with a different file under the cited name.
    let dir = tempfile::tempdir().unwrap();
    let path = root().join("certificates/rigid-object.cert.json");
    let cert: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let named = cert["trajectories"][0]["source"]["file"].as_str().unwrap();
    let file = dir.path().join(named);
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    std::fs::write(&file, b"not the dataset").unwrap();
    let opts = CheckOptions {
        data_root: Some(dir.path().to_path_buf()),
        ..Default::default()
    };
    let v = check_file(&path, &opts);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains(named)),
        "{v:?}"
    );
    // Missing: valid about the math, but provenance not checked.
    std::fs::remove_file(&file).unwrap();
    let v = check_file(&path, &opts);
    assert!(
        matches!(&v, Verdict::Valid(b) if matches!(&b.data, DataBound::NotChecked(w) if w.contains("not found"))),
        "{v:?}"
    );
    // Unreadable files.
    let v = check_file(&dir.path().join("nope.json"), &CheckOptions::default());
    assert!(matches!(v, Verdict::Unreadable(_)), "{v:?}");
}

#[test]
fn binary_exit_codes() {
    let bin = env!("CARGO_BIN_EXE_playsafe-check");
    let cert = root().join("certificates/rigid-object.cert.json");
    let run = |dir: &Path, args: &[&str]| {
        let out = std::process::Command::new(bin)
            .current_dir(dir)
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).to_string(),
        )
    };
    let c = cert.to_str().unwrap();
    // From the repository: bound to the scenario file and the data.
    let (code, out) = run(&root(), &[c]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains(": valid (scenario") && out.contains("provenance checked"),
        "{out}"
    );
    // From elsewhere: valid, with the caveats said; --strict makes them an error.
    let elsewhere = std::env::temp_dir();
    let (code, out) = run(&elsewhere, &[c]);
    assert_eq!(code, Some(0), "{out}");
    assert!(
        out.contains(": valid, with caveats: scenario NOT BOUND"),
        "{out}"
    );
    assert!(out.contains("provenance NOT CHECKED"), "{out}");
    let (code, _) = run(&elsewhere, &[c, "--strict"]);
    assert_eq!(code, Some(1));
    let r = root();
    let (code, out) = run(
        &elsewhere,
        &[c, "--datasets", r.to_str().unwrap(), "--strict"],
    );
    assert_eq!(code, Some(0), "{out}");
    let (code, out) = run(&root(), &[c, "--no-data"]);
    assert_eq!(code, Some(0));
    assert!(out.contains("provenance NOT CHECKED"), "{out}");
    let mut v = base();
    v["trajectories"][0]["alpha"] = json!(10.0);
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let (code, out) = run(&root(), &[bad.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert!(out.contains(": invalid: trajectory 0: decay LMI"), "{out}");
    std::fs::write(&bad, "{").unwrap();
    assert_eq!(run(&root(), &[bad.to_str().unwrap()]).0, Some(2));
    assert_eq!(run(&root(), &[c, "--bogus"]).0, Some(2));
}

#[test]
fn overlap_with_the_right_total_area_is_rejected() {
    let mut c = base();
    c["coverage"]["cells"] = json!([
        {"lower": [-0.1, -0.1], "upper": [0.0, 0.1], "verdict": "covered", "trajectory": 0},
        {"lower": [-0.05, -0.1], "upper": [0.05, 0.1], "verdict": "covered", "trajectory": 0},
    ]);
    let v = check(&c);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("overlap")),
        "{v:?}"
    );
}

#[test]
fn a_fine_grid_of_cells_checks_quickly() {
    let n = 256;
    let xs: Vec<f64> = (0..=n)
        .map(|i| {
            if i == n {
                0.1
            } else {
                -0.1 + 0.2 * f64::from(i) / f64::from(n)
            }
        })
        .collect();
    let mut cells = Vec::new();
    for i in 0..n as usize {
        for j in 0..n as usize {
            cells.push(json!({"lower": [xs[i], xs[j]], "upper": [xs[i + 1], xs[j + 1]], "verdict": "covered", "trajectory": 0}));
        }
    }
    let mut c = base();
    c["coverage"]["cells"] = Value::Array(cells);
    let t = std::time::Instant::now();
    assert!(matches!(check(&c), Verdict::Valid(_)));
    eprintln!(
        "{} cells checked in {:.2} s",
        n * n,
        t.elapsed().as_secs_f64()
    );
    // One interior cell shifted: overlap (and a gap) with the same total area.
    let k = 1000;
    let cells = c["coverage"]["cells"].as_array_mut().unwrap();
    let (lo, hi) = (cells[k]["lower"].clone(), cells[k]["upper"].clone());
    let w = hi[1].as_f64().unwrap() - lo[1].as_f64().unwrap();
    cells[k]["lower"][1] = json!(lo[1].as_f64().unwrap() + w / 2.0);
    cells[k]["upper"][1] = json!(hi[1].as_f64().unwrap() + w / 2.0);
    let v = check(&c);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("overlap") || e.contains("area")),
        "{v:?}"
    );
}

/// Two copies of the shipped trajectory (ids 0 and 1, the second serving no cell): valid. The
/// trajectories are checked in parallel, but the verdict is the sequential one: with both
/// broken, the first in certificate order is reported, and with only the second broken, it is.
#[test]
fn parallel_trajectory_checks_report_the_first_failure_in_order() {
    let mut c = base();
    let mut second = c["trajectories"][0].clone();
    second["id"] = json!(1);
    c["trajectories"].as_array_mut().unwrap().push(second);
    assert!(matches!(check(&c), Verdict::Valid(_)));

    let break_p = |c: &mut Value, i: usize| {
        let p = &mut c["trajectories"][i]["P"];
        p[0][1] = json!(p[0][1].as_f64().unwrap() + 1.0); // asymmetric P
    };
    let break_r0 = |c: &mut Value, i: usize| {
        let r0 = c["trajectories"][i]["r0"].as_f64().unwrap();
        c["trajectories"][i]["r0"] = json!(r0 * 10.0);
    };
    let mut both = c.clone();
    break_r0(&mut both, 0);
    break_p(&mut both, 1);
    for _ in 0..20 {
        let Verdict::Invalid(why) = check(&both) else {
            panic!("both trajectories broken: not invalid")
        };
        assert!(why.starts_with("trajectory 0:"), "{why}");
    }
    let mut second_only = c.clone();
    break_p(&mut second_only, 1);
    let Verdict::Invalid(why) = check(&second_only) else {
        panic!("the second trajectory is broken: not invalid")
    };
    assert!(why.starts_with("trajectory 1:"), "{why}");
}

/// A certificate naming a device or a folder as its dataset: a clear error, not an endless read.
#[test]
fn a_dataset_that_is_no_regular_file_is_refused() {
    let mut c = base();
    for (file, dir) in [("zero", "/dev"), ("certificates", root().to_str().unwrap())] {
        c["trajectories"][0]["source"]["file"] = json!(file);
        let v = check_str(
            &c.to_string(),
            &CheckOptions {
                data_root: Some(PathBuf::from(dir)),
                ..Default::default()
            },
        );
        assert!(
            matches!(&v, Verdict::Invalid(e) if e.contains("not a regular file")),
            "{file}: {v:?}"
        );
    }
}
