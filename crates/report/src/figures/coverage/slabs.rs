//! Figure 2 over a heading (DESIGN.md §2 "Init over a heading", §2.2 "Heading slabs"): the
//! cells of the proof are `[X, Y, θ]` boxes, those with the same heading interval form a slab,
//! and a slab is an ordinary 2-D cover of `D`'s XY box by the trajectories' ellipses shrunk to
//! `r_0 − ρ` (`M · (r_0 / (r_0 − ρ))²`, one `ρ` per trajectory and slab). So the figure is
//! small multiples: one panel per slab, in heading order, each with the slab's cells coloured
//! by trajectory, the shrunk ellipse of every trajectory serving it, `D`'s XY box and those
//! trajectories' offsets `(X_i, Y_i)`; all panels share one view. At most [`MAX_PANELS`]
//! panels are drawn; the legend says how many slabs are not.

use std::collections::BTreeSet;

use playsafe_certify::format::CertCell;
use playsafe_plants::Scenario;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    cell_legend, cell_xy, content, domain_outline, draw_cells, draw_ellipse, draw_offset,
    draw_outline, Cells,
};
use crate::figures::{
    chart_in, legend_label, series_colour, side_legend, tick_formatter, title, DrawResult, Frame,
    Mark, Ticks, FONT, INK, NEUTRAL,
};
use crate::geom::{EllipseShape, Rect, TrajView, MARGIN, TITLE};
use crate::html::num;

/// At most this many slabs are drawn, the first ones in heading order.
pub const MAX_PANELS: usize = 16;
/// Width of the legend band right of the panels (pixels).
const LEGEND: u32 = 230;
/// Height of a panel's title band (pixels).
const PANEL_TITLE: u32 = 26;
/// A panel's bottom tick label area, ticks and axis title (pixels).
const PANEL_X_LABELS: u32 = 38;
/// A panel's left tick label area (pixels).
const PANEL_Y_LABELS: u32 = 52;
/// A panel's margin right and below (pixels).
const GAP: u32 = 10;

/// One heading slab of the cover proof: the cells with the heading interval `theta`.
pub struct Slab<'c> {
    /// The heading interval `[θ_a, θ_b]` (the cells' `lower[2]`, `upper[2]`).
    pub theta: (f64, f64),
    /// The slab's cells, each with its XY rectangle, in the certificate's order.
    pub cells: Vec<(&'c CertCell, Rect)>,
}

impl Slab<'_> {
    /// The ids of the trajectories serving covered cells of the slab, ascending.
    pub fn trajectories(&self) -> Vec<usize> {
        let ids: BTreeSet<usize> = self
            .cells
            .iter()
            .filter(|(c, _)| c.verdict == "covered")
            .filter_map(|(c, _)| c.trajectory)
            .collect();
        ids.into_iter().collect()
    }

    /// The factor `(r_0 − ρ) / r_0` of trajectory `id`'s semi-axes on the slab, `ρ` its
    /// cells' (the largest, should they differ); `None` when a cell of it states no `ρ` or
    /// one outside `[0, r_0)`, or `r_0` is not positive (the ellipse is then not drawn).
    fn shrink(&self, id: usize, r0: f64) -> Option<f64> {
        if !(r0.is_finite() && r0 > 0.0) {
            return None;
        }
        let mut rho = None::<f64>;
        for (c, _) in &self.cells {
            if c.verdict != "covered" || c.trajectory != Some(id) {
                continue;
            }
            let r = c.rho.filter(|r| (0.0..r0).contains(r))?;
            rho = Some(rho.map_or(r, |m| m.max(r)));
        }
        rho.map(|rho| (r0 - rho) / r0)
    }
}

