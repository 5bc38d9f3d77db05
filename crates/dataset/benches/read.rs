//! Benchmark of the reader: `read_file` on a planner-shaped dataset of 200 episodes × 600
//! samples (rigid-object dimensions n = 6, nq = 4, m = 2), written once into a temporary
//! directory. Criterion's throughput is in sample messages, so `time / 120 000` is the cost of
//! one sample (its decoding, validation and share of chunk decompression and CRC).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use playsafe_dataset::{
    read_file, DatasetWriter, Dims, Episode, EpisodeEnd, EpisodeStart, FileMeta, Outcome, Sample,
    SourceKind,
};
use serde_json::json;

const EPISODES: u64 = 200;
/// Samples per episode (`k = 0..=K` with `K = SAMPLES - 1`).
const SAMPLES: u64 = 600;

/// A smooth, valid episode with "messy" floats (full 17-digit mantissas, like planner output).
fn episode(id: u64) -> Episode {
    let h = 0.05;
    let steps = SAMPLES - 1;
    let phase = id as f64 * 0.37;
    let x_at = |k: u64| {
        let t = k as f64 * h;
        vec![
            (t + phase).sin(),
            (t * 0.5 + phase).cos(),
            1.0 - t * t / 3.0,
            (t / 7.0).exp(),
            phase * t / 3.0,
            -(t + 1.0).ln(),
        ]
    };
    let start = EpisodeStart {
        episode: id,
        scenario: "rigid-object".into(),
        source: SourceKind::Planner,
        source_name: "bench-planner".into(),
        settings: json!({"alpha": 0.25, "solver": "clarabel", "k_g": steps}),
        h,
        dims: Dims { n: 6, nq: 4, m: 2 },
        x0: x_at(0),
        init_offset: Some(vec![0.1, -0.05]),
    };
    let samples = (0..=steps)
        .map(|k| {
            let x = x_at(k);
            let kf = k as f64;
            Sample {
                k,
                t: kf * h,
                q: vec![x[0], x[1], x[2], x[3]],
                y: vec![x[0], x[2]],
                u: (k < steps).then(|| vec![(kf * 0.1).sin() / 3.0, -(kf * 0.2).cos() / 7.0]),
                omega: (k < steps).then(|| vec![(kf * 0.3).cos() * 1e-3, (kf + phase).sqrt()]),
                x,
            }
        })
        .collect();
    Episode {
        start,
        samples,
        end: EpisodeEnd {
            episode: id,
            outcome: Outcome::Goal,
            steps,
        },
    }
}

fn benches(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bench.mcap");
    let meta = FileMeta {
        scenario_name: "rigid-object".into(),
        scenario_toml: "[plant]\nkind = \"rigid-object\"\n".into(),
        program: "playsafe-bench".into(),
        version: "0".into(),
    };
    let file = std::fs::File::create(&path).expect("create");
    let mut w = DatasetWriter::new(std::io::BufWriter::new(file), &meta).expect("writer");
    for id in 0..EPISODES {
        w.write_episode(&episode(id)).expect("valid episode");
    }
    drop(w.finish().expect("finish"));
    let bytes = std::fs::metadata(&path).expect("metadata").len();
    let ds = read_file(&path).expect("readable");
    assert_eq!(ds.episodes.len() as u64, EPISODES);
    eprintln!(
        "bench dataset: {EPISODES} episodes × {SAMPLES} samples, {:.1} MB",
        bytes as f64 / 1e6
    );

    let mut g = c.benchmark_group("read");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .throughput(Throughput::Elements(EPISODES * SAMPLES));
    g.bench_function("read_file 200×600 (per sample message)", |b| {
        b.iter(|| read_file(&path).expect("readable"))
    });
    g.finish();
}

criterion_group!(read, benches);
criterion_main!(read);
