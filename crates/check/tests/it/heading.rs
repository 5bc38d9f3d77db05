//! An Init over the car's heading (DESIGN.md §2 "Init over a heading", §2.2 "Heading slabs",
//! §4 "The cover, exactly"): a valid certificate derived from the shipped `car-wide` one —
//! `init.vary = [0, 1, 2]`, a small XY box around trajectory 0's start times the headings
//! `[−0.04, 0.04]`, cut into slabs, each slab's XY box a uniform grid of cells stating their
//! `ρ` — and its mutations, each rejected for its reason; the checker's own reading of a
//! heading scenario file binds it.
use playsafe_check::{check_str, CheckOptions, ScenarioBound, ScenarioSource, Verdict};
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(name: &str) -> Value {
    let p = root().join(format!("certificates/{name}.cert.json"));
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The XY box `[−XY, XY]²` of D (around trajectory 0's start, the origin; a binary fraction,
/// so that the cells of a 4 × 4 grid are exactly equal) and its heading range.
const XY: f64 = 0.25;
const TH: [f64; 2] = [-0.04, 0.04];

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// `ρ` of the heading interval `[a, b]` for trajectory `t`, in f64 with a safety margin: the
/// largest `wᵀ P_vv w` over the box of `w = v (cos θ, sin θ) − q*_0[2..4]`, from the ends and
/// `cos`' maximum at 0 (`sin` is monotone on `|θ| < π/2`).
fn rho(t: &Value, v: f64, a: f64, b: f64, margin: f64) -> f64 {
    let q0: Vec<f64> = t["q"][0].as_array().unwrap().iter().map(f).collect();
    let p = |i: usize, j: usize| f(&t["P"][i][j]);
    let mut cos = [a.cos().min(b.cos()), a.cos().max(b.cos())];
    if a <= 0.0 && 0.0 <= b {
        cos[1] = 1.0;
    }
    let wc = cos.map(|c| v * c - q0[2]);
    let ws = [v * a.sin() - q0[3], v * b.sin() - q0[3]];
    let mut m = 0.0f64;
    for x in wc {
        for y in ws {
            m = m.max(p(2, 2) * x * x + 2.0 * p(2, 3) * x * y + p(3, 3) * y * y);
        }
    }
    m.sqrt() * margin
}

/// The heading certificate: trajectory 0 of car-wide alone, `slabs` the heading intervals'
/// ends, an `n × n` grid of cells in each.
fn cert_with(slabs: &[f64], n: usize) -> Value {
    let mut c = load("car-wide");
    let t = c["trajectories"][0].clone();
    assert_eq!(t["init_offset"], json!([0.0, 0.0]));
    c["trajectories"] = json!([t]);
    c["trajectories"][0]["init_offset"] = json!([0.0, 0.0, 0.0]);
    c["candidates_considered"] = json!(1);
    let init = &mut c["scenario"]["init"];
    init["vary"] = json!([0, 1, 2]);
    init["domain"] = json!({"shape": "box", "lower": [-XY, -XY, TH[0]], "upper": [XY, XY, TH[1]]});
    assert_eq!(init["base_state"], json!([0.0, 0.0, 0.0, 1.0]));
    let v = f(&init["base_state"][3]);
    let xs: Vec<f64> = (0..=n)
        .map(|i| -XY + 2.0 * XY * i as f64 / n as f64)
        .collect();
    let mut cells = Vec::new();
    for s in slabs.windows(2) {
        let r = rho(&t, v, s[0], s[1], 1.0 + 1e-6);
        for i in 0..n {
            for j in 0..n {
                cells.push(json!({
                    "lower": [xs[i], xs[j], s[0]], "upper": [xs[i + 1], xs[j + 1], s[1]],
                    "verdict": "covered", "trajectory": 0, "rho": r
                }));
            }
        }
    }
    c["coverage"]["cells"] = Value::Array(cells);
    c
}

/// Two slabs `[−0.04, 0]`, `[0, 0.04]`, 4 × 4 cells each: cells 0..16 are slab 0.
fn cert() -> Value {
    cert_with(&[TH[0], 0.0, TH[1]], 4)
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

/// Each cell of `c` for which `pick(index, cell)` holds, edited by `edit`.
fn cells(c: &Value, pick: impl Fn(usize, &Value) -> bool, edit: impl Fn(&mut Value)) -> Value {
    with(c, |c| {
        for (k, cell) in c["coverage"]["cells"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .enumerate()
        {
            if pick(k, cell) {
                edit(cell);
            }
        }
    })
}

fn in_slab(s: f64) -> impl Fn(usize, &Value) -> bool {
    move |_, c| f(&c["lower"][2]) == s
}

#[test]
fn a_heading_certificate_is_valid() {
    let base = cert();
    let v = check(&base);
    match &v {
        Verdict::Valid(b) => assert!(matches!(b.scenario, ScenarioBound::Unbound { .. })),
        v => panic!("{v:?}"),
    }
    // The slab's ρ ≈ ‖(0, (cos 0.04 − 1, sin 0.04))‖_P ≈ √5.68 · 0.04 ≈ 0.095, of r0 ≈ 0.9.
    let r = f(&base["coverage"]["cells"][0]["rho"]);
    assert!((0.09..0.1).contains(&r), "{r}");
    // The cells in any order; three unequal slabs; one slab of 2 × 2.
    expect_valid(&with(&base, |c| {
        c["coverage"]["cells"].as_array_mut().unwrap().reverse()
    }));
    expect_valid(&cert_with(&[TH[0], -0.01, 0.03, TH[1]], 3));
    expect_valid(&cert_with(&TH, 2));
    // A trajectory at another heading inside the range: q*_0 starts at (v cos θ_i, v sin θ_i).
    // Here only the start's ε is checked: θ_i = 0.01 is not where the nominal starts.
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["init_offset"][2] = json!(0.01)
        }),
        &["trajectory 0: q_0 = ", "is not T(x0(init_offset))", "‖ε‖_P"],
    );
}

#[test]
fn a_wrong_rho_is_rejected() {
    let base = cert();
    // ρ a hair below the peak of w over the slab [0, 0.04].
    expect_invalid(
        &cells(&base, in_slab(0.0), |c| {
            c["rho"] = json!(f(&c["rho"]) * (1.0 - 1e-5))
        }),
        &[
            "coverage: cell 16 (heading slab [0, 0.04]): rho = ",
            "too small for trajectory 0: w = v (cos θ, sin θ) − q*_0[2..4] reaches wᵀ P_vv w = ",
        ],
    );
    // ρ ≥ r0, negative, missing.
    let r0 = f(&base["trajectories"][0]["r0"]);
    expect_invalid(
        &cells(&base, |k, _| k == 5, |c| c["rho"] = json!(r0)),
        &[&format!(
            "coverage: cell 5: rho = {r0} must satisfy 0 ≤ rho < r0 = {r0} of trajectory 0"
        )],
    );
    expect_invalid(
        &cells(&base, |k, _| k == 5, |c| c["rho"] = json!(-0.01)),
        &["cell 5: rho = -0.01 must satisfy 0 ≤ rho < r0"],
    );
    expect_invalid(
        &cells(
            &base,
            |k, _| k == 20,
            |c| {
                c.as_object_mut().unwrap().remove("rho");
            },
        ),
        &["coverage: covered cell 20 states no rho (an Init over a heading needs one on every covered cell)"],
    );
    // A ρ so large that the shrunk ellipse no longer holds the XY cells.
    expect_invalid(
        &cells(&base, |_, _| true, |c| c["rho"] = json!(0.5)),
        &[
            "of cell 0 (heading slab [-0.04, 0]) outside the shrunk ellipse of trajectory 0: pᵀ P_xy p = ",
            "> (r0 − rho)² = ",
        ],
    );
}

#[test]
fn the_slabs_must_tile_the_heading_range() {
    let base = cert();
    expect_invalid(
        &cells(&base, in_slab(0.0), |c| c["lower"][2] = json!(0.01)),
        &["coverage: a gap between the heading slabs [-0.04, 0] (cell 0) and [0.01, 0.04] (cell 16)"],
    );
    expect_invalid(
        &cells(&base, in_slab(0.0), |c| c["lower"][2] = json!(-0.01)),
        &["coverage: the heading slabs [-0.04, 0] (cell 0) and [-0.01, 0.04] (cell 16) overlap"],
    );
    // One cell of a slab with another heading interval overlaps its slab.
    expect_invalid(
        &cells(&base, |k, _| k == 3, |c| c["upper"][2] = json!(0.01)),
        &["overlap"],
    );
    // Cells reaching outside the θ range, at either end; a slab missing at the end.
    expect_invalid(
        &cells(&base, in_slab(TH[0]), |c| c["lower"][2] = json!(-0.05)),
        &["coverage: cell 0's heading interval [-0.05, 0] reaches outside the θ range [-0.04, 0.04] of D"],
    );
    expect_invalid(
        &cells(&base, in_slab(0.0), |c| c["upper"][2] = json!(0.05)),
        &["heading interval [0, 0.05] reaches outside the θ range"],
    );
    expect_invalid(
        &cells(&base, in_slab(0.0), |c| c["upper"][2] = json!(0.03)),
        &["the heading slabs end at 0.03, below the end of the θ range [-0.04, 0.04] of D: a gap"],
    );
    expect_invalid(
        &with(&base, |c| {
            c["coverage"]["cells"]
                .as_array_mut()
                .unwrap()
                .retain(|c| f(&c["lower"][2]) == 0.0)
        }),
        &["the heading slabs start at 0 (cell 0), above the start of the θ range"],
    );
}

#[test]
fn each_slab_must_tile_the_xy_box() {
    let base = cert();
    // A cell of slab [0, 0.04] removed: a gap in that slab only.
    expect_invalid(
        &with(&base, |c| {
            c["coverage"]["cells"].as_array_mut().unwrap().remove(21);
        }),
        &[
            "coverage: cells' total area ",
            "≠ area of the XY box of D in the heading slab [0, 0.04] ",
            "(gap or overlap in the tiling)",
        ],
    );
    // A cell moved onto its neighbour (same area): an overlap; a cell outside the XY box.
    expect_invalid(
        &cells(
            &base,
            |k, _| k == 1,
            |c| {
                for key in ["lower", "upper"] {
                    c[key][1] = json!(f(&c[key][1]) - 0.125)
                }
            },
        ),
        &["coverage: cells 0 and 1 overlap"],
    );
    expect_invalid(
        &cells(&base, |k, _| k == 17, |c| c["upper"][0] = json!(0.5)),
        &[
            "coverage: cell 17 [",
            "empty or outside the XY box of D in the heading slab [0, 0.04]",
        ],
    );
    // "outside" cells belong to a disk D; "unproved" ones make the cover incomplete.
    expect_invalid(
        &cells(
            &base,
            |k, _| k == 2,
            |c| {
                let o = c.as_object_mut().unwrap();
                o.remove("trajectory");
                o.remove("rho");
                o.insert("verdict".into(), json!("outside"));
            },
        ),
        &["coverage: cell 2 \"outside\" but D is a box"],
    );
    expect_invalid(
        &cells(&base, |k, _| k == 2, |c| c["verdict"] = json!("unproved")),
        &["Init not fully covered: cell 2 unproved"],
    );
    expect_invalid(
        &cells(&base, |k, _| k == 2, |c| c["trajectory"] = json!(9)),
        &["coverage: cell 2 names unknown trajectory 9"],
    );
}

#[test]
fn cells_have_the_dimension_of_init() {
    let base = cert();
    expect_invalid(
        &cells(
            &base,
            |k, _| k == 4,
            |c| {
                for key in ["lower", "upper"] {
                    c[key].as_array_mut().unwrap().pop();
                }
            },
        ),
        &["coverage: cell 4 has 2 lower and 2 upper entries, need 3 each (the cells are [X, Y, theta] boxes: Init varies the car's heading)"],
    );
    // In a 2-D certificate: a 3-D cell, a rho.
    let wide = load("car-wide");
    expect_invalid(
        &cells(
            &wide,
            |k, _| k == 3,
            |c| c["lower"].as_array_mut().unwrap().push(json!(0.0)),
        ),
        &["coverage: cell 3 has 3 lower and 2 upper entries, need 2 each (the cells are 2-dimensional boxes"],
    );
    expect_invalid(
        &cells(&wide, |k, _| k == 0, |c| c["rho"] = json!(0.0)),
        &["coverage: cell 0 states rho, but Init varies no heading"],
    );
}

#[test]
fn the_start_and_the_domain_of_a_heading_init_are_checked() {
    let base = cert();
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["init_offset"] = json!([0.0, 0.0])
        }),
        &["trajectory 0: init_offset [0.0, 0.0] has 2 entries: Init varies 3 coordinates"],
    );
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["ellipse"]["center"] = json!([0.01, 0.0])
        }),
        &["trajectory 0: ellipse center [0.01, 0.0] ≠ the position [0.0, 0.0] of init_offset [0.0, 0.0, 0.0]"],
    );
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["ellipse"]["center"] = json!([0.0, 0.0, 0.0])
        }),
        &["ellipse center [0.0, 0.0, 0.0] ≠ the position"],
    );
    // The positions of q*_0 are X_i, Y_i exactly.
    expect_invalid(
        &with(&base, |c| c["trajectories"][0]["q"][0][1] = json!(1e-12)),
        &["q_0[1] = 0.000000000001 ≠ init_offset[1] = 0 (a varied coordinate that q copies must be exact)"],
    );
    // θ_i outside the heading range; the stated ellipse is the XY one (m = P_xy / r0²).
    expect_invalid(
        &with(&base, |c| {
            c["trajectories"][0]["init_offset"][2] = json!(0.05)
        }),
        &["init_offset [0.0, 0.0, 0.05] outside Init's domain"],
    );
    expect_invalid(
        &with(&base, |c| {
            let m = &mut c["trajectories"][0]["ellipse"]["m"][1][1];
            *m = json!(f(m) * 0.999);
        }),
        &["the stated covered ellipse is not inside the proved one"],
    );
    expect_invalid(
        &with(&base, |c| {
            c["scenario"]["init"]["domain"] =
                json!({"shape": "disk", "center": [0.0, 0.0], "radius": XY})
        }),
        &["Init over a heading (the car's init.vary [0, 1, 2]: X, Y, theta): the domain must be a 3-dimensional box, not a disk"],
    );
    expect_invalid(
        &with(
            &base,
            |c| {
                c["scenario"]["init"]["domain"] =
                    json!({"shape": "box", "lower": [-XY, -XY], "upper": [XY, XY]})
            },
        ),
        &["the domain box has 2 lower and 2 upper entries, need 3 each"],
    );
    expect_invalid(
        &with(&base, |c| {
            c["scenario"]["init"]["domain"]["lower"][2] = json!(-1.6);
            c["scenario"]["init"]["domain"]["upper"][2] = json!(1.6);
        }),
        &["the θ range [-1.6, 1.6] is π or wider (refused)"],
    );
    // Other three-coordinate Inits of the car, and [0, 1, 2] for another plant.
    for vary in [json!([0, 1, 3]), json!([1, 0, 2]), json!([0, 1, 2, 3])] {
        expect_invalid(
            &with(&base, |c| c["scenario"]["init"]["vary"] = vary.clone()),
            &[
                "init.vary",
                "or [0, 1, 2] (X, Y, theta: an Init over a heading, a 3-dimensional box)",
            ],
        );
    }
    // For the point mass [0, 1, 2] is an Init over X, Xdot, Y (DESIGN.md §2 "Init in p
    // dimensions"), which needs a 3-D box; a coordinate outside q is refused by the rule.
    let mut pm = load("point-mass");
    pm["scenario"]["init"]["vary"] = json!([0, 1, 2]);
    expect_invalid(&pm, &["Init domain must be a 3-dimensional box"]);
    pm["scenario"]["init"]["vary"] = json!([0, 1, 5]);
    expect_invalid(
        &pm,
        &["init.vary [0, 1, 5]: must be two distinct q coordinates (0..3), or three or four over a box"],
    );
}

