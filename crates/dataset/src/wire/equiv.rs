//! Equivalence of [`decode`] (fast path, then fallback) and [`decode_slow`]: property tests
//! over generated start, sample and end messages, valid and mutated (missing, extra, renamed,
//! escaped and duplicate keys; nulls and wrong types; integers, floats, huge and out-of-range
//! numbers and malformed number literals; whitespace; arrays instead of objects; truncation,
//! trailing bytes and byte-level damage). Each asserts that both give the same `Ok` value, bit
//! for bit, or the same error, and that the fast path was taken often enough to matter.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

use super::{decode, decode_slow, encode_end, encode_sample, fast, Decoded};
use crate::model::{EpisodeEnd, Outcome, Sample};
use crate::schema::MsgKind;

/// A result as a string that differs whenever the results differ: values with every float's
/// bits (`Debug` alone would not show the sign of a zero in all contexts), errors with their
/// location and kind.
fn fingerprint(r: &Result<Decoded, crate::error::Problem>) -> String {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    match r {
        Ok(Decoded::Sample { episode, sample: s }) => format!(
            "sample {episode} {s:?} t={} x={:?} q={:?} y={:?} u={:?} omega={:?}",
            s.t.to_bits(),
            bits(&s.x),
            bits(&s.q),
            bits(&s.y),
            s.u.as_deref().map(bits),
            s.omega.as_deref().map(bits),
        ),
        Ok(Decoded::Start(s)) => format!(
            "start {s:?} h={} x0={:?} d={:?}",
            s.h.to_bits(),
            bits(&s.x0),
            s.init_offset.as_deref().map(bits)
        ),
        Ok(Decoded::End(e)) => format!("end {e:?}"),
        Err(p) => format!(
            "error {:?}/{:?}: {:?} = {}",
            p.episode, p.step, p.kind, p.kind
        ),
    }
}

/// Counts of one property run: cases, slow-path `Ok`s, fast-path hits.
#[derive(Default)]
struct Stats {
    cases: AtomicU64,
    ok: AtomicU64,
    fast: AtomicU64,
}

/// Asserts `decode == decode_slow` on `json`, counting.
fn same(kind: MsgKind, json: &[u8], stats: &Stats) -> Result<(), TestCaseError> {
    let slow = decode_slow(kind, json);
    let both = decode(kind, json);
    let took_fast = fast::decode(kind, json).is_some();
    stats.cases.fetch_add(1, Relaxed);
    stats.ok.fetch_add(u64::from(slow.is_ok()), Relaxed);
    stats.fast.fetch_add(u64::from(took_fast), Relaxed);
    prop_assert!(
        !took_fast || slow.is_ok(),
        "fast path accepted what the slow path rejects: {}",
        String::from_utf8_lossy(json)
    );
    prop_assert_eq!(
        fingerprint(&both),
        fingerprint(&slow),
        "{}",
        String::from_utf8_lossy(json)
    );
    Ok(())
}

/// Runs `strategy` for `cases` cases and checks that at least `min_fast` of them (a fraction)
/// took the fast path and at least `min_err` were errors.
fn run(kind: MsgKind, strategy: BoxedStrategy<String>, cases: u32, min_fast: f64, min_err: f64) {
    let stats = Stats::default();
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new(config)
        .run(&strategy, |json| same(kind, json.as_bytes(), &stats))
        .unwrap();
    let n = stats.cases.load(Relaxed) as f64;
    let fast = stats.fast.load(Relaxed) as f64 / n;
    let err = 1.0 - stats.ok.load(Relaxed) as f64 / n;
    eprintln!(
        "{kind:?}: {n} cases, {:.1}% fast path, {:.1}% slow-path errors",
        100.0 * fast,
        100.0 * err
    );
    assert!(fast >= min_fast, "fast path taken in only {fast} of cases");
    assert!(err >= min_err, "errors in only {err} of cases");
}

/// Valid number literals at the edges of the grammar and the f64 range.
#[rustfmt::skip]
const VALID_EDGES: &[&str] = &[
    "0", "-0", "0.0", "-0.0", "1", "-1", "2.0", "2.5", "1e2", "1E2", "1e+2", "1e-2", "0e0",
    "18446744073709551615", "18446744073709551616", "-9223372036854775808",
    "-9223372036854775809", "9007199254740993", "1e308", "1.7976931348623157e308",
    "1.7976931348623158e308", "5e-324", "2.4703282292062327e-324", "2e-324", "1e-400",
    "0e99999", "0.1e-2", "-1e-400",
];

