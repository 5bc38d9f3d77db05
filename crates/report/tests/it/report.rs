//! The report of every shipped certificate, with a source comparison of its planner dataset
//! and a short closed-loop validation; escaping; uncovered and unproved cells; the reduced
//! report without sources or validation; errors naming the file.

use std::path::Path;
use std::time::Instant;

use crate::common::{full, shipped};
use playsafe_certify::format::CertCell;
use playsafe_report::{write_report, ReportError, FIGURE_FILES};

/// With `PLAYSAFE_REPORT_DIR` set, also writes the report to `$PLAYSAFE_REPORT_DIR/<name>`
/// to look at.
fn keep(name: &str, f: &crate::common::Fixture) {
    if let Some(dir) = std::env::var_os("PLAYSAFE_REPORT_DIR") {
        write_report(&f.input(), &Path::new(&dir).join(name)).unwrap();
    }
}

fn svg_count(html: &str) -> usize {
    html.matches("<svg").count()
}

/// Writes the full report of `name` and checks the page and the figure files.
fn check_full(name: &str) {
    let f = full(name);
    assert!(
        f.verdict.starts_with("valid (scenario "),
        "{name}: {}",
        f.verdict
    );
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let index = write_report(&f.input(), dir.path()).unwrap();
    let ms = started.elapsed().as_secs_f64() * 1e3;
    keep(name, &f);
    eprintln!("{name}: report written in {ms:.1} ms");
    assert_eq!(index, dir.path().join("index.html"));
    let html = std::fs::read_to_string(&index).unwrap();
    assert_eq!(svg_count(&html), 4, "{name}: four inline figures");
    for file in FIGURE_FILES {
        let svg = std::fs::read_to_string(dir.path().join(file)).unwrap();
        assert!(svg.len() > 3000, "{name}/{file}: {} bytes", svg.len());
        assert!(svg.trim_start().starts_with("<svg"), "{name}/{file}");
        assert!(
            svg.matches('<').count() > 40,
            "{name}/{file}: too few elements"
        );
        assert!(
            html.contains(svg.trim()),
            "{name}/{file} is inline in the page"
        );
    }
    // No marker text left over: every tube became a translucent group.
    assert!(!html.contains("PLAYSAFEGROUP"), "{name}");
    // Lighter, the more tubes there are (figures/scene.rs): 0.22 for one or two.
    let tubes = f.certificate.trajectories.len().max(2) as f64;
    let opacity = (0.22 * (2.0 / tubes).sqrt()).max(0.07);
    assert!(
        html.contains(&format!("<g opacity=\"{opacity:.2}\">")),
        "{name}: tube groups"
    );
    // Self-contained: no script, no external resource.
    for bad in ["<script", "<link", "src=\"http", "href=\"http", "@import"] {
        assert!(!html.contains(bad), "{name}: {bad}");
    }
    // Header, badge, tables.
    assert!(html.contains(&format!("<h1>{name}</h1>")), "{name}");
    assert!(html.contains("class=\"verdict ok\""), "{name}");
    let t = &f.certificate.trajectories[0];
    assert!(html.contains(&t.source.file), "{name}");
    assert!(
        html.contains(&format!("{}</td><td>{} s</td></tr>", t.goal_step, {
            let s = format!("{:.4}", t.goal_step as f64 * f.certificate.scenario.h);
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        }))
    );
    let s = &f.sources[0];
    assert!(html.contains(&s.label), "{name}: source label");
    let v = f.validation.as_ref().unwrap();
    assert_eq!(v.violations, 0, "{name}: {v:?}");
    assert!(html.contains(&format!("<tr><th>runs</th><td>{}</td></tr>", v.runs)));
    assert!(
        html.contains("<span class=\"pill ok\">0</span>"),
        "{name}: no violations"
    );
    assert!(html.contains("complete cover"), "{name}");
}

#[test]
fn report_rigid_object() {
    check_full("rigid-object");
}

#[test]
fn report_rigid_object_wide() {
    check_full("rigid-object-wide");
}

#[test]
fn report_car_sbend() {
    check_full("car-sbend");
}

#[test]
fn report_corridors() {
    check_full("corridors");
}

#[test]
fn report_rigid_object_maze() {
    check_full("rigid-object-maze");
}

#[test]
fn report_point_mass() {
    check_full("point-mass");
}

#[test]
fn report_quadrotor_2d() {
    check_full("quadrotor-2d");
}

#[test]
fn text_from_the_inputs_is_escaped() {
    let mut f = shipped("point-mass");
    f.scenario.name = "<script>alert('name')</script>".into();
    f.scenario.description = "a & b <img src=x onerror=alert(1)>".into();
    f.verdict = "invalid: <script>alert(\"verdict\")</script>".into();
    f.certificate.trajectories[0].source.name = "<b>bold</b>".into();
    let mut s = crate::common::full("point-mass").sources.remove(0);
    s.label = "<script>evil()</script> & co".into();
    f.sources = vec![s];
    keep("escaped", &f);
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    assert!(!html.contains("<script"), "unescaped script");
    assert!(!html.contains("<img"), "unescaped img");
    assert!(!html.contains("<b>bold"), "unescaped source name");
    assert!(html.contains("&lt;script&gt;alert(&#39;name&#39;)&lt;/script&gt;"));
    assert!(html.contains("invalid: &lt;script&gt;alert(&quot;verdict&quot;)&lt;/script&gt;"));
    assert!(html.contains("a &amp; b &lt;img"));
    assert!(html.contains("&lt;b&gt;bold&lt;/b&gt;"));
    // The source label also appears in figure 4's legend, escaped by the SVG backend.
    let curves = std::fs::read_to_string(dir.path().join("curves.svg")).unwrap();
    assert!(curves.contains("&lt;script&gt;evil()&lt;/script&gt; &amp; co"));
    // A verdict other than valid is a red badge.
    assert!(html.contains("class=\"verdict bad\""));
    assert!(html.contains("✗ not valid"));
}

