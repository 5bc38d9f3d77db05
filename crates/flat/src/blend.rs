//! Blending nominals (DESIGN.md §2.3, issue 23): on the linear core a convex combination of
//! nominals on the same time grid is again a nominal; nominals of different lengths are first
//! brought to one grid by [`retime`], which slows a shorter one down along its own path.
//!
//! The core `dq/dt = A q + c + B ω` is affine and the zero-order hold is linear in `(q, ω)`
//! once the weights sum to 1: `Φ q + Γ (B ω + c)` of `Σ λ_i (q_i, ω_i)` is
//! `Σ λ_i (Φ q_i + Γ (B ω_i + c))`, so the defects of a blend are the blend of the defects
//! (plus rounding). Convex input bounds (`‖ω‖ ≤ u_max`, a box) hold for the blend when they
//! hold for every parent. Nothing else does: Unsafe is not convex, so a blend of two safe
//! nominals may cross an obstacle, and a blend must be validated like any episode.

use nalgebra::DVector;

use crate::core::LinearCore;
use crate::nominal::Nominal;
use crate::spline::{import, CoreChains, ImportSettings};

/// Why nominals cannot be blended.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BlendError {
    /// No parent.
    #[error("a blend needs at least one parent")]
    NoParent,
    /// A weight is negative, NaN or infinite.
    #[error("weight {index} = {value} is not a finite number in [0, 1]")]
    Weight {
        /// Which parent.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// The weights do not sum to 1.
    #[error("the weights sum to {sum}, not 1 (a blend is a convex combination)")]
    Sum {
        /// Their sum.
        sum: f64,
    },
    /// Parents on different grids or of different shapes.
    #[error("parent {index}: {what} (parent 0 has {expected}, this one {got})")]
    Shape {
        /// Which parent.
        index: usize,
        /// What differs: `step h`, `steps`, `state dimension`, `input dimension`.
        what: &'static str,
        /// Parent 0's value.
        expected: f64,
        /// This parent's value.
        got: f64,
    },
    /// A nominal cannot be retimed to that length.
    #[error("a nominal of {from} steps cannot be retimed to {to}: {reason}")]
    Retime {
        /// Its steps.
        from: usize,
        /// The steps asked for.
        to: usize,
        /// Why not.
        reason: String,
    },
    /// The retimed path could not be fitted or followed.
    #[error("retiming: {0}")]
    Fit(String),
}

/// The convex combination `Σ λ_i (q*_i, ω*_i)` of nominals on one grid (same `h`, same number
/// of steps, same dimensions); the weights must be finite, non-negative and sum to 1 within
/// `1e-12`. The result is again a nominal of the core (see the module docs).
pub fn blend(parts: &[(f64, &Nominal)]) -> Result<Nominal, BlendError> {
    let Some((_, first)) = parts.first() else {
        return Err(BlendError::NoParent);
    };
    let mut sum = 0.0;
    for (index, &(w, n)) in parts.iter().enumerate() {
        if !(w.is_finite() && (0.0..=1.0).contains(&w)) {
            return Err(BlendError::Weight { index, value: w });
        }
        sum += w;
        let shape = |what, expected: usize, got: usize| {
            if expected == got {
                Ok(())
            } else {
                Err(BlendError::Shape {
                    index,
                    what,
                    expected: expected as f64,
                    got: got as f64,
                })
            }
        };
        if n.h != first.h {
            return Err(BlendError::Shape {
                index,
                what: "step h",
                expected: first.h,
                got: n.h,
            });
        }
        shape("steps", first.steps(), n.steps())?;
        shape("state dimension", first.q[0].len(), n.q[0].len())?;
        let input = |x: &Nominal| x.omega.first().map_or(0, |w| w.len());
        shape("input dimension", input(first), input(n))?;
    }
    if (sum - 1.0).abs() > 1e-12 {
        return Err(BlendError::Sum { sum });
    }
    let mix = |pick: &dyn Fn(&Nominal) -> &DVector<f64>| -> DVector<f64> {
        let mut out = DVector::zeros(pick(first).len());
        for &(w, n) in parts {
            out.axpy(w, pick(n), 1.0);
        }
        out
    };
    let q = (0..first.q.len()).map(|k| mix(&|n| &n.q[k])).collect();
    let omega = (0..first.steps()).map(|k| mix(&|n| &n.omega[k])).collect();
    Ok(Nominal {
        h: first.h,
        q,
        omega,
    })
}

