//! A planner **sweep**: many valid nominals from many initial states, cheaply (the 10,000-
//! trajectory throughput benchmark of BENCHMARKS.md, and any user who wants a dense dataset).
//!
//! A full [`plan`] (grid search + SCP + nonlinear validation) costs ~0.2 s. A sweep plans a
//! `R × R` grid of **references** over Init in full, then derives the nominal from every other
//! start `d` by **retargeting** the nearest reference `(q_ref, ω_ref)`: the exact ZOH trajectory
//! of the linear core (DESIGN.md §2)
//!
//! ```text
//! q_{k+1} = Φ q_k + Γ ω_k,   ω_k = ω_ref,k − K_t (q_k − q_ref,k),   q_0 = T(x_0(d), z_0)
//! ```
//!
//! with a slow pole-placement gain `K_t` ([`playsafe_flat::spline::tracking_gain`]), so the
//! offset to the reference decays while the input stays near the reference's. Every retargeted
//! nominal is then validated exactly like a plan: the **nonlinear** plant is re-simulated through
//! its transform ([`playsafe_plants::rollout`]) and must avoid Unsafe, respect the input bound at
//! every RK4 substep and end in Goal; starts that fail are reported, never written.

use nalgebra::{DMatrix, DVector};
use playsafe_flat::spline::{tracking_gain, CoreChains, Tracking};
use playsafe_flat::{LinearCore, Nominal, Zoh};
use playsafe_plants::rollout::{rollout, Drive, Rollout, StopAt};
use playsafe_plants::Scenario;

use crate::{grid_offsets, plan, Plan, PlanError, PlanSettings};

/// The planner name recorded for retargeted sweep nominals.
pub const SWEEP_NAME: &str = "playsafe-planner/sweep-retarget";

/// Settings of a sweep.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SweepSettings {
    /// `R`: the references are planned in full from an `R × R` grid over Init (default 5).
    pub references: usize,
    /// Poles of the retargeting gain `K_t` (default 0.8–1.2 rad/s: slow, so the feedback adds
    /// little input to the reference's).
    pub tracking: TrackingPoles,
    /// Settings of the full reference plans (and the RK4 step of every validation).
    pub plan: PlanSettings,
}

/// The pole range of the retargeting gain (rad/s), as in [`Tracking`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TrackingPoles {
    /// Slowest pole magnitude.
    pub slowest: f64,
    /// Fastest pole magnitude.
    pub fastest: f64,
}

impl Default for SweepSettings {
    fn default() -> Self {
        Self {
            references: 5,
            tracking: TrackingPoles {
                slowest: 0.8,
                fastest: 1.2,
            },
            plan: PlanSettings::default(),
        }
    }
}

/// The references of a sweep and the retargeting gain: everything [`Sweep::retarget`] needs.
pub struct Sweep<'a> {
    scenario: &'a Scenario,
    core: LinearCore,
    zoh: Zoh,
    gain: DMatrix<f64>,
    rk4_step: f64,
    /// The full plans, from the grid starts that were feasible.
    pub references: Vec<Plan>,
    /// The grid starts whose full plan failed, with the reason.
    pub failed_references: Vec<(Vec<f64>, String)>,
}

/// A nominal derived from a reference and validated on the nonlinear plant.
#[derive(Clone, Debug)]
pub struct Retargeted {
    /// The Init offset `d` it starts from.
    pub d: Vec<f64>,
    /// Index of the reference it follows in [`Sweep::references`].
    pub reference: usize,
    /// The exact ZOH nominal `(q*, ω*)` of the linear core.
    pub nominal: Nominal,
    /// The validating nonlinear re-simulation.
    pub rollout: Rollout,
}

impl<'a> Sweep<'a> {
    /// Plans the `R × R` references in full (in parallel with rayon) and builds `K_t`.
    /// An error when no reference is feasible or the settings are unusable.
    pub fn new(scenario: &'a Scenario, settings: &SweepSettings) -> Result<Self, PlanError> {
        use rayon::prelude::*;
        if settings.references == 0 {
            return Err(PlanError::Settings(
                "a sweep needs at least 1 reference".into(),
            ));
        }
        let core = LinearCore::for_plant(&scenario.plant);
        let chains = CoreChains::of(&core).map_err(|e| PlanError::Settings(e.to_string()))?;
        let tracking = Tracking {
            slowest: settings.tracking.slowest,
            fastest: settings.tracking.fastest,
        };
        let gain = tracking_gain(&core, &chains, &tracking)
            .map_err(|e| PlanError::Settings(e.to_string()))?;
        let zoh = Zoh::new(&core, scenario.h);
        let starts = grid_offsets(scenario, settings.references);
        let plans: Vec<(Vec<f64>, Result<Plan, PlanError>)> = starts
            .into_par_iter()
            .map(|d| {
                let p = plan(scenario, &d, &settings.plan);
                (d, p)
            })
            .collect();
        let mut references = Vec::new();
        let mut failed_references = Vec::new();
        for (d, p) in plans {
            match p {
                Ok(p) => references.push(p),
                Err(e) => failed_references.push((d, e.to_string())),
            }
        }
        if references.is_empty() {
            return Err(PlanError::Invalid(format!(
                "no reference of the {}×{} grid is feasible: {}",
                settings.references,
                settings.references,
                failed_references
                    .first()
                    .map_or(String::new(), |(d, e)| format!("{d:?}: {e}"))
            )));
        }
        Ok(Self {
            scenario,
            core,
            zoh,
            gain,
            rk4_step: settings.plan.rk4_step,
            references,
            failed_references,
        })
    }