/// The heading slabs of a cover proof, in heading order: `None` unless some drawable cell
/// (see [`super::undrawn_cells`]) has a heading interval, its third entries (an Init over a
/// heading, DESIGN.md §2.2 "Heading slabs"); then the cells without one are left out.
pub fn heading_slabs(cells: &[CertCell]) -> Option<Vec<Slab<'_>>> {
    // Only a heading cover states ρ (an Init in p ≥ 3 dimensions has cells without it).
    if !cells.iter().any(|c| c.rho.is_some()) {
        return None;
    }
    let mut drawn: Vec<(&CertCell, Rect)> = cells
        .iter()
        .filter(|c| c.lower.len() >= 3)
        .filter_map(|c| cell_xy(c).map(|r| (c, r)))
        .collect();
    if drawn.is_empty() {
        return None;
    }
    let theta = |c: &CertCell| (c.lower[2], c.upper[2]);
    drawn.sort_by(|(a, _), (b, _)| {
        let (a, b) = (theta(a), theta(b));
        a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
    });
    let mut slabs: Vec<Slab> = Vec::new();
    for (c, r) in drawn {
        match slabs.last_mut() {
            Some(s) if s.theta == theta(c) => s.cells.push((c, r)),
            _ => slabs.push(Slab {
                theta: theta(c),
                cells: vec![(c, r)],
            }),
        }
    }
    Some(slabs)
}

/// A trajectory serving a slab: its id, its figure data (if the certificate has it) and its
/// ellipse shrunk by the slab's `ρ` (if drawable, [`Slab::shrink`]).
struct Served<'t> {
    id: usize,
    traj: Option<&'t TrajView>,
    ellipse: Option<EllipseShape>,
}

/// Panel columns for `n` panels.
fn columns(n: usize) -> usize {
    match n {
        0 | 1 => 1,
        2..=4 => 2,
        5..=9 => 3,
        _ => 4,
    }
}

/// Panel width for `cols` columns (pixels).
fn panel_width(cols: usize) -> u32 {
    match cols {
        1 => 560,
        2 => 300,
        3 => 250,
        _ => 225,
    }
}

/// A panel's title: the slab's heading interval.
fn panel_title(scenario: &Scenario, (a, b): (f64, f64)) -> String {
    match scenario.init.vary_names.get(2).map(String::as_str) {
        Some("theta") | None => format!("θ ∈ [{}, {}] rad", num(a, 4), num(b, 4)),
        Some(name) => format!("{name} ∈ [{}, {}]", num(a, 4), num(b, 4)),
    }
}

/// Where a panel's title starts and its font size (pixels): above the plot in 13 px when it
/// fits there (by an estimated width of bold sans-serif digits), else from the panel's left
/// edge, in a smaller size if need be.
fn title_fit(label: &str, panel_w: u32) -> (u32, f64) {
    let width = |size: f64| 0.62 * size * label.chars().count() as f64;
    let at_plot = GAP + PANEL_Y_LABELS;
    if width(13.0) <= f64::from(panel_w - at_plot) {
        return (at_plot, 13.0);
    }
    let room = f64::from(panel_w - 2 * GAP);
    (GAP, (13.0 * room / width(13.0)).clamp(9.0, 13.0))
}

