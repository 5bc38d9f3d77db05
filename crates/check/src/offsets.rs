//! The offset map `Π` (DESIGN.md §2 "Covered initial states"): the core state of a start is
//! affine in the Init offset, `q(x0(d)) = q(x0(d_i)) + Π (d − d_i)`, with one column of `Π`
//! per varied plant coordinate. The columns are the checker's own model of each plant
//! (module `plant`): a 0/1 column for a coordinate that `q` copies (positions; the 4-state
//! plants' velocities), and for the quadrotor's start velocity `Ẋ` the column
//! `e_Ẋ − μ e_Ẍ + μ² e_X⃛` (`Ξ⁻¹` is affine in `Ẋ` with exactly this slope, §3). The entries
//! are dyadic (products of the plant's f64 parameters), so `ΠᵀPΠ` is computed exactly.

use crate::exact::D;

/// One column of `Π`: varying plant coordinate `coord` by `δ` moves the core state by
/// `δ · Σ_(row, c) c · e_row`, exactly, whatever the other coordinates are. The first entry is
/// the column's `lead`, with coefficient 1: the `q` coordinate that copies the plant one.
#[derive(Clone, Debug)]
pub struct Column {
    /// The plant coordinate (an index into `x`, as `init.vary` names it).
    pub coord: usize,
    /// `(q index, coefficient)`, the lead (coefficient 1) first.
    pub entries: Vec<(usize, D)>,
}

impl Column {
    /// The 0/1 column of a plant coordinate that `q[row]` copies.
    pub fn unit(coord: usize, row: usize) -> Column {
        Column {
            coord,
            entries: vec![(row, D::of(1.0))],
        }
    }

    /// The `q` coordinate that copies the plant coordinate (coefficient 1).
    pub fn lead(&self) -> usize {
        self.entries[0].0
    }
}

/// `Π` for an Init: its columns, in the order of `init.vary`.
#[derive(Clone, Debug)]
pub struct Pi {
    /// The columns.
    pub cols: Vec<Column>,
}

impl Pi {
    /// The 0/1 map of the positions `q[0], q[1]` (an Init over a heading covers positions).
    pub fn positions() -> Pi {
        Pi {
            cols: vec![Column::unit(0, 0), Column::unit(1, 1)],
        }
    }

    /// `p`, the number of varied coordinates.
    pub fn len(&self) -> usize {
        self.cols.len()
    }

    /// The lead `q` index of each column.
    pub fn leads(&self) -> Vec<usize> {
        self.cols.iter().map(Column::lead).collect()
    }

    /// `ΠᵀPΠ` (`p × p`), exactly: `Σ_a Σ_b Π_ai P_ab Π_bj` over the columns' entries. `P` must
    /// be at least as large as every row index (checked by the certificate's shape check).
    pub fn form(&self, p: &[Vec<f64>]) -> Vec<Vec<D>> {
        let cols = &self.cols;
        let mut m = vec![vec![D::of(0.0); cols.len()]; cols.len()];
        for i in 0..cols.len() {
            for j in 0..=i {
                let mut s = D::of(0.0);
                for (a, ca) in &cols[i].entries {
                    for (b, cb) in &cols[j].entries {
                        s = s.add(&ca.mul(&D::of(p[*a][*b])).mul(cb));
                    }
                }
                m[j][i] = s.clone();
                m[i][j] = s;
            }
        }
        m
    }

    /// `ΠᵀPΠ` rounded to f64.
    #[cfg(test)]
    pub fn form_approx(&self, p: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.form(p)
            .iter()
            .map(|r| r.iter().map(D::approx).collect())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_form_of_a_unit_map_selects_the_block_and_a_mixed_column_is_exact() {
        let p = vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, 0.25],
            vec![0.5, 0.25, 2.0],
        ];
        let m = Pi {
            cols: vec![Column::unit(0, 2), Column::unit(1, 0)],
        }
        .form_approx(&p);
        assert_eq!(m, vec![vec![2.0, 0.5], vec![0.5, 4.0]]);
        // Column e_0 − 0.5 e_1 + 0.25 e_2: vᵀPv with v = (1, −0.5, 0.25), by hand.
        let col = Column {
            coord: 0,
            entries: vec![(0, D::of(1.0)), (1, D::of(-0.5)), (2, D::of(0.25))],
        };
        let v = [1.0, -0.5, 0.25];
        let want: f64 = (0..3)
            .flat_map(|a| (0..3).map(move |b| (a, b)))
            .map(|(a, b)| v[a] * p[a][b] * v[b])
            .sum();
        let got = Pi { cols: vec![col] }.form(&p);
        assert!(
            got[0][0].eq(&D::of(want)),
            "{} vs {want}",
            got[0][0].approx()
        );
    }
}
