//! The report of a certificate whose Init is a 4-D box over positions and velocities (DESIGN.md
//! §2 "Init in p dimensions"): figure 2 cuts the cells and the ellipsoids by the plane of the
//! first two coordinates through the box's centre, and the caption says so; no heading panels.

use crate::common::shipped;
use playsafe_report::write_report;

#[test]
fn a_four_dimensional_init_is_drawn_as_the_plane_through_its_centre() {
    let f = shipped("point-mass-velocity");
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    let map = std::fs::read_to_string(dir.path().join("coverage.svg")).unwrap();
    assert!(
        map.contains("Init coverage: the cells the plane Xdot = 0, Ydot = 0.75 cuts (4-D Init)"),
        "figure 2's title"
    );
    assert!(!map.contains("θ ∈ ["), "no heading panels");
    assert!(html.contains("Init coverage of a 4-D Init"), "the caption");
    // The plane meets part of the 4-D cells, and they are drawn as rectangles.
    let cells = &f.certificate.coverage.cells;
    let met: Vec<_> = cells
        .iter()
        .filter(|c| {
            c.lower[2] <= 0.0 && 0.0 < c.upper[2] && c.lower[3] <= 0.75 && 0.75 < c.upper[3]
        })
        .collect();
    assert!(!met.is_empty() && met.len() < cells.len(), "{}", met.len());
    let area: f64 = met
        .iter()
        .map(|c| (c.upper[0] - c.lower[0]) * (c.upper[1] - c.lower[1]))
        .sum();
    assert!(
        (area - 0.16).abs() < 1e-12,
        "the plane's cells tile the XY box: {area}"
    );
}
