//! Round trips, determinism and the on-disk layout of files the writer produces.

use std::collections::BTreeSet;

use crate::common::*;
use playsafe_dataset::*;
use proptest::prelude::*;
use serde_json::{json, Value};

fn finite_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => prop::num::f64::POSITIVE
            | prop::num::f64::NEGATIVE
            | prop::num::f64::NORMAL
            | prop::num::f64::SUBNORMAL
            | prop::num::f64::ZERO,
        1 => prop::sample::select(vec![
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            -0.0,
            1e300,
            0.1 + 0.2,
        ]),
    ]
}

fn vec_f64(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(finite_f64(), len)
}

prop_compose! {
    fn arb_sample(dims: Dims, k: u64, h: f64, terminal: bool)(
        x in vec_f64(dims.n),
        q in vec_f64(dims.nq),
        y in vec_f64(dims.m),
        u in vec_f64(dims.m),
        w in vec_f64(dims.m),
    ) -> Sample {
        Sample {
            k,
            t: k as f64 * h,
            x,
            q,
            y,
            u: (!terminal).then_some(u),
            omega: (!terminal).then_some(w),
        }
    }
}

fn arb_episode(id: u64) -> impl Strategy<Value = Episode> {
    (1usize..5, 1usize..9, 1usize..4, 0u64..6, 1e-4f64..10.0).prop_flat_map(
        move |(n, nq, m, k_steps, h)| {
            let dims = Dims { n, nq, m };
            let samples: Vec<_> = (0..=k_steps)
                .map(|k| arb_sample(dims, k, h, k == k_steps))
                .collect();
            let settings = prop::collection::btree_map(
                "[a-z_]{1,8}",
                prop_oneof![
                    finite_f64().prop_map(|v| json!(v)),
                    "\\PC{0,12}".prop_map(Value::String),
                    any::<i64>().prop_map(|v| json!(v)),
                ],
                0..4,
            );
            (
                samples,
                settings,
                prop::option::of(prop::collection::vec(finite_f64(), 0..4)),
                prop::sample::select(SourceKind::ALL.to_vec()),
                prop::sample::select(Outcome::ALL.to_vec()),
                "\\PC{0,16}",
            )
                .prop_map(move |(samples, settings, d, source, outcome, name)| {
                    let x0 = samples[0].x.clone();
                    Episode {
                        start: EpisodeStart {
                            episode: id,
                            scenario: "rigid-object".into(),
                            source,
                            source_name: name,
                            settings: Value::Object(settings.into_iter().collect()),
                            h,
                            dims,
                            x0,
                            init_offset: d,
                        },
                        samples,
                        end: EpisodeEnd {
                            episode: id,
                            outcome,
                            steps: k_steps,
                        },
                    }
                })
        },
    )
}

fn arb_episodes() -> impl Strategy<Value = Vec<Episode>> {
    prop::collection::btree_set(any::<u64>(), 0..4).prop_flat_map(|ids: BTreeSet<u64>| {
        ids.into_iter().rev().map(arb_episode).collect::<Vec<_>>()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn round_trip_is_bit_exact(episodes in arb_episodes(), toml in "\\PC{0,64}") {
        let meta = FileMeta { scenario_toml: toml, ..meta() };
        let bytes = write_bytes(&meta, &episodes);
        let ds = read_bytes("prop.mcap", &bytes, &ReadOptions::default()).unwrap();
        prop_assert_eq!(&ds.meta, &meta);
        prop_assert!(ds.warnings.is_empty());
        prop_assert_eq!(ds.episodes.len(), episodes.len());
        for (got, want) in ds.episodes.iter().zip(&episodes) {
            prop_assert_eq!(got, want);
            prop_assert_eq!(float_bits(got), float_bits(want));
        }
        // Same episodes, same bytes.
        prop_assert_eq!(write_bytes(&meta, &episodes), bytes);
    }
}

#[test]
fn determinism_byte_identical_files() {
    let eps: Vec<_> = (0..5).map(|i| episode(10 + i, 3 + 7 * i)).collect();
    let a = write_bytes(&meta(), &eps);
    let b = write_bytes(&meta(), &eps);
    assert_eq!(a, b);
    // Also through a real file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.mcap");
    let mut w = DatasetWriter::create_new(&path, &meta()).unwrap();
    for e in &eps {
        w.write_episode(e).unwrap();
    }
    w.finish().unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), a);
    // A different episode gives different bytes.
    let mut eps2 = eps.clone();
    eps2[2].samples[1].x[0] = f64::from_bits(eps2[2].samples[1].x[0].to_bits() + 1);
    assert_ne!(write_bytes(&meta(), &eps2), a);
}

