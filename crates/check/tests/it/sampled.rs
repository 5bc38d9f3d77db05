//! Robust sampled-data certificates (DESIGN.md §4.2): a shipped continuous certificate made
//! sampled by honest constants computed here in f64 (nalgebra), which must check valid, and a
//! mutation corpus of every new field, each rejected with a message naming it.
use nalgebra::DMatrix;
use playsafe_check::{check_str, CheckOptions, Verdict};
use serde_json::{json, Value};
use std::time::Instant;

mod corpus;

fn load(name: &str) -> Value {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../certificates/{name}.cert.json"));
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn mat(v: &Value) -> DMatrix<f64> {
    let rows = v.as_array().unwrap();
    let n = rows[0].as_array().unwrap().len();
    DMatrix::from_fn(rows.len(), n, |i, j| f(&rows[i][j]))
}

/// The 4-state plants' `A`: per axis `[0 1; −stiffness damping]`.
fn core_a(plant: &Value) -> DMatrix<f64> {
    let (s, d) = (f(&plant["stiffness"]), f(&plant["damping"]));
    let mut a = DMatrix::zeros(4, 4);
    for o in [0, 2] {
        a[(o, o + 1)] = 1.0;
        a[(o + 1, o)] = -s;
        a[(o + 1, o + 1)] = d;
    }
    a
}

/// `B`: ones at rows 1 and 3.
fn core_b() -> DMatrix<f64> {
    let mut b = DMatrix::zeros(4, 2);
    b[(1, 0)] = 1.0;
    b[(3, 1)] = 1.0;
    b
}

/// `(Φ(s), Γ(s))` from the exponential of `[A I; 0 0] s`.
fn phi_gam(a: &DMatrix<f64>, s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut big = DMatrix::zeros(2 * n, 2 * n);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * s));
    big.view_mut((0, n), (n, n))
        .copy_from(&(DMatrix::identity(n, n) * s));
    let e = big.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, n)).into_owned(),
    )
}

fn norm2(x: &DMatrix<f64>) -> f64 {
    x.singular_values().max()
}

/// The honest constants of a trajectory, as the checker checks them, each × (1 + margin).
struct Gains {
    growth: f64,
    bk_pp: f64,
    bk_2p: f64,
    b_2p: f64,
    k_norm: f64,
    lambda: f64,
    mu: f64,
    beta: f64,
    gamma: f64,
}

fn gains(a: &DMatrix<f64>, t: &Value, h: f64, grid: usize, margin: f64) -> Gains {
    let up = |x: f64| x * (1.0 + margin) + 1e-15;
    let p = mat(&t["P"]);
    let k = mat(&t["K"]);
    let l = p.clone().cholesky().unwrap().l();
    let lt = l.transpose();
    let lt_inv = lt.clone().try_inverse().unwrap();
    let pp = |x: &DMatrix<f64>| norm2(&(&lt * x * &lt_inv));
    let sym = &lt_inv.transpose() * (&p * a + a.transpose() * &p) * &lt_inv;
    let growth = up((sym.symmetric_eigen().eigenvalues.max() / 2.0).max(0.0));
    let bk = core_b() * &k;
    let bk_pp = up(pp(&bk));
    let m = |s: f64| {
        let (phi, gam) = phi_gam(a, s);
        phi + gam * &bk
    };
    let w = h / grid as f64;
    let sup = (0..grid)
        .map(|j| pp(&m(j as f64 * h / grid as f64)))
        .fold(0.0, f64::max);
    let bk_2p = up(norm2(&(&lt * &bk)));
    let b_2p = up(norm2(&(&lt * core_b())));
    let he = h * (growth * h).exp();
    Gains {
        growth,
        bk_pp,
        bk_2p,
        b_2p,
        k_norm: up(norm2(&k)),
        lambda: up(pp(&m(h))),
        mu: up((growth * w).exp() * (sup + w * bk_pp)),
        beta: up(he * bk_2p),
        gamma: up(he * b_2p),
    }
}

/// The sampled tube in plain f64 (defects neglected): the goal radius and the largest `|θ̇|`
/// (rigid object, `c` its `sqrt(a² + b²)/I`), as the checker computes them.
fn simulate(t: &Value, g: &Gains, h: f64, d: f64, e: f64, c: Option<f64>) -> (f64, f64) {
    let (su, mut r) = (f(&t["sigma_u"]), f(&t["r0"]));
    let (mut th, mut th_max) = (0.0f64, 0.0f64);
    for w in t["omega"].as_array().unwrap() {
        let rho = su * r + g.k_norm * e;
        let delta = match c {
            None => d,
            Some(c) => {
                let wn = f(&w[0]).hypot(f(&w[1])) + rho;
                let tau = c * (wn + d);
                th_max = th_max.max(th);
                let hold = e + h * th + h * h * tau / 2.0;
                th += h * tau;
                d + hold * wn
            }
        };
        r = g.lambda * r + g.beta * e + g.gamma * delta;
    }
    (r, th_max.max(th))
}

