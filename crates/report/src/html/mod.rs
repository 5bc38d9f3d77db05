//! The page: header with the checker's badge, summary cards, the inline figures, and the
//! trajectory, source and validation tables ([`tables`]), the figures' captions
//! ([`captions`]). Every text from the inputs goes through [`escape`].

use std::fmt::Write as _;

use playsafe_plants::{InitDomain, InputBound, InputRule, Region, Scenario};

use crate::{DisturbanceCurve, Figure, ReportInput, DISTURBANCE_FILE, FIGURE_FILES};

mod captions;
mod tables;

pub use captions::{
    caption_coverage, caption_curves, caption_disturbance, caption_radius, caption_scene,
    input_unit,
};
use captions::{disturbance_kind, with_unit};
use tables::{sources, trajectories, validation};

const CSS: &str = include_str!("../report.css");

/// The style of the section "Sampled-data certificate", added to the page only with it (a page
/// without the section is as before it existed).
const CSS_SAMPLED: &str = ".sampled { display: grid; grid-template-columns: \
minmax(min(320px, 100%), 1fr) minmax(min(520px, 100%), 2.2fr); gap: 16px; align-items: start; }\n\
.sampled .card p { font-size: 14px; margin: 12px 0 0; }\n\
.sampled .kv th { white-space: normal; }\n\
.sampled .big { font-size: 28px; }\n\
@media (max-width: 980px) { .sampled { grid-template-columns: 1fr; } }\n";

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A number with `sig` significant digits, scientific when very small or large; `—` for NaN,
/// `∞` for infinities.
pub fn num(x: f64, sig: usize) -> String {
    if x.is_nan() {
        return "—".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            "∞".into()
        } else {
            "−∞".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-3..6).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), x).replace('-', "−");
    }
    let decimals = (sig as i32 - 1 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    s.replace('-', "−")
}

/// A duration: milliseconds below 1 s, seconds otherwise.
fn duration(s: f64) -> String {
    if !s.is_finite() || s < 0.0 {
        "—".into()
    } else if s < 1.0 {
        format!("{} ms", num(s * 1e3, 3))
    } else {
        format!("{} s", num(s, 3))
    }
}

fn point(p: &[f64]) -> String {
    let parts: Vec<String> = p.iter().map(|&v| num(v, 4)).collect();
    format!("({})", parts.join(", "))
}

fn region(r: &Region) -> String {
    match r {
        Region::Disk { center, radius } => {
            format!("disk, centre {}, radius {}", point(center), num(*radius, 4))
        }
        Region::Polygon(p) => format!("convex polygon, {} vertices", p.vertices.len()),
    }
}

fn init_text(s: &Scenario) -> String {
    let names = &s.init.vary_names;
    let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| format!("d{i}"));
    match &s.init.domain {
        InitDomain::Box { lower, upper } => {
            let parts: Vec<String> = lower
                .iter()
                .zip(upper)
                .enumerate()
                .map(|(i, (a, b))| format!("{} ∈ [{}, {}]", name(i), num(*a, 4), num(*b, 4)))
                .collect();
            format!("box: {}", parts.join(", "))
        }
        InitDomain::Disk { center, radius } => {
            let n: Vec<String> = (0..center.len()).map(name).collect();
            format!(
                "disk: ‖({}) − {}‖ ≤ {}",
                n.join(", "),
                point(center),
                num(*radius, 4)
            )
        }
    }
}

/// The plant: its kind, and for the car its wheelbase and speed band.
fn plant_text(s: &Scenario) -> String {
    let kind = s.plant.plant().kind();
    match s.plant.seam().input_rule(&s.input) {
        Ok(InputRule::CarBand { car, .. }) => format!(
            "{kind} (kinematic bicycle: wheelbase {} m, speed band [{}, {}] m/s)",
            num(car.wheelbase, 4),
            num(car.speed[0], 4),
            num(car.speed[1], 4)
        ),
        _ => kind.to_string(),
    }
}

/// The input bound; the car's box names its inputs `(a, δ)` with their units.
fn input_text(s: &Scenario) -> String {
    if let Ok(InputRule::CarBand { lower, upper, .. }) = s.plant.seam().input_rule(&s.input) {
        return format!(
            "a ∈ [{}, {}] m/s², δ ∈ [{}, {}] rad",
            num(lower[0], 4),
            num(upper[0], 4),
            num(lower[1], 4),
            num(upper[1], 4)
        );
    }
    match &s.input {
        InputBound::Norm { max } => format!("‖u‖ ≤ {}", num(*max, 4)),
        InputBound::Box { lower, upper } => {
            let parts: Vec<String> = lower
                .iter()
                .zip(upper)
                .map(|(a, b)| format!("[{}, {}]", num(*a, 4), num(*b, 4)))
                .collect();
            format!("u ∈ {}", parts.join(" × "))
        }
    }
}

/// Whether a verdict says valid.
pub fn is_valid(verdict: &str) -> bool {
    let v = verdict.trim();
    v == "valid" || v.starts_with("valid:") || v.starts_with("valid ")
}

