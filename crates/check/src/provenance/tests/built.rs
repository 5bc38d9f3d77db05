//! Hand-built MCAP files (DESIGN.md §4.1): what the walk accepts and the damage it refuses.

use super::{check, sha, Own};
use crate::provenance::walk::{SAMPLE_TOPIC, START_TOPIC};
use crate::provenance::Provenance;
use mcap::records::op;

// A minimal writer of the records the reader looks at.
fn string(b: &mut Vec<u8>, s: &str) {
    b.extend((s.len() as u32).to_le_bytes());
    b.extend(s.as_bytes());
}

fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut r = vec![opcode];
    r.extend((body.len() as u64).to_le_bytes());
    r.extend(body);
    r
}

fn channel(id: u16, topic: &str, encoding: &str) -> Vec<u8> {
    let mut b = id.to_le_bytes().to_vec();
    b.extend(1u16.to_le_bytes());
    string(&mut b, topic);
    string(&mut b, encoding);
    b.extend(0u32.to_le_bytes());
    record(op::CHANNEL, &b)
}

fn message(channel: u16, json: &str) -> Vec<u8> {
    let mut b = channel.to_le_bytes().to_vec();
    b.extend([0; 20]); // sequence, log time, publish time
    b.extend(json.as_bytes());
    record(op::MESSAGE, &b)
}

/// A chunk of `records`, compressed with `compression`, declaring `declared` bytes (`None`:
/// the true size) and a true CRC.
fn chunk(records: &[u8], compression: &str, declared: Option<u64>) -> Vec<u8> {
    let data = match compression {
        "zstd" => zstd::bulk::compress(records, 3).unwrap(),
        _ => records.to_vec(),
    };
    let mut b = vec![0; 16]; // start and end time
    b.extend(declared.unwrap_or(records.len() as u64).to_le_bytes());
    b.extend(crc32fast::hash(records).to_le_bytes());
    string(&mut b, compression);
    b.extend((data.len() as u64).to_le_bytes());
    b.extend(data);
    record(op::CHUNK, &b)
}

fn file(data: &[u8]) -> Vec<u8> {
    let mut f = mcap::MAGIC.to_vec();
    let mut header = Vec::new();
    string(&mut header, "");
    string(&mut header, "test");
    f.extend(record(op::HEADER, &header));
    f.extend(data);
    f.extend(record(op::DATA_END, &[0; 4]));
    f.extend(record(op::FOOTER, &[0; 20]));
    f.extend(mcap::MAGIC);
    f
}

const START: &str = r#"{"episode":7,"scenario":"t","source":"planner","source_name":"p","settings":{},"h":0.5,"dims":{"n":1,"nq":1,"m":1},"x0":[0.1],"init_offset":null}"#;
const S0: &str = r#"{"episode":7,"k":0,"t":0,"x":[0.1],"q":[0.1],"y":[0.1],"u":[1],"omega":[1]}"#;
const S1: &str =
    r#"{"episode":7,"k":1,"t":0.5,"x":[0.6],"q":[0.6],"y":[0.6],"u":null,"omega":null}"#;

fn channels() -> Vec<u8> {
    [
        channel(1, START_TOPIC, "json"),
        channel(2, SAMPLE_TOPIC, "json"),
    ]
    .concat()
}

fn episode() -> Vec<u8> {
    [message(1, START), message(2, S0), message(2, S1)].concat()
}

/// Checks a hand-built file holding episode 7 against its nominal.
fn built(bytes: &[u8]) -> Result<Provenance, String> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("t.mcap"), bytes).unwrap();
    let o = Own {
        id: 1,
        file: "t.mcap".into(),
        sha256: sha(bytes),
        episode: 7,
        kind: "planner".into(),
        name: "p".into(),
        h: 0.5,
        q: vec![vec![0.1], vec![0.6]],
        omega: vec![vec![1.0]],
    };
    let r = check(dir.path(), &[o]);
    if let Err(e) = &r {
        assert!(!e.contains(&sha(bytes)), "{e}");
    }
    r
}

