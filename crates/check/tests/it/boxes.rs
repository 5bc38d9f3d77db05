//! An Init in p ≥ 3 dimensions (DESIGN.md §2 "Init in p dimensions", §2.2 "Covers in p
//! dimensions"): the shipped `point-mass-velocity` certificate (a 4-D box over positions and
//! velocities) is valid, and every damage to its cover, its ellipsoids or its Init is rejected
//! for its own reason.
use playsafe_check::{check_str, CheckOptions, Verdict};
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn cert() -> Value {
    let p = root().join("certificates/point-mass-velocity.cert.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn check(c: &Value) -> Verdict {
    check_str(&c.to_string(), &CheckOptions::default())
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

fn cells(c: &Value) -> &Vec<Value> {
    c["coverage"]["cells"].as_array().unwrap()
}

#[test]
fn the_shipped_four_dimensional_certificate_is_valid() {
    let c = cert();
    assert_eq!(c["scenario"]["init"]["vary"], json!([0, 2, 1, 3]));
    assert!(cells(&c).len() > 100, "a subdivided cover");
    assert!(cells(&c)
        .iter()
        .all(|cell| cell["lower"].as_array().unwrap().len() == 4));
    assert!(c["trajectories"].as_array().unwrap().len() >= 10);
    let v = check(&c);
    assert!(matches!(v, Verdict::Valid(_)), "{v:?}");
}

#[test]
fn damaged_tilings_are_rejected() {
    let c = cert();
    // A cell missing: the halving tree finds the gap.
    expect_invalid(
        &with(&c, |c| {
            c["coverage"]["cells"].as_array_mut().unwrap().remove(7);
        }),
        &["gap"],
    );
    // A cell twice.
    expect_invalid(
        &with(&c, |c| {
            let dup = c["coverage"]["cells"][0].clone();
            c["coverage"]["cells"].as_array_mut().unwrap().push(dup);
        }),
        &["listed twice"],
    );
    // A cell grown by one ulp on one side: no longer a leaf.
    expect_invalid(
        &with(&c, |c| {
            let v = c["coverage"]["cells"][5]["upper"][2].as_f64().unwrap();
            c["coverage"]["cells"][5]["upper"][2] = json!(v.next_up());
        }),
        &["halving tree"],
    );
    // Two sibling leaves merged into their parent: a stray cell beside its children's slot.
    expect_invalid(
        &with(&c, |c| {
            let extra = json!({"lower": [-0.2, -0.2, -0.75, 0.0], "upper": [0.0, 0.2, 0.75, 1.5],
                               "verdict": "covered", "trajectory": 0});
            c["coverage"]["cells"].as_array_mut().unwrap().push(extra);
        }),
        &["not a leaf"],
    );
    // Cells of the wrong dimension.
    expect_invalid(
        &with(&c, |c| {
            c["coverage"]["cells"][0]["lower"] = json!([-0.2, -0.2]);
        }),
        &["4-dimensional boxes"],
    );
    // An unproved cell.
    expect_invalid(
        &with(&c, |c| {
            c["coverage"]["cells"][3]["verdict"] = json!("unproved");
            c["coverage"]["cells"][3]["trajectory"] = Value::Null;
        }),
        &["not fully covered"],
    );
}

#[test]
fn a_cell_given_to_a_trajectory_that_does_not_cover_it_is_rejected() {
    let c = cert();
    let n = c["trajectories"].as_array().unwrap().len();
    let mut rejected = 0;
    // Each try is a whole check: a few cells, until 6 reassignments were rejected.
    for (k, cell) in cells(&c).iter().enumerate().step_by(397) {
        let own = cell["trajectory"].as_u64().unwrap();
        for id in (0..n as u64).filter(|&id| id != own).step_by(3) {
            if rejected >= 6 {
                break;
            }
            let v = check(&with(&c, |c| {
                c["coverage"]["cells"][k]["trajectory"] = json!(id);
            }));
            match v {
                Verdict::Invalid(e) => {
                    assert!(e.contains("outside the ellipsoid of trajectory"), "{e}");
                    rejected += 1;
                }
                Verdict::Valid(_) => {} // that trajectory covers the cell too
                v => panic!("{v:?}"),
            }
        }
    }
    assert!(rejected >= 6, "{rejected}");
}

#[test]
fn damaged_ellipsoids_and_inits_are_rejected() {
    let c = cert();
    expect_invalid(
        &with(&c, |c| {
            let m = c["trajectories"][0]["ellipse"]["m"].clone();
            c["trajectories"][0]["ellipse"]["m"] = json!([[m[0][0], m[0][1]], [m[1][0], m[1][1]]]);
        }),
        &["ellipse.m must be 4×4"],
    );
    expect_invalid(
        &with(&c, |c| {
            let v = c["trajectories"][1]["ellipse"]["m"][3][3].as_f64().unwrap();
            c["trajectories"][1]["ellipse"]["m"][3][3] = json!(v * 0.99);
        }),
        &["not inside the proved one"],
    );
    expect_invalid(
        &with(&c, |c| {
            c["trajectories"][2]["ellipse"]["center"][3] = json!(1.25);
        }),
        &["ellipse center"],
    );
    expect_invalid(
        &with(&c, |c| {
            c["scenario"]["init"]["domain"] =
                json!({"shape": "disk", "center": [0.0, 0.0], "radius": 0.2});
        }),
        &["a disk is 2-D only"],
    );
    expect_invalid(
        &with(&c, |c| {
            c["scenario"]["init"]["vary"] = json!([0, 2, 1, 1]);
        }),
        &["init.vary"],
    );
    expect_invalid(
        &with(&c, |c| {
            c["scenario"]["init"]["domain"]["upper"][1] = json!(0.25);
        }),
        &["halving tree"],
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// Any one coordinate of any one cell moved by any amount is rejected (the cell is no
    /// longer a leaf of the halving tree; a subnormal makes the file unreadable); the checker
    /// never panics.
    #[test]
    fn any_moved_cell_coordinate_is_rejected(
        k in 0usize..1000, side in 0usize..2, axis in 0usize..4, ulps in 1u32..1000, down: bool,
    ) {
        let c = cert();
        let k = k % cells(&c).len();
        let key = ["lower", "upper"][side];
        let v = c["coverage"]["cells"][k][key][axis].as_f64().unwrap();
        let mut w = v;
        for _ in 0..ulps {
            w = if down { w.next_down() } else { w.next_up() };
        }
        let m = with(&c, |c| c["coverage"]["cells"][k][key][axis] = json!(w));
        let v = check(&m);
        prop_assert!(matches!(v, Verdict::Invalid(_) | Verdict::Unreadable(_)), "{:?}", v);
    }
}
