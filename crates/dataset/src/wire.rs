//! The JSON encoding of the three message types (DESIGN.md §6; `FORMAT.md` "Messages").
//!
//! Encoding uses serde (field order as in the JSON Schemas, shortest round-trip floats).
//! Decoding defines the accepted language in [`decode_slow`], which goes through
//! [`serde_json::Value`] and checks each field by hand, so that an error names the field and
//! element (`x[2]`) and shows the offending value; unknown fields are rejected, every field is
//! required, and `null` is only allowed where the schema says so. [`decode`] first tries a typed
//! deserialisation of sample and end messages (the `fast` module), which accepts a subset of
//! that language with identical results, and falls back to [`decode_slow`] on any failure.

use serde::Serialize;
use serde_json::{Map, Value};

use crate::error::{ErrorKind, Problem};
use crate::model::{Dims, EpisodeEnd, EpisodeStart, Outcome, Sample, SourceKind};
use crate::schema::MsgKind;

mod fast;

#[cfg(test)]
mod equiv;

/// A sample message as written: the sample plus its episode id.
#[derive(Serialize)]
struct SampleWire<'a> {
    episode: u64,
    k: u64,
    t: f64,
    x: &'a [f64],
    q: &'a [f64],
    y: &'a [f64],
    u: Option<&'a [f64]>,
    omega: Option<&'a [f64]>,
}

fn to_json<T: Serialize>(v: &T) -> Result<Vec<u8>, Problem> {
    serde_json::to_vec(v).map_err(|e| Problem::new(ErrorKind::Write(format!("JSON encoding: {e}"))))
}

/// Encodes a start message. The caller has validated it (finite numbers only).
pub(crate) fn encode_start(s: &EpisodeStart) -> Result<Vec<u8>, Problem> {
    to_json(s)
}

/// Encodes a sample message of episode `episode`.
pub(crate) fn encode_sample(episode: u64, s: &Sample) -> Result<Vec<u8>, Problem> {
    to_json(&SampleWire {
        episode,
        k: s.k,
        t: s.t,
        x: &s.x,
        q: &s.q,
        y: &s.y,
        u: s.u.as_deref(),
        omega: s.omega.as_deref(),
    })
}

/// Encodes an end message.
pub(crate) fn encode_end(e: &EpisodeEnd) -> Result<Vec<u8>, Problem> {
    to_json(e)
}

/// A decoded message.
#[derive(Debug)]
pub(crate) enum Decoded {
    Start(EpisodeStart),
    Sample { episode: u64, sample: Sample },
    End(EpisodeEnd),
}

/// Decodes one message of the given kind, checking JSON types, unknown and missing fields:
/// the fast typed path when it succeeds, otherwise [`decode_slow`]. Both give the same result.
pub(crate) fn decode(kind: MsgKind, data: &[u8]) -> Result<Decoded, Problem> {
    match fast::decode(kind, data) {
        Some(decoded) => Ok(decoded),
        None => decode_slow(kind, data),
    }
}

/// The episode and (for a sample) step a message names, read without decoding the rest of
/// it (other values are skipped unallocated), for an error about a message too large to
/// decode; `None` where they cannot be read.
pub(crate) fn locate(kind: MsgKind, data: &[u8]) -> (Option<u64>, Option<u64>) {
    #[derive(serde::Deserialize)]
    struct Ids {
        episode: Option<u64>,
        k: Option<u64>,
    }
    match serde_json::from_slice::<Ids>(data) {
        Ok(ids) => (ids.episode, ids.k.filter(|_| kind == MsgKind::Sample)),
        Err(_) => (None, None),
    }
}