/// Splits the certificate's one covered cell into four: covered, outside, unproved, covered.
fn quartered(cell: &CertCell) -> Vec<CertCell> {
    let mid = [
        0.5 * (cell.lower[0] + cell.upper[0]),
        0.5 * (cell.lower[1] + cell.upper[1]),
    ];
    let make = |lower: [f64; 2], upper: [f64; 2], verdict: &str| CertCell {
        lower: lower.to_vec(),
        upper: upper.to_vec(),
        verdict: verdict.into(),
        trajectory: (verdict == "covered").then_some(0),
        rho: None,
    };
    let (lo, hi) = (
        [cell.lower[0], cell.lower[1]],
        [cell.upper[0], cell.upper[1]],
    );
    vec![
        make(lo, mid, "covered"),
        make([mid[0], lo[1]], [hi[0], mid[1]], "outside"),
        make(mid, hi, "unproved"),
        make([lo[0], mid[1]], [mid[0], hi[1]], "covered"),
    ]
}

#[test]
fn unproved_and_outside_cells_are_drawn() {
    let mut f = shipped("rigid-object");
    let cells = quartered(&f.certificate.coverage.cells[0]);
    f.certificate.coverage.cells = cells;
    f.certificate.coverage.complete = false;
    f.certificate.coverage.covered_fraction = 0.5;
    keep("unproved", &f);
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    let map = std::fs::read_to_string(dir.path().join("coverage.svg")).unwrap();
    // Unproved: red fill (UNSAFE at 0.55) and hatching lines in red.
    assert!(
        map.contains("opacity=\"0.55\" fill=\"#D43D3D\""),
        "unproved fill"
    );
    let hatches = map
        .matches("<polyline fill=\"none\" opacity=\"1\" stroke=\"#D43D3D\"")
        .count();
    assert!(hatches >= 8, "{hatches} hatch lines");
    // Outside: light grey.
    assert!(map.contains("fill=\"#E2E4E8\""), "outside fill");
    assert!(
        map.contains("unproved (1)"),
        "legend counts the unproved cell"
    );
    assert!(html.contains("1 unproved, red and hatched"));
    assert!(html.contains("incomplete cover"));
    assert!(html.contains("<span class=\"warn\">1</span>"));
}

#[test]
fn without_sources_or_validation_figure_4_is_omitted() {
    let f = shipped("quadrotor-2d");
    let dir = tempfile::tempdir().unwrap();
    // A stale figure 4 from an earlier report is removed.
    std::fs::write(dir.path().join("curves.svg"), "<svg/>").unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    assert_eq!(svg_count(&html), 3);
    assert!(!dir.path().join("curves.svg").exists());
    for file in &FIGURE_FILES[..3] {
        assert!(dir.path().join(file).exists(), "{file}");
    }
    assert!(html.contains("figure 4 (coverage curves per source) is omitted"));
    assert!(html.contains("No source comparison was run."));
    assert!(html.contains("No closed-loop validation was run."));
}

#[test]
fn errors_name_the_file() {
    let f = shipped("point-mass");
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("not-a-folder");
    std::fs::write(&blocker, "x").unwrap();
    let err = write_report(&f.input(), &blocker.join("report")).unwrap_err();
    assert!(matches!(err, ReportError::CreateDir { .. }), "{err:?}");
    assert!(err.to_string().contains("not-a-folder/report"), "{err}");
    // index.html as a folder: the figures are written, the page is not.
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("index.html")).unwrap();
    let err = write_report(&f.input(), &out).unwrap_err();
    // Refused by the safe output path, never written through or replaced.
    assert!(matches!(err, ReportError::Output(_)), "{err:?}");
    assert!(err.to_string().contains("is a folder"), "{err}");
    assert!(
        err.to_string().contains(&format!(
            "{}",
            Path::new("out").join("index.html").display()
        )),
        "{err}"
    );
}

#[test]
fn many_trajectories_and_odd_numbers_still_draw() {
    // Twelve copies of a trajectory with shifted offsets, one with a broken ellipse and one
    // with a state of the wrong size: the report is still written.
    let mut f = shipped("rigid-object");
    let base = f.certificate.trajectories[0].clone();
    f.certificate.trajectories = (0..12)
        .map(|i| {
            let mut t = base.clone();
            t.id = i;
            t.init_offset = vec![-0.1 + 0.015 * i as f64, -0.1];
            t.ellipse.center = t.init_offset.clone();
            t.alpha *= 1.0 + 0.1 * i as f64;
            t
        })
        .collect();
    f.certificate.trajectories[3].ellipse.m = vec![vec![1.0, 2.0], vec![2.0, 1.0]];
    f.certificate.trajectories[4].q[5].push(0.0);
    f.certificate.trajectories[5].alpha = f64::NAN;
    keep("many", &f);
    let dir = tempfile::tempdir().unwrap();
    let html = std::fs::read_to_string(write_report(&f.input(), dir.path()).unwrap()).unwrap();
    assert_eq!(svg_count(&html), 3);
    let scene = std::fs::read_to_string(dir.path().join("scene.svg")).unwrap();
    assert!(scene.contains("… 5 more"), "the legend is capped");
    assert_eq!(html.matches("<span class=\"sw\"").count(), 12);
}