#[test]
fn hand_built_files_are_read() {
    let ok = Ok(Provenance::Checked {
        files: 1,
        trajectories: 1,
    });
    let other = message(1, &START.replace("\"episode\":7", "\"episode\":8"));
    let other_sample = message(2, &S0.replace("\"episode\":7", "\"episode\":8"));
    for data in [
        [channels(), episode()].concat(),
        chunk(&[channels(), episode()].concat(), "", None),
        chunk(&[channels(), episode()].concat(), "zstd", None),
        [
            channels(),
            chunk(&episode(), "zstd", None),
            chunk(&other, "", None),
        ]
        .concat(),
        [
            channels(),
            other,
            message(1, START),
            other_sample,
            message(2, S0),
            message(2, S1),
        ]
        .concat(),
    ] {
        assert_eq!(built(&file(&data)), ok);
    }
}

#[test]
fn damaged_chunks_are_refused() {
    let records = [channels(), episode()].concat();
    for (data, why) in [
        (
            chunk(&records, "", Some(0)),
            "declares 0 uncompressed bytes and holds",
        ),
        (
            chunk(&records, "zstd", Some(0)),
            "declares 0 uncompressed bytes and holds more",
        ),
        (
            chunk(&records, "zstd", Some(10)),
            "declares 10 uncompressed bytes and holds more",
        ),
        (
            chunk(&records, "zstd", Some(1 << 30)),
            "more than the 67108864 accepted",
        ),
        (chunk(&records, "lz4", None), "compressed with \"lz4\""),
        (
            chunk(&records[..records.len() - 3], "", None),
            "runs past the chunk's end",
        ),
        (
            chunk(&records[..5], "", None),
            "ends inside a record header",
        ),
        (
            chunk(&chunk(&records, "", None), "", None),
            "a chunk inside a chunk",
        ),
    ] {
        let e = built(&file(&data)).unwrap_err();
        assert!(
            e.starts_with("trajectory 1: t.mcap: ") && e.contains(why),
            "{why}: {e}"
        );
    }
    let mut data = chunk(&records, "", None);
    let n = data.len();
    data[n - 1] ^= 1;
    let e = built(&file(&data)).unwrap_err();
    assert!(e.ends_with("its CRC does not match its content"), "{e}");
}

#[test]
fn malformed_files_are_refused() {
    let good = file(&[channels(), episode()].concat());
    let mut huge = good.clone();
    huge.truncate(8);
    huge.extend(record(op::HEADER, &[]));
    huge.extend([op::METADATA]);
    huge.extend(u64::MAX.to_le_bytes());
    for (bytes, why) in [
        (Vec::new(), "malformed MCAP"),
        (b"notes, not an MCAP file".to_vec(), "malformed MCAP"),
        (good[..good.len() - 30].to_vec(), "malformed MCAP"),
        (huge, "malformed MCAP"),
    ] {
        let e = built(&bytes).unwrap_err();
        assert!(
            e.starts_with("trajectory 1: t.mcap: ") && e.contains(why),
            "{why}: {e}"
        );
    }
}

#[test]
fn invalid_episodes_are_refused() {
    let s2 = message(2, &S1.replace("\"k\":1", "\"k\":2"));
    let cases = [
        (
            vec![message(1, START), s2],
            "sample k = 2 where k = 0 was expected",
        ),
        (
            vec![message(2, S0)],
            "a sample before the episode's start message",
        ),
        (vec![episode(), message(1, START)], "a second start message"),
        (
            vec![message(3, START)],
            "a message on channel id 3, which is not defined",
        ),
        (
            vec![message(2, &S0.replace("[0.1]", "\"x\""))],
            "an invalid sample message",
        ),
        (
            vec![message(1, "{\"episode\":7}")],
            "an invalid episode start message",
        ),
        (
            vec![message(2, &S0.replace("\"k\":0", "\"k\":0,\"q\":[0.1]"))],
            "an invalid sample message",
        ),
        (
            vec![channel(1, SAMPLE_TOPIC, "json")],
            "defined twice, with different topics",
        ),
        (
            vec![channel(4, SAMPLE_TOPIC, "cbor")],
            "has message encoding \"cbor\"",
        ),
        (
            vec![message(1, START), message(2, S0)],
            "the recording has 1 samples",
        ),
        (vec![], "episode 7 is not in the file"),
    ];
    for (records, why) in cases {
        let e = built(&file(&[channels(), records.concat()].concat())).unwrap_err();
        assert!(
            e.starts_with("trajectory 1: t.mcap") && e.contains(why),
            "{why}: {e}"
        );
    }
}
