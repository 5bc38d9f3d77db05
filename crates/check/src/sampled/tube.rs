//! The sampled tube of one trajectory (DESIGN.md §4.2, "The tube"): per step the commanded
//! input, the mismatch `Δ_k` (with the rigid object's `θ̇` enclosure), safety of the swept
//! nominal grown by `σ_y (μ r_k + β E + γ Δ_k)`, the defect and
//! `r_{k+1} = λ r_k + β E + γ Δ_k + ‖d_k‖_P`, and the goal. Everything rounded up.

use super::Loop;
use crate::format::{SampledTube, Scenario, Traj};
use crate::geometry::Budget;
use crate::interval::{up_add, up_mul, I};
use crate::plant::{Bound, Core};
use crate::tube::{check_defect, check_goal, check_input, check_safe, defect, im, Flow, Nominal};

type R<T> = Result<T, String>;

/// The sampled tube from the radius `r` (`r0`, plus the start offset as for a continuous
/// certificate), the loop `lp` and the trajectory's checked constants `tc`.
#[allow(clippy::too_many_arguments)]
pub fn check_tube(
    s: &Scenario,
    core: &Core,
    flow: &Flow,
    t: &Traj,
    bound: &Bound,
    mut r: f64,
    lp: &Loop,
    tc: &SampledTube,
    budget: &Budget,
) -> R<()> {
    let (h, d) = (s.h, lp.d);
    let kg = t.goal_step as usize;
    let pi = im(&t.p);
    let be = up_mul(tc.beta, lp.e);
    let ke = up_mul(tc.k_norm, lp.e);
    // The rigid object's θ̇(t_k) enclosure and c = sqrt(a² + b²)/I.
    let mut spin = lp.spin.map(|(th0, c)| (I::pt(th0), c));
    let thetadot = |th: I, step: usize| -> R<f64> {
        let mag = th.lo.abs().max(th.hi.abs());
        let max = tc.thetadot_max.unwrap_or(0.0);
        if !(mag <= max) {
            return Err(format!(
                "sampled.thetadot_max = {max} too small: |θ̇| ≤ {mag} at step {step} (θ̇ ∈ [{}, {}])",
                th.lo, th.hi
            ));
        }
        Ok(mag)
    };
    for step in 0..kg {
        let nominal = Nominal::new(core, t, step);
        let w = &t.omega[step];
        // The command: ‖ω_k − ω*_k‖ ≤ ρ = σ_u r + k_norm E.
        let rho = up_add(up_mul(t.sigma_u, r), ke);
        check_input(bound, w, rho, "ρ = σ_u r + k_norm E", step)?;
        // The mismatch Δ_k.
        let delta = match spin {
            None => d,
            Some((th, c)) => {
                let wn = up_add(I::pt(w[0]).sq().add(I::pt(w[1]).sq()).sqrt_hi(), rho);
                let tau = up_mul(c, up_add(wn, d));
                let mag = thetadot(th, step)?;
                let hold = up_add(
                    up_add(lp.e, up_mul(h, mag)),
                    (up_mul(up_mul(h, h), tau) / 2.0).next_up(),
                );
                let ht = up_mul(h, tau);
                spin = Some((th.add(I::new(-ht, ht)), c));
                up_add(d, up_mul(hold, wn))
            }
        };
        let gd = up_mul(tc.gamma, delta);
        // Between samples: ‖e‖_P ≤ μ r + β E + γ Δ_k.
        let rs = up_add(up_add(up_mul(tc.mu, r), be), gd);
        let g = up_mul(t.sigma_y, rs);
        for sub in &flow.subs {
            check_safe(
                s,
                core,
                &nominal.at(sub),
                g,
                "σ_y (μ r + β E + γ Δ_k)",
                step,
                budget,
            )?;
        }
        // The next sample.
        let dn = defect(flow, &nominal, &pi, t, step);
        r = up_add(up_add(up_add(up_mul(tc.lambda, r), be), gd), dn);
        check_defect(r, dn, step)?;
    }
    if let Some((th, _)) = spin {
        thetadot(th, kg)?;
    }
    check_goal(s, core, t, r)
}
