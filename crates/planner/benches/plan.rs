//! One plan per shipped scenario (grid search + SCP + nonlinear validation), from Init's centre.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use playsafe_planner::{plan, PlanSettings};
use playsafe_plants::Scenario;

fn plans(c: &mut Criterion) {
    let datasets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for name in Scenario::list(&datasets) {
        let scenario = Scenario::resolve(&name, &datasets).expect("shipped scenario");
        let d = scenario.init.center();
        let settings = PlanSettings::default();
        group.bench_function(&name, |b| {
            b.iter(|| plan(&scenario, &d, &settings).expect("the shipped scenarios are plannable"))
        });
    }
    group.finish();
}

criterion_group!(benches, plans);
criterion_main!(benches);
