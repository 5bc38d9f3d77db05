//! Benchmark of the bag reader on the shipped fixtures (`tests/bags/`, 602 messages a topic):
//! `read_poses` of ROS 2 `nav_msgs/msg/Odometry` (CDR by its parsed definition), of a
//! `tf2_msgs/msg/TFMessage`'s child frame, of Foxglove's `PoseInFrame` and `PosesInFrame` in
//! protobuf and of `PoseInFrame` in JSON, and `topics` (the walk alone). Criterion's throughput
//! is in messages of the topic read, so `time / 602` is the cost of one message (its share of
//! the walk over the whole file, chunk decompression and CRC included).
#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use playsafe_bag::{read_poses, topics, Pick};
use playsafe_dataset::ReadLimits;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/bags")
        .join(name)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("bag");
    g.measurement_time(Duration::from_secs(5));
    g.throughput(Throughput::Elements(602));
    let limits = ReadLimits::DEFAULT;
    let cases: [(&str, &str, &str, Pick<'_>); 5] = [
        ("odometry_cdr", "teleop.mcap", "/odom", Pick::default()),
        (
            "tf_child_frame",
            "teleop.mcap",
            "/tf",
            Pick {
                child_frame: Some("base_link"),
                pose_index: None,
            },
        ),
        (
            "pose_in_frame_protobuf",
            "foxglove.mcap",
            "/pose",
            Pick::default(),
        ),
        (
            "poses_in_frame_protobuf",
            "foxglove.mcap",
            "/poses",
            Pick {
                child_frame: None,
                pose_index: Some(1),
            },
        ),
        (
            "pose_in_frame_json",
            "foxglove.mcap",
            "/pose_json",
            Pick::default(),
        ),
    ];
    for (name, file, topic, pick) in cases {
        let path = fixture(file);
        g.bench_function(name, |b| {
            b.iter(|| {
                let p = read_poses(&path, topic, &pick, &limits, 1 << 20, false).unwrap();
                assert_eq!(p.samples.len(), 602);
                p
            })
        });
    }
    let path = fixture("teleop.mcap");
    g.bench_function("topics", |b| {
        b.iter(|| topics(&path, &limits, false).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
