//! The centred form of the input bands ([`band_enclosures`]): it encloses the maps at the
//! points of the tube (`q̄ + e`, `ω* + K e` with `e` in the ellipsoid), it is narrower than the
//! naive enclosure on small boxes, and on the shipped quadrotor certificate it is measured
//! against the naive one.

use super::*;
use crate::plant::{Car, Quad};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use proptest::prelude::*;

const QUAD: Flat = Flat::Quad(Quad {
    mass: 1.0,
    gravity: 9.81,
    drag: 0.1,
    wind: [2.0, 0.0],
});
const CAR: Flat = Flat::Car(Car {
    wheelbase: 0.5,
    speed: [0.5, 2.0],
});

/// The plant's maps at a point, as narrow intervals (the plain values are their midpoints).
fn at(flat: &Flat, q: &[f64], w: [f64; 2]) -> Vec<I> {
    let q: Vec<I> = q.iter().map(|&x| I::pt(x)).collect();
    flat.band(&q, w.map(I::pt))
}

fn naive(flat: &Flat, qb: &[I], gq: &[f64], w: [f64; 2], ru: f64) -> Vec<I> {
    let grown: Vec<I> = qb
        .iter()
        .zip(gq)
        .map(|(x, &g)| *x + I::new(-g, g))
        .collect();
    flat.band(&grown, w.map(|x| I::pt(x) + I::new(-ru, ru)))
}

/// A tube around a random box: `P = MᵀM + I/10`, the claimed gains `σ_q,i = √(P⁻¹)_ii`,
/// `σ_u = √λmax(K P⁻¹ Kᵀ)` (each times `1 + 10⁻⁹`), and the error `e = r L⁻ᵀ z` (`P = LLᵀ`,
/// `‖z‖ ≤ 1`, so `‖e‖_P ≤ r`).
struct Tube {
    qb: Vec<I>,
    gq: Vec<f64>,
    ru: f64,
    k: Vec<Vec<f64>>,
    e: Vec<f64>,
}

fn tube(n: usize, lo: &[f64], wid: &[f64], m: &[f64], k: &[f64], r: f64, z: &[f64]) -> Tube {
    let mm = DMatrix::from_fn(n, n, |i, j| m[i * n + j]);
    let p = mm.transpose() * &mm + DMatrix::identity(n, n) * 0.1;
    let pinv = p.clone().try_inverse().unwrap();
    let km = DMatrix::from_fn(2, n, |j, i| k[j * n + i]);
    let margin = 1.0 + 1e-9;
    let su = SymmetricEigen::new(&km * &pinv * km.transpose())
        .eigenvalues
        .max()
        .sqrt()
        * margin;
    let zn = DVector::from_fn(n, |i, _| z[i]);
    let zn = if zn.norm() > 1.0 { &zn / zn.norm() } else { zn };
    let l = p.cholesky().unwrap().l();
    let e = l.transpose().try_inverse().unwrap() * zn * (r * (1.0 - 1e-9));
    Tube {
        qb: (0..n).map(|i| I::new(lo[i], lo[i] + wid[i])).collect(),
        gq: (0..n)
            .map(|i| up_mul(r, pinv[(i, i)].sqrt() * margin))
            .collect(),
        ru: up_mul(r, su),
        k: (0..2)
            .map(|j| (0..n).map(|i| k[j * n + i]).collect())
            .collect(),
        e: e.iter().copied().collect(),
    }
}

fn inside(x: I, v: I) -> bool {
    let m = 0.5 * (v.lo + v.hi);
    let tol = 1e-12 * (1.0 + m.abs());
    x.lo - tol <= m && m <= x.hi + tol
}

/// The plant at its nominal: a quadrotor near hover (`a_y ≥ 9.81 − 1.2`), a car driving at
/// a speed of at least 0.9.
fn base(flat: &Flat, c: &[f64]) -> Vec<f64> {
    match flat {
        Flat::Quad(_) => c[..8].to_vec(),
        Flat::Car(_) => vec![c[0], c[1], 0.9 + c[2].abs(), c[3]],
    }
}

