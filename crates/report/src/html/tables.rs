//! The page's tables: the trajectories (over a heading with every entry of their offsets,
//! DESIGN.md §2 "Init over a heading"), the sources, and the closed-loop validation.

use std::fmt::Write as _;

use playsafe_certify::closed_loop::Summary;
use playsafe_certify::compare::SourceStats;
use playsafe_certify::Certificate;

use super::{duration, escape, num, point, row};
use crate::geom::{colour_hex, covered_radius};

/// The trajectory table. For an Init over a heading (or any offset that is not a point of
/// the plane) it lists every entry of each offset `d_i`, e.g. `(X_i, Y_i, θ_i)`, which
/// figure 2 can only show in part (DESIGN.md §2 "Init over a heading").
pub(super) fn trajectories(out: &mut String, c: &Certificate) {
    let heading = crate::figures::heading_slabs(&c.coverage.cells).is_some();
    let offsets = heading || c.trajectories.iter().any(|t| t.init_offset.len() != 2);
    let _ = write!(
        out,
        "<section><h2>Trajectories</h2><div class=\"scroll\"><table class=\"grid\"><thead><tr>\
         <th>id</th><th>source</th><th>file # episode</th>{}<th>α (1/s)</th><th>r₀</th>\
         <th>σ<sub>y</sub></th><th>σ<sub>u</sub></th><th>covered radius</th>\
         <th>goal step</th><th>goal time</th></tr></thead><tbody>",
        if offsets {
            "<th>offset d<sub>i</sub></th>"
        } else {
            ""
        },
    );
    for t in &c.trajectories {
        let radius = covered_radius(&t.ellipse).map_or("—".into(), |r| num(r, 4));
        let offset = if offsets {
            format!(
                "<td style=\"white-space:nowrap\">{}</td>",
                escape(&point(&t.init_offset))
            )
        } else {
            String::new()
        };
        let _ = write!(
            out,
            "<tr><td><span class=\"sw\" style=\"background:{}\"></span>{}</td>\
             <td><span class=\"kind\">{}</span> {}</td><td><code>{}</code> # {}</td>{offset}\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} s</td></tr>",
            colour_hex(t.id),
            t.id,
            escape(&t.source.kind),
            escape(&t.source.name),
            escape(&t.source.file),
            t.source.episode,
            num(t.alpha, 4),
            num(t.r0, 6),
            num(t.sigma_y, 4),
            num(t.sigma_u, 4),
            radius,
            t.goal_step,
            num(t.goal_step as f64 * c.scenario.h, 4),
        );
    }
    if c.trajectories.is_empty() {
        let _ = write!(
            out,
            "<tr><td colspan=\"{}\" class=\"none\">no trajectories</td></tr>",
            if offsets { 11 } else { 10 }
        );
    }
    out.push_str(
        "</tbody></table></div><p class=\"note\">Covered radius: the smallest semi-axis \
         1/√λ<sub>max</sub>(M) of the covered ellipse of Init offsets.",
    );
    if heading {
        out.push_str(
            " Over a heading, that of the XY ellipse at the trajectory's own heading θ<sub>i</sub> \
             (ρ = 0); on a heading slab the ellipse is shrunk to r<sub>0</sub> − ρ, its radius times \
             (r<sub>0</sub> − ρ)/r<sub>0</sub> (DESIGN.md §2 “Init over a heading”). \
             Offset d<sub>i</sub> = (X<sub>i</sub>, Y<sub>i</sub>, θ<sub>i</sub>).",
        );
    }
    out.push_str("</p></section>");
}

