//! Figure 1: the output plane with Unsafe, Goal, Init's output image, and every certified
//! trajectory's nominal output path with its output tube (like the paper's Fig. 5).

use playsafe_plants::{Region, Scenario};
use plotters::prelude::*;

use super::{
    chart, group, legend_label, marker, series_colour, side_legend, text, title, DrawResult, Frame,
    Mark, Ticks, GOAL, INK, NEUTRAL, UNSAFE,
};
use crate::geom::{
    car_wheelbase, plane_layout, region_polygon, Pt, Rect, TrajView, MARGIN, TITLE, Y_LABELS,
};

/// Width of the legend band right of the plot (pixels).
pub const LEGEND: u32 = 170;

/// The samples of a tube drawn as circles: consecutive centres closer than about a third of
/// the radius (or 2 px) are skipped, the goal step is always drawn.
fn tube_samples(t: &TrajView, px_per_m: f64) -> Vec<usize> {
    let n = t.outputs.len().min(t.radii.len());
    let mut out: Vec<usize> = Vec::new();
    for k in 0..n {
        let keep = match out.last() {
            None => true,
            Some(&j) => {
                let (a, b) = (t.outputs[j], t.outputs[k]);
                let d = (a.0 - b.0).hypot(a.1 - b.1) * px_per_m;
                let r = t.radii[k].min(t.radii[j]) * px_per_m;
                d >= (0.35 * r).max(2.0) || k + 1 == n
            }
        };
        if keep {
            out.push(k);
        }
    }
    out
}

/// The car is drawn along its nominal about this often (s).
pub const CAR_EVERY: f64 = 1.0;

/// The car at least this many pixels between its axles (at true scale it can be a few pixels).
pub const CAR_MIN_PX: f64 = 9.0;

/// The steps at which the car is drawn along a nominal of `n` samples: the start, then every
/// [`CAR_EVERY`] seconds.
fn car_samples(n: usize, h: f64) -> impl Iterator<Item = usize> {
    let every = ((CAR_EVERY / h).round() as usize).max(1);
    (0..n).step_by(every)
}

/// The car's outline at its rear axle `p` with heading `theta`: a body pointed along the
/// heading, `1.65 L` long (from `0.3 L` behind the rear axle), `0.64 L` wide.
fn car_outline(p: Pt, theta: f64, l: f64) -> Vec<Pt> {
    let (s, c) = theta.sin_cos();
    let w = 0.32 * l;
    [
        (-0.3 * l, -w),
        (1.1 * l, -w),
        (1.35 * l, 0.0),
        (1.1 * l, w),
        (-0.3 * l, w),
    ]
    .iter()
    .map(|&(a, b)| (p.0 + c * a - s * b, p.1 + s * a + c * b))
    .collect()
}

fn region_label(r: &Region) -> &'static str {
    match r {
        Region::Disk { .. } => "disk",
        Region::Polygon(_) => "polygon",
    }
}

