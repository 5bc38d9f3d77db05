//! Blending (DESIGN.md §2.3, issue 23): filling the uncovered parts of Init with convex
//! combinations of neighbouring valid nominals.
//!
//! On the linear core a convex combination of nominals on one time grid is again a nominal
//! (`playsafe_flat::blend`), and it starts at the same combination of the parents' Init
//! offsets, because the core start is affine in the offset (`q(x0(d)) = q(x0(d_i)) + Π (d − d_i)`,
//! DESIGN.md §2). Convex input bounds hold for it. Unsafe is not convex, and the rigid object's
//! zero dynamics and the quadrotor's flat maps live on the plant, so every blend is recorded as
//! an ordinary episode (the nonlinear plant run under the blended held core inputs,
//! `plants::rollout`) and validated and tubed like any other ([`Certifier::tube`]); only
//! the blends that pass are kept, with source kind `external` and the files, ids and weights
//! of their parents.
//!
//! [`fill`] runs in rounds: prove the cover, take the centres of the largest unproved cells
//! as targets, form one blend per target from the nearest valid starts around it (weights on
//! the simplex, [`weights`]), validate them in parallel, prove again.

mod form;
mod run;
mod targets;

use playsafe_coverage::{Ellipse, Ellipsoid};
use playsafe_dataset::Episode;
use playsafe_flat::ImportSettings;
use playsafe_plants::Scenario;
use rayon::prelude::*;
use std::collections::HashSet;

use crate::certificate::Cover;
use crate::error::CertifyError;
use crate::pipeline::{choose, Sets};
use crate::tube::{Certifier, CertifyOptions, Tubed};
use crate::validate::Candidate;

use form::{form, try_set, SetKey};
pub use run::{certify_blended, BlendData, BlendRunError, Blended, MAX_PARENTS};
pub use targets::weights;
use targets::{targets, Scale};

/// The source name of every blend (its kind is `external`).
pub const BLEND_NAME: &str = "playsafe-blend";

/// How [`fill`] forms blends.
#[derive(Clone, Debug, PartialEq)]
pub struct BlendOptions {
    /// Most blends formed, the invalid ones included.
    pub budget: usize,
    /// Most blends formed in one round, before the cover is proved again.
    pub per_round: usize,
    /// Parents considered for one target: its nearest valid starts (at least `p + 1`).
    pub neighbours: usize,
    /// Parent sets tried for one target before it is given up (each a nonlinear run; at
    /// most 3 of them reach the tube SDP).
    pub tries: usize,
    /// How a shorter parent is retimed to the blend's length
    /// (`playsafe_flat::blend::retime`: the spline fit and the tracking feedback).
    pub retime: ImportSettings,
    /// Largest RK4 step (s) of the validating nonlinear run.
    pub max_step: f64,
}

impl Default for BlendOptions {
    fn default() -> Self {
        Self {
            budget: 100,
            per_round: 12,
            neighbours: 8,
            tries: 12,
            retime: ImportSettings::default(),
            max_step: 1e-3,
        }
    }
}

/// One valid trajectory a blend may be formed from: its nominal and what it covers.
#[derive(Clone, Debug)]
pub struct Parent {
    /// The validated nominal (its Init offset, its source).
    pub candidate: Candidate,
    /// Its covered ellipse (the first two varied coordinates).
    pub ellipse: Ellipse,
    /// Its covered ellipsoid, for an Init in `p ≥ 3` dimensions.
    pub ellipsoid: Option<Ellipsoid>,
}

impl Parent {
    /// The parent of a tubed episode.
    pub fn of(t: &Tubed) -> Self {
        Self {
            candidate: t.candidate.clone(),
            ellipse: t.ellipse.clone(),
            ellipsoid: t.ellipsoid.clone(),
        }
    }

    /// `(d − c)ᵀ M (d − c)` of its covered set centred on `c` instead of its own start.
    fn value_at(&self, c: &[f64], d: &[f64]) -> f64 {
        match &self.ellipsoid {
            Some(e) => quadratic(&e.m, c, d),
            None => {
                let m: Vec<Vec<f64>> = self.ellipse.m.iter().map(|r| r.to_vec()).collect();
                quadratic(&m, c, d)
            }
        }
    }
}

