//! FORMAT.md stays in step with the code: the schemas it prints are the ones written, and its
//! example episode is valid.

use crate::common::*;
use playsafe_dataset::*;

const FORMAT_MD: &str = include_str!("../../FORMAT.md");

/// The contents of the fenced code blocks of the given language, in order.
fn blocks(lang: &str) -> Vec<&'static str> {
    let fence = format!("```{lang}\n");
    FORMAT_MD
        .split(fence.as_str())
        .skip(1)
        .map(|rest| rest.split("```").next().unwrap())
        .collect()
}

#[test]
fn schemas_are_printed_verbatim() {
    let json = blocks("json");
    for schema in [EPISODE_START_SCHEMA, SAMPLE_SCHEMA, EPISODE_END_SCHEMA] {
        assert!(
            json.iter().any(|b| b.trim_end() == schema),
            "FORMAT.md lacks the schema {}",
            &schema[..120]
        );
    }
}

#[test]
fn names_and_version_are_documented() {
    for name in [
        FORMAT,
        METADATA_NAME,
        TOPIC_START,
        TOPIC_SAMPLE,
        TOPIC_END,
        SCHEMA_START,
        SCHEMA_SAMPLE,
        SCHEMA_END,
    ] {
        assert!(FORMAT_MD.contains(&format!("`{name}`")), "{name}");
    }
    for kind in SourceKind::ALL {
        assert!(FORMAT_MD.contains(&format!("`{}`", kind.as_str())));
    }
    for o in Outcome::ALL {
        assert!(FORMAT_MD.contains(&format!("`\"{}\"`", o.as_str())));
    }
}

#[test]
fn example_episode_is_valid() {
    let lines: Vec<&str> = blocks("json")[0].lines().collect();
    assert_eq!(lines.len(), 4);
    let mut r = Raw::empty();
    r.metadata(&standard_metadata());
    let ids = [
        r.channel(START, SCHEMA_START, "jsonschema", "json"),
        r.channel(SAMPLE, SCHEMA_SAMPLE, "jsonschema", "json"),
        r.channel(END, SCHEMA_END, "jsonschema", "json"),
    ];
    r.msg(ids[0], lines[0]);
    r.msg(ids[1], lines[1]);
    r.msg(ids[1], lines[2]);
    r.msg(ids[2], lines[3]);
    let ds = read_bytes("example.mcap", &r.finish(), &ReadOptions::default()).unwrap();
    let e = &ds.episodes[0];
    assert_eq!(e.steps(), 1);
    assert_eq!(e.start.dims, Dims { n: 4, nq: 4, m: 2 });
    assert_eq!(e.samples[0].u, e.samples[0].omega, "point mass: u = ω");
}
