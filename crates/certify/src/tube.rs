//! Tubing (DESIGN.md §2, §2.1): one episode → a validated nominal with its tube (the SDP with
//! the α search), its claimed initial radius and its covered ellipse of Init offsets; or the
//! first reason it cannot be certified. The bottom of certify's DAG: the survey, the
//! in-memory cover of the game and the pipeline are built on [`Certifier`].

use nalgebra::DMatrix;
use playsafe_coverage::{BoxDomain, CoverSettings, Domain, Ellipse, Ellipsoid};
use playsafe_flat::{LinearCore, Zoh};
use playsafe_lmi::{best_tube, AlphaSearch, Tube};
use playsafe_plants::{InitDomain, Scenario};

use crate::band::{coordinate_gains, Band, Conditioning, TubeBounds};
use crate::error::CertifyError;
use crate::format::{CertSampledTube, CertSource};
use crate::heading::HeadingInit;
use crate::sampled::{GridFlows, SampledSpec};
use crate::validate::{offset_map, validate, Candidate};

/// The initial radius written to certificates: the SDP normalises `r_0 = 1`; the certificate
/// claims a relative `10⁻⁶` less, a margin for exact re-checking.
pub const R0: f64 = 1.0 - 1e-6;

/// Options of a certification run.
#[derive(Clone, Debug, Default)]
pub struct CertifyOptions {
    /// The α search (`fixed: Some(0.0)` reproduces the paper's non-increasing tubes).
    pub alpha: AlphaSearch,
    /// The cover proof's settings.
    pub cover: CoverSettings,
    /// A robust sampled-data certificate for this loop (DESIGN.md §4.2) instead of the
    /// continuous-time one.
    pub sampled: Option<SampledSpec>,
    /// The dataset root (DESIGN.md §4.1). With `Some(root)` the survey names every dataset
    /// file relative to it ([`crate::format::source_file`]; a file outside it is an error)
    /// and opens a named file again as `root/name`; with `None` files are named as given.
    pub data_root: Option<std::path::PathBuf>,
    /// How much a dataset file may make the reader hold (`playsafe_dataset::ReadLimits`:
    /// record, episode, file); the CLI takes them from `PLAYSAFE_MAX_*_BYTES`.
    pub read_limits: playsafe_dataset::ReadLimits,
}

/// A nominal that was offered but not used, with the reason.
#[derive(Clone, Debug)]
pub struct Rejected {
    /// `file#episode`.
    pub episode: String,
    /// The first reason.
    pub reason: String,
}

/// The certification domain `D` of a scenario's Init.
pub fn domain(scenario: &Scenario) -> Result<Domain, CertifyError> {
    if scenario.init.dim() != 2 {
        return Err(CertifyError::InitDimension {
            dim: scenario.init.dim(),
        });
    }
    Ok(match &scenario.init.domain {
        InitDomain::Box { lower, upper } => Domain::Box {
            lower: [lower[0], lower[1]],
            upper: [upper[0], upper[1]],
        },
        InitDomain::Disk { center, radius } => Domain::Disk {
            center: [center[0], center[1]],
            radius: *radius,
        },
    })
}

/// Whether the scenario's Init has a suggestion for the next start (DESIGN.md §2.2
/// "Suggestions in p dimensions"): a 2-D Init and a box Init in `p ≥ 3` dimensions have one
/// ([`crate::Report::suggestion`]); an Init over a heading does not
/// ([`CertifyError::NoSuggestion`]), nor does a disk in `p ≥ 3` dimensions.
pub fn suggestable(scenario: &Scenario) -> Result<(), CertifyError> {
    if domain(scenario).is_ok() || box_domain(scenario)?.is_some() {
        return Ok(());
    }
    Err(CertifyError::NoSuggestion {
        vary: scenario.init.vary_names.join(", "),
    })
}