/// Decodes one message through [`serde_json::Value`], field by field: the definition of what
/// is accepted, and the source of every decoding error.
pub(crate) fn decode_slow(kind: MsgKind, data: &[u8]) -> Result<Decoded, Problem> {
    let value: Value = serde_json::from_slice(data).map_err(|e| {
        Problem::new(ErrorKind::Json {
            ty: kind.schema_name(),
            detail: format!("{e}{}", near(data, &e)),
        })
    })?;
    let Value::Object(obj) = &value else {
        return Err(Problem::new(ErrorKind::Json {
            ty: kind.schema_name(),
            detail: format!("the message is {}, not a JSON object", describe(&value)),
        }));
    };
    // Locate errors as precisely as the message allows, even when it is otherwise broken.
    let episode = obj.get("episode").and_then(Value::as_u64);
    let step = match kind {
        MsgKind::Sample => obj.get("k").and_then(Value::as_u64),
        _ => None,
    };
    let fields = Fields::new(obj, kind.schema_name(), "", kind.fields())
        .map_err(|p| p.in_episode(episode).at_step(step))?;
    let decoded = match kind {
        MsgKind::Start => decode_start(&fields).map(Decoded::Start),
        MsgKind::Sample => decode_sample(&fields),
        MsgKind::End => decode_end(&fields).map(Decoded::End),
    };
    let mut decoded = decoded.map_err(|p| p.in_episode(episode).at_step(step))?;
    if let (Decoded::Start(start), Value::Object(mut obj)) = (&mut decoded, value) {
        // Moved out of the tree rather than copied: `settings` and the names can be large.
        let mut take = |key: &str| obj.remove(key).unwrap_or(Value::Null);
        start.settings = take("settings");
        for (field, key) in [
            (&mut start.scenario, "scenario"),
            (&mut start.source_name, "source_name"),
        ] {
            if let Value::String(s) = take(key) {
                *field = s;
            }
        }
    }
    Ok(decoded)
}

fn decode_start(f: &Fields) -> Result<EpisodeStart, Problem> {
    let source_name = f.string("source")?;
    let source = SourceKind::from_name(source_name).ok_or_else(|| {
        Problem::field(
            "source",
            format!(
                "= {:?} is not one of \"human\", \"operator-model\", \"planner\", \"external\"",
                clip(source_name)
            ),
        )
    })?;
    let settings = f.get("settings");
    if !settings.is_object() {
        return Err(Problem::field(
            "settings",
            format!("must be a JSON object, found {}", describe(settings)),
        ));
    }
    let dims_value = f.get("dims");
    let Value::Object(dims_obj) = dims_value else {
        return Err(Problem::field(
            "dims",
            format!(
                "must be an object {{n, nq, m}}, found {}",
                describe(dims_value)
            ),
        ));
    };
    let d = Fields::new(dims_obj, "dims", "dims.", &["n", "nq", "m"])?;
    let dims = Dims {
        n: d.usize("n")?,
        nq: d.usize("nq")?,
        m: d.usize("m")?,
    };
    // The strings and `settings` are checked here (in field order) and moved in by
    // `decode_slow`.
    let episode = f.u64("episode")?;
    f.string("scenario")?;
    f.string("source_name")?;
    Ok(EpisodeStart {
        episode,
        scenario: String::new(),
        source,
        source_name: String::new(),
        settings: Value::Null,
        h: number("h", f.get("h"))?,
        dims,
        x0: numbers("x0", f.get("x0"))?,
        init_offset: optional_numbers("init_offset", f.get("init_offset"))?,
    })
}

fn decode_sample(f: &Fields) -> Result<Decoded, Problem> {
    let sample = Sample {
        k: f.u64("k")?,
        t: number("t", f.get("t"))?,
        x: numbers("x", f.get("x"))?,
        q: numbers("q", f.get("q"))?,
        y: numbers("y", f.get("y"))?,
        u: optional_numbers("u", f.get("u"))?,
        omega: optional_numbers("omega", f.get("omega"))?,
    };
    Ok(Decoded::Sample {
        episode: f.u64("episode")?,
        sample,
    })
}

fn decode_end(f: &Fields) -> Result<EpisodeEnd, Problem> {
    let name = f.string("outcome")?;
    let outcome = Outcome::from_name(name).ok_or_else(|| {
        Problem::field(
            "outcome",
            format!(
                "= {:?} is not one of \"goal\", \"unsafe\", \"timeout\", \"aborted\"",
                clip(name)
            ),
        )
    })?;
    Ok(EpisodeEnd {
        episode: f.u64("episode")?,
        outcome,
        steps: f.u64("steps")?,
    })
}

/// A JSON object whose keys were checked against the expected field list.
struct Fields<'a> {
    obj: &'a Map<String, Value>,
    prefix: &'static str,
}

impl<'a> Fields<'a> {
    /// Rejects unknown fields first (they usually explain a missing one), then missing ones.
    fn new(
        obj: &'a Map<String, Value>,
        ty: &str,
        prefix: &'static str,
        fields: &[&str],
    ) -> Result<Self, Problem> {
        if let Some(key) = obj.keys().find(|k| !fields.contains(&k.as_str())) {
            return Err(Problem::field(
                format!("{prefix}{}", clip(key)),
                format!(
                    "is not a field of {ty} (unknown fields are rejected; expected {})",
                    fields.join(", ")
                ),
            ));
        }
        if let Some(missing) = fields.iter().find(|f| !obj.contains_key(**f)) {
            return Err(Problem::field(
                format!("{prefix}{missing}"),
                "is missing (every field is required; write null where null is allowed)",
            ));
        }
        Ok(Fields { obj, prefix })
    }

