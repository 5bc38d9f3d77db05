//! Figure 5: the sampled-data certificate's disturbance search (DESIGN.md §4.2) — the best
//! covered radius (upper chart) and the covered fraction of Init (lower chart) against the
//! disturbance bound `D`, one point per certification run, the certified `D` marked in both.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    chart, group, marker, series_colour, side_legend, text, title, DrawResult, Frame, Mark, Ticks,
    GOAL, INK, NEUTRAL,
};
use crate::geom::TITLE;
use crate::{DisturbanceCurve, DisturbancePoint};

/// Size of the figure (pixels).
const SIZE: (u32, u32) = (780, 560);
/// Height of the upper chart, the covered radius (pixels; the lower chart gets the rest).
const UPPER: u32 = 318;
/// Width of the legend band right of the plots (pixels).
const LEGEND: u32 = 214;
/// Tick label area left of the plots (pixels; the same for both, so their x axes line up).
const Y_LABELS: u32 = 62;

/// The group of the radius points (`<g class="radius-points">` in the SVG).
pub const RADIUS_POINTS: &str = "radius-points";
/// The group of the covered-fraction points.
pub const FRACTION_POINTS: &str = "fraction-points";
/// The group of the certified-`D` marker (both lines and the label).
pub const CERTIFIED_MARKER: &str = "certified-d";

/// Whether a run covered Init fully.
fn full(p: &DisturbancePoint) -> bool {
    p.covered_fraction >= 1.0
}

/// Draws figure 5 for `curve`, `D` in `unit` (the plant's input unit).
pub fn disturbance_curve(curve: &DisturbanceCurve, unit: &str) -> DrawResult<String> {
    let mut points: Vec<DisturbancePoint> = curve
        .points
        .iter()
        .copied()
        .filter(|p| p.disturbance.is_finite() && p.disturbance >= 0.0)
        .collect();
    points.sort_by(|a, b| a.disturbance.total_cmp(&b.disturbance));
    let certified = curve.certified.filter(|d| d.is_finite() && *d >= 0.0);
    let d_max = points
        .iter()
        .map(|p| p.disturbance)
        .chain(certified)
        .fold(0.0, f64::max);
    let x1 = if d_max > 0.0 { d_max * 1.06 } else { 1.0 };
    let r_max = points
        .iter()
        .map(|p| p.best_radius)
        .filter(|r| r.is_finite())
        .fold(0.0, f64::max);
    // Headroom above the largest radius for the certified-D label.
    let y1 = if r_max > 0.0 { r_max * 1.2 } else { 1.0 };
    let with_unit = |d: f64| {
        let s = crate::html::num(d, 4);
        if unit.is_empty() {
            s
        } else {
            format!("{s} {unit}")
        }
    };
    let x_desc = if unit.is_empty() {
        "disturbance bound D (plant input units)".to_string()
    } else {
        format!("disturbance bound D ({unit})")
    };
    let radius_colour = series_colour(0);
    let fraction_colour = series_colour(1);

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(&top, "Covered radius vs disturbance bound D")?;
        let (upper, lower) = body.split_vertically(UPPER);

        // Upper chart: the best covered radius.
        let mut chart_r = chart(
            &upper,
            &Frame {
                x: 0.0..x1,
                y: 0.0..y1,
                margin_right: LEGEND,
                y_labels: Y_LABELS,
                x_ticks: Ticks::Auto,
                y_ticks: Ticks::Auto,
                x_desc: "",
                y_desc: "best covered radius",
            },
        )?;
        let radii: Vec<(f64, f64, bool)> = points
            .iter()
            .filter(|p| p.best_radius.is_finite())
            .map(|p| (p.disturbance, p.best_radius, full(p)))
            .collect();
        chart_r.draw_series(LineSeries::new(
            radii.iter().map(|&(d, r, _)| (d, r)),
            radius_colour.stroke_width(2),
        ))?;
        dots(&mut chart_r, RADIUS_POINTS, &radii, radius_colour)?;
        if let Some(d) = certified {
            let label = format!("certified D = {}", with_unit(d));
            vertical(&mut chart_r, d, y1, Some((label, d > 0.62 * x1)))?;
        }

        // Lower chart: the covered fraction of Init.
        let percent = |y: &f64| format!("{:.0} %", y * 100.0);
        let mut chart_f = chart(
            &lower,
            &Frame {
                x: 0.0..x1,
                y: 0.0..1.08,
                margin_right: LEGEND,
                y_labels: Y_LABELS,
                x_ticks: Ticks::Auto,
                y_ticks: Ticks::Fixed {
                    count: 3,
                    format: &percent,
                },
                x_desc: &x_desc,
                y_desc: "covered fraction of Init",
            },
        )?;
        chart_f.draw_series(DashedLineSeries::new(
            [(0.0, 1.0), (x1, 1.0)],
            6,
            4,
            RGBColor(150, 155, 165).stroke_width(1),
        ))?;
        let fractions: Vec<(f64, f64, bool)> = points
            .iter()
            .filter(|p| p.covered_fraction.is_finite())
            .map(|p| (p.disturbance, p.covered_fraction.clamp(0.0, 1.0), full(p)))
            .collect();
        chart_f.draw_series(LineSeries::new(
            fractions.iter().map(|&(d, f, _)| (d, f)),
            fraction_colour.stroke_width(2),
        ))?;
        dots(&mut chart_f, FRACTION_POINTS, &fractions, fraction_colour)?;
        if let Some(d) = certified {
            vertical(&mut chart_f, d, 1.08, None)?;
        }

        let legend_x = (SIZE.0 - LEGEND + 18) as i32;
        let mut entries = vec![
            (
                Mark::Line(radius_colour, 2),
                "best covered radius".to_string(),
            ),
            (
                Mark::Line(fraction_colour, 2),
                "covered fraction of Init".to_string(),
            ),
            (Mark::Dot(NEUTRAL), "run: Init fully covered".to_string()),
            (Mark::Ring(NEUTRAL), "run: not fully covered".to_string()),
        ];
        if let Some(d) = certified {
            entries.push((
                Mark::Line(GOAL, 2),
                format!("certified D = {}", with_unit(d)),
            ));
        }
        side_legend(&upper, (legend_x, 22), &entries)?;
        root.present()?;
    }
    for (name, attrs) in [
        (RADIUS_POINTS, "class=\"radius-points\""),
        (FRACTION_POINTS, "class=\"fraction-points\""),
        (CERTIFIED_MARKER, "class=\"certified-d\""),
    ] {
        // Each chart has its own pair of markers; `group` replaces the first pair per call.
        for _ in 0..svg.matches(&marker(name, true)).count() {
            group(&mut svg, name, attrs);
        }
    }
    Ok(svg)
}