fn quadratic(m: &[Vec<f64>], c: &[f64], d: &[f64]) -> f64 {
    let e: Vec<f64> = d.iter().zip(c).map(|(a, b)| a - b).collect();
    m.iter()
        .zip(&e)
        .map(|(row, ei)| ei * row.iter().zip(&e).map(|(r, ej)| r * ej).sum::<f64>())
        .sum()
}

/// One blend formed by [`fill`].
#[derive(Clone, Debug)]
pub struct Blend {
    /// The uncovered point it was formed for (the centre of an unproved cell).
    pub target: Vec<f64>,
    /// Its Init offset `Σ λ_i d_i`.
    pub d: Vec<f64>,
    /// Its parents: indices into [`fill`]'s `pool`, and weights (positive, summing to 1).
    pub parents: Vec<(usize, f64)>,
    /// The recorded episode (the nonlinear run), when that run was valid (reached Goal by
    /// `T_max`, never Unsafe, within the input bound).
    pub episode: Option<Episode>,
    /// Its tube, or why it has none (the nonlinear run's or the certifier's first reason).
    pub tube: Result<Tubed, String>,
}

/// What [`fill`] did: every blend tried, in order, and the cover proved at the end.
#[derive(Debug)]
pub struct Filled {
    /// Every blend formed, valid or not, in the order formed.
    pub blends: Vec<Blend>,
    /// The cover of Init by the pool and the valid blends.
    pub cover: Cover,
    /// The trajectories that cover chose, in pick order: indices into the pool, then (from
    /// `pool.len()` on) into the valid blends in the order formed.
    pub chosen: Vec<usize>,
    /// The rounds run.
    pub rounds: usize,
}

impl Filled {
    /// The blends with a tube, in the order formed.
    pub fn valid(&self) -> impl Iterator<Item = &Blend> {
        self.blends.iter().filter(|b| b.tube.is_ok())
    }
}

/// What [`fill`] reports as it goes.
#[derive(Debug)]
pub enum BlendEvent<'a> {
    /// A round starts with the cover proved so far.
    Round {
        /// Round number, from 1.
        round: usize,
        /// The certified covered fraction of Init so far.
        covered: f64,
        /// Blends formed so far.
        formed: usize,
    },
    /// A blend was formed and validated (or not).
    Formed(&'a Blend),
}
/// One blend of `parents` (indices into `pool` and weights, non-negative and summing to 1) for
/// the point `target` of Init (recorded with it): formed, run on the nonlinear plant,
/// recorded and tubed exactly as [`fill`] does, as episode `id`. The error is for what no
/// blend can be formed from (an Init over a heading, bad weights, an index outside the pool);
/// a blend that is not valid comes back with its reason in [`Blend::tube`].
pub fn blend_one(
    scenario: &Scenario,
    pool: &[Parent],
    parents: &[(usize, f64)],
    target: &[f64],
    options: &CertifyOptions,
    opts: &BlendOptions,
) -> Result<Blend, CertifyError> {
    let certifier = blending_certifier(scenario, options)?;
    let bad = |why: String| CertifyError::OffsetMap(format!("blend: {why}"));
    if parents.is_empty() {
        return Err(bad("no parent".into()));
    }
    let mut sum = 0.0;
    for &(i, w) in parents {
        if i >= pool.len() {
            return Err(bad(format!(
                "parent {i} is not in the pool of {}",
                pool.len()
            )));
        }
        if !(w.is_finite() && w >= 0.0) {
            return Err(bad(format!(
                "weight {w} of parent {i} is not a finite non-negative number"
            )));
        }
        sum += w;
    }
    if (sum - 1.0).abs() > 1e-12 {
        return Err(bad(format!("the weights sum to {sum}, not 1")));
    }
    if target.len() != scenario.init.dim() {
        return Err(bad(format!(
            "the target has {} coordinates, Init {}",
            target.len(),
            scenario.init.dim()
        )));
    }
    let mut tubed = 0;
    Ok(try_set(
        &certifier, pool, target, parents, 0, "(blend)", opts, &mut tubed,
    ))
}

