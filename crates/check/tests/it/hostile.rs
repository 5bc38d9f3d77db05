//! Hostile files (issue 15, item 4): special files as the certificate, and geometry that
//! would make the exact checks slow. Each is refused with a reason or checked; the times are
//! printed (`cargo test -- --nocapture`), not asserted.
use playsafe_check::{check_file, check_str, CheckOptions, Verdict};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(name: &str) -> Value {
    let p = root().join(format!("certificates/{name}.cert.json"));
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn special_files_as_the_certificate_are_refused_without_blocking() {
    for p in ["/dev/zero", "/dev/null", "/", "/proc/self/mem"] {
        let t = Instant::now();
        let v = check_file(Path::new(p), &CheckOptions::default());
        eprintln!("{p}: {v:?} in {:.3} s", t.elapsed().as_secs_f64());
        assert!(matches!(v, Verdict::Unreadable(_)), "{p}: {v:?}");
    }
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("cert.json");
    let status = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(status.success());
    let v = check_file(&fifo, &CheckOptions::default());
    assert!(
        matches!(&v, Verdict::Unreadable(e) if e.contains("not a regular file")),
        "{v:?}"
    );
}

/// A convex polygon of `n` vertices on the circle around `c` of radius `r`, counter-clockwise.
fn circle(c: [f64; 2], r: f64, n: usize) -> Value {
    let v: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect();
    json!({"shape": "polygon", "vertices": v})
}

fn timed(c: &Value) -> (Verdict, f64) {
    let text = c.to_string();
    let t = Instant::now();
    let v = check_str(&text, &CheckOptions::default());
    (v, t.elapsed().as_secs_f64())
}

#[test]
fn polygons_with_many_vertices_are_checked_or_refused_in_time() {
    for n in [1_000, 10_000] {
        // The unsafe disk replaced by an inscribed polygon: the certificate stays true.
        let mut c = load("rigid-object");
        c["scenario"]["unsafe"][0] = circle([1.0, 1.0], 0.3, n);
        let (v, secs) = timed(&c);
        eprintln!("unsafe polygon, {n} vertices: {v:?} in {secs:.2} s");
        assert!(
            v.is_valid() || matches!(&v, Verdict::Unreadable(e) if e.contains("limits exceeded")),
            "{n}: {v:?}"
        );
        // The goal as an inscribed polygon of the goal disk.
        let mut c = load("rigid-object");
        c["scenario"]["goal"] = circle([2.0, 0.0], 0.1, n);
        let (v, secs) = timed(&c);
        eprintln!("goal polygon, {n} vertices: {v:?} in {secs:.2} s");
        assert!(
            !matches!(v, Verdict::Unreadable(ref e) if !e.contains("limits exceeded")),
            "{n}: {v:?}"
        );
    }
    // Above the vertex cap.
    let mut c = load("rigid-object");
    c["scenario"]["unsafe"][0] = circle([1.0, 1.0], 0.3, 10_001);
    let (v, secs) = timed(&c);
    eprintln!("10,001 vertices: {v:?} in {secs:.2} s");
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("10001 vertices")),
        "{v:?}"
    );
    // A star (all left turns, winding twice) is not convex.
    let star: Vec<[f64; 2]> = (0..10)
        .map(|i| {
            let a = 4.0 * std::f64::consts::PI * i as f64 / 10.0 + 0.1;
            [1.0 + 0.3 * a.cos(), 1.0 + 0.3 * a.sin()]
        })
        .collect();
    let mut c = load("rigid-object");
    c["scenario"]["unsafe"][0] = json!({"shape": "polygon", "vertices": star});
    let (v, _) = timed(&c);
    assert!(
        matches!(&v, Verdict::Invalid(e) if e.contains("winds 2 times")),
        "{v:?}"
    );
    // Clockwise, and a reflex vertex.
    let mut c = load("rigid-object");
    c["scenario"]["unsafe"][0] =
        json!({"shape": "polygon", "vertices": [[0.9, 0.9], [0.9, 1.1], [1.1, 1.1], [1.1, 0.9]]});
    assert!(matches!(timed(&c).0, Verdict::Invalid(e) if e.contains("not strictly convex")));
    c["scenario"]["unsafe"][0] = json!({"shape": "polygon",
        "vertices": [[0.9, 0.9], [1.1, 0.9], [1.0, 1.0], [1.1, 1.1], [0.9, 1.1]]});
    assert!(matches!(timed(&c).0, Verdict::Invalid(e) if e.contains("not strictly convex")));
}

/// Many unsafe sets and long trajectories: the work limit refuses what would take too long.
#[test]
fn the_work_limit_counts_goal_and_unsafe_vertices() {
    let mut c = load("rigid-object");
    let sets: Vec<Value> = (0..12_000)
        .map(|i| circle([10.0 + i as f64, 10.0], 0.3, 10))
        .collect();
    c["scenario"]["unsafe"] = Value::Array(sets);
    let (v, secs) = timed(&c);
    eprintln!("12,000 unsafe decagons: {v:?} in {secs:.2} s");
    assert!(
        matches!(&v, Verdict::Unreadable(e) if e.contains("limits exceeded")),
        "{v:?}"
    );
}

/// Many short trajectories: each costs its exact LMIs (a quadrotor's ~13 ms), so the work
/// limit counts trajectories too (10,000 took 137 s of CPU before it did).
#[test]
fn the_work_limit_counts_each_trajectorys_exact_lmis() {
    for (name, n, refused) in [
        ("quadrotor-2d", 10_000, true),
        ("rigid-object", 10_000, true),
        ("rigid-object", 500, false),
    ] {
        let mut c = load(name);
        let mut t = c["trajectories"][0].clone();
        t["q"] = json!(t["q"].as_array().unwrap()[..2]);
        t["omega"] = json!(t["omega"].as_array().unwrap()[..1]);
        t["goal_step"] = json!(1);
        c["trajectories"] = Value::Array(
            (0..n)
                .map(|i| {
                    let mut u = t.clone();
                    u["id"] = json!(i);
                    u
                })
                .collect(),
        );
        c["candidates_considered"] = json!(n);
        let (v, secs) = timed(&c);
        eprintln!("{n} short {name} trajectories: {v:?} in {secs:.2} s");
        let limit = matches!(&v, Verdict::Unreadable(e) if e.contains("limits exceeded"));
        assert_eq!(limit, refused, "{name} × {n}: {v:?}");
    }
}
