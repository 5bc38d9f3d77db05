//! Tests of the spline fit and the nominal that follows it.

use super::*;
use crate::core::LinearCore;
use crate::zoh::Zoh;
use nalgebra::DMatrix;
use proptest::prelude::*;

fn rigid_core() -> LinearCore {
    LinearCore {
        a: DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, -1.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.1,
            ],
        ),
        b: DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
        c: DVector::from_vec(vec![0.0, 1.0, 0.0, 1.0]),
        cy: DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
    }
}

/// `Σ c_e t^e` and its derivative of order `r`.
fn poly(c: &[f64], t: f64, r: usize) -> f64 {
    c.iter()
        .enumerate()
        .skip(r)
        .map(|(e, ce)| ce * falling(e, r) * t.powi((e - r) as i32))
        .sum()
}

/// A bound on `|p^(r)(t)|` for `t ∈ [0, 4]` (at least 1).
fn size(c: &[f64], r: usize) -> f64 {
    c.iter()
        .enumerate()
        .skip(r)
        .map(|(e, ce)| ce.abs() * falling(e, r) * 4f64.powi((e - r) as i32))
        .sum::<f64>()
        .max(1.0)
}

fn samples(times: &[f64], f: impl Fn(f64) -> [f64; 2]) -> Vec<DVector<f64>> {
    times
        .iter()
        .map(|&t| DVector::from_row_slice(&f(t)))
        .collect()
}

fn uniform(n: usize, dt: f64) -> Vec<f64> {
    (0..n).map(|i| i as f64 * dt).collect()
}

#[test]
fn the_basis_is_a_partition_of_unity_and_smooth() {
    let m = basis_matrix();
    let row0: f64 = m[0].iter().sum();
    assert!((row0 - 1.0).abs() < 1e-15);
    for row in &m[1..] {
        assert!(row.iter().sum::<f64>().abs() < 1e-14);
    }
    // The quintic cardinal B-spline at its knots: 1/120, 26/120, 66/120, 26/120, 1/120.
    let at0: Vec<f64> = (0..NB).map(|j| m[0][j] * 120.0).collect();
    let expect = [1.0, 26.0, 66.0, 26.0, 1.0, 0.0];
    for (a, b) in at0.iter().zip(expect) {
        assert!((a - b).abs() < 1e-12, "{at0:?}");
    }
}

#[test]
fn quintics_and_their_derivatives_are_reproduced() {
    let c = [0.3, -1.0, 0.5, 0.2, -0.07, 0.01];
    let d = [-0.2, 0.4, -0.3, 0.05, 0.02, -0.004];
    let times = uniform(301, 0.01);
    let y = samples(&times, |t| [poly(&c, t, 0), poly(&d, t, 0)]);
    for smoothing in [0.0, 1e-14] {
        let s = FlatSpline::fit(
            &times,
            &y,
            &SplineSettings {
                smoothing,
                knot_spacing: 0.1,
            },
        )
        .unwrap();
        for i in 0..=60 {
            let t = i as f64 * 0.05;
            for r in 0..=DEGREE {
                let v = s.eval(t, r);
                let (e0, e1) = (poly(&c, t, r), poly(&d, t, r));
                let tol = if smoothing == 0.0 { 1e-7 } else { 1e-4 } * 10f64.powi(r as i32);
                assert!(
                    (v[0] - e0).abs() < tol && (v[1] - e1).abs() < tol,
                    "λ {smoothing}, t {t}, order {r}: {v:?} vs ({e0}, {e1})"
                );
            }
            assert_eq!(s.eval(t, 6).amax(), 0.0);
        }
        let exact = poly(
            &[0.0, 0.3, -0.5, 0.5 / 3.0, 0.05, -0.07 / 5.0, 0.01 / 6.0],
            3.0,
            0,
        ) - poly(
            &[0.0, 0.3, -0.5, 0.5 / 3.0, 0.05, -0.07 / 5.0, 0.01 / 6.0],
            0.5,
            0,
        );
        assert!((s.axes()[0].integral(0.5, 3.0) - exact).abs() < 1e-8);
    }
}

