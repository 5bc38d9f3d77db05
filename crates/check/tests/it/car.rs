//! The car (kinematic bicycle through flatness, issue 21): its core is the double integrator
//! per axis, so a valid certificate is built here by hand — a straight line (or a gentle curve)
//! from a tiny Init disk into a Goal disk around its end — and its mutations are rejected for
//! the right reason: the speed band, the acceleration and steering bands along the tube, the
//! start, the plant parameters and the input bound; random edits never panic.
use playsafe_check::{check_str, CheckOptions, ScenarioBound, ScenarioSource, Verdict};
use proptest::prelude::*;
use serde_json::{json, Value};

const H: f64 = 0.02;
/// The per-axis gain on `(p, ṗ)`: poles −1, −2 (`s² + 3s + 2`).
const K2: [f64; 2] = [-2.0, -3.0];
/// The per-axis `P` with `AclᵀP + PAcl = −I` for `Acl = [0 1; −2 −3]`: exact in binary.
const P2: [[f64; 2]; 2] = [[1.25, 0.25], [0.25, 0.25]];
/// Its inverse `[1 −1; −1 5]`: `σ_q = (1, 1, √5, √5)`, `σ_y = 1`, `σ_u² = k P⁻¹ kᵀ = 37`.
const SIGMA_Q: [f64; 2] = [1.0, 2.23606797749979];
const SIGMA_U2: f64 = 37.0;

/// A nominal at constant core input `acc` from the origin with velocity `(v, 0)`:
/// `q_k = (v t + acc_x t²/2, acc_y t²/2, v + acc_x t, acc_y t)` (exact for the chain).
struct Nominal {
    v: f64,
    acc: [f64; 2],
    steps: usize,
}

const STRAIGHT: Nominal = Nominal {
    v: 1.0,
    acc: [0.0, 0.0],
    steps: 10,
};