#[allow(clippy::too_many_arguments)]
fn check_points(
    flat: &Flat,
    c: &[f64],
    wid: &[f64],
    m: &[f64],
    k: &[f64],
    r: f64,
    z: &[f64],
    t: &[f64],
) -> Result<(), TestCaseError> {
    let n = if matches!(flat, Flat::Quad(_)) { 8 } else { 4 };
    let lo = base(flat, c);
    let tb = tube(n, &lo, wid, m, k, r, z);
    let w = [c[8], c[9]];
    let u = band_enclosures(flat, &tb.qb, &tb.gq, w, tb.ru, &tb.k).unwrap();
    let nv = naive(flat, &tb.qb, &tb.gq, w, tb.ru);
    // A point of the nominal box, moved by e; the input moved by K e.
    let q: Vec<f64> = (0..n).map(|i| lo[i] + t[i] * wid[i] + tb.e[i]).collect();
    let ke = |j: usize| (0..n).map(|i| tb.k[j][i] * tb.e[i]).sum::<f64>();
    let p = at(flat, &q, [w[0] + ke(0), w[1] + ke(1)]);
    for l in 0..u.len() {
        prop_assert!(inside(u[l], p[l]), "{}: {:?} ∌ {:?}", l, u[l], p[l]);
        prop_assert!(nv[l].lo <= u[l].lo && u[l].hi <= nv[l].hi);
    }
    Ok(())
}

proptest! {
    #[test]
    fn the_centred_form_contains_the_maps_along_the_tube(
        c in proptest::collection::vec(-1.0..1.0f64, 10),
        wid in proptest::collection::vec(0.0..0.1f64, 8),
        m in proptest::collection::vec(-1.0..1.0f64, 64),
        k in proptest::collection::vec(-3.0..3.0f64, 16),
        r in 0.0..0.05f64,
        z in proptest::collection::vec(-1.0..1.0f64, 8),
        t in proptest::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64], 8),
    ) {
        check_points(&QUAD, &c, &wid, &m, &k, r, &z, &t)?;
        check_points(&CAR, &c, &wid[..4], &m[..16], &k[..8], 4.0 * r, &z[..4], &t[..4])?;
    }

    #[test]
    fn on_small_boxes_the_centred_form_is_narrower(
        c in proptest::collection::vec(-1.0..1.0f64, 10),
        wid in proptest::collection::vec(1e-5..1e-3f64, 8),
        g in proptest::collection::vec(1e-5..1e-3f64, 8),
        k in proptest::collection::vec(-3.0..3.0f64, 16),
    ) {
        // The ω box the error box itself allows, |(K e)_j| ≤ Σ_i |K_ji| g_i: then the centred
        // form's first-order terms are at most the naive ones, which also pay for the
        // dependency between the repeated variables of u2, a and tan δ.
        for (flat, n, bands) in [(QUAD, 8, &[1][..]), (CAR, 4, &[1, 2][..])] {
            let lo = base(&flat, &c);
            let qb: Vec<I> = (0..n).map(|i| I::new(lo[i], lo[i] + wid[i])).collect();
            let kr: Vec<Vec<f64>> = (0..2).map(|j| k[j * n..(j + 1) * n].to_vec()).collect();
            let ru = (0..2)
                .map(|j| (0..n).map(|i| kr[j][i].abs() * g[i]).sum::<f64>())
                .fold(0.0, f64::max);
            let w = [c[8], c[9]];
            let u = band_enclosures(&flat, &qb, &g[..n], w, ru, &kr).unwrap();
            let nv = naive(&flat, &qb, &g[..n], w, ru);
            for &l in bands {
                let (cw, nw) = (u[l].hi - u[l].lo, nv[l].hi - nv[l].lo);
                prop_assert!(cw < nw, "band {}: centred width {} ≥ naive {}", l, cw, nw);
            }
        }
    }
}

