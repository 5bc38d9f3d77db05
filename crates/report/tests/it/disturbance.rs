//! Figure 5 and the section "Sampled-data certificate" (DESIGN.md §4.2): with a disturbance
//! search the page has the section, the certified `D` and the figure, with one point per run
//! in each chart and the certified-`D` marker; without one neither is there and a stale
//! `disturbance.svg` is removed.

use std::path::Path;

use crate::common::shipped;
use playsafe_report::{write_report, DisturbanceCurve, DISTURBANCE_FILE, FIGURE_FILES};

/// With `PLAYSAFE_REPORT_DIR` set, also writes the report to `$PLAYSAFE_REPORT_DIR/<name>`
/// to look at.
fn keep(name: &str, f: &crate::common::Fixture) {
    if let Some(dir) = std::env::var_os("PLAYSAFE_REPORT_DIR") {
        write_report(&f.input(), &Path::new(&dir).join(name)).unwrap();
    }
}

/// A made-up `--max-disturbance` search in its run order: D = 0, doubling from 0.05 until
/// coverage breaks at 0.4, then bisection to 0.2766.
fn search() -> Vec<(f64, f64, f64)> {
    vec![
        (0.0, 1.0, 0.061),
        (0.05, 1.0, 0.055),
        (0.1, 1.0, 0.049),
        (0.2, 1.0, 0.037),
        (0.4, 0.62, 0.014),
        (0.3, 0.97, 0.026),
        (0.25, 1.0, 0.031),
        (0.275, 1.0, 0.0285),
        (0.2875, 0.99, 0.0272),
        (0.28125, 0.998, 0.0279),
        (0.278125, 0.9995, 0.0282),
        (0.2765625, 1.0, 0.0284),
    ]
}

/// The `<g class="{class}">` groups of `svg`, each group's text.
fn groups<'a>(svg: &'a str, class: &str) -> Vec<&'a str> {
    let open = format!("<g class=\"{class}\">");
    svg.match_indices(&open)
        .map(|(at, _)| {
            let rest = &svg[at + open.len()..];
            &rest[..rest.find("</g>").unwrap()]
        })
        .collect()
}

/// The `cx` of every `<circle` in `s`.
fn circle_xs(s: &str) -> Vec<f64> {
    s.match_indices("<circle")
        .map(|(at, _)| {
            let rest = &s[at..];
            let cx = &rest[rest.find("cx=\"").unwrap() + 4..];
            cx[..cx.find('"').unwrap()].parse().unwrap()
        })
        .collect()
}

