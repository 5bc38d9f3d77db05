//! Sampled-data certification (DESIGN.md §4.2): the constants bound what they claim (checked
//! here independently in f64 by dense sampling of `s ∈ [0, h]`), the tube of a certificate is
//! what its recursion says, larger disturbances cost coverage, and the quadrotor is refused.

use std::path::Path;

use nalgebra::DMatrix;
use playsafe_certify::sampled::{constants, refuse, SampledSpec};
use playsafe_certify::{certify, CertifyError, CertifyOptions};
use playsafe_flat::{LinearCore, Zoh};

use crate::common::{datasets, mat, planner_file, scenario, scenario_files};

fn sampled(d: f64) -> CertifyOptions {
    CertifyOptions {
        sampled: Some(SampledSpec::new(d, 0.0)),
        ..CertifyOptions::default()
    }
}

/// `‖X‖₂`.
fn norm2(x: &DMatrix<f64>) -> f64 {
    (x.transpose() * x)
        .symmetric_eigen()
        .eigenvalues
        .max()
        .sqrt()
}

/// The whitened gains of `X`: P-norm to P-norm (square `X`; else NaN) and Euclidean to P-norm.
fn gains(p: &DMatrix<f64>, x: &DMatrix<f64>) -> (f64, f64) {
    let l = p.clone().cholesky().unwrap().l();
    let lt = l.transpose();
    let linv_t = l.try_inverse().unwrap().transpose();
    let pp = if x.is_square() {
        norm2(&(&lt * x * &linv_t))
    } else {
        f64::NAN
    };
    (pp, norm2(&(&lt * x)))
}

#[test]
fn constants_bound_the_sampled_gains_they_claim() {
    let s = scenario("point-mass");
    let report = certify(&s, &[planner_file("point-mass")], &sampled(0.1)).unwrap();
    assert!(report.proof.complete(), "{:?}", report.rejected);
    assert!(report.certificate.sampled.is_some());
    let core = LinearCore::for_plant(&s.plant);
    let h = s.h;
    for t in &report.certificate.trajectories {
        let c = t.sampled.as_ref().expect("per-trajectory constants");
        assert_eq!(t.alpha, 0.0);
        assert!(
            c.thetadot_max.is_none(),
            "the point mass has no zero dynamics"
        );
        let (k, p) = (mat(&t.k), mat(&t.p));
        let m_at = |s: f64| {
            let z = Zoh::new(&core, s);
            &z.phi + &z.gamma_b * &k
        };
        // λ, μ against ‖M(s)‖_{P→P} on a grid 8× finer than the certificate's.
        assert!(gains(&p, &m_at(h)).0 <= c.lambda);
        assert!(c.lambda < 1.0, "contracts per sample: λ = {}", c.lambda);
        let mut sup: f64 = 1.0;
        let mut integral = 0.0;
        let mut beta: f64 = 0.0;
        let n = 256;
        for j in 1..=n {
            let sj = h * j as f64 / n as f64;
            sup = sup.max(gains(&p, &m_at(sj)).0);
            let z = Zoh::new(&core, sj);
            integral += h / n as f64 * gains(&p, &(&z.phi * &core.b)).1;
            beta = beta.max(gains(&p, &(&z.gamma_b * &k)).1);
        }
        assert!(sup <= c.mu, "μ = {} below sup ‖M(s)‖ = {sup}", c.mu);
        // The right Riemann sum of a nearly constant integrand: within a percent of γ's bound.
        assert!(
            integral <= c.gamma * 1.01,
            "γ = {} vs ∫ = {integral}",
            c.gamma
        );
        assert!(beta <= c.beta, "β = {} vs sup ‖Γ(s)BK‖ = {beta}", c.beta);
        // The table's LMIs, in f64.
        let (bk_pp, bk_2p) = gains(&p, &(&core.b * &k));
        assert!(bk_pp <= c.bk_pp && bk_2p <= c.bk_2p);
        assert!(gains(&p, &core.b).1 <= c.b_2p && norm2(&k) <= c.k_norm);
        let sym = &p * &core.a + core.a.transpose() * &p;
        let l = p.clone().cholesky().unwrap().l();
        let li = l.try_inverse().unwrap();
        let w = &li * sym * li.transpose();
        assert!(w.symmetric_eigen().eigenvalues.max() <= 2.0 * c.growth);
    }
}

