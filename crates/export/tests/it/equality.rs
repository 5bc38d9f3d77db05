//! Tests of equality: the compiled C controller against the Rust reference
//! (`playsafe_certify::controller::sampled_input`, the function the sampled loop flies, and
//! `Controller::from_certificate`), on every shipped sampled-data certificate.

use nalgebra::{DMatrix, DVector};
use playsafe_certify::controller::sampled_input;
use playsafe_certify::{Certificate, Controller, ControllerError};
use playsafe_plants::{InitDomain, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::*;

/// `‖c − r‖∞ / ‖r‖∞` (0 when both are equal, including both zero).
pub fn relative(c: &[f64], r: &[f64]) -> f64 {
    let diff = c
        .iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    if diff == 0.0 {
        return 0.0;
    }
    diff / r
        .iter()
        .map(|v| v.abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE)
}

pub fn reference(
    s: &Scenario,
    cert: &Certificate,
    traj: usize,
    k: usize,
    x: &[f64],
) -> Result<Vec<f64>, String> {
    let t = &cert.trajectories[traj];
    let gain = DMatrix::from_fn(t.k.len(), t.k[0].len(), |i, j| t.k[i][j]);
    let q = DVector::from_vec(t.q[k].clone());
    let w = DVector::from_vec(t.omega[k].clone());
    sampled_input(s.transform(), &q, &w, &gain, &DVector::from_vec(x.to_vec()))
        .map(|(_, u)| u.as_slice().to_vec())
        .map_err(|e| e.to_string())
}

/// A measured state near sample `k` of trajectory `traj`: `q*_k` plus a perturbation of the
/// given scale, and for the rigid object an angle and rate.
fn near(
    rng: &mut ChaCha8Rng,
    cert: &Certificate,
    nx: usize,
    traj: usize,
    k: usize,
    scale: f64,
) -> Vec<f64> {
    let q = &cert.trajectories[traj].q[k];
    let mut x: Vec<f64> = q
        .iter()
        .map(|v| v + scale * rng.gen_range(-1.0..=1.0))
        .collect();
    while x.len() < nx {
        x.push(rng.gen_range(-1.0..=1.0));
    }
    x
}

#[test]
fn ps_step_equals_the_sampled_law_on_every_shipped_certificate() {
    let mut report = Vec::new();
    for (path, lang) in cases() {
        let (lib, cert, s) = Lib::of(&path, lang);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let (mut worst, mut exact, n) = (0.0f64, 0usize, 10_000usize);
        for i in 0..n {
            let traj = rng.gen_range(0..cert.trajectories.len());
            let kg = cert.trajectories[traj].goal_step;
            assert_eq!(lib.goal_step(traj), kg);
            let k = rng.gen_range(0..kg);
            // Mostly near the nominal; every tenth state far from it.
            let scale = if i % 10 == 9 { 10.0 } else { 0.05 };
            let x = near(&mut rng, &cert, lib.nx, traj, k, scale);
            let r = reference(&s, &cert, traj, k, &x).expect("reference");
            let (rc, u) = lib.step(traj, k, &x);
            assert_eq!(
                rc,
                PS_OK,
                "{} ({lang:?}): traj {traj} k {k} x {x:?}",
                path.display()
            );
            let rel = relative(&u, &r);
            assert!(
                rel <= 1e-12,
                "{} ({lang:?}): traj {traj} k {k} x {x:?}: generated {u:?} vs reference {r:?} (relative {rel:e})",
                path.display()
            );
            worst = worst.max(rel);
            exact += usize::from(u.iter().zip(&r).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
        report.push(format!(
            "{} ({lang:?}): {n} samples, worst relative difference {worst:e}, {exact} bit-identical",
            path.file_name().unwrap().to_string_lossy()
        ));
    }
    for line in &report {
        println!("{line}");
    }
}

#[test]
fn ps_step_refuses_bad_inputs_with_the_documented_codes() {
    for (path, lang) in cases() {
        let (lib, cert, s) = Lib::of(&path, lang);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = cert.trajectories.len();
        let kg = cert.trajectories[0].goal_step;
        let x = near(&mut rng, &cert, lib.nx, 0, 0, 0.01);
        let untouched = vec![SENTINEL; lib.nu];
        assert_eq!(lib.step(n, 0, &x), (PS_BAD_TRAJ, untouched.clone()));
        assert_eq!(
            lib.step(usize::MAX, 0, &x),
            (PS_BAD_TRAJ, untouched.clone())
        );
        assert_eq!(lib.goal_step(n), 0);
        assert_eq!(lib.step(0, kg, &x), (PS_BAD_K, untouched.clone()));
        assert_eq!(lib.step(0, usize::MAX, &x), (PS_BAD_K, untouched.clone()));
        assert_eq!(lib.step(0, kg - 1, &x).0, PS_OK);
        for i in 0..lib.nx {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut y = x.clone();
                y[i] = bad;
                assert_eq!(
                    lib.step(0, 0, &y),
                    (PS_NAN, untouched.clone()),
                    "x[{i}] = {bad}"
                );
            }
        }
        // Finite but huge: the C refuses exactly when the reference is not finite.
        for _ in 0..200 {
            let y: Vec<f64> = (0..lib.nx)
                .map(|_| rng.gen_range(-1.0..=1.0) * 1e308)
                .collect();
            let r = reference(&s, &cert, 0, 0, &y).expect("reference");
            let (rc, u) = lib.step(0, 0, &y);
            if r.iter().all(|v| v.is_finite()) {
                assert_eq!(rc, PS_OK);
                assert!(relative(&u, &r) <= 1e-12, "{u:?} vs {r:?}");
            } else {
                assert_eq!((rc, u), (PS_NAN, untouched.clone()));
            }
        }
        // NULL pointers exist only in C (the Rust API takes references; its test shim
        // checks them, which says nothing about the crate).
        if lang == Lang::C {
            assert_eq!(lib.step_null(), (PS_NULL, PS_NULL));
            assert_eq!(lib.select_null(), PS_NULL);
        }
    }
}

/// Init's bounding box of `d`.
fn init_box(s: &Scenario) -> (Vec<f64>, Vec<f64>) {
    match &s.init.domain {
        InitDomain::Box { lower, upper } => (lower.clone(), upper.clone()),
        InitDomain::Disk { center, radius } => (
            center.iter().map(|c| c - radius).collect(),
            center.iter().map(|c| c + radius).collect(),
        ),
    }
}

/// `ps_select` and `Controller::from_certificate` agree on `x0`.
fn agree(lib: &Lib, cert: &Certificate, s: &Scenario, x0: &[f64]) -> i32 {
    let (rc, t) = lib.select(x0);
    let rust = Controller::from_certificate(cert, s, &DVector::from_vec(x0.to_vec()));
    match rust {
        Ok(c) => {
            assert_eq!((rc, t), (PS_OK, Some(c.trajectory())), "x0 {x0:?}");
        }
        Err(ControllerError::Uncovered(_)) => {
            assert_eq!((rc, t), (PS_NOT_SERVED, None), "x0 {x0:?}");
        }
        Err(ControllerError::NotInInit(_)) => {
            let code = if x0.iter().all(|v| v.is_finite()) {
                PS_NOT_IN_INIT
            } else {
                PS_NAN
            };
            assert_eq!((rc, t), (code, None), "x0 {x0:?}");
        }
        Err(e) => panic!("x0 {x0:?}: unexpected {e}"),
    }
    rc
}

/// Random initial states inside and outside Init, on the stated ellipses' boundaries, with
/// fixed coordinates off their value, and non-finite.
fn select_cases(lib: &Lib, cert: &Certificate, s: &Scenario, seed: u64) -> [usize; 7] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = init_box(s);
    let mut counts = [0usize; 7];
    let mut count = |rc: i32| counts[rc as usize] += 1;
    let x_of = |d: &[f64]| s.init.state(d).as_slice().to_vec();
    for i in 0..10_000 {
        let d: Vec<f64> = (0..2)
            .map(|j| {
                let w = hi[j] - lo[j];
                rng.gen_range(lo[j] - 0.25 * w..=hi[j] + 0.25 * w)
            })
            .collect();
        let mut x0 = x_of(&d);
        if i % 50 == 0 {
            // A fixed coordinate moved.
            let fixed: Vec<usize> = (0..lib.nx).filter(|c| !s.init.vary.contains(c)).collect();
            let c = fixed[rng.gen_range(0..fixed.len())];
            x0[c] += if i % 100 == 0 { 1e-300 } else { 0.5 };
        }
        if i % 97 == 0 {
            x0[rng.gen_range(0..lib.nx)] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][i % 3];
        }
        count(agree(lib, cert, s, &x0));
    }
    // The stated ellipses' boundaries, just inside and just outside, and Init's edges.
    for t in &cert.trajectories {
        let (c, m) = (&t.ellipse.center, &t.ellipse.m);
        for _ in 0..300 {
            let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            let v = [a.cos(), a.sin()];
            let quad = (0..2)
                .map(|i| (0..2).map(|j| v[i] * m[i][j] * v[j]).sum::<f64>())
                .sum::<f64>();
            let r = 1.0 / quad.sqrt() * (1.0 + rng.gen_range(-1e-12..=1e-12));
            let d = [c[0] + r * v[0], c[1] + r * v[1]];
            count(agree(lib, cert, s, &x_of(&d)));
        }
    }
    for _ in 0..400 {
        let j = rng.gen_range(0..2);
        let mut d: Vec<f64> = (0..2).map(|i| rng.gen_range(lo[i]..=hi[i])).collect();
        d[j] = if rng.gen_bool(0.5) { lo[j] } else { hi[j] };
        let nudge = [0.0, 1e-15, -1e-15][rng.gen_range(0..3)];
        d[j] += nudge;
        count(agree(lib, cert, s, &x_of(&d)));
    }
    counts
}