fn cert(n: &Nominal) -> Value {
    let mut p = [[0.0; 4]; 4];
    let mut k = [[0.0; 4]; 2];
    for ax in 0..2 {
        for i in 0..2 {
            k[ax][2 * i + ax] = K2[i];
            for j in 0..2 {
                p[2 * i + ax][2 * j + ax] = P2[i][j];
            }
        }
    }
    // −(AclᵀP + PAcl) = I and λmax(P) < 1.31, so 2αP ⪯ I/2 leaves room.
    let alpha = 0.25 / 1.31;
    let margin = 1.0 + 1e-6;
    let sigma_q: Vec<f64> = [0, 0, 1, 1].iter().map(|&i| SIGMA_Q[i] * margin).collect();
    // The covered ellipse holds the cell [−0.01, 0.01]² (its corners).
    let r0 = (2.0 * P2[0][0] * 1e-4f64).sqrt() * margin;
    let q: Vec<Vec<f64>> = (0..=n.steps)
        .map(|s| {
            let t = s as f64 * H;
            vec![
                n.v * t + n.acc[0] * t * t / 2.0,
                n.acc[1] * t * t / 2.0,
                n.v + n.acc[0] * t,
                n.acc[1] * t,
            ]
        })
        .collect();
    let end = [q[n.steps][0], q[n.steps][1]];
    let em = p[0][0] / (r0 * r0) * (1.0 + 1e-12);
    json!({
        "format": "playsafe-cert/1",
        "generator": {"program": "tests/car.rs", "version": "0", "options": ""},
        "scenario": {
            "name": "car-straight",
            "plant": {"kind": "car", "wheelbase": 0.5, "speed": [0.5, 2.0]},
            "h": H,
            "t_max": 2.0,
            "init": {
                "vary": [0, 1],
                "domain": {"shape": "disk", "center": [0.0, 0.0], "radius": 0.01},
                "base_state": [0.0, 0.0, 0.0, n.v],
                "extension": []
            },
            "goal": {"shape": "disk", "center": end, "radius": 0.5},
            "unsafe": [{"shape": "polygon", "vertices": [[0.3, 0.2], [0.6, 0.2], [0.6, 0.5], [0.3, 0.5]]}],
            "input": {"kind": "box", "lower": [-1.0, -0.5], "upper": [1.0, 0.5]}
        },
        "trajectories": [{
            "id": 0,
            "source": {"file": "none.mcap", "sha256": "", "episode": 0, "kind": "planner", "name": "test"},
            "init_offset": [0.0, 0.0],
            "q": q,
            "omega": vec![n.acc; n.steps],
            "goal_step": n.steps,
            "K": k,
            "P": p,
            "alpha": alpha,
            "r0": r0,
            "sigma_y": margin,
            "sigma_u": SIGMA_U2.sqrt() * margin,
            "sigma_q": sigma_q,
            "ellipse": {"center": [0.0, 0.0], "m": [[em, 0.0], [0.0, em]]}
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

#[track_caller]
fn expect_valid(c: &Value) {
    let v = check(c);
    assert!(matches!(v, Verdict::Valid(_)), "{v:?}");
}

#[track_caller]
fn expect_invalid(c: &Value, words: &[&str]) {
    match check(c) {
        Verdict::Invalid(e) if words.iter().all(|w| e.contains(w)) => eprintln!("ok: {e}"),
        v => panic!("expected invalid with {words:?}, got {v:?}"),
    }
}

fn with(c: &Value, fun: impl Fn(&mut Value)) -> Value {
    let mut c = c.clone();
    fun(&mut c);
    c
}

#[test]
fn a_straight_line_and_a_gentle_curve_are_valid() {
    expect_valid(&cert(&STRAIGHT));
    // Lateral acceleration 0.5 at speed 1: tan δ ≈ L a_lat / v² = 0.25 < tan 0.5 ≈ 0.546.
    expect_valid(&cert(&Nominal {
        acc: [0.0, 0.5],
        ..STRAIGHT
    }));
    // Slowing down at 0.5 m/s² for 1.2 s, to 0.4 m/s: valid under a band down to 0.3.
    let slow = Nominal {
        v: 1.0,
        acc: [-0.5, 0.0],
        steps: 60,
    };
    expect_valid(&with(&cert(&slow), |c| {
        c["scenario"]["plant"]["speed"] = json!([0.3, 2.0])
    }));
    // Heading along −Y at speed 1.5: q*_0 = (0, 0, 1.5 cos θ, 1.5 sin θ) to within ε.
    let th = -std::f64::consts::FRAC_PI_2;
    let mut c = cert(&STRAIGHT);
    c["scenario"]["init"]["base_state"] = json!([0.0, 0.0, th, 1.5]);
    let n = c["trajectories"][0]["q"].as_array().unwrap().len();
    for k in 0..n {
        let t = k as f64 * H;
        c["trajectories"][0]["q"][k] = json!([0.0, -1.5 * t, 0.0, -1.5]);
    }
    c["scenario"]["goal"]["center"] = json!([0.0, -1.5 * (n - 1) as f64 * H]);
    c["scenario"]["unsafe"] = json!([]);
    expect_valid(&c);
}

#[test]
fn the_speed_band_holds_along_the_tube() {
    // Slowing down to 0.4 m/s: the tube leaves v_min = 0.5 before the nominal does
    // (the tube's speed deviation is ≈ r σ_q ≈ 0.035).
    let slow = Nominal {
        v: 1.0,
        acc: [-0.5, 0.0],
        steps: 60,
    };
    let c = cert(&slow);
    match check(&c) {
        Verdict::Invalid(e) => {
            assert!(
                e.starts_with("trajectory 0: speed s ∈ [") && e.contains("leaves [0.5, 2]"),
                "{e}"
            );
            let step: usize = e
                .split("inside the tube at step ")
                .nth(1)
                .and_then(|s| s.split(' ').next())
                .unwrap()
                .parse()
                .unwrap();
            // The nominal speed 1 − 0.01 k reaches 0.5 + 0.035 at k ≈ 46.
            assert!((40..=47).contains(&step), "{e}");
        }
        v => panic!("{v:?}"),
    }
    // A band just below the nominal speed: the tube leaves it at once.
    expect_invalid(
        &with(&cert(&STRAIGHT), |c| {
            c["scenario"]["plant"]["speed"] = json!([0.99, 2.0])
        }),
        &[
            "speed s ∈ [",
            "leaves [0.99, 2] inside the tube at step 0 (t = 0.000 s)",
        ],
    );
    expect_invalid(
        &with(&cert(&STRAIGHT), |c| {
            c["scenario"]["plant"]["speed"] = json!([0.5, 1.01])
        }),
        &["speed s ∈ [", "leaves [0.5, 1.01]"],
    );
}

#[test]
fn the_steering_and_acceleration_bands_hold_along_the_tube() {
    // Lateral acceleration 1.2 at speed 1: tan δ ≈ 0.6 > tan 0.5.
    let sharp = cert(&Nominal {
        acc: [0.0, 1.2],
        ..STRAIGHT
    });
    expect_invalid(
        &sharp,
        &[
            "steering tan δ ∈ [",
            "leaves [-0.546302489843",
            "(inside tan of δ ∈ [-0.5, 0.5]) inside the tube at step 0",
        ],
    );
    // A wider steering band holds it.
    expect_valid(&with(&sharp, |c| {
        c["scenario"]["input"]["upper"][1] = json!(0.7);
        c["scenario"]["input"]["lower"][1] = json!(-0.7);
    }));
    // The feedback alone needs |tan δ| ≲ 0.06: a band of ±0.03 rad fails on the straight line.
    expect_invalid(
        &with(&cert(&STRAIGHT), |c| {
            c["scenario"]["input"]["upper"][1] = json!(0.03);
            c["scenario"]["input"]["lower"][1] = json!(-0.03);
        }),
        &["steering tan δ ∈ [-0.0", "leaves [-0.030009"],
    );
    // Braking at 0.95 m/s² plus the feedback's ≈ 0.1 leaves a ≥ −1.
    expect_invalid(
        &cert(&Nominal {
            acc: [-0.95, 0.0],
            ..STRAIGHT
        }),
        &[
            "acceleration a ∈ [",
            "leaves [-1, 1] inside the tube at step 0",
        ],
    );
    // The feedback's share: a band of ±0.05 fails on the straight line.
    expect_invalid(
        &with(&cert(&STRAIGHT), |c| {
            c["scenario"]["input"]["upper"][0] = json!(0.05);
            c["scenario"]["input"]["lower"][0] = json!(-0.05);
        }),
        &["acceleration a ∈ [", "leaves [-0.05, 0.05]"],
    );
}

#[test]
fn the_input_bound_and_the_parameters_are_checked() {
    let base = cert(&STRAIGHT);
    expect_invalid(
        &with(&base, |c| {
            c["scenario"]["input"] = json!({"kind": "norm", "max": 1.0})
        }),
        &["input bound kind norm unsupported for car: give the box of the acceleration a and the steering angle δ"],
    );
    for (lower, upper) in [
        (json!([0.0, -0.5]), json!([1.0, 0.5])),
        (json!([-1.0, -0.5]), json!([-0.5, 0.5])),
        (json!([-1.0, 0.1]), json!([1.0, 0.5])),
        (json!([-1.0, -0.5]), json!([1.0, 1.6])),
        (json!([-1.0, -1.6]), json!([1.0, 0.5])),
        (json!([-1.0]), json!([1.0])),
    ] {
        expect_invalid(
            &with(&base, |c| {
                c["scenario"]["input"] = json!({"kind": "box", "lower": lower, "upper": upper})
            }),
            &["need [a_lo, δ_lo], [a_hi, δ_hi] with a_lo < 0 < a_hi and −π/2 < δ_lo < 0 < δ_hi < π/2"],
        );
    }
    for (key, val, words) in [
        ("wheelbase", json!(0.0), "wheelbase > 0"),
        ("wheelbase", json!(-0.5), "wheelbase > 0"),
        ("wheelbase", json!("long"), "\"wheelbase\" missing"),
        ("speed", json!([0.0, 2.0]), "0 < v_min < v_max"),
        ("speed", json!([2.0, 0.5]), "0 < v_min < v_max"),
        (
            "speed",
            json!([0.5]),
            "\"speed\" missing or not two numbers",
        ),
        ("speed", json!(1.0), "\"speed\" missing"),
        ("mass", json!(1.0), "unknown plant parameter \"mass\""),
    ] {
        expect_invalid(
            &with(&base, |c| c["scenario"]["plant"][key] = val.clone()),
            &[words],
        );
    }
    expect_invalid(
        &with(&base, |c| {
            c["scenario"]["plant"]
                .as_object_mut()
                .unwrap()
                .remove("speed");
        }),
        &["\"speed\" missing"],
    );
    // A sampled-data certificate is refused.
    expect_invalid(
        &with(
            &base,
            |c| c["sampled"] = json!({"period": H, "hold": "zero-order", "disturbance": 0.0, "state_error": 0.0, "grid": 4}),
        ),
        &["the car has no sampled-data certificate"],
    );
}

#[test]
fn the_start_and_sigma_q_are_checked() {
    let base = cert(&STRAIGHT);
    let init = |i: usize, v: Value| {
        with(&base, |c| {
            c["scenario"]["init"]["base_state"][i] = v.clone()
        })
    };
    expect_invalid(
        &init(3, json!(2.5)),
        &["init: speed v = 2.5 outside the speed band [0.5, 2]"],
    );
    expect_invalid(&init(3, json!(0.4)), &["outside the speed band"]);
    expect_invalid(
        &init(3, json!(0.0)),
        &["init: speed v = 0 must be positive (the car's flat map is singular at v = 0)"],
    );
    expect_invalid(&init(3, json!(-1.0)), &["must be positive"]);
    expect_invalid(&init(2, json!(5.0)), &["init: θ = 5 outside |θ| ≤ 4"]);
    // A heading or speed the nominal does not start with.
    expect_invalid(
        &init(2, json!(0.1)),
        &["is not T(x0(init_offset))", "‖ε‖_P"],
    );
    expect_invalid(&init(3, json!(1.1)), &["is not T(x0(init_offset))"]);
    // A rounding-size ε only widens the tube.
    expect_valid(&with(&base, |c| {
        c["trajectories"][0]["q"][0][3] = json!(1e-12)
    }));
    // Positions are exact.
    expect_invalid(
        &with(&base, |c| c["trajectories"][0]["q"][0][0] = json!(1e-12)),
        &["q_0[0] = ", "must be exact"],
    );
    for vary in [json!([0, 2]), json!([3, 1]), json!([0, 0])] {
        expect_invalid(
            &with(&base, |c| c["scenario"]["init"]["vary"] = vary.clone()),
            &["init.vary", "among {0, 1} (the positions X, Y)"],
        );
    }
    expect_invalid(
        &with(&base, |c| c["scenario"]["init"]["extension"] = json!([1.0])),
        &["extension 1 (must be empty)"],
    );
    expect_invalid(
        &with(&base, |c| {
            c["scenario"]["init"]["base_state"] = json!([0.0, 0.0, 0.0, 1.0, 0.0])
        }),
        &["base_state has 5 entries (plant has 4)"],
    );
    // σ_q is required, of length 4, and verified exactly.
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]
                .as_object_mut()
                .unwrap()
                .remove("sigma_q");
        }),
        &["sigma_q has 0 entries: car needs 4"],
    );
    for i in 0..4 {
        expect_invalid(
            &with(&base, |c| {
                let s = &mut c["trajectories"][0]["sigma_q"][i];
                *s = json!(s.as_f64().unwrap() * (1.0 - 1e-4));
            }),
            &[&format!("σ_q[{i}] = "), "too small"],
        );
    }
    // Shapes for N = 4.
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["q"][2]
                .as_array_mut()
                .unwrap()
                .push(json!(0.0));
        }),
        &["need goal_step+1 of length 4"],
    );
    // The chain: ω entering the wrong row shows as a defect; so does a wrong q.
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["omega"][3] = json!([0.0, 0.5])
        }),
        &["defect at step 3"],
    );
    expect_invalid(
        &with(&base, |c| c["trajectories"][0]["q"][5][2] = json!(1.01)),
        &["defect at step 4"],
    );
    expect_invalid(
        &with(&base, |c| c["trajectories"][0]["K"][0][2] = json!(1.0)),
        &["decay LMI"],
    );
    expect_invalid(
        &with(&base, |c| c["scenario"]["goal"]["center"][0] = json!(0.8)),
        &["not inside Goal"],
    );
}

