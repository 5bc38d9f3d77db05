//! The reader rejects hostile files (built with the mcap crate directly) with errors that name
//! the file and, where known, the episode, step, field and value.

use crate::common::*;
use playsafe_dataset::*;
use serde_json::{json, Value};

const PATH: &str = "datasets/point-mass/external/hostile.mcap";

/// Reads `bytes` strictly and in recover mode (content errors are errors in both), checks the
/// file is named, and returns the rest of the message.
fn rejected(bytes: &[u8]) -> (String, DatasetError) {
    let strict = read_bytes(PATH, bytes, &ReadOptions::default()).expect_err("must be rejected");
    let recover = read_bytes(
        PATH,
        bytes,
        &ReadOptions {
            recover: true,
            ..Default::default()
        },
    )
    .expect_err("content errors are errors in recover mode too");
    assert_eq!(strict.to_string(), recover.to_string());
    let msg = strict.to_string();
    let prefix = format!("{PATH}: ");
    assert!(msg.starts_with(&prefix), "{msg}");
    (msg[prefix.len()..].to_string(), strict)
}

/// A standard file with one good episode, then whatever `f` writes.
fn file_with(f: impl FnOnce(&mut Raw, [u16; 3])) -> Vec<u8> {
    let (mut r, ids) = Raw::standard();
    r.episode(ids, 0, 2);
    f(&mut r, ids);
    r.finish()
}

fn sample_with(id: u64, k: u64, k_steps: u64, edit: impl FnOnce(&mut Value)) -> Value {
    let mut v = raw_sample(id, k, k_steps);
    edit(&mut v);
    v
}

#[test]
fn baseline_raw_file_is_valid() {
    let bytes = file_with(|r, ids| r.episode(ids, 1, 3));
    let ds = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap();
    assert_eq!(ds.episodes.len(), 2);
}

#[test]
fn nan_smuggled_as_null() {
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 3));
        r.value(ids[1], &sample_with(1, 1, 3, |v| v["q"][1] = Value::Null));
    });
    let (msg, err) = rejected(&bytes);
    assert!(
        msg.starts_with("episode 1, step 1: field q[1] is null (numbers must be finite"),
        "{msg}"
    );
    assert_eq!((err.episode, err.step), (Some(1), Some(1)));
    // And as a bare null where a single number belongs.
    let bytes = file_with(|r, ids| {
        let mut s = raw_start(1);
        s["h"] = Value::Null;
        r.value(ids[0], &s);
    });
    assert!(rejected(&bytes).0.starts_with("episode 1: field h is null"));
}

#[test]
fn non_json_numbers() {
    for (text, what) in [
        ("1e400", "number out of range"),
        ("NaN", "NaN"),
        ("Infinity", "Infinity"),
    ] {
        let bytes = file_with(|r, ids| {
            r.value(ids[0], &raw_start(1));
            r.msg(
                ids[1],
                &format!(
                    r#"{{"episode":1,"k":0,"t":0,"x":[0,{text}],"q":[0,0],"y":[0],"u":[1],"omega":[1]}}"#
                ),
            );
        });
        let (msg, err) = rejected(&bytes);
        assert!(
            msg.starts_with("malformed JSON in a playsafe.Sample message"),
            "{msg}"
        );
        assert!(msg.contains(what), "{msg}");
        assert!(matches!(err.kind, ErrorKind::Json { .. }));
    }
    let bytes = file_with(|r, ids| r.msg(ids[2], "{\"episode\": 0,"));
    assert!(rejected(&bytes)
        .0
        .starts_with("malformed JSON in a playsafe.EpisodeEnd message"));
}

#[test]
fn wrong_types_and_unknown_fields() {
    let cases: Vec<(Value, &str)> = vec![
        (
            sample_with(1, 0, 2, |v| v["x"] = json!("0,0")),
            "episode 1, step 0: field x must be an array of numbers, found the string \"0,0\"",
        ),
        (
            sample_with(1, 0, 2, |v| v["x"][0] = json!(true)),
            "episode 1, step 0: field x[0] must be a number, found true",
        ),
        (
            sample_with(1, 0, 2, |v| v["k"] = json!("0")),
            "episode 1: field k must be a non-negative integer, found the string \"0\"",
        ),
        (
            sample_with(1, 0, 2, |v| v["extra"] = json!(1)),
            "episode 1, step 0: field extra is not a field of playsafe.Sample",
        ),
        (
            sample_with(1, 0, 2, |v| {
                v.as_object_mut().unwrap().remove("omega");
            }),
            "episode 1, step 0: field omega is missing",
        ),
        (
            sample_with(1, 0, 2, |v| v["episode"] = json!(-1)),
            "step 0: field episode must be a non-negative integer, found the number -1",
        ),
    ];
    for (sample, want) in cases {
        let bytes = file_with(|r, ids| {
            r.value(ids[0], &raw_start(1));
            r.value(ids[1], &sample);
        });
        let (msg, _) = rejected(&bytes);
        assert!(msg.starts_with(want), "got {msg}\nwant {want}");
    }
}

