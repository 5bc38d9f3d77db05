//! The quadrotor with an Init over start velocities (the shipped `quadrotor-velocity`, DESIGN.md
//! §2 "Init in p dimensions"): the checker's own `Π` has the drag columns
//! `e_Ẋ − μ e_Ẍ + μ² e_X⃛` (module `offsets`), so the shipped certificate is valid and a
//! certificate that states its ellipsoids as if `Π` were 0/1, or moves a start velocity
//! without its drag terms, is rejected for that reason.
use playsafe_check::{check_str, CheckOptions, Verdict};
use serde_json::{json, Value};
use std::path::Path;

fn cert() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../certificates/quadrotor-velocity.cert.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn check(c: &Value) -> Verdict {
    check_str(&c.to_string(), &CheckOptions::default())
}

/// The certificate cut to its first trajectory: every per-trajectory check still runs (the
/// cover, checked last, would fail), at a tenth of the cost.
fn one(c: &Value) -> Value {
    let mut c = c.clone();
    let t = c["trajectories"][0].clone();
    c["trajectories"] = json!([t]);
    c
}

#[track_caller]
fn expect_invalid(c: &Value, words: &[&str]) {
    match check(c) {
        Verdict::Invalid(e) if words.iter().all(|w| e.contains(w)) => eprintln!("ok: {e}"),
        v => panic!("expected invalid with {words:?}, got {v:?}"),
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn the_shipped_velocity_certificate_is_valid_and_its_drag_columns_are_binding() {
    let c = cert();
    assert_eq!(c["scenario"]["init"]["vary"], json!([0, 1, 3, 4]));
    assert!(c["trajectories"].as_array().unwrap().len() >= 10);
    let v = check(&c);
    assert!(matches!(v, Verdict::Valid(_)), "{v:?}");
    // One trajectory alone passes every trajectory check and fails only the cover.
    expect_invalid(&one(&c), &["cover"]);

    // The ellipsoid stated with a 0/1 Π (P's X, Y, Ẋ, Ẏ block over r0²): not the proved set.
    let mut naive = one(&c);
    let t = &naive["trajectories"][0];
    let r2 = f(&t["r0"]) * f(&t["r0"]);
    let m: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| f(&t["P"][i][j]) / r2).collect())
        .collect();
    naive["trajectories"][0]["ellipse"]["m"] = json!(m);
    expect_invalid(&naive, &["trajectory 0", "ellipse.m", "ΠᵀPΠ / r0²"]);

    // A start velocity moved by 0.5 in q*_0 and init_offset alike, but not its drag terms
    // Ẍ, X⃛: the recorded start is no longer Ξ⁻¹(x0(d_i), z0) (ε = (−μ, μ²)·0.5 there).
    let mut moved = one(&c);
    let t = &mut moved["trajectories"][0];
    let v0 = f(&t["init_offset"][2]);
    let v1 = if v0 > 0.0 { v0 - 0.5 } else { v0 + 0.5 };
    t["init_offset"][2] = json!(v1);
    t["ellipse"]["center"][2] = json!(v1);
    t["q"][0][2] = json!(v1);
    expect_invalid(&moved, &["trajectory 0", "is not Ξ⁻¹", "‖ε‖_P"]);

    // The start velocity of q*_0 must equal the offset exactly (the column's lead).
    let mut off = one(&c);
    let q = f(&off["trajectories"][0]["q"][0][3]);
    off["trajectories"][0]["q"][0][3] = json!(q + 1e-9);
    expect_invalid(&off, &["q_0[3] = ", "≠ init_offset[3]", "must be exact"]);

    // θ has no column: an Init over it is refused with the rule.
    let mut theta = c.clone();
    theta["scenario"]["init"]["vary"] = json!([0, 1, 2, 4]);
    expect_invalid(&theta, &["init.vary [0, 1, 2, 4]", "among {0, 1, 3, 4}"]);
}