    /// The reference whose start is nearest to `d` (Euclidean in Init offsets; ties: lowest
    /// index).
    pub fn nearest(&self, d: &[f64]) -> usize {
        let dist = |p: &Plan| {
            p.d.iter()
                .zip(d)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
        };
        let mut best = 0;
        for (i, p) in self.references.iter().enumerate() {
            if dist(p) < dist(&self.references[best]) {
                best = i;
            }
        }
        best
    }

    /// The retargeted nominal from `d` (see the module docs), validated on the nonlinear plant.
    pub fn retarget(&self, d: &[f64]) -> Result<Retargeted, PlanError> {
        let s = self.scenario;
        if !s.init.contains(d) {
            return Err(PlanError::OutsideInit(d.to_vec()));
        }
        let reference = self.nearest(d);
        let r = &self.references[reference].nominal;
        let x0 = s.init.state(d);
        let q0 = s.transform().core_state(&x0, &s.init.extension)?;
        let steps = r.omega.len();
        let mut q: Vec<DVector<f64>> = Vec::with_capacity(steps + 1);
        let mut omega = Vec::with_capacity(steps);
        q.push(q0);
        for k in 0..steps {
            let w = &r.omega[k] - &self.gain * (&q[k] - &r.q[k]);
            q.push(self.zoh.apply(&q[k], &w));
            omega.push(w);
        }
        let nominal = Nominal::new(&self.core, s.h, q, omega)
            .map_err(|e| PlanError::Invalid(e.to_string()))?;
        let run = rollout(
            s,
            d,
            Drive::Core(&nominal.omega),
            self.rk4_step,
            StopAt::InputsEnd,
        )
        .map_err(PlanError::Invalid)?;
        run.is_valid(s).map_err(PlanError::Invalid)?;
        if !run.ends_in_goal(s) {
            return Err(PlanError::Invalid("does not end in Goal".into()));
        }
        Ok(Retargeted {
            d: d.to_vec(),
            reference,
            nominal,
            rollout: run,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(name: &str) -> Scenario {
        let datasets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
        Scenario::resolve(name, &datasets).expect("shipped scenario")
    }

    #[test]
    fn retargeted_nominals_are_exact_and_valid() {
        let s = scenario("rigid-object-wide");
        let settings = SweepSettings {
            references: 2,
            ..SweepSettings::default()
        };
        let sweep = Sweep::new(&s, &settings).expect("references");
        assert_eq!(sweep.references.len(), 4, "{:?}", sweep.failed_references);
        let starts = crate::random_offsets(&s, 6, 7);
        let mut ok = 0;
        for d in &starts {
            let Ok(r) = sweep.retarget(d) else { continue };
            ok += 1;
            // An exact ZOH trajectory of the core, from the start's own core state.
            let zoh = Zoh::new(&sweep.core, s.h);
            for dfct in r.nominal.defects(&zoh) {
                assert!(dfct.amax() < 1e-9, "defect {}", dfct.amax());
            }
            let q0 = s
                .transform()
                .core_state(&s.init.state(d), &s.init.extension)
                .unwrap();
            assert!((&r.nominal.q[0] - q0).amax() == 0.0);
            assert!(r.rollout.ends_in_goal(&s));
            // The nearest reference: no other is closer.
            let dist = |p: &Plan| (p.d[0] - d[0]).hypot(p.d[1] - d[1]);
            let me = dist(&sweep.references[r.reference]);
            assert!(sweep.references.iter().all(|p| dist(p) >= me));
        }
        assert!(ok >= 5, "only {ok} of 6 retargeted starts are valid");
    }

    #[test]
    fn bad_settings_and_starts_are_errors() {
        let s = scenario("rigid-object");
        let zero = SweepSettings {
            references: 0,
            ..SweepSettings::default()
        };
        assert!(matches!(Sweep::new(&s, &zero), Err(PlanError::Settings(_))));
        let neg = SweepSettings {
            references: 1,
            tracking: TrackingPoles {
                slowest: -1.0,
                fastest: 1.0,
            },
            ..SweepSettings::default()
        };
        assert!(matches!(Sweep::new(&s, &neg), Err(PlanError::Settings(_))));
        let one = SweepSettings {
            references: 1,
            ..SweepSettings::default()
        };
        let sweep = Sweep::new(&s, &one).unwrap();
        assert!(matches!(
            sweep.retarget(&[10.0, 10.0]),
            Err(PlanError::OutsideInit(_))
        ));
    }
}
