//! Figure 2 for an Init in `p ≥ 3` dimensions (DESIGN.md §2 "Init in p dimensions"): the plane
//! of the first two offset coordinates through the centre `z` of Init's box in the others. The
//! proof's cells that this plane cuts (half-open in the other coordinates, so each point lies
//! in one) tile the plane's box; each trajectory's ellipsoid cuts it in an ellipse (or not at
//! all).

use playsafe_certify::format::{CertCell, CertEllipse};
use playsafe_certify::heading::HeadingInit;
use playsafe_plants::{InitDomain, Scenario};

/// The slice of a `p ≥ 3` box Init: `z`, the centre of the box in coordinates `2..p`; `None`
/// for a 2-D Init and an Init over a heading (its own figure).
pub fn slice_point(scenario: &Scenario) -> Option<Vec<f64>> {
    let init = &scenario.init;
    if init.dim() < 3 || HeadingInit::of(scenario).ok().flatten().is_some() {
        return None;
    }
    let InitDomain::Box { lower, upper } = &init.domain else {
        return None;
    };
    Some(
        (2..init.dim())
            .map(|i| lower[i] + 0.5 * (upper[i] - lower[i]))
            .collect(),
    )
}

/// The cells the plane at `z` cuts, as 2-D cells: `lower[i] ≤ z_i < upper[i]` for `i ≥ 2`
/// (`≤ upper[i]` where `upper[i]` is the box's own end, `top`).
pub fn slice_cells(cells: &[CertCell], z: &[f64], top: &[f64]) -> Vec<CertCell> {
    cells
        .iter()
        .filter(|c| c.lower.len() == z.len() + 2 && c.upper.len() == z.len() + 2)
        .filter(|c| {
            z.iter().enumerate().all(|(k, &zk)| {
                let i = k + 2;
                c.lower[i] <= zk && (zk < c.upper[i] || (zk == c.upper[i] && zk == top[k]))
            })
        })
        .map(|c| CertCell {
            lower: c.lower[..2].to_vec(),
            upper: c.upper[..2].to_vec(),
            ..c.clone()
        })
        .collect()
}

/// The ellipse in which the plane at `z` cuts the ellipsoid `{d : (d − c)ᵀ M (d − c) ≤ 1}`:
/// with `M = [A, B; Bᵀ, C]` and `b = z − c[2..]`, the points `a` of the plane satisfy
/// `(a − a₀)ᵀ A (a − a₀) ≤ s`, `a₀ = c[..2] − A⁻¹ B b`, `s = 1 − bᵀ (C − Bᵀ A⁻¹ B) b`; `None`
/// when `s ≤ 0` (the plane misses it) or the numbers are not a `p × p` positive definite
/// matrix.
pub fn slice_ellipse(e: &CertEllipse, z: &[f64]) -> Option<CertEllipse> {
    let p = z.len() + 2;
    let (c, m) = (&e.center, &e.m);
    if c.len() != p || m.len() != p || m.iter().any(|r| r.len() != p) {
        return None;
    }
    let (a00, a01, a11) = (m[0][0], 0.5 * (m[0][1] + m[1][0]), m[1][1]);
    let det = a00 * a11 - a01 * a01;
    if !(a00 > 0.0 && det > 0.0) {
        return None;
    }
    let inv = [[a11 / det, -a01 / det], [-a01 / det, a00 / det]];
    let b: Vec<f64> = (0..z.len()).map(|k| z[k] - c[k + 2]).collect();
    // B b (2-vector), then A⁻¹ B b.
    let bb: Vec<f64> = (0..2)
        .map(|i| (0..b.len()).map(|k| m[i][k + 2] * b[k]).sum())
        .collect();
    let shift = [
        inv[0][0] * bb[0] + inv[0][1] * bb[1],
        inv[1][0] * bb[0] + inv[1][1] * bb[1],
    ];
    let cbb: f64 = (0..b.len())
        .map(|k| {
            (0..b.len())
                .map(|l| b[k] * m[k + 2][l + 2] * b[l])
                .sum::<f64>()
        })
        .sum();
    let s = 1.0 - (cbb - (bb[0] * shift[0] + bb[1] * shift[1]));
    let out = CertEllipse {
        center: vec![c[0] - shift[0], c[1] - shift[1]],
        m: vec![vec![a00 / s, a01 / s], vec![a01 / s, a11 / s]],
    };
    let finite = out
        .center
        .iter()
        .chain(out.m.iter().flatten())
        .all(|v| v.is_finite());
    (s > 0.0 && finite).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_cut_through_its_centre_is_the_disk_and_off_centre_a_smaller_one() {
        let e = CertEllipse {
            center: vec![1.0, 2.0, 0.0, 0.0],
            m: (0..4)
                .map(|i| (0..4).map(|j| if i == j { 4.0 } else { 0.0 }).collect())
                .collect(),
        };
        let s = slice_ellipse(&e, &[0.0, 0.0]).unwrap();
        assert_eq!(s.center, vec![1.0, 2.0]);
        assert_eq!(s.m[0][0], 4.0);
        // At distance 0.3 of a ball of radius 0.5 the cut has radius 0.4: M = I / 0.16.
        let s = slice_ellipse(&e, &[0.3, 0.0]).unwrap();
        assert!((s.m[0][0] - 1.0 / 0.16).abs() < 1e-9, "{:?}", s.m);
        assert!(slice_ellipse(&e, &[0.5, 0.1]).is_none());
    }

    #[test]
    fn a_tilted_ellipsoid_is_cut_where_its_points_are() {
        // M couples d0 and d2: the cut's centre moves against the offset in d2.
        let e = CertEllipse {
            center: vec![0.0, 0.0, 0.0],
            m: vec![
                vec![2.0, 0.0, 1.0],
                vec![0.0, 1.0, 0.0],
                vec![1.0, 0.0, 2.0],
            ],
        };
        let z = [0.4];
        let s = slice_ellipse(&e, &z).unwrap();
        // Every boundary point of the cut is on the ellipsoid's boundary.
        for k in 0..16 {
            let t = std::f64::consts::TAU * k as f64 / 16.0;
            let (a, b, d) = (s.m[0][0], s.m[0][1], s.m[1][1]);
            // A point on the cut's boundary along direction (cos t, sin t).
            let (u, v) = (t.cos(), t.sin());
            let r = 1.0 / (a * u * u + 2.0 * b * u * v + d * v * v).sqrt();
            let x = [s.center[0] + r * u, s.center[1] + r * v, z[0]];
            let val: f64 = (0..3)
                .map(|i| (0..3).map(|j| x[i] * e.m[i][j] * x[j]).sum::<f64>())
                .sum();
            assert!((val - 1.0).abs() < 1e-9, "{val}");
        }
    }

    #[test]
    fn the_plane_picks_one_cell_per_point() {
        let cell = |lo: [f64; 3], hi: [f64; 3]| CertCell {
            lower: lo.to_vec(),
            upper: hi.to_vec(),
            verdict: "covered".into(),
            trajectory: Some(0),
            rho: None,
        };
        let cells = [
            cell([0.0, 0.0, 0.0], [1.0, 1.0, 0.5]),
            cell([0.0, 0.0, 0.5], [1.0, 1.0, 1.0]),
        ];
        let s = slice_cells(&cells, &[0.5], &[1.0]);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].lower, vec![0.0, 0.0]);
        let s = slice_cells(&cells, &[1.0], &[1.0]);
        assert_eq!(s.len(), 1, "the box's own top is included");
    }
}
