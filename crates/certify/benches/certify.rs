//! Benchmarks of the certification pipeline: one tube SDP, the α search for one nominal, a
//! full scenario certification from the shipped datasets, and blending.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use playsafe_certify::validate::{offset_map, validate};
use playsafe_certify::{certify, CertifyOptions};
use playsafe_dataset::read_file;
use playsafe_flat::{LinearCore, Zoh};
use playsafe_lmi::{best_tube, solve_tube, AlphaSearch, TubeProblem};
use playsafe_plants::Scenario;

fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

fn benches(c: &mut Criterion) {
    let s = Scenario::resolve("rigid-object", &datasets()).unwrap();
    let core = LinearCore::for_plant(&s.plant);
    let pi = offset_map(&s).unwrap();
    let file = datasets().join("rigid-object/planner/rigid-object.mcap");
    let ds = read_file(&file).unwrap();
    let source = playsafe_certify::format::CertSource {
        file: file.display().to_string(),
        sha256: String::new(),
        episode: 4,
        kind: "planner".into(),
        name: String::new(),
    };
    let cand = validate(&s, &core, &Zoh::new(&core, s.h), &ds.episodes[4], source).unwrap();
    let (rho_y, rho_u, _) = cand.budgets(0.3).unwrap();
    c.bench_function("tube SDP (rigid object, one α)", |b| {
        b.iter(|| {
            solve_tube(&TubeProblem {
                a: &core.a,
                b: &core.b,
                c: &core.cy,
                pi: &pi,
                alpha: 0.3,
                rho_y,
                rho_u,
            })
            .unwrap()
        })
    });
    let search = AlphaSearch::default();
    c.bench_function("α search (rigid object, one nominal)", |b| {
        b.iter(|| {
            best_tube(
                &core.a,
                &core.b,
                &core.cy,
                &pi,
                |a| cand.budgets(a).map(|x| (x.0, x.1)),
                &search,
            )
            .unwrap()
        })
    });
    let mut group = c.benchmark_group("certify");
    group.sample_size(10);
    for name in [
        "rigid-object",
        "rigid-object-maze",
        "quadrotor-2d",
        "car-sbend",
        "car-heading",
        "point-mass-velocity",
    ] {
        let s = Scenario::resolve(name, &datasets()).unwrap();
        let files = vec![datasets()
            .join(name)
            .join("planner")
            .join(format!("{name}.mcap"))];
        group.bench_function(name, |b| {
            b.iter(|| certify(&s, &files, &CertifyOptions::default()).unwrap())
        });
    }
    group.finish();
    blending(c);
}

/// Blending (DESIGN.md §2.3) on `point-mass-velocity`: one blend of two planned parents
/// (retime, convex combination, the nonlinear run, validation and the α search), and the
/// whole `fill` from the two plays the greedy cover picks first.
fn blending(c: &mut Criterion) {
    use playsafe_certify::blend::{blend_one, fill, BlendOptions, Parent};
    let name = "point-mass-velocity";
    let s = Scenario::resolve(name, &datasets()).unwrap();
    let file = datasets()
        .join(name)
        .join("planner")
        .join(format!("{name}.mcap"));
    let opts = CertifyOptions::default();
    let cert = certify(&s, std::slice::from_ref(&file), &opts)
        .unwrap()
        .certificate;
    let episodes = read_file(&file).unwrap().episodes;
    let certifier = playsafe_certify::Certifier::new(&s, &opts).unwrap();
    let pool: Vec<Parent> = cert.trajectories[..2]
        .iter()
        .map(|t| {
            let e = episodes
                .iter()
                .find(|e| e.id() == t.source.episode)
                .unwrap();
            let source = playsafe_certify::format::CertSource {
                file: file.display().to_string(),
                sha256: String::new(),
                episode: e.id(),
                kind: "planner".into(),
                name: String::new(),
            };
            Parent::of(&certifier.tube(e, source).unwrap())
        })
        .collect();
    let blend = BlendOptions::default();
    let core = LinearCore::for_plant(&s.plant);
    let (short, long) = if pool[0].candidate.nominal.steps() < pool[1].candidate.nominal.steps() {
        (&pool[0], &pool[1])
    } else {
        (&pool[1], &pool[0])
    };
    let mut group = c.benchmark_group("blend");
    group.sample_size(10);
    group.bench_function("retime (4.6 s to 12 s)", |b| {
        b.iter(|| {
            playsafe_flat::blend::retime(
                &core,
                &short.candidate.nominal,
                long.candidate.nominal.steps(),
                &blend.retime,
            )
            .unwrap()
        })
    });
    let mid: Vec<f64> = (0..4)
        .map(|i| 0.5 * (pool[0].candidate.d[i] + pool[1].candidate.d[i]))
        .collect();
    group.bench_function("blend_one (two parents, run and tube)", |b| {
        b.iter(|| blend_one(&s, &pool, &[(0, 0.5), (1, 0.5)], &mid, &opts, &blend).unwrap())
    });
    group.bench_function("fill (2 plays to a complete cover)", |b| {
        b.iter(|| {
            let f = fill(&s, &pool, &opts, &blend, "bench", &mut |_| {}).unwrap();
            assert!(f.cover.complete());
        })
    });
    group.finish();
}

criterion_group!(certify_benches, benches);
criterion_main!(certify_benches);