#[test]
fn dimension_mismatch() {
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 2));
        r.value(
            ids[1],
            &sample_with(1, 1, 2, |v| v["y"] = json!([1.0, 2.0])),
        );
    });
    assert_eq!(
        rejected(&bytes).0,
        "episode 1, step 1: field y has length 2, expected m = 1"
    );
    let bytes = file_with(|r, ids| {
        let mut s = raw_start(1);
        s["x0"] = json!([0.0]);
        r.value(ids[0], &s);
    });
    assert_eq!(
        rejected(&bytes).0,
        "episode 1: field x0 has length 1, expected n = 2"
    );
    let bytes = file_with(|r, ids| {
        let mut s = raw_start(1);
        s["dims"]["nq"] = json!(0);
        r.value(ids[0], &s);
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1: field dims.nq is 0"));
}

#[test]
fn out_of_order_samples() {
    // k skips.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 3));
        r.value(ids[1], &raw_sample(1, 2, 3));
    });
    let (msg, err) = rejected(&bytes);
    assert!(
        msg.starts_with("episode 1, step 2: sample k = 2 follows k = 0, expected k = 1"),
        "{msg}"
    );
    assert!(matches!(err.kind, ErrorKind::Order(_)));
    // k repeats.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 3));
        r.value(ids[1], &raw_sample(1, 0, 3));
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1, step 0: sample k = 0 follows k = 0"));
    // First sample not 0.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 1, 3));
    });
    assert!(rejected(&bytes).0.starts_with(
        "episode 1, step 1: sample k = 1 is the episode's first sample, expected k = 0"
    ));
    // Sample before its start.
    let bytes = file_with(|r, ids| r.value(ids[1], &raw_sample(5, 0, 1)));
    assert_eq!(
        rejected(&bytes).0,
        "episode 5, step 0: sample for an episode that has not started (no start message before it)"
    );
    // Sample after its end.
    let bytes = file_with(|r, ids| r.value(ids[1], &raw_sample(0, 3, 3)));
    assert_eq!(
        rejected(&bytes).0,
        "episode 0, step 3: sample k = 3 after the episode's end message"
    );
    // End before start, second end, duplicate start.
    let bytes = file_with(|r, ids| r.value(ids[2], &raw_end(6, 0)));
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 6: end message for an episode that has not started"));
    let bytes = file_with(|r, ids| r.value(ids[2], &raw_end(0, 2)));
    assert_eq!(rejected(&bytes).0, "episode 0: a second end message");
    let bytes = file_with(|r, ids| r.value(ids[0], &raw_start(0)));
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 0: duplicate episode id 0"));
}

#[test]
fn time_presence_and_steps_inconsistencies() {
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &sample_with(1, 0, 2, |v| v["t"] = json!(0.001)));
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1, step 0: field t = 0.001 but k·h = 0 · 0.5 = 0.0"));
    // u on the last sample (no terminal sample before the end).
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 2));
        r.value(ids[2], &raw_end(1, 0));
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1: end message follows sample k = 0 which has inputs"));
    // A sample after the terminal one.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 0));
        r.value(ids[1], &raw_sample(1, 1, 2));
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1, step 1: sample k = 1 follows the terminal sample k = 0"));
    // omega without u.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &sample_with(1, 0, 2, |v| v["u"] = Value::Null));
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1, step 0: field u is null but omega is not"));
    // steps disagree with the samples.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 1));
        r.value(ids[1], &raw_sample(1, 1, 1));
        r.value(ids[2], &raw_end(1, 2));
    });
    assert!(rejected(&bytes)
        .0
        .starts_with("episode 1: field steps = 2 but the terminal sample is k = 1"));
    // x0 differs from sample 0.
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &sample_with(1, 0, 1, |v| v["x"][0] = json!(-0.0)));
    });
    assert!(rejected(&bytes).0.starts_with(
        "episode 1, step 0: field x[0] = -0.0 differs from the start message's x0[0] = 0.0"
    ));
}

