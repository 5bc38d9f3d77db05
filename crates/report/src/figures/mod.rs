//! The report's figures, drawn with plotters' SVG backend into strings.
//!
//! plotters draws element by element and has no groups; a translucent band made of many
//! circles would darken where they overlap. So the circles of one tube are drawn opaque
//! between two marker texts, and [`group`] then replaces the markers by `<g opacity=…>` and
//! `</g>`: the union is shaded once.

mod charts;
pub(crate) mod coverage;
mod disturbance;
mod scene;

pub use charts::{coverage_curves, tube_radii};
pub use coverage::{coverage_map, heading_slabs, undrawn_cells, MAX_PANELS};
pub use disturbance::disturbance_curve;
pub use scene::{scene, CAR_EVERY, CAR_MIN_PX};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// What a figure function returns.
pub type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// The font of every text.
pub const FONT: &str = "sans-serif";
/// Text colour.
pub const INK: RGBColor = RGBColor(40, 44, 52);
/// Unsafe sets.
pub const UNSAFE: RGBColor = RGBColor(212, 61, 61);
/// The Goal set.
pub const GOAL: RGBColor = RGBColor(46, 157, 74);
/// Init and other neutral marks.
pub const NEUTRAL: RGBColor = RGBColor(90, 96, 110);

/// The RGB colour of trajectory (or source) `i`.
pub fn series_colour(i: usize) -> RGBColor {
    let (r, g, b) = crate::geom::colour(i);
    RGBColor(r, g, b)
}

/// A text style of `size` pixels in colour `c` (plotters' SVG backend writes
/// `font-size = size / 1.24`; this undoes that).
pub fn text(size: u32, c: RGBColor) -> TextStyle<'static> {
    let mut style = TextStyle::from((FONT, f64::from(size) * 1.24));
    style.color = c.to_backend_color();
    style
}

/// Draws the figure title at the top left of `area`.
pub fn title<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    s: &str,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let style = TextStyle::from((FONT, 16.0 * 1.24).into_font().style(FontStyle::Bold))
        .color(&INK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    area.draw_text(s, &style, (16, 17))
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// A chart's plot area in data coordinates `f64 × f64`.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// How the ticks of one axis of a [`Frame`] are labelled.
#[derive(Clone, Copy)]
pub enum Ticks<'f> {
    /// plotters' own tick count, written by [`tick_formatter`] for the axis' range.
    Auto,
    /// `count` ticks, written by `format`.
    Fixed {
        /// The number of ticks plotters aims at.
        count: usize,
        /// The tick label of a value.
        format: &'f dyn Fn(&f64) -> String,
    },
}

/// What differs between the frames [`chart`] draws.
pub struct Frame<'f> {
    /// The data range of the x axis.
    pub x: std::ops::Range<f64>,
    /// The data range of the y axis.
    pub y: std::ops::Range<f64>,
    /// Pixels right of the plot area: the outer margin, plus any legend band beside the plot.
    pub margin_right: u32,
    /// Width of the tick label area left of the plot (pixels).
    pub y_labels: u32,
    /// The x axis' ticks.
    pub x_ticks: Ticks<'f>,
    /// The y axis' ticks.
    pub y_ticks: Ticks<'f>,
    /// The x axis' title.
    pub x_desc: &'f str,
    /// The y axis' title.
    pub y_desc: &'f str,
}

/// The frame every figure is drawn in: the chart of `frame` on `body` (outer margin
/// [`MARGIN`](crate::geom::MARGIN), `frame.margin_right` on the right, a bottom tick label area
/// of [`X_LABELS`](crate::geom::X_LABELS)) with its grid (one light line between bold ones),
/// axes, tick labels and axis titles drawn; the figure's content goes on the returned chart.
pub fn chart<'a, DB: DrawingBackend>(
    body: &'a DrawingArea<DB, plotters::coord::Shift>,
    frame: &Frame<'_>,
) -> DrawResult<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let m = crate::geom::MARGIN;
    chart_in(body, frame, (m, m), crate::geom::X_LABELS)
}

/// [`chart`] with other outer margins, `(top, left and bottom)`, and another height of the
/// bottom tick label area: the panels of a small-multiples figure (figure 2 over a heading).
pub fn chart_in<'a, DB: DrawingBackend>(
    body: &'a DrawingArea<DB, plotters::coord::Shift>,
    frame: &Frame<'_>,
    (top, margin): (u32, u32),
    x_labels: u32,
) -> DrawResult<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(body)
        .margin(margin)
        .margin_top(top)
        .margin_right(frame.margin_right)
        .x_label_area_size(x_labels)
        .y_label_area_size(frame.y_labels)
        .build_cartesian_2d(frame.x.clone(), frame.y.clone())?;
    let fx = tick_formatter(frame.x.end - frame.x.start);
    let fy = tick_formatter(frame.y.end - frame.y.start);
    let mut mesh = chart.configure_mesh();
    mesh.max_light_lines(1)
        .light_line_style(RGBColor(244, 245, 247))
        .bold_line_style(RGBColor(226, 229, 234))
        .axis_style(RGBColor(150, 155, 165))
        .label_style(text(13, INK))
        .axis_desc_style(text(14, INK))
        .x_desc(frame.x_desc)
        .y_desc(frame.y_desc);
    match frame.x_ticks {
        Ticks::Auto => mesh.x_label_formatter(&fx),
        Ticks::Fixed { count, format } => mesh.x_labels(count).x_label_formatter(format),
    };
    match frame.y_ticks {
        Ticks::Auto => mesh.y_label_formatter(&fy),
        Ticks::Fixed { count, format } => mesh.y_labels(count).y_label_formatter(format),
    };
    mesh.draw()?;
    Ok(chart)
}

