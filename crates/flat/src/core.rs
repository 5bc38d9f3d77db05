//! The linear core `dq/dt = A q + c + B ω`, `y = C q` of every plant (DESIGN.md §2).

use nalgebra::{DMatrix, DVector};
use playsafe_plants::{CoreLayout, PlantModel};

/// The linear core of a plant: `dq/dt = A q + c + B ω`, `y = C q` (DESIGN.md §2).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearCore {
    /// `A` (`N × N`).
    pub a: DMatrix<f64>,
    /// `B` (`N × m`).
    pub b: DMatrix<f64>,
    /// The constant drift `c` (`N`).
    pub c: DVector<f64>,
    /// The output map `C` (`m × N`).
    pub cy: DMatrix<f64>,
}

impl LinearCore {
    /// State dimension `N`.
    pub fn state_dim(&self) -> usize {
        self.a.nrows()
    }

    /// Input dimension `m`.
    pub fn input_dim(&self) -> usize {
        self.b.ncols()
    }

    /// Output dimension.
    pub fn output_dim(&self) -> usize {
        self.cy.nrows()
    }

    /// The chain of integrators of a differentially flat plant with `m` flat outputs whose
    /// state holds derivatives up to order `ell`: `q = [η; η'; …; η^(ℓ)] ∈ R^{m(ℓ+1)}`,
    /// `ω = η^(ℓ+1)`, `c = 0`, `C = [I 0 … 0]` (DESIGN.md §2 and Errata 2: `N = m(ℓ+1)`).
    pub fn chain(ell: usize, m: usize) -> Self {
        let n = m * (ell + 1);
        let mut a = DMatrix::zeros(n, n);
        for i in 0..ell * m {
            a[(i, i + m)] = 1.0;
        }
        let mut b = DMatrix::zeros(n, m);
        let mut cy = DMatrix::zeros(m, n);
        for j in 0..m {
            b[(ell * m + j, j)] = 1.0;
            cy[(j, j)] = 1.0;
        }
        Self {
            a,
            b,
            c: DVector::zeros(n),
            cy,
        }
    }

    /// The linear core of a scenario's plant (DESIGN.md §3):
    /// * point mass and rigid object: per axis `p' = v`, `v' = bias − stiffness·p + damping·v + w`
    ///   with `q = (X, Ẋ, Y, Ẏ)` (paper eq. (17));
    /// * planar quadrotor: the chain integrator with `ℓ = 3`, `m = 2`, `q ∈ R⁸`.
    pub fn for_plant(model: &PlantModel) -> Self {
        let drift = match model.seam().core_layout() {
            CoreLayout::Axes(drift) => drift,
            CoreLayout::Chain { order, outputs } => return Self::chain(order, outputs),
        };
        let mut a = DMatrix::zeros(4, 4);
        let mut b = DMatrix::zeros(4, 2);
        let mut c = DVector::zeros(4);
        let mut cy = DMatrix::zeros(2, 4);
        for axis in 0..2 {
            let (p, v) = (2 * axis, 2 * axis + 1);
            a[(p, v)] = 1.0;
            a[(v, p)] = -drift.stiffness;
            a[(v, v)] = drift.damping;
            b[(v, axis)] = 1.0;
            c[v] = drift.bias;
            cy[(axis, p)] = 1.0;
        }
        Self { a, b, c, cy }
    }

    /// The vector field `A q + c + B ω`.
    pub fn field(&self, q: &DVector<f64>, omega: &DVector<f64>) -> DVector<f64> {
        &self.a * q + &self.c + &self.b * omega
    }

    /// The output `y = C q`.
    pub fn output(&self, q: &DVector<f64>) -> DVector<f64> {
        &self.cy * q
    }
}
