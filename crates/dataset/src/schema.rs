//! Topics, schema names and the JSON Schemas (draft 2020-12) of the three message types
//! (DESIGN.md §6). `FORMAT.md` reproduces these documents; a test keeps the two in step.

/// Topic of episode start messages.
pub const TOPIC_START: &str = "/playsafe/episode/start";
/// Topic of sample messages.
pub const TOPIC_SAMPLE: &str = "/playsafe/sample";
/// Topic of episode end messages.
pub const TOPIC_END: &str = "/playsafe/episode/end";

/// Schema name of [`TOPIC_START`] messages.
pub const SCHEMA_START: &str = "playsafe.EpisodeStart";
/// Schema name of [`TOPIC_SAMPLE`] messages.
pub const SCHEMA_SAMPLE: &str = "playsafe.Sample";
/// Schema name of [`TOPIC_END`] messages.
pub const SCHEMA_END: &str = "playsafe.EpisodeEnd";

/// The channels' `message_encoding`.
pub const MESSAGE_ENCODING: &str = "json";
/// The schemas' `encoding`.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// JSON Schema of `playsafe.EpisodeStart`.
pub const EPISODE_START_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "$id": "urn:playsafe:dataset:1:EpisodeStart",
  "title": "playsafe.EpisodeStart",
  "description": "First message of an episode (playsafe-dataset/1).",
  "type": "object",
  "additionalProperties": false,
  "required": ["episode", "scenario", "source", "source_name", "settings", "h", "dims", "x0", "init_offset"],
  "properties": {
    "episode": { "type": "integer", "minimum": 0, "maximum": 18446744073709551615, "description": "Episode id, unique within the file." },
    "scenario": { "type": "string", "minLength": 1, "description": "Scenario id; equals the file metadata's scenario." },
    "source": { "enum": ["human", "operator-model", "planner", "external"], "description": "Who produced the episode; generated data is never human." },
    "source_name": { "type": "string", "description": "Player, planner or operator-model name." },
    "settings": { "type": "object", "description": "Planner settings, operator-model parameters, etc." },
    "h": { "type": "number", "exclusiveMinimum": 0, "description": "Nominal step, s: sample k is at t = k h." },
    "dims": {
      "type": "object",
      "additionalProperties": false,
      "required": ["n", "nq", "m"],
      "properties": {
        "n": { "type": "integer", "minimum": 1, "description": "Length of the plant state x." },
        "nq": { "type": "integer", "minimum": 1, "description": "Length of the linear-core state q." },
        "m": { "type": "integer", "minimum": 1, "description": "Length of y, u and omega." }
      }
    },
    "x0": { "type": "array", "items": { "type": "number" }, "description": "Initial plant state (length n); equals sample 0's x." },
    "init_offset": { "type": ["array", "null"], "items": { "type": "number" }, "description": "Initial offset d in Init coordinates, or null." }
  }
}"#;

/// JSON Schema of `playsafe.Sample`.
///
/// Its `description` strings are historical: they call both inputs "held on [t_k, t_k+1)",
/// which is true of `omega` only; `u` is the plant input *at* `t_k` (`FORMAT.md` §4 and §6 are
/// normative, §10 says so). The text is kept byte for byte: it is part of every file written,
/// and shipped files are byte-reproducible with recorded SHA-256s.
pub const SAMPLE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "$id": "urn:playsafe:dataset:1:Sample",
  "title": "playsafe.Sample",
  "description": "State at t = k h and, for k < K, the inputs held on [t_k, t_k+1) (playsafe-dataset/1).",
  "type": "object",
  "additionalProperties": false,
  "required": ["episode", "k", "t", "x", "q", "y", "u", "omega"],
  "properties": {
    "episode": { "type": "integer", "minimum": 0, "maximum": 18446744073709551615, "description": "Episode id." },
    "k": { "type": "integer", "minimum": 0, "description": "Step index, 0..K, consecutive." },
    "t": { "type": "number", "minimum": 0, "description": "Time since the episode start, s; equals k h." },
    "x": { "type": "array", "items": { "type": "number" }, "description": "Plant state (length n)." },
    "q": { "type": "array", "items": { "type": "number" }, "description": "Linear-core state (length nq)." },
    "y": { "type": "array", "items": { "type": "number" }, "description": "Output y = C q (length m)." },
    "u": { "type": ["array", "null"], "items": { "type": "number" }, "description": "Plant input on [t_k, t_k+1) (length m); null exactly at k = K." },
    "omega": { "type": ["array", "null"], "items": { "type": "number" }, "description": "Core input on [t_k, t_k+1) (length m); null exactly at k = K." }
  }
}"#;

