//! The fast path of message decoding: a typed serde deserialisation straight into the model
//! types, with no [`serde_json::Value`] tree in between.
//!
//! It is an optimisation only. [`decode`] returns `None` whenever it is not *certain* that the
//! slow path ([`super::decode_slow`]) would accept the message and produce the same values;
//! the caller then runs the slow path, which decides and words the error. So on `Some` the
//! result equals the slow path's bit for bit, and every error comes from the slow path. Why
//! the typed parse accepts exactly the slow path's language (the `wire::equiv` property test
//! checks it):
//!
//! * **Objects only.** serde_json deserialises a struct from a JSON array too (`[1, 2, ...]` in
//!   field order), which the slow path rejects; the fast path requires the first non-blank
//!   byte to be `{` (nothing nested here is a struct, so that is the only place).
//! * **Fields.** `deny_unknown_fields`; every field is required, `u` and `omega` through
//!   [`present`] because a derived `Option` field that is missing would silently be `None`; a
//!   duplicate key is an error of the derived struct (the slow path's map keeps the last value),
//!   so those messages go to the slow path.
//! * **Numbers.** Both paths use the same serde_json number parser (`ParserNumber`), so a
//!   number arrives as the same `u64`, `i64` or `f64`. For an `f64` field serde converts
//!   `u64`/`i64` with `as f64`, exactly as `Number::as_f64`; out-of-range literals (`1e400`, a
//!   400-digit integer) are parser errors in both. A `u64` field accepts only a non-negative
//!   integer, like `Value::as_u64` (`2.0`, `-0` and `-1` fail; `-0` parses as the float -0.0).
//!   `null`, strings or other types inside a number or an array of numbers fail. This rests on
//!   serde_json's `arbitrary_precision` feature being off (a unit test checks it).
//! * **Strings.** The end message's `outcome` is borrowed (`&str`): an escaped string cannot be
//!   borrowed and goes to the slow path; so does a name [`Outcome::from_name`] does not know. It
//!   is not deserialised as an [`Outcome`] because serde_json also accepts an enum written as
//!   `{"goal": null}`.
//!
//! Start messages (one per episode) always take the slow path.

use std::fmt;

use serde::de::{SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

use super::Decoded;
use crate::model::{EpisodeEnd, Outcome, Sample};
use crate::schema::MsgKind;

/// A sample message; fields as in `MsgKind::Sample.fields()`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleMsg {
    episode: u64,
    k: u64,
    t: f64,
    x: Floats,
    q: Floats,
    y: Floats,
    #[serde(deserialize_with = "present")]
    u: Option<Floats>,
    #[serde(deserialize_with = "present")]
    omega: Option<Floats>,
}

/// An array of numbers, read like a `Vec<f64>` (each element through `f64`'s `Deserialize`)
/// but into a stack buffer first, so that a `Vec` of up to 16 numbers is allocated once, at
/// its exact length (longer ones grow as usual).
struct Floats(Vec<f64>);

impl<'de> Deserialize<'de> for Floats {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(FloatsVisitor)
    }
}

struct FloatsVisitor;

impl<'de> Visitor<'de> for FloatsVisitor {
    type Value = Floats;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of numbers")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Floats, A::Error> {
        let mut buf = [0.0; 16];
        for n in 0..buf.len() {
            match seq.next_element::<f64>()? {
                Some(x) => buf[n] = x,
                None => return Ok(Floats(buf[..n].to_vec())),
            }
        }
        let mut v = buf.to_vec();
        while let Some(x) = seq.next_element::<f64>()? {
            v.push(x);
        }
        Ok(Floats(v))
    }
}

/// An end message; fields as in `MsgKind::End.fields()`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EndMsg<'a> {
    episode: u64,
    outcome: &'a str,
    steps: u64,
}

/// `null` or an array of numbers. Used through `deserialize_with`, which makes serde report a
/// missing field as an error instead of defaulting it to `None`.
fn present<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Floats>, D::Error> {
    Option::<Floats>::deserialize(d)
}

/// The first byte after JSON whitespace (serde_json skips exactly these four).
fn first_token(data: &[u8]) -> Option<u8> {
    data.iter()
        .copied()
        .find(|b| !matches!(b, b' ' | b'\n' | b'\t' | b'\r'))
}

