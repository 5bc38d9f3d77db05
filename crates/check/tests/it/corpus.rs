//! The shipped certificates check valid, and a generated corpus of mutated certificates is
//! rejected, each with the expected reason.
use playsafe_check::{check_str, CheckOptions, Verdict};
use serde_json::{json, Value};
use std::time::Instant;

fn dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../certificates")
}

fn load(name: &str) -> String {
    std::fs::read_to_string(dir().join(format!("{name}.cert.json"))).unwrap()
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

/// The certificates the generic mutation corpus applies to: its mutations address the 4-state
/// layout `q = (X, Ẋ, Y, Ẏ)`; the quadrotor's own mutations are in tests/quadrotor.rs and
/// the workspace's tests/quadrotor.rs.
const MUTATED: [&str; 5] = [
    "corridors",
    "rigid-object",
    "point-mass",
    "rigid-object-wide",
    "rigid-object-maze",
];

#[test]
fn shipped_certificates_are_valid() {
    for name in CERTS {
        let text = load(name);
        let t = Instant::now();
        let v = check_str(&text, &CheckOptions::default());
        eprintln!("{name}: {v:?} in {:.3} s", t.elapsed().as_secs_f64());
        assert!(matches!(v, Verdict::Valid(_)), "{name}");
    }
}

#[test]
fn rigid_object_relabelled_as_quadrotor_is_rejected() {
    // The quadrotor is supported (tests/quadrotor.rs); a rigid-object certificate relabelled
    // as one lacks the dynamic-extension state.
    let mut c: Value = serde_json::from_str(&load("rigid-object")).unwrap();
    c["scenario"]["plant"] = json!({"kind": "quadrotor-2d", "mass": 1.0, "gravity": 9.81, "drag": 0.1, "wind": [2.0, 0.0]});
    expect_invalid(&c, &["extension 0 (plant needs 2)"], "quadrotor");
}

fn expect_invalid(c: &Value, words: &[&str], what: &str) {
    if let Err(e) = try_invalid(c, words, what) {
        panic!("{e}");
    }
}

fn try_invalid(c: &Value, words: &[&str], what: &str) -> Result<(), String> {
    let text = serde_json::to_string(c).unwrap();
    match check_str(&text, &CheckOptions::default()) {
        Verdict::Invalid(e) if words.iter().any(|w| e.contains(w)) => Ok(()),
        Verdict::Invalid(e) => Err(format!("{what}: reason {e:?} lacks {words:?}")),
        v => Err(format!("{what}: expected invalid, got {v:?}")),
    }
}

fn expect_unreadable(text: &str, words: &[&str], what: &str) {
    match check_str(text, &CheckOptions::default()) {
        Verdict::Unreadable(e) => assert!(
            words.iter().any(|w| e.contains(w)),
            "{what}: reason {e:?} lacks {words:?}"
        ),
        v => panic!("{what}: expected unreadable, got {v:?}"),
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// The paper's Proposition 3 value: σ_y² = λmax(C P Cᵀ) (2×2, in f64).
fn prop3_sigma(p: &Value) -> f64 {
    let (a, b, d) = (f(&p[0][0]), f(&p[0][2]), f(&p[2][2]));
    let l = (a + d) / 2.0 + (((a - d) / 2.0).powi(2) + b * b).sqrt();
    l.sqrt()
}

#[test]
fn mutation_corpus_is_rejected() {
    let mut count = 0;
    let mut failures = Vec::new();
    let mut run = |c: &Value, words: &[&str], what: String| {
        if let Err(e) = try_invalid(c, words, &what) {
            failures.push(e);
        }
        count += 1;
    };
    for name in MUTATED {
        let base: Value = serde_json::from_str(&load(name)).unwrap();
        let t0 = &base["trajectories"][0];
        let kg = t0["goal_step"].as_u64().unwrap() as usize;
        let m = |fun: &dyn Fn(&mut Value)| {
            let mut c = base.clone();
            fun(&mut c);
            c
        };
        // P not positive definite by a tiny margin: off-diagonal just above sqrt(P00 P11).
        run(
            &m(&|c| {
                let p = &mut c["trajectories"][0]["P"];
                let x = (f(&p[0][0]) * f(&p[1][1])).sqrt() * (1.0 + 1e-9);
                p[0][1] = json!(x);
                p[1][0] = json!(x);
            }),
            &["P not positive definite", "decay LMI", "σ_"],
            format!("{name}: P indefinite"),
        );
        // P not symmetric.
        run(
            &m(&|c| {
                let p = &mut c["trajectories"][0]["P"];
                p[0][1] = json!(f(&p[0][1]) * (1.0 + 1e-15));
            }),
            &["symmetric"],
            format!("{name}: P asymmetric"),
        );
        // The two mutations below rely on the decay LMI being tight at the certificate's α,
        // to a relative 1e-4. A tube with a small α (an operator-model tube of corridors had
        // α = 0.014) keeps more than that in absolute slack: P's off-diagonal × 1.01 and
        // α × (1 + 1e-4) leave it a true claim, so they are not mutations of it.
        let tight = f(&t0["alpha"]) >= 0.05;
        // P off-diagonal scaled: the decay LMI fails.
        for s in [1.01, 0.99, 1.1] {
            if !tight && s == 1.01 {
                continue;
            }
            run(
                &m(&|c| {
                    let p = &mut c["trajectories"][0]["P"];
                    for (i, j) in [(0, 1), (1, 0), (2, 3), (3, 2)] {
                        p[i][j] = json!(f(&p[i][j]) * s);
                    }
                }),
                &["decay LMI", "σ_"],
                format!("{name}: P off-diagonal × {s}"),
            );
        }
        // α slightly larger than feasible.
        for s in [1.001, 1.01, 1.1] {
            run(
                &m(&|c| {
                    let a = &mut c["trajectories"][0]["alpha"];
                    *a = json!(f(a) * s);
                }),
                &["decay LMI"],
                format!("{name}: α × {s}"),
            );
        }
        // The LMIs failing by a tiny margin: α × (1 + 1e-4), σ_y × (1 − 1e-6).
        if tight {
            run(
                &m(&|c| {
                    let a = &mut c["trajectories"][0]["alpha"];
                    *a = json!(f(a) * (1.0 + 1e-4));
                }),
                &["decay LMI"],
                format!("{name}: α × (1 + 1e-4)"),
            );
        }
        run(
            &m(&|c| {
                let s = &mut c["trajectories"][0]["sigma_y"];
                *s = json!(f(s) * (1.0 - 1e-6));
            }),
            &["σ_y"],
            format!("{name}: σ_y × (1 − 1e-6)"),
        );
        // σ_y by Proposition 3: below the true σ_y the Schur test rejects it; above it (a sound
        // but larger value) the tube no longer fits.
        let p3 = prop3_sigma(&t0["P"]);
        let p3_words: &[&str] = if p3 < f(&t0["sigma_y"]) {
            &["σ_y = ", "too small"]
        } else {
            &["meets unsafe", "not inside Goal"]
        };
        run(
            &m(&|c| c["trajectories"][0]["sigma_y"] = json!(p3)),
            p3_words,
            format!("{name}: Proposition 3 σ_y = {p3}"),
        );
        for key in ["sigma_y", "sigma_u"] {
            run(
                &m(&|c| {
                    let s = &mut c["trajectories"][0][key];
                    *s = json!(f(s) * 0.99);
                }),
                &["too small"],
                format!("{name}: {key} × 0.99"),
            );
        }
        // Larger σ's (still sound LMIs) break the tube budgets.
        for key in ["sigma_y", "sigma_u"] {
            run(
                &m(&|c| {
                    let s = &mut c["trajectories"][0][key];
                    *s = json!(f(s) * 5.0);
                }),
                &["goal", "unsafe", "input"],
                format!("{name}: {key} × 5"),
            );
        }
        // The ellipse / r0 enlarged by 1%.
        run(
            &m(&|c| {
                let r = &mut c["trajectories"][0]["r0"];
                *r = json!(f(r) * 1.01);
            }),
            &["goal", "unsafe", "input", "coverage", "ellipse.m"],
            format!("{name}: r0 × 1.01"),
        );
        // Ellipse centre not the init offset.
        run(
            &m(&|c| {
                let e = &mut c["trajectories"][0]["ellipse"]["center"][0];
                *e = json!(f(e) + 0.01);
            }),
            &["ellipse center"],
            format!("{name}: ellipse centre"),
        );
        // A cell removed (after splitting into four: a gap), a cell moved, the cell shrunk.
        let cell = base["coverage"]["cells"][0].clone();
        let (lo, hi) = (
            [f(&cell["lower"][0]), f(&cell["lower"][1])],
            [f(&cell["upper"][0]), f(&cell["upper"][1])],
        );
        let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let quads = [
            ([lo[0], lo[1]], [mid[0], mid[1]]),
            ([mid[0], lo[1]], [hi[0], mid[1]]),
            ([lo[0], mid[1]], [mid[0], hi[1]]),
            ([mid[0], mid[1]], [hi[0], hi[1]]),
        ];
        let split = |skip: Option<usize>, dup: bool| -> Vec<Value> {
            let mut v: Vec<Value> = quads
                .iter()
                .enumerate()
                .filter(|(i, _)| Some(*i) != skip)
                .map(|(_, (l, u))| json!({"lower": l, "upper": u, "verdict": "covered", "trajectory": cell["trajectory"]}))
                .collect();
            if dup {
                v.push(v[0].clone());
            }
            // The other cells of a cover by several trajectories, after the four quarters.
            let rest = base["coverage"]["cells"]
                .as_array()
                .map_or(&[][..], |c| &c[1..]);
            v.extend(rest.iter().cloned());
            v
        };
        // Sanity: the exact split is still valid.
        let mut ok = base.clone();
        ok["coverage"]["cells"] = Value::Array(split(None, false));
        let v = check_str(&ok.to_string(), &CheckOptions::default());
        assert!(v.is_valid(), "{name}: split: {v:?}");
        for skip in 0..4 {
            run(
                &m(&|c| c["coverage"]["cells"] = Value::Array(split(Some(skip), false))),
                &["area"],
                format!("{name}: cell {skip} removed"),
            );
            run(
                &m(&|c| {
                    let mut v = split(None, false);
                    v[skip]["lower"][0] = json!(f(&v[skip]["lower"][0]) + 1e-3);
                    c["coverage"]["cells"] = Value::Array(v);
                }),
                &["area", "overlap"],
                format!("{name}: cell {skip} shrunk"),
            );
            run(
                &m(&|c| {
                    let mut v = split(None, false);
                    for end in ["lower", "upper"] {
                        let p = &mut v[skip][end];
                        *p = json!([f(&p[0]) - 1e-3, f(&p[1]) - 1e-3]);
                    }
                    c["coverage"]["cells"] = Value::Array(v);
                }),
                &["outside the box", "overlap", "area"],
                format!("{name}: cell {skip} moved"),
            );
            run(
                &m(&|c| {
                    let mut v = split(None, false);
                    v[skip]["verdict"] = json!("unproved");
                    c["coverage"]["cells"] = Value::Array(v);
                }),
                &["not fully covered"],
                format!("{name}: cell {skip} unproved"),
            );
        }
        run(
            &m(&|c| {
                let mut v = split(Some(3), true);
                v[3] = json!({"lower": quads[3].0, "upper": quads[3].1, "verdict": "covered", "trajectory": cell["trajectory"]});
                v.push(json!({"lower": quads[0].0, "upper": quads[0].1, "verdict": "covered", "trajectory": cell["trajectory"]}));
                c["coverage"]["cells"] = Value::Array(v);
            }),
            &["area", "overlap"],
            format!("{name}: duplicated cell"),
        );
        run(
            &m(&|c| c["coverage"]["cells"] = json!([])),
            &["no cells"],
            format!("{name}: no cells"),
        );
        run(
            &m(&|c| c["coverage"]["complete"] = json!(false)),
            &["not fully covered"],
            format!("{name}: incomplete"),
        );
        run(
            &m(&|c| c["coverage"]["cells"][0]["trajectory"] = json!(77)),
            &["unknown trajectory"],
            format!("{name}: unknown id"),
        );
        // Goal step past T_max.
        run(
            &m(&|c| c["scenario"]["t_max"] = json!((kg as f64 - 1.0) * 0.02)),
            &["exceeds t_max"],
            format!("{name}: k_g past T_max"),
        );
        run(
            &m(&|c| c["trajectories"][0]["goal_step"] = json!(kg + 1)),
            &["shape"],
            format!("{name}: goal_step without samples"),
        );
        // Wrong plant parameters.
        for (key, val) in [
            ("damping", 0.11),
            ("stiffness", 1.01),
            ("bias", 1.05),
            ("damping", 0.2),
        ] {
            run(
                &m(&|c| c["scenario"]["plant"][key] = json!(val)),
                &["defect", "goal", "unsafe", "decay LMI"],
                format!("{name}: {key} = {val}"),
            );
        }
        run(
            &m(&|c| c["scenario"]["plant"]["mass"] = json!(1.0)),
            &["unknown plant parameter"],
            format!("{name}: extra parameter"),
        );
        // The goal and the unsafe sets moved.
        run(
            &m(&|c| {
                let r = f(&c["scenario"]["goal"]["radius"]);
                let g = &mut c["scenario"]["goal"]["center"][0];
                *g = json!(f(g) + 2.0 * r);
            }),
            &["goal"],
            format!("{name}: goal moved"),
        );
        for k in [0, kg / 3, kg / 2, kg - 1] {
            run(
                &m(&|c| {
                    let q = c["trajectories"][0]["q"][k].clone();
                    c["scenario"]["unsafe"] =
                        json!([{"shape": "disk", "center": [f(&q[0]), f(&q[2])], "radius": 0.01}]);
                }),
                &["unsafe"],
                format!("{name}: unsafe disk on the path at {k}"),
            );
            run(
                &m(&|c| {
                    let q = c["trajectories"][0]["q"][k].clone();
                    let (x, y) = (f(&q[0]), f(&q[2]));
                    c["scenario"]["unsafe"] = json!([{"shape": "polygon", "vertices": [[x, y], [x + 0.1, y], [x + 0.1, y + 0.1], [x, y + 0.1]]}]);
                }),
                &["unsafe"],
                format!("{name}: unsafe polygon on the path at {k}"),
            );
        }
        // q_0 not the initial state; the init offset outside the domain.
        run(
            &m(&|c| {
                let q = &mut c["trajectories"][0]["q"][0][0];
                *q = json!(f(q) + 1e-12);
            }),
            &["q_0"],
            format!("{name}: q_0"),
        );
        run(
            &m(&|c| {
                c["trajectories"][0]["init_offset"][0] = json!(5.0);
                c["trajectories"][0]["ellipse"]["center"][0] = json!(5.0);
            }),
            &["outside Init"],
            format!("{name}: init offset outside"),
        );
        // One q sample changed, at many steps (large enough to show as a defect).
        for i in 0..12 {
            let k = 1 + i * (kg - 1) / 12;
            run(
                &m(&|c| {
                    let q = &mut c["trajectories"][0]["q"][k][i % 4];
                    *q = json!(f(q) + 0.01);
                }),
                &["defect"],
                format!("{name}: q[{k}] changed"),
            );
        }
        // A small change: the radius grows; the goal (tight budget) catches it.
        run(
            &m(&|c| {
                let q = &mut c["trajectories"][0]["q"][kg][0];
                *q = json!(f(q) + 0.05);
            }),
            &["defect", "goal"],
            format!("{name}: q[k_g] changed"),
        );
        // One ω sample changed, and the input bound exceeded at one step.
        for i in 0..8 {
            let k = i * (kg - 1) / 7;
            run(
                &m(&|c| {
                    let w = &mut c["trajectories"][0]["omega"][k][i % 2];
                    *w = json!(f(w) + 1.0);
                }),
                &["defect", "input"],
                format!("{name}: ω[{k}] changed"),
            );
            run(
                &m(&|c| {
                    let w = &mut c["trajectories"][0]["omega"][k];
                    let (a, b) = (f(&w[0]), f(&w[1]));
                    let n = a.hypot(b).max(1e-3);
                    *w = json!([a / n * 1.9 + 0.1, b / n * 1.9]);
                }),
                &["input", "defect"],
                format!("{name}: input bound at {k}"),
            );
        }
        // α = 0 is a valid claim (α = 0 satisfies the LMI if α > 0 does), but the tube then
        // does not shrink: the goal fails.
        run(
            &m(&|c| c["trajectories"][0]["alpha"] = json!(0.0)),
            &["goal", "unsafe", "input"],
            format!("{name}: α = 0"),
        );
    }
    eprintln!("{count} mutated certificates checked");
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(count >= 200, "{count}");
}

#[test]
fn malformed_inputs_are_unreadable() {
    let text = load("rigid-object");
    let mut n = 0;
    for i in 0..60 {
        let cut = text.len() * i / 60;
        let mut cut = cut;
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        expect_unreadable(
            &text[..cut],
            &["EOF", "expected", "trailing", "key must", "invalid"],
            &format!("truncated at {cut}"),
        );
        n += 1;
    }
    let alpha = "\"alpha\":";
    let dup = text.replacen(alpha, "\"alpha\": 0.1, \"alpha\":", 1);
    assert_ne!(dup, text);
    expect_unreadable(&dup, &["duplicate key"], "duplicate key");
    let dup2 = text.replacen(
        "\"shape\": \"disk\"",
        "\"shape\": \"disk\", \"shape\": \"disk\"",
        1,
    );
    expect_unreadable(&dup2, &["duplicate key"], "duplicate key 2");
    // The shipped goal step, whatever trajectory the certificate uses.
    let kg = serde_json::from_str::<serde_json::Value>(&text).unwrap()["trajectories"][0]
        ["goal_step"]
        .as_u64()
        .unwrap();
    let goal_step = format!("\"goal_step\": {kg}");
    for (from, to, words) in [
        (
            "\"playsafe-cert/1\"",
            "\"playsafe-cert/2\"",
            &["unsupported format"][..],
        ),
        (
            "\"alpha\":",
            "\"beta\": 1, \"alpha\":",
            &["unknown field"][..],
        ),
        ("\"h\": 0.02", "\"h\": NaN", &["expected"][..]),
        ("\"h\": 0.02", "\"h\": 1e400", &["range"][..]),
        (
            "\"h\": 0.02",
            "\"h\": 1e300",
            &["outside the accepted range"][..],
        ),
        ("\"h\": 0.02", "\"h\": 5e-324", &["subnormal"][..]),
        (
            "\"h\": 0.02",
            "\"h\": -1e13",
            &["outside the accepted range"][..],
        ),
        (
            goal_step.as_str(),
            "\"goal_step\": 18446744073709551615",
            &["outside the accepted range"][..],
        ),
        (
            goal_step.as_str(),
            "\"goal_step\": -1",
            &["outside", "invalid"][..],
        ),
        ("\"h\": 0.02", "\"h\": \"0.02\"", &["invalid type"][..]),
    ] {
        let t = text.replacen(from, to, 1);
        assert_ne!(t, text, "{from}");
        expect_unreadable(&t, words, &format!("{from} → {to}"));
        n += 1;
    }
    eprintln!("{n} malformed inputs unreadable");
}