#[test]
fn file_read_from_disk_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rt.mcap");
    let eps = vec![episode(3, 0), episode(1, 12), episode(2, 1)];
    let mut w = DatasetWriter::create_new(&path, &meta()).unwrap();
    for e in &eps {
        w.write_episode(e).unwrap();
    }
    assert_eq!(w.episodes_written(), 3);
    w.finish().unwrap();
    let ds = read_file(&path).unwrap();
    assert_eq!(ds.path, path);
    assert_eq!(ds.meta, meta());
    assert_eq!(ds.episodes, eps, "in writing order, not id order");
    assert_eq!(ds.episode(1).unwrap().samples.len(), 13);
    assert_eq!(ds.episode(3).unwrap().steps(), 0);
    let recovered = read_file_with(
        &path,
        &ReadOptions {
            recover: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(recovered.episodes, eps);
    assert!(recovered.warnings.is_empty(), "{:?}", recovered.warnings);
}

#[test]
fn zero_episode_file() {
    let bytes = write_bytes(&meta(), &[]);
    let ds = read_bytes("empty.mcap", &bytes, &ReadOptions::default()).unwrap();
    assert!(ds.episodes.is_empty());
    assert_eq!(ds.meta, meta());
}

/// The layout FORMAT.md promises: metadata, schemas and channels, one zstd chunk per (short)
/// episode, the simulated clock, increasing sequence numbers.
#[test]
fn layout_matches_format_md() {
    let eps = vec![episode(0, 4), episode(7, 2)];
    let bytes = write_bytes(&meta(), &eps);
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    // Chunk 0: schemas and channels; then one chunk per episode.
    assert_eq!(summary.chunk_indexes.len(), 3);
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
    assert_eq!(summary.metadata_indexes.len(), 1);
    let md = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
    assert_eq!(md.name, "playsafe");
    let keys: Vec<&str> = md.metadata.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        ["format", "program", "scenario", "scenario_toml", "version"]
    );
    assert_eq!(md.metadata["format"], "playsafe-dataset/1");
    assert_eq!(md.metadata["scenario_toml"], meta().scenario_toml);
    let mut schemas: Vec<_> = summary
        .schemas
        .values()
        .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec()))
        .collect();
    schemas.sort();
    assert_eq!(
        schemas,
        vec![
            (
                "playsafe.EpisodeEnd".into(),
                "jsonschema".into(),
                EPISODE_END_SCHEMA.as_bytes().to_vec()
            ),
            (
                "playsafe.EpisodeStart".into(),
                "jsonschema".into(),
                EPISODE_START_SCHEMA.as_bytes().to_vec()
            ),
            (
                "playsafe.Sample".into(),
                "jsonschema".into(),
                SAMPLE_SCHEMA.as_bytes().to_vec()
            ),
        ]
    );

    let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(msgs.len(), (1 + 5 + 1) + (1 + 3 + 1));
    for (i, m) in msgs.iter().enumerate() {
        assert_eq!(m.sequence, i as u32);
        assert_eq!(m.publish_time, m.log_time);
        assert_eq!(m.channel.message_encoding, "json");
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        assert!(v["episode"].is_u64(), "every message names its episode");
    }
    let times: Vec<u64> = msgs.iter().map(|m| m.log_time).collect();
    let h_ns = 50_000_000;
    let first: Vec<u64> = (0..5).map(|k| k * h_ns).collect();
    assert_eq!(times[0], 0);
    assert_eq!(&times[1..6], &first[..]);
    assert_eq!(times[6], 4 * h_ns);
    // Episode 2 starts 1 s after episode 1's last sample.
    let base = 4 * h_ns + EPISODE_GAP_NS;
    assert_eq!(times[7], base);
    assert_eq!(&times[8..11], &[base, base + h_ns, base + 2 * h_ns]);
    assert_eq!(times[11], base + 2 * h_ns);
    assert_eq!(msgs[0].channel.topic, TOPIC_START);
    assert_eq!(msgs[1].channel.topic, TOPIC_SAMPLE);
    assert_eq!(msgs[6].channel.topic, TOPIC_END);
    // The terminal sample carries explicit nulls.
    let terminal: Value = serde_json::from_slice(&msgs[5].data).unwrap();
    assert_eq!(terminal["u"], Value::Null);
    assert_eq!(terminal["omega"], Value::Null);
    assert_eq!(terminal["k"], 4);
}