/// JSON Schema of `playsafe.EpisodeEnd`.
pub const EPISODE_END_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "$id": "urn:playsafe:dataset:1:EpisodeEnd",
  "title": "playsafe.EpisodeEnd",
  "description": "Last message of an episode (playsafe-dataset/1).",
  "type": "object",
  "additionalProperties": false,
  "required": ["episode", "outcome", "steps"],
  "properties": {
    "episode": { "type": "integer", "minimum": 0, "maximum": 18446744073709551615, "description": "Episode id." },
    "outcome": { "enum": ["goal", "unsafe", "timeout", "aborted"], "description": "How the episode ended." },
    "steps": { "type": "integer", "minimum": 0, "description": "K, the number of input steps (K + 1 samples)." }
  }
}"#;

/// The three message kinds of the format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum MsgKind {
    Start,
    Sample,
    End,
}

impl MsgKind {
    pub const ALL: [MsgKind; 3] = [MsgKind::Start, MsgKind::Sample, MsgKind::End];

    pub fn topic(self) -> &'static str {
        match self {
            MsgKind::Start => TOPIC_START,
            MsgKind::Sample => TOPIC_SAMPLE,
            MsgKind::End => TOPIC_END,
        }
    }

    pub fn schema_name(self) -> &'static str {
        match self {
            MsgKind::Start => SCHEMA_START,
            MsgKind::Sample => SCHEMA_SAMPLE,
            MsgKind::End => SCHEMA_END,
        }
    }

    pub fn schema(self) -> &'static str {
        match self {
            MsgKind::Start => EPISODE_START_SCHEMA,
            MsgKind::Sample => SAMPLE_SCHEMA,
            MsgKind::End => EPISODE_END_SCHEMA,
        }
    }

    /// The message fields, in the order the writer emits them.
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            MsgKind::Start => &[
                "episode",
                "scenario",
                "source",
                "source_name",
                "settings",
                "h",
                "dims",
                "x0",
                "init_offset",
            ],
            MsgKind::Sample => &["episode", "k", "t", "x", "q", "y", "u", "omega"],
            MsgKind::End => &["episode", "outcome", "steps"],
        }
    }

    pub fn from_topic(topic: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.topic() == topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    #[test]
    fn schemas_are_draft_2020_12_with_versioned_ids_and_match_fields() {
        for kind in MsgKind::ALL {
            let v: Value = serde_json::from_str(kind.schema()).expect("schema is JSON");
            assert_eq!(v["$schema"], "https://json-schema.org/draft/2020-12/schema");
            let id = v["$id"].as_str().unwrap();
            assert!(id.starts_with("urn:playsafe:dataset:1:"), "{id}");
            assert_eq!(v["title"], kind.schema_name());
            assert_eq!(v["additionalProperties"], false);
            let props: Vec<&str> = v["properties"]
                .as_object()
                .unwrap()
                .keys()
                .map(String::as_str)
                .collect();
            let mut want: Vec<&str> = kind.fields().to_vec();
            let mut got = props.clone();
            want.sort_unstable();
            got.sort_unstable();
            assert_eq!(got, want, "{:?}", kind);
            let required: Vec<&str> = v["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r.as_str().unwrap())
                .collect();
            assert_eq!(required, kind.fields(), "{:?}", kind);
        }
    }

    #[test]
    fn enums_in_schemas_match_the_model() {
        let v: Value = serde_json::from_str(EPISODE_START_SCHEMA).unwrap();
        let names: Vec<&str> = v["properties"]["source"]["enum"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        let want: Vec<&str> = crate::SourceKind::ALL.iter().map(|k| k.as_str()).collect();
        assert_eq!(names, want);
        let v: Value = serde_json::from_str(EPISODE_END_SCHEMA).unwrap();
        let names: Vec<&str> = v["properties"]["outcome"]["enum"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        let want: Vec<&str> = crate::Outcome::ALL.iter().map(|k| k.as_str()).collect();
        assert_eq!(names, want);
    }
}
