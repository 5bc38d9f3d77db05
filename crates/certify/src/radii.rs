//! The radii a certificate states for each tube, step by step, for pictures and reports: how
//! far (in `‖·‖_P`) the state may be from its nominal at each sample and during each step.
//!
//! * Continuous-time (DESIGN.md §2): `r_k = r_0 e^{−α k h}`; during step k the tube is within
//!   `r_k` (it shrinks).
//! * Sampled (DESIGN.md §4.2): the recursion `r_{k+1} = λ r_k + β E + γ Δ_k + ‖d_k‖_P` from
//!   `r_0`, with `Δ_k` from [`crate::sampled::mismatch`] and the defects `d_k` of the stated
//!   nominal; during step k the tube is within `μ r_k + β E + γ Δ_k`.
//!
//! These are the f64 values of the stated constants; what is *proved* is the checker's
//! business (the checker recomputes the recursion in outward-rounded arithmetic).

use nalgebra::{DMatrix, DVector};
use playsafe_flat::core::LinearCore;
use playsafe_flat::zoh::Zoh;
use playsafe_plants::Scenario;

use crate::format::CertTrajectory;
use crate::sampled::{mismatch, HoldMismatch};
use crate::Certificate;

/// A tube's stated radii in `‖·‖_P` (multiply by `σ_y` for the output plane).
#[derive(Clone, Debug, PartialEq)]
pub struct TubeRadii {
    /// `r_k`, `k = 0..=k_g`: at the samples.
    pub at_sample: Vec<f64>,
    /// During step `k`, `k = 0..k_g` (a bound for `t ∈ [t_k, t_{k+1}]`).
    pub during: Vec<f64>,
}

/// The stated radii of trajectory `t` of `cert` (scenario `scenario`); `None` when the
/// trajectory's data do not fit the scenario's core (a malformed certificate: the checker
/// says which) or, for a sampled certificate, a trajectory lacks its constants.
pub fn tube_radii(
    cert: &Certificate,
    t: &CertTrajectory,
    scenario: &Scenario,
) -> Option<TubeRadii> {
    let h = cert.scenario.h;
    let kg = t.goal_step.min(t.q.len().checked_sub(1)?);
    let Some(spec) = &cert.sampled else {
        let at_sample: Vec<f64> = (0..=kg)
            .map(|k| t.r0 * (-t.alpha * k as f64 * h).exp())
            .collect();
        let during = at_sample[..kg].to_vec();
        return Some(TubeRadii { at_sample, during });
    };
    let s = t.sampled.as_ref()?;
    let core = LinearCore::for_plant(&scenario.plant);
    let n = core.a.nrows();
    let m = core.b.ncols();
    if t.p.len() != n || t.p.iter().any(|r| r.len() != n) || t.omega.len() < kg {
        return None;
    }
    let fits = |v: &[f64], len: usize| v.len() == len && v.iter().all(|x| x.is_finite());
    if !t.q[..=kg].iter().all(|q| fits(q, n)) || !t.omega[..kg].iter().all(|w| fits(w, m)) {
        return None;
    }
    let p = DMatrix::from_fn(n, n, |i, j| t.p[i][j]);
    let zoh = Zoh::new(&core, h);
    let hold = HoldMismatch::of(scenario);
    let mut thetadot = hold.map(|m| (m.thetadot0, m.thetadot0));
    let (d, e) = (spec.disturbance, spec.state_error);
    let mut r = t.r0;
    let mut out = TubeRadii {
        at_sample: vec![r],
        during: Vec::with_capacity(kg),
    };
    for k in 0..kg {
        let q = DVector::from_column_slice(&t.q[k]);
        let w = DVector::from_column_slice(&t.omega[k]);
        let rho = t.sigma_u * r + s.k_norm * e;
        let delta = mismatch(hold, &mut thetadot, w.norm() + rho, d, e, h);
        out.during.push(s.mu * r + s.beta * e + s.gamma * delta);
        let defect = zoh.apply(&q, &w) - DVector::from_column_slice(&t.q[k + 1]);
        let defect_p = (defect.transpose() * &p * &defect)[(0, 0)].max(0.0).sqrt();
        r = s.lambda * r + s.beta * e + s.gamma * delta + defect_p;
        out.at_sample.push(r);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> (Certificate, Scenario) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let cert = crate::read_certificate(&root.join("certificates").join(name)).unwrap();
        let s = Scenario::resolve(&cert.scenario.name, &root.join("datasets")).unwrap();
        (cert, s)
    }

    #[test]
    fn a_continuous_tube_shrinks_by_its_rate() {
        let (cert, s) = shipped("point-mass.cert.json");
        let t = &cert.trajectories[0];
        let r = tube_radii(&cert, t, &s).unwrap();
        assert_eq!(r.at_sample.len(), t.goal_step + 1);
        assert_eq!(r.during.len(), t.goal_step);
        assert_eq!(r.at_sample[0], t.r0);
        let k = t.goal_step;
        let want = t.r0 * (-t.alpha * k as f64 * cert.scenario.h).exp();
        assert!((r.at_sample[k] - want).abs() <= 1e-15 * want);
        assert_eq!(r.during[..], r.at_sample[..k]);
    }

    /// The sampled recursion as stated: the floor keeps the radius up (it does not shrink to
    /// zero), each step's swept disk clears Unsafe and the goal disk fits in Goal — the
    /// certificate's own claims, which a wrong recursion (a missing term, the continuous
    /// formula) breaks or makes trivial.
    #[test]
    fn a_sampled_tube_follows_the_recursion_and_its_claims() {
        for name in [
            "rigid-object.sampled.cert.json",
            "point-mass.sampled.cert.json",
        ] {
            let (cert, s) = shipped(name);
            let cy = LinearCore::for_plant(&s.plant).cy;
            let spec = cert.sampled.clone().unwrap();
            for t in &cert.trajectories {
                let r = tube_radii(&cert, t, &s).unwrap();
                let c = t.sampled.as_ref().unwrap();
                let floor = c.beta * spec.state_error + c.gamma * spec.disturbance;
                assert!(r.at_sample.iter().skip(1).all(|&x| x >= floor), "{name}");
                let y = |k: usize| {
                    let q = DVector::from_column_slice(&t.q[k]);
                    let v = &cy * q;
                    [v[0], v[1]]
                };
                for k in 0..t.goal_step {
                    assert!(r.during[k] >= c.mu * r.at_sample[k], "{name} {k}");
                    for u in &s.unsafe_sets {
                        assert!(
                            u.distance(y(k)) > t.sigma_y * r.during[k],
                            "{name} step {k}"
                        );
                    }
                }
                let kg = t.goal_step;
                let inside = s.goal.depth(y(kg));
                assert!(inside >= t.sigma_y * r.at_sample[kg], "{name}: goal");
                let tight = (0..t.goal_step)
                    .flat_map(|k| s.unsafe_sets.iter().map(move |u| (k, u)))
                    .map(|(k, u)| t.sigma_y * r.during[k] / u.distance(y(k)))
                    .fold(t.sigma_y * r.at_sample[kg] / inside, f64::max);
                // And the largest r_0 was chosen: some claim is close to binding (measured:
                // 0.86–0.999 of its budget; the input margin, not drawn, binds the rest).
                assert!(tight > 0.85, "{name} {}: {tight}", t.id);
                // Not the continuous formula (α is 0 in a sampled certificate).
                assert_ne!(r.at_sample[kg], t.r0, "{name}");
            }
        }
    }
}