/// Draws figure 1 and returns the SVG text.
pub fn scene(scenario: &Scenario, trajs: &[TrajView]) -> DrawResult<String> {
    let init = scenario
        .init
        .output_image(scenario.plant.plant().output_coords());
    let mut content = Rect::empty();
    let sets: Vec<Vec<Pt>> = scenario.unsafe_sets.iter().map(region_polygon).collect();
    let goal = region_polygon(&scenario.goal);
    let init_poly = region_polygon(&init);
    for p in sets.iter().chain([&goal, &init_poly]) {
        p.iter().for_each(|&q| content.add(q));
    }
    let wheelbase = car_wheelbase(scenario);
    for t in trajs {
        for (&c, &r) in t.outputs.iter().zip(&t.radii) {
            content.add_disk(c, r);
        }
        if let Some(l) = wheelbase {
            for k in car_samples(t.headings.len(), t.h) {
                content.add_disk(t.outputs[k], 1.4 * l);
            }
        }
    }
    let layout = plane_layout(content.padded(0.04), 780 - LEGEND, 380, 640);
    let (w, h) = (layout.size.0 + LEGEND, layout.size.1);
    let v = layout.view;
    let pw = f64::from(layout.size.0 - 2 * MARGIN - Y_LABELS);
    let px_per_m = pw / (v.x1 - v.x0);

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(&top, "Output plane: sets, nominal paths and output tubes")?;
        let mut chart = chart(
            &body,
            &Frame {
                x: v.x0..v.x1,
                y: v.y0..v.y1,
                margin_right: MARGIN + LEGEND,
                y_labels: Y_LABELS,
                x_ticks: Ticks::Auto,
                y_ticks: Ticks::Auto,
                x_desc: "X (m)",
                y_desc: "Y (m)",
            },
        )?;

        let mut legend: Vec<(Mark, String)> = Vec::new();
        let unsafe_fill = UNSAFE.mix(0.72);
        chart.draw_series(
            sets.iter()
                .map(|p| Polygon::new(p.clone(), unsafe_fill.filled())),
        )?;
        legend.push((
            Mark::Fill(unsafe_fill),
            match sets.len() {
                0 => "Unsafe: none".to_string(),
                1 => "Unsafe".to_string(),
                n => format!("Unsafe ({n} sets)"),
            },
        ));
        let goal_fill = GOAL.mix(0.55);
        chart.draw_series(std::iter::once(Polygon::new(
            goal.clone(),
            goal_fill.filled(),
        )))?;
        legend.push((
            Mark::Fill(goal_fill),
            format!("Goal ({})", region_label(&scenario.goal)),
        ));

        // Tubes: one shaded union of circles per trajectory.
        for t in trajs {
            let name = format!("tube{}", t.id);
            let c = series_colour(t.id);
            let anchor = (v.x0, v.y0);
            chart.draw_series(std::iter::once(Text::new(
                marker(&name, true),
                anchor,
                text(1, INK),
            )))?;
            chart.draw_series(tube_samples(t, px_per_m).into_iter().map(|k| {
                let r = (t.radii[k] * px_per_m).round().max(1.0) as u32;
                Circle::new(t.outputs[k], r, c.filled())
            }))?;
            chart.draw_series(std::iter::once(Text::new(
                marker(&name, false),
                anchor,
                text(1, INK),
            )))?;
        }
        // Outlines of the sets over the tubes.
        let closed = |p: &Vec<Pt>| {
            let mut q = p.clone();
            q.extend(p.first().copied());
            q
        };
        chart.draw_series(
            sets.iter()
                .map(|p| PathElement::new(closed(p), UNSAFE.stroke_width(1))),
        )?;
        chart.draw_series(std::iter::once(PathElement::new(
            closed(&goal),
            GOAL.stroke_width(2),
        )))?;
        let init_fill = NEUTRAL.mix(0.35);
        chart.draw_series(std::iter::once(Polygon::new(
            init_poly.clone(),
            init_fill.filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            closed(&init_poly),
            NEUTRAL.stroke_width(2),
        )))?;
        legend.push((Mark::Fill(init_fill), "Init (output image)".into()));
        // Nominal paths, their starts and the tube at the goal step.
        for (i, t) in trajs.iter().enumerate() {
            let c = series_colour(t.id);
            if let Some(l) = legend_label("trajectory", i, t.id, trajs.len()) {
                let c = if l.starts_with('…') { NEUTRAL } else { c };
                legend.push((Mark::Line(c, 3), l));
            }
            let (Some(&first), Some(&last)) = (t.outputs.first(), t.outputs.last()) else {
                continue;
            };
            chart.draw_series(LineSeries::new(
                t.outputs.iter().copied(),
                c.stroke_width(2),
            ))?;
            chart.draw_series([
                Circle::new(first, 4, WHITE.filled()),
                Circle::new(first, 3, c.filled()),
            ])?;
            let r_goal = t.radii.last().copied().unwrap_or(0.0);
            let r = (r_goal * px_per_m).round().max(2.0) as u32;
            chart.draw_series(std::iter::once(Circle::new(last, r, c.stroke_width(1))))?;
        }
        // The car along each nominal (its rear axle is the output): heading θ = atan2(Ẏ, Ẋ).
        if let Some(l) = wheelbase {
            let drawn = l.max(CAR_MIN_PX / px_per_m);
            let mut any = false;
            for t in trajs {
                let c = series_colour(t.id);
                for k in car_samples(t.headings.len(), t.h) {
                    let body = car_outline(t.outputs[k], t.headings[k], drawn);
                    let mut closed = body.clone();
                    closed.push(body[0]);
                    chart.draw_series([Polygon::new(body, c.mix(0.85).filled())])?;
                    chart.draw_series([PathElement::new(closed, INK.stroke_width(1))])?;
                    any = true;
                }
            }
            if any {
                legend.push((
                    Mark::Fill(NEUTRAL.mix(0.85)),
                    format!("car heading, every {CAR_EVERY} s"),
                ));
            }
        }
        legend.push((
            Mark::Fill(series_colour(0).mix(0.22)),
            "output tube (shaded)".into(),
        ));
        let x = (MARGIN + Y_LABELS) as i32 + pw as i32 + 18;
        side_legend(&body, (x, MARGIN as i32), &legend)?;
        root.present()?;
    }
    // Many overlapping tubes would shade each other opaque: lighter each, the more there are.
    let opacity = (0.22 * (2.0 / trajs.len().max(2) as f64).sqrt()).max(0.07);
    for t in trajs {
        group(
            &mut svg,
            &format!("tube{}", t.id),
            &format!("opacity=\"{opacity:.2}\""),
        );
    }
    Ok(svg)
}