/// The speed `a` of a retimed path's warp lost by its end (its last speed is about
/// `1 − a` of the original): see [`retime`].
pub const RETIME_SLOWDOWN: f64 = 0.98;

/// `nominal` slowed down to `steps` steps (at least its own): an exact ZOH nominal of the core
/// from exactly the same `q*_0` that follows the output path `C q̄(s(t))` under the time warp
///
/// `s'(t) = 1 − a P(ℓ, t / (σ T))`,  `s(0) = 0`,
///
/// `P(ℓ, ·)` the regularized lower incomplete gamma function of shape `ℓ` (`ℓ` the highest
/// derivative of an output in `q`, at least 1), `a` = [`RETIME_SLOWDOWN`], `T = steps·h`, and
/// `σ` found by bisection so that `s(T) = T_0`, the nominal's own duration. Then
/// `s'(0) = 1` and `s^(j)(0) = 0` for `2 ≤ j ≤ ℓ`, so the path starts in the nominal's own
/// core state; it ends at the nominal's last output; it is increasing (`s' ≥ 1 − a`). A
/// nominal keeping less than `1 − a` of the time cannot be retimed ([`BlendError::Retime`]).
/// The warped path, sampled on the grid, is fitted and followed as an import is
/// (`spline::import` with `settings`), so the result tracks it to the fit's accuracy and is
/// exact on the core. Nothing is claimed about its safety or inputs: whatever uses it
/// validates it.
pub fn retime(
    core: &LinearCore,
    nominal: &Nominal,
    steps: usize,
    settings: &ImportSettings,
) -> Result<Nominal, BlendError> {
    let own = nominal.steps();
    if steps <= own {
        if steps == own {
            return Ok(nominal.clone());
        }
        return Err(BlendError::Retime {
            from: own,
            to: steps,
            reason: "a nominal is only slowed down".into(),
        });
    }
    let chains = CoreChains::of(core).map_err(|e| BlendError::Fit(e.to_string()))?;
    let ell = (0..chains.index.len())
        .map(|j| chains.order(j))
        .max()
        .unwrap_or(1)
        .max(1);
    let (h, t_end, t_own) = (nominal.h, steps as f64 * nominal.h, own as f64 * nominal.h);
    let a = RETIME_SLOWDOWN;
    // ∫₀¹ P(ℓ, x/σ) dx must equal (1 − T_0/T)/a.
    let need = (1.0 - t_own / t_end) / a;
    if !(need < 0.999) {
        return Err(BlendError::Retime {
            from: own,
            to: steps,
            reason: format!(
                "the warp keeps at least {:.0} % of the time",
                100.0 * (1.0 - 0.999 * a)
            ),
        });
    }
    // ∫₀^x P(ℓ, ξ/σ) dξ = σ (Y P(ℓ, Y) − ℓ P(ℓ + 1, Y)), Y = x/σ; it decreases in σ.
    let integral = |x: f64, sigma: f64| -> f64 {
        let y = x / sigma;
        sigma * (y * gamma_p(ell, y) - ell as f64 * gamma_p(ell + 1, y))
    };
    let (mut lo, mut hi) = (1e-6_f64.ln(), 1e6_f64.ln());
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if integral(1.0, mid.exp()) > need {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let sigma = (0.5 * (lo + hi)).exp();
    let times: Vec<f64> = (0..=steps).map(|k| k as f64 * h).collect();
    let outputs: Vec<DVector<f64>> = (0..=steps)
        .map(|k| {
            let t = k as f64 * h;
            let s = (t - a * t_end * integral(t / t_end, sigma)).clamp(0.0, t_own);
            let j = ((s / h).floor() as usize).min(own.saturating_sub(1));
            core.output(&nominal.between(core, j, s - j as f64 * h))
        })
        .collect();
    let fit = import(core, &times, &outputs, &nominal.q[0], h, settings)
        .map_err(|e| BlendError::Fit(e.to_string()))?;
    Ok(fit.nominal)
}

/// `P(n, y) = 1 − e^{−y} Σ_{i<n} yⁱ/i!`, the regularized lower incomplete gamma function of an
/// integer shape `n ≥ 1`.
fn gamma_p(n: usize, y: f64) -> f64 {
    let (mut term, mut sum) = (1.0, 1.0);
    for i in 1..n {
        term *= y / i as f64;
        sum += term;
    }
    (1.0 - (-y).exp() * sum).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use crate::zoh::Zoh;

    use super::*;

    /// The shipped rigid object's core: per axis `p'' = 1 − p + 0.1 p' + w` (DESIGN.md §2,
    /// eq. (17)), with a drift `c`, so that the weights' sum matters.
    fn rigid_core() -> LinearCore {
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../datasets/rigid-object/scenario.toml");
        let s = playsafe_plants::Scenario::load(&file).unwrap();
        let core = LinearCore::for_plant(&s.plant);
        assert!(core.c.iter().any(|&c| c != 0.0));
        core
    }

    fn nominal(core: &LinearCore, h: f64, q0: [f64; 4], phase: f64, k: usize) -> Nominal {
        let zoh = Zoh::new(core, h);
        let omega = (0..k)
            .map(|i| {
                let t = i as f64 * h;
                DVector::from_vec(vec![(t + phase).sin(), 0.5 * (2.0 * t - phase).cos()])
            })
            .collect();
        Nominal::propagate(&zoh, DVector::from_vec(q0.to_vec()), omega)
    }

    fn worst_defect(core: &LinearCore, n: &Nominal) -> f64 {
        n.defects(&Zoh::new(core, n.h))
            .iter()
            .map(|d| d.amax())
            .fold(0.0, f64::max)
    }

    #[test]
    fn retiming_keeps_the_start_state_and_the_end_output_and_is_exact_on_the_core() {
        let core = rigid_core();
        let n = nominal(&core, 0.02, [0.3, -0.4, 1.0, 0.2], 0.3, 60);
        let slow = retime(&core, &n, 80, &ImportSettings::default()).unwrap();
        assert_eq!(slow.steps(), 80);
        assert_eq!(slow.q[0], n.q[0], "the same start state, bit for bit");
        assert!(worst_defect(&core, &slow) < 1e-12);
        let (y, y_slow) = (core.output(&n.q[60]), core.output(&slow.q[80]));
        assert!((&y - &y_slow).amax() < 2e-3, "{y} vs {y_slow}");
        // Along the way it stays on the path: every retimed output is near the nominal's
        // path (the warp only changes when a point is passed).
        let path: Vec<DVector<f64>> = (0..=60).map(|k| core.output(&n.q[k])).collect();
        for q in &slow.q {
            let y = core.output(q);
            let near = path
                .iter()
                .map(|p| (p - &y).norm())
                .fold(f64::MAX, f64::min);
            assert!(near < 0.02, "{y} is {near} from the path");
        }
        // Its own length: unchanged; shorter, or too slow for the warp: refused.
        assert_eq!(
            retime(&core, &n, 60, &ImportSettings::default()).unwrap(),
            n
        );
        assert!(matches!(
            retime(&core, &n, 50, &ImportSettings::default()),
            Err(BlendError::Retime {
                from: 60,
                to: 50,
                ..
            })
        ));
        let e = retime(&core, &n, 3500, &ImportSettings::default()).unwrap_err();
        assert!(
            e.to_string().contains("keeps at least 2 % of the time"),
            "{e}"
        );
        // Three times as long: still from the same start to the same end.
        let slower = retime(&core, &n, 180, &ImportSettings::default()).unwrap();
        assert_eq!(slower.q[0], n.q[0]);
        let y_end = core.output(&slower.q[180]);
        assert!((&y - &y_end).amax() < 5e-3, "{y} vs {y_end}");
    }

    #[test]
    fn refusals_name_the_parent_and_what_differs() {
        let core = rigid_core();
        let a = nominal(&core, 0.02, [0.0; 4], 0.0, 10);
        let b = nominal(&core, 0.02, [0.0; 4], 0.0, 11);
        let c = nominal(&core, 0.01, [0.0; 4], 0.0, 10);
        assert_eq!(blend(&[]), Err(BlendError::NoParent));
        assert!(matches!(
            blend(&[(0.5, &a), (0.5, &b)]),
            Err(BlendError::Shape {
                index: 1,
                what: "steps",
                ..
            })
        ));
        assert!(matches!(
            blend(&[(0.5, &a), (0.5, &c)]),
            Err(BlendError::Shape {
                index: 1,
                what: "step h",
                ..
            })
        ));
        assert!(matches!(
            blend(&[(0.7, &a), (0.7, &a)]),
            Err(BlendError::Sum { .. })
        ));
        assert!(matches!(
            blend(&[(1.5, &a), (-0.5, &a)]),
            Err(BlendError::Weight { index: 0, .. })
        ));
        assert!(matches!(
            blend(&[(f64::NAN, &a)]),
            Err(BlendError::Weight { index: 0, .. })
        ));
        let e = blend(&[(0.5, &a), (0.5, &b)]).unwrap_err().to_string();
        assert!(e.contains("parent 1: steps"), "{e}");
    }

    proptest! {
        /// A convex combination of exact ZOH nominals is an exact ZOH nominal (defects at the
        /// level of rounding), starts at the blended start and has the blended inputs.
        #[test]
        fn a_blend_of_nominals_is_a_nominal(
            q0 in prop::array::uniform4(-2.0..2.0f64),
            q1 in prop::array::uniform4(-2.0..2.0f64),
            q2 in prop::array::uniform4(-2.0..2.0f64),
            phases in prop::array::uniform3(-3.0..3.0f64),
            raw in prop::array::uniform3(0.0..1.0f64),
            to in 60usize..75,
        ) {
            let core = rigid_core();
            let parents = [
                nominal(&core, 0.02, q0, phases[0], 40),
                nominal(&core, 0.02, q1, phases[1], 45),
                nominal(&core, 0.02, q2, phases[2], 55),
            ];
            // Different lengths are first retimed to one length.
            let parents: Vec<Nominal> = parents
                .iter()
                .map(|n| retime(&core, n, to, &ImportSettings::default()).unwrap())
                .collect();
            let total: f64 = raw.iter().sum::<f64>() + 1e-9;
            let mut w: Vec<f64> = raw.iter().map(|r| r / total).collect();
            w[2] = 1.0 - w[0] - w[1];
            prop_assume!(w[2] >= 0.0);
            let parts: Vec<(f64, &Nominal)> = w.iter().copied().zip(parents.iter()).collect();
            let b = blend(&parts).unwrap();
            prop_assert_eq!(b.steps(), to);
            let scale = b.q.iter().map(|q| q.amax()).fold(1.0, f64::max);
            prop_assert!(worst_defect(&core, &b) < 1e-13 * scale, "defect {}", worst_defect(&core, &b));
            let start: DVector<f64> = parts.iter().map(|(w, n)| n.q[0].clone() * *w).sum();
            prop_assert!((&b.q[0] - start).amax() < 1e-14);
            // Convex input bounds hold: the blend's input norm is at most the parents' largest.
            for k in 0..b.steps() {
                let most = parents.iter().map(|n| n.omega[k].norm()).fold(0.0, f64::max);
                prop_assert!(b.omega[k].norm() <= most * (1.0 + 1e-15) + 1e-300);
            }
        }
    }
}