/// A legend swatch.
pub enum Mark {
    /// A filled square.
    Fill(RGBAColor),
    /// A filled square, hatched.
    Hatched(RGBAColor, RGBColor),
    /// A line.
    Line(RGBColor, u32),
    /// A dot.
    Dot(RGBColor),
    /// A ring (an unfilled dot).
    Ring(RGBColor),
    /// No swatch: a note in the legend.
    Blank,
}

/// Draws a legend at pixel `(x, y)` of `area` (for legends beside the plot: plotters clamps
/// its own legends into the plotting area).
pub fn side_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    (x, y): (i32, i32),
    entries: &[(Mark, String)],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let label = text(13, INK).pos(Pos::new(HPos::Left, VPos::Center));
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    for (i, (mark, s)) in entries.iter().enumerate() {
        let yc = y + 9 + 22 * i as i32;
        let square = [(x, yc - 7), (x + 18, yc + 7)];
        match mark {
            Mark::Fill(c) => area
                .draw(&Rectangle::new(square, c.filled()))
                .map_err(err)?,
            Mark::Hatched(c, line) => {
                area.draw(&Rectangle::new(square, c.filled()))
                    .map_err(err)?;
                for d in [0, 7, 14] {
                    let (x0, y0) = (x + d, yc + 7);
                    let len = 14.min(18 - d);
                    let seg = vec![(x0, y0), (x0 + len, y0 - len)];
                    area.draw(&PathElement::new(seg, line.stroke_width(1)))
                        .map_err(err)?;
                }
            }
            Mark::Line(c, w) => area
                .draw(&PathElement::new(
                    vec![(x, yc), (x + 18, yc)],
                    c.stroke_width(*w),
                ))
                .map_err(err)?,
            Mark::Dot(c) => area
                .draw(&Circle::new((x + 9, yc), 5, c.filled()))
                .map_err(err)?,
            Mark::Ring(c) => area
                .draw(&Circle::new((x + 9, yc), 5, c.stroke_width(2)))
                .map_err(err)?,
            Mark::Blank => {}
        }
        area.draw(&Text::new(s.clone(), (x + 26, yc), label.clone()))
            .map_err(err)?;
    }
    Ok(())
}

/// Legend entries are limited to this many series; the last entry then says how many more.
pub const MAX_LEGEND: usize = 8;

/// The legend label of series number `i` (named `{what} {id}`) among `n`, or `None` past
/// [`MAX_LEGEND`].
pub fn legend_label(what: &str, i: usize, id: usize, n: usize) -> Option<String> {
    match i.cmp(&(MAX_LEGEND - 1)) {
        std::cmp::Ordering::Less => Some(format!("{what} {id}")),
        std::cmp::Ordering::Equal if n > MAX_LEGEND => Some(format!("… {} more", n - i)),
        std::cmp::Ordering::Equal => Some(format!("{what} {id}")),
        std::cmp::Ordering::Greater => None,
    }
}

/// Tick labels for an axis spanning `range`: enough decimals for the ticks, no `-0`.
pub fn tick_formatter(range: f64) -> impl Fn(&f64) -> String {
    let decimals = if range.is_finite() && range > 0.0 {
        (2.0 - range.log10().floor()).clamp(0.0, 8.0) as usize
    } else {
        2
    };
    move |v: &f64| {
        if v.abs() < range * 1e-9 {
            return "0".into();
        }
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        s.replace('-', "−")
    }
}

/// The marker text that [`group`] turns into `<g …>` (`begin`) or `</g>` (end).
pub fn marker(name: &str, begin: bool) -> String {
    format!(
        "PLAYSAFEGROUP-{}-{name}-",
        if begin { "BEGIN" } else { "END" }
    )
}

/// Replaces the marker texts of group `name` by `<g {attrs}>` … `</g>`.
pub fn group(svg: &mut String, name: &str, attrs: &str) {
    for (begin, with) in [(true, format!("<g {attrs}>")), (false, "</g>".to_string())] {
        let m = marker(name, begin);
        let Some(at) = svg.find(&m) else {
            continue;
        };
        let Some(start) = svg[..at].rfind("<text") else {
            continue;
        };
        let Some(end) = svg[at..].find("</text>").map(|e| at + e + "</text>".len()) else {
            continue;
        };
        svg.replace_range(start..end, &with);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_become_groups() {
        let mut s = format!(
            "<svg><text x=\"1\">\n{}\n</text>\n<circle/><text y=\"2\">{}</text></svg>",
            marker("t0", true),
            marker("t0", false)
        );
        group(&mut s, "t0", "opacity=\"0.3\"");
        assert_eq!(s, "<svg><g opacity=\"0.3\">\n<circle/></g></svg>");
    }
}