/// The continuous certificate `name` with `r0` and the Init box halved (exactly: the ellipse
/// matrix × 4, the box and its cell ×½, so the cover stays exact), and for the rigid object
/// the inertia 0.5 → 50 (`θ̈ = (a F1 − b F2)/I`, so the `θ̇` enclosure grows 100 times slower;
/// the linear core does not depend on it). The shipped tube has no room for `D > 0`: its
/// goal budget is used up by `r0 = 1` (the sampled `λ` is the continuous `e^{−αh}` to 1e-5),
/// and the shipped rigid object's `θ̇` enclosure (≈ 5 rad/s at the goal) makes the hold
/// mismatch alone larger than the goal.
fn shrunk(name: &str) -> Value {
    let mut c = scaled(load(name), 2.0);
    if c["scenario"]["plant"]["kind"] == "rigid-object" {
        c["scenario"]["plant"]["inertia"] = json!(50.0);
    }
    c
}

/// `r0`, the Init box and its cells divided by `s`, the ellipse matrices × `s²` (exact for a
/// power of two).
fn scaled(mut c: Value, s: f64) -> Value {
    for t in c["trajectories"].as_array_mut().unwrap() {
        t["r0"] = json!(f(&t["r0"]) / s);
        for i in 0..2 {
            for j in 0..2 {
                t["ellipse"]["m"][i][j] = json!(f(&t["ellipse"]["m"][i][j]) * s * s);
            }
        }
    }
    let dom = &mut c["scenario"]["init"]["domain"];
    for end in ["lower", "upper"] {
        dom[end] = json!([f(&dom[end][0]) / s, f(&dom[end][1]) / s]);
    }
    for cell in c["coverage"]["cells"].as_array_mut().unwrap() {
        for end in ["lower", "upper"] {
            cell[end] = json!([f(&cell[end][0]) / s, f(&cell[end][1]) / s]);
        }
    }
    c
}

/// The certificate `c` made sampled for `D`, `E`, grid `J`: `alpha = 0` and the honest
/// constants (relative margin `1e-6`). Returns it and the simulated goal radius.
fn make_from(mut c: Value, d: f64, e: f64, grid: usize) -> (Value, f64) {
    let h = f(&c["scenario"]["h"]);
    let plant = c["scenario"]["plant"].clone();
    let a = core_a(&plant);
    let spin = (plant["kind"] == "rigid-object")
        .then(|| f(&plant["a"]).hypot(f(&plant["b"])) / f(&plant["inertia"]));
    c["sampled"] = json!({"period": h, "hold": "zero-order", "disturbance": d, "state_error": e, "grid": grid});
    let mut radius = 0.0f64;
    for t in c["trajectories"].as_array_mut().unwrap() {
        let g = gains(&a, t, h, grid, 1e-6);
        let (r, th) = simulate(t, &g, h, d, e, spin);
        radius = radius.max(r);
        t["alpha"] = json!(0.0);
        t["sampled"] = json!({
            "growth": g.growth, "bk_pp": g.bk_pp, "bk_2p": g.bk_2p, "b_2p": g.b_2p,
            "k_norm": g.k_norm, "lambda": g.lambda, "mu": g.mu, "beta": g.beta, "gamma": g.gamma,
        });
        if spin.is_some() {
            t["sampled"]["thetadot_max"] = json!(th * (1.0 + 1e-6) + 1e-12);
        }
    }
    (c, radius)
}

fn verdict(c: &Value) -> Verdict {
    check_str(&c.to_string(), &CheckOptions::default())
}

/// The valid sampled test certificates: the point mass (`D = 0.01`, `E = 0.001`) and the
/// rigid object (`D = 0.005`, `E = 0.001`), grid 32.
fn bases() -> Vec<(&'static str, Value)> {
    vec![
        (
            "point-mass",
            make_from(shrunk("point-mass"), 0.01, 0.001, 32).0,
        ),
        (
            "rigid-object",
            make_from(shrunk("rigid-object"), 0.005, 0.001, 32).0,
        ),
    ]
}