#[test]
fn the_disturbance_search_is_drawn_with_the_certified_marker() {
    let mut f = shipped("point-mass");
    let runs = search();
    f.disturbance = Some(DisturbanceCurve::from_runs(Some(0.2765625), &runs));
    keep("disturbance", &f);
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    let svg = std::fs::read_to_string(dir.path().join(DISTURBANCE_FILE)).unwrap();
    assert!(svg.trim_start().starts_with("<svg"));
    assert!(html.contains(svg.trim()), "figure 5 is inline in the page");
    assert_eq!(html.matches("<svg").count(), 4, "figures 1–3 and 5");
    assert!(svg.contains("Covered radius vs disturbance bound D"));
    assert!(
        svg.contains("disturbance bound D (m/s²)"),
        "D in the input's unit"
    );
    assert!(
        !svg.contains("PLAYSAFEGROUP"),
        "every marker became a group"
    );

    // One point per run in each chart, sorted by D (x grows).
    for class in ["radius-points", "fraction-points"] {
        let g = groups(&svg, class);
        assert_eq!(g.len(), 1, "{class}");
        let xs = circle_xs(g[0]);
        assert_eq!(xs.len(), runs.len(), "{class}: one point per run");
        assert!(
            xs.windows(2).all(|w| w[0] <= w[1]),
            "{class}: sorted by D: {xs:?}"
        );
        // Runs that cover Init fully are filled dots, the others rings.
        let rings = g[0].matches("fill=\"none\"").count();
        let partial = runs.iter().filter(|r| r.1 < 1.0).count();
        assert_eq!(rings, partial, "{class}: rings");
    }
    // The certified-D marker: a dashed line in both charts, labelled in the upper one, and
    // the same x as the radius point at that D.
    let markers = groups(&svg, "certified-d");
    assert_eq!(markers.len(), 2, "a marker in each chart");
    assert!(
        markers[0].contains("certified D = 0.2766 m/s²"),
        "{}",
        markers[0]
    );
    let line_x = |m: &str| -> f64 {
        let pts = &m[m.find("points=\"").unwrap() + 8..];
        pts[..pts.find(',').unwrap()].parse().unwrap()
    };
    let xs = circle_xs(groups(&svg, "radius-points")[0]);
    let sorted = DisturbanceCurve::from_runs(None, &runs).points;
    let k = sorted
        .iter()
        .position(|p| p.disturbance == 0.2765625)
        .unwrap();
    for m in &markers {
        assert!(
            (line_x(m) - xs[k]).abs() <= 1.0,
            "marker at {} vs point at {}",
            line_x(m),
            xs[k]
        );
    }

    // The section: heading, certified D with its unit, what it covers.
    assert!(html.contains("<h2>Sampled-data certificate (DESIGN.md §4.2)</h2>"));
    assert!(html.contains("D&nbsp;=&nbsp;0.2766&nbsp;m/s²"));
    assert!(html.contains("<tr><th>runs of the search</th><td>12</td></tr>"));
    assert!(html.contains("the state sampled every h&nbsp;=&nbsp;0.02&nbsp;s"));
    assert!(html.contains("the plant input held until the next sample"));
    assert!(html.contains("‖d(t)‖&nbsp;≤&nbsp;D"));
    assert!(html.contains("Figure 5."));
    // The section comes after the tables, the figure inside it, not in the figure grid.
    let section = html.find("id=\"sampled-data\"").unwrap();
    assert!(html.find("<h2>Closed-loop validation</h2>").unwrap() < section);
    assert!(html.find("<figure id=\"disturbance\">").unwrap() > section);
}

#[test]
fn without_a_disturbance_search_there_is_no_section() {
    let f = shipped("point-mass");
    let dir = tempfile::tempdir().unwrap();
    // A stale figure 5 from an earlier report is removed.
    std::fs::write(dir.path().join(DISTURBANCE_FILE), "<svg/>").unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    assert!(!dir.path().join(DISTURBANCE_FILE).exists());
    assert_eq!(html.matches("<svg").count(), 3);
    for absent in [
        "Sampled-data certificate",
        "sampled-data",
        "disturbance",
        "Figure 5",
        ".sampled",
    ] {
        assert!(!html.contains(absent), "{absent}");
    }
    for file in &FIGURE_FILES[..3] {
        assert!(dir.path().join(file).exists(), "{file}");
    }
}

#[test]
fn odd_disturbance_curves_still_draw() {
    let mut f = shipped("rigid-object");
    for (certified, runs) in [
        (None, vec![(0.0, 0.4, 0.01)]),
        (Some(0.0), vec![(0.0, 1.0, 0.02), (0.05, 0.9, f64::NAN)]),
        (Some(0.1), vec![]),
        (None, vec![(f64::NAN, 1.0, 1.0), (f64::INFINITY, 0.0, 0.0)]),
    ] {
        f.disturbance = Some(DisturbanceCurve::from_runs(certified, &runs));
        let dir = tempfile::tempdir().unwrap();
        let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
        assert!(html.contains("Sampled-data certificate (DESIGN.md §4.2)"));
        let svg = std::fs::read_to_string(dir.path().join(DISTURBANCE_FILE)).unwrap();
        assert_eq!(
            groups(&svg, "certified-d").len(),
            2 * certified.is_some() as usize
        );
        if certified.is_none() {
            assert!(html.contains("<div class=\"big\">none</div>"));
        } else {
            assert!(
                html.contains("&nbsp;N</div>"),
                "D in newtons on the rigid object"
            );
        }
    }
}