/// The certification domain of an Init in `p ≥ 3` dimensions (DESIGN.md §2 "Init in p
/// dimensions"): its box; `None` for a 2-D Init or an Init over a heading (their own covers),
/// an error for a disk in `p ≥ 3` dimensions.
pub fn box_domain(scenario: &Scenario) -> Result<Option<BoxDomain>, CertifyError> {
    let init = &scenario.init;
    if init.dim() < 3
        || crate::heading::HeadingInit::of(scenario)
            .map_err(CertifyError::OffsetMap)?
            .is_some()
    {
        return Ok(None);
    }
    match &init.domain {
        InitDomain::Box { lower, upper } => Ok(Some(BoxDomain {
            lower: lower.clone(),
            upper: upper.clone(),
        })),
        InitDomain::Disk { .. } => Err(CertifyError::OffsetMap(format!(
            "Init varies {} coordinates over a disk; a disk Init is 2-D only: state a box (DESIGN.md §2 \"Init in p dimensions\")",
            init.dim()
        ))),
    }
}

/// One validated nominal with its tube.
#[derive(Clone, Debug)]
pub struct Tubed {
    /// The nominal.
    pub candidate: Candidate,
    /// Its tube.
    pub tube: Tube,
    /// The goal step for the tube's α.
    pub goal_step: usize,
    /// The initial radius `r_0` claimed: [`R0`], or less where a flat plant's input band
    /// binds over the tube ([`crate::band::largest_r0`]).
    pub r0: f64,
    /// Per-coordinate gains `σ_q` (flat plants with an input band only, else empty).
    pub sigma_q: Vec<f64>,
    /// The covered ellipse of Init offsets, `{d : ‖Π (d − d_i)‖_P ≤ r_0}` (for an Init in
    /// `p ≥ 3` dimensions, its block in the first two varied coordinates).
    pub ellipse: Ellipse,
    /// For an Init in `p ≥ 3` dimensions (DESIGN.md §2 "Init in p dimensions"), the whole
    /// covered ellipsoid (`m = ΠᵀPΠ / r_0²`, `p × p`); `None` otherwise.
    pub ellipsoid: Option<Ellipsoid>,
    /// The sampled tube's constants (DESIGN.md §4.2) when certifying a sampled loop.
    pub sampled: Option<CertSampledTube>,
}

/// Validates one episode and synthesises its tube (DESIGN.md §2, §2.1): what the survey does for
/// every episode, and what the game does live for each finished one.
pub struct Certifier<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its linear core.
    pub core: LinearCore,
    /// The ZOH flow of one step `h`.
    pub zoh: Zoh,
    /// The offset map `Π`.
    pub pi: DMatrix<f64>,
    /// The α search and cover settings.
    pub options: &'a CertifyOptions,
    /// The flows of the `μ` grid of a sampled certificate (DESIGN.md §4.2), once per scenario.
    pub flows: Option<GridFlows>,
    /// The heading of an Init over a heading (DESIGN.md §2).
    pub heading: Option<HeadingInit>,
}

impl<'a> Certifier<'a> {
    /// The certifier of `scenario`; an error if its Init offsets do not map linearly to the core.
    pub fn new(scenario: &'a Scenario, options: &'a CertifyOptions) -> Result<Self, CertifyError> {
        let core = LinearCore::for_plant(&scenario.plant);
        let zoh = Zoh::new(&core, scenario.h);
        let pi = offset_map(scenario).map_err(CertifyError::OffsetMap)?;
        let heading = HeadingInit::of(scenario).map_err(CertifyError::OffsetMap)?;
        let flows = match &options.sampled {
            Some(spec) => {
                crate::sampled::refuse(scenario, spec).map_err(CertifyError::Sampled)?;
                Some(GridFlows::new(&core, scenario.h, spec.grid))
            }
            None => None,
        };
        Ok(Self {
            scenario,
            core,
            zoh,
            pi,
            options,
            flows,
            heading,
        })
    }