    fn get(&self, key: &str) -> &'a Value {
        // `new` checked that every expected key is present.
        self.obj.get(key).unwrap_or(&Value::Null)
    }

    fn name(&self, key: &str) -> String {
        format!("{}{key}", self.prefix)
    }

    fn u64(&self, key: &str) -> Result<u64, Problem> {
        let v = self.get(key);
        v.as_u64().ok_or_else(|| {
            Problem::field(
                self.name(key),
                format!("must be a non-negative integer, found {}", describe(v)),
            )
        })
    }

    fn usize(&self, key: &str) -> Result<usize, Problem> {
        let n = self.u64(key)?;
        usize::try_from(n)
            .map_err(|_| Problem::field(self.name(key), format!("= {n} is too large")))
    }

    fn string(&self, key: &str) -> Result<&'a str, Problem> {
        match self.get(key) {
            Value::String(s) => Ok(s),
            v => Err(Problem::field(
                self.name(key),
                format!("must be a string, found {}", describe(v)),
            )),
        }
    }
}

/// A finite number. `null` gets its own message: it is what JSON writers emit for NaN and inf.
fn number(name: &str, v: &Value) -> Result<f64, Problem> {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(Problem::field(
                name,
                format!("= {n} is out of the f64 range"),
            )),
        },
        Value::Null => Err(Problem::field(
            name,
            "is null (numbers must be finite: NaN and ±inf cannot be recorded, and JSON \
             writers turn them into null)",
        )),
        v => Err(Problem::field(
            name,
            format!("must be a number, found {}", describe(v)),
        )),
    }
}

/// An array of finite numbers; errors name the element (`x[2]`).
fn numbers(name: &str, v: &Value) -> Result<Vec<f64>, Problem> {
    let Value::Array(items) = v else {
        return Err(Problem::field(
            name,
            format!("must be an array of numbers, found {}", describe(v)),
        ));
    };
    items
        .iter()
        .enumerate()
        .map(|(i, item)| number(&format!("{name}[{i}]"), item))
        .collect()
}

/// `null` or an array of finite numbers.
fn optional_numbers(name: &str, v: &Value) -> Result<Option<Vec<f64>>, Problem> {
    match v {
        Value::Null => Ok(None),
        v => numbers(name, v).map(Some),
    }
}

/// Shortens user text quoted in an error.
fn clip(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let head: String = s.chars().take(MAX).collect();
        format!("{head}…")
    }
}