#[test]
fn missing_end() {
    let bytes = file_with(|r, ids| {
        r.value(ids[0], &raw_start(1));
        r.value(ids[1], &raw_sample(1, 0, 2));
        r.value(ids[1], &raw_sample(1, 1, 2));
    });
    let err = read_bytes(PATH, &bytes, &ReadOptions::default()).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!("{PATH}: episode 1: episode started but never ended (2 samples, no end message)")
    );
    let ds = read_bytes(
        PATH,
        &bytes,
        &ReadOptions {
            recover: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(ds.episodes.len(), 1);
    assert_eq!(ds.episodes[0].id(), 0);
    assert_eq!(
        ds.warnings,
        ["dropped episode 1: incomplete (2 samples, no end message)"]
    );
}

#[test]
fn wrong_schema_name_topic_and_encodings() {
    let mk = |topic: &str, schema: &str, senc: &str, menc: &str| {
        let mut r = Raw::empty();
        r.metadata(&standard_metadata());
        r.channel(topic, schema, senc, menc);
        r.finish()
    };
    let (msg, err) = rejected(&mk(SAMPLE, "playsafe.Smaple", "jsonschema", "json"));
    assert_eq!(
        msg,
        "channel \"/playsafe/sample\" has schema \"playsafe.Smaple\", expected \"playsafe.Sample\""
    );
    assert!(matches!(err.kind, ErrorKind::Channel(_)));
    let (msg, _) = rejected(&mk(START, "playsafe.EpisodeEnd", "jsonschema", "json"));
    assert!(msg.contains("expected \"playsafe.EpisodeStart\""), "{msg}");
    let (msg, _) = rejected(&mk(SAMPLE, "playsafe.Sample", "jsonschema", "cbor"));
    assert_eq!(
        msg,
        "channel \"/playsafe/sample\" has message encoding \"cbor\", expected \"json\""
    );
    let (msg, _) = rejected(&mk(END, "playsafe.EpisodeEnd", "protobuf", "json"));
    assert_eq!(msg, "schema \"playsafe.EpisodeEnd\" of channel \"/playsafe/episode/end\" has encoding \"protobuf\", expected \"jsonschema\"");
    let (msg, _) = rejected(&mk("/tf", "playsafe.Sample", "jsonschema", "json"));
    assert!(
        msg.starts_with("channel 1 has unknown topic \"/tf\""),
        "{msg}"
    );
    let mut r = Raw::empty();
    r.metadata(&standard_metadata());
    r.channel_without_schema(SAMPLE);
    let (msg, _) = rejected(&r.finish());
    assert_eq!(
        msg,
        "channel \"/playsafe/sample\" has no schema, expected schema \"playsafe.Sample\""
    );
}

fn with_metadata(pairs: &[(&str, &str)]) -> Vec<u8> {
    let mut r = Raw::empty();
    r.metadata(pairs);
    r.finish()
}

#[test]
fn wrong_format_version_and_metadata() {
    let mut md = standard_metadata();
    md[0].1 = "playsafe-dataset/2";
    let (msg, err) = rejected(&with_metadata(&md));
    assert_eq!(
        msg,
        "unsupported format `playsafe-dataset/2`: this reader supports `playsafe-dataset/1`"
    );
    assert!(
        matches!(err.kind, ErrorKind::UnsupportedFormat { ref found } if found == "playsafe-dataset/2")
    );

    let (msg, _) = rejected(&with_metadata(&md[1..]));
    assert_eq!(
        msg,
        "metadata: the \"playsafe\" record has no key \"format\""
    );

    let mut md = standard_metadata();
    md.retain(|(k, _)| *k != "scenario_toml");
    let (msg, _) = rejected(&with_metadata(&md));
    assert_eq!(
        msg,
        "metadata: the \"playsafe\" record has no key \"scenario_toml\""
    );

    let mut md = standard_metadata();
    md.push(("colour", "blue"));
    let (msg, _) = rejected(&with_metadata(&md));
    assert_eq!(
        msg,
        "metadata: the \"playsafe\" record has an unknown key \"colour\""
    );

    let (msg, _) = rejected(&Raw::empty().finish());
    assert!(
        msg.starts_with("metadata: no metadata record named \"playsafe\""),
        "{msg}"
    );

    let mut r = Raw::empty();
    r.metadata(&standard_metadata());
    r.metadata(&standard_metadata());
    assert_eq!(
        rejected(&r.finish()).0,
        "metadata: two metadata records named \"playsafe\""
    );

    // Episodes must belong to the file's scenario.
    let bytes = file_with(|r, ids| {
        let mut s = raw_start(1);
        s["scenario"] = json!("quadrotor-2d");
        r.value(ids[0], &s);
        r.value(ids[1], &raw_sample(1, 0, 0));
        r.value(ids[2], &raw_end(1, 0));
    });
    assert!(rejected(&bytes).0.starts_with("episode 1: field scenario = \"quadrotor-2d\" but the file's metadata says scenario \"point-mass\""));
}

#[test]
fn not_mcap_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.mcap");
    std::fs::write(&path, "scenario = \"rigid-object\"\n").unwrap();
    for opts in [
        ReadOptions::default(),
        ReadOptions {
            recover: true,
            ..Default::default()
        },
    ] {
        let err = read_file_with(&path, &opts).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("{}: not an MCAP file (bad magic)", path.display())
        );
    }
}