/// Plays needed with blending (DESIGN.md §2.3), with the blends they took.
fn blended(s: &SourceStats) -> String {
    let Some(b) = &s.blended else {
        return "— (not measured: an Init over a heading, or no valid play)".into();
    };
    match b
        .needed
        .and_then(|n| b.points.iter().find(|p| p.plays == n))
    {
        Some(p) => format!(
            "{} (+ {} blend{})",
            p.plays,
            p.blends,
            if p.blends == 1 { "" } else { "s" }
        ),
        None => format!(
            "more than {} ({}&nbsp;% with all)",
            b.points.last().map_or(0, |p| p.plays),
            num(100.0 * b.points.last().map_or(0.0, |p| p.covered), 4)
        ),
    }
}

pub(super) fn sources(out: &mut String, sources: &[SourceStats]) {
    out.push_str("<section><h2>Sources</h2>");
    if sources.is_empty() {
        out.push_str("<p class=\"none\">No source comparison was run.</p></section>");
        return;
    }
    out.push_str(
        "<div class=\"scroll\"><table class=\"grid\"><thead><tr><th>source</th>\
         <th>episodes</th><th>empty</th><th>valid</th><th>covered radius: median (min – max)</th>\
         <th>α median</th><th>trajectories for full cover</th>\
         <th>plays for full cover with blending</th><th>time</th></tr></thead><tbody>",
    );
    for (i, s) in sources.iter().enumerate() {
        let q = |v: &[f64], p: f64| SourceStats::quantile(v, p).map_or("—".into(), |x| num(x, 4));
        let radius = if s.radii.is_empty() {
            "—".to_string()
        } else {
            format!(
                "{} ({} – {})",
                q(&s.radii, 0.5),
                q(&s.radii, 0.0),
                q(&s.radii, 1.0)
            )
        };
        let _ = write!(
            out,
            "<tr><td><span class=\"sw\" style=\"background:{}\"></span>{}</td><td>{}</td>\
             <td>{}</td><td>{} ({}&nbsp;%)</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            colour_hex(i),
            escape(&s.label),
            s.episodes,
            s.empty,
            s.valid,
            num(s.valid_fraction() * 100.0, 3),
            radius,
            q(&s.alphas, 0.5),
            s.needed.map_or("—".into(), |n| n.to_string()),
            blended(s),
            escape(&duration(s.seconds)),
        );
    }
    out.push_str("</tbody></table></div>");
    if sources.iter().any(|s| s.empty > 0) {
        out.push_str(
            "<p class=\"note\">Empty: episodes without a step (a session opened and closed \
             without playing), skipped: not among the episodes, not in the valid fraction.</p>",
        );
    }
    out.push_str("</section>");
}

pub(super) fn validation(out: &mut String, v: Option<&Summary>) {
    out.push_str("<section><h2>Closed-loop validation</h2>");
    let Some(v) = v else {
        out.push_str("<p class=\"none\">No closed-loop validation was run.</p></section>");
        return;
    };
    out.push_str(
        "<p class=\"note\">The certified controller flown on the nonlinear plant (RK4) from \
         sampled initial states: corners, boundary, adversarial points on the covered \
         ellipses, uniform.</p><table class=\"kv wide\">",
    );
    row(out, "runs", &v.runs.to_string());
    row(
        out,
        "violations",
        &format!(
            "<span class=\"pill {}\">{}</span>",
            if v.violations > 0 { "bad" } else { "ok" },
            v.violations
        ),
    );
    row(
        out,
        "min clearance to Unsafe",
        &format!("{} m", num(v.min_clearance, 4)),
    );
    row(out, "min input margin", &num(v.min_input_margin, 4));
    let goal = v.goal_time.map_or("— (no run reached Goal)".into(), |g| {
        format!(
            "{} / {} / {} / {} s",
            num(g[0], 4),
            num(g[1], 4),
            num(g[2], 4),
            num(g[3], 4)
        )
    });
    row(out, "time to Goal: min / median / p90 / max", &goal);
    let zd = v.zero_dynamics.map_or("— (none)".into(), |(a, b)| {
        format!("[{}, {}] rad", num(a, 4), num(b, 4))
    });
    row(out, "zero-dynamics range", &zd);
    out.push_str("</table></section>");
}
