//! The report of a certificate whose Init varies the car's heading (DESIGN.md §2 "Init over
//! a heading", §2.2 "Heading slabs"): figure 2 is one panel per heading slab, the page names
//! the slabs; more slabs than panels; malformed cells and `ρ` never panic the report.

use std::collections::BTreeSet;
use std::path::Path;

use crate::common::{shipped, Fixture};
use playsafe_certify::format::CertCell;
use playsafe_report::write_report;

/// How plotters writes an outline 2 px wide (an ellipse, `D`, or a legend line).
const WIDE_LINE: &str = "<polyline fill=\"none\" opacity=\"1\" stroke=\"#";

/// Writes the report of `f` (also to `$PLAYSAFE_REPORT_DIR/<name>` when set); returns the
/// page and figure 2.
fn render(name: &str, f: &Fixture) -> (String, String) {
    if let Some(dir) = std::env::var_os("PLAYSAFE_REPORT_DIR") {
        write_report(&f.input(), &Path::new(&dir).join(name)).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    let map = std::fs::read_to_string(dir.path().join("coverage.svg")).unwrap();
    (html, map)
}

/// The panel titles of figure 2, in drawing order.
fn panel_titles(svg: &str) -> Vec<&str> {
    svg.lines()
        .filter(|l| l.starts_with("θ ∈ [") && l.ends_with(" rad"))
        .collect()
}

/// The outlines 2 px wide in a trajectory's colour (not the text colour of `D`, not the
/// legend's neutral grey): the ellipses' visible runs.
fn ellipse_runs(svg: &str) -> usize {
    svg.match_indices(WIDE_LINE)
        .filter(|(at, _)| {
            let rest = &svg[at + WIDE_LINE.len()..];
            let colour = rest.get(..6).unwrap_or("");
            rest[6..].starts_with("\" stroke-width=\"2\"")
                && !["282C34", "5A606E"].contains(&colour)
        })
        .count()
}

/// The distinct heading intervals of the cells.
fn slab_count(cells: &[CertCell]) -> usize {
    let slabs: BTreeSet<(u64, u64)> = cells
        .iter()
        .map(|c| (c.lower[2].to_bits(), c.upper[2].to_bits()))
        .collect();
    slabs.len()
}

#[test]
fn car_heading_has_one_panel_per_slab() {
    let f = shipped("car-heading");
    assert!(f.verdict.starts_with("valid (scenario "), "{}", f.verdict);
    let cells = &f.certificate.coverage.cells;
    assert_eq!(slab_count(cells), 4);
    let (html, map) = render("car-heading", &f);
    assert_eq!(
        panel_titles(&map),
        [
            "θ ∈ [−0.3, −0.15] rad",
            "θ ∈ [−0.15, 0] rad",
            "θ ∈ [0, 0.15] rad",
            "θ ∈ [0.15, 0.3] rad"
        ]
    );
    assert!(map.contains("one panel per heading slab"), "figure title");
    assert!(map.contains("ellipse at r₀ − ρ"), "legend");
    assert!(!map.contains("more slabs not shown"));
    assert!(!map.contains("malformed"));
    // Per panel the offsets and the shrunk ellipses of the trajectories serving its slab.
    let served: usize = {
        let mut by_slab: BTreeSet<(u64, usize)> = BTreeSet::new();
        for c in cells {
            by_slab.insert((c.lower[2].to_bits(), c.trajectory.unwrap()));
        }
        by_slab.len()
    };
    assert!(
        served > f.certificate.trajectories.len(),
        "some serve several slabs"
    );
    assert_eq!(map.matches("\" r=\"4\"").count(), served, "offset dots");
    assert!(ellipse_runs(&map) >= served, "{}", ellipse_runs(&map));
    // The page names the slabs and the panels.
    assert!(
        html.contains("the cover proof has 4 heading slabs"),
        "caption"
    );
    assert!(html.contains("the figure shows one panel per slab, in heading order"));
    assert!(html.contains("ellipse shrunk by the slab's ρ"));
    assert!(
        html.contains(&format!("<td>{} in 4 heading slabs</td>", cells.len())),
        "cells row"
    );
    assert!(html.contains("the cover is proved on 4 heading slabs (DESIGN.md §2.2)"));
    // Every offset with its heading: (X_i, Y_i, θ_i).
    assert!(html.contains("<th>offset d<sub>i</sub></th>"));
    assert!(html.contains("<td style=\"white-space:nowrap\">(0, 0, −0.3)</td>"));
    assert!(html.contains("<td style=\"white-space:nowrap\">(−0.3, 0.3, 0.3)</td>"));
    assert!(html.contains("complete cover"));
}

#[test]
fn two_d_reports_have_no_slabs() {
    let f = shipped("rigid-object");
    let (html, map) = render("rigid-object-2d", &f);
    assert!(panel_titles(&map).is_empty());
    assert!(map.contains("Init coverage: the cover proof&apos;s cells\n"));
    assert!(map.contains("covered ellipse"));
    for s in ["heading", "offset d<sub>i</sub>", "malformed"] {
        assert!(!html.contains(s), "{s}");
    }
}

#[test]
fn more_slabs_than_panels_are_capped() {
    // The first slab's XY cells over 19 heading intervals of 0.6/19 rad (titles of four
    // digits), in the reverse order.
    let mut f = shipped("car-heading");
    let cells = &f.certificate.coverage.cells;
    let first: Vec<CertCell> = cells
        .iter()
        .filter(|c| c.lower[2] == cells[0].lower[2])
        .cloned()
        .collect();
    let step = 0.6 / 19.0;
    f.certificate.coverage.cells = (0..19)
        .flat_map(|k| {
            let (a, b) = (-0.3 + step * k as f64, -0.3 + step * (k + 1) as f64);
            first.iter().cloned().map(move |mut c| {
                (c.lower[2], c.upper[2]) = (a, b);
                c
            })
        })
        .rev()
        .collect();
    let (html, map) = render("capped", &f);
    let titles = panel_titles(&map);
    assert_eq!(titles.len(), 16, "{titles:?}");
    assert_eq!(titles[0], "θ ∈ [−0.3, −0.2684] rad", "heading order");
    assert_eq!(titles[15], "θ ∈ [0.1737, 0.2053] rad");
    assert!(map.contains("… 3 more slabs not shown"));
    assert!(!map.contains("malformed"), "hidden slabs are not malformed");
    assert!(html.contains("the cover proof has 19 heading slabs"));
    assert!(html.contains("(the first 16 in heading order; 3 more are not shown)"));
}

/// A cell with `lower`, `upper` covered by trajectory 0 with `rho`.
fn cell(lower: Vec<f64>, upper: Vec<f64>, rho: Option<f64>) -> CertCell {
    CertCell {
        lower,
        upper,
        verdict: "covered".into(),
        trajectory: Some(0),
        rho,
    }
}

#[test]
fn malformed_cells_and_rho_do_not_panic() {
    let bad = || {
        vec![
            cell(vec![], vec![], None),
            cell(vec![0.1], vec![0.2], Some(0.1)),
            cell(vec![0.0, 0.0, 0.0], vec![0.1, 0.1], Some(0.1)),
            cell(vec![0.0, f64::NAN, 0.0], vec![0.1, 0.1, 0.1], Some(0.1)),
            cell(
                vec![0.0, 0.0, 0.0],
                vec![0.1, 0.1, f64::INFINITY],
                Some(0.1),
            ),
            cell(vec![f64::NEG_INFINITY, 0.0], vec![0.1, 0.1], None),
        ]
    };
    // A heading certificate with six malformed cells and every ρ out of range or missing:
    // the slabs are drawn, no ellipse is.
    let mut f = shipped("car-heading");
    let r0 = f.certificate.trajectories[0].r0;
    for (i, c) in f.certificate.coverage.cells.iter_mut().enumerate() {
        c.rho = [
            Some(r0 * 2.0),
            Some(-0.1),
            Some(f64::NAN),
            None,
            Some(1e300),
        ][i % 5];
        if i == 7 {
            c.trajectory = Some(999);
        }
    }
    f.certificate.coverage.cells.extend(bad());
    f.certificate.trajectories[1].init_offset = vec![0.1];
    f.certificate.trajectories[2].r0 = f64::NAN;
    let (html, map) = render("malformed-heading", &f);
    assert_eq!(panel_titles(&map).len(), 4);
    assert!(map.contains("6 malformed cells, not drawn"));
    assert!(html.contains("6 malformed cells are not drawn."));
    assert_eq!(ellipse_runs(&map), 0, "no ellipse with a bad ρ");

    // A 2-D certificate with the same cells: the good ones drawn, the figure as before.
    let mut f = shipped("rigid-object");
    f.certificate.coverage.cells.extend(bad());
    let (html, map) = render("malformed-2d", &f);
    assert!(panel_titles(&map).is_empty());
    assert!(map.contains("6 malformed cells, not drawn"));
    assert!(html.contains("6 malformed cells are not drawn."));

    // Only malformed cells, huge numbers, no trajectories.
    for template in ["car-heading", "rigid-object"] {
        let mut f = shipped(template);
        f.certificate.coverage.cells = bad();
        f.certificate.coverage.cells.push(cell(
            vec![-1e308, -1e308, -1e308],
            vec![1e308, 1e308, 1e308],
            Some(0.0),
        ));
        f.certificate.coverage.cells.push(cell(
            vec![-1e308, -1e308],
            vec![1e308, 1e308],
            Some(0.0),
        ));
        render("malformed-only", &f);
        f.certificate.trajectories.clear();
        f.certificate.coverage.cells.clear();
        render("empty", &f);
    }
}