#[test]
fn quadratics_are_reproduced_for_any_smoothing() {
    let times: Vec<f64> = (0..200).map(|i| (i as f64 * 0.037).powf(1.2)).collect();
    let y = samples(&times, |t| [1.0 - 2.0 * t + 0.25 * t * t, 3.0 + t]);
    let s = FlatSpline::fit(
        &times,
        &y,
        &SplineSettings {
            smoothing: 10.0,
            knot_spacing: 0.2,
        },
    )
    .unwrap();
    let (max, rms) = s.residuals(&times, &y);
    assert!(max < 1e-7 && rms <= max, "{max:e}");
    assert!((s.eval(2.0, 1)[0] - (-2.0 + 0.5 * 2.0)).abs() < 1e-9);
    assert!((s.eval(2.0, 2)[0] - 0.5).abs() < 1e-8);
    assert!(s.eval(2.0, 3).amax() < 1e-7);
}

#[test]
fn smoothing_removes_noise_and_keeps_the_signal() {
    // A slow signal plus a 60 rad/s ripple: λ = 1e−6 (cutoff 10 rad/s) keeps the first and
    // removes most of the second.
    let times = uniform(1001, 0.005);
    let y = samples(&times, |t| {
        [
            t.sin() + 0.01 * (60.0 * t).sin(),
            (0.5 * t).cos() + 0.01 * (60.0 * t).cos(),
        ]
    });
    let s = FlatSpline::fit(&times, &y, &SplineSettings::default()).unwrap();
    for i in 10..490 {
        let t = i as f64 * 0.01;
        let v = s.eval(t, 0);
        assert!((v[0] - t.sin()).abs() < 2e-3, "t {t}: {}", v[0] - t.sin());
        assert!((v[1] - (0.5 * t).cos()).abs() < 2e-3);
    }
}