#[test]
fn a_singular_box_gives_nan() {
    // The car's speed box reaching 0: no enclosure (every band test on it fails).
    let qb = [I::pt(0.0), I::pt(0.0), I::new(-0.1, 0.1), I::pt(0.0)];
    let u = band_enclosures(
        &CAR,
        &qb,
        &[0.0; 4],
        [0.0, 0.0],
        0.0,
        &[vec![0.0; 4], vec![0.0; 4]],
    );
    assert!(u.unwrap()[1].lo.is_nan());
    // A tube box of the wrong dimension is an error, not a panic.
    assert!(band_enclosures(&CAR, &[I::pt(1.0); 8], &[0.0; 8], [0.0; 2], 0.0, &[]).is_err());
}

/// Measured on the shipped quadrotor certificate, naive against centred (∩ naive): the widest
/// `u2` enclosure, the largest `|u2|` bound and the largest factor of `r0` the bands admit,
/// and where `|u2|` is largest, the centred form alone. A measurement, printed:
/// `cargo test --release -p playsafe-check --lib shipped_quadrotor -- --ignored --nocapture`.
#[test]
#[ignore]
fn shipped_quadrotor_bands_naive_and_centred() {
    let (cert, core, flow, flat, bands) = shipped_quadrotor();
    let s = &cert.scenario;
    let t = &cert.trajectories[0];
    // [naive, centred alone] of (u1, u2) on every sub-interval of the tube from r0 · scale.
    let sweep = |scale: f64, each: &mut dyn FnMut(usize, &[[I; 2]])| {
        let pi = im(&t.p);
        let decay = exp_neg_upper(t.alpha, s.h);
        let mut r = t.r0 * scale;
        for step in 0..t.goal_step as usize {
            let nominal = Nominal::new(&core, t, step);
            let w = [t.omega[step][0], t.omega[step][1]];
            let ru = up_mul(r, t.sigma_u);
            let gq: Vec<f64> = t.sigma_q.iter().map(|&x| up_mul(r, x)).collect();
            for sub in &flow.subs {
                each(
                    step,
                    &centred::<10>(&flat, &nominal.at(sub), &gq, w, ru, &t.k),
                );
            }
            r = up_add(up_mul(decay, r), defect(&flow, &nominal, &pi, t, step));
        }
    };
    let (mut wide, mut big, mut worst) = ([0.0f64; 2], [0.0f64; 2], (0, [I::pt(0.0); 2]));
    let (mut subs, mut narrower) = (0, [0; 2]);
    sweep(1.0, &mut |step, u| {
        subs += 1;
        for l in 0..2 {
            let [nv, c] = u[l];
            narrower[l] += usize::from(c.hi - c.lo < nv.hi - nv.lo);
        }
        let [nv, c] = u[1];
        for (i, x) in [nv, meet(nv, c)].iter().enumerate() {
            wide[i] = wide[i].max(x.hi - x.lo);
            if x.hi.max(-x.lo) > big[i] {
                big[i] = x.hi.max(-x.lo);
                if i == 0 {
                    worst = (step, u[1]);
                }
            }
        }
    });
    let largest = |centred: bool| {
        let (mut lo, mut hi) = (0.0, 8.0);
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            let mut ok = true;
            sweep(mid, &mut |_, u| {
                ok &= bands.iter().zip(u).all(|(b, &[nv, c])| {
                    let x = if centred { meet(nv, c) } else { nv };
                    b.lo <= x.lo && x.hi <= b.hi
                })
            });
            if ok {
                lo = mid
            } else {
                hi = mid
            }
        }
        lo
    };
    let (fn_, fc) = (largest(false), largest(true));
    eprintln!(
        "quadrotor-2d, r0 = {}: widest u2 enclosure naive {:.4}, centred ∩ naive {:.4}; max |u2| naive {:.4}, centred ∩ naive {:.4}; largest factor of r0 the bands admit: naive {fn_:.4} (r0 ≤ {:.4}), centred ∩ naive {fc:.4} (r0 ≤ {:.4}); at the largest |u2| (step {}) naive {:?}, centred alone {:?}; the centred form alone is narrower on {:?} (u1, u2) of {subs} sub-intervals",
        t.r0, wide[0], wide[1], big[0], big[1], fn_ * t.r0, fc * t.r0, worst.0, worst.1[0], worst.1[1], narrower
    );
    // The shipped certificate's r0 is set with the conditioned slices (issue 21): the naive and
    // centred forms alone need not admit it.
    assert!(wide[1] <= wide[0] && big[1] <= big[0] && fc >= fn_);
}