/// Episodes longer than one chunk are split over several; each chunk still holds one episode.
#[test]
fn long_episode_spans_chunks() {
    let eps = vec![episode(1, 3), episode(2, 6000), episode(3, 2)];
    let bytes = write_bytes(&meta(), &eps);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        summary.chunk_indexes.len() >= 5,
        "{}",
        summary.chunk_indexes.len()
    );
    let ds = read_bytes("long.mcap", &bytes, &ReadOptions::default()).unwrap();
    assert_eq!(ds.episodes, eps);
}

/// Episodes may be interleaved in a file written by another recorder: keyed by id, returned in
/// the order of their start messages.
#[test]
fn interleaved_episodes_from_another_recorder() {
    let (mut r, ids) = Raw::standard();
    r.value(ids[0], &raw_start(9));
    r.value(ids[0], &raw_start(4));
    for k in 0..=2 {
        r.value(ids[1], &raw_sample(4, k, 2));
        r.value(ids[1], &raw_sample(9, k, 3));
    }
    r.value(ids[2], &raw_end(4, 2));
    r.value(ids[1], &raw_sample(9, 3, 3));
    r.value(ids[2], &raw_end(9, 3));
    let ds = read_bytes("inter.mcap", &r.finish(), &ReadOptions::default()).unwrap();
    let order: Vec<u64> = ds.episodes.iter().map(|e| e.id()).collect();
    assert_eq!(order, [9, 4]);
    assert_eq!(ds.episodes[0].samples.len(), 4);
    assert_eq!(ds.episodes[1].samples.len(), 3);
    assert_eq!(ds.episodes[1].end.outcome, Outcome::Timeout);
    assert_eq!(ds.meta.program, "raw-test");
}

/// Integers where numbers are expected are fine (JSON has one number type); uncompressed chunks
/// and extra unrelated metadata records are fine too.
#[test]
fn lenient_where_the_format_allows() {
    let (mut r, ids) = Raw::standard();
    r.msg(
        ids[0],
        r#"{"episode":0,"scenario":"point-mass","source":"human","source_name":"ann",
            "settings":{"difficulty":2},"h":1,"dims":{"n":2,"nq":2,"m":1},"x0":[0,1],
            "init_offset":[0.5,-0.5]}"#,
    );
    r.msg(
        ids[1],
        r#"{"episode":0,"k":0,"t":0,"x":[0,1],"q":[0,1],"y":[0],"u":[2],"omega":[2]}"#,
    );
    r.msg(
        ids[1],
        r#"{ "episode" : 0, "k" : 1, "t" : 1.0, "x" : [1, 1], "q" : [1, 1], "y" : [1],
             "u" : null, "omega" : null }"#,
    );
    r.msg(ids[2], r#"{"episode":0,"outcome":"goal","steps":1}"#);
    r.metadata_named("foxglove-layout", &[("anything", "goes")]);
    let ds = read_bytes("lenient.mcap", &r.finish(), &ReadOptions::default()).unwrap();
    let e = &ds.episodes[0];
    assert_eq!(e.start.source, SourceKind::Human);
    assert_eq!(e.start.init_offset, Some(vec![0.5, -0.5]));
    assert_eq!(e.samples[1].x, vec![1.0, 1.0]);
}
