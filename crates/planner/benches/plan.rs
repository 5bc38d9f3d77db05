//! One plan per world (grid search, route timing, arrival search, coarse-to-fine SCP and the
//! nonlinear validation), from Init's centre: every shipped scenario and the two benchmark
//! worlds of `benches/worlds/` (a 20-obstacle forest and a 9-box zig-zag). The median over
//! starts is printed by `cargo run --release -p playsafe-planner --example plan_times`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use playsafe_planner::{plan, PlanSettings};
use playsafe_plants::Scenario;

fn plans(c: &mut Criterion) {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let datasets = here.join("../../datasets");
    let mut worlds: Vec<(String, Scenario)> = Scenario::list(&datasets)
        .into_iter()
        .map(|name| {
            let s = Scenario::resolve(&name, &datasets).expect("shipped scenario");
            (name, s)
        })
        .collect();
    for name in ["forest", "zigzag"] {
        let path = here.join(format!("benches/worlds/{name}.toml"));
        worlds.push((name.into(), Scenario::load(&path).expect("benchmark world")));
    }
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for (name, scenario) in &worlds {
        let d = scenario.init.center();
        let settings = PlanSettings::default();
        group.bench_function(name, |b| {
            b.iter(|| plan(scenario, &d, &settings).expect("every benchmark world is plannable"))
        });
    }
    group.finish();
}

criterion_group!(benches, plans);
criterion_main!(benches);