/// The maps are evaluated on [`Num`]: the dual evaluation's values are the naive ones.
#[test]
fn the_dual_values_are_the_naive_enclosures() {
    let q: Vec<I> = (0..8)
        .map(|i| I::new(0.1 * i as f64, 0.1 * i as f64 + 0.05))
        .collect();
    let w = [I::new(0.0, 0.1), I::new(-0.2, 0.1)];
    let d: Vec<Dual<10>> = (0..8).map(|i| Dual::var(q[i], i)).collect();
    let dw = [Dual::var(w[0], 8), Dual::var(w[1], 9)];
    let v: Vec<I> = QUAD.band(&d, dw).iter().map(|x| x.v).collect();
    assert_eq!(v, QUAD.band(&q, w));
}

/// Measured on the tube box of the hand-built car certificate of the integration tests
/// (`r0 = 0.0158`, `σ_q = (1, 1, √5, √5)`, `σ_u = √37`, `K` = −(2, 3) per axis), at speed 1
/// with lateral acceleration `a_lat`: naive against centred ∩ naive, printed with
/// `-- --ignored --nocapture`.
#[test]
#[ignore]
fn car_bands_naive_and_centred() {
    let r = (2.5e-4f64).sqrt();
    let gq: Vec<f64> = [1.0, 1.0, 5f64.sqrt(), 5f64.sqrt()]
        .iter()
        .map(|s| r * s)
        .collect();
    let ru = r * 37f64.sqrt();
    let k = vec![vec![-2.0, 0.0, -3.0, 0.0], vec![0.0, -2.0, 0.0, -3.0]];
    for (scale, a_lat) in [(1.0, 0.0), (1.0, 1.2), (0.1, 0.0), (0.1, 1.2)] {
        let gs: Vec<f64> = gq.iter().map(|g| g * scale).collect();
        let qb = [
            I::new(0.0, 0.02),
            I::pt(0.0),
            I::pt(1.0),
            I::new(0.0, 0.02 * a_lat),
        ];
        let both = centred::<6>(&CAR, &qb, &gs, [0.0, a_lat], ru * scale, &k);
        let show: Vec<String> = ["s", "a", "tan δ"]
            .iter()
            .zip(&both)
            .map(|(name, [nv, c])| {
                let m = meet(*nv, *c);
                format!(
                    "{name}: naive width {:.4}, centred alone {:.4}, ∩ {:.4}",
                    nv.hi - nv.lo,
                    c.hi - c.lo,
                    m.hi - m.lo
                )
            })
            .collect();
        eprintln!(
            "car, r = {:.4}, a_lat = {a_lat}: {}",
            r * scale,
            show.join("; ")
        );
    }
}

/// A small car tube in a curve, where the centred (and polar) forms are the narrower: a
/// steering band between the intersection's upper end and the naive one holds only by them, and
/// a failure names the intersection.
#[test]
fn the_centred_form_holds_a_band_the_naive_enclosure_leaves() {
    let r = 0.0016;
    let gq: Vec<f64> = [1.0, 1.0, 5f64.sqrt(), 5f64.sqrt()]
        .iter()
        .map(|s| r * s)
        .collect();
    let ru = r * 37f64.sqrt();
    let k = vec![vec![-2.0, 0.0, -3.0, 0.0], vec![0.0, -2.0, 0.0, -3.0]];
    let qb = [
        I::new(0.0, 0.02),
        I::pt(0.0),
        I::pt(1.0),
        I::new(0.0, 0.024),
    ];
    let w = [0.0, 1.2];
    let [nv, c] = centred::<6>(&CAR, &qb, &gq, w, ru, &k)[2];
    let m = band_enclosures(&CAR, &qb, &gq, w, ru, &k).unwrap()[2];
    assert!(
        m.hi <= meet(nv, c).hi && meet(nv, c).hi < nv.hi,
        "{nv:?} {c:?} {m:?}"
    );
    let band = |hi: f64| Band {
        name: "steering tan δ",
        lo: -1.0,
        hi,
        note: String::new(),
    };
    let mut bands = vec![band(0.5 * (m.hi + nv.hi))];
    bands.insert(
        0,
        Band {
            name: "speed s",
            lo: 0.5,
            hi: 2.0,
            note: String::new(),
        },
    );
    bands.insert(
        1,
        Band {
            name: "acceleration a",
            lo: -10.0,
            hi: 10.0,
            note: String::new(),
        },
    );
    // Without a P to condition on (no slices): the cheap path alone decides.
    let size = Size { r, gq, ru };
    let check = |bands: &[Band]| {
        check_band(
            &CAR,
            bands,
            &qb,
            w,
            &size,
            &mut Conditioner::new(&[], &k, budget()),
        )
    };
    assert!(check(&bands).is_ok());
    bands[2] = band(m.hi.next_down());
    let e = check(&bands).unwrap_err();
    assert!(
        e.starts_with(&format!("steering tan δ ∈ [{}, {}] leaves", m.lo, m.hi)),
        "{e}"
    );
}

