//! Helpers shared by the integration tests: valid episodes, and a raw MCAP builder for hostile
//! files that the playsafe writer would refuse to produce.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::Cursor;

use playsafe_dataset::{
    DatasetWriter, Dims, Episode, EpisodeEnd, EpisodeStart, FileMeta, Outcome, Sample, SourceKind,
};
use serde_json::{json, Value};

pub fn meta() -> FileMeta {
    FileMeta {
        scenario_name: "rigid-object".into(),
        scenario_toml: "[plant]\nkind = \"rigid-object\"\n# ünïcode ok\n".into(),
        program: "playsafe".into(),
        version: "0.1.0-test".into(),
    }
}

/// A valid rigid-object-shaped episode (n = 6, nq = 4, m = 2) with `k_steps` input steps.
pub fn episode(id: u64, k_steps: u64) -> Episode {
    let h = 0.05;
    let x_at = |k: u64| {
        let t = k as f64 * h;
        vec![0.1 + t, 0.0, 1.0 - t * t, 1.0, (id as f64).sin() * t, 0.0]
    };
    let start = EpisodeStart {
        episode: id,
        scenario: "rigid-object".into(),
        source: SourceKind::Planner,
        source_name: "test-planner".into(),
        settings: json!({"alpha": 0.25, "solver": "clarabel", "k_g": k_steps}),
        h,
        dims: Dims { n: 6, nq: 4, m: 2 },
        x0: x_at(0),
        init_offset: Some(vec![0.1, -0.05]),
    };
    let samples = (0..=k_steps)
        .map(|k| {
            let x = x_at(k);
            Sample {
                k,
                t: k as f64 * h,
                q: vec![x[0], x[1], x[2], x[3]],
                y: vec![x[0], x[2]],
                u: (k < k_steps).then(|| vec![0.3 * (k as f64), -1.0 / 3.0]),
                omega: (k < k_steps).then(|| vec![1e-300, -2.5e10]),
                x,
            }
        })
        .collect();
    Episode {
        start,
        samples,
        end: EpisodeEnd {
            episode: id,
            outcome: if k_steps == 0 {
                Outcome::Aborted
            } else {
                Outcome::Goal
            },
            steps: k_steps,
        },
    }
}

/// Writes `episodes` to an in-memory file.
pub fn write_bytes(meta: &FileMeta, episodes: &[Episode]) -> Vec<u8> {
    let mut w = DatasetWriter::new(Cursor::new(Vec::new()), meta).expect("writer");
    for e in episodes {
        w.write_episode(e).expect("valid episode");
    }
    w.finish().expect("finish").into_inner()
}

/// Every float of an episode, as bits, for bit-exact comparison (`==` ignores the sign of 0).
pub fn float_bits(e: &Episode) -> Vec<u64> {
    let mut out: Vec<u64> = vec![e.start.h.to_bits()];
    out.extend(e.start.x0.iter().map(|v| v.to_bits()));
    if let Some(d) = &e.start.init_offset {
        out.extend(d.iter().map(|v| v.to_bits()));
    }
    for s in &e.samples {
        out.push(s.t.to_bits());
        for v in [&s.x, &s.q, &s.y] {
            out.extend(v.iter().map(|v| v.to_bits()));
        }
        for v in [&s.u, &s.omega].into_iter().flatten() {
            out.extend(v.iter().map(|v| v.to_bits()));
        }
    }
    out
}

/// Builds MCAP files by hand with the mcap crate, message by message.
pub struct Raw {
    w: mcap::Writer<Cursor<Vec<u8>>>,
    seq: u32,
}

pub const START: &str = "/playsafe/episode/start";
pub const SAMPLE: &str = "/playsafe/sample";
pub const END: &str = "/playsafe/episode/end";

impl Raw {
    /// An MCAP file with nothing in it yet.
    pub fn empty() -> Self {
        let w = mcap::WriteOptions::new()
            .compression(None)
            .create(Cursor::new(Vec::new()))
            .expect("raw writer");
        Raw { w, seq: 0 }
    }

