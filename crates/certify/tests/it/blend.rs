//! Blending (DESIGN.md §2.3): blends of neighbouring valid nominals fill the gaps a few plays
//! leave in a 4-D Init; each valid blend is an exact nominal of the core, started at the
//! blended offset, recorded as an `external` episode naming its parents and weights, and the
//! certificate that uses them passes the independent checker and flies safely; a blend of two
//! nominals passing the obstacle on either side is rejected; an Init over a heading is refused.

use std::path::{Path, PathBuf};

use playsafe_certify::blend::{
    blend_one, certify_blended, BlendData, BlendEvent, BlendOptions, BlendRunError, Blended,
    Parent, BLEND_NAME,
};
use playsafe_certify::{Certifier, CertifyOptions, Report};
use playsafe_dataset::{read_file, Episode, Replace, SourceKind};
use playsafe_flat::Zoh;
use playsafe_plants::{InitDomain, Scenario};

use crate::common::{closed_loop, datasets, planner_file, scenario};

const NAME: &str = "point-mass-velocity";

/// A dataset root holding `NAME`'s scenario and `episodes` as its planner data.
fn root_with(episodes: &[Episode]) -> (tempfile::TempDir, Scenario, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("datasets").join(NAME);
    std::fs::create_dir_all(folder.join("planner")).unwrap();
    std::fs::copy(
        datasets().join(NAME).join("scenario.toml"),
        folder.join("scenario.toml"),
    )
    .unwrap();
    let s = Scenario::load(&folder.join("scenario.toml")).unwrap();
    let data = folder.join("planner/few.mcap");
    playsafe_certify::record::write_dataset(&data, &s, episodes, Replace::Never).unwrap();
    (dir, s, data)
}

fn options(root: &Path) -> CertifyOptions {
    CertifyOptions {
        data_root: Some(root.to_path_buf()),
        ..CertifyOptions::default()
    }
}

/// Every 4th of the shipped 81 planned episodes: 21 plays, which leave a third of Init
/// uncovered.
fn few() -> Vec<Episode> {
    read_file(planner_file(NAME))
        .unwrap()
        .episodes
        .into_iter()
        .step_by(4)
        .collect()
}

fn check(root: &Path, s: &Scenario, report: &Report) -> playsafe_check::Verdict {
    let opts = playsafe_check::CheckOptions {
        data_root: Some(root.to_path_buf()),
        scenario: playsafe_check::ScenarioSource::File(s.file.clone().unwrap()),
    };
    let text = serde_json::to_string(&report.certificate).unwrap();
    playsafe_check::check_str(&text, &opts)
}

/// The blends' dataset of the root `root` (its folder made).
fn blends_path(root: &Path) -> PathBuf {
    let out = root
        .join("datasets")
        .join(NAME)
        .join("external/blends.mcap");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    out
}

/// `certify --blend` of `files` with the default blending, into a new `out`.
fn blend_into(
    s: &Scenario,
    files: &mut Vec<PathBuf>,
    opts: &CertifyOptions,
    out: &Path,
    progress: &mut dyn FnMut(BlendEvent),
) -> Result<Blended, BlendRunError> {
    let data = BlendData {
        out,
        replace: Replace::Never,
    };
    certify_blended(s, files, opts, &BlendOptions::default(), data, progress)
}

fn assert_valid_and_bound(root: &Path, s: &Scenario, report: &Report) {
    let v = check(root, s, report);
    assert!(
        matches!(&v, playsafe_check::Verdict::Valid(b) if b.complete()),
        "{v:?}"
    );
}

/// The certified controller, flown from every corner of Init's box, stays safe and reaches
/// Goal ([`closed_loop`]).
fn fly_from_corners(s: &Scenario, cert: &playsafe_certify::Certificate) {
    let InitDomain::Box { lower, upper } = &s.init.domain else {
        panic!("a box Init")
    };
    let p = lower.len();
    for c in 0..1usize << p {
        let d: Vec<f64> = (0..p)
            .map(|i| if c >> i & 1 == 1 { upper[i] } else { lower[i] })
            .collect();
        closed_loop(s, cert, &d);
    }
}

