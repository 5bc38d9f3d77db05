//! # playsafe-report
//!
//! The static HTML report of a certificate (issue 9): one self-contained `index.html` —
//! inline CSS, the figures as inline `<svg>` elements, no script, no network — plus each
//! figure as its own `.svg` file beside it.
//!
//! Figures (drawn with plotters' SVG backend):
//!
//! 1. `scene.svg` — the output plane (like the paper's Fig. 5): Unsafe (red), Goal (green),
//!    Init's output image, each certified trajectory's nominal output path `C q*_k` and its
//!    output tube, the union of the disks of radius `r_k σ_y`, `r_k = r_0 e^{−α k h}`
//!    (DESIGN.md §2), around the nominal outputs; for the car, its body every second along
//!    each nominal, pointed along the heading `θ` of `Ξ(q*_k)`;
//! 2. `coverage.svg` — the cover proof (DESIGN.md §2.2) in Init-offset coordinates: cells by
//!    serving trajectory, outside `D` grey, unproved red and hatched, covered ellipses, `D`;
//!    for an Init over a heading (DESIGN.md §2 "Init over a heading") one panel per heading
//!    slab (§2.2 "Heading slabs", at most 16), with each serving trajectory's ellipse shrunk to
//!    `r_0 − ρ`. Malformed cells are not drawn (the page counts them);
//! 3. `radius.svg` — `r_k σ_y` against `t = k h` up to each goal step;
//! 4. `curves.svg` — the sources' coverage curves ([`SourceStats::curve`]); omitted, with a
//!    note in the page, when there are no sources;
//! 5. `disturbance.svg` — only with a [`DisturbanceCurve`] (`playsafe demo`): the best covered
//!    radius and the covered fraction of Init against the disturbance bound `D` of the
//!    sampled-data certificate's search (DESIGN.md §4.2), with the certified `D` marked; it
//!    has its own section of the page, "Sampled-data certificate".
//!
//! Tables: the scenario, the checker's verdict (a badge) and time, coverage, the
//! trajectories, the sources, and the closed-loop validation summary when there is one.
//! Every text is HTML-escaped.

mod figures;
pub mod geom;
mod html;

use std::path::{Path, PathBuf};

use playsafe_certify::closed_loop::Summary;
use playsafe_certify::compare::SourceStats;
use playsafe_certify::Certificate;
use playsafe_plants::Scenario;

/// What a report is made of.
#[derive(Clone, Copy, Debug)]
pub struct ReportInput<'a> {
    /// The certificate.
    pub certificate: &'a Certificate,
    /// Where the certificate was read from (shown in the report).
    pub cert_path: &'a Path,
    /// The scenario (its sets are drawn; its plant gives the output map `C`).
    pub scenario: &'a Scenario,
    /// The independent checker's verdict: `valid`, or `invalid: …`.
    pub verdict: &'a str,
    /// How long the check took (s).
    pub check_seconds: f64,
    /// Coverage curves per source (may be empty: figure 4 is then omitted).
    pub sources: &'a [SourceStats],
    /// The closed-loop validation, when one was run.
    pub validation: Option<&'a Summary>,
    /// The sampled-data certificate's disturbance search (DESIGN.md §4.2), when one was run:
    /// figure 5 and the page's section "Sampled-data certificate". `None`: neither is there
    /// and the page is as without this field.
    pub disturbance: Option<&'a DisturbanceCurve>,
}

/// The search for the largest disturbance bound `D` of a sampled-data certificate
/// (`playsafe certify --max-disturbance`, DESIGN.md §4.2): every certification run of the
/// search and the certified `D`.
///
/// A sampled-data certificate covers the loop that is deployed (DESIGN.md §4.2): the state
/// sampled every `h`, the plant input held until the next sample, and an unknown
/// disturbance `‖δ_d(t)‖ ≤ D` added to the plant input, in the plant's input units (a force
/// in N on the rigid object, an acceleration in m/s² on the point mass).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DisturbanceCurve {
    /// The certified `D`: the largest `D` of the search whose certificate covers Init fully
    /// (to the search's tolerance). `None` when no `D` was certified.
    pub certified: Option<f64>,
    /// One point per certification run, in any order (the figure sorts them by `D`).
    pub points: Vec<DisturbancePoint>,
}

impl DisturbanceCurve {
    /// The curve of the search's runs `(D, covered fraction, best covered radius)` (the
    /// `curve` of `max_disturbance`), sorted by `D`, with the certified `D`.
    pub fn from_runs(certified: Option<f64>, runs: &[(f64, f64, f64)]) -> Self {
        let mut points: Vec<DisturbancePoint> = runs
            .iter()
            .map(
                |&(disturbance, covered_fraction, best_radius)| DisturbancePoint {
                    disturbance,
                    covered_fraction,
                    best_radius,
                },
            )
            .collect();
        points.sort_by(|a, b| a.disturbance.total_cmp(&b.disturbance));
        Self { certified, points }
    }
}

