//! Figure 2: the Init coverage map in offset coordinates — the cover proof's cells coloured by
//! their serving trajectory, cells outside `D` grey, unproved cells red and hatched, the
//! covered ellipses outlined, and `D`'s outline (DESIGN.md §2 "Covered initial states", §2.2).
//!
//! For an Init over a heading the cells are `[X, Y, θ]` boxes (DESIGN.md §2 "Init over a
//! heading", §2.2 "Heading slabs"): the figure is then one panel per heading slab
//! ([`slabs`]). A cell the figure cannot place — `lower`/`upper` shorter than two entries, of
//! different lengths or not finite — is not drawn (the report reads certificates the user
//! gives it; it never panics on them).

mod slabs;
pub mod slice;

pub use slabs::{heading_slabs, MAX_PANELS};

use playsafe_certify::format::CertCell;
use playsafe_plants::{InitDomain, Scenario};
use plotters::prelude::*;

use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    chart, legend_label, series_colour, side_legend, text, title, Chart, DrawResult, Frame, Mark,
    Ticks, INK, NEUTRAL, UNSAFE,
};
use crate::geom::{
    circle, clip_closed, clip_segment, plane_layout, EllipseShape, Pt, Rect, TrajView, MARGIN,
    TITLE, Y_LABELS,
};

/// Width of the legend band right of the plot (pixels).
const LEGEND: u32 = 170;
/// Light grey of cells outside `D`.
const OUTSIDE: RGBColor = RGBColor(226, 228, 232);

/// The chart figure 2 draws on.
type Plane<'a, 'b> = Chart<'a, SVGBackend<'b>>;

/// `D`'s outline, closed (for a box over `(X, Y, θ)`: its XY box).
fn domain_outline(domain: &InitDomain) -> Vec<Pt> {
    let mut p = match domain {
        InitDomain::Box { lower, upper } if lower.len() >= 2 && upper.len() >= 2 => vec![
            (lower[0], lower[1]),
            (upper[0], lower[1]),
            (upper[0], upper[1]),
            (lower[0], upper[1]),
        ],
        InitDomain::Disk { center, radius } if center.len() >= 2 => {
            circle((center[0], center[1]), *radius, 128)
        }
        _ => Vec::new(),
    };
    p.extend(p.first().copied());
    p
}

/// 45° hatching lines of a cell, `spacing` apart (data units), clipped to the cell.
fn hatch(cell: &Rect, spacing: f64) -> Vec<(Pt, Pt)> {
    let (w, h) = cell.size();
    let n = ((w + h) / spacing).ceil().min(400.0) as usize;
    (1..n)
        .filter_map(|i| {
            let s = i as f64 * spacing;
            // The line x − x0 + y − y0 = s, as a long segment.
            let a = (cell.x0 + s + h, cell.y0 - h);
            let b = (cell.x0 + s - 2.0 * h - w, cell.y0 + 2.0 * h + w);
            clip_segment(a, b, cell)
        })
        .collect()
}

/// The XY rectangle of a cell, if the figure can draw it: `lower` and `upper` of the same
/// length, at least 2, every entry finite.
fn cell_xy(c: &CertCell) -> Option<Rect> {
    let ok = c.lower.len() >= 2
        && c.lower.len() == c.upper.len()
        && c.lower.iter().chain(&c.upper).all(|v| v.is_finite());
    ok.then(|| Rect {
        x0: c.lower[0].min(c.upper[0]),
        x1: c.lower[0].max(c.upper[0]),
        y0: c.lower[1].min(c.upper[1]),
        y1: c.lower[1].max(c.upper[1]),
    })
}

/// The part of `r` in the view `v`, if any (plotters must not be given a point far outside
/// the plot: it maps to pixels in `i32`).
fn in_view(r: &Rect, v: &Rect) -> Option<Rect> {
    let c = Rect {
        x0: r.x0.max(v.x0),
        x1: r.x1.min(v.x1),
        y0: r.y0.max(v.y0),
        y1: r.y1.min(v.y1),
    };
    (c.x0 <= c.x1 && c.y0 <= c.y1).then_some(c)
}

/// How many of `cells` figure 2 does not draw: the malformed ones ([`cell_xy`]), and for an
/// Init over a heading also those without a heading interval.
pub fn undrawn_cells(cells: &[CertCell]) -> usize {
    match heading_slabs(cells) {
        Some(slabs) => cells.len() - slabs.iter().map(|s| s.cells.len()).sum::<usize>(),
        None => cells.iter().filter(|c| cell_xy(c).is_none()).count(),
    }
}