/// Number literals out of the f64 range or malformed.
#[rustfmt::skip]
const BAD_NUMBERS: &[&str] = &[
    "1.7976931348623159e308", "1e309", "-1e309", "1e400", "01", "-01", "1.", "+1", ".5",
    "-", "1e", "1e+", "NaN", "Infinity", "-Infinity", "0x10", "1_0", "1.5.2", "- 1",
];

/// JSON values that are not numbers, some malformed.
#[rustfmt::skip]
const OTHERS: &[&str] = &[
    "null", "true", "false", "\"x\"", "\"0.2\"", "\"\"", "[]", "{}", "[1]", "[null]",
    "{\"a\":1}", "nul", "tru", "", "\"open", "[1,]", "[1", "{", "NULL",
];

/// Values of a start message's `settings` (only objects are valid).
#[rustfmt::skip]
const SETTINGS: &[&str] = &[
    "{}", "{\"a\":1}", "{\"a\":1,\"a\":[2,{}]}", "{\"s\":\"x\",\"n\":null}", "[]", "null", "1",
];

/// `n` decimal digits (at least one, fewer than `n`), the first not 0 when `lead` is false.
fn digits(n: usize, lead: bool) -> BoxedStrategy<String> {
    (if lead { 0u8 } else { 1 }..10, vec(0u8..10, 0..n - 1))
        .prop_map(|(first, rest)| {
            std::iter::once(first)
                .chain(rest)
                .map(|d| char::from(b'0' + d))
                .collect()
        })
        .boxed()
}

/// Number literals from the JSON grammar, with up to `exp` exponent digits.
fn grammar(exp: usize) -> BoxedStrategy<String> {
    (
        any::<bool>(),
        prop_oneof![Just("0".to_string()), digits(30, false)],
        proptest::option::of(digits(30, true)),
        proptest::option::of((
            prop::sample::select(vec!["e", "E"]),
            prop::sample::select(vec!["", "+", "-"]),
            digits(exp, true),
        )),
    )
        .prop_map(|(neg, int, frac, exp)| {
            let mut s = if neg { "-".to_string() } else { String::new() };
            s += &int;
            if let Some(f) = frac {
                s += ".";
                s += &f;
            }
            if let Some((e, sign, d)) = exp {
                s += e;
                s += sign;
                s += &d;
            }
            s
        })
        .boxed()
}

/// Valid number literals: the formats Rust prints, integers of every size (beyond `u64` and
/// `i64` too), edge cases of the f64 range, and grammar literals that stay in range.
fn valid_number() -> BoxedStrategy<String> {
    let finite = any::<f64>().prop_filter("finite", |x| x.is_finite());
    let edge = prop::sample::select(VALID_EDGES).prop_map(str::to_string);
    let long = prop_oneof![
        (1usize..300).prop_map(|n| format!("1{}", "0".repeat(n))),
        (1usize..500).prop_map(|n| format!("0.{}1", "0".repeat(n))),
        (1usize..40).prop_map(|n| format!("-{}", "9".repeat(n))),
    ];
    prop_oneof![
        3 => finite.clone().prop_map(|x| format!("{x:?}")),
        1 => finite.clone().prop_map(|x| format!("{x:e}")),
        1 => finite.prop_map(|x| format!("{x:.20}")),
        2 => any::<u64>().prop_map(|n| n.to_string()),
        2 => any::<i64>().prop_map(|n| n.to_string()),
        2 => (0u64..1000).prop_map(|n| n.to_string()),
        3 => grammar(3),
        3 => edge,
        1 => long,
    ]
    .boxed()
}

/// Number literals, valid and not: [`valid_number`] or out of range or malformed.
fn number() -> BoxedStrategy<String> {
    let bad = prop::sample::select(BAD_NUMBERS).prop_map(str::to_string);
    prop_oneof![
        8 => valid_number(),
        2 => grammar(6),
        2 => bad,
        1 => (300usize..500).prop_map(|n| format!("1{}", "0".repeat(n))),
    ]
    .boxed()
}

/// JSON values that are not numbers, some malformed.
fn other() -> BoxedStrategy<String> {
    prop::sample::select(OTHERS)
        .prop_map(str::to_string)
        .boxed()
}

/// A valid value for an integer field.
fn valid_integer() -> BoxedStrategy<String> {
    prop_oneof![
        3 => (0u64..20).prop_map(|n| n.to_string()),
        1 => any::<u64>().prop_map(|n| n.to_string()),
        1 => Just(u64::MAX.to_string()),
    ]
    .boxed()
}

