//! The mutation corpus of the sampled fields (DESIGN.md §4.2): every new field of the two
//! constructed sampled certificates mutated, each rejected with a message naming it.
use super::{bases, expect, expect_unreadable, f, load, FIELDS};
use serde_json::{json, Value};

#[test]
fn sampled_mutation_corpus_is_rejected() {
    let mut failures = Vec::new();
    let mut count = 0;
    let mut run = |r: Result<(), String>| {
        count += 1;
        if let Err(e) = r {
            failures.push(e);
        }
    };
    for (name, base) in bases() {
        let m = |fun: &dyn Fn(&mut Value)| {
            let mut c = base.clone();
            fun(&mut c);
            c
        };
        let rigid = name == "rigid-object";
        let mut fields = FIELDS.to_vec();
        if rigid {
            fields.push("thetadot_max");
        }
        // Every constant: shrunk by a relative 1e-3, negative, huge, a string, missing.
        for key in &fields {
            let shrink = m(&|c| {
                let x = &mut c["trajectories"][0]["sampled"][key];
                *x = json!(f(x) * (1.0 - 1e-3));
            });
            let field = format!("sampled.{key} = ");
            run(expect(
                &shrink,
                &[&field],
                &format!("{name}: {key} × (1 − 1e-3)"),
            ));
            let neg = m(&|c| c["trajectories"][0]["sampled"][key] = json!(-1.0));
            run(expect(
                &neg,
                &[&format!("sampled.{key} = -1 must be finite and ≥ 0")],
                &format!("{name}: {key} < 0"),
            ));
            let text = m(&|c| c["trajectories"][0]["sampled"][key] = json!(1234.5678)).to_string();
            assert_eq!(text.matches("1234.5678").count(), 1);
            let huge = text.replacen("1234.5678", "1e300", 1);
            run(expect_unreadable(
                &huge,
                &["outside the accepted range"],
                &format!("{name}: {key} = 1e300"),
            ));
            let nan = text.replacen("1234.5678", "\"NaN\"", 1);
            run(expect_unreadable(
                &nan,
                &["invalid type"],
                &format!("{name}: {key} = \"NaN\""),
            ));
            let gone = m(&|c| {
                c["trajectories"][0]["sampled"]
                    .as_object_mut()
                    .unwrap()
                    .remove(*key);
            });
            let words: &[&str] = if *key == "thetadot_max" {
                &["thetadot_max missing"]
            } else {
                &["missing field"]
            };
            let r = if *key == "thetadot_max" {
                expect(&gone, words, &format!("{name}: {key} missing"))
            } else {
                expect_unreadable(&gone.to_string(), words, &format!("{name}: {key} missing"))
            };
            run(r);
        }
        // Constants that hold as claims but break the tube.
        for (key, factor) in [
            ("lambda", 1.01),
            ("mu", 3.0),
            ("gamma", 100.0),
            ("beta", 1e4),
        ] {
            run(expect(
                &m(&|c| {
                    let x = &mut c["trajectories"][0]["sampled"][key];
                    *x = json!(f(x) * factor);
                }),
                &["goal", "unsafe", "input"],
                &format!("{name}: {key} × {factor}"),
            ));
        }
        run(expect(
            &m(&|c| c["trajectories"][0]["sampled"]["growth"] = json!(100.0)),
            &["sampled.growth = 100: a h = 2"],
            &format!("{name}: growth out of range"),
        ));
        // The loop.
        let h = f(&base["scenario"]["h"]);
        for (key, val, words) in [
            ("period", json!(h * (1.0 + 1e-15)), "sampled.period"),
            ("period", json!(2.0 * h), "sampled.period"),
            ("hold", json!("first-order"), "sampled.hold"),
            ("hold", json!(""), "sampled.hold"),
            ("grid", json!(0), "sampled.grid = 0"),
            ("grid", json!(100_000), "sampled.grid = 100000"),
            ("disturbance", json!(-0.01), "sampled.disturbance"),
            ("disturbance", json!(2e6), "sampled.disturbance"),
            ("state_error", json!(-1e-9), "sampled.state_error"),
            ("state_error", json!(1e7), "sampled.state_error"),
        ] {
            run(expect(
                &m(&|c| c["sampled"][key] = val.clone()),
                &[words],
                &format!("{name}: {key} = {val}"),
            ));
        }
        // A coarser grid than the μ was computed for: μ too small at a grid point.
        run(expect(
            &m(&|c| c["sampled"]["grid"] = json!(2)),
            &["sampled.mu = "],
            &format!("{name}: grid 32 → 2"),
        ));
        // D × 10 and a large E: the tube fails.
        run(expect(
            &m(&|c| {
                let d = &mut c["sampled"]["disturbance"];
                *d = json!(f(d) * 10.0);
            }),
            &["goal", "unsafe", "input", "thetadot_max"],
            &format!("{name}: D × 10"),
        ));
        run(expect(
            &m(&|c| c["sampled"]["state_error"] = json!(0.05)),
            &["goal", "unsafe", "input", "thetadot_max"],
            &format!("{name}: E = 0.05"),
        ));
        for (key, val) in [
            ("grid", "1.5"),
            ("grid", "-1"),
            ("grid", "\"32\""),
            ("period", "\"NaN\""),
        ] {
            let text = base.to_string();
            let from = format!("\"{key}\":{}", base["sampled"][key]);
            let t = text.replacen(&from, &format!("\"{key}\":{val}"), 1);
            assert_ne!(t, text, "{from}");
            run(expect_unreadable(
                &t,
                &["invalid", "expected"],
                &format!("{name}: {key} = {val}"),
            ));
        }
        // Unknown fields, on either level.
        let text = m(&|c| c["sampled"]["delay"] = json!(0.0)).to_string();
        run(expect_unreadable(
            &text,
            &["unknown field `delay`"],
            &format!("{name}: sampled.delay"),
        ));
        let text = m(&|c| c["trajectories"][0]["sampled"]["nu"] = json!(1.0)).to_string();
        run(expect_unreadable(
            &text,
            &["unknown field `nu`"],
            &format!("{name}: sampled.nu"),
        ));
        // Either both levels on every trajectory, or neither.
        run(expect(
            &m(&|c| {
                c["trajectories"][0]
                    .as_object_mut()
                    .unwrap()
                    .remove("sampled");
            }),
            &["trajectory 0: sampled missing"],
            &format!("{name}: trajectory block missing"),
        ));
        run(expect(
            &m(&|c| {
                c.as_object_mut().unwrap().remove("sampled");
            }),
            &["trajectory 0: sampled constants without the certificate's top-level sampled"],
            &format!("{name}: top-level block missing"),
        ));
        run(expect(
            &m(&|c| c["trajectories"][0]["alpha"] = json!(0.01)),
            &["alpha = 0.01: a sampled certificate states alpha = 0"],
            &format!("{name}: alpha ≠ 0"),
        ));
        // The rigid object's θ̇, and thetadot_max on the point mass.
        if rigid {
            run(expect(
                &m(&|c| c["scenario"]["plant"]["inertia"] = json!(0.5)),
                &["sampled.thetadot_max = "],
                &format!("{name}: inertia 0.5"),
            ));
            run(expect(
                &m(&|c| c["scenario"]["init"]["base_state"][5] = json!(0.5)),
                &["sampled.thetadot_max = "],
                &format!("{name}: θ̇_0 = 0.5"),
            ));
            for val in [0.0, -1.0] {
                run(expect(
                    &m(&|c| c["scenario"]["plant"]["inertia"] = json!(val)),
                    &["inertia > 0"],
                    &format!("{name}: inertia {val}"),
                ));
            }
            run(expect(
                &m(&|c| c["scenario"]["init"]["vary"] = json!([0, 5])),
                &["init.vary"],
                &format!("{name}: θ̇ varied"),
            ));
        } else {
            run(expect(
                &m(&|c| c["trajectories"][0]["sampled"]["thetadot_max"] = json!(1.0)),
                &["sampled.thetadot_max must be absent"],
                &format!("{name}: thetadot_max on the point mass"),
            ));
        }
    }
    // The quadrotor has no sampled certificate.
    let mut c = load("quadrotor-2d");
    let h = f(&c["scenario"]["h"]);
    c["sampled"] = json!({"period": h, "hold": "zero-order", "disturbance": 0.0, "state_error": 0.0, "grid": 1});
    for t in c["trajectories"].as_array_mut().unwrap() {
        t["alpha"] = json!(0.0);
        t["sampled"] = json!({"growth": 1.0, "bk_pp": 1.0, "bk_2p": 1.0, "b_2p": 1.0, "k_norm": 1.0,
            "lambda": 1.0, "mu": 1.0, "beta": 1.0, "gamma": 1.0});
    }
    run(expect(
        &c,
        &["the quadrotor has no sampled-data certificate (DESIGN.md §4.2)"],
        "quadrotor",
    ));
    eprintln!("{count} sampled mutations checked");
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(count >= 150, "{count}");
}