fn header(out: &mut String, input: &ReportInput) {
    let s = input.scenario;
    let ok = is_valid(input.verdict);
    let _ = write!(
        out,
        "<header class=\"top\"><div><div class=\"kicker\">playsafe · certificate report</div>\
         <h1>{}</h1><p class=\"desc\">{}</p></div>\
         <div class=\"verdict {}\"><span class=\"badge\">{}</span>\
         <div class=\"vmsg\">{}</div><div class=\"vtime\">independent checker · {}</div></div>\
         </header>",
        escape(&s.name),
        escape(s.description.trim()),
        if ok { "ok" } else { "bad" },
        if ok { "✓ valid" } else { "✗ not valid" },
        if input.verdict.trim() == "valid" {
            "every condition holds".to_string()
        } else {
            escape(input.verdict.trim())
        },
        escape(&duration(input.check_seconds)),
    );
}

fn row(out: &mut String, key: &str, value: &str) {
    let _ = write!(out, "<tr><th>{}</th><td>{}</td></tr>", escape(key), value);
}

fn cards(out: &mut String, input: &ReportInput) {
    let (c, s) = (input.certificate, input.scenario);
    let cells = &c.coverage.cells;
    let count = |v: &str| cells.iter().filter(|x| x.verdict == v).count();
    let frac = c.coverage.covered_fraction;
    let pct = if frac.is_finite() {
        (frac * 100.0).clamp(0.0, 100.0)
    } else {
        0.0
    };
    out.push_str("<section class=\"cards\">");
    let _ = write!(
        out,
        "<div class=\"card\"><h3>Coverage of Init</h3><div class=\"big\">{}&nbsp;%</div>\
         <div class=\"bar\"><span style=\"width:{pct:.2}%\"></span></div>\
         <p><span class=\"pill {}\">{}</span></p><table class=\"kv\">",
        escape(&num(frac * 100.0, 5)),
        if c.coverage.complete { "ok" } else { "bad" },
        if c.coverage.complete {
            "complete cover"
        } else {
            "incomplete cover"
        },
    );
    let slabs = crate::figures::heading_slabs(cells).map(|s| s.len());
    match slabs {
        None => row(out, "cells", &cells.len().to_string()),
        Some(n) => row(
            out,
            "cells",
            &format!(
                "{} in {n} heading {}",
                cells.len(),
                if n == 1 { "slab" } else { "slabs" }
            ),
        ),
    }
    let unproved = cells.len() - count("covered") - count("outside");
    row(
        out,
        "covered / outside / unproved",
        &format!(
            "{} / {} / <span class=\"{}\">{unproved}</span>",
            count("covered"),
            count("outside"),
            if unproved > 0 { "warn" } else { "" }
        ),
    );
    row(
        out,
        "trajectories",
        &format!(
            "{} of {} valid candidates",
            c.trajectories.len(),
            c.candidates_considered
        ),
    );
    out.push_str("</table></div>");

    out.push_str("<div class=\"card\"><h3>Scenario</h3><table class=\"kv\">");
    row(out, "name", &escape(&s.name));
    row(out, "plant", &escape(&plant_text(s)));
    row(out, "step h", &format!("{} s", num(s.h, 4)));
    row(out, "deadline T_max", &format!("{} s", num(s.t_max, 4)));
    let mut init = escape(&init_text(s));
    if let Some(n) = slabs {
        let _ = write!(
            init,
            " — over a heading: the cover is proved on {n} heading {} (DESIGN.md §2.2)",
            if n == 1 { "slab" } else { "slabs" }
        );
    }
    row(out, "Init", &init);
    row(out, "Goal", &escape(&region(&s.goal)));
    let unsafe_text = match s.unsafe_sets.len() {
        0 => "none".to_string(),
        1 => region(&s.unsafe_sets[0]),
        n => {
            let disks = s
                .unsafe_sets
                .iter()
                .filter(|r| matches!(r, Region::Disk { .. }))
                .count();
            format!("{n} sets ({disks} disks, {} polygons)", n - disks)
        }
    };
    row(out, "Unsafe", &escape(&unsafe_text));
    row(out, "input bound", &escape(&input_text(s)));
    out.push_str("</table></div>");

    out.push_str("<div class=\"card\"><h3>Certificate</h3><table class=\"kv\">");
    row(
        out,
        "file",
        &format!(
            "<code>{}</code>",
            escape(&input.cert_path.display().to_string())
        ),
    );
    row(out, "format", &escape(&c.format));
    if c.scenario.name != s.name {
        row(out, "certificate's scenario", &escape(&c.scenario.name));
    }
    row(
        out,
        "generator",
        &escape(&format!("{} {}", c.generator.program, c.generator.version)),
    );
    row(out, "options", &escape(&c.generator.options));
    row(
        out,
        "checker",
        &format!(
            "<span class=\"pill {}\">{}</span> in {}",
            if is_valid(input.verdict) { "ok" } else { "bad" },
            escape(input.verdict.trim()),
            escape(&duration(input.check_seconds))
        ),
    );
    out.push_str("</table></div></section>");
}

