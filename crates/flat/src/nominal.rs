//! Nominal trajectories `(q*_k, ω*_k)` on the grid `t_k = k h` (DESIGN.md §2).

use nalgebra::DVector;

use crate::core::LinearCore;
use crate::zoh::Zoh;

/// A nominal trajectory is not well formed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NominalError {
    /// `h` is not a positive finite number.
    #[error("step h = {0} must be positive and finite")]
    BadStep(f64),
    /// There must be exactly one more state sample than input samples.
    #[error("{states} state samples and {inputs} inputs: a nominal of K steps has K + 1 states and K inputs")]
    Counts {
        /// Number of `q*` samples.
        states: usize,
        /// Number of `ω*` samples.
        inputs: usize,
    },
    /// A sample has the wrong length.
    #[error("step {step}: {what} has length {got}, the linear core needs {expected}")]
    Dimension {
        /// Which sample.
        step: usize,
        /// `q` or `omega`.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The required length.
        expected: usize,
    },
    /// A sample holds NaN or an infinity.
    #[error("step {step}: {what}[{index}] = {value} is not finite")]
    NotFinite {
        /// Which sample.
        step: usize,
        /// `q` or `omega`.
        what: &'static str,
        /// Component.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// A nominal trajectory of the linear core: states `q*_0 … q*_K` at `t_k = k h` and inputs
/// `ω*_0 … ω*_{K−1}`, `ω*_k` held on `[t_k, t_{k+1})` (DESIGN.md §2).
#[derive(Clone, Debug, PartialEq)]
pub struct Nominal {
    /// Step `h` (s).
    pub h: f64,
    /// `q*_k`, `k = 0..=K`.
    pub q: Vec<DVector<f64>>,
    /// `ω*_k`, `k = 0..K`.
    pub omega: Vec<DVector<f64>>,
}

impl Nominal {
    /// Checks counts, dimensions against `core` and finiteness.
    pub fn new(
        core: &LinearCore,
        h: f64,
        q: Vec<DVector<f64>>,
        omega: Vec<DVector<f64>>,
    ) -> Result<Self, NominalError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(NominalError::BadStep(h));
        }
        if q.len() != omega.len() + 1 {
            return Err(NominalError::Counts {
                states: q.len(),
                inputs: omega.len(),
            });
        }
        let check = |what, v: &DVector<f64>, step, expected| {
            if v.len() != expected {
                return Err(NominalError::Dimension {
                    step,
                    what,
                    got: v.len(),
                    expected,
                });
            }
            match v.iter().position(|x| !x.is_finite()) {
                Some(index) => Err(NominalError::NotFinite {
                    step,
                    what,
                    index,
                    value: v[index],
                }),
                None => Ok(()),
            }
        };
        for (k, v) in q.iter().enumerate() {
            check("q", v, k, core.state_dim())?;
        }
        for (k, v) in omega.iter().enumerate() {
            check("omega", v, k, core.input_dim())?;
        }
        Ok(Self { h, q, omega })
    }

    /// The exact nominal from `q0` under inputs `omega` (each held for `h`).
    pub fn propagate(zoh: &Zoh, q0: DVector<f64>, omega: Vec<DVector<f64>>) -> Self {
        let mut q = Vec::with_capacity(omega.len() + 1);
        q.push(q0);
        for w in &omega {
            let next = zoh.apply(q.last().expect("q0 pushed"), w);
            q.push(next);
        }
        Self {
            h: zoh.step,
            q,
            omega,
        }
    }

    /// Number of steps `K`.
    pub fn steps(&self) -> usize {
        self.omega.len()
    }

    /// Time `t_k = k h`.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.h
    }

    /// The one-step defects `d_k = q̄_k(h) − q*_{k+1}` (DESIGN.md §2), with `zoh` the
    /// discretisation over this nominal's `h`. Exactly generated nominals have `‖d_k‖ ~ 1e−15`.
    pub fn defects(&self, zoh: &Zoh) -> Vec<DVector<f64>> {
        debug_assert!((zoh.step - self.h).abs() <= 1e-15 * self.h.max(1.0));
        (0..self.steps())
            .map(|k| zoh.apply(&self.q[k], &self.omega[k]) - &self.q[k + 1])
            .collect()
    }

    /// The nominal between samples, `q̄_k(s) = Φ(s) q*_k + Γ(s)(B ω*_k + c)` for `s ∈ [0, h]`.
    pub fn between(&self, core: &LinearCore, k: usize, s: f64) -> DVector<f64> {
        Zoh::new(core, s).apply(&self.q[k], &self.omega[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn core() -> LinearCore {
        LinearCore::chain(1, 2)
    }

    #[test]
    fn propagated_nominal_has_tiny_defects_and_perturbation_shows() {
        let core = core();
        let zoh = Zoh::new(&core, 0.05);
        let omega: Vec<_> = (0..100)
            .map(|k| DVector::from_vec(vec![(k as f64 * 0.1).sin(), 0.5]))
            .collect();
        let mut nom = Nominal::propagate(&zoh, DVector::from_vec(vec![0.0, 1.0, 0.5, -0.2]), omega);
        let worst = nom
            .defects(&zoh)
            .iter()
            .map(|d| d.amax())
            .fold(0.0, f64::max);
        assert!(worst < 1e-14, "{worst:e}");
        nom.q[37][1] += 1e-6;
        let d = nom.defects(&zoh);
        assert!(d[36].amax() > 0.9e-6 && d[37].amax() > 0.9e-6);
        assert!(d[35].amax() < 1e-14);
    }

    #[test]
    fn between_samples_matches_the_endpoints() {
        let core = core();
        let zoh = Zoh::new(&core, 0.05);
        let nom = Nominal::propagate(
            &zoh,
            DVector::from_vec(vec![0.0, 1.0, 0.5, -0.2]),
            vec![DVector::from_vec(vec![1.0, 2.0]); 3],
        );
        assert!((nom.between(&core, 1, 0.0) - &nom.q[1]).amax() < 1e-15);
        assert!((nom.between(&core, 1, 0.05) - &nom.q[2]).amax() < 1e-14);
    }

    #[test]
    fn malformed_nominals_are_rejected() {
        let core = core();
        let q = vec![DVector::zeros(4); 3];
        let w = vec![DVector::zeros(2); 2];
        assert!(Nominal::new(&core, 0.1, q.clone(), w.clone()).is_ok());
        assert!(matches!(
            Nominal::new(&core, 0.0, q.clone(), w.clone()),
            Err(NominalError::BadStep(_))
        ));
        assert!(matches!(
            Nominal::new(&core, 0.1, q.clone(), w[..1].to_vec()),
            Err(NominalError::Counts { .. })
        ));
        let mut bad = q.clone();
        bad[2] = DVector::zeros(3);
        let e = Nominal::new(&core, 0.1, bad, w.clone()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "step 2: q has length 3, the linear core needs 4"
        );
        let mut nan = w.clone();
        nan[1][1] = f64::NAN;
        let e = Nominal::new(&core, 0.1, q, nan).unwrap_err();
        assert_eq!(e.to_string(), "step 1: omega[1] = NaN is not finite");
    }
}
