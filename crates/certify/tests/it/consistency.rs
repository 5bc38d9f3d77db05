//! The recorded `x`, `y`, `u` of an episode must agree with its `q`, `ω` (issue 15, FORMAT.md
//! §4–§6): every shipped episode does (the residuals measured here are what the tolerances of
//! `playsafe_certify::consistency` are set against), and mutated ones are rejected by
//! `certify` with the field named, like any other invalid episode.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::DVector;
use playsafe_certify::consistency::{check_episode, Residuals, Tolerances};
use playsafe_certify::format::CertSource;
use playsafe_certify::validate::validate;
use playsafe_certify::{certify, CertifyOptions};
use playsafe_dataset::{read_file, DatasetWriter, Episode};
use playsafe_flat::{LinearCore, Zoh};
use playsafe_plants::sim::{simulate_open_loop, simulate_through_transform};
use playsafe_plants::Scenario;

fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

/// Every shipped dataset file with its scenario: `datasets/<scenario>/<source>/*.mcap`.
fn shipped() -> Vec<(Scenario, PathBuf)> {
    let mut out = Vec::new();
    for name in Scenario::list(&datasets()) {
        let s = Scenario::resolve(&name, &datasets()).unwrap();
        let mut sources: Vec<PathBuf> = std::fs::read_dir(datasets().join(&name))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        sources.sort();
        for dir in sources {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            files.sort();
            out.extend(files.into_iter().map(|f| (s.clone(), f)));
        }
    }
    assert!(out.len() >= 13, "{} shipped files", out.len());
    out
}

fn source(file: &Path, e: &Episode) -> CertSource {
    CertSource {
        file: file.display().to_string(),
        sha256: String::new(),
        episode: e.id(),
        kind: e.start.source.to_string(),
        name: e.start.source_name.clone(),
    }
}

/// All shipped episodes pass the consistency checks; the largest residuals per plant are
/// printed (`--nocapture`) and stay far inside the tolerances. Nominal validation of every
/// shipped episode never fails for a consistency reason.
#[test]
fn every_shipped_episode_is_consistent() {
    let mut per_plant: BTreeMap<&str, (Residuals, usize, usize)> = BTreeMap::new();
    let mut x0_residual: f64 = 0.0;
    for (s, file) in shipped() {
        let core = LinearCore::for_plant(&s.plant);
        let zoh = Zoh::new(&core, s.h);
        let ds = read_file(&file).unwrap();
        let entry = per_plant
            .entry(s.plant.plant().kind())
            .or_insert((Residuals::default(), 0, 0));
        for e in &ds.episodes {
            let label = format!("{}#{}", file.display(), e.id());
            let r = check_episode(&s, &core, e, &Tolerances::MEASURE).unwrap();
            entry.0 = entry.0.max(&r);
            entry.1 += 1;
            entry.2 += e.samples.len();
            if let Err(why) = check_episode(&s, &core, e, &Tolerances::CERTIFY) {
                panic!("{label}: {why}");
            }
            if let Some(d) = &e.start.init_offset {
                let x0 = s.init.state(d);
                for (a, b) in e.samples[0].x.iter().zip(x0.iter()) {
                    x0_residual = x0_residual.max((a - b).abs() / b.abs().max(1.0));
                }
            }
            if let Err(why) = validate(&s, &core, &zoh, e, source(&file, e)) {
                assert!(
                    !why.starts_with("step ") && !why.contains("first plant state"),
                    "{label}: {why}"
                );
            }
        }
    }
    eprintln!("largest consistency residuals of the shipped datasets (relative):");
    for (plant, (r, episodes, samples)) in &per_plant {
        eprintln!(
            "  {plant:<13} {episodes:>5} episodes {samples:>7} samples: |value| ≤ {:.3e}, \
             y {:.3e}, state {:.3e}, u {:.3e}, zero dynamics {:.3e}",
            r.magnitude, r.output, r.state, r.input, r.zero_dynamics
        );
    }
    eprintln!("  x_0 against x0(d): {x0_residual:.3e}");
    let t = Tolerances::CERTIFY;
    for (plant, (r, _, _)) in &per_plant {
        assert!(r.magnitude <= t.magnitude / 1e3, "{plant}: {r:?}");
        assert!(r.output <= t.output, "{plant}: {r:?}");
        assert!(r.state <= t.state / 1e3, "{plant}: {r:?}");
        assert!(r.input <= t.input / 1e3, "{plant}: {r:?}");
        assert!(r.zero_dynamics <= t.zero_dynamics / 1e2, "{plant}: {r:?}");
    }
    assert_eq!(x0_residual, 0.0);
}

fn rigid_object() -> (Scenario, PathBuf) {
    let s = Scenario::resolve("rigid-object", &datasets()).unwrap();
    let file = datasets().join("rigid-object/planner/rigid-object.mcap");
    (s, file)
}

