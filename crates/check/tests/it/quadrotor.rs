//! The planar quadrotor (DESIGN.md §3, issue 6): a small certificate built here — hover (or a
//! gentle constant-snap push) from a tiny Init disk into a Goal disk around it — checks valid,
//! and its mutations are rejected for the right reason; random edits never panic.
use nalgebra::{DMatrix, SymmetricEigen};
use playsafe_check::{check_str, CheckOptions, Verdict};
use proptest::prelude::*;
use serde_json::{json, Value};

const HOVER_THETA: f64 = 0.020384535910188902; // atan2(0.2, 9.81)
const HOVER_THRUST: f64 = 9.812038524180386; // ‖(−0.2, 9.81)‖
const H: f64 = 0.02;
const STEPS: usize = 5;

/// The per-axis gain of the 4-chain `(p, v, a, j)' = (v, a, j, ω)`: poles −1, −1.5, −2, −2.5,
/// i.e. `s⁴ + 7 s³ + 17.75 s² + 19.25 s + 7.5`.
const K4: [f64; 4] = [-7.5, -19.25, -17.75, -7.0];

/// `P4` with `Acl4ᵀ P4 + P4 Acl4 = −I` (Kronecker solve), exactly symmetric.
fn lyapunov() -> DMatrix<f64> {
    let mut acl = DMatrix::<f64>::zeros(4, 4);
    for i in 0..3 {
        acl[(i, i + 1)] = 1.0;
    }
    for j in 0..4 {
        acl[(3, j)] = K4[j];
    }
    let at = acl.transpose();
    let id = DMatrix::<f64>::identity(4, 4);
    let m = id.kronecker(&at) + at.kronecker(&id);
    let rhs = -DMatrix::<f64>::identity(4, 4).reshape_generic(nalgebra::Dyn(16), nalgebra::Dyn(1));
    let x = m.lu().solve(&rhs).unwrap();
    let p = x.reshape_generic(nalgebra::Dyn(4), nalgebra::Dyn(4));
    DMatrix::from_fn(4, 4, |i, j| (p[(i, j)] + p[(j, i)]) / 2.0)
}

fn rows(m: &DMatrix<f64>) -> Value {
    json!((0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<_>>())
        .collect::<Vec<_>>())
}

fn lmax(m: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new(m.clone()).eigenvalues.max()
}

/// The nominal from hover at the origin, with `Ẍ(0) = acc` (`acc ≠ 0` is not hover: then
/// `q*_0` differs from `Ξ⁻¹(x0, z0)` by `ε = −acc` in `Ẍ`), under the constant snap
/// `ω = (w, 0)`: `X = acc t²/2 + w t⁴/24`, … (exact for the chain).
fn nominal(w: f64, acc: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let q = (0..=STEPS)
        .map(|k| {
            let t = k as f64 * H;
            let x = [
                acc * t * t / 2.0 + w * t.powi(4) / 24.0,
                acc * t + w * t.powi(3) / 6.0,
                acc + w * t * t / 2.0,
                w * t,
            ];
            vec![x[0], 0.0, x[1], 0.0, x[2], 0.0, x[3], 0.0]
        })
        .collect();
    (q, vec![vec![w, 0.0]; STEPS])
}

fn cert(w: f64) -> Value {
    cert_with(w, 0.0)
}

