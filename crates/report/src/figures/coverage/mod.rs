//! Figure 2: the Init coverage map in offset coordinates — the cover proof's cells coloured by
//! their serving trajectory, cells outside `D` grey, unproved cells red and hatched, the
//! covered ellipses outlined, and `D`'s outline.

use playsafe_certify::format::CertCell;
use playsafe_plants::{InitDomain, Scenario};
use plotters::prelude::*;

use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    chart, legend_label, series_colour, side_legend, text, title, DrawResult, Frame, Mark, Ticks,
    INK, NEUTRAL, UNSAFE,
};
use crate::geom::{
    circle, clip_closed, clip_segment, plane_layout, Pt, Rect, TrajView, MARGIN, TITLE, Y_LABELS,
};

/// Width of the legend band right of the plot (pixels).
const LEGEND: u32 = 170;
/// Light grey of cells outside `D`.
const OUTSIDE: RGBColor = RGBColor(226, 228, 232);

/// `D`'s outline, closed.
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

fn cell_rect(c: &CertCell) -> Rect {
    Rect {
        x0: c.lower[0],
        x1: c.upper[0],
        y0: c.lower[1],
        y1: c.upper[1],
    }
}

/// Draws figure 2 and returns the SVG text.
pub fn coverage_map(
    scenario: &Scenario,
    cells: &[CertCell],
    trajs: &[TrajView],
) -> DrawResult<String> {
    let outline = domain_outline(&scenario.init.domain);
    let mut content = Rect::empty();
    outline.iter().for_each(|&p| content.add(p));
    for c in cells {
        content.add((c.lower[0], c.lower[1]));
        content.add((c.upper[0], c.upper[1]));
    }
    // Ellipses not much larger than D are shown whole; larger ones are clipped.
    let limit = content.padded(0.5);
    for e in trajs.iter().filter_map(|t| t.ellipse) {
        let mut b = Rect::empty();
        e.boundary(64).into_iter().for_each(|p| b.add(p));
        if limit.x0 <= b.x0 && b.x1 <= limit.x1 && limit.y0 <= b.y0 && b.y1 <= limit.y1 {
            content.add((b.x0, b.y0));
            content.add((b.x1, b.y1));
        }
    }
    let layout = plane_layout(content.padded(0.12), 780 - LEGEND, 300, 560);
    let (w, h) = (layout.size.0 + LEGEND, layout.size.1);
    let v = layout.view;
    let pw = f64::from(layout.size.0 - 2 * MARGIN - Y_LABELS);
    let px_per_unit = pw / (v.x1 - v.x0);
    let names = &scenario.init.vary_names;
    let axis = |i: usize| {
        let n = names.get(i).map(String::as_str).unwrap_or("?");
        format!("offset d{} = {n}", ["₀", "₁"][i])
    };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(&top, "Init coverage: the cover proof's cells")?;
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

        let corners = |r: &Rect| [(r.x0, r.y0), (r.x1, r.y1)];
        let edge = RGBColor(255, 255, 255).mix(0.7).stroke_width(1);
        let covered: Vec<&CertCell> = cells.iter().filter(|c| c.verdict == "covered").collect();
        let outside: Vec<&CertCell> = cells.iter().filter(|c| c.verdict == "outside").collect();
        let unproved: Vec<&CertCell> = cells
            .iter()
            .filter(|c| c.verdict != "covered" && c.verdict != "outside")
            .collect();
        let mut legend: Vec<(Mark, String)> = Vec::new();
        chart.draw_series(covered.iter().map(|c| {
            let colour = series_colour(c.trajectory.unwrap_or(0));
            Rectangle::new(corners(&cell_rect(c)), colour.mix(0.42).filled())
        }))?;
        chart.draw_series(
            outside
                .iter()
                .map(|c| Rectangle::new(corners(&cell_rect(c)), OUTSIDE.filled())),
        )?;
        legend.push((
            Mark::Fill(OUTSIDE.mix(1.0)),
            format!("outside D ({})", outside.len()),
        ));
        let red = UNSAFE.mix(0.55);
        chart.draw_series(
            unproved
                .iter()
                .map(|c| Rectangle::new(corners(&cell_rect(c)), red.filled())),
        )?;
        legend.push((
            Mark::Hatched(red, UNSAFE),
            format!("unproved ({})", unproved.len()),
        ));
        let spacing = 7.0 / px_per_unit;
        for c in &unproved {
            chart.draw_series(
                hatch(&cell_rect(c), spacing)
                    .into_iter()
                    .map(|(a, b)| PathElement::new(vec![a, b], UNSAFE.stroke_width(1))),
            )?;
            chart.draw_series(std::iter::once(Rectangle::new(
                corners(&cell_rect(c)),
                UNSAFE.stroke_width(1),
            )))?;
        }
        // Thin cell edges over all cells so that the subdivision shows.
        chart.draw_series(
            covered
                .iter()
                .chain(&outside)
                .map(|c| Rectangle::new(corners(&cell_rect(c)), edge)),
        )?;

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
            let Some(e) = t.ellipse else { continue };
            let boundary = e.boundary(256);
            let runs = clip_closed(&boundary, &v);
            clipped |= runs.iter().map(Vec::len).sum::<usize>() < boundary.len() + 1;
            chart.draw_series(
                runs.into_iter()
                    .map(|r| PathElement::new(r, colour.stroke_width(2))),
            )?;
        }
        legend.push((
            Mark::Line(NEUTRAL, 2),
            if clipped {
                "covered ellipse (clipped)".into()
            } else {
                "covered ellipse".into()
            },
        ));
        chart.draw_series(std::iter::once(PathElement::new(
            outline,
            INK.stroke_width(2),
        )))?;
        legend.push((Mark::Line(INK, 2), "Init domain D".into()));
        for t in trajs {
            let Some(d) = t
                .offset
                .filter(|&(x, y)| v.x0 <= x && x <= v.x1 && v.y0 <= y && y <= v.y1)
            else {
                continue;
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
        }
        legend.push((Mark::Dot(NEUTRAL), "nominal's offset dᵢ".into()));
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
}
