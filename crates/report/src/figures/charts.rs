//! Figures 3 and 4: the output-tube radius over time, and the coverage curves of the sources.

use playsafe_certify::compare::SourceStats;
use playsafe_plants::Region;
use plotters::prelude::*;

use super::{
    chart, legend_label, series_colour, text, title, DrawResult, Frame, Ticks, GOAL, INK,
    MAX_LEGEND, NEUTRAL,
};
use crate::geom::{TrajView, TITLE};

/// Size of the two charts (pixels).
const SIZE: (u32, u32) = (780, 420);
/// Margin right of the plot area (pixels; the legends are inside the plot).
const MARGIN_RIGHT: u32 = 24;
/// Tick label area left of the plot (pixels).
const Y_LABELS: u32 = 62;

/// Draws figure 3: `r_k σ_y` against `t = k h` up to each trajectory's goal step, with the
/// Goal disk's radius for reference.
pub fn tube_radii(trajs: &[TrajView], goal: &Region) -> DrawResult<String> {
    let t_end = trajs
        .iter()
        .map(|t| t.radii.len().saturating_sub(1) as f64 * t.h)
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max);
    let goal_radius = match goal {
        Region::Disk { radius, .. } => Some(*radius),
        Region::Polygon(_) => None,
    };
    let r_max = trajs
        .iter()
        .flat_map(|t| t.radii.iter().copied())
        .chain(goal_radius)
        .filter(|r| r.is_finite())
        .fold(0.0, f64::max);
    let x1 = if t_end > 0.0 { t_end * 1.03 } else { 1.0 };
    let y1 = if r_max > 0.0 { r_max * 1.08 } else { 1.0 };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(&top, "Output-tube radius r_k·σ_y over time")?;
        let mut chart = chart(
            &body,
            &Frame {
                x: 0.0..x1,
                y: 0.0..y1,
                margin_right: MARGIN_RIGHT,
                y_labels: Y_LABELS,
                x_ticks: Ticks::Auto,
                y_ticks: Ticks::Auto,
                x_desc: "t = k·h (s)",
                y_desc: "radius (m)",
            },
        )?;
        if let Some(r) = goal_radius {
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, r), (x1, r)],
                    6,
                    4,
                    GOAL.stroke_width(1),
                ))?
                .label(format!("Goal disk radius {r}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], GOAL.stroke_width(1)));
        }
        for (i, t) in trajs.iter().enumerate() {
            let c = series_colour(t.id);
            // About 160 samples: plotters rounds to whole pixels, and a sample per pixel
            // draws a staircase.
            let n = t.radii.len();
            let stride = (n / 160).max(1);
            let points: Vec<(f64, f64)> = t
                .radii
                .iter()
                .enumerate()
                .filter(|(k, _)| k % stride == 0 || k + 1 == n)
                .map(|(k, &r)| (k as f64 * t.h, r))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let s =
                chart.draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))?;
            if let Some(l) = legend_label("trajectory", i, t.id, trajs.len()) {
                let lc = if l.starts_with('…') { NEUTRAL } else { c };
                s.label(l).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], lc.stroke_width(3))
                });
            }
            if let Some(&last) = points.last() {
                chart.draw_series([Circle::new(last, 4, c.filled())])?;
            }
        }
        if !trajs.is_empty() || goal_radius.is_some() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .margin(8)
                .legend_area_size(22)
                .label_font(text(13, INK))
                .background_style(WHITE.mix(0.9))
                .border_style(RGBColor(210, 214, 220))
                .draw()?;
        }
        root.present()?;
    }
    Ok(svg)
}

/// Draws figure 4: the covered fraction after the greedy cover's first 1, 2, … trajectories,
/// one line per source; dashed, in the same colour, the covered fraction by the first plays
/// in that order and the valid blends formed from them (DESIGN.md §2.3), where measured.
pub fn coverage_curves(sources: &[SourceStats]) -> DrawResult<String> {
    let blended_max = |s: &SourceStats| {
        s.blended
            .as_ref()
            .and_then(|b| b.points.iter().map(|p| p.plays).max())
            .unwrap_or(0)
    };
    let n_max = sources
        .iter()
        .map(|s| s.curve.len().max(blended_max(s)))
        .max()
        .unwrap_or(1)
        .max(1);
    let x1 = n_max as f64 + 0.5;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(
            &top,
            "Coverage curves: covered fraction of Init by trajectories used",
        )?;
        let whole = |x: &f64| {
            if (x - x.round()).abs() < 1e-9 && *x >= 1.0 {
                format!("{}", x.round() as i64)
            } else {
                String::new()
            }
        };
        let percent = |y: &f64| format!("{:.0} %", y * 100.0);
        let mut chart = chart(
            &body,
            &Frame {
                x: 0.5..x1,
                y: 0.0..1.06,
                margin_right: MARGIN_RIGHT,
                y_labels: Y_LABELS,
                x_ticks: Ticks::Fixed {
                    count: n_max.min(12) + 1,
                    format: &whole,
                },
                y_ticks: Ticks::Fixed {
                    count: 7,
                    format: &percent,
                },
                x_desc:
                    "trajectories used (greedy order, best first); dashed: plays, with their blends",
                y_desc: "covered fraction of Init",
            },
        )?;
        chart.draw_series(DashedLineSeries::new(
            [(0.5, 1.0), (x1, 1.0)],
            6,
            4,
            RGBColor(150, 155, 165).stroke_width(1),
        ))?;
        for (i, s) in sources.iter().enumerate() {
            let c = series_colour(i);
            let points: Vec<(f64, f64)> = s
                .curve
                .iter()
                .enumerate()
                .map(|(k, &f)| ((k + 1) as f64, f))
                .filter(|p| p.1.is_finite())
                .collect();
            let line =
                chart.draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))?;
            if i < MAX_LEGEND {
                let label = if s.label.chars().count() > 60 {
                    format!("{}…", s.label.chars().take(59).collect::<String>())
                } else {
                    s.label.clone()
                };
                line.label(label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(3))
                });
            }
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
            if let Some(b) = &s.blended {
                let pts: Vec<(f64, f64)> = b
                    .points
                    .iter()
                    .map(|p| (p.plays as f64, p.covered))
                    .filter(|p| p.1.is_finite())
                    .collect();
                chart.draw_series(DashedLineSeries::new(
                    pts.iter().copied(),
                    7,
                    4,
                    c.stroke_width(2),
                ))?;
                chart.draw_series(pts.iter().map(|&p| {
                    Rectangle::new(
                        [(p.0 - 0.12, p.1 - 0.012), (p.0 + 0.12, p.1 + 0.012)],
                        c.filled(),
                    )
                }))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .margin(8)
            .legend_area_size(22)
            .label_font(text(13, INK))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(210, 214, 220))
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}
