use super::*;
use crate::plant;
use crate::tube::flow;
use serde_json::json;

#[test]
fn exp_upper_is_a_tight_upper_bound() {
    for i in 0..=1000 {
        let x = f64::from(i) / 1000.0;
        let u = exp_upper(x).unwrap();
        assert!(u >= x.exp() && u <= x.exp() * (1.0 + 1e-14), "{x}: {u}");
    }
    for x in [1e-300, std::f64::consts::FRAC_1_PI, 1.0 - 1e-16] {
        let u = exp_upper(x).unwrap();
        assert!(u >= x.exp(), "{x}");
    }
    // e's digits: e = 2.718281828459045235360…, the f64 nearest is below it.
    assert!(exp_upper(1.0).unwrap() > std::f64::consts::E);
    for x in [-1e-300, 1.0000000000000002, f64::NAN, f64::INFINITY] {
        assert!(exp_upper(x).is_none(), "{x}");
    }
}

#[test]
fn inverse_trace_is_exact() {
    let qr = |n: i64, d: i64| Q::new(n.into(), d.into());
    // [[2, 1], [1, 2]]⁻¹ = [[2, −1], [−1, 2]] / 3.
    let p = vec![vec![qi(2), qi(1)], vec![qi(1), qi(2)]];
    assert_eq!(inverse_trace(&p), Some(qr(4, 3)));
    // A zero leading pivot (row swap): [[0, 1], [1, 0]] is its own inverse.
    let p = vec![vec![qi(0), qi(1)], vec![qi(1), qi(0)]];
    assert_eq!(inverse_trace(&p), Some(qi(0)));
    // diag(1/3, 7, 0.1 as f64): tr = 3 + 1/7 + 1/q(0.1).
    let p = vec![
        vec![qr(1, 3), qi(0), qi(0)],
        vec![qi(0), qi(7), qi(0)],
        vec![qi(0), qi(0), q(0.1)],
    ];
    assert_eq!(inverse_trace(&p), Some(qi(3) + qr(1, 7) + qi(1) / q(0.1)));
    // Singular.
    let p = vec![vec![qi(1), qi(2)], vec![qi(2), qi(4)]];
    assert_eq!(inverse_trace(&p), None);
    // The upper f64 of a rational.
    let big = Q::from_integer(num_bigint::BigInt::from(10).pow(400));
    assert_eq!(up_f64(&big), f64::INFINITY);
    assert_eq!(up_f64(&-big), f64::MIN);
    for x in [qr(1, 3), qr(-1, 3), qr(10, 7), qi(5), qr(1, 1 << 40)] {
        let u = up_f64(&x);
        assert!(q(u) >= x && q(u.next_down()) < x, "{x}: {u}");
    }
}

/// The double integrator per axis (point mass with stiffness = damping = 0), `K = 0`,
/// `P = I`: `M(s) = Φ(s)` with blocks `[[1, s], [0, 1]]`, `‖M(s)‖₂ = (s + sqrt(s² + 4))/2`,
/// `PA + AᵀP` has eigenvalues ±1 (`a = ½`), `bk = 0`, `b_2p = 1`.
#[test]
fn the_grid_bound_of_a_double_integrator() {
    let plant = json!({"kind": "point-mass", "bias": 0.0, "stiffness": 0.0, "damping": 0.0});
    let core = plant::core(plant.as_object().unwrap()).unwrap();
    let eye: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    let zeros = vec![vec![0.0; 4]; 2];
    let traj = |sampled: serde_json::Value| -> Traj {
        serde_json::from_value(json!({
            "id": 0,
            "source": {"file": "f", "sha256": "0", "episode": 0, "kind": "planner", "name": "n"},
            "init_offset": [0.0, 0.0], "q": zeros, "omega": [[0.0, 0.0]],
            "goal_step": 1, "K": zeros, "P": eye, "alpha": 0.0, "r0": 1.0,
            "sigma_y": 1.0, "sigma_u": 0.0, "ellipse": {"center": [0.0, 0.0], "m": [[1.0, 0.0], [0.0, 1.0]]},
            "sampled": sampled,
        }))
        .unwrap()
    };
    let norm = |s: f64| (s + (s * s + 4.0).sqrt()) / 2.0;
    let h = 0.1;
    let fl = flow(&core.a, h).unwrap();
    for grid in [1usize, 4, 32] {
        let lp = Loop {
            d: 0.0,
            e: 0.0,
            grid,
            spin: None,
        };
        let w = h / grid as f64;
        // The bound the checker needs: e^{aw} max_j ‖M(s_j)‖ (bk_pp = 0), the largest s_j
        // being (J − 1) h / J; it bounds the true sup ‖M(h)‖.
        let mu = (0.5 * w).exp() * norm((grid - 1) as f64 * w);
        assert!(mu >= norm(h), "{grid}");
        let he = h * (0.5 * h).exp();
        let check = |mu: f64, lambda: f64, growth: f64| {
            let t = traj(json!({
                "growth": growth, "bk_pp": 0.0, "bk_2p": 0.0, "b_2p": 1.0, "k_norm": 0.0,
                "lambda": lambda, "mu": mu, "beta": 0.0, "gamma": he * (1.0 + 1e-12),
            }));
            check_constants(&core, &fl, &t, h, &lp, t.sampled.as_ref().unwrap())
        };
        let ok = 1.0 + 1e-9;
        check(mu * ok, norm(h) * ok, 0.5).unwrap();
        let e = check(mu * (1.0 - 1e-6), norm(h) * ok, 0.5).unwrap_err();
        assert!(e.contains("sampled.mu") && e.contains("s_"), "{grid}: {e}");
        let e = check(mu * ok, norm(h) * (1.0 - 1e-6), 0.5).unwrap_err();
        assert!(e.contains("sampled.lambda"), "{e}");
        let e = check(mu * ok, norm(h) * ok, 0.5 * (1.0 - 1e-9)).unwrap_err();
        assert!(e.contains("sampled.growth"), "{e}");
    }
}