/// The certificate: K, P interleaved from the per-axis chain, α a quarter of the decay P
/// allows, σ's and r0 from P⁻¹ with a relative margin of 1e-6.
fn cert_with(w: f64, acc: f64) -> Value {
    let p4 = lyapunov();
    let mut p = DMatrix::<f64>::zeros(8, 8);
    let mut k = DMatrix::<f64>::zeros(2, 8);
    for ax in 0..2 {
        for i in 0..4 {
            k[(ax, 2 * i + ax)] = K4[i];
            for j in 0..4 {
                p[(2 * i + ax, 2 * j + ax)] = p4[(i, j)];
            }
        }
    }
    let pinv = p.clone().try_inverse().unwrap();
    // −(AclᵀP + PAcl) = I, so 2αP ⪯ I/2 leaves room for rounding.
    let alpha = 0.25 / lmax(&p);
    let margin = 1.0 + 1e-6;
    let c = DMatrix::from_fn(2, 8, |i, j| f64::from(u8::from(i == j)));
    let sigma_y = lmax(&(&c * &pinv * c.transpose())).sqrt() * margin;
    let sigma_u = lmax(&(&k * &pinv * k.transpose())).sqrt() * margin;
    let sigma_q: Vec<f64> = (0..8).map(|i| pinv[(i, i)].sqrt() * margin).collect();
    // The covered ellipse must hold the cell [−0.01, 0.01]², i.e. its corners.
    let v = [0.01, 0.01];
    let r0 = (p[(0, 0)] * v[0] * v[0] + 2.0 * p[(0, 1)] * v[0] * v[1] + p[(1, 1)] * v[1] * v[1])
        .sqrt()
        * margin;
    let (q, omega) = nominal(w, acc);
    let em = |i: usize, j: usize| p[(i, j)] / (r0 * r0) * (1.0 + 1e-12);
    json!({
        "format": "playsafe-cert/1",
        "generator": {"program": "tests/quadrotor.rs", "version": "0", "options": ""},
        "scenario": {
            "name": "quadrotor-hover",
            "plant": {"kind": "quadrotor-2d", "mass": 1.0, "gravity": 9.81, "drag": 0.1, "wind": [2.0, 0.0]},
            "h": H,
            "t_max": 1.0,
            "init": {
                "vary": [0, 1],
                "domain": {"shape": "disk", "center": [0.0, 0.0], "radius": 0.01},
                "base_state": [0.0, 0.0, HOVER_THETA, 0.0, 0.0, 0.0],
                "extension": [HOVER_THRUST, 0.0]
            },
            "goal": {"shape": "disk", "center": [0.0, 0.0], "radius": 0.5},
            "unsafe": [{"shape": "disk", "center": [10.0, 10.0], "radius": 1.0}],
            "input": {"kind": "box", "lower": [1.962, -10.0], "upper": [19.62, 10.0]}
        },
        "trajectories": [{
            "id": 0,
            "source": {"file": "none.mcap", "sha256": "", "episode": 0, "kind": "planner", "name": "test"},
            "init_offset": [0.0, 0.0],
            "q": q,
            "omega": omega,
            "goal_step": STEPS,
            "K": rows(&k),
            "P": rows(&p),
            "alpha": alpha,
            "r0": r0,
            "sigma_y": sigma_y,
            "sigma_u": sigma_u,
            "sigma_q": sigma_q,
            // m = ΠᵀPΠ / r0², a relative 1e-12 inside (as the synthesis writes it).
            "ellipse": {"center": [0.0, 0.0], "m": [[em(0, 0), em(0, 1)], [em(1, 0), em(1, 1)]]}
        }],
        "candidates_considered": 1,
        "coverage": {
            "covered_fraction": 1.0,
            "complete": true,
            "cells": [{"lower": [-0.01, -0.01], "upper": [0.01, 0.01], "verdict": "covered", "trajectory": 0}]
        }
    })
}