/// One inline figure with its caption and a link to its file.
fn figure(out: &mut String, f: &Figure) {
    let svg = f
        .svg
        .trim_start_matches("<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = write!(
        out,
        "<figure id=\"{}\">{}<figcaption>{} <a href=\"{}\">{}</a></figcaption></figure>",
        escape(f.file.trim_end_matches(".svg")),
        svg.trim(),
        f.caption,
        escape(f.file),
        escape(f.file),
    );
}

fn figures(out: &mut String, figures: &[Figure]) {
    out.push_str("<section class=\"figs\">");
    for f in figures.iter().filter(|f| f.file != DISTURBANCE_FILE) {
        figure(out, f);
    }
    if !figures.iter().any(|f| f.file == FIGURE_FILES[3]) {
        out.push_str(
            "<figure class=\"missing\"><p>No source comparison in this report: figure 4 \
             (coverage curves per source) is omitted.</p></figure>",
        );
    }
    out.push_str("</section>");
}

/// The section "Sampled-data certificate": the certified `D`, what the certificate covers, and
/// figure 5.
fn sampled(out: &mut String, s: &Scenario, curve: &DisturbanceCurve, figs: &[Figure]) {
    out.push_str(
        "<section id=\"sampled-data\"><h2>Sampled-data certificate (DESIGN.md §4.2)</h2>\
         <div class=\"sampled\"><div class=\"card\"><h3>Largest certified disturbance</h3>",
    );
    let finite = |p: &&crate::DisturbancePoint| p.disturbance.is_finite();
    let at_certified = curve.certified.and_then(|d| {
        curve
            .points
            .iter()
            .filter(finite)
            .find(|p| p.disturbance == d)
    });
    match curve.certified {
        Some(d) => {
            let _ = write!(
                out,
                "<div class=\"big\">D&nbsp;=&nbsp;{}</div>",
                with_unit(d, s)
            );
        }
        None => out.push_str(
            "<div class=\"big\">none</div><p class=\"none\">No D of the search covers Init \
             fully, not even D = 0.</p>",
        ),
    }
    out.push_str("<table class=\"kv\">");
    row(out, "runs of the search", &curve.points.len().to_string());
    let tried = curve
        .points
        .iter()
        .filter(finite)
        .map(|p| p.disturbance)
        .fold(f64::NEG_INFINITY, f64::max);
    if tried.is_finite() {
        row(out, "largest D tried", &with_unit(tried, s));
    }
    if let Some(p) = at_certified {
        row(out, "best covered radius at D", &num(p.best_radius, 4));
    }
    out.push_str("</table>");
    let _ = write!(
        out,
        "<p>It covers the loop as deployed: with the state sampled every \
         h&nbsp;=&nbsp;{}&nbsp;s, the plant input held until the next sample and any unknown \
         disturbance ‖d(t)‖&nbsp;≤&nbsp;D ({}) on the plant input at every instant, the \
         output from every initial state in Init avoids Unsafe, the input stays inside its \
         bound and the output reaches Goal before T_max.</p></div>",
        num(s.h, 4),
        disturbance_kind(s),
    );
    for f in figs.iter().filter(|f| f.file == DISTURBANCE_FILE) {
        figure(out, f);
    }
    out.push_str("</div></section>");
}

/// The whole page.
pub fn page(input: &ReportInput, figs: &[Figure]) -> String {
    let mut out =
        String::with_capacity(64 * 1024 + figs.iter().map(|f| f.svg.len()).sum::<usize>());
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>playsafe report — {}</title><style>{CSS}{}</style></head><body><main>",
        escape(&input.scenario.name),
        if input.disturbance.is_some() {
            CSS_SAMPLED
        } else {
            ""
        },
    );
    header(&mut out, input);
    cards(&mut out, input);
    figures(&mut out, figs);
    trajectories(&mut out, input.certificate);
    sources(&mut out, input.sources);
    validation(&mut out, input.validation);
    if let Some(curve) = input.disturbance {
        sampled(&mut out, input.scenario, curve, figs);
    }
    let _ = writeln!(
        out,
        "<footer>Written by playsafe-report {} · self-contained: no script, no network.\
         </footer></main></body></html>",
        env!("CARGO_PKG_VERSION")
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_and_numbers() {
        assert_eq!(
            escape("<script>alert('x') & \"y\"</script>"),
            "&lt;script&gt;alert(&#39;x&#39;) &amp; &quot;y&quot;&lt;/script&gt;"
        );
        assert_eq!(num(0.3194681746285015, 4), "0.3195");
        assert_eq!(num(1.0, 4), "1");
        assert_eq!(num(-2.5, 3), "−2.5");
        assert_eq!(num(1.5e-9, 3), "1.50e−9");
        assert_eq!(num(f64::INFINITY, 3), "∞");
        assert_eq!(num(f64::NAN, 3), "—");
        assert_eq!(num(123456.0, 3), "123456");
        assert!(is_valid("valid") && !is_valid("invalid: trajectory 0") && !is_valid(""));
    }
}