/// Measured on the shipped quadrotor certificate: the largest factor of `r0` its input bands
/// admit along the tube (bands only, from `r0 · factor`), without and with the conditioned
/// slices, and the time of one pass at that factor. A measurement, printed:
/// `cargo test -p playsafe-check --lib shipped_quadrotor_sliced -- --ignored --nocapture`.
#[test]
#[ignore]
fn shipped_quadrotor_sliced() {
    let (cert, core, flow, flat, bands) = shipped_quadrotor();
    let s = &cert.scenario;
    let t = &cert.trajectories[0];
    let none: Vec<Vec<f64>> = Vec::new();
    let holds = |scale: f64, sliced: bool| {
        let pi = im(&t.p);
        let decay = exp_neg_upper(t.alpha, s.h);
        let mut r = t.r0 * scale;
        // Without a P to condition on, no slices.
        let mut cond = Conditioner::new(if sliced { &t.p } else { &none }, &t.k, budget());
        for step in 0..t.goal_step as usize {
            let nominal = Nominal::new(&core, t, step);
            let w = [t.omega[step][0], t.omega[step][1]];
            let size = Size {
                r,
                gq: t.sigma_q.iter().map(|&x| up_mul(r, x)).collect(),
                ru: up_mul(r, t.sigma_u),
            };
            for sub in &flow.subs {
                if check_band(&flat, &bands, &nominal.at(sub), w, &size, &mut cond).is_err() {
                    return false;
                }
            }
            r = up_add(up_mul(decay, r), defect(&flow, &nominal, &pi, t, step));
        }
        true
    };
    let mut found = [0.0; 2];
    for (sliced, f) in [false, true].into_iter().zip(&mut found) {
        let (mut lo, mut hi) = (0.5, 3.0);
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if holds(mid, sliced) {
                lo = mid
            } else {
                hi = mid
            }
        }
        let start = std::time::Instant::now();
        holds(lo, sliced);
        eprintln!(
            "quadrotor-2d, r0 = {}: slices {sliced}: largest factor {lo:.4} (r0 ≤ {:.4}), one pass at it {:?}",
            t.r0,
            lo * t.r0,
            start.elapsed()
        );
        *f = lo;
    }
    // With the slices the shipped r0 holds (measured 1.0113×; 0.6454× without them).
    assert!(found[1] >= found[0] && found[1] >= 1.0);
}

/// A full budget that lives as long as the test.
fn budget() -> &'static crate::geometry::Budget {
    Box::leak(Box::new(crate::geometry::Budget::new()))
}

/// The shipped quadrotor certificate with its core, flow and bands (for the measurements).
fn shipped_quadrotor() -> (crate::format::Cert, Core, Flow, Flat, Vec<Band>) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../certificates/quadrotor-2d.cert.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let cert: crate::format::Cert = serde_json::from_str(&text).unwrap();
    let s = &cert.scenario;
    let core = crate::plant::core(&s.plant).unwrap();
    let flow = flow(&core.a, s.h).unwrap();
    let Bound::Band(flat, bands) = crate::plant::bound(&core, &s.input).unwrap() else {
        panic!("the quadrotor has bands");
    };
    (cert, core, flow, flat, bands)
}