/// Drawable cells by verdict, each with its XY rectangle, in the certificate's order.
#[derive(Default)]
struct Cells<'c> {
    covered: Vec<(&'c CertCell, Rect)>,
    outside: Vec<(&'c CertCell, Rect)>,
    unproved: Vec<(&'c CertCell, Rect)>,
}

impl<'c> Cells<'c> {
    fn of(cells: impl IntoIterator<Item = (&'c CertCell, Rect)>) -> Self {
        let mut out = Self::default();
        for (c, r) in cells {
            match c.verdict.as_str() {
                "covered" => out.covered.push((c, r)),
                "outside" => out.outside.push((c, r)),
                _ => out.unproved.push((c, r)),
            }
        }
        out
    }
}

/// The cells' parts in the view `v` ([`in_view`]).
fn visible<'c>(cells: &[(&'c CertCell, Rect)], v: &Rect) -> Vec<(&'c CertCell, Rect)> {
    cells
        .iter()
        .filter_map(|&(c, r)| in_view(&r, v).map(|r| (c, r)))
        .collect()
}

/// Draws the cells, clipped to the view `v`: covered ones in their trajectory's colour,
/// outside ones grey, unproved ones red and hatched `spacing` apart, then thin white edges so
/// that the subdivision shows.
fn draw_cells(chart: &mut Plane, cells: &Cells, v: &Rect, spacing: f64) -> DrawResult<()> {
    let cells = Cells {
        covered: visible(&cells.covered, v),
        outside: visible(&cells.outside, v),
        unproved: visible(&cells.unproved, v),
    };
    let corners = |r: &Rect| [(r.x0, r.y0), (r.x1, r.y1)];
    let edge = RGBColor(255, 255, 255).mix(0.7).stroke_width(1);
    chart.draw_series(cells.covered.iter().map(|(c, r)| {
        let colour = series_colour(c.trajectory.unwrap_or(0));
        Rectangle::new(corners(r), colour.mix(0.42).filled())
    }))?;
    chart.draw_series(
        cells
            .outside
            .iter()
            .map(|(_, r)| Rectangle::new(corners(r), OUTSIDE.filled())),
    )?;
    let red = UNSAFE.mix(0.55);
    chart.draw_series(
        cells
            .unproved
            .iter()
            .map(|(_, r)| Rectangle::new(corners(r), red.filled())),
    )?;
    for (_, r) in &cells.unproved {
        chart.draw_series(
            hatch(r, spacing)
                .into_iter()
                .map(|(a, b)| PathElement::new(vec![a, b], UNSAFE.stroke_width(1))),
        )?;
        chart.draw_series(std::iter::once(Rectangle::new(
            corners(r),
            UNSAFE.stroke_width(1),
        )))?;
    }
    chart.draw_series(
        cells
            .covered
            .iter()
            .chain(&cells.outside)
            .map(|(_, r)| Rectangle::new(corners(r), edge)),
    )?;
    Ok(())
}

/// The legend entries of the outside and the unproved cells, with their counts.
fn cell_legend(outside: usize, unproved: usize) -> [(Mark, String); 2] {
    [
        (
            Mark::Fill(OUTSIDE.mix(1.0)),
            format!("outside D ({outside})"),
        ),
        (
            Mark::Hatched(UNSAFE.mix(0.55), UNSAFE),
            format!("unproved ({unproved})"),
        ),
    ]
}

/// Draws an ellipse's outline clipped to the view `v`; returns whether it was clipped.
fn draw_ellipse(
    chart: &mut Plane,
    e: &EllipseShape,
    colour: RGBColor,
    v: &Rect,
) -> DrawResult<bool> {
    let boundary = e.boundary(256);
    let runs = clip_closed(&boundary, v);
    let clipped = runs.iter().map(Vec::len).sum::<usize>() < boundary.len() + 1;
    chart.draw_series(
        runs.into_iter()
            .map(|r| PathElement::new(r, colour.stroke_width(2))),
    )?;
    Ok(clipped)
}

/// Draws `D`'s outline, clipped to the view `v` where it leaves it.
fn draw_outline(chart: &mut Plane, outline: &[Pt], v: &Rect) -> DrawResult<()> {
    let inside = |p: &Pt| v.x0 <= p.0 && p.0 <= v.x1 && v.y0 <= p.1 && p.1 <= v.y1;
    let runs = if outline.iter().all(inside) {
        vec![outline.to_vec()]
    } else {
        clip_closed(outline, v)
    };
    chart.draw_series(
        runs.into_iter()
            .map(|r| PathElement::new(r, INK.stroke_width(2))),
    )?;
    Ok(())
}

/// Draws a nominal's offset (a dot labelled with its id) when it lies in the view `v`.
fn draw_offset(chart: &mut Plane, t: &TrajView, v: &Rect) -> DrawResult<()> {
    let Some(d) = t
        .offset
        .filter(|&(x, y)| v.x0 <= x && x <= v.x1 && v.y0 <= y && y <= v.y1)
    else {
        return Ok(());
    };
    let colour = series_colour(t.id);
    chart.draw_series([
        Circle::new(d, 6, WHITE.filled()),
        Circle::new(d, 4, colour.filled()),
    ])?;
    chart.draw_series(std::iter::once(Text::new(
        format!(" {}", t.id),
        d,
        text(13, INK).pos(Pos::new(HPos::Left, VPos::Bottom)),
    )))?;
    Ok(())
}

