//! The conditioned slices: the exact verification accepts the f64 data and rejects it shrunk,
//! the slice boxes contain the tube's errors, the enclosure contains the quadrotor's maps at
//! tube points and beats the whole-box enclosures on a correlated `P`; hostile `P`s give no
//! conditioning.

use super::*;
use crate::plant::Band;
use crate::plant::{Car, Quad};
use crate::tube::{band_enclosures, check_band};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use proptest::prelude::*;

const QUAD: Flat = Flat::Quad(Quad {
    mass: 1.0,
    gravity: 9.81,
    drag: 0.1,
    wind: [2.0, 0.0],
});

fn mat(m: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(m.len(), m[0].len(), |i, j| m[i][j])
}

/// `P = AAᵀ + I/10`, exactly symmetric.
fn spd(n: usize, a: &[f64]) -> Vec<Vec<f64>> {
    let a = DMatrix::from_fn(n, n, |i, j| a[i * n + j]);
    let p = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
    (0..n)
        .map(|i| (0..n).map(|j| p[(i.min(j), i.max(j))]).collect())
        .collect()
}

/// A tube of radius `r` for `P`, `K`: the claimed gains with a relative margin `1e-6`
/// (`σ_q,i = √Σ_ii`, `σ_u = √λmax(KΣKᵀ)`), and the error `e = r (1 − 10⁻¹²) L⁻ᵀ u` for
/// `P = LLᵀ` (`u` scaled into the unit ball, so `eᵀPe ≤ r²`).
fn tube(p: &[Vec<f64>], k: &[Vec<f64>], r: f64, u: &[f64]) -> (Size, Vec<f64>) {
    let (pm, km) = (mat(p), mat(k));
    let sigma = pm.clone().try_inverse().unwrap();
    let margin = 1.0 + 1e-6;
    let su = SymmetricEigen::new(&km * &sigma * km.transpose())
        .eigenvalues
        .max()
        .sqrt()
        * margin;
    let n = p.len();
    let u = DVector::from_fn(n, |i, _| u[i]);
    let u = if u.norm() > 1.0 { &u / u.norm() } else { u };
    let l = pm.cholesky().unwrap().l();
    let e = l.transpose().try_inverse().unwrap() * u * (r * (1.0 - 1e-12));
    let size = Size {
        r,
        gq: (0..n)
            .map(|i| up_mul(r, sigma[(i, i)].sqrt() * margin))
            .collect(),
        ru: up_mul(r, su),
    };
    (size, e.iter().copied().collect())
}

fn has(x: I, v: f64) -> bool {
    x.lo <= v && v <= x.hi
}

fn ke(k: &[Vec<f64>], e: &[f64]) -> [f64; 2] {
    [0, 1].map(|l| k[l].iter().zip(e).map(|(a, b)| a * b).sum())
}

fn unit() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-1.0..1.0f64, 8)
        .prop_flat_map(|u| prop_oneof![Just(u.clone()), Just(u.iter().map(|x| x * 1e3).collect())])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_slice_of_a_tube_error_contains_it(
        a in proptest::collection::vec(-1.0..1.0f64, 64),
        k in proptest::collection::vec(-3.0..3.0f64, 16),
        r in 0.0..2.0f64,
        u in unit(),
    ) {
        for n in [4, 8] {
            let p = spd(n, &a[..n * n]);
            let k: Vec<Vec<f64>> = (0..2).map(|l| k[l * n..(l + 1) * n].to_vec()).collect();
            let sigma = inverse(&p).unwrap();
            let (size, e) = tube(&p, &k, r, &u);
            let kev = ke(&k, &e);
            for i in 0..n {
                let c = Conditioning::new(&p, &sigma, &k, i);
                prop_assert!(c.is_some(), "n = {}, i = {}: not verified", n, i);
                let c = c.unwrap();
                let boxes = slice_boxes(&c, &size).unwrap();
                let mut found = false;
                for sb in boxes.iter().flatten() {
                    if has(sb.e[i], e[i]) {
                        found = true;
                        for (j, (x, v)) in sb.e.iter().zip(&e).enumerate() {
                            prop_assert!(has(*x, *v), "E_{} = {:?} ∌ {}", j, x, v);
                        }
                        for (l, (x, v)) in sb.ke.iter().zip(&kev).enumerate() {
                            prop_assert!(has(*x, *v), "KE_{} = {:?} ∌ {}", l, x, v);
                        }
                        break;
                    }
                }
                prop_assert!(found, "no slice of coordinate {} holds e_i = {}", i, e[i]);
            }
        }
    }

    #[test]
    fn the_enclosure_contains_the_maps_along_the_tube(
        c in proptest::collection::vec(-1.0..1.0f64, 10),
        wid in proptest::collection::vec(0.0..0.1f64, 8),
        a in proptest::collection::vec(-1.0..1.0f64, 64),
        k in proptest::collection::vec(-3.0..3.0f64, 16),
        r in 0.0..0.05f64,
        u in unit(),
        t in proptest::collection::vec(prop_oneof![Just(0.0), Just(1.0), 0.0..=1.0f64], 8),
    ) {
        let p = spd(8, &a);
        let k: Vec<Vec<f64>> = (0..2).map(|l| k[l * 8..(l + 1) * 8].to_vec()).collect();
        let (size, e) = tube(&p, &k, r, &u);
        let qb: Vec<I> = (0..8).map(|i| I::new(c[i], c[i] + wid[i])).collect();
        let w = [c[8], c[9]];
        let q: Vec<I> = (0..8).map(|i| I::pt(c[i] + t[i] * wid[i] + e[i])).collect();
        let kev = ke(&k, &e);
        let at = QUAD.band(&q, [I::pt(w[0] + kev[0]), I::pt(w[1] + kev[1])]);
        let mut cond = Conditioner::new(&p, &k, budget());
        for i in 0..8 {
            let c = cond.get(i).expect("verified").clone();
            let s = enclosures(&QUAD, &c, &qb, w, &size).unwrap();
            for l in 0..2 {
                // The point's own value is a narrow interval: its midpoint must be inside.
                let m = 0.5 * (at[l].lo + at[l].hi);
                let tol = 1e-12 * (1.0 + m.abs());
                prop_assert!(s[l].lo - tol <= m && m <= s[l].hi + tol, "i = {}, {}: {:?} ∌ {}", i, l, s[l], m);
            }
        }
    }
}