#[test]
fn bad_samples_are_named() {
    let t = uniform(10, 0.1);
    let y = samples(&t, |t| [t, 2.0 * t]);
    let settings = SplineSettings::default();
    let mut nan = y.clone();
    nan[4][1] = f64::NAN;
    let e = FlatSpline::fit(&t, &nan, &settings).unwrap_err();
    assert_eq!(e.to_string(), "sample 4: y[1] = NaN is not finite");
    assert_eq!(e.sample(), Some(4));
    let mut tt = t.clone();
    tt[6] = tt[5];
    let e = FlatSpline::fit(&tt, &y, &settings).unwrap_err();
    assert!(
        matches!(e, SplineError::NotIncreasing { index: 6, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("t = 0.5 s"), "{e}");
    tt[6] = f64::INFINITY;
    let e = FlatSpline::fit(&tt, &y, &settings).unwrap_err();
    assert_eq!(e.to_string(), "sample 6: t = inf is not finite");
    let e = FlatSpline::fit(&t[..5], &y[..5], &settings).unwrap_err();
    assert_eq!(
        e,
        SplineError::TooFewSamples {
            got: 5,
            needed: MIN_SAMPLES
        }
    );
    let mut short = y.clone();
    short[3] = DVector::from_vec(vec![1.0]);
    assert!(matches!(
        FlatSpline::fit(&t, &short, &settings),
        Err(SplineError::Dimension {
            index: 3,
            got: 1,
            expected: 2
        })
    ));
    for (smoothing, knot_spacing) in [(-1.0, 0.1), (f64::NAN, 0.1), (1e-6, 0.0), (1e-6, 1e-12)] {
        assert!(matches!(
            FlatSpline::fit(
                &t,
                &y,
                &SplineSettings {
                    smoothing,
                    knot_spacing
                }
            ),
            Err(SplineError::Setting { .. })
        ));
    }
    // λ = 0 with knots far finer than the samples: singular, said so.
    let e = FlatSpline::fit(
        &t,
        &y,
        &SplineSettings {
            smoothing: 0.0,
            knot_spacing: 0.01,
        },
    )
    .unwrap_err();
    assert!(matches!(e, SplineError::Singular { .. }), "{e}");
}

#[test]
fn the_chains_of_the_shipped_cores() {
    let quad = LinearCore::chain(3, 2);
    let c = CoreChains::of(&quad).unwrap();
    assert_eq!(c.index, vec![vec![0, 2, 4, 6], vec![1, 3, 5, 7]]);
    let rigid = CoreChains::of(&rigid_core()).unwrap();
    assert_eq!(rigid.index, vec![vec![0, 1], vec![2, 3]]);
    assert!(matches!(
        CoreChains::of(&LinearCore::chain(4, 2)),
        Err(SplineError::Core(_))
    ));
    let mut bad = rigid_core();
    bad.a[(0, 1)] = 2.0;
    assert!(matches!(CoreChains::of(&bad), Err(SplineError::Core(_))));
}

#[test]
fn the_tracking_gain_places_the_poles() {
    for core in [rigid_core(), LinearCore::chain(3, 2)] {
        let chains = CoreChains::of(&core).unwrap();
        let k = tracking_gain(&core, &chains, &Tracking::default()).unwrap();
        let closed = &core.a - &core.b * &k;
        let mut eig: Vec<f64> = closed
            .complex_eigenvalues()
            .iter()
            .map(|z| {
                assert!(z.im.abs() < 1e-6, "{z}");
                z.re
            })
            .collect();
        eig.sort_by(f64::total_cmp);
        let l = chains.order(0) + 1;
        let poles = Tracking::default().poles(l);
        for (i, e) in eig.iter().enumerate() {
            let p = -poles[l - 1 - i / 2];
            assert!((e - p).abs() < 1e-5, "{eig:?}");
        }
    }
}

/// A smooth output path for a core: the nominal follows it, starting exactly at `q0`,
/// and is an exact ZOH trajectory.
fn check_follow(core: &LinearCore, q0: DVector<f64>, h: f64, expect_close: f64) {
    let times = uniform(601, 0.01);
    let y = samples(&times, |t| {
        [
            q0[core_pos(core, 0)] + 0.5 * (0.8 * t).sin(),
            q0[core_pos(core, 1)] + 0.3 * (1.0 - (0.6 * t).cos()),
        ]
    });
    let imp = import(core, &times, &y, &q0, h, &ImportSettings::default()).unwrap();
    let nom = &imp.nominal;
    assert_eq!(nom.q[0], q0);
    assert_eq!(nom.steps(), (6.0 / h + 1e-9).floor() as usize);
    let zoh = Zoh::new(core, h);
    for (k, d) in nom.defects(&zoh).iter().enumerate() {
        assert!(d.amax() <= 1e-12 * nom.q[k + 1].amax().max(1.0), "{k}: {d}");
    }
    let r = &imp.report;
    // The largest residual is the ends' boundary layer (natural ends: s''' = 0 there).
    assert!(r.max_residual < 5e-4 && r.rms_residual < 5e-5, "{r:?}");
    assert!(r.max_nominal_vs_spline < expect_close, "{r:?}");
    assert!(r.max_nominal_vs_data < expect_close + 0.02, "{r:?}");
}

fn core_pos(core: &LinearCore, j: usize) -> usize {
    (0..core.state_dim())
        .find(|&i| core.cy[(j, i)] == 1.0)
        .unwrap()
}

#[test]
fn the_nominal_is_exact_and_follows_the_spline() {
    // Starting at the spline's own state: the feed-forward alone keeps it close.
    let quad = LinearCore::chain(3, 2);
    let mut q0 = DVector::zeros(8);
    q0[0] = 0.1;
    q0[1] = -0.2;
    q0[2] = 0.4; // η' of 0.5 sin(0.8 t) at 0
    q0[5] = 0.3 * 0.36; // η'' of 0.3 (1 − cos(0.6 t)) at 0
    q0[6] = -0.5 * 0.512; // η''' of the first axis
    check_follow(&quad, q0, 0.02, 1e-3);
    let rigid = rigid_core();
    // Start at rest while the path starts moving: tracking takes over the mismatch.
    check_follow(
        &rigid,
        DVector::from_vec(vec![0.0, 0.0, 0.5, 0.0]),
        0.02,
        0.1,
    );
    check_follow(
        &rigid,
        DVector::from_vec(vec![0.0, 0.4, 0.5, 0.0]),
        0.1,
        1e-3,
    );
}

#[test]
fn too_fast_poles_or_too_short_data_are_refused() {
    let quad = LinearCore::chain(3, 2);
    let t = uniform(20, 0.001);
    let y = samples(&t, |t| [t, t]);
    let e = import(
        &quad,
        &t,
        &y,
        &DVector::zeros(8),
        0.1,
        &ImportSettings::default(),
    )
    .unwrap_err();
    assert!(matches!(e, SplineError::TooShort { .. }), "{e}");
    let t = uniform(200, 0.01);
    let y = samples(&t, |t| [t, t]);
    let fast = ImportSettings {
        tracking: Tracking {
            slowest: 100.0,
            fastest: 200.0,
        },
        ..ImportSettings::default()
    };
    let e = import(&quad, &t, &y, &DVector::zeros(8), 0.1, &fast).unwrap_err();
    assert!(matches!(e, SplineError::Unstable { .. }), "{e}");
    let e = import(
        &quad,
        &t,
        &y,
        &DVector::zeros(4),
        0.1,
        &ImportSettings::default(),
    )
    .unwrap_err();
    assert!(matches!(e, SplineError::StartDimension { .. }), "{e}");
}

proptest! {
    /// Any polynomial of degree ≤ 5, sampled densely at jittered times, is reproduced with
    /// its derivatives (λ tiny), and the nominal built on it is an exact ZOH trajectory.
    #[test]
    fn polynomials_are_reproduced_and_nominals_are_exact(
        c in proptest::collection::vec(-1.0..1.0f64, 6),
        d in proptest::collection::vec(-1.0..1.0f64, 6),
        jitter in proptest::collection::vec(0.0..0.8f64, 400),
        knot_spacing in 0.08..0.3f64,
        rigid in any::<bool>(),
    ) {
        let mut times = Vec::with_capacity(400);
        for (i, j) in jitter.iter().enumerate() {
            times.push((i as f64 + j) * 0.01);
        }
        let y = samples(&times, |t| [poly(&c, t, 0), poly(&d, t, 0)]);
        // λ = 0: the least-squares fit is exact on the spline space, which holds every
        // quintic; a tiny λ biases mostly the fifth derivative (see the test above).
        let settings = SplineSettings { smoothing: 0.0, knot_spacing };
        let s = FlatSpline::fit(&times, &y, &settings).unwrap();
        for i in 0..40 {
            let t = 0.1 + i as f64 * 0.09;
            for r in 0..=DEGREE {
                let tol = 1e-9 * 10f64.powi(r as i32);
                let (e0, e1) = (s.eval(t, r)[0] - poly(&c, t, r), s.eval(t, r)[1] - poly(&d, t, r));
                prop_assert!(e0.abs() < tol * size(&c, r), "t {} order {}: {:e}", t, r, e0);
                prop_assert!(e1.abs() < tol * size(&d, r), "t {} order {}: {:e}", t, r, e1);
            }
        }
        let core = if rigid { rigid_core() } else { LinearCore::chain(3, 2) };
        let mut q0 = DVector::zeros(core.state_dim());
        q0[core_pos(&core, 0)] = y[0][0];
        q0[core_pos(&core, 1)] = y[0][1];
        let h = 0.02;
        let nom = follow(&core, &s, &q0, h, &Tracking::default()).unwrap();
        prop_assert_eq!(&nom.q[0], &q0);
        let zoh = Zoh::new(&core, h);
        for (k, defect) in nom.defects(&zoh).iter().enumerate() {
            prop_assert!(defect.amax() <= 1e-12 * nom.q[k + 1].amax().max(1.0));
        }
    }
}