    /// The tube of one episode, or the first reason it has none.
    pub fn tube(
        &self,
        episode: &playsafe_dataset::Episode,
        source: CertSource,
    ) -> Result<Tubed, Rejected> {
        let (scenario, core, zoh, pi, options) =
            (self.scenario, &self.core, &self.zoh, &self.pi, self.options);
        let label = format!("{}#{}", source.file, source.episode);
        let reject = |reason: String| Rejected {
            episode: label.clone(),
            reason,
        };
        let cand = validate(scenario, core, zoh, episode, source).map_err(reject)?;
        if let (Some(spec), Some(flows)) = (&options.sampled, &self.flows) {
            return sampled_tube(scenario, core, zoh, pi, flows, cand, spec).map_err(reject);
        }
        let (tube, _) = best_tube(
            &core.a,
            &core.b,
            &core.cy,
            pi,
            |a| cand.budgets(a).map(|b| (b.0, b.1)),
            &options.alpha,
        )
        .map_err(|err| reject(format!("no tube: {err}")))?;
        let goal_step = cand
            .budgets(tube.alpha)
            .map(|b| b.2)
            .ok_or_else(|| reject("no goal step supports the tube".into()))?;
        let rule = scenario
            .plant
            .seam()
            .input_rule(&scenario.input)
            .map_err(reject)?;
        let (r0, sigma_q) = match Band::of(&rule) {
            Some(band) => {
                let band = band.map_err(reject)?;
                let sigma_q = coordinate_gains(&tube.p).map_err(reject)?;
                let conditioning = Conditioning::all(&tube.p, &tube.k);
                let bounds = TubeBounds {
                    conditioning: &conditioning,
                    alpha: tube.alpha,
                    k: &tube.k,
                    sigma_q: &sigma_q,
                    sigma_u: tube.sigma_u,
                    goal_step,
                };
                let r0 = band
                    .largest_r0(core, &cand.nominal, &bounds, R0)
                    .map_err(|e| reject(format!("input band over the tube: {e}")))?;
                (r0, sigma_q)
            }
            None => (R0, Vec::new()),
        };
        // The stated ellipse must lie inside the proved one, exactly (DESIGN.md §4.1).
        let m = stated_form(pi, &tube.p, r0).map_err(reject)?;
        // (An Init over a heading: the XY ellipse at the trajectory's own heading.)
        let (ellipse, ellipsoid) = covered_sets(&cand.d, &m);
        Ok(Tubed {
            candidate: cand,
            tube,
            goal_step,
            r0,
            sigma_q,
            ellipse,
            ellipsoid,
            sampled: None,
        })
    }
}

/// The covered ellipse (the block of the first two varied coordinates) and, when `m` is
/// `p × p` with `p ≥ 3`, the whole ellipsoid, both centred on the trajectory's offset `d`.
fn covered_sets(d: &[f64], m: &DMatrix<f64>) -> (Ellipse, Option<Ellipsoid>) {
    let ellipse = Ellipse {
        center: [d[0], d[1]],
        m: [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]],
    };
    let ellipsoid = (m.nrows() >= 3).then(|| Ellipsoid {
        center: d.to_vec(),
        m: m.row_iter().map(|r| r.iter().copied().collect()).collect(),
    });
    (ellipse, ellipsoid)
}

/// Relative inflation of the stated ellipse matrix `m` over the f64 `ΠᵀPΠ / r_0²`, so that the
/// stated covered set lies exactly inside the proved one despite rounding, for a 0/±1 `Π`:
/// then the f64 form is `P`'s block divided by `r_0²`, within a few ulps of `S` entrywise.
pub const ELLIPSE_INFLATION: f64 = 1e-12;

/// The largest inflation [`stated_form`] may need: the checker accepts `m ⪯ (1 + 1e-9) S`.
pub const MAX_ELLIPSE_INFLATION: f64 = 1e-10;

