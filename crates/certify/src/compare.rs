//! Comparing trajectory sources (issue 9): how well the nominals of one source — people, the
//! operator model, the planner, an external tool — cover Init, measured by certifying each
//! source's datasets alone (DESIGN.md §2, §2.2).
//!
//! Empty episodes (no step, `playsafe_dataset::Episode::is_empty`: a game session opened and
//! closed without playing) are counted apart ([`SourceStats::empty`]) and nowhere else: they
//! are not among the [`SourceStats::episodes`], so they do not lower the valid fraction, and
//! having no trajectory they have no tube, radius or α.

use std::path::PathBuf;
use std::time::Instant;

use playsafe_coverage::{prove_boxes, prove_cover, Ellipse, Ellipsoid};
use playsafe_plants::Scenario;
use serde::Serialize;

use crate::blend::{fill, BlendOptions, Parent, MAX_PARENTS};
use crate::certificate::Cover;
use crate::error::CertifyError;
use crate::heading::{covered_on_slabs, HeadingInit, HeadingTube};
use crate::pipeline::{choose, Sets};
use crate::survey::{candidates, survey};
use crate::tube::{box_domain, domain, CertifyOptions};

/// The comparison numbers of one source.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SourceStats {
    /// `kind (name)`, from the episodes' source kinds and names.
    pub label: String,
    /// The dataset files.
    pub files: Vec<String>,
    /// Episodes offered: the non-empty episodes of the files, each valid or rejected.
    pub episodes: usize,
    /// Empty episodes (no step) in the files: not offered, not counted anywhere else.
    pub empty: usize,
    /// Episodes that got a tube.
    pub valid: usize,
    /// The first rejection reasons (up to 5), for the curious.
    pub rejections: Vec<String>,
    /// Radii of the disks of Init offsets the tubes cover, sorted ascending.
    pub radii: Vec<f64>,
    /// Decay rates of the tubes, sorted ascending.
    pub alphas: Vec<f64>,
    /// The coverage curve: the certified covered fraction of Init after the greedy cover's
    /// first `1, 2, …` trajectories (best first).
    pub curve: Vec<f64>,
    /// Trajectories the greedy cover needs for full coverage, if it gets there.
    pub needed: Option<usize>,
    /// The coverage curve with blending (DESIGN.md §2.3), when asked for and the Init allows
    /// it ([`compare_source_with`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blended: Option<BlendedCurve>,
    /// Wall time of the certification, seconds.
    pub seconds: f64,
}

impl SourceStats {
    /// The valid fraction of the episodes offered (`valid / episodes`: empty ones left out).
    pub fn valid_fraction(&self) -> f64 {
        if self.episodes == 0 {
            0.0
        } else {
            self.valid as f64 / self.episodes as f64
        }
    }

    /// The `p`-quantile (`0 ≤ p ≤ 1`, nearest rank) of sorted values.
    pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
        if sorted.is_empty() {
            return None;
        }
        let i = ((sorted.len() - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize;
        Some(sorted[i])
    }
}

fn label_of(kinds: &[(String, String)]) -> String {
    let mut seen: Vec<String> = Vec::new();
    for (kind, name) in kinds {
        let l = format!("{kind} ({name})");
        if !seen.contains(&l) {
            seen.push(l);
        }
    }
    match seen.len() {
        0 => "empty".into(),
        1..=2 => seen.join(", "),
        n => format!("{}, … ({n} sources)", seen[..2].join(", ")),
    }
}

/// The coverage curve of one source with blending (DESIGN.md §2.3): the source's valid plays
/// in the order of its greedy cover (then the rest in dataset order), and for a prefix of
/// `plays` of them the certified covered fraction of Init by those plays and the valid blends
/// formed from them alone ([`crate::blend::fill`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlendedCurve {
    /// The prefixes evaluated, by number of plays: 1, 2, 3, 4, 6, 8, 12, 16, … up to the first
    /// that is fully covered, then a bisection below it.
    pub points: Vec<BlendedPoint>,
    /// The fewest plays evaluated whose blends complete the cover, if any.
    pub needed: Option<usize>,
}

