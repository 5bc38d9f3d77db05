//! The quadrotor with an Init over start velocities (`quadrotor-velocity`, DESIGN.md §2 "Init
//! in p dimensions"): its offset map `Π` is affine but not 0/1 — a start velocity `Ẋ` moves
//! the flat core state by `e_Ẋ − μ e_Ẍ + μ² e_X⃛` through the drag — the stated ellipsoids are
//! `ΠᵀPΠ / r_0²` with that `Π`, every start of the 4-D Init is inside its serving tube
//! (tested directly on `Ξ⁻¹`, not through the proof), the controller flies the corners of
//! Init safely, and the shipped certificate is checker-valid.

use nalgebra::DMatrix;
use playsafe_certify::validate::offset_map;
use playsafe_certify::{read_certificate, stated_form, Certificate, Controller};
use playsafe_plants::{InitDomain, Scenario};

use crate::common::{closed_loop, datasets, mat, scenario, start_ratio};

const NAME: &str = "quadrotor-velocity";

fn shipped() -> (Scenario, Certificate) {
    let path = datasets().join(format!("../certificates/{NAME}.cert.json"));
    (scenario(NAME), read_certificate(&path).unwrap())
}

#[test]
fn the_offset_map_carries_the_drag_and_the_stated_ellipsoids_use_it() {
    let (s, c) = shipped();
    let pi = offset_map(&s).unwrap();
    let mu = 0.1;
    let mut want = DMatrix::zeros(8, 4);
    want[(0, 0)] = 1.0;
    want[(1, 1)] = 1.0;
    for axis in 0..2 {
        want[(2 + axis, 2 + axis)] = 1.0;
        want[(4 + axis, 2 + axis)] = -mu;
        want[(6 + axis, 2 + axis)] = mu * mu;
    }
    assert_eq!(pi, want);
    assert!(c.trajectories.len() >= 10, "{}", c.trajectories.len());
    for t in &c.trajectories {
        let p = mat(&t.p);
        let exact = pi.transpose() * &p * &pi / (t.r0 * t.r0);
        let m = mat(&t.ellipse.m);
        // Inside the checker's window, and symmetric to the bit.
        let rel = (&m - &exact).norm() / exact.norm();
        assert!(rel < 1e-10 && rel > 0.0, "{rel:e}");
        assert_eq!(m, m.transpose());
        assert_eq!(stated_form(&pi, &p, t.r0).unwrap(), m);
        // The 0/1 map of the velocity coordinates alone would state another set.
        let unit: Vec<usize> = vec![0, 1, 2, 3];
        let naive = DMatrix::from_fn(4, 4, |i, j| t.p[unit[i]][unit[j]] / (t.r0 * t.r0));
        assert!((&naive - &exact).norm() > 1e-3 * exact.norm());
    }
    let text =
        std::fs::read_to_string(datasets().join(format!("../certificates/{NAME}.cert.json")))
            .unwrap();
    let v = playsafe_check::check_str(&text, &playsafe_check::CheckOptions::default());
    assert!(matches!(v, playsafe_check::Verdict::Valid(_)), "{v:?}");
}

#[test]
fn every_start_of_the_velocity_init_is_inside_its_serving_tube_and_the_corners_fly() {
    let (s, c) = shipped();
    let InitDomain::Box { lower, upper } = &s.init.domain else {
        panic!("a box")
    };
    let mut seed = 7u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let corner =
        |k: usize| -> Vec<f64> { (0..4).map(|i| [lower[i], upper[i]][k >> i & 1]).collect() };
    let mut worst: f64 = 0.0;
    for k in 0..3000 {
        let d: Vec<f64> = if k < 16 {
            corner(k)
        } else {
            (0..4)
                .map(|i| lower[i] + (upper[i] - lower[i]) * next())
                .collect()
        };
        worst = worst.max(start_ratio(&s, &c, &d));
    }
    eprintln!("{NAME}: the tightest of 3000 starts is at {worst:.4} r_0 of its tube");
    assert!(worst <= 1.0 + 1e-6, "a start at {worst} r_0");
    assert!(worst > 0.7, "the cover is not trivially loose: {worst}");
    // The corners of Init, the fastest starts, fly on the nonlinear plant.
    for k in 0..16 {
        let d = corner(k);
        let ctl = Controller::from_certificate(&c, &s, &s.init.state(&d)).unwrap();
        assert_eq!(ctl.offset(), &d[..]);
        closed_loop(&s, &c, &d);
    }
    // A start velocity outside the box is not in Init.
    let x0 = s.init.state(&[0.0, 0.0, 0.0, 1.01]);
    assert!(Controller::from_certificate(&c, &s, &x0).is_err());
}
