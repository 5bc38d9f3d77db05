//! Exact zero-order-hold discretisation of the linear core (DESIGN.md §2):
//! `q(t + s) = Φ(s) q(t) + Γ(s) (B ω + c)` with `Φ(s) = e^{As}`, `Γ(s) = ∫₀ˢ e^{Ar} dr`.

use nalgebra::{DMatrix, DVector};

use crate::core::LinearCore;

/// The exact one-step map of the linear core over a step `s` with `ω` held constant.
#[derive(Clone, Debug, PartialEq)]
pub struct Zoh {
    /// The step `s` (s).
    pub step: f64,
    /// `Φ(s) = e^{As}`.
    pub phi: DMatrix<f64>,
    /// `Γ(s) B`.
    pub gamma_b: DMatrix<f64>,
    /// `Γ(s) c`.
    pub gamma_c: DVector<f64>,
}

impl Zoh {
    /// Discretises `core` over a step `s` by one matrix exponential of the augmented matrix
    /// `M = [A B c; 0 0 0]`: `e^{Ms} = [Φ(s) Γ(s)B Γ(s)c; 0 I 0; 0 0 1]`.
    pub fn new(core: &LinearCore, step: f64) -> Self {
        let n = core.state_dim();
        let m = core.input_dim();
        let mut aug = DMatrix::zeros(n + m + 1, n + m + 1);
        aug.view_mut((0, 0), (n, n)).copy_from(&core.a);
        aug.view_mut((0, n), (n, m)).copy_from(&core.b);
        aug.view_mut((0, n + m), (n, 1)).copy_from(&core.c);
        let e = (aug * step).exp();
        Self {
            step,
            phi: e.view((0, 0), (n, n)).into_owned(),
            gamma_b: e.view((0, n), (n, m)).into_owned(),
            gamma_c: e.column(n + m).rows(0, n).into_owned(),
        }
    }

    /// `q(t + s)` from `q(t)` under constant `ω`.
    pub fn apply(&self, q: &DVector<f64>, omega: &DVector<f64>) -> DVector<f64> {
        &self.phi * q + &self.gamma_b * omega + &self.gamma_c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn double_integrator_has_the_closed_form() {
        let core = LinearCore::chain(1, 1);
        let h = 0.37;
        let z = Zoh::new(&core, h);
        assert!((z.phi[(0, 0)] - 1.0).abs() < 1e-15);
        assert!((z.phi[(0, 1)] - h).abs() < 1e-15);
        assert!((z.phi[(1, 0)]).abs() < 1e-15);
        assert!((z.gamma_b[(0, 0)] - h * h / 2.0).abs() < 1e-15);
        assert!((z.gamma_b[(1, 0)] - h).abs() < 1e-15);
        assert!(z.gamma_c.amax() == 0.0);
    }

    #[test]
    fn chain_of_order_three_in_two_outputs() {
        let core = LinearCore::chain(3, 2);
        assert_eq!(core.state_dim(), 8);
        let h = 0.1;
        let z = Zoh::new(&core, h);
        // η(h) = η + h η' + h²/2 η'' + h³/6 η''' + h⁴/24 ω.
        let q = DVector::from_vec((1..=8).map(f64::from).collect());
        let w = DVector::from_vec(vec![2.0, -3.0]);
        let next = z.apply(&q, &w);
        for j in 0..2 {
            let expect = q[j]
                + h * q[2 + j]
                + h * h / 2.0 * q[4 + j]
                + h.powi(3) / 6.0 * q[6 + j]
                + h.powi(4) / 24.0 * w[j];
            assert!((next[j] - expect).abs() < 1e-13);
            assert!((next[6 + j] - (q[6 + j] + h * w[j])).abs() < 1e-13);
        }
    }

    proptest! {
        /// Two half steps compose to one step (the semigroup property of the exact flow).
        #[test]
        fn half_steps_compose(h in 0.001..0.5f64, q in proptest::collection::vec(-2.0..2.0f64, 4), w in proptest::collection::vec(-2.0..2.0f64, 2)) {
            let core = LinearCore {
                a: DMatrix::from_row_slice(4, 4, &[0.0, 1.0, 0.0, 0.0, -1.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.1]),
                b: DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
                c: DVector::from_vec(vec![0.0, 1.0, 0.0, 1.0]),
                cy: DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            };
            let q = DVector::from_vec(q);
            let w = DVector::from_vec(w);
            let full = Zoh::new(&core, h).apply(&q, &w);
            let half = Zoh::new(&core, h / 2.0);
            let two = half.apply(&half.apply(&q, &w), &w);
            prop_assert!((full - two).amax() < 1e-13);
        }
    }
}