/// Whether a view can be drawn around `r`: its sides are finite and far below `f64::MAX`, so
/// that padding it and plotters' ticks stay finite.
fn fits(r: &Rect) -> bool {
    let (w, h) = r.size();
    [r.x0, r.x1, r.y0, r.y1].iter().all(|v| v.is_finite()) && w < 1e150 && h < 1e150
}

/// The view's content: `D`'s outline and the cells, and the ellipses not much larger than
/// that (larger ones are clipped). Cells too large to draw a view around ([`fits`]) are left
/// out of it (a certificate's numbers may be anything).
fn content(outline: &[Pt], cells: &[Rect], ellipses: &[EllipseShape]) -> Rect {
    let mut content = Rect::empty();
    outline.iter().for_each(|&p| content.add(p));
    if !fits(&content) {
        content = Rect::empty();
    }
    for r in cells {
        let mut with = content;
        with.add((r.x0, r.y0));
        with.add((r.x1, r.y1));
        if fits(&with) {
            content = with;
        }
    }
    let limit = content.padded(0.5);
    for e in ellipses {
        let mut b = Rect::empty();
        e.boundary(64).into_iter().for_each(|p| b.add(p));
        if limit.x0 <= b.x0 && b.x1 <= limit.x1 && limit.y0 <= b.y0 && b.y1 <= limit.y1 {
            content.add((b.x0, b.y0));
            content.add((b.x1, b.y1));
        }
    }
    content
}