/// The runs' points in group `name`: filled where the run covered Init fully, a ring
/// otherwise.
fn dots<DB: DrawingBackend>(
    chart: &mut super::Chart<'_, DB>,
    name: &str,
    points: &[(f64, f64, bool)],
    c: RGBColor,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let anchor = (0.0, 0.0);
    chart.draw_series(std::iter::once(Text::new(
        marker(name, true),
        anchor,
        text(1, INK),
    )))?;
    chart.draw_series(points.iter().map(|&(x, y, filled)| {
        let style = if filled {
            c.filled()
        } else {
            c.stroke_width(2)
        };
        Circle::new((x, y), 4, style)
    }))?;
    chart.draw_series(std::iter::once(Text::new(
        marker(name, false),
        anchor,
        text(1, INK),
    )))?;
    Ok(())
}

/// The certified-`D` marker: a dashed vertical line at `d` up to `y1`, and `label` at its top
/// (left of the line when the flag is set, else right of it).
fn vertical<DB: DrawingBackend>(
    chart: &mut super::Chart<'_, DB>,
    d: f64,
    y1: f64,
    label: Option<(String, bool)>,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let anchor = (d, 0.0);
    chart.draw_series(std::iter::once(Text::new(
        marker(CERTIFIED_MARKER, true),
        anchor,
        text(1, INK),
    )))?;
    chart.draw_series(DashedLineSeries::new(
        [(d, 0.0), (d, y1)],
        7,
        4,
        GOAL.stroke_width(2),
    ))?;
    if let Some((s, left)) = label {
        let (dx, h) = if left {
            (-7, HPos::Right)
        } else {
            (7, HPos::Left)
        };
        let style = text(13, GOAL).pos(Pos::new(h, VPos::Top));
        chart.draw_series(std::iter::once(
            EmptyElement::at((d, y1)) + Text::new(s, (dx, 6), style),
        ))?;
    }
    chart.draw_series(std::iter::once(Text::new(
        marker(CERTIFIED_MARKER, false),
        anchor,
        text(1, INK),
    )))?;
    Ok(())
}