/// A deterministic SPD 8×8 `P` and a `K`.
fn fixed() -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let a: Vec<f64> = (0..64)
        .map(|x| f64::from((x * 7 + x / 8 * 3) % 11) / 5.0 - 1.0)
        .collect();
    let k = vec![
        vec![-7.5, 0.3, -19.25, 0.0, -17.75, 1.0, -7.0, 0.0],
        vec![0.2, -7.5, 0.0, -19.25, 0.5, -17.75, 0.0, -7.0],
    ];
    (spd(8, &a), k)
}

#[test]
fn the_exact_test_rejects_shrunk_data() {
    let (p, k) = fixed();
    let sigma = inverse(&p).unwrap();
    for i in [0, 3, 7] {
        let c = Conditioning::new(&p, &sigma, &k, i).expect("verified");
        assert!(c.verify(&p, &k));
        let mut bad = c.clone();
        bad.s *= 0.99;
        assert!(!bad.verify(&p, &k), "s shrunk, i = {i}");
        for j in (0..8).filter(|&j| j != i) {
            let mut bad = c.clone();
            bad.gamma[j] *= 0.99;
            assert!(!bad.verify(&p, &k), "γ_{j} shrunk, i = {i}");
        }
        for l in 0..2 {
            let mut bad = c.clone();
            bad.gamma_k[l] *= 0.99;
            assert!(!bad.verify(&p, &k), "γK_{l} shrunk, i = {i}");
            // A wrong slope, by a relative 1 %, is caught too.
            let mut bad = c.clone();
            bad.beta_k[l] *= 1.01;
            assert!(!bad.verify(&p, &k), "βK_{l} moved, i = {i}");
        }
    }
}