#[test]
fn constants_are_recomputed_from_k_and_p() {
    // The certificate's constants are a function of (K, P, h, J) alone.
    let s = scenario("rigid-object");
    let report = certify(&s, &[planner_file("rigid-object")], &sampled(0.05)).unwrap();
    let core = LinearCore::for_plant(&s.plant);
    let t = &report.certificate.trajectories[0];
    let c = t.sampled.clone().unwrap();
    assert!(
        c.thetadot_max.unwrap() > 0.0,
        "the rigid object's θ̇ enclosure"
    );
    let again = constants(&core, s.h, 32, &mat(&t.k), &mat(&t.p)).unwrap();
    assert_eq!(
        (again.lambda, again.mu, again.gamma, again.beta),
        (c.lambda, c.mu, c.gamma, c.beta)
    );
}

#[test]
fn a_larger_disturbance_costs_coverage() {
    let s = scenario("point-mass");
    let files = [planner_file("point-mass")];
    let small = certify(&s, &files, &sampled(0.05)).unwrap();
    let large = certify(&s, &files, &sampled(0.2)).unwrap();
    assert!(small.best_radius > large.best_radius);
    // Far beyond the input bound's reach nothing is certified, with the reason.
    let huge = certify(&s, &files, &sampled(1.5)).unwrap();
    assert!(!huge.proof.complete() && huge.certificate.trajectories.is_empty());
    assert!(
        huge.rejected[0].reason.contains("no sampled tube"),
        "{}",
        huge.rejected[0].reason
    );
    // The sampled spec is stated at the top.
    let top = small.certificate.sampled.unwrap();
    assert_eq!(
        (top.period, top.disturbance, top.hold.as_str()),
        (s.h, 0.05, "zero-order")
    );
}

#[test]
fn the_quadrotor_and_bad_specs_are_refused_with_the_reason() {
    let q = scenario("quadrotor-2d");
    let err = refuse(&q, &SampledSpec::new(0.1, 0.0)).unwrap_err();
    assert!(
        err.contains("flat map") && err.contains("DESIGN.md §4.2"),
        "{err}"
    );
    let e = certify(&q, &[planner_file("quadrotor-2d")], &sampled(0.1)).unwrap_err();
    assert!(matches!(e, CertifyError::Sampled(_)), "{e}");
    let pm = scenario("point-mass");
    for spec in [
        SampledSpec::new(-1.0, 0.0),
        SampledSpec::new(f64::NAN, 0.0),
        SampledSpec::new(0.0, f64::INFINITY),
        SampledSpec {
            grid: 0,
            ..SampledSpec::new(0.1, 0.0)
        },
    ] {
        assert!(refuse(&pm, &spec).is_err(), "{spec:?}");
    }
}

/// The independent checker's verdict on a certificate (scenario from the datasets folder, no
/// data: provenance is checked by the CLI tests).
fn check(cert: &playsafe_certify::Certificate) -> playsafe_check::Verdict {
    let opts = playsafe_check::CheckOptions {
        data_root: None,
        scenario: playsafe_check::ScenarioSource::Folder(datasets()),
    };
    playsafe_check::check_str(&serde_json::to_string(cert).unwrap(), &opts)
}

