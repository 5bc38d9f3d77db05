//! Exact reduction of isotropic multi-axis cores to one axis (an optimisation of DESIGN.md §2.1).
//!
//! Both paper plants have cores made of `g` identical axes: per axis the same `(A₁, b₁, c₁, π₁)`,
//! one input, one output and one offset coordinate per axis, the states stored either axis by
//! axis (the rigid object: `(p_x, v_x, p_y, v_y)`) or interleaved (the quadrotor:
//! `[η; η'; η''; η''']`, `η ∈ R²`). Up to that state permutation the data are `I_g ⊗ A₁`,
//! `I_g ⊗ b₁`, `I_g ⊗ c₁`, `I_g ⊗ π₁`, and the SDP is invariant under `Q ↦ (R⊗I) Q (R⊗I)ᵀ`,
//! `Y ↦ R Y (R⊗I)ᵀ` for every orthogonal `R` (the budgets are Euclidean norms over the axes).
//! Averaging an optimal point over that group (the program is convex) gives an optimal point of
//! the form `Q = I_g ⊗ Q₁`, `Y = I_g ⊗ Y₁`, on which every constraint splits into `g` copies of
//! the one-axis constraint: the one-axis SDP has the same optimum, at `(N/g)`-sized blocks
//! (4× fewer rows for `g = 2`, ~10× less work). The caller verifies the expanded tube on the
//! full core, so the reduction cannot make a wrong tube pass.

use nalgebra::DMatrix;

use crate::sdp::SdpOptimum;

/// How the states of `g` identical axes are laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    /// State `j` of axis `i` at `i·n₁ + j`.
    Blocks,
    /// State `j` of axis `i` at `j·g + i`.
    Interleaved,
}

/// A detected isotropic split: `g` axes of `n₁` states each, and the one-axis data.
pub(crate) struct AxisSplit {
    layout: Layout,
    g: usize,
    n1: usize,
    /// `A₁`, `n₁ × n₁`.
    pub a1: DMatrix<f64>,
    /// `b₁`, `n₁ × 1`.
    pub b1: DMatrix<f64>,
    /// `c₁`, `1 × n₁`.
    pub c1: DMatrix<f64>,
    /// `π₁`, `n₁ × 1`.
    pub pi1: DMatrix<f64>,
}

impl AxisSplit {
    fn idx(&self, axis: usize, j: usize) -> usize {
        match self.layout {
            Layout::Blocks => axis * self.n1 + j,
            Layout::Interleaved => j * self.g + axis,
        }
    }

    /// Expands a one-axis solution to `Q = I_g ⊗ Q₁`, `Y = I_g ⊗ Y₁` in the full state order.
    pub fn expand(&self, one: SdpOptimum) -> SdpOptimum {
        let n = self.g * self.n1;
        let mut q = DMatrix::zeros(n, n);
        let mut y = DMatrix::zeros(self.g, n);
        for axis in 0..self.g {
            for j in 0..self.n1 {
                y[(axis, self.idx(axis, j))] = one.y[(0, j)];
                for l in 0..self.n1 {
                    q[(self.idx(axis, j), self.idx(axis, l))] = one.q[(j, l)];
                }
            }
        }
        SdpOptimum { q, y, ..one }
    }
}

impl AxisSplit {
    /// The one-axis block of a matrix with `N` rows and `N` (`square`) or `g` columns that is
    /// `I_g ⊗ (block)` in this split's layout — e.g. `Φ(h)`, `Γ(h)B` of the split core —, or
    /// `None` if it is not exactly of that form.
    pub fn restrict(&self, m: &DMatrix<f64>, square: bool) -> Option<DMatrix<f64>> {
        let (g, n1) = (self.g, self.n1);
        let cols1 = if square { n1 } else { 1 };
        if m.nrows() != g * n1 || m.ncols() != g * cols1 {
            return None;
        }
        let col = |axis: usize, l: usize| if square { self.idx(axis, l) } else { axis };
        let one = DMatrix::from_fn(n1, cols1, |j, l| m[(self.idx(0, j), col(0, l))]);
        for i in 0..g {
            for j in 0..n1 {
                for k in 0..g {
                    for l in 0..cols1 {
                        let want = if i == k { one[(j, l)] } else { 0.0 };
                        if m[(self.idx(i, j), col(k, l))] != want {
                            return None;
                        }
                    }
                }
            }
        }
        Some(one)
    }
}