/// A value for an integer field.
fn integer() -> BoxedStrategy<String> {
    prop_oneof![4 => valid_integer(), 4 => number(), 1 => other()].boxed()
}

/// A value for a float field.
fn float() -> BoxedStrategy<String> {
    prop_oneof![10 => number(), 1 => other()].boxed()
}

/// An array of fewer than `len` `element`s, with whitespace from `ws`.
fn array(
    element: BoxedStrategy<String>,
    len: usize,
    ws: BoxedStrategy<String>,
) -> BoxedStrategy<String> {
    (vec(element, 0..len), ws)
        .prop_map(|(items, w)| format!("[{w}{}{w}]", items.join(&format!("{w},{w}"))))
        .boxed()
}

/// A valid value for an array-of-floats field.
fn valid_floats() -> BoxedStrategy<String> {
    array(valid_number(), 24, json_ws())
}

/// A value for an array-of-floats field: mostly arrays, of numbers mostly.
fn floats() -> BoxedStrategy<String> {
    let element = prop_oneof![16 => number(), 1 => other()].boxed();
    prop_oneof![10 => array(element, 8, ws()), 1 => number(), 1 => other()].boxed()
}

/// A valid value for a nullable array-of-floats field.
fn valid_nullable_floats() -> BoxedStrategy<String> {
    prop_oneof![1 => Just("null".to_string()), 2 => valid_floats()].boxed()
}

/// A value for a nullable array-of-floats field.
fn nullable_floats() -> BoxedStrategy<String> {
    prop_oneof![3 => Just("null".to_string()), 6 => floats()].boxed()
}

/// A valid value for a string field whose valid values are `names`.
fn valid_string(names: &'static [&'static str]) -> BoxedStrategy<String> {
    prop::sample::select(names)
        .prop_map(|n| format!("{n:?}"))
        .boxed()
}

/// A value for a string field whose valid values are `names`: those, escaped, or others.
fn string(names: &'static [&'static str]) -> BoxedStrategy<String> {
    let escaped = prop::sample::select(names).prop_map(|n| {
        let mut c = n.chars();
        c.next().map_or_else(
            || "\"\"".into(),
            |f| format!("\"\\u{:04x}{}\"", f as u32, c.as_str()),
        )
    });
    prop_oneof![
        6 => valid_string(names),
        2 => escaped,
        1 => prop::sample::select(names).prop_map(|n| format!("{{{n:?}:null}}")),
        2 => any::<String>().prop_map(|s| serde_json::to_string(&s).unwrap()),
        1 => Just(format!("\"{}\"", "long".repeat(20))),
        1 => Just("\"bad \\x escape\"".to_string()),
        1 => integer(),
        1 => other(),
    ]
    .boxed()
}

/// Whitespace between tokens: mostly none or JSON whitespace, rarely a non-JSON blank.
fn ws() -> BoxedStrategy<String> {
    prop_oneof![
        12 => Just(String::new()),
        2 => Just(" ".to_string()),
        1 => Just("\n  ".to_string()),
        1 => Just("\t".to_string()),
        1 => Just("\r\n".to_string()),
        1 => Just("\u{a0}".to_string()),
        1 => Just("\u{c}".to_string()),
    ]
    .boxed()
}

/// JSON whitespace only.
fn json_ws() -> BoxedStrategy<String> {
    prop::sample::select(vec!["", "", "", " ", "\n  ", "\t", "\r\n"])
        .prop_map(str::to_string)
        .boxed()
}

/// A key as written: plain, with its first letter escaped, or another spelling.
fn key(name: &'static str) -> BoxedStrategy<String> {
    let escaped = name
        .chars()
        .next()
        .map(|f| format!("\"\\u{:04x}{}\"", f as u32, &name[f.len_utf8()..]))
        .unwrap_or_default();
    prop_oneof![
        20 => Just(format!("{name:?}")),
        2 => Just(escaped),
        1 => Just(format!("\"{} \"", name)),
        1 => Just(format!("\"{}\"", name.to_uppercase())),
        1 => Just(name.to_string()),
    ]
    .boxed()
}

/// One field of a message: its name, a strategy for valid values and one for any value.
struct Field {
    name: &'static str,
    valid: BoxedStrategy<String>,
    any: BoxedStrategy<String>,
}

fn field(name: &'static str, valid: BoxedStrategy<String>, any: BoxedStrategy<String>) -> Field {
    Field { name, valid, any }
}