#[test]
fn constructed_sampled_certificates_are_valid() {
    for (name, d, e, grid) in [
        ("point-mass", 0.01, 0.001, 32),
        ("point-mass", 0.0, 0.0, 1),
        ("point-mass", 0.01, 0.0, 1024),
        ("rigid-object", 0.005, 0.001, 32),
        ("rigid-object", 0.0, 0.0, 8),
    ] {
        let (c, r) = make_from(shrunk(name), d, e, grid);
        let t0 = Instant::now();
        let v = verdict(&c);
        eprintln!(
            "{name}, D = {d}, E = {e}, J = {grid}: simulated r_kg = {r:.4}: {v:?} in {:.3} s",
            t0.elapsed().as_secs_f64()
        );
        assert!(v.is_valid(), "{name} D = {d} E = {e} J = {grid}: {v:?}");
    }
}

/// A sampled certificate claims no decay: with `K = 0` the open-loop plant grows in the
/// `P`-norm (`λ ≈ 1.01`, the decay LMI fails even for `α = 0`), yet a small enough tube
/// (`r0`, Init ÷ 128) still reaches Goal, and the certificate is valid as a sampled one while
/// the same numbers as a continuous certificate are rejected by the decay LMI.
#[test]
fn a_sampled_certificate_claims_no_decay() {
    let mut c = scaled(load("point-mass"), 128.0);
    c["trajectories"][0]["K"] = json!(vec![vec![0.0; 4]; 2]);
    c["trajectories"][0]["sigma_u"] = json!(0.0);
    let (sampled, r) = make_from(c, 0.0, 0.0, 16);
    let lambda = f(&sampled["trajectories"][0]["sampled"]["lambda"]);
    assert!(lambda > 1.005, "{lambda}");
    let v = verdict(&sampled);
    eprintln!("K = 0: λ = {lambda}, r_kg = {r}: {v:?}");
    assert!(v.is_valid(), "{v:?}");
    let mut continuous = sampled.clone();
    continuous.as_object_mut().unwrap().remove("sampled");
    continuous["trajectories"][0]
        .as_object_mut()
        .unwrap()
        .remove("sampled");
    assert!(
        matches!(verdict(&continuous), Verdict::Invalid(e) if e.contains("decay LMI")),
        "continuous K = 0"
    );
}

fn expect(c: &Value, words: &[&str], what: &str) -> Result<(), String> {
    match verdict(c) {
        Verdict::Invalid(e) if words.iter().any(|w| e.contains(w)) => Ok(()),
        v => Err(format!(
            "{what}: expected invalid naming {words:?}, got {v:?}"
        )),
    }
}

fn expect_unreadable(text: &str, words: &[&str], what: &str) -> Result<(), String> {
    match check_str(text, &CheckOptions::default()) {
        Verdict::Unreadable(e) if words.iter().any(|w| e.contains(w)) => Ok(()),
        v => Err(format!(
            "{what}: expected unreadable naming {words:?}, got {v:?}"
        )),
    }
}

/// The per-trajectory constants but `thetadot_max`.
const FIELDS: [&str; 9] = [
    "growth", "bk_pp", "bk_2p", "b_2p", "k_norm", "lambda", "mu", "beta", "gamma",
];

/// `n` copies of the first trajectory cut to one step (ids 0..n), the cover left as it is.
fn copies(c: &Value, n: usize) -> Value {
    let mut c = c.clone();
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
    c
}

/// Each sampled trajectory costs its `J + 6` extra exact LMIs: many trajectories with a fine
/// grid are refused before any work, as many with the default grid are checked.
#[test]
fn the_work_limit_counts_the_sampled_lmis() {
    for (grid, n, refused) in [(1024, 100, true), (1024, 40, false), (32, 500, false)] {
        let (c, _) = make_from(shrunk("point-mass"), 0.01, 0.001, grid);
        let many = copies(&c, n);
        let t0 = Instant::now();
        let v = verdict(&many);
        let secs = t0.elapsed().as_secs_f64();
        eprintln!("{n} short sampled trajectories, J = {grid}: {v:?} in {secs:.2} s");
        let limit = matches!(&v, Verdict::Unreadable(e) if e.contains("limits exceeded"));
        assert_eq!(limit, refused, "J = {grid} × {n}: {v:?}");
        // The one-step copies miss the goal: they are checked, not refused.
        assert!(
            refused || matches!(&v, Verdict::Invalid(e) if e.contains("goal")),
            "{v:?}"
        );
    }
    // A hostile grid is refused before any trajectory is checked: counted at its cap (1024)
    // by the work limit, then named.
    let (c, _) = make_from(shrunk("point-mass"), 0.01, 0.001, 32);
    for (n, words) in [
        (2000, "limits exceeded"),
        (2, "sampled.grid = 1000000000000"),
    ] {
        let mut many = copies(&c, n);
        many["sampled"]["grid"] = json!(1_000_000_000_000u64);
        let t0 = Instant::now();
        let v = verdict(&many);
        eprintln!(
            "{n} trajectories, grid 10^12: {v:?} in {:.2} s",
            t0.elapsed().as_secs_f64()
        );
        assert!(
            matches!(&v, Verdict::Invalid(e) | Verdict::Unreadable(e) if e.contains(words)),
            "{v:?}"
        );
    }
}