#[test]
fn ps_select_agrees_with_the_rust_controller() {
    for (path, lang) in cases() {
        let (lib, cert, s) = Lib::of(&path, lang);
        let counts = select_cases(&lib, &cert, &s, 99);
        println!(
            "{} ({lang:?}): ps_select OK {}, NOT_SERVED {}, NAN {}, NOT_IN_INIT {}",
            path.file_name().unwrap().to_string_lossy(),
            counts[0],
            counts[1],
            counts[2],
            counts[3]
        );
        assert!(
            counts[0] > 1000 && counts[2] > 0 && counts[3] > 1000,
            "{counts:?}"
        );
    }
}

#[test]
fn ps_select_agrees_where_the_cover_has_holes() {
    // A shipped certificate cut to its first two trajectories covers Init only in part:
    // `PS_NOT_SERVED` must come exactly where the Rust controller finds no trajectory.
    for path in sampled_certificates() {
        let (bytes, _, s) = load(&path);
        let mut json: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let trajs = json["trajectories"].as_array_mut().unwrap();
        if trajs.len() < 3 {
            continue;
        }
        trajs.truncate(2);
        let bytes = serde_json::to_vec(&json).unwrap();
        let cert = playsafe_export::parse_certificate(&bytes).unwrap();
        for lang in LANGS {
            let lib = Lib::export(&bytes, &s, lang);
            let counts = select_cases(&lib, &cert, &s, 5);
            assert!(
                counts[1] > 100 && counts[0] > 100,
                "{} ({lang:?}): {counts:?}",
                path.display()
            );
        }
    }
}