/// The checker reads the car's scenario file itself (`[plant]` with wheelbase and speed, no
/// extension) and binds the certificate to it.
#[test]
fn the_certificate_is_bound_to_its_scenario_file() {
    let toml = r#"
name = "car-straight"
h = 0.02
t_max = 2.0

[plant]
kind = "car"
wheelbase = 0.5
speed = [0.5, 2.0]

[init]
vary = ["X", "Y"]
shape = "disk"
center = [0.0, 0.0]
radius = 0.01
fixed = { theta = 0.0, v = 1.0 }

[goal]
shape = "disk"
center = [0.2, 0.0]
radius = 0.5

[[unsafe]]
shape = "box"
lower = [0.3, 0.2]
upper = [0.6, 0.5]

[input]
kind = "box"
lower = [-1.0, -0.5]
upper = [1.0, 0.5]
"#;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scenario.toml");
    std::fs::write(&file, toml).unwrap();
    let opts = CheckOptions {
        data_root: None,
        scenario: ScenarioSource::File(file.clone()),
    };
    let c = cert(&STRAIGHT);
    match check_str(&c.to_string(), &opts) {
        Verdict::Valid(b) => assert!(matches!(b.scenario, ScenarioBound::File { .. })),
        v => panic!("{v:?}"),
    }
    for (from, to, key) in [
        (
            "wheelbase = 0.5",
            "wheelbase = 0.6",
            "scenario.plant.wheelbase",
        ),
        (
            "speed = [0.5, 2.0]",
            "speed = [0.5, 2.5]",
            "scenario.plant.speed[1]",
        ),
        ("v = 1.0 }", "v = 1.2 }", "scenario.init.base_state[3]"),
        (
            "theta = 0.0,",
            "theta = 0.1,",
            "scenario.init.base_state[2]",
        ),
    ] {
        std::fs::write(&file, toml.replace(from, to)).unwrap();
        match check_str(&c.to_string(), &opts) {
            Verdict::Invalid(e) => assert!(e.starts_with(key), "{e}"),
            v => panic!("{from}: {v:?}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn random_edits_of_a_car_certificate_never_panic(pos in 0usize..1_000_000, len in 0usize..40, junk in "[-0-9eE.,:\\[\\]{}\" a-z]{0,12}") {
        static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
        let text = TEXT.get_or_init(|| serde_json::to_string_pretty(&cert(&STRAIGHT)).unwrap());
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
    fn random_starts_and_bands_never_panic(
        theta in -1e3..1e3f64, v in -1e3..1e3f64, vmin in -10.0..10.0f64, vmax in -10.0..10.0f64,
        dlo in -3.0..3.0f64, dhi in -3.0..3.0f64, wheelbase in 1e-12..1e12f64,
    ) {
        let mut c = cert(&STRAIGHT);
        c["scenario"]["init"]["base_state"] = json!([0.0, 0.0, theta, v]);
        c["scenario"]["plant"]["speed"] = json!([vmin, vmax]);
        c["scenario"]["plant"]["wheelbase"] = json!(wheelbase);
        c["scenario"]["input"]["lower"][1] = json!(dlo);
        c["scenario"]["input"]["upper"][1] = json!(dhi);
        prop_assert!(!matches!(check(&c), Verdict::Valid(_)) || (theta.abs() < 1e-2 && (v - 1.0).abs() < 1e-2));
    }
}
