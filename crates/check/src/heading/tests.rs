//! The heading module's parts on hand-made data: the domain, the slab tiling, the `ρ` tests.
use super::*;
use proptest::prelude::*;

fn cell(lo: [f64; 3], hi: [f64; 3], rho: Option<f64>) -> Cell {
    Cell {
        lower: lo.to_vec(),
        upper: hi.to_vec(),
        verdict: "covered".into(),
        trajectory: Some(0),
        rho,
    }
}

fn boxed(lo: &[f64], hi: &[f64]) -> Domain {
    Domain::Box {
        lower: lo.to_vec(),
        upper: hi.to_vec(),
    }
}

#[test]
fn the_domain_is_a_3d_box_with_a_narrow_heading_range() {
    check_domain(&boxed(&[-0.1, -0.1, -0.5], &[0.1, 0.1, 0.5])).unwrap();
    check_domain(&boxed(&[-0.1, -0.1, 3.0], &[0.1, 0.1, 4.0])).unwrap();
    let disk = Domain::Disk {
        center: vec![0.0, 0.0],
        radius: 1.0,
    };
    for (d, words) in [
        (disk, "must be a 3-dimensional box, not a disk"),
        (
            boxed(&[-0.1, -0.1], &[0.1, 0.1]),
            "2 lower and 2 upper entries, need 3",
        ),
        (
            boxed(&[-0.1, -0.1, 0.0], &[0.1, 0.1, 0.0]),
            "lower[2] = 0 must be below upper[2] = 0",
        ),
        (
            boxed(&[0.1, -0.1, 0.0], &[-0.1, 0.1, 0.1]),
            "lower[0] = 0.1 must be below",
        ),
        (
            boxed(&[-0.1, -0.1, -1.6], &[0.1, 0.1, 1.6]),
            "is π or wider",
        ),
        (boxed(&[-0.1, -0.1, 0.0], &[0.1, 0.1, PI]), "is π or wider"),
        (
            boxed(&[-0.1, -0.1, 3.5], &[0.1, 0.1, 4.5]),
            "leaves |θ| ≤ 4",
        ),
        (
            boxed(&[-0.1, -0.1, -4.5], &[0.1, 0.1, -4.0]),
            "leaves |θ| ≤ 4",
        ),
    ] {
        let e = check_domain(&d).unwrap_err();
        assert!(e.contains(words), "{e}");
    }
    // Just below π wide is accepted.
    check_domain(&boxed(&[-0.1, -0.1, 0.0], &[0.1, 0.1, PI.next_down()])).unwrap();
}

#[test]
fn the_slabs_tile_the_heading_range_exactly() {
    let th = [-0.2, 0.2];
    let ok = [(-0.2, 0.0, 0), (0.0, 0.1, 1), (0.1, 0.2, 2)];
    tile_headings(&ok, th).unwrap();
    tile_headings(&[(-0.2, 0.2, 0)], th).unwrap();
    for (ivs, words) in [
        (
            vec![(-0.2, 0.0, 0), (0.05, 0.2, 1)],
            "a gap between the heading slabs [-0.2, 0] (cell 0) and [0.05, 0.2] (cell 1)",
        ),
        (
            vec![(-0.2, 0.0, 0), (-0.1, 0.2, 1)],
            "[-0.2, 0] (cell 0) and [-0.1, 0.2] (cell 1) overlap",
        ),
        // Two intervals from the same start: the second overlaps the first.
        (vec![(-0.2, 0.0, 0), (-0.2, 0.2, 1)], "overlap"),
        (
            vec![(-0.1, 0.2, 3)],
            "start at -0.1 (cell 3), above the start of the θ range [-0.2, 0.2] of D",
        ),
        (
            vec![(-0.2, 0.1, 0)],
            "end at 0.1, below the end of the θ range",
        ),
        (
            vec![(-0.3, 0.2, 4)],
            "cell 4's heading interval [-0.3, 0.2] reaches outside the θ range [-0.2, 0.2] of D",
        ),
        (
            vec![(-0.2, 0.0, 0), (0.0, 0.25, 5)],
            "[0, 0.25] reaches outside the θ range",
        ),
        (
            vec![(-0.2, -0.2, 6), (-0.2, 0.2, 7)],
            "cell 6 has an empty heading interval [-0.2, -0.2]",
        ),
        (vec![], "end at -0.2, below the end"),
    ] {
        let e = tile_headings(&ivs, th).unwrap_err();
        assert!(e.contains(words), "{e}");
    }
}