    /// The standard metadata record and the three standard channels; returns their ids in the
    /// order start, sample, end.
    pub fn standard() -> (Self, [u16; 3]) {
        let mut r = Raw::empty();
        r.metadata(&standard_metadata());
        let ids = [
            r.channel(START, "playsafe.EpisodeStart", "jsonschema", "json"),
            r.channel(SAMPLE, "playsafe.Sample", "jsonschema", "json"),
            r.channel(END, "playsafe.EpisodeEnd", "jsonschema", "json"),
        ];
        (r, ids)
    }

    pub fn metadata(&mut self, pairs: &[(&str, &str)]) {
        self.metadata_named("playsafe", pairs);
    }

    pub fn metadata_named(&mut self, name: &str, pairs: &[(&str, &str)]) {
        let metadata: BTreeMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        self.w
            .write_metadata(&mcap::records::Metadata {
                name: name.into(),
                metadata,
            })
            .expect("metadata");
    }

    pub fn channel(&mut self, topic: &str, schema: &str, schema_enc: &str, msg_enc: &str) -> u16 {
        let sid = self
            .w
            .add_schema(schema, schema_enc, b"{\"type\":\"object\"}")
            .expect("schema");
        self.w
            .add_channel(sid, topic, msg_enc, &BTreeMap::new())
            .expect("channel")
    }

    pub fn channel_without_schema(&mut self, topic: &str) -> u16 {
        self.w
            .add_channel(0, topic, "json", &BTreeMap::new())
            .expect("channel")
    }

    pub fn msg(&mut self, channel: u16, json: &str) {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: self.seq as u64,
            publish_time: self.seq as u64,
        };
        self.seq += 1;
        self.w
            .write_to_known_channel(&header, json.as_bytes())
            .expect("message");
    }

    pub fn value(&mut self, channel: u16, v: &Value) {
        self.msg(channel, &v.to_string());
    }

    /// Writes a whole valid episode (see [`raw_start`] etc.).
    pub fn episode(&mut self, ids: [u16; 3], id: u64, k_steps: u64) {
        self.value(ids[0], &raw_start(id));
        for k in 0..=k_steps {
            self.value(ids[1], &raw_sample(id, k, k_steps));
        }
        self.value(ids[2], &raw_end(id, k_steps));
    }

    pub fn finish(mut self) -> Vec<u8> {
        self.w.finish().expect("finish");
        self.w.into_inner().into_inner()
    }
}

pub fn standard_metadata() -> Vec<(&'static str, &'static str)> {
    vec![
        ("format", "playsafe-dataset/1"),
        ("scenario", "point-mass"),
        ("scenario_toml", "[plant]\nkind = \"point-mass\"\n"),
        ("program", "raw-test"),
        ("version", "0"),
    ]
}

/// A point-mass-shaped start message: n = 2, nq = 2, m = 1, h = 0.5.
pub fn raw_start(id: u64) -> Value {
    json!({
        "episode": id, "scenario": "point-mass", "source": "external", "source_name": "raw",
        "settings": {}, "h": 0.5, "dims": {"n": 2, "nq": 2, "m": 1},
        "x0": [0.0, 0.0], "init_offset": null
    })
}

/// Sample `k` of an episode of `k_steps` steps started by [`raw_start`].
pub fn raw_sample(id: u64, k: u64, k_steps: u64) -> Value {
    let kf = k as f64;
    let input = if k < k_steps {
        json!([1.0])
    } else {
        Value::Null
    };
    json!({
        "episode": id, "k": k, "t": kf * 0.5, "x": [kf, 0.0], "q": [kf, 0.0], "y": [kf],
        "u": input.clone(), "omega": input
    })
}

pub fn raw_end(id: u64, k_steps: u64) -> Value {
    json!({"episode": id, "outcome": "timeout", "steps": k_steps})
}