fn check(c: &Value) -> Verdict {
    check_str(&c.to_string(), &CheckOptions::default())
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

#[track_caller]
fn expect_invalid(c: &Value, words: &[&str]) {
    match check(c) {
        Verdict::Invalid(e) if words.iter().all(|w| e.contains(w)) => eprintln!("ok: {e}"),
        v => panic!("expected invalid with {words:?}, got {v:?}"),
    }
}

#[test]
fn hover_and_a_gentle_push_are_valid() {
    assert!(matches!(check(&cert(0.0)), Verdict::Valid(_)));
    assert!(matches!(check(&cert(1.0)), Verdict::Valid(_)));
    assert!(matches!(check(&cert(-3.0)), Verdict::Valid(_)));
    // The tube's thrust band reaches below 9.8 (the premise of the thrust mutation below).
    let c = cert(0.0);
    let t = &c["trajectories"][0];
    let dev = f(&t["r0"]) * f(&t["sigma_q"][5]);
    eprintln!("{}", serde_json::to_string(t).unwrap());
    assert!(HOVER_THRUST - dev < 9.8, "{dev}");
}

#[test]
fn the_input_bands_are_checked_along_the_tube() {
    let base = cert(0.0);
    // The thrust band's lower end just below the hover thrust: the tube's box leaves it.
    let mut c = base.clone();
    c["scenario"]["input"]["lower"][0] = json!(9.8);
    expect_invalid(
        &c,
        &[
            "thrust u1 ∈ [",
            "leaves [9.8, 19.62] inside the tube at step 0",
        ],
    );
    // The upper end just above it.
    let mut c = base.clone();
    c["scenario"]["input"]["upper"][0] = json!(9.82);
    expect_invalid(&c, &["thrust u1", "leaves [1.962, 9.82]"]);
    // A tiny u2 band.
    let mut c = base.clone();
    c["scenario"]["input"]["lower"][1] = json!(-1e-6);
    c["scenario"]["input"]["upper"][1] = json!(1e-6);
    expect_invalid(
        &c,
        &[
            "u2 ∈ [",
            "leaves [-0.000001, 0.000001] inside the tube at step 0",
        ],
    );
    // The feedback's share of ω, |K e| ≤ r σ_u ≈ 0.5, is ≈ ±0.05 of u2 (the rest of the tube
    // only ≈ ±0.003): a band of ±0.03 fails.
    let mut c = base.clone();
    c["scenario"]["input"]["lower"][1] = json!(-0.03);
    c["scenario"]["input"]["upper"][1] = json!(0.03);
    expect_invalid(&c, &["u2 ∈ [", "leaves [-0.03, 0.03]"]);
    // The nominal ω enters Υ: a band that holds the hover tube (|u2| ≤ 0.054) fails under
    // the push (u2 ≈ −ω/g ≈ −0.1 plus the tube).
    let mut c = base.clone();
    c["scenario"]["input"]["lower"][1] = json!(-0.06);
    c["scenario"]["input"]["upper"][1] = json!(0.06);
    assert!(matches!(check(&c), Verdict::Valid(_)));
    let mut c = cert(1.0);
    c["scenario"]["input"]["lower"][1] = json!(-0.06);
    c["scenario"]["input"]["upper"][1] = json!(0.06);
    expect_invalid(
        &c,
        &["u2 ∈ [", "leaves [-0.06, 0.06] inside the tube at step 0"],
    );
    // Malformed bands.
    for (lower, upper) in [
        (json!([0.0, -10.0]), json!([19.62, 10.0])),
        (json!([-1.0, -10.0]), json!([19.62, 10.0])),
        (json!([20.0, -10.0]), json!([19.62, 10.0])),
        (json!([1.962, 10.0]), json!([19.62, -10.0])),
        (json!([1.962]), json!([19.62])),
    ] {
        let mut c = base.clone();
        c["scenario"]["input"] = json!({"kind": "box", "lower": lower, "upper": upper});
        expect_invalid(&c, &["0 < l1 < h1"]);
    }
    let mut c = base.clone();
    c["scenario"]["input"] = json!({"kind": "norm", "max": 20.0});
    expect_invalid(&c, &["norm unsupported for quadrotor-2d"]);
}

#[test]
fn sigma_q_is_required_and_verified() {
    let base = cert(0.0);
    for i in [0, 3, 4, 7] {
        let mut c = base.clone();
        let s = &mut c["trajectories"][0]["sigma_q"][i];
        *s = json!(f(s) * (1.0 - 1e-4));
        expect_invalid(&c, &[&format!("σ_q[{i}] = "), "too small"]);
    }
    let mut c = base.clone();
    c["trajectories"][0]
        .as_object_mut()
        .unwrap()
        .remove("sigma_q");
    expect_invalid(&c, &["sigma_q has 0 entries: quadrotor-2d needs 8"]);
    let mut c = base.clone();
    c["trajectories"][0]["sigma_q"]
        .as_array_mut()
        .unwrap()
        .pop();
    expect_invalid(&c, &["sigma_q has 7 entries"]);
    let mut c = base.clone();
    c["trajectories"][0]["sigma_q"][2] = json!(-1.0);
    expect_invalid(&c, &["σ_q ≥ 0"]);
    // σ_q on a rigid-object certificate.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../certificates/rigid-object.cert.json");
    let mut c: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert!(matches!(check(&c), Verdict::Valid(_)));
    c["trajectories"][0]["sigma_q"] = json!([1.0, 1.0, 1.0, 1.0]);
    expect_invalid(
        &c,
        &["sigma_q has 4 entries: it must be absent for rigid-object"],
    );
    c["trajectories"][0]["sigma_q"] = json!([]);
    assert!(matches!(check(&c), Verdict::Valid(_)));
}

#[test]
fn the_initial_state_is_checked() {
    let base = cert(0.0);
    let set = |path: &[&str], idx: usize, v: Value| {
        let mut c = base.clone();
        let mut x = &mut c["scenario"]["init"];
        for p in path {
            x = &mut x[*p];
        }
        x[idx] = v;
        c
    };
    expect_invalid(
        &set(&["base_state"], 2, json!(100.0)),
        &["θ = 100 outside |θ| ≤ 4"],
    );
    expect_invalid(&set(&["base_state"], 2, json!(-4.5)), &["outside |θ| ≤ 4"]);
    // A θ in range but far from hover: q*_0 is no longer Ξ⁻¹(x0, z0).
    expect_invalid(
        &set(&["base_state"], 2, json!(3.9)),
        &["is not Ξ⁻¹", "‖ε‖_P"],
    );
    expect_invalid(&set(&["base_state"], 3, json!(0.01)), &["is not Ξ⁻¹"]);
    expect_invalid(&set(&["extension"], 1, json!(0.1)), &["is not Ξ⁻¹"]);
    for u1 in [0.0, -1.0, -HOVER_THRUST] {
        expect_invalid(
            &set(&["extension"], 0, json!(u1)),
            &["u1", "must be positive"],
        );
    }
    // A tiny mismatch ε (1e-9 in Ẍ) only widens the tube: still valid.
    let mut c = base.clone();
    c["trajectories"][0]["q"][0][4] = json!(1e-9);
    assert!(matches!(check(&c), Verdict::Valid(_)));
    // A position must match exactly.
    let mut c = base.clone();
    c["trajectories"][0]["q"][0][1] = json!(1e-12);
    expect_invalid(&c, &["q_0[1] = ", "must be exact"]);
    // Shapes of the scenario's init.
    let mut c = base.clone();
    c["scenario"]["init"]["extension"] = json!([HOVER_THRUST]);
    expect_invalid(&c, &["extension 1 (plant needs 2)"]);
    let mut c = base.clone();
    c["scenario"]["init"]["base_state"] = json!([0.0, 0.0, HOVER_THETA, 0.0]);
    expect_invalid(&c, &["base_state has 4 entries (plant has 6)"]);
    for vary in [
        json!([0, 2]),
        json!([0, 0]),
        json!([1]),
        json!([3, 5]),
        json!([0, 1, 3, 4, 3]),
    ] {
        let mut c = base.clone();
        c["scenario"]["init"]["vary"] = vary;
        expect_invalid(&c, &["init.vary", "among {0, 1, 3, 4}"]);
    }
    // vary = [1, 0]: the offsets are (Y, X); the nominal at the origin is still consistent.
    let mut c = base.clone();
    c["scenario"]["init"]["vary"] = json!([1, 0]);
    assert!(matches!(check(&c), Verdict::Valid(_)));
}

#[test]
fn the_initial_mismatch_widens_the_tube() {
    // A Goal just wide enough for the tube from r0 (it shrinks from there).
    let tight = |mut c: Value| {
        let t = &c["trajectories"][0];
        let radius = f(&t["r0"]) * f(&t["sigma_y"]) * (1.0 + 1e-6);
        c["scenario"]["goal"]["radius"] = json!(radius);
        c
    };
    assert!(matches!(check(&tight(cert(0.0))), Verdict::Valid(_)));
    // q*_0 with Ẍ = 1e-9: ‖ε‖_P ≈ 1.7e-9 is less than the tube's shrinking, still valid.
    assert!(matches!(
        check(&tight(cert_with(0.0, 1e-9))),
        Verdict::Valid(_)
    ));
    // Ẍ = 4e-4 (a consistent nominal, no defects): ‖ε‖_P ≈ 7e-4 < 1e-3 is accepted as a
    // mismatch, but the radius r0 + ‖ε‖_P no longer fits the Goal.
    expect_invalid(&tight(cert_with(0.0, 4e-4)), &["not inside Goal"]);
    assert!(matches!(check(&cert_with(0.0, 4e-4)), Verdict::Valid(_)));
    // Ẍ = 1e-3: ‖ε‖_P ≈ 1.7e-3 is rejected as a wrong q_0.
    expect_invalid(&cert_with(0.0, 1e-3), &["is not Ξ⁻¹", "‖ε‖_P ≤ 1.7"]);
}

#[test]
fn plant_tube_and_goal_mutations_are_rejected() {
    let base = cert(1.0);
    let m = |fun: &dyn Fn(&mut Value)| {
        let mut c = base.clone();
        fun(&mut c);
        c
    };
    for (key, val, words) in [
        ("drag", json!(-0.1), "drag ≥ 0"),
        ("mass", json!(0.0), "mass > 0"),
        ("gravity", json!(-9.81), "gravity > 0"),
        ("wind", json!([2.0]), "wind"),
        ("wind", json!("east"), "wind"),
        ("mass", json!("one"), "\"mass\" missing"),
    ] {
        expect_invalid(&m(&|c| c["scenario"]["plant"][key] = val.clone()), &[words]);
    }
    expect_invalid(
        &m(&|c| {
            c["scenario"]["plant"]
                .as_object_mut()
                .unwrap()
                .remove("wind");
        }),
        &["\"wind\" missing"],
    );
    expect_invalid(
        &m(&|c| c["scenario"]["plant"]["bias"] = json!(1.0)),
        &["unknown plant parameter \"bias\""],
    );
    // A different wind or drag: q*_0 is no longer Ξ⁻¹(x0, z0).
    expect_invalid(
        &m(&|c| c["scenario"]["plant"]["wind"] = json!([2.5, 0.0])),
        &["is not Ξ⁻¹"],
    );
    // The chain's B: ω entering the wrong axis shows as a defect.
    expect_invalid(
        &m(&|c| c["trajectories"][0]["omega"][2] = json!([0.0, 1.0])),
        &["defect at step 2"],
    );
    expect_invalid(
        &m(&|c| {
            let x = &mut c["trajectories"][0]["q"][3][6];
            *x = json!(f(x) + 1e-2);
        }),
        &["defect at step 2"],
    );
    // K changed: the decay LMI fails.
    expect_invalid(
        &m(&|c| c["trajectories"][0]["K"][0][6] = json!(-1.0)),
        &["decay LMI"],
    );
    expect_invalid(
        &m(&|c| {
            let a = &mut c["trajectories"][0]["alpha"];
            *a = json!(f(a) * 10.0);
        }),
        &["decay LMI"],
    );
    expect_invalid(
        &m(&|c| {
            let s = &mut c["trajectories"][0]["sigma_y"];
            *s = json!(f(s) * 0.999);
        }),
        &["σ_y", "too small"],
    );
    expect_invalid(
        &m(&|c| {
            let s = &mut c["trajectories"][0]["sigma_u"];
            *s = json!(f(s) * 0.999);
        }),
        &["σ_u", "too small"],
    );
    // Shapes for N = 8.
    expect_invalid(
        &m(&|c| {
            c["trajectories"][0]["P"].as_array_mut().unwrap().pop();
        }),
        &["shape: K must be 2×8 and P 8×8"],
    );
    expect_invalid(
        &m(&|c| {
            c["trajectories"][0]["q"][1].as_array_mut().unwrap().pop();
        }),
        &["need goal_step+1 of length 8"],
    );
    // Unsafe on the path, the goal too small, the goal elsewhere.
    expect_invalid(
        &m(&|c| {
            c["scenario"]["unsafe"] =
                json!([{"shape": "disk", "center": [0.005, 0.0], "radius": 0.001}])
        }),
        &["meets unsafe[0]"],
    );
    let t = &base["trajectories"][0];
    let half = 0.5 * f(&t["r0"]) * f(&t["sigma_y"]);
    expect_invalid(
        &m(&|c| c["scenario"]["goal"]["radius"] = json!(half)),
        &["not inside Goal"],
    );
    expect_invalid(
        &m(&|c| c["scenario"]["goal"]["center"] = json!([1.0, 0.0])),
        &["not inside Goal"],
    );
    // Coverage uses P[0..2][0..2]: r0 too small for the cell (the stated ellipse scaled
    // with it, so that the cover is what fails).
    expect_invalid(
        &m(&|c| {
            let t = &mut c["trajectories"][0];
            t["r0"] = json!(f(&t["r0"]) * 0.99);
            for i in 0..2 {
                t["ellipse"]["m"][i][i] = json!(f(&t["ellipse"]["m"][i][i]) / (0.99 * 0.99));
            }
        }),
        &["coverage: vertex"],
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn random_edits_of_a_quadrotor_certificate_never_panic(pos in 0usize..1_000_000, len in 0usize..40, junk in "[-0-9eE.,:\\[\\]{}\" a-z]{0,12}") {
        static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
        let text = TEXT.get_or_init(|| serde_json::to_string_pretty(&cert(1.0)).unwrap());
        let mut a = (pos % text.len()).min(text.len());
        while !text.is_char_boundary(a) { a -= 1; }
        let mut b = (a + len).min(text.len());
        while !text.is_char_boundary(b) { b -= 1; }
        let edited = format!("{}{}{}", &text[..a], junk, &text[b..]);
        let v = check_str(&edited, &CheckOptions::default());
        if edited == *text {
            prop_assert!(matches!(v, Verdict::Valid(_)));
        }
    }

    #[test]
    fn random_plant_states_never_panic(theta in -1e3..1e3f64, u1 in -1e3..1e3f64, du1 in -1e3..1e3f64, spin in -1e3..1e3f64, mass in 1e-12..1e12f64) {
        let mut c = cert(1.0);
        c["scenario"]["init"]["base_state"][2] = json!(theta);
        c["scenario"]["init"]["base_state"][5] = json!(spin);
        c["scenario"]["init"]["extension"] = json!([u1, du1]);
        c["scenario"]["plant"]["mass"] = json!(mass);
        prop_assert!(!matches!(check(&c), Verdict::Valid(_)) || (theta - HOVER_THETA).abs() < 1e-6);
    }
}

/// The synthesis' quadrotor certificate, once it ships: valid, and the band and σ_q
/// mutations above are rejected on it too.
#[test]
fn the_shipped_quadrotor_certificate_if_present() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../certificates/quadrotor-2d.cert.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!("{} absent: skipped", path.display());
        return;
    };
    assert!(matches!(
        check_str(&text, &CheckOptions::default()),
        Verdict::Valid(_)
    ));
    let base: Value = serde_json::from_str(&text).unwrap();
    let m = |fun: &dyn Fn(&mut Value)| {
        let mut c = base.clone();
        fun(&mut c);
        c
    };
    expect_invalid(
        &m(&|c| c["scenario"]["input"]["lower"][0] = json!(9.8)),
        &["thrust u1 ∈ [", "inside the tube at step 0"],
    );
    expect_invalid(
        &m(&|c| {
            c["scenario"]["input"]["lower"][1] = json!(-1e-6);
            c["scenario"]["input"]["upper"][1] = json!(1e-6);
        }),
        &["u2 ∈ [", "inside the tube at step 0"],
    );
    expect_invalid(
        &m(&|c| {
            c["trajectories"][0]
                .as_object_mut()
                .unwrap()
                .remove("sigma_q");
        }),
        &["sigma_q has 0 entries"],
    );
    expect_invalid(
        &m(&|c| {
            let s = &mut c["trajectories"][0]["sigma_q"][6];
            *s = json!(f(s) * (1.0 - 1e-4));
        }),
        &["σ_q[6]", "too small"],
    );
    expect_invalid(
        &m(&|c| c["scenario"]["init"]["base_state"][2] = json!(0.5)),
        &["is not Ξ⁻¹"],
    );
}