/// Detects `g ≥ 2` identical axes (one input, output and offset each) in either layout, with
/// exact equality of the floats; `None` when the core does not split.
pub(crate) fn split(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
) -> Option<AxisSplit> {
    let n = a.nrows();
    let g = b.ncols();
    if g < 2 || c.nrows() != g || pi.ncols() != g || !n.is_multiple_of(g) {
        return None;
    }
    let n1 = n / g;
    [Layout::Blocks, Layout::Interleaved]
        .into_iter()
        .find_map(|layout| {
            let mut s = AxisSplit {
                layout,
                g,
                n1,
                a1: DMatrix::zeros(n1, n1),
                b1: DMatrix::zeros(n1, 1),
                c1: DMatrix::zeros(1, n1),
                pi1: DMatrix::zeros(n1, 1),
            };
            s.a1 = DMatrix::from_fn(n1, n1, |j, l| a[(s.idx(0, j), s.idx(0, l))]);
            s.b1 = DMatrix::from_fn(n1, 1, |j, _| b[(s.idx(0, j), 0)]);
            s.c1 = DMatrix::from_fn(1, n1, |_, j| c[(0, s.idx(0, j))]);
            s.pi1 = DMatrix::from_fn(n1, 1, |j, _| pi[(s.idx(0, j), 0)]);
            matches(&s, a, b, c, pi).then_some(s)
        })
}

/// Whether the full data equal `I_g ⊗ (one-axis data)` in the split's layout, exactly.
fn matches(
    s: &AxisSplit,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    pi: &DMatrix<f64>,
) -> bool {
    let (g, n1) = (s.g, s.n1);
    let same = |x: f64, y: f64| x == y;
    for i in 0..g {
        for j in 0..n1 {
            let r = s.idx(i, j);
            for k in 0..g {
                let on = i == k;
                if !same(b[(r, k)], if on { s.b1[(j, 0)] } else { 0.0 })
                    || !same(c[(k, r)], if on { s.c1[(0, j)] } else { 0.0 })
                    || !same(pi[(r, k)], if on { s.pi1[(j, 0)] } else { 0.0 })
                {
                    return false;
                }
                for l in 0..n1 {
                    let want = if on { s.a1[(j, l)] } else { 0.0 };
                    if !same(a[(r, s.idx(k, l))], want) {
                        return false;
                    }
                }
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rigid() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let a1 = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.1]);
        let mut a = DMatrix::zeros(4, 4);
        a.view_mut((0, 0), (2, 2)).copy_from(&a1);
        a.view_mut((2, 2), (2, 2)).copy_from(&a1);
        let mut b = DMatrix::zeros(4, 2);
        b[(1, 0)] = 1.0;
        b[(3, 1)] = 1.0;
        let mut c = DMatrix::zeros(2, 4);
        c[(0, 0)] = 1.0;
        c[(1, 2)] = 1.0;
        let pi = c.transpose();
        (a, b, c, pi)
    }

    #[test]
    fn detects_block_and_interleaved_layouts() {
        let (a, b, c, pi) = rigid();
        let s = split(&a, &b, &c, &pi).unwrap();
        assert_eq!(s.layout, Layout::Blocks);
        assert_eq!(s.a1[(1, 0)], -1.0);
        // Interleaved: the quadrotor's chain of integrators, q = [η; η'; η''; η'''].
        let mut a = DMatrix::zeros(8, 8);
        for i in 0..6 {
            a[(i, i + 2)] = 1.0;
        }
        let mut b = DMatrix::zeros(8, 2);
        b[(6, 0)] = 1.0;
        b[(7, 1)] = 1.0;
        let c = DMatrix::identity(2, 8);
        let s = split(&a, &b, &c, &c.transpose()).unwrap();
        assert_eq!(s.layout, Layout::Interleaved);
        assert_eq!(s.a1, DMatrix::from_fn(4, 4, |j, l| f64::from(l == j + 1)));
    }

    #[test]
    fn rejects_coupled_or_unequal_axes() {
        let (mut a, b, c, pi) = rigid();
        a[(0, 3)] = 1e-9;
        assert!(split(&a, &b, &c, &pi).is_none());
        let (mut a, b, c, pi) = rigid();
        a[(3, 3)] = 0.2;
        assert!(split(&a, &b, &c, &pi).is_none());
        let (a, mut b, c, pi) = rigid();
        b[(3, 1)] = 2.0;
        assert!(split(&a, &b, &c, &pi).is_none());
        let (a, b, c, _) = rigid();
        let pi1 = DMatrix::from_row_slice(4, 1, &[1.0, 0.0, 0.0, 0.0]);
        assert!(split(&a, &b, &c, &pi1).is_none());
    }
}