#[test]
fn cells_are_grouped_into_slabs_by_their_exact_heading_interval() {
    let c = |lo: f64, hi: f64| cell([0.0, 0.0, lo], [1.0, 1.0, hi], None);
    // −0 and +0 are one slab end.
    let cells = [c(-0.1, -0.0), c(0.0, 0.1), c(-0.1, 0.0), c(-0.0, 0.1)];
    let s = slabs(&cells, [-0.1, 0.1], 1.0).unwrap();
    assert_eq!(s.len(), 2);
    assert_eq!(
        (s[0].cells.clone(), s[1].cells.clone()),
        (vec![0, 2], vec![1, 3])
    );
    // The enclosures of v (cos θ, sin θ) over each slab.
    for (k, (lo, hi)) in [(-0.1f64, 0.0f64), (0.0, 0.1)].into_iter().enumerate() {
        for j in 0..=10 {
            let th = lo + (hi - lo) * f64::from(j) / 10.0;
            assert!(s[k].vc.lo <= th.cos() && th.cos() <= s[k].vc.hi, "{th}");
            assert!(s[k].vs.lo <= th.sin() && th.sin() <= s[k].vs.hi, "{th}");
        }
        assert!(s[k].vs.hi - s[k].vs.lo < 0.1 + 1e-12 && s[k].vc.hi - s[k].vc.lo < 0.006);
    }
    // Too many slabs.
    let k = MAX_SLABS + 1;
    let w = 1.0 / k as f64;
    let many: Vec<Cell> = (0..k)
        .map(|i| c(i as f64 * w, (i + 1) as f64 * w))
        .collect();
    let e = slabs(&many, [0.0, 1.0], 1.0).err().unwrap();
    assert!(
        e.contains("more than 1024 distinct heading intervals"),
        "{e}"
    );
}

/// A trajectory's data for the ρ tests: `P` with the XY block `pxy` and velocity block `pvv`
/// (no coupling), started at `q0`.
fn p_of(pxy: [f64; 3], pvv: [f64; 3]) -> Vec<Vec<f64>> {
    vec![
        vec![pxy[0], pxy[1], 0.0, 0.0],
        vec![pxy[1], pxy[2], 0.0, 0.0],
        vec![0.0, 0.0, pvv[0], pvv[1]],
        vec![0.0, 0.0, pvv[1], pvv[2]],
    ]
}

/// The largest `w(θ)ᵀ P_vv w(θ)` over `θ` in `[lo, hi]` sampled (f64), `w = v(cos, sin) − q0v`.
fn curve_max(lo: f64, hi: f64, v: f64, q0v: [f64; 2], pvv: [f64; 3]) -> f64 {
    (0..=400)
        .map(|k| {
            let th = lo + (hi - lo) * f64::from(k) / 400.0;
            let w = [v * th.cos() - q0v[0], v * th.sin() - q0v[1]];
            pvv[0] * w[0] * w[0] + 2.0 * pvv[1] * w[0] * w[1] + pvv[2] * w[1] * w[1]
        })
        .fold(0.0, f64::max)
}

fn slab_of(lo: f64, hi: f64, v: f64) -> Slab {
    let (s, c) = sin_cos(I::new(lo, hi)).unwrap();
    Slab {
        lo,
        hi,
        vc: I::pt(v) * c,
        vs: I::pt(v) * s,
        cells: vec![0],
    }
}