/// Renders entries `(key, value)` as an object, in order or shuffled, with whitespace `w`.
fn render(entries: Vec<(String, String)>, ws: BoxedStrategy<String>) -> BoxedStrategy<String> {
    (any::<bool>(), ws)
        .prop_flat_map(move |(shuffle, w)| {
            let order = if shuffle {
                Just(entries.clone()).prop_shuffle().boxed()
            } else {
                Just(entries.clone()).boxed()
            };
            order.prop_map(move |all| {
                let body: Vec<String> = all
                    .iter()
                    .map(|(k, v)| format!("{w}{k}{w}:{w}{v}"))
                    .collect();
                format!("{w}{{{}{w}}}{w}", body.join(","))
            })
        })
        .boxed()
}

/// A valid object of the given fields: each once, with a valid value, under its own name
/// (sometimes escaped), in any order, with JSON whitespace.
fn clean_object(fields: &[Field]) -> BoxedStrategy<String> {
    let entries: Vec<_> = fields
        .iter()
        .map(|f| {
            let k = prop_oneof![
                20 => Just(format!("{:?}", f.name)),
                1 => key(f.name),
            ];
            (k, f.valid.clone())
        })
        .collect();
    entries.prop_flat_map(|e| render(e, json_ws())).boxed()
}

/// An object of the given fields. Each field is usually present once with a value from its
/// strategy (valid or any), sometimes missing, duplicated (same or another value) or under
/// another key; there may be extra fields, the order may be shuffled, and whitespace goes
/// between the tokens.
fn mutated_object(fields: &[Field]) -> BoxedStrategy<String> {
    let entries: Vec<_> = fields
        .iter()
        .map(|f| {
            let value = prop_oneof![3 => f.valid.clone(), 1 => f.any.clone()].boxed();
            let one = (key(f.name), value.clone()).prop_map(|(k, v)| vec![(k, v)]);
            let twice = (key(f.name), value.clone(), value, any::<bool>()).prop_map(
                move |(k, a, b, same)| vec![(k.clone(), a.clone()), (k, if same { a } else { b })],
            );
            prop_oneof![
                40 => one,
                2 => Just(Vec::new()),
                2 => twice,
                1 => Just(vec![("\"w\"".to_string(), "null".to_string())]),
            ]
        })
        .collect();
    let extra = prop_oneof![
        20 => Just(Vec::new()),
        1 => Just(vec![("\"extra\"".to_string(), "1".to_string())]),
        1 => Just(vec![("\"\"".to_string(), "null".to_string())]),
    ];
    (entries, extra)
        .prop_flat_map(|(entries, extra)| {
            render(entries.into_iter().flatten().chain(extra).collect(), ws())
        })
        .boxed()
}

/// A whole message: a clean object, a mutated one, or the values as an array (serde_json would
/// deserialise a struct from it); the mutated ones rarely truncated, extended with trailing
/// bytes or damaged.
fn message(fields: Vec<Field>) -> BoxedStrategy<String> {
    let as_array = fields
        .iter()
        .map(|f| f.valid.clone())
        .collect::<Vec<_>>()
        .prop_map(|values| format!("[{}]", values.join(",")));
    let mutated = (
        mutated_object(&fields),
        0u8..30,
        any::<prop::sample::Index>(),
        any::<u8>(),
    )
        .prop_map(|(text, damage, at, byte)| {
            let mut b = text.into_bytes();
            let i = at.index(b.len() + 1);
            match damage {
                0 => b.truncate(i),
                1 => b.extend_from_slice(b"x"),
                2 => b.extend_from_slice(b" {}"),
                3 if i < b.len() => b[i] = byte & 0x7f,
                4 => b.insert(i, byte & 0x7f),
                5 if i < b.len() => {
                    b.remove(i);
                }
                _ => {}
            }
            String::from_utf8_lossy(&b).into_owned()
        });
    prop_oneof![10 => clean_object(&fields), 10 => mutated, 1 => as_array].boxed()
}

fn sample_message() -> BoxedStrategy<String> {
    message(vec![
        field("episode", valid_integer(), integer()),
        field("k", valid_integer(), integer()),
        field("t", valid_number(), float()),
        field("x", valid_floats(), floats()),
        field("q", valid_floats(), floats()),
        field("y", valid_floats(), floats()),
        field("u", valid_nullable_floats(), nullable_floats()),
        field("omega", valid_nullable_floats(), nullable_floats()),
    ])
}

const SOURCES: &[&str] = &["human", "operator-model", "planner", "external"];
const OUTCOMES: &[&str] = &["goal", "unsafe", "timeout", "aborted"];