/// Draws figure 2 and returns the SVG text: one plane of `D`, or for an Init over a heading
/// one panel per heading slab ([`heading_slabs`]).
pub fn coverage_map(
    scenario: &Scenario,
    cells: &[CertCell],
    trajs: &[TrajView],
) -> DrawResult<String> {
    if let Some(slabs) = heading_slabs(cells) {
        return slabs::panels(scenario, &slabs, cells.len(), trajs);
    }
    // In p ≥ 3 dimensions: the plane of the first two coordinates through the box's centre.
    let names = &scenario.init.vary_names;
    let slice_at = slice::slice_point(scenario);
    let sliced: Vec<CertCell>;
    let (cells, heading) = match (&slice_at, &scenario.init.domain) {
        (Some(z), InitDomain::Box { upper, .. }) => {
            sliced = slice::slice_cells(cells, z, &upper[2..]);
            let at: Vec<String> = z
                .iter()
                .enumerate()
                .map(|(k, v)| format!("{} = {v}", names.get(k + 2).map_or("?", String::as_str)))
                .collect();
            (
                &sliced[..],
                format!(
                    "Init coverage: the cells the plane {} cuts ({}-D Init)",
                    at.join(", "),
                    z.len() + 2
                ),
            )
        }
        _ => (cells, "Init coverage: the cover proof's cells".to_string()),
    };
    let outline = domain_outline(&scenario.init.domain);
    let drawn: Vec<(&CertCell, Rect)> = cells
        .iter()
        .filter_map(|c| cell_xy(c).map(|r| (c, r)))
        .collect();
    let rects: Vec<Rect> = drawn.iter().map(|&(_, r)| r).collect();
    let ellipses: Vec<EllipseShape> = trajs.iter().filter_map(|t| t.ellipse).collect();
    let content = content(&outline, &rects, &ellipses);
    let layout = plane_layout(content.padded(0.12), 780 - LEGEND, 300, 560);
    let (w, h) = (layout.size.0 + LEGEND, layout.size.1);
    let v = layout.view;
    let pw = f64::from(layout.size.0 - 2 * MARGIN - Y_LABELS);
    let px_per_unit = pw / (v.x1 - v.x0);
    let axis = |i: usize| {
        let n = names.get(i).map(String::as_str).unwrap_or("?");
        format!("offset d{} = {n}", ["₀", "₁"][i])
    };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(&top, &heading)?;
        let (x_desc, y_desc) = (axis(0), axis(1));
        let mut chart = chart(
            &body,
            &Frame {
                x: v.x0..v.x1,
                y: v.y0..v.y1,
                margin_right: MARGIN + LEGEND,
                y_labels: Y_LABELS,
                x_ticks: Ticks::Auto,
                y_ticks: Ticks::Auto,
                x_desc: &x_desc,
                y_desc: &y_desc,
            },
        )?;

        let sets = Cells::of(drawn);
        draw_cells(&mut chart, &sets, &v, 7.0 / px_per_unit)?;
        let mut legend: Vec<(Mark, String)> =
            cell_legend(sets.outside.len(), sets.unproved.len()).into();

        // The covered ellipses, clipped to the view, and the nominals' offsets.
        let mut clipped = false;
        for (i, t) in trajs.iter().enumerate() {
            let colour = series_colour(t.id);
            if let Some(l) = legend_label("trajectory", i, t.id, trajs.len()) {
                let c = if l.starts_with('…') {
                    NEUTRAL
                } else {
                    colour
                };
                legend.push((Mark::Fill(c.mix(0.42)), l));
            }
            if let Some(e) = t.ellipse {
                clipped |= draw_ellipse(&mut chart, &e, colour, &v)?;
            }
        }
        legend.push((
            Mark::Line(NEUTRAL, 2),
            if clipped {
                "covered ellipse (clipped)".into()
            } else {
                "covered ellipse".into()
            },
        ));
        draw_outline(&mut chart, &outline, &v)?;
        legend.push((Mark::Line(INK, 2), "Init domain D".into()));
        for t in trajs {
            draw_offset(&mut chart, t, &v)?;
        }
        legend.push((Mark::Dot(NEUTRAL), "nominal's offset dᵢ".into()));
        let undrawn = cells.len() - rects.len();
        if undrawn > 0 {
            legend.push((Mark::Blank, format!("{undrawn} malformed cells, not drawn")));
        }
        let x = (MARGIN + Y_LABELS) as i32 + pw as i32 + 18;
        side_legend(&body, (x, MARGIN as i32), &legend)?;
        root.present()?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hatching_stays_in_the_cell() {
        let cell = Rect {
            x0: 1.0,
            x1: 2.0,
            y0: 0.0,
            y1: 0.5,
        };
        let lines = hatch(&cell, 0.1);
        assert!(lines.len() >= 10, "{}", lines.len());
        for (a, b) in lines {
            for p in [a, b] {
                assert!(p.0 >= 1.0 - 1e-12 && p.0 <= 2.0 + 1e-12);
                assert!(p.1 >= -1e-12 && p.1 <= 0.5 + 1e-12);
            }
        }
    }

    #[test]
    fn malformed_cells_are_not_drawn() {
        let cell = |lower: Vec<f64>, upper: Vec<f64>| CertCell {
            lower,
            upper,
            verdict: "covered".into(),
            trajectory: Some(0),
            rho: None,
        };
        assert!(cell_xy(&cell(vec![0.0, 0.0], vec![1.0, 1.0])).is_some());
        assert!(cell_xy(&cell(vec![0.0, 0.0, 0.1], vec![1.0, 1.0, 0.2])).is_some());
        assert!(cell_xy(&cell(vec![0.0], vec![1.0])).is_none());
        assert!(cell_xy(&cell(vec![], vec![])).is_none());
        assert!(cell_xy(&cell(vec![0.0, 0.0], vec![1.0, 1.0, 0.2])).is_none());
        assert!(cell_xy(&cell(vec![0.0, f64::NAN], vec![1.0, 1.0])).is_none());
        assert!(cell_xy(&cell(vec![0.0, 0.0, 0.0], vec![1.0, 1.0, f64::INFINITY])).is_none());
    }

    /// Huge numbers anywhere — `D`, cells, offsets, ellipses — still draw (plotters is never
    /// given a point it cannot map to pixels), in 2-D and over a heading.
    #[test]
    fn huge_numbers_draw() {
        let datasets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
        let mut scenario = Scenario::resolve("car-heading", &datasets).unwrap();
        scenario.init.domain = InitDomain::Box {
            lower: vec![-1e308, -1e308, -0.3],
            upper: vec![1e308, 1e308, 0.3],
        };
        let big = |lower: Vec<f64>, upper: Vec<f64>, verdict: &str| CertCell {
            lower,
            upper,
            verdict: verdict.into(),
            trajectory: Some(0),
            rho: Some(0.0),
        };
        let shape = EllipseShape {
            center: (1e300, -1e300),
            minor: 1e-300,
            major: 1e300,
            angle: 0.3,
        };
        let trajs = vec![TrajView {
            id: 0,
            outputs: Vec::new(),
            radii: Vec::new(),
            during: Vec::new(),
            h: 0.02,
            ellipse: Some(shape),
            r0: 1.0,
            offset: Some((1e308, 1e308)),
            headings: Vec::new(),
        }];
        for dims in [2, 3] {
            let cells: Vec<CertCell> = ["covered", "outside", "unproved"]
                .into_iter()
                .map(|v| big(vec![-1e308; dims], vec![1e308; dims], v))
                .chain([big(vec![0.0; dims], vec![1e-300; dims], "unproved")])
                .collect();
            let svg = coverage_map(&scenario, &cells, &trajs).unwrap();
            assert!(svg.contains("unproved (2)"), "{dims}");
        }
    }
}