/// Draws figure 2 over a heading: one panel per slab of `slabs` (from [`heading_slabs`] of
/// the certificate's `total` cells).
pub(super) fn panels(
    scenario: &Scenario,
    slabs: &[Slab],
    total: usize,
    trajs: &[TrajView],
) -> DrawResult<String> {
    let shown = &slabs[..slabs.len().min(MAX_PANELS)];
    let hidden = slabs.len() - shown.len();
    let outline = domain_outline(&scenario.init.domain);
    // Each shown slab's trajectories with their shrunk ellipses (if drawable).
    let served: Vec<Vec<Served>> = shown
        .iter()
        .map(|s| {
            s.trajectories()
                .into_iter()
                .map(|id| {
                    let traj = trajs.iter().find(|t| t.id == id);
                    let ellipse = traj.and_then(|t| Some(t.ellipse?.scaled(s.shrink(id, t.r0)?)));
                    Served { id, traj, ellipse }
                })
                .collect()
        })
        .collect();
    let rects: Vec<Rect> = shown
        .iter()
        .flat_map(|s| s.cells.iter().map(|&(_, r)| r))
        .collect();
    let ellipses: Vec<EllipseShape> = served.iter().flatten().filter_map(|s| s.ellipse).collect();
    let content = content(&outline, &rects, &ellipses).padded(0.08);

    let cols = columns(shown.len());
    let rows = shown.len().div_ceil(cols).max(1);
    let panel_w = panel_width(cols);
    let pw = panel_w - PANEL_Y_LABELS - 2 * GAP;
    let (cw, ch) = content.size();
    let ph = (f64::from(pw) * ch / cw)
        .clamp(0.5 * f64::from(pw), 1.4 * f64::from(pw))
        .round();
    let v = content.with_aspect(f64::from(pw) / ph);
    let ph = ph as u32;
    let panel_h = PANEL_TITLE + ph + PANEL_X_LABELS + GAP;
    let px_per_unit = f64::from(pw) / (v.x1 - v.x0);

    let drawn: usize = slabs.iter().map(|s| s.cells.len()).sum();
    let legend = legend(shown, &served, &v, hidden, total - drawn);
    let legend_h = 22 * legend.len() as u32 + MARGIN;
    let grid = (cols as u32 * panel_w, rows as u32 * panel_h);
    let (w, h) = (
        MARGIN + grid.0 + LEGEND,
        TITLE + grid.1.max(legend_h) + MARGIN,
    );
    let names = &scenario.init.vary_names;
    let name = |i: usize| names.get(i).cloned().unwrap_or(format!("d{i}"));
    let (x_desc, y_desc) = (name(0), name(1));
    let (fx, fy) = (tick_formatter(v.x1 - v.x0), tick_formatter(v.y1 - v.y0));

    // One place and size for every panel's title: the longest one's.
    let (title_x, size) = shown
        .iter()
        .map(|s| title_fit(&panel_title(scenario, s.theta), panel_w))
        .fold(
            (GAP + PANEL_Y_LABELS, 13.0_f64),
            |(x, size), (x1, size1)| (x.min(x1), size.min(size1)),
        );
    let bold = TextStyle::from((FONT, size * 1.24).into_font().style(FontStyle::Bold))
        .color(&INK)
        .pos(Pos::new(HPos::Left, VPos::Center));

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(TITLE);
        title(
            &top,
            "Init coverage: the cover proof's cells, one panel per heading slab",
        )?;
        let areas = body
            .clone()
            .shrink((MARGIN, 0), grid)
            .split_evenly((rows, cols));
        for ((slab, served), area) in shown.iter().zip(&served).zip(&areas) {
            let frame = Frame {
                x: v.x0..v.x1,
                y: v.y0..v.y1,
                margin_right: GAP,
                y_labels: PANEL_Y_LABELS,
                x_ticks: Ticks::Fixed {
                    count: 5,
                    format: &fx,
                },
                y_ticks: Ticks::Fixed {
                    count: 5,
                    format: &fy,
                },
                x_desc: &x_desc,
                y_desc: &y_desc,
            };
            let mut chart = chart_in(area, &frame, (PANEL_TITLE, GAP), PANEL_X_LABELS)?;
            let label = panel_title(scenario, slab.theta);
            area.draw_text(
                &label,
                &bold,
                (title_x as i32, (PANEL_TITLE / 2 + 2) as i32),
            )
            .map_err(|e| e.to_string())?;
            draw_cells(
                &mut chart,
                &Cells::of(slab.cells.iter().copied()),
                &v,
                7.0 / px_per_unit,
            )?;
            for s in served {
                if let Some(e) = &s.ellipse {
                    draw_ellipse(&mut chart, e, series_colour(s.id), &v)?;
                }
            }
            draw_outline(&mut chart, &outline, &v)?;
            for t in served.iter().filter_map(|s| s.traj) {
                draw_offset(&mut chart, t, &v)?;
            }
        }
        let x = (MARGIN + grid.0 + 12) as i32;
        side_legend(&body, (x, MARGIN as i32), &legend)?;
        root.present()?;
    }
    Ok(svg)
}