#[test]
fn blends_fill_the_gaps_of_a_few_plays_and_the_checker_accepts_them() {
    let plays = few();
    let (dir, s, data) = root_with(&plays);
    let opts = options(dir.path());
    let plain = playsafe_certify::certify(&s, std::slice::from_ref(&data), &opts).unwrap();
    assert!(
        !plain.proof.complete() && plain.proof.covered_fraction() < 0.99,
        "{}",
        plain.proof.covered_fraction()
    );
    let out = blends_path(dir.path());
    let mut files = vec![data];
    let (mut rounds, mut formed) = (0, 0);
    let blended = blend_into(&s, &mut files, &opts, &out, &mut |e| match e {
        BlendEvent::Round { .. } => rounds += 1,
        BlendEvent::Formed(_) => formed += 1,
    })
    .unwrap();
    let r = &blended.report;
    assert!(r.proof.complete(), "{}", r.proof.covered_fraction());
    let filled = blended.filled.as_ref().unwrap();
    assert!(rounds >= 1 && formed == filled.blends.len());
    assert!(blended.written >= 1 && blended.written <= filled.blends.len());
    assert_eq!(
        files.len(),
        2,
        "the blends' dataset is certified with the data"
    );
    // The certificate uses blends and is valid and bound for the independent checker.
    let used = r
        .certificate
        .trajectories
        .iter()
        .filter(|t| t.source.name == BLEND_NAME)
        .count();
    assert!(used >= 1, "the cover uses no blend");
    assert_valid_and_bound(dir.path(), &s, r);
    // Each blend is an external episode naming its parents: their weights sum to 1, their
    // offsets blend to its start, and its recorded nominal is an exact one of the core.
    let parents_by_id: std::collections::HashMap<u64, &Episode> =
        plays.iter().map(|e| (e.id(), e)).collect();
    let recorded = read_file(&out).unwrap().episodes;
    assert_eq!(recorded.len(), blended.written);
    let zoh = Zoh::new(&playsafe_flat::LinearCore::for_plant(&s.plant), s.h);
    for e in &recorded {
        assert_eq!(e.start.source, SourceKind::External);
        assert_eq!(e.start.source_name, BLEND_NAME);
        let parents = e.start.settings["blend"]["parents"].as_array().unwrap();
        assert!(parents.len() >= 2);
        let d = e.start.init_offset.clone().unwrap();
        let mut start = vec![0.0; 4];
        let mut sum = 0.0;
        for p in parents {
            assert_eq!(p["file"], "datasets/point-mass-velocity/planner/few.mcap");
            assert_eq!(p["kind"], "planner");
            let w = p["weight"].as_f64().unwrap();
            assert!(w > 0.0 && w <= 1.0);
            sum += w;
            let parent = parents_by_id[&p["episode"].as_u64().unwrap()];
            for (a, b) in start
                .iter_mut()
                .zip(parent.start.init_offset.as_ref().unwrap())
            {
                *a += w * b;
            }
        }
        assert!((sum - 1.0).abs() < 1e-12, "{sum}");
        for (a, b) in start.iter().zip(&d) {
            assert!((a - b).abs() < 1e-12, "{start:?} vs {d:?}");
        }
        for k in 0..e.samples.len() - 1 {
            let q = nalgebra::DVector::from_vec(e.samples[k].q.clone());
            let w = nalgebra::DVector::from_vec(e.samples[k].omega.clone().unwrap());
            let next = nalgebra::DVector::from_vec(e.samples[k + 1].q.clone());
            assert!((zoh.apply(&q, &w) - next).amax() < 1e-9, "step {k}");
        }
    }
    fly_from_corners(&s, &r.certificate);
    // Run again: the blends' dataset exists; without replacing it is refused before any work.
    let again = blend_into(&s, &mut vec![files[0].clone()], &opts, &out, &mut |_| {});
    assert!(again.unwrap_err().to_string().contains("exists"));
}