/// The checker's own reading of a heading scenario file (`vary = ["X", "Y", "theta"]`, a
/// 3-element box, `theta` not fixed) builds the embedded form the synthesis writes
/// (`vary` as indices `[0, 1, 2]`, the box as it stands, 0 for the varied coordinates in
/// `base_state`), so the certificate binds to it.
#[test]
fn a_heading_certificate_binds_to_its_scenario_file() {
    let text = std::fs::read_to_string(root().join("datasets/car-wide/scenario.toml")).unwrap();
    let init = "vary = [\"X\", \"Y\"]\nshape = \"box\"\nlower = [-0.6, -0.6]\nupper = [0.6, 0.6]\nfixed = { theta = 0.0, v = 1.0 }";
    assert!(text.contains(init));
    let heading = format!(
        "vary = [\"X\", \"Y\", \"theta\"]\nshape = \"box\"\nlower = [-{XY}, -{XY}, -0.04]\nupper = [{XY}, {XY}, 0.04]\nfixed = {{ v = 1.0 }}"
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scenario.toml");
    std::fs::write(&file, text.replace(init, &heading)).unwrap();
    let opts = CheckOptions {
        data_root: None,
        scenario: ScenarioSource::File(file.clone()),
    };
    let c = cert();
    match check_str(&c.to_string(), &opts) {
        Verdict::Valid(b) => assert!(matches!(b.scenario, ScenarioBound::File { .. }), "{b:?}"),
        v => panic!("{v:?}"),
    }
    // A different heading range in the file is a difference at its key.
    std::fs::write(
        &file,
        text.replace(init, &heading.replace(", 0.04]", ", 0.05]")),
    )
    .unwrap();
    match check_str(&c.to_string(), &opts) {
        Verdict::Invalid(e) => assert!(e.starts_with("scenario.init.domain.upper[2]"), "{e}"),
        v => panic!("{v:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    /// A random slab's ρ scaled below the true peak of `‖(0, w)‖_P` over it (sampled on the
    /// heading curve) is rejected, whatever the split.
    #[test]
    fn rho_below_the_true_peak_is_rejected(cut in -0.035..0.035f64, scale in 0.5..(1.0 - 1e-5), which in 0usize..2) {
        let base = cert_with(&[TH[0], cut, TH[1]], 2);
        let t = &base["trajectories"][0];
        let (a, b) = if which == 0 { (TH[0], cut) } else { (cut, TH[1]) };
        let peak = (0..=200)
            .map(|k| {
                let th = a + (b - a) * f64::from(k) / 200.0;
                rho(t, 1.0, th, th, 1.0)
            })
            .fold(0.0, f64::max);
        let c = cells(&base, in_slab(a), |c| c["rho"] = json!(peak * scale));
        let v = check(&c);
        prop_assert!(matches!(&v, Verdict::Invalid(e) if e.contains("too small for trajectory 0")), "{:?}", v);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Random text edits of a heading certificate never panic (and the unedited one is valid).
    #[test]
    fn random_edits_of_a_heading_certificate_never_panic(pos in 0usize..1_000_000, len in 0usize..40, junk in "[-0-9eE.,:\\[\\]{}\" a-z]{0,12}") {
        static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
        let text = TEXT.get_or_init(|| serde_json::to_string_pretty(&cert()).unwrap());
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

    /// Random numbers in a cell's corners, its rho, the domain and the offset never panic;
    /// a valid verdict needs them where the valid certificate has them.
    #[test]
    fn random_numbers_in_cells_and_domain_never_panic(
        cell in 0usize..32,
        key in 0usize..4,
        idx in 0usize..4,
        x in prop_oneof![Just(0.0), Just(-0.0), Just(4.0), Just(1e12), -5.0..5.0f64],
    ) {
        let base = cert();
        let c = with(&base, |c| match key {
            0 => c["coverage"]["cells"][cell]["lower"][idx.min(2)] = json!(x),
            1 => c["coverage"]["cells"][cell]["upper"][idx.min(2)] = json!(x),
            2 => c["coverage"]["cells"][cell]["rho"] = json!(x),
            _ => {
                let k = if idx < 3 { "lower" } else { "upper" };
                c["scenario"]["init"]["domain"][k][idx % 3] = json!(x);
            }
        });
        let v = check(&c);
        if matches!(v, Verdict::Valid(_)) {
            // Only a larger rho (still < r0 and fitting the XY cells) or an unchanged value.
            prop_assert!(key == 2 || c == base, "{:?}", v);
        }
    }
}