/// The synthesis' sampled certificates (`playsafe certify --max-disturbance`), when present:
/// valid and bound to their scenario files and recordings; the constants shrunk by 1e-3 and
/// `D × 10` are rejected.
#[test]
fn the_shipped_sampled_certificates_if_present() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let opts = CheckOptions {
        data_root: Some(root.clone()),
        scenario: playsafe_check::ScenarioSource::Folder(root.join("datasets")),
    };
    for name in ["point-mass.sampled", "rigid-object.sampled"] {
        let path = root.join(format!("certificates/{name}.cert.json"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            eprintln!("{} absent: skipped", path.display());
            continue;
        };
        let t0 = Instant::now();
        let v = check_str(&text, &opts);
        eprintln!("{name}: {v} in {:.3} s", t0.elapsed().as_secs_f64());
        assert!(
            matches!(&v, Verdict::Valid(b) if b.complete()),
            "{name}: {v:?}"
        );
        let base: Value = serde_json::from_str(&text).unwrap();
        let mut fields = FIELDS.to_vec();
        if base["trajectories"][0]["sampled"]["thetadot_max"].is_number() {
            fields.push("thetadot_max");
        }
        for key in fields {
            let mut c = base.clone();
            let x = &mut c["trajectories"][0]["sampled"][key];
            *x = json!(f(x) * (1.0 - 1e-3));
            let field = format!("sampled.{key} = ");
            expect(&c, &[&field], &format!("{name}: {key} × (1 − 1e-3)")).unwrap();
        }
        let mut c = base.clone();
        let d = &mut c["sampled"]["disturbance"];
        *d = json!(f(d) * 10.0);
        expect(
            &c,
            &["goal", "unsafe", "input", "thetadot_max"],
            &format!("{name}: D × 10"),
        )
        .unwrap();
    }
}

fn base_text() -> &'static (Value, String) {
    static BASE: std::sync::OnceLock<(Value, String)> = std::sync::OnceLock::new();
    BASE.get_or_init(|| {
        let (c, _) = make_from(shrunk("rigid-object"), 0.005, 0.001, 8);
        let text = c.to_string();
        (c, text)
    })
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

    /// Any number in any new field, and random edits of the text: a verdict, never a panic.
    #[test]
    fn random_sampled_fields_never_panic(
        field in 0usize..15,
        x in proptest::prelude::any::<f64>(),
        n in proptest::prelude::any::<i64>(),
        integer in proptest::prelude::any::<bool>(),
    ) {
        let (base, _) = base_text();
        let mut c = base.clone();
        let val = if integer { json!(n) } else { serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number) };
        let top = ["period", "disturbance", "state_error", "grid", "hold"];
        if field < top.len() {
            c["sampled"][top[field]] = val;
        } else {
            let mut keys = FIELDS.to_vec();
            keys.push("thetadot_max");
            c["trajectories"][0]["sampled"][keys[field - top.len()]] = val;
        }
        let _ = verdict(&c);
    }

    #[test]
    fn random_edits_of_a_sampled_certificate_never_panic(pos in 0usize..1_000_000, len in 0usize..40, junk in "[-0-9eE.,:\\[\\]{}\" a-z_]{0,12}") {
        let (_, text) = base_text();
        let mut a = pos % text.len();
        while !text.is_char_boundary(a) { a -= 1; }
        let mut b = (a + len).min(text.len());
        while !text.is_char_boundary(b) { b -= 1; }
        let edited = format!("{}{}{}", &text[..a], junk, &text[b..]);
        let v = check_str(&edited, &CheckOptions::default());
        if edited == *text {
            proptest::prop_assert!(v.is_valid());
        }
    }
}