/// Two planned nominals that pass the obstacle on either side: their even blend runs into it
/// and is rejected, with the reason, on the nonlinear run.
#[test]
fn a_blend_through_the_obstacle_is_rejected() {
    let s = scenario(NAME);
    let opts = CertifyOptions::default();
    let certifier = Certifier::new(&s, &opts).unwrap();
    let episodes = read_file(planner_file(NAME)).unwrap().episodes;
    let source = |e: &Episode| playsafe_certify::format::CertSource {
        file: "planner".into(),
        sha256: String::new(),
        episode: e.id(),
        kind: "planner".into(),
        name: "planner".into(),
    };
    // Above the obstacle (centre (1, 1)): the output's Y rises past 1.3; below it, it never
    // does. Pick the pair of nearest lengths.
    let top = |e: &Episode| e.samples.iter().map(|x| x.y[1]).fold(f64::MIN, f64::max);
    let (mut best, mut gap) = (None, usize::MAX);
    for a in episodes.iter().filter(|e| top(e) > 1.3) {
        for b in episodes.iter().filter(|e| top(e) < 0.7) {
            let g = a.steps().abs_diff(b.steps()) as usize;
            if g < gap {
                (best, gap) = (Some((a, b)), g);
            }
        }
    }
    let (a, b) = best.expect("planned nominals on both sides");
    let pool: Vec<Parent> = [a, b]
        .iter()
        .map(|e| Parent::of(&certifier.tube(e, source(e)).unwrap()))
        .collect();
    let mid: Vec<f64> = (0..4)
        .map(|i| 0.5 * (pool[0].candidate.d[i] + pool[1].candidate.d[i]))
        .collect();
    let blend = blend_one(
        &s,
        &pool,
        &[(0, 0.5), (1, 0.5)],
        &mid,
        &opts,
        &BlendOptions::default(),
    )
    .unwrap();
    let why = blend.tube.unwrap_err();
    assert!(why.contains("unsafe"), "{why}");
    assert_eq!(blend.d, mid);
    // Bad weights and parents are errors, not blends.
    for (parents, says) in [
        (vec![(0, 0.7), (1, 0.7)], "sum to"),
        (vec![(0, 1.5), (1, -0.5)], "not a finite non-negative"),
        (vec![(0, 0.5), (2, 0.5)], "not in the pool"),
    ] {
        let e = blend_one(&s, &pool, &parents, &mid, &opts, &BlendOptions::default()).unwrap_err();
        assert!(e.to_string().contains(says), "{e}");
    }
}

#[test]
fn an_init_over_a_heading_is_refused() {
    let s = scenario("car-heading");
    let e = blend_one(
        &s,
        &[],
        &[(0, 1.0)],
        &[0.0, 0.0, 0.0],
        &CertifyOptions::default(),
        &BlendOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("over a heading"), "{e}");
}

/// `compare --blend`'s measurement on the shipped planner data: with blending no more plays
/// are needed than without, every prefix point is consistent, and the curve ends covered.
#[test]
fn blending_needs_fewer_plays_than_the_greedy_cover() {
    let s = scenario(NAME);
    let st = playsafe_certify::compare::compare_source_with(
        &s,
        &[planner_file(NAME)],
        &CertifyOptions::default(),
        Some(&BlendOptions::default()),
    )
    .unwrap();
    let without = st.needed.unwrap();
    let b = st.blended.unwrap();
    let with = b.needed.unwrap();
    assert!(
        with < without,
        "{with} plays with blending, {without} without"
    );
    assert!(b.points.windows(2).all(|w| w[0].plays < w[1].plays));
    let at = b.points.iter().find(|p| p.plays == with).unwrap();
    assert_eq!(at.covered, 1.0);
    assert!(at.blends <= at.tried);
    // One play fewer is not enough (the bisection's lower end).
    if let Some(p) = b.points.iter().find(|p| p.plays + 1 == with) {
        assert!(p.covered < 1.0);
    }
}

/// The greedy cover's first two plays of the shipped planner data and the blends formed from
/// them alone cover Init (what `compare --blend` measures), and the certificate of the two
/// plays and their blends passes the independent checker and flies safely from every corner.
#[test]
fn two_plays_and_their_blends_cover_the_four_dimensional_init() {
    let s = scenario(NAME);
    let all = read_file(planner_file(NAME)).unwrap().episodes;
    let shipped =
        playsafe_certify::certify(&s, &[planner_file(NAME)], &CertifyOptions::default()).unwrap();
    let first: Vec<Episode> = shipped.certificate.trajectories[..2]
        .iter()
        .map(|t| {
            all.iter()
                .find(|e| e.id() == t.source.episode)
                .unwrap()
                .clone()
        })
        .collect();
    let (dir, s, data) = root_with(&first);
    let opts = options(dir.path());
    let out = blends_path(dir.path());
    let blended = blend_into(&s, &mut vec![data], &opts, &out, &mut |_| {}).unwrap();
    let r = &blended.report;
    assert!(r.proof.complete(), "{}", r.proof.covered_fraction());
    assert_valid_and_bound(dir.path(), &s, r);
    fly_from_corners(&s, &r.certificate);
    eprintln!(
        "2 plays + {} blends: {} trajectories cover Init",
        blended.written,
        r.certificate.trajectories.len()
    );
}
