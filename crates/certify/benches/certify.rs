//! Benchmarks of the certification pipeline: one tube SDP, the α search for one nominal, and
//! a full scenario certification from the shipped datasets.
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
}

criterion_group!(certify_benches, benches);
criterion_main!(certify_benches);
