//! Benchmark of `scene_mcap` (what `playsafe export-scene` costs beyond loading and checking
//! the certificate) on shipped certificates: point-mass-velocity (20 tubes, 599 steps),
//! rigid-object.sampled (6 tubes, the §4.2 radii recursion) and corridors (1 tube, 1,559
//! steps). Throughput is in tube steps drawn (the disks of all frames).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use playsafe_plants::Scenario;
use playsafe_scene::{scene_mcap, Provenance};

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut g = c.benchmark_group("scene");
    g.measurement_time(Duration::from_secs(5));
    for name in ["point-mass-velocity", "rigid-object.sampled", "corridors"] {
        let path = root.join("certificates").join(format!("{name}.cert.json"));
        let cert = playsafe_certify::read_certificate(&path).unwrap();
        let s = Scenario::resolve(&cert.scenario.name, &root.join("datasets")).unwrap();
        let steps: u64 = cert
            .trajectories
            .iter()
            .map(|t| t.goal_step as u64 + 1)
            .sum();
        let provenance = Provenance {
            certificate: path.display().to_string(),
            sha256: String::new(),
            verdict: "valid".into(),
        };
        g.throughput(Throughput::Elements(steps));
        g.bench_function(name, |b| {
            b.iter(|| scene_mcap(&cert, &s, &provenance).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