/// One certification run of the disturbance search (DESIGN.md §4.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisturbancePoint {
    /// The disturbance bound `D` of the run, in the plant's input units.
    pub disturbance: f64,
    /// The certified covered fraction of Init at this `D` (1: Init fully covered).
    pub covered_fraction: f64,
    /// The radius of the largest disk of Init offsets one sampled tube covers at this `D`
    /// (`√τ r_0`, the best over all tubes of the run).
    pub best_radius: f64,
}

/// Why a report could not be written; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The output folder could not be created.
    #[error("{}: cannot create the report folder: {source}", .dir.display())]
    CreateDir {
        /// The folder.
        dir: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A file could not be written (or a stale figure not removed).
    #[error("{}: cannot write: {source}", .file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A report file could not be written (the error names it).
    #[error(transparent)]
    Output(playsafe_output::OutputError),
    /// plotters failed to draw a figure.
    #[error("{}: cannot draw the figure: {message}", .file.display())]
    Plot {
        /// The figure's file.
        file: PathBuf,
        /// plotters' message.
        message: String,
    },
}

/// One drawn figure.
pub(crate) struct Figure {
    /// File name in the output folder, e.g. `scene.svg`.
    pub file: &'static str,
    /// Caption in the page (HTML, already escaped).
    pub caption: String,
    /// The SVG text.
    pub svg: String,
}

/// The figure file names, in page order.
pub const FIGURE_FILES: [&str; 4] = ["scene.svg", "coverage.svg", "radius.svg", "curves.svg"];

/// The file name of figure 5, the disturbance search (only with [`ReportInput::disturbance`]).
pub const DISTURBANCE_FILE: &str = "disturbance.svg";

/// Writes the report into `out_dir` (created if needed): `index.html` and the figures'
/// `.svg` files. Returns the path of `index.html`.
pub fn write_report(input: &ReportInput, out_dir: &Path) -> Result<PathBuf, ReportError> {
    std::fs::create_dir_all(out_dir).map_err(|source| ReportError::CreateDir {
        dir: out_dir.to_path_buf(),
        source,
    })?;
    let figures = draw_figures(input, out_dir)?;
    for f in &figures {
        write(&out_dir.join(f.file), &f.svg)?;
    }
    // A figure this report does not have must not linger from an earlier one.
    for name in FIGURE_FILES.into_iter().chain([DISTURBANCE_FILE]) {
        let path = out_dir.join(name);
        if !figures.iter().any(|f| f.file == name) && path.exists() {
            std::fs::remove_file(&path).map_err(|source| ReportError::Write {
                file: path.clone(),
                source,
            })?;
        }
    }
    let index = out_dir.join("index.html");
    write(&index, &html::page(input, &figures))?;
    Ok(index)
}

/// The car's heading `θ_k` along each trajectory's nominal up to its goal step, as figure 1
/// draws it (the `θ` of `Ξ(q*_k)`); an empty list per trajectory for the other plants.
pub fn trajectory_headings(certificate: &Certificate, scenario: &Scenario) -> Vec<Vec<f64>> {
    geom::trajectory_views(certificate, scenario)
        .into_iter()
        .map(|t| t.headings)
        .collect()
}

/// Every report file goes through the safe output path (unique temporary, fsync, rename; a
/// link, FIFO or device in the report folder is refused, not written through).
fn write(path: &Path, text: &str) -> Result<(), ReportError> {
    playsafe_output::write_bytes(path, text.as_bytes(), playsafe_output::Replace::Regular)
        .map_err(ReportError::Output)
}

fn draw_figures(input: &ReportInput, out_dir: &Path) -> Result<Vec<Figure>, ReportError> {
    let trajs = geom::trajectory_views(input.certificate, input.scenario);
    let plot = |file: &'static str| {
        move |e: Box<dyn std::error::Error>| ReportError::Plot {
            file: out_dir.join(file),
            message: e.to_string(),
        }
    };
    let mut out = vec![
        Figure {
            file: FIGURE_FILES[0],
            caption: html::caption_scene(input.scenario),
            svg: figures::scene(input.scenario, &trajs).map_err(plot(FIGURE_FILES[0]))?,
        },
        Figure {
            file: FIGURE_FILES[1],
            caption: html::caption_coverage(input.certificate),
            svg: figures::coverage_map(input.scenario, &input.certificate.coverage.cells, &trajs)
                .map_err(plot(FIGURE_FILES[1]))?,
        },
        Figure {
            file: FIGURE_FILES[2],
            caption: html::caption_radius(),
            svg: figures::tube_radii(&trajs, &input.scenario.goal)
                .map_err(plot(FIGURE_FILES[2]))?,
        },
    ];
    if !input.sources.is_empty() {
        out.push(Figure {
            file: FIGURE_FILES[3],
            caption: html::caption_curves(),
            svg: figures::coverage_curves(input.sources).map_err(plot(FIGURE_FILES[3]))?,
        });
    }
    if let Some(curve) = input.disturbance {
        out.push(Figure {
            file: DISTURBANCE_FILE,
            caption: html::caption_disturbance(input.scenario),
            svg: figures::disturbance_curve(curve, html::input_unit(input.scenario))
                .map_err(plot(DISTURBANCE_FILE))?,
        });
    }
    Ok(out)
}