#[test]
fn hostile_matrices_give_no_conditioning() {
    let (p, k) = fixed();
    let sigma = inverse(&p).unwrap();
    let mut nan = p.clone();
    nan[2][5] = f64::NAN;
    nan[5][2] = f64::NAN;
    let mut indefinite = p.clone();
    indefinite[4][4] = -1.0;
    let mut inf = p.clone();
    inf[0][0] = f64::INFINITY;
    for bad in [&nan, &indefinite, &inf] {
        assert!(inverse(bad).is_none());
        // Even with a good Σ guess, the exact test refuses (NaN or ∞ before any arithmetic).
        assert!((0..8).all(|i| Conditioning::new(bad, &sigma, &k, i).is_none()));
        let mut cond = Conditioner::new(bad, &k, budget());
        assert!((0..8).all(|i| cond.get(i).is_none()));
    }
    // A non-finite Σ guess, a K of the wrong shape, an out-of-range coordinate.
    let mut s2 = sigma.clone();
    s2[1][1] = f64::NAN;
    assert!(Conditioning::new(&p, &s2, &k, 1).is_none());
    assert!(Conditioning::new(&p, &sigma, &k[..1], 1).is_none());
    assert!(Conditioning::new(&p, &sigma, &k, 8).is_none());
    let mut cond = Conditioner::new(&p, &k, budget());
    assert!(cond.get(8).is_none() && cond.get(0).is_some());
    let ragged = vec![vec![1.0; 3], vec![1.0; 2]];
    assert!(inverse(&ragged).is_none());
    assert!(Conditioner::new(&ragged, &k, budget()).get(0).is_none());
    // A non-finite conditioning datum is refused by the exact test itself.
    let mut c = Conditioning::new(&p, &sigma, &k, 0).unwrap();
    c.gamma[3] = f64::INFINITY;
    assert!(!c.verify(&p, &k));
    // Slices of a tube of the wrong dimension, or of a NaN size: nothing.
    let c = Conditioning::new(&p, &sigma, &k, 0).unwrap();
    let size = Size {
        r: 0.1,
        gq: vec![0.1; 4],
        ru: 0.1,
    };
    assert!(slice_boxes(&c, &size).is_none());
    // A negative γ (the same γ²) or an asymmetric P is refused by the exact test, and a NaN
    // radius gives no slices (not empty ones).
    let mut neg = c.clone();
    neg.gamma[2] = -neg.gamma[2];
    assert!(!neg.verify(&p, &k));
    let mut asym = p.clone();
    asym[1][0] = asym[1][0].next_up();
    assert!(!c.verify(&asym, &k) && c.verify(&p, &k));
    let nan_r = Size {
        r: f64::NAN,
        gq: vec![0.1; 8],
        ru: 0.1,
    };
    assert!(slice_boxes(&c, &nan_r).is_none() && slice_boxes(&neg, &nan_r).is_none());
    let qb = vec![I::pt(0.0); 8];
    assert!(enclosures(&QUAD, &c, &qb, [0.0; 2], &size).is_none());
    let car = Flat::Car(Car {
        wheelbase: 0.5,
        speed: [0.5, 2.0],
    });
    assert!(enclosures(&car, &c, &qb, [0.0; 2], &size).is_none());
}

/// A hovering quadrotor's tube whose error is strongly correlated along the x-chain in the
/// direction `v = (X, Ẋ, Ẍ, X⃛) ∝ (0, 0, 7, −17.75)`, which the x-row of `K` annihilates, and
/// wide along y (so `σ_u` is large): the whole-box enclosures of `u2` pay for the box, the
/// conditioned slices do not.
fn correlated() -> Correlated {
    let k4 = [-7.5, -19.25, -17.75, -7.0];
    let mut k = vec![vec![0.0; 8]; 2];
    for ax in 0..2 {
        for (i, &g) in k4.iter().enumerate() {
            k[ax][2 * i + ax] = g;
        }
    }
    let mut v = DVector::<f64>::zeros(8);
    v[4] = 7.0 / 19.0;
    v[6] = -17.75 / 19.0;
    let mut y = DVector::<f64>::zeros(8);
    for (i, x) in [0.3, 0.2, 0.5, 0.4].iter().enumerate() {
        y[2 * i + 1] = *x;
    }
    let sigma = DMatrix::identity(8, 8) * 1e-4 + &v * v.transpose() + &y * y.transpose();
    let pm = sigma.try_inverse().unwrap();
    let p: Vec<Vec<f64>> = (0..8)
        .map(|i| (0..8).map(|j| pm[(i.min(j), i.max(j))]).collect())
        .collect();
    let (size, _) = tube(&p, &k, 0.05, &[0.0; 8]);
    let qb = vec![I::new(-1e-3, 1e-3); 8];
    Correlated { p, k, qb, size }
}

/// The tube of [`correlated`]: `P`, `K`, the swept nominal box and the size.
struct Correlated {
    p: Vec<Vec<f64>>,
    k: Vec<Vec<f64>>,
    qb: Vec<I>,
    size: Size,
}