#[test]
fn rho_is_verified_at_the_vertices_of_w_and_the_shrunk_ellipse_at_the_xy_vertices() {
    let (pxy, pvv) = ([2.0, 0.25, 1.5], [5.0, 0.5, 4.0]);
    let p = p_of(pxy, pvv);
    let q0 = [0.1, -0.2, 1.0, 0.0];
    let s = slab_of(-0.05, 0.05, 1.0);
    let peak = w_peak(s.vc, s.vs, &p, &q0).unwrap();
    // The vertex (cos 0.05 − 1, ± sin 0.05) is on the curve: the peak is tight there.
    let m = curve_max(-0.05, 0.05, 1.0, [1.0, 0.0], pvv);
    let pk = peak.0.approx();
    assert!(m <= pk && pk <= m * (1.0 + 1e-3), "{m} {pk}");
    let rho = pk.sqrt() * (1.0 + 1e-9);
    let r0 = 1.0;
    // The XY cell that fits the shrunk ellipse of r0 − ρ (λmax(P_xy) < 2.6).
    let half = (r0 - rho) / 2.6f64.sqrt() / 2.0f64.sqrt() * 0.999;
    let xy = |h: f64| {
        cell(
            [q0[0] - h, q0[1] - h, -0.05],
            [q0[0] + h, q0[1] + h, 0.05],
            Some(rho),
        )
    };
    let run = |c: &Cell| check_cell(3, c, &s, 7, r0, &p, &q0, &peak);
    run(&xy(half)).unwrap();
    let e = run(&xy(half * 1.2)).unwrap_err();
    assert!(
        e.contains("of cell 3 (heading slab [-0.05, 0.05]) outside the shrunk ellipse of trajectory 7: pᵀ P_xy p = "),
        "{e}"
    );
    for (rho, words) in [
        (
            Some(m.sqrt() * (1.0 - 1e-6)),
            "too small for trajectory 7: w = v (cos θ, sin θ) − q*_0[2..4] reaches wᵀ P_vv w = ",
        ),
        (None, "covered cell 3 states no rho"),
        (
            Some(r0),
            "rho = 1 must satisfy 0 ≤ rho < r0 = 1 of trajectory 7",
        ),
        (Some(-0.01), "must satisfy 0 ≤ rho < r0"),
        (Some(f64::NAN), "must satisfy 0 ≤ rho < r0"),
    ] {
        let mut c = xy(half / 2.0);
        c.rho = rho;
        let e = run(&c).unwrap_err();
        assert!(e.contains(words), "{e}");
    }
    // Non-finite enclosures are refused, not trusted.
    let e = w_peak(I::nan(), s.vs, &p, &q0).unwrap_err();
    assert!(e.contains("no finite enclosure"), "{e}");
}

proptest! {
    /// Random slabs, velocity blocks and starts: `ρ` a hair below the true maximum of
    /// `‖(0, w(θ))‖_P` over the slab is rejected; `ρ` at the verified peak is accepted.
    #[test]
    fn rho_below_the_true_maximum_is_rejected(
        lo in -3.5..3.0f64,
        width in 0.01..0.5f64,
        v in 0.5..2.5f64,
        th0 in -0.3..0.3f64,
        a in 0.5..10.0f64,
        c in 0.5..10.0f64,
        corr in -0.9..0.9f64,
        scale in 0.0..(1.0 - 1e-6),
    ) {
        let hi = lo + width;
        let b = corr * (a * c).sqrt();
        let pvv = [a, b, c];
        let p = p_of([1.0, 0.0, 1.0], pvv);
        // q*_0 near v (cos, sin) of a heading near the slab.
        let t0 = lo + th0;
        let q0 = [0.0, 0.0, v * t0.cos(), v * t0.sin()];
        let s = slab_of(lo, hi, v);
        let peak = w_peak(s.vc, s.vs, &p, &q0).unwrap();
        let m = curve_max(lo, hi, v, [q0[2], q0[3]], pvv);
        prop_assert!(m * (1.0 - 1e-12) <= peak.0.approx(), "{} > {}", m, peak.0.approx());
        let r0 = 1e3;
        let tiny = |rho: f64| cell([-1e-9, -1e-9, lo], [1e-9, 1e-9, hi], Some(rho));
        let run = |rho: f64| check_cell(0, &tiny(rho), &s, 0, r0, &p, &q0, &peak);
        let below = m.sqrt() * (1.0 - 1e-6) * scale;
        prop_assert!(run(below).is_err());
        prop_assert!(run(peak.0.approx().sqrt() * (1.0 + 1e-9)).is_ok());
    }
}