/// The stated ellipse matrix `m = (1 + δ) ΠᵀPΠ / r_0²` (DESIGN.md §2, §4.1), which the checker
/// requires to satisfy `S ⪯ m ⪯ (1 + 1e-9) S` exactly, `S` its own `ΠᵀPΠ / r_0²`. For a 0/±1
/// `Π`, `δ =` [`ELLIPSE_INFLATION`]. A `Π` with other entries (the quadrotor's start
/// velocities: `−μ`, `μ²`, which f64 holds to half an ulp) makes the f64 product `M̃` differ
/// from `S` by at most `η = 4 (k + 2) u ‖B‖_F`, `B = |Π|ᵀ|P||Π| / r_0²`, `u = 2⁻⁵³`,
/// `k = max(nnz(Π)², 2n + 5)` (at least the products in any entry, and the `2n + 5` relative
/// roundings of the two products, the division and `Π`'s own entries); then
/// `δ = max(1e-12, 2η / λ_min(M̃))` gives `(1 + δ) M̃ ⪰ S`. An error
/// when that `δ` exceeds [`MAX_ELLIPSE_INFLATION`] (a form too ill-conditioned to state).
pub fn stated_form(pi: &DMatrix<f64>, p: &DMatrix<f64>, r0: f64) -> Result<DMatrix<f64>, String> {
    let r2 = r0 * r0;
    let mut m = pi.transpose() * p * pi / r2;
    // The f64 product need not be exactly symmetric; the checker requires it (each entry
    // is within the bound η below of `S`'s, whichever triangle it comes from).
    m.fill_lower_triangle_with_upper_triangle();
    let unit = pi.iter().all(|v| *v == 0.0 || v.abs() == 1.0);
    if unit {
        return Ok(m * (1.0 + ELLIPSE_INFLATION));
    }
    let b = pi.abs().transpose() * p.abs() * pi.abs() / r2;
    let nonzero = pi.iter().filter(|v| **v != 0.0).count();
    let terms = nonzero.pow(2).max(2 * pi.nrows() + 5) as f64;
    let eta = 4.0 * (terms + 2.0) * f64::EPSILON / 2.0 * b.norm();
    let lmin = m.clone().symmetric_eigen().eigenvalues.min();
    if !(lmin > 0.0) {
        return Err(format!(
            "the covered ellipse ΠᵀPΠ / r0² is not positive definite (λ_min = {lmin:e})"
        ));
    }
    let delta = (2.0 * eta / lmin).max(ELLIPSE_INFLATION);
    if delta > MAX_ELLIPSE_INFLATION {
        return Err(format!(
            "the covered ellipse ΠᵀPΠ / r0² is too ill-conditioned to state within the checker's window: its rounding needs an inflation of {delta:e} > {MAX_ELLIPSE_INFLATION:e} (λ_min = {lmin:e}, ‖|Π|ᵀ|P||Π|‖ / r0² = {:e})",
            b.norm()
        ));
    }
    Ok(m * (1.0 + delta))
}

/// The sampled-data tube of one validated nominal (DESIGN.md §4.2, [`crate::sampled::search`]).
fn sampled_tube(
    scenario: &Scenario,
    core: &LinearCore,
    zoh: &Zoh,
    pi: &DMatrix<f64>,
    flows: &GridFlows,
    cand: Candidate,
    spec: &SampledSpec,
) -> Result<Tubed, String> {
    let fit = crate::sampled::search(scenario, core, zoh, pi, flows, &cand, spec)?;
    let r0 = fit.r0;
    let m = stated_form(pi, &fit.p, r0)?;
    let (ellipse, ellipsoid) = covered_sets(&cand.d, &m);
    let tube = Tube {
        alpha: 0.0,
        k: fit.k,
        p: fit.p,
        tau: fit.tau,
        sigma_y: fit.sigma_y,
        sigma_u: fit.sigma_u,
        rho_y: 0.0,
        rho_u: 0.0,
        iterations: 0,
        solve_time: 0.0,
        check: playsafe_lmi::TubeCheck {
            p: 0.0,
            decay: 0.0,
            output: 0.0,
            input: 0.0,
            cover: 0.0,
        },
    };
    Ok(Tubed {
        candidate: cand,
        tube,
        goal_step: fit.goal_step,
        r0,
        sigma_q: Vec::new(),
        ellipse,
        ellipsoid,
        sampled: Some(fit.constants),
    })
}