/// A shipped episode that validates as a nominal.
fn valid_episode(s: &Scenario, file: &Path) -> Episode {
    let core = LinearCore::for_plant(&s.plant);
    let zoh = Zoh::new(&core, s.h);
    let ds = read_file(file).unwrap();
    ds.episodes
        .iter()
        .find(|e| validate(s, &core, &zoh, e, source(file, e)).is_ok())
        .expect("a valid shipped nominal")
        .clone()
}

/// Mutations of one sample of a shipped episode, each with what its reason must contain.
type Mutation = (&'static str, fn(&mut Episode), &'static [&'static str]);

const RIGID_MUTATIONS: &[Mutation] = &[
    (
        "y off by 5 m",
        |e| e.samples[17].y[0] += 5.0,
        &[
            "step 17: recorded y = [",
            "≠ C q = [",
            "(y must be the output of q)",
        ],
    ),
    (
        "x = 1e300",
        |e| e.samples[5].x[1] = 1e300,
        &[
            "step 5: recorded x[1] (Xdot) = 1e300",
            "not a plausible value",
        ],
    ),
    (
        "x = -1e300",
        |e| e.samples[5].x[4] = -1e300,
        &["step 5: recorded x[4] (theta) = -1e300"],
    ),
    (
        "wrong θ̇",
        |e| e.samples[17].x[5] += 0.1,
        &["step 17: recorded x[5] (thetadot) = ", "zero dynamics"],
    ),
    (
        "wrong θ",
        |e| e.samples[17].x[4] += 0.05,
        &["step 17: recorded u = [", "R(θ_k) ω_k"],
    ),
    (
        "u rotated",
        |e| {
            let u = e.samples[30].u.as_mut().unwrap();
            *u = vec![-u[1], u[0]];
        },
        &[
            "step 30: recorded u = [",
            "(u must be the plant input at t_k",
        ],
    ),
    (
        "u scaled",
        |e| {
            for v in e.samples[30].u.as_mut().unwrap() {
                *v *= 1.01;
            }
        },
        &["step 30: recorded u = ["],
    ),
    (
        "x[0..4] ≠ q",
        |e| e.samples[40].x[2] += 0.01,
        &["step 40: recorded q[2] = ", "x[2] (Y)", "T(x)"],
    ),
    (
        "q ≠ x[0..4]",
        |e| e.samples[40].q[2] += 0.01,
        &["defect", "the recorded q at step 40"],
    ),
    (
        "first θ̇ not x0(d)",
        |e| e.samples[0].x[5] = 0.1,
        &["first plant state", "x[5] (thetadot)"],
    ),
];

/// Each mutation of a shipped rigid-object nominal is rejected by `certify` with its field
/// named, listed like the other invalid episodes; the unmutated episode is certified.
#[test]
fn mutated_records_are_rejected_naming_the_field() {
    let (s, file) = rigid_object();
    let base = valid_episode(&s, &file);
    let core = LinearCore::for_plant(&s.plant);
    let zoh = Zoh::new(&core, s.h);
    let mut episodes = vec![base.clone()];
    for (i, (what, mutate, needles)) in RIGID_MUTATIONS.iter().enumerate() {
        let mut e = base.clone();
        mutate(&mut e);
        e.start.x0 = e.samples[0].x.clone();
        e.start.episode = i as u64 + 1;
        e.end.episode = i as u64 + 1;
        let why = validate(&s, &core, &zoh, &e, source(&file, &e)).unwrap_err();
        for needle in *needles {
            assert!(why.contains(needle), "{what}: `{why}` lacks `{needle}`");
        }
        episodes.push(e);
    }
    let dir = temp_dir();
    let out = dir.join("mutated.mcap");
    let meta = read_file(&file).unwrap().meta;
    let mut w = DatasetWriter::create_new(&out, &meta).unwrap();
    for e in &episodes {
        w.write_episode(e).unwrap();
    }
    w.finish().unwrap();
    let report = certify(&s, &[out], &CertifyOptions::default()).unwrap();
    assert_eq!(report.offered, episodes.len());
    assert_eq!(report.valid, 1, "{:?}", report.rejected);
    assert_eq!(report.rejected.len(), RIGID_MUTATIONS.len());
    for (rej, (what, _, needles)) in report.rejected.iter().zip(RIGID_MUTATIONS) {
        eprintln!("{what}: {}: {}", rej.episode, rej.reason);
        assert!(rej.reason.contains(needles[0]), "{what}: {}", rej.reason);
    }
    assert_eq!(report.certificate.trajectories.len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The quadrotor's recorded plant state is checked through `Ξ(q)`, its input through `Υ`.
#[test]
fn quadrotor_records_are_checked_through_the_flat_maps() {
    let s = Scenario::resolve("quadrotor-2d", &datasets()).unwrap();
    let file = datasets().join("quadrotor-2d/planner/quadrotor-2d.mcap");
    let base = valid_episode(&s, &file);
    let core = LinearCore::for_plant(&s.plant);
    let zoh = Zoh::new(&core, s.h);
    let cases: &[Mutation] = &[
        (
            "wrong θ̇",
            |e| e.samples[17].x[5] += 0.1,
            &["step 17: recorded x[5] (thetadot) = ", "≠ Ξ(q)[5]"],
        ),
        (
            "y off by 5 m",
            |e| e.samples[17].y[1] -= 5.0,
            &["step 17: recorded y = [", "≠ C q"],
        ),
        (
            "thrust scaled",
            |e| e.samples[30].u.as_mut().unwrap()[0] *= 1.01,
            &["step 30: recorded u = [", "Υ(q_k, ω_k)"],
        ),
        (
            "x = 1e300",
            |e| e.samples[9].x[3] = 1e300,
            &["step 9: recorded x[3] (Xdot) = 1e300"],
        ),
    ];
    for (what, mutate, needles) in cases {
        let mut e = base.clone();
        mutate(&mut e);
        let why = validate(&s, &core, &zoh, &e, source(&file, &e)).unwrap_err();
        for needle in *needles {
            assert!(why.contains(needle), "{what}: `{why}` lacks `{needle}`");
        }
    }
}

/// What FORMAT.md §6 tells a replaying tool: holding `ω_k` and driving the rigid object through
/// `F = R(θ(t)) ω_k` reproduces the recorded states of every shipped rigid-object episode;
/// holding the recorded `u_k` drifts, by centimetres for most episodes.
#[test]
fn replaying_held_omega_reproduces_the_record_held_u_does_not() {
    let mut drifts: Vec<(f64, f64)> = Vec::new();
    let mut worst_omega: f64 = 0.0;
    for (s, file) in shipped() {
        if s.plant.plant().kind() != "rigid-object" {
            continue;
        }
        let plant = s.plant.plant();
        for e in &read_file(&file).unwrap().episodes {
            let x0 = DVector::from_vec(e.samples[0].x.clone());
            let inputs = |f: fn(&playsafe_dataset::Sample) -> &Option<Vec<f64>>| {
                e.samples
                    .iter()
                    .filter_map(|smp| f(smp).as_ref().map(|v| DVector::from_vec(v.clone())))
                    .collect::<Vec<_>>()
            };
            let (omega, u) = (inputs(|smp| &smp.omega), inputs(|smp| &smp.u));
            let by_omega = simulate_through_transform(
                plant,
                s.transform(),
                &x0,
                &DVector::zeros(0),
                &omega,
                s.h,
                20,
            )
            .unwrap();
            let by_u = simulate_open_loop(plant, &x0, &u, s.h, 20);
            let mut drift: f64 = 0.0;
            for (k, smp) in e.samples.iter().enumerate() {
                let x = DVector::from_vec(smp.x.clone());
                let scale = x.amax().max(1.0);
                worst_omega = worst_omega.max((&by_omega[k].x - &x).amax() / scale);
                drift = drift.max((by_u[k][0] - x[0]).hypot(by_u[k][2] - x[2]));
            }
            let last = e.samples.len() - 1;
            let end =
                (by_u[last][0] - e.samples[last].x[0]).hypot(by_u[last][2] - e.samples[last].x[2]);
            drifts.push((drift, end));
        }
    }
    let stat = |f: fn(&(f64, f64)) -> f64| {
        let mut v: Vec<f64> = drifts.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2], v[v.len() - 1])
    };
    let (lo, mid, hi) = stat(|d| d.0);
    let (elo, emid, ehi) = stat(|d| d.1);
    eprintln!(
        "{} rigid-object episodes: replay with ω held: max |x − recorded| {worst_omega:.2e} \
         (relative); with u held: largest position drift min {:.2} / median {:.2} / max {:.2} cm, \
         at the last sample {:.2} / {:.2} / {:.2} cm",
        drifts.len(),
        lo * 100.0,
        mid * 100.0,
        hi * 100.0,
        elo * 100.0,
        emid * 100.0,
        ehi * 100.0
    );
    assert!(worst_omega < 1e-9, "{worst_omega:e}");
    // Every episode drifts under held u: centimetres for most, at least 0.3 mm for all (the
    // least in rigid-object-velocity, which starts at θ = 0 with the thrust nearly aligned).
    assert!(lo > 3e-4, "{drifts:?}");
    assert!(mid > 5e-3, "{drifts:?}");
}

/// A fresh temporary folder (the crate has no `tempfile` dependency).
fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "playsafe-consistency-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