/// Describes a JSON value for an error message.
fn describe(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => format!("the number {n}"),
        Value::String(s) => format!("the string {:?}", clip(s)),
        Value::Array(a) => format!("an array of {} elements", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

/// The text around a JSON syntax error, e.g. ` near "\"x\":[1e400,2"`.
fn near(data: &[u8], e: &serde_json::Error) -> String {
    if e.line() == 0 {
        return String::new();
    }
    // Byte offset of (line, column); both 1-based, column counts bytes.
    let mut offset = 0usize;
    for (i, line) in data.split(|&b| b == b'\n').enumerate() {
        if i + 1 == e.line() {
            offset += e.column().saturating_sub(1).min(line.len());
            break;
        }
        offset += line.len() + 1;
    }
    let offset = offset.min(data.len());
    let from = offset.saturating_sub(16);
    let to = offset.saturating_add(16).min(data.len());
    let text = String::from_utf8_lossy(data.get(from..to).unwrap_or_default());
    format!(" near {:?}", text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_err(json: &str) -> String {
        let p = decode(MsgKind::Sample, json.as_bytes()).expect_err("should fail");
        format!("{:?}/{:?}: {}", p.episode, p.step, p.kind)
    }

    const GOOD: &str =
        r#"{"episode":1,"k":2,"t":0.2,"x":[1,2],"q":[3],"y":[4],"u":[5],"omega":null}"#;

    #[test]
    fn decodes_a_sample() {
        let Decoded::Sample { episode, sample } = decode(MsgKind::Sample, GOOD.as_bytes()).unwrap()
        else {
            panic!("not a sample")
        };
        assert_eq!(episode, 1);
        assert_eq!(sample.k, 2);
        assert_eq!(sample.x, vec![1.0, 2.0]);
        assert_eq!(sample.u, Some(vec![5.0]));
        assert_eq!(sample.omega, None);
    }

    #[test]
    fn null_in_numeric_array_names_element() {
        let json = GOOD.replace("[1,2]", "[1,null]");
        assert_eq!(
            sample_err(&json),
            "Some(1)/Some(2): field x[1] is null (numbers must be finite: NaN and ±inf cannot \
             be recorded, and JSON writers turn them into null)"
        );
    }

    #[test]
    fn out_of_range_number_is_a_json_error_showing_the_text() {
        let json = GOOD.replace("[1,2]", "[1,1e400]");
        let e = sample_err(&json);
        assert!(e.contains("number out of range"), "{e}");
        assert!(e.contains("1e400"), "{e}");
    }

    #[test]
    fn bad_json_nan_literal() {
        let e = sample_err(&GOOD.replace("[1,2]", "[1,NaN]"));
        assert!(
            e.contains("malformed JSON in a playsafe.Sample message"),
            "{e}"
        );
        assert!(e.contains("NaN"), "{e}");
    }

    #[test]
    fn unknown_missing_and_mistyped_fields() {
        let e = sample_err(&GOOD.replace("\"omega\"", "\"w\""));
        assert!(
            e.starts_with("Some(1)/Some(2): field w is not a field of playsafe.Sample"),
            "{e}"
        );
        let e = sample_err(&GOOD.replace(",\"omega\":null", ""));
        assert!(
            e.starts_with("Some(1)/Some(2): field omega is missing"),
            "{e}"
        );
        let e = sample_err(&GOOD.replace("0.2", "\"0.2\""));
        assert_eq!(
            e,
            "Some(1)/Some(2): field t must be a number, found the string \"0.2\""
        );
        let e = sample_err(&GOOD.replace("\"k\":2", "\"k\":2.5"));
        assert_eq!(
            e,
            "Some(1)/None: field k must be a non-negative integer, found the number 2.5"
        );
        let e = sample_err(&GOOD.replace("\"k\":2", "\"k\":-1"));
        assert!(
            e.contains("field k must be a non-negative integer, found the number -1"),
            "{e}"
        );
        let e = sample_err("[1,2]");
        assert!(e.contains("not a JSON object"), "{e}");
    }

    #[test]
    fn start_and_end_fields() {
        let start = r#"{"episode":4,"scenario":"s","source":"robot","source_name":"","settings":{},
            "h":0.1,"dims":{"n":1,"nq":1,"m":1},"x0":[0],"init_offset":null}"#;
        let p = decode(MsgKind::Start, start.as_bytes()).unwrap_err();
        assert_eq!(p.episode, Some(4));
        assert!(p
            .kind
            .to_string()
            .starts_with("field source = \"robot\" is not one of"));
        let bad_dims = start
            .replace("\"robot\"", "\"human\"")
            .replace("\"m\":1", "\"m\":1,\"p\":2");
        let p = decode(MsgKind::Start, bad_dims.as_bytes()).unwrap_err();
        assert!(
            p.kind
                .to_string()
                .starts_with("field dims.p is not a field of dims"),
            "{}",
            p.kind
        );
        let ok = start.replace("\"robot\"", "\"operator-model\"");
        let Decoded::Start(s) = decode(MsgKind::Start, ok.as_bytes()).unwrap() else {
            panic!()
        };
        assert_eq!(s.source, SourceKind::OperatorModel);
        let end = r#"{"episode":4,"outcome":"win","steps":3}"#;
        let p = decode(MsgKind::End, end.as_bytes()).unwrap_err();
        assert!(p.kind.to_string().starts_with("field outcome = \"win\""));
    }

    #[test]
    fn encode_then_decode_is_bit_exact() {
        let s = Sample {
            k: 0,
            t: 0.0,
            x: vec![f64::MIN_POSITIVE / 3.0, -0.0, f64::MAX, 5e-324, 0.1 + 0.2],
            q: vec![-f64::MAX],
            y: vec![1e-300],
            u: None,
            omega: None,
        };
        let bytes = encode_sample(9, &s).unwrap();
        let Decoded::Sample { episode, sample } = decode(MsgKind::Sample, &bytes).unwrap() else {
            panic!()
        };
        assert_eq!(episode, 9);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&sample.x), bits(&s.x));
        assert_eq!(bits(&sample.q), bits(&s.q));
        assert_eq!(bits(&sample.y), bits(&s.y));
    }
}