/// Decodes a sample or end message when the typed parse succeeds; `None` means "ask the slow
/// path" (always for start messages).
pub(super) fn decode(kind: MsgKind, data: &[u8]) -> Option<Decoded> {
    if first_token(data) != Some(b'{') {
        return None;
    }
    match kind {
        MsgKind::Sample => {
            let m: SampleMsg = serde_json::from_slice(data).ok()?;
            Some(Decoded::Sample {
                episode: m.episode,
                sample: Sample {
                    k: m.k,
                    t: m.t,
                    x: m.x.0,
                    q: m.q.0,
                    y: m.y.0,
                    u: m.u.map(|f| f.0),
                    omega: m.omega.map(|f| f.0),
                },
            })
        }
        MsgKind::End => {
            let m: EndMsg = serde_json::from_slice(data).ok()?;
            Some(Decoded::End(EpisodeEnd {
                episode: m.episode,
                outcome: Outcome::from_name(m.outcome)?,
                steps: m.steps,
            }))
        }
        MsgKind::Start => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str =
        r#"{"episode":1,"k":2,"t":0.2,"x":[1,2],"q":[3],"y":[4],"u":[5],"omega":null}"#;

    fn fast(json: &str) -> bool {
        decode(MsgKind::Sample, json.as_bytes()).is_some()
    }

    #[test]
    fn takes_valid_samples() {
        assert!(fast(GOOD));
        assert!(fast(&format!(" \n\t{GOOD}\r\n ")));
        assert!(fast(
            &GOOD.replace("[1,2]", "[-0,1e-400,18446744073709551616]")
        ));
    }

    #[test]
    fn arrays_of_any_length() {
        for n in [0, 1, 15, 16, 17, 40] {
            let x: Vec<f64> = (0..n).map(|i| i as f64 / 3.0).collect();
            let json = GOOD.replace("[1,2]", &serde_json::to_string(&x).unwrap());
            let Some(Decoded::Sample { sample, .. }) = decode(MsgKind::Sample, json.as_bytes())
            else {
                panic!("{json}")
            };
            assert_eq!(sample.x, x);
            if n <= 16 {
                assert_eq!(sample.x.capacity(), n);
            }
        }
    }

    /// The equivalence argument of the module docs assumes serde_json's `arbitrary_precision`
    /// feature is off (with it, `Value` keeps number text and `1e2` displays as `1e2`).
    #[test]
    fn numbers_are_not_arbitrary_precision() {
        let v: serde_json::Value = serde_json::from_str("1e2").unwrap();
        assert_eq!(v.to_string(), "100.0");
    }

    #[test]
    fn missing_nullable_fields_are_not_none() {
        assert!(!fast(&GOOD.replace(",\"omega\":null", "")));
        assert!(!fast(&GOOD.replace(",\"u\":[5]", "")));
        assert!(!fast(&GOOD.replace("\"episode\":1,", "")));
    }

    #[test]
    fn leaves_to_the_slow_path() {
        for bad in [
            // a struct as an array
            r#"[1,2,0.2,[1,2],[3],[4],[5],null]"#.to_string(),
            // duplicate keys (the slow path keeps the last)
            GOOD.replace("\"k\":2", "\"k\":1,\"k\":2"),
            GOOD.replace("\"omega\":null", "\"omega\":null,\"omega\":null"),
            // unknown field, wrong types
            GOOD.replace("\"omega\"", "\"w\""),
            GOOD.replace("\"k\":2", "\"k\":2.0"),
            GOOD.replace("\"k\":2", "\"k\":-0"),
            GOOD.replace("0.2", "\"0.2\""),
            GOOD.replace("[1,2]", "[1,null]"),
            GOOD.replace("[1,2]", "[1,1e400]"),
            format!("{GOOD}x"),
        ] {
            assert!(!fast(&bad), "{bad}");
        }
    }

    #[test]
    fn end_messages() {
        let end = |s: &str| decode(MsgKind::End, s.as_bytes());
        assert!(matches!(
            end(r#"{"steps":3,"outcome":"goal","episode":4}"#),
            Some(Decoded::End(EpisodeEnd {
                episode: 4,
                outcome: Outcome::Goal,
                steps: 3
            }))
        ));
        for bad in [
            r#"{"episode":4,"outcome":"win","steps":3}"#,
            r#"{"episode":4,"outcome":"g\u006fal","steps":3}"#,
            r#"{"episode":4,"outcome":{"goal":null},"steps":3}"#,
            r#"{"episode":4,"outcome":"goal"}"#,
            r#"[4,"goal",3]"#,
        ] {
            assert!(end(bad).is_none(), "{bad}");
        }
        assert!(decode(MsgKind::Start, b"{}").is_none());
    }

    /// Decoding time per sample message, fast path against slow path. Run in release:
    /// `cargo test --release -p playsafe-dataset --lib -- --ignored --nocapture decode_speed`.
    #[test]
    #[ignore = "timing; run in release"]
    fn decode_speed() {
        let messages: Vec<Vec<u8>> = (0..20_000u64)
            .map(|k| {
                let v = |n: usize, s: f64| -> Vec<f64> {
                    (0..n)
                        .map(|i| ((k as f64) * s + i as f64).sin() / 3.0)
                        .collect()
                };
                let s = Sample {
                    k,
                    t: k as f64 * 0.05,
                    x: v(6, 0.05),
                    q: v(4, 0.07),
                    y: v(2, 0.11),
                    u: Some(v(2, 0.13)),
                    omega: Some(v(2, 0.17)),
                };
                super::super::encode_sample(7, &s).unwrap()
            })
            .collect();
        for (name, f) in [
            (
                "decode_slow",
                super::super::decode_slow as fn(_, &[u8]) -> _,
            ),
            ("decode", super::super::decode),
        ] {
            let t = std::time::Instant::now();
            for _ in 0..5 {
                for m in &messages {
                    std::hint::black_box(f(MsgKind::Sample, std::hint::black_box(m)).is_ok());
                }
            }
            let per = t.elapsed().as_secs_f64() / (5 * messages.len()) as f64;
            eprintln!("{name}: {:.2} µs per sample message", per * 1e6);
        }
    }
}