/// The certifier of a blending run; an Init over a heading is refused.
pub(super) fn blending_certifier<'a>(
    scenario: &'a Scenario,
    options: &'a CertifyOptions,
) -> Result<Certifier<'a>, CertifyError> {
    let certifier = Certifier::new(scenario, options)?;
    if certifier.heading.is_some() {
        return Err(CertifyError::OffsetMap(
            "blending needs Init offsets that map affinely to the linear core; an Init over a heading does not (DESIGN.md §2.3)".into(),
        ));
    }
    Ok(certifier)
}

/// Fills the uncovered parts of Init with blends of `pool`'s nominals (see the module docs),
/// up to `opts.budget` blends. The cover is of the pool's and the valid blends' covered sets;
/// `blend_file` names the blends' dataset in their in-memory sources and messages. An Init
/// over a heading is refused (its core start is not affine in the offset).
pub fn fill(
    scenario: &Scenario,
    pool: &[Parent],
    options: &CertifyOptions,
    opts: &BlendOptions,
    blend_file: &str,
    progress: &mut dyn FnMut(BlendEvent),
) -> Result<Filled, CertifyError> {
    let certifier = blending_certifier(scenario, options)?;
    let scale = Scale::of(scenario);
    let mut blends: Vec<Blend> = Vec::new();
    let mut tried: HashSet<SetKey> = HashSet::new();
    let mut rounds = 0;
    let (mut covered, mut stale) = (f64::NEG_INFINITY, 0);
    loop {
        let (chosen, cover) = cover_of(scenario, pool, &blends, options)?;
        if cover.covered_fraction() > covered {
            (covered, stale) = (cover.covered_fraction(), 0);
        } else {
            stale += 1;
        }
        // Stop when covered, out of budget, or after two rounds that added nothing.
        if cover.complete() || blends.len() >= opts.budget || stale >= 2 {
            return Ok(Filled {
                blends,
                cover,
                chosen,
                rounds,
            });
        }
        rounds += 1;
        progress(BlendEvent::Round {
            round: rounds,
            covered: cover.covered_fraction(),
            formed: blends.len(),
        });
        let room = (opts.budget - blends.len()).min(opts.per_round.max(1));
        let plans = targets(scenario, &scale, &cover, pool, &blends, opts, room);
        if plans.is_empty() {
            return Ok(Filled {
                blends,
                cover,
                chosen,
                rounds,
            });
        }
        let before = blends.len();
        let formed: Vec<(Option<Blend>, Vec<SetKey>)> = plans
            .into_par_iter()
            .enumerate()
            .map(|(i, target)| {
                let id = (before + i) as u64;
                form(&certifier, pool, target, id, blend_file, opts, &tried)
            })
            .collect();
        for (b, keys) in formed {
            tried.extend(keys);
            if let Some(b) = b {
                progress(BlendEvent::Formed(&b));
                blends.push(b);
            }
        }
        if blends.len() == before {
            // Every parent set of every target was tried before.
            let (chosen, cover) = cover_of(scenario, pool, &blends, options)?;
            return Ok(Filled {
                blends,
                cover,
                chosen,
                rounds,
            });
        }
    }
}

/// The cover of Init by the pool's and the valid blends' covered sets.
fn cover_of(
    scenario: &Scenario,
    pool: &[Parent],
    blends: &[Blend],
    options: &CertifyOptions,
) -> Result<(Vec<usize>, Cover), CertifyError> {
    let valid: Vec<&Tubed> = blends.iter().filter_map(|b| b.tube.as_ref().ok()).collect();
    let ellipses: Vec<Ellipse> = pool
        .iter()
        .map(|p| p.ellipse.clone())
        .chain(valid.iter().map(|t| t.ellipse.clone()))
        .collect();
    let ellipsoids: Vec<Option<Ellipsoid>> = pool
        .iter()
        .map(|p| p.ellipsoid.clone())
        .chain(valid.iter().map(|t| t.ellipsoid.clone()))
        .collect();
    let tubes = vec![None; ellipses.len()];
    let sets = Sets {
        ellipses: &ellipses,
        ellipsoids: &ellipsoids,
        tubes: &tubes,
    };
    choose(scenario, None, &sets, options)
}
