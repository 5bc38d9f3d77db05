//! Time to check each shipped certificate with the independent checker.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use playsafe_check::{check_str, CheckOptions};

fn shipped(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../certificates");
    let mut group = c.benchmark_group("check");
    group.sample_size(20);
    for name in [
        "point-mass",
        "rigid-object",
        "rigid-object-wide",
        "rigid-object-maze",
        "quadrotor-2d",
        "car-heading",
        "point-mass-velocity",
    ] {
        let path = dir.join(format!("{name}.cert.json"));
        if name == "quadrotor-2d" && !path.exists() {
            continue; // not shipped yet
        }
        let text = std::fs::read_to_string(path).unwrap();
        let opts = CheckOptions::default();
        group.bench_function(name, |b| {
            b.iter(|| assert!(check_str(&text, &opts).is_valid()))
        });
    }
    group.finish();
}

criterion_group!(benches, shipped);
criterion_main!(benches);