fn start_message() -> BoxedStrategy<String> {
    let settings = prop::sample::select(SETTINGS)
        .prop_map(str::to_string)
        .boxed();
    let dims = || {
        vec![
            field("n", valid_integer(), integer()),
            field("nq", valid_integer(), integer()),
            field("m", valid_integer(), integer()),
        ]
    };
    let any_dims = prop_oneof![8 => mutated_object(&dims()), 1 => other()].boxed();
    let names = &["point-mass", "", "rigid-object"];
    message(vec![
        field("episode", valid_integer(), integer()),
        field("scenario", valid_string(names), string(names)),
        field("source", valid_string(SOURCES), string(SOURCES)),
        field(
            "source_name",
            valid_string(&["", "p"]),
            string(&["", "planner v1"]),
        ),
        field("settings", Just("{}".to_string()).boxed(), settings),
        field("h", valid_number(), float()),
        field("dims", clean_object(&dims()), any_dims),
        field("x0", valid_floats(), floats()),
        field("init_offset", valid_nullable_floats(), nullable_floats()),
    ])
}

fn end_message() -> BoxedStrategy<String> {
    message(vec![
        field("episode", valid_integer(), integer()),
        field("outcome", valid_string(OUTCOMES), string(OUTCOMES)),
        field("steps", valid_integer(), integer()),
    ])
}

#[test]
fn sample_messages_decode_the_same() {
    run(MsgKind::Sample, sample_message(), 30_000, 0.3, 0.3);
}

#[test]
fn end_messages_decode_the_same() {
    run(MsgKind::End, end_message(), 20_000, 0.3, 0.3);
}

#[test]
fn start_messages_decode_the_same() {
    // The fast path never takes start messages; this checks that it leaves them alone.
    run(MsgKind::Start, start_message(), 10_000, 0.0, 0.3);
}

/// Valid-looking sample messages with only the numbers varied, so most are accepted.
#[test]
fn numbers_decode_the_same() {
    let n = || prop_oneof![30 => valid_number(), 1 => number(), 1 => other()].boxed();
    let u = prop_oneof![1 => Just("null".to_string()), 4 => array(n(), 24, json_ws())];
    let k = prop_oneof![4 => valid_integer(), 1 => integer()];
    let strategy = (n(), array(n(), 24, json_ws()), u, k)
        .prop_map(|(t, x, u, k)| {
            format!(
                r#"{{"episode":3,"k":{k},"t":{t},"x":{x},"q":[],"y":[1],"u":{u},"omega":null}}"#
            )
        })
        .boxed();
    run(MsgKind::Sample, strategy, 30_000, 0.2, 0.2);
}

/// Every message the writer encodes takes the fast path and decodes to itself, bit for bit.
#[test]
fn encoded_messages_take_the_fast_path() {
    let finite = || any::<f64>().prop_filter("finite", |x| x.is_finite());
    let floats = move || vec(finite(), 0..40);
    let sample = (
        any::<u64>(),
        any::<u64>(),
        finite(),
        floats(),
        floats(),
        floats(),
        proptest::option::of(floats()),
        proptest::option::of(floats()),
    );
    let stats = Stats::default();
    let config = Config {
        cases: 5_000,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new(config.clone());
    runner
        .run(&sample, |(episode, k, t, x, q, y, u, omega)| {
            let s = Sample {
                k,
                t,
                x,
                q,
                y,
                u,
                omega,
            };
            let bytes = encode_sample(episode, &s).unwrap();
            same(MsgKind::Sample, &bytes, &stats)?;
            let Some(fast) = fast::decode(MsgKind::Sample, &bytes) else {
                return Err(TestCaseError::fail("fast path not taken"));
            };
            let expected = Decoded::Sample { episode, sample: s };
            prop_assert_eq!(fingerprint(&Ok(fast)), fingerprint(&Ok(expected)));
            Ok(())
        })
        .unwrap();
    let end = (
        any::<u64>(),
        prop::sample::select(Outcome::ALL.to_vec()),
        any::<u64>(),
    );
    TestRunner::new(config)
        .run(&end, |(episode, outcome, steps)| {
            let e = EpisodeEnd {
                episode,
                outcome,
                steps,
            };
            let bytes = encode_end(&e).unwrap();
            prop_assert!(matches!(
                fast::decode(MsgKind::End, &bytes),
                Some(Decoded::End(d)) if d == e
            ));
            same(MsgKind::End, &bytes, &stats)
        })
        .unwrap();
    assert_eq!(stats.fast.load(Relaxed), stats.cases.load(Relaxed));
}