#[test]
fn on_a_correlated_tube_the_slices_are_tighter() {
    let Correlated { p, k, qb, size } = correlated();
    let w = [0.0, 0.0];
    let whole = band_enclosures(&QUAD, &qb, &size.gq, w, size.ru, &k).unwrap();
    let mut cond = Conditioner::new(&p, &k, budget());
    let mut best = whole.clone();
    for i in 0..8 {
        let c = cond.get(i).expect("verified").clone();
        let s = enclosures(&QUAD, &c, &qb, w, &size).unwrap();
        eprintln!("i = {i}: u1 {:?}, u2 {:?}", s[0], s[1]);
        for l in 0..2 {
            best[l] = tighter(best[l], s[l]);
        }
    }
    let width = |x: I| x.hi - x.lo;
    eprintln!(
        "u2: naive ∩ centred {:?} (width {:.4}), with the slices {:?} (width {:.4})",
        whole[1],
        width(whole[1]),
        best[1],
        width(best[1])
    );
    assert!(width(best[1]) < 0.5 * width(whole[1]));
    // And containment at tube points of this tube (its extreme points along v, ±y).
    for sign in [1.0, -1.0] {
        for u in [
            [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0],
            [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0],
        ] {
            let u: Vec<f64> = u.iter().map(|x| sign * x).collect();
            let (_, e) = tube(&p, &k, size.r, &u);
            let kev = ke(&k, &e);
            let q: Vec<I> = e.iter().map(|&x| I::pt(x)).collect();
            let at = QUAD.band(&q, [I::pt(kev[0]), I::pt(kev[1])]);
            for l in 0..2 {
                assert!(
                    best[l].lo <= at[l].lo && at[l].hi <= best[l].hi,
                    "{l}: {:?} ∌ {:?}",
                    best[l],
                    at[l]
                );
            }
        }
    }
}

/// `check_band` on the correlated tube: a `u2` band between the slices' enclosure and the
/// whole-box one holds only by the slices (the coordinate that succeeded is tried first next
/// time); a band just inside the slices' enclosure fails, naming it.
#[test]
fn the_slices_hold_a_band_the_whole_box_leaves() {
    let Correlated { p, k, qb, size } = correlated();
    let w = [0.0, 0.0];
    let whole = band_enclosures(&QUAD, &qb, &size.gq, w, size.ru, &k).unwrap();
    let mut best = whole.clone();
    let mut cond = Conditioner::new(&p, &k, budget());
    for i in 0..8 {
        let s = enclosures(&QUAD, cond.get(i).unwrap(), &qb, w, &size).unwrap();
        for l in 0..2 {
            best[l] = tighter(best[l], s[l]);
        }
    }
    let bands = quad_bands;
    let h = 0.5 * (best[1].hi.max(-best[1].lo) + whole[1].hi.min(-whole[1].lo));
    let mut cond = Conditioner::new(&p, &k, budget());
    assert!(check_band(&QUAD, &bands(h), &qb, w, &size, &mut cond).is_ok());
    assert_eq!(cond.order()[0], 0);
    let h = 0.00296;
    assert!(check_band(&QUAD, &bands(h), &qb, w, &size, &mut cond).is_ok());
    let first = cond.order()[0];
    assert!(first > 0, "{first}");
    assert!(check_band(&QUAD, &bands(h), &qb, w, &size, &mut cond).is_ok());
    let h = best[1].hi.next_down();
    let e = check_band(
        &QUAD,
        &bands(h),
        &qb,
        w,
        &size,
        &mut Conditioner::new(&p, &k, budget()),
    )
    .unwrap_err();
    assert!(
        e.starts_with(&format!("u2 ∈ [{}, {}] leaves", best[1].lo, best[1].hi)),
        "{e}"
    );
}

/// A trajectory that has used its allowance of slice enclosures is refused, not checked on.
#[test]
fn slices_past_the_allowance_are_refused() {
    let Correlated { p, k, qb, size } = correlated();
    let bands = quad_bands(0.00296);
    let w = [0.0, 0.0];
    // The band needs the slices; with 4 enclosures allowed, the first check passes and later
    // ones run out.
    let budget = Budget::with(0, 4 * (1 + CONDITIONING_UNITS));
    let mut cond = Conditioner::new(&p, &k, &budget);
    assert!(check_band(&QUAD, &bands, &qb, w, &size, &mut cond).is_ok());
    let mut refused = None;
    for _ in 0..100 {
        if let Err(e) = check_band(&QUAD, &bands, &qb, w, &size, &mut cond) {
            refused = Some(e);
            break;
        }
    }
    let e = refused.expect("the allowance runs out");
    assert!(
        e.starts_with("refused: the tubes' input bands need more than"),
        "{e}"
    );
    let none = Budget::with(0, 0);
    assert!(check_band(
        &QUAD,
        &bands,
        &qb,
        w,
        &size,
        &mut Conditioner::new(&p, &k, &none)
    )
    .is_err());
}

/// A full budget that lives as long as the test.
fn budget() -> &'static Budget {
    Box::leak(Box::new(Budget::new()))
}

/// The quadrotor's thrust band `[1.962, 19.62]` and `|u2| ≤ hi`.
fn quad_bands(hi: f64) -> Vec<Band> {
    vec![
        Band {
            name: "thrust u1",
            lo: 1.962,
            hi: 19.62,
            note: String::new(),
        },
        Band {
            name: "u2",
            lo: -hi,
            hi,
            note: String::new(),
        },
    ]
}