#[test]
fn a_disk_init_is_tested_by_the_same_rule_in_both_languages() {
    // No shipped sampled certificate has a disk Init: the point-mass certificate with its Init
    // box replaced by the inscribed disk (certificate and scenario alike; the export does not
    // re-prove the cover) exercises the generated disk test against `InitDomain::contains`.
    let path = root().join("certificates/point-mass.sampled.cert.json");
    let (bytes, _, mut s) = load(&path);
    let (center, radius) = match &s.init.domain {
        InitDomain::Box { lower, upper } => (
            vec![0.5 * (lower[0] + upper[0]), 0.5 * (lower[1] + upper[1])],
            0.5 * (upper[0] - lower[0]).min(upper[1] - lower[1]),
        ),
        InitDomain::Disk { .. } => panic!("point-mass has a box Init"),
    };
    s.init.domain = InitDomain::Disk {
        center: center.clone(),
        radius,
    };
    let mut json: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    json["scenario"] = serde_json::to_value(playsafe_certify::cert_scenario(&s)).unwrap();
    let bytes = serde_json::to_vec(&json).unwrap();
    let cert = playsafe_export::parse_certificate(&bytes).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for lang in LANGS {
        let lib = Lib::export(&bytes, &s, lang);
        let counts = select_cases(&lib, &cert, &s, 11);
        assert!(counts[0] > 1000 && counts[3] > 1000, "{lang:?}: {counts:?}");
        // On the disk's boundary, within a few ulps either way.
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..2000 {
            let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            let r = radius * (1.0 + rng.gen_range(-4e-16..=4e-16));
            let d = [center[0] + r * a.cos(), center[1] + r * a.sin()];
            match agree(&lib, &cert, &s, s.init.state(&d).as_slice()) {
                PS_OK | PS_NOT_SERVED => inside += 1,
                _ => outside += 1,
            }
        }
        assert!(
            inside > 100 && outside > 100,
            "{lang:?}: {inside} in, {outside} out"
        );
    }
}