#[test]
fn sampled_certificates_pass_the_independent_checker() {
    for (name, d, e) in [
        ("point-mass", 0.1, 0.0),
        ("point-mass", 0.05, 0.002),
        ("rigid-object", 0.05, 0.001),
    ] {
        let s = scenario(name);
        let opts = CertifyOptions {
            sampled: Some(SampledSpec::new(d, e)),
            ..CertifyOptions::default()
        };
        let r = certify(&s, &[planner_file(name)], &opts).unwrap();
        assert!(!r.certificate.trajectories.is_empty(), "{name} {d} {e}");
        let v = check(&r.certificate);
        assert!(
            matches!(v, playsafe_check::Verdict::Valid(_)),
            "{name} D = {d} E = {e}: {v}"
        );
        // A state error the tube was not made for is rejected.
        let mut bigger = r.certificate.clone();
        bigger.sampled.as_mut().unwrap().state_error = e + 0.05;
        assert!(
            matches!(check(&bigger), playsafe_check::Verdict::Invalid(_)),
            "{name}: E + 0.05 accepted"
        );
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
    /// Feasibility of the recursion is monotone in `r_0` (what the bisection relies on): every
    /// `r_0` below the certified one succeeds, with a goal radius that grows with `r_0`.
    #[test]
    fn the_recursion_is_monotone_in_r0(f1 in 0.0f64..1.0, f2 in 0.0f64..1.0) {
        use playsafe_certify::sampled::{HoldMismatch, TubeData};
        let s = scenario("rigid-object");
        static FIT: std::sync::OnceLock<(
            playsafe_certify::sampled::SampledFit,
            playsafe_certify::validate::Candidate,
        )> = std::sync::OnceLock::new();
        let fit = FIT.get_or_init(fitted);
        let data = TubeData {
            candidate: &fit.1,
            defects: vec![0.0; fit.1.nominal.omega.len()],
            constants: &fit.0.constants,
            sigma: (fit.0.sigma_y, fit.0.sigma_u),
            spec: &SampledSpec::new(0.05, 0.0),
            hold: HoldMismatch::of(&s),
        };
        let (lo, hi) = (f1.min(f2) * fit.0.r0, f1.max(f2) * fit.0.r0);
        let a = data.run(lo).unwrap();
        let b = data.run(hi).unwrap();
        proptest::prop_assert!(a.goal_step <= b.goal_step || a.r_goal <= b.r_goal * (1.0 + 1e-12));
        proptest::prop_assert!(a.thetadot_max.unwrap() <= b.thetadot_max.unwrap() * (1.0 + 1e-12));
    }
}

/// The rigid object's planner nominal with its sampled fit at `D = 0.05`.
fn fitted() -> (
    playsafe_certify::sampled::SampledFit,
    playsafe_certify::validate::Candidate,
) {
    use playsafe_certify::validate::{offset_map, validate};
    let s = scenario("rigid-object");
    let core = LinearCore::for_plant(&s.plant);
    let zoh = Zoh::new(&core, s.h);
    let pi = offset_map(&s).unwrap();
    let ep = &playsafe_dataset::read_file(planner_file("rigid-object"))
        .unwrap()
        .episodes[0];
    let source = playsafe_certify::format::CertSource {
        file: "x.mcap".into(),
        sha256: String::new(),
        episode: ep.id(),
        kind: "planner".into(),
        name: "planner".into(),
    };
    let cand = validate(&s, &core, &zoh, ep, source).unwrap();
    let spec = SampledSpec::new(0.05, 0.0);
    let flows = playsafe_certify::sampled::GridFlows::new(&core, s.h, spec.grid);
    let fit =
        playsafe_certify::sampled::search(&s, &core, &zoh, &pi, &flows, &cand, &spec).unwrap();
    (fit, cand)
}

/// `playsafe demo` writes `certificates/<name>.sampled.cert.json` at the `D` its search found;
/// certifying again at that `D` from the same files gives the same certificate (to the last
/// digits that interior-point solves may differ in between builds).
#[test]
fn the_demo_regenerates_the_shipped_sampled_certificates() {
    use playsafe_certify::read_certificate;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../certificates");
    for name in ["point-mass", "rigid-object"] {
        let shipped = read_certificate(&dir.join(format!("{name}.sampled.cert.json"))).unwrap();
        let top = shipped.sampled.clone().expect("a sampled certificate");
        let s = scenario(name);
        let files = scenario_files(name);
        let opts = CertifyOptions {
            sampled: Some(SampledSpec::new(top.disturbance, top.state_error)),
            ..CertifyOptions::default()
        };
        let fresh = certify(&s, &files, &opts).unwrap().certificate;
        let msg = format!("{name}: the shipped sampled certificate is stale; `make demo`");
        assert!(fresh.coverage.complete, "{msg}");
        assert_eq!(
            fresh.trajectories.len(),
            shipped.trajectories.len(),
            "{msg}"
        );
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(1.0);
        for (a, b) in fresh.trajectories.iter().zip(&shipped.trajectories) {
            assert_eq!(
                (&a.source.sha256, a.source.episode, a.goal_step),
                (&b.source.sha256, b.source.episode, b.goal_step),
                "{msg}"
            );
            let (ca, cb) = (a.sampled.as_ref().unwrap(), b.sampled.as_ref().unwrap());
            assert!(
                close(ca.lambda, cb.lambda) && close(ca.mu, cb.mu) && close(ca.gamma, cb.gamma),
                "{msg}"
            );
            assert!(close(a.r0, b.r0) && close(a.sigma_y, b.sigma_y), "{msg}");
        }
    }
}