/// The legend of the panels: the cells, the trajectories serving the shown slabs, the shrunk
/// ellipses (clipped to `v` or not), `D`'s XY box, the offsets, and notes on the `hidden`
/// slabs and the `undrawn` cells.
fn legend(
    shown: &[Slab],
    served: &[Vec<Served>],
    v: &Rect,
    hidden: usize,
    undrawn: usize,
) -> Vec<(Mark, String)> {
    let count = |verdict: fn(&str) -> bool| {
        shown
            .iter()
            .flat_map(|s| &s.cells)
            .filter(|(c, _)| verdict(&c.verdict))
            .count()
    };
    let outside = count(|v| v == "outside");
    let unproved = count(|v| v != "covered" && v != "outside");
    let mut legend: Vec<(Mark, String)> = cell_legend(outside, unproved).into();
    let ids: BTreeSet<usize> = served.iter().flatten().map(|s| s.id).collect();
    for (i, &id) in ids.iter().enumerate() {
        if let Some(l) = legend_label("trajectory", i, id, ids.len()) {
            let c = if l.starts_with('…') {
                NEUTRAL
            } else {
                series_colour(id)
            };
            legend.push((Mark::Fill(c.mix(0.42)), l));
        }
    }
    let clipped = served.iter().flatten().filter_map(|s| s.ellipse).any(|e| {
        e.boundary(256)
            .iter()
            .any(|p| !(v.x0 <= p.0 && p.0 <= v.x1 && v.y0 <= p.1 && p.1 <= v.y1))
    });
    legend.push((
        Mark::Line(NEUTRAL, 2),
        if clipped {
            "ellipse at r₀ − ρ (clipped)".into()
        } else {
            "ellipse at r₀ − ρ".into()
        },
    ));
    legend.push((Mark::Line(INK, 2), "Init domain D (XY)".into()));
    legend.push((Mark::Dot(NEUTRAL), "nominal's offset dᵢ (XY)".into()));
    if hidden > 0 {
        legend.push((Mark::Blank, format!("… {hidden} more slabs not shown")));
    }
    if undrawn > 0 {
        legend.push((Mark::Blank, format!("{undrawn} malformed cells, not drawn")));
    }
    legend
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(lower: [f64; 3], upper: [f64; 3], trajectory: usize, rho: f64) -> CertCell {
        CertCell {
            lower: lower.to_vec(),
            upper: upper.to_vec(),
            verdict: "covered".into(),
            trajectory: Some(trajectory),
            rho: Some(rho),
        }
    }

    #[test]
    fn slabs_in_heading_order_with_their_rho() {
        let cells = vec![
            cell([0.0, 0.0, 0.1], [1.0, 1.0, 0.2], 2, 0.3),
            cell([0.0, 0.0, -0.1], [1.0, 1.0, 0.1], 1, 0.2),
            cell([0.0, 0.0, 0.1], [1.0, 1.0, 0.2], 2, 0.4),
            cell([0.0, 0.0, 0.1], [1.0, 1.0, 0.2], 3, 1.5),
            CertCell {
                lower: vec![0.0, 0.0],
                upper: vec![1.0, 1.0],
                verdict: "covered".into(),
                trajectory: Some(1),
                rho: None,
            },
        ];
        let slabs = heading_slabs(&cells).unwrap();
        assert_eq!(slabs.len(), 2);
        assert_eq!(slabs[0].theta, (-0.1, 0.1));
        assert_eq!(slabs[1].theta, (0.1, 0.2));
        assert_eq!(slabs[1].trajectories(), vec![2, 3]);
        // The larger ρ of the two cells; ρ ≥ r_0 is not drawn, nor is a bad r_0.
        assert!((slabs[1].shrink(2, 1.0).unwrap() - 0.6).abs() < 1e-15);
        assert_eq!(slabs[1].shrink(3, 1.0), None);
        assert_eq!(slabs[0].shrink(1, f64::NAN), None);
        assert_eq!(super::super::undrawn_cells(&cells), 1);
        // Without a heading interval, no slabs.
        assert!(heading_slabs(&cells[4..]).is_none());
    }
}