/// One prefix of [`BlendedCurve`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlendedPoint {
    /// Plays (the source's valid trajectories) in the prefix.
    pub plays: usize,
    /// The certified covered fraction of Init by them and their valid blends.
    pub covered: f64,
    /// Valid blends formed.
    pub blends: usize,
    /// Blends tried (valid or not).
    pub tried: usize,
}

/// Certifies one source's `files` alone and measures it (no blending).
pub fn compare_source(
    scenario: &Scenario,
    files: &[PathBuf],
    options: &CertifyOptions,
) -> Result<SourceStats, CertifyError> {
    compare_source_with(scenario, files, options, None)
}

/// [`compare_source`], and with `blend` the coverage curve with blending
/// ([`SourceStats::blended`]; not for an Init over a heading, nor when one play covers Init).
pub fn compare_source_with(
    scenario: &Scenario,
    files: &[PathBuf],
    options: &CertifyOptions,
    blend: Option<&BlendOptions>,
) -> Result<SourceStats, CertifyError> {
    let started = Instant::now();
    let heading = HeadingInit::of(scenario).map_err(CertifyError::OffsetMap)?;
    let boxes = box_domain(scenario)?;
    if heading.is_none() && boxes.is_none() {
        domain(scenario)?;
    }
    let surveyed = survey(scenario, files, options, None, &|| {})?;
    let ellipses: Vec<Ellipse> = surveyed.tubes.iter().map(|t| t.ellipse.clone()).collect();
    let tubes: Vec<Option<HeadingTube>> =
        surveyed.tubes.iter().map(|t| t.heading.clone()).collect();
    let ellipsoids: Vec<Option<Ellipsoid>> =
        surveyed.tubes.iter().map(|t| t.ellipsoid.clone()).collect();
    let sets = Sets {
        ellipses: &ellipses,
        ellipsoids: &ellipsoids,
        tubes: &tubes,
    };
    let (chosen, cover) = choose(scenario, heading.as_ref(), &sets, options)?;
    let mut curve = Vec::with_capacity(chosen.len());
    for n in 1..=chosen.len() {
        let first: Vec<Ellipse> = chosen[..n].iter().map(|&i| ellipses[i].clone()).collect();
        curve.push(match (&heading, &boxes) {
            // In p ≥ 3 dimensions: the first n ellipsoids' proof.
            (_, Some(b)) => {
                let first: Vec<Ellipsoid> = chosen[..n]
                    .iter()
                    .filter_map(|&i| ellipsoids[i].clone())
                    .collect();
                prove_boxes(b, &first, &options.cover)?.covered_fraction
            }
            (None, None) => {
                prove_cover(&domain(scenario)?, &first, &options.cover)?.covered_fraction
            }
            // Over a heading: the first n trajectories on the whole cover's slabs.
            (Some(h), None) => {
                let Cover::Heading(proof) = &cover else {
                    unreachable!("a heading Init has a heading cover")
                };
                let slabs: Vec<[f64; 2]> = proof.slabs.iter().map(|s| s.theta).collect();
                let sub: Vec<HeadingTube> = chosen[..n]
                    .iter()
                    .filter_map(|&i| tubes[i].clone())
                    .collect();
                covered_on_slabs(h, &slabs, &first, &sub, &options.cover)?
            }
        });
    }
    let mut radii: Vec<f64> = surveyed.tubes.iter().map(|t| t.radius).collect();
    radii.sort_by(f64::total_cmp);
    let mut alphas: Vec<f64> = surveyed.tubes.iter().map(|t| t.alpha).collect();
    alphas.sort_by(f64::total_cmp);
    let mut kinds: Vec<(String, String)> = surveyed
        .tubes
        .iter()
        .map(|t| (t.source.kind.clone(), t.source.name.clone()))
        .collect();
    if kinds.is_empty() {
        // No valid episode: label by the files' episodes anyway, the non-empty ones if any.
        let (mut full, mut empty) = (Vec::new(), Vec::new());
        for e in files
            .iter()
            .filter_map(|f| {
                let read = playsafe_dataset::ReadOptions {
                    limits: options.read_limits,
                    ..Default::default()
                };
                playsafe_dataset::EpisodeStream::open(f, &read).ok()
            })
            .flat_map(|s| s.filter_map(Result::ok))
        {
            let kind = (e.start.source.to_string(), e.start.source_name.clone());
            if e.is_empty() {
                empty.push(kind);
            } else {
                full.push(kind);
            }
        }
        kinds = if full.is_empty() { empty } else { full };
    }
    let blended = match blend {
        Some(_) if heading.is_none() && cover.complete() && chosen.len() == 1 => {
            Some(BlendedCurve {
                points: vec![BlendedPoint {
                    plays: 1,
                    covered: 1.0,
                    blends: 0,
                    tried: 0,
                }],
                needed: Some(1),
            })
        }
        Some(b) if heading.is_none() && !surveyed.tubes.is_empty() => {
            Some(blended_curve(scenario, &surveyed, &chosen, options, b)?)
        }
        _ => None,
    };
    let (rejected, offered) = (&surveyed.rejected, surveyed.offered);
    Ok(SourceStats {
        label: label_of(&kinds),
        files: files.iter().map(|f| f.display().to_string()).collect(),
        episodes: offered,
        empty: surveyed.empty,
        valid: surveyed.tubes.len(),
        rejections: rejected
            .iter()
            .take(5)
            .map(|r| format!("{}: {}", r.episode, r.reason))
            .collect(),
        radii,
        alphas,
        needed: cover.complete().then_some(chosen.len()),
        curve,
        blended,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The prefixes of [`BlendedCurve`]: 1, 2, 3, 4, 6, 8, 12, … (and `n`), up to the first whose
/// blends complete the cover, then a bisection between it and the prefix before.
fn blended_curve(
    scenario: &Scenario,
    surveyed: &crate::survey::Survey,
    chosen: &[usize],
    options: &CertifyOptions,
    blend: &BlendOptions,
) -> Result<BlendedCurve, CertifyError> {
    let mut order: Vec<usize> = chosen.to_vec();
    order.extend((0..surveyed.tubes.len()).filter(|i| !chosen.contains(i)));
    order.truncate(MAX_PARENTS);
    let pool: Vec<Parent> = candidates(scenario, surveyed, &order, options)?
        .into_iter()
        .zip(&order)
        .map(|(candidate, &i)| Parent {
            candidate,
            ellipse: surveyed.tubes[i].ellipse.clone(),
            ellipsoid: surveyed.tubes[i].ellipsoid.clone(),
        })
        .collect();
    let n = pool.len();
    let mut points: Vec<BlendedPoint> = Vec::new();
    let mut eval = |plays: usize| -> Result<bool, CertifyError> {
        let filled = fill(
            scenario,
            &pool[..plays],
            options,
            blend,
            "(blends in memory)",
            &mut |_| {},
        )?;
        let complete = filled.cover.complete();
        points.push(BlendedPoint {
            plays,
            covered: filled.cover.covered_fraction(),
            blends: filled.valid().count(),
            tried: filled.blends.len(),
        });
        Ok(complete)
    };
    let mut prefixes: Vec<usize> = Vec::new();
    let mut k = 1;
    while k < n {
        prefixes.push(k);
        k = if k < 4 {
            k + 1
        } else if k.is_power_of_two() {
            k + k / 2
        } else {
            k / 3 * 4
        };
    }
    prefixes.push(n);
    let (mut below, mut needed) = (0, None);
    for &plays in &prefixes {
        if eval(plays)? {
            needed = Some(plays);
            break;
        }
        below = plays;
    }
    if let Some(mut hi) = needed {
        let mut lo = below;
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if eval(mid)? {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        needed = Some(hi);
    }
    points.sort_by_key(|p| p.plays);
    Ok(BlendedCurve { points, needed })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use playsafe_dataset::{read_file, Episode, Outcome, Replace, SourceKind};

    use super::*;

    fn datasets() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
    }

    /// A 0-step aborted `human` episode, as the game used to record on every connect: only
    /// the sample `k = 0` of `like`.
    fn empty_episode(like: &Episode, id: u64) -> Episode {
        let mut e = like.clone();
        e.samples.truncate(1);
        e.samples[0].u = None;
        e.samples[0].omega = None;
        e.start.episode = id;
        e.start.source = SourceKind::Human;
        e.start.source_name = "alice".into();
        e.end.episode = id;
        e.end.steps = 0;
        e.end.outcome = Outcome::Aborted;
        assert!(e.is_empty());
        e
    }

    #[test]
    fn empty_episodes_are_counted_apart_and_change_nothing_else() {
        let s = Scenario::resolve("point-mass", &datasets()).unwrap();
        let planner = read_file(datasets().join("point-mass/planner/point-mass.mcap"))
            .unwrap()
            .episodes;
        let n = planner.len();
        assert!(n >= 2 && planner.iter().all(|e| !e.is_empty()));
        // The same episodes with empty ones before, between and after them.
        let mut with_empty = Vec::new();
        let mut e = 0;
        for (i, p) in planner.iter().enumerate() {
            if i % 2 == 0 {
                with_empty.push(empty_episode(p, 1000 + e));
                e += 1;
            }
            with_empty.push(p.clone());
        }
        with_empty.push(empty_episode(&planner[0], 1000 + e));
        e += 1;
        let dir = tempfile::tempdir().unwrap();
        let (clean, mixed) = (dir.path().join("clean.mcap"), dir.path().join("mixed.mcap"));
        crate::record::write_dataset(&clean, &s, &planner, Replace::Never).unwrap();
        crate::record::write_dataset(&mixed, &s, &with_empty, Replace::Never).unwrap();
        let options = CertifyOptions::default();
        let a = compare_source(&s, &[clean], &options).unwrap();
        let b = compare_source(&s, &[mixed], &options).unwrap();
        assert_eq!((a.episodes, a.empty), (n, 0));
        assert_eq!((b.episodes, b.empty), (n, e as usize));
        assert_eq!(b.valid, a.valid);
        assert!(a.valid > 0);
        assert_eq!(
            b.valid_fraction(),
            a.valid as f64 / n as f64,
            "the valid fraction is over the {n} non-empty episodes"
        );
        // Empty episodes are not rejections.
        assert_eq!(b.rejections, a.rejections);
        assert_eq!(
            (&b.label, &b.radii, &b.alphas, &b.curve, b.needed),
            (&a.label, &a.radii, &a.alphas, &a.curve, a.needed)
        );

        // One invalid episode (stopped before Goal) among empty ones: it alone is offered and
        // rejected, and it alone labels the source.
        let mut short = planner[0].clone();
        short.samples.truncate(10);
        let last = short.samples.last_mut().unwrap();
        (last.u, last.omega) = (None, None);
        short.end.steps = 9;
        let only_empty: Vec<Episode> = (0..3)
            .map(|i| empty_episode(&planner[0], 100 + i))
            .collect();
        let mut one_invalid = only_empty.clone();
        one_invalid.insert(1, short);
        let (invalid, none) = (
            dir.path().join("invalid.mcap"),
            dir.path().join("none.mcap"),
        );
        crate::record::write_dataset(&invalid, &s, &one_invalid, Replace::Never).unwrap();
        crate::record::write_dataset(&none, &s, &only_empty, Replace::Never).unwrap();
        let c = compare_source(&s, &[invalid], &options).unwrap();
        assert_eq!((c.episodes, c.empty, c.valid), (1, 3, 0));
        assert_eq!(c.rejections.len(), 1, "{:?}", c.rejections);
        assert!(c.label.starts_with("planner ("), "{}", c.label);
        assert_eq!(c.valid_fraction(), 0.0);
        // Only empty episodes: nothing offered, labelled by them.
        let d = compare_source(&s, &[none], &options).unwrap();
        assert_eq!((d.episodes, d.empty, d.valid), (0, 3, 0));
        assert!(d.rejections.is_empty() && d.curve.is_empty() && d.needed.is_none());
        assert_eq!(d.label, "human (alice)");
    }
}
