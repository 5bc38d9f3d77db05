//! Limits on what a dataset file can make the reader allocate (`FORMAT.md` §1 "Limits").
//!
//! A file states sizes (a record's length, a chunk's uncompressed size) and its messages decode
//! into episodes held in memory; a small, hostile or damaged file could state or decode into
//! gigabytes. [`ReadLimits`] bounds each of them, and every bound is checked **before** the
//! memory is allocated or the decompression work is done:
//!
//! * a record's stored length and a chunk's declared uncompressed size against
//!   [`ReadLimits::max_record_bytes`] (damage, `FORMAT.md` §9), and a chunk must decompress to
//!   exactly the size it declares;
//! * a message, before it is decoded, by an upper bound of what decoding it can allocate
//!   ([`json_bound`]); after, by its decoded size ([`start_bytes`], [`sample_bytes`]) against
//!   what is left of its episode's [`ReadLimits::max_episode_bytes`] and of the file's
//!   [`ReadLimits::max_file_bytes`] ([`Usage`]).
//!
//! Decoded sizes are estimates of the heap the decoded data takes (structs, vectors, strings,
//! the `settings` JSON tree), deliberately on the high side; they do not depend on the
//! allocator.

use std::ffi::OsString;
use std::mem::size_of;

use serde_json::Value;

use crate::error::ErrorKind;
use crate::model::{EpisodeStart, Sample};

/// How much a dataset file may make the reader hold in memory; part of
/// [`crate::ReadOptions`]. Each field is a number of bytes; a file over a limit is rejected
/// with a [`crate::DatasetError`] naming the file, the episode (and step), the size, the limit
/// and the environment variable that raises it ([`ReadLimits::from_env`]).
///
/// The defaults ([`ReadLimits::DEFAULT`]) are far above what real datasets need (the reference
/// writer's chunks are about 1 MiB, an episode of 600,000 quadrotor samples, 10 minutes at
/// 1 kHz, decodes to about 180 MB, the shipped datasets' episodes to about 0.2 MB) and keep a
/// reader under 1 GiB whatever the file: it holds at most `max_file_bytes` of decoded data
/// (what decoding the next message can take included) plus one stored and one decompressed
/// chunk of at most `max_record_bytes` and about 1 MiB of buffers, 768 + 2 × 64 + 1 = 897 MiB.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadLimits {
    /// The largest record as stored in the file, and the largest chunk once decompressed: a
    /// record or chunk stating a larger size is damage (`FORMAT.md` §1, §9), found before
    /// anything is allocated for it or decompressed. The reader holds one stored and one
    /// decompressed chunk at a time. Default 64 MiB (`PLAYSAFE_MAX_RECORD_BYTES`).
    pub max_record_bytes: u64,
    /// The most one episode may take once decoded: the sum of its messages' decoded sizes,
    /// strings such as `source_name` and the `settings` JSON included. Default 256 MiB
    /// (`PLAYSAFE_MAX_EPISODE_BYTES`).
    pub max_episode_bytes: u64,
    /// The most decoded data held at once: the episodes held plus the records' bookkeeping
    /// (schemas, channels, the metadata, the ids of the episodes seen). For
    /// [`crate::read_file`], [`crate::read_file_with`] and [`crate::read_bytes`], which keep
    /// every episode, that is the whole dataset; for an [`crate::EpisodeStream`], the episodes
    /// not yet yielded (what the caller keeps is its own). Default 768 MiB
    /// (`PLAYSAFE_MAX_FILE_BYTES`), about 3 times the size of a file written by the reference
    /// writer.
    pub max_file_bytes: u64,
}

impl ReadLimits {
    /// 64 MiB per record or chunk, 256 MiB per episode, 768 MiB per file (the type's docs).
    pub const DEFAULT: ReadLimits = ReadLimits {
        max_record_bytes: 64 << 20,
        max_episode_bytes: 256 << 20,
        max_file_bytes: 768 << 20,
    };

    /// The defaults, with each limit whose environment variable is set taken from it:
    /// `PLAYSAFE_MAX_RECORD_BYTES`, `PLAYSAFE_MAX_EPISODE_BYTES`, `PLAYSAFE_MAX_FILE_BYTES`
    /// (the names [`Limit::env_var`] gives). A value is a positive whole number of bytes,
    /// optionally with a `KiB`, `MiB` or `GiB` suffix (`268435456`, `256MiB`); an unset or
    /// empty variable keeps the default. Anything else is an error naming the variable and
    /// its value.
    pub fn from_env() -> Result<ReadLimits, LimitEnvError> {
        Self::from_lookup(|name| std::env::var_os(name))
    }

    /// [`Self::from_env`] with the variables looked up by `var`.
    fn from_lookup(var: impl Fn(&str) -> Option<OsString>) -> Result<ReadLimits, LimitEnvError> {
        let mut limits = ReadLimits::DEFAULT;
        for limit in [Limit::Record, Limit::Episode, Limit::File] {
            let name = limit.env_var();
            let Some(value) = var(name) else {
                continue;
            };
            let Some(text) = value.to_str() else {
                return Err(LimitEnvError {
                    var: name,
                    value: value.to_string_lossy().into_owned(),
                    reason: "is not valid UTF-8".into(),
                });
            };
            if text.trim().is_empty() {
                continue;
            }
            let bytes = parse_bytes(text).map_err(|reason| LimitEnvError {
                var: name,
                value: text.to_string(),
                reason,
            })?;
            *limits.get_mut(limit) = bytes;
        }
        Ok(limits)
    }

    /// The value of one limit.
    pub fn get(&self, limit: Limit) -> u64 {
        match limit {
            Limit::Record => self.max_record_bytes,
            Limit::Episode => self.max_episode_bytes,
            Limit::File => self.max_file_bytes,
        }
    }

    fn get_mut(&mut self, limit: Limit) -> &mut u64 {
        match limit {
            Limit::Record => &mut self.max_record_bytes,
            Limit::Episode => &mut self.max_episode_bytes,
            Limit::File => &mut self.max_file_bytes,
        }
    }

    /// `max_record_bytes` as a `usize` (saturating), for mcap's reader.
    pub(crate) fn record_usize(&self) -> usize {
        usize::try_from(self.max_record_bytes).unwrap_or(usize::MAX)
    }
}

impl Default for ReadLimits {
    /// [`ReadLimits::DEFAULT`].
    fn default() -> Self {
        ReadLimits::DEFAULT
    }
}

/// One of the [`ReadLimits`], as named in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Limit {
    /// [`ReadLimits::max_record_bytes`].
    Record,
    /// [`ReadLimits::max_episode_bytes`].
    Episode,
    /// [`ReadLimits::max_file_bytes`].
    File,
}

impl Limit {
    /// The environment variable [`ReadLimits::from_env`] reads it from.
    pub fn env_var(self) -> &'static str {
        match self {
            Limit::Record => "PLAYSAFE_MAX_RECORD_BYTES",
            Limit::Episode => "PLAYSAFE_MAX_EPISODE_BYTES",
            Limit::File => "PLAYSAFE_MAX_FILE_BYTES",
        }
    }

    /// What it limits, as errors say it: "per record or chunk", "per episode", "per file".
    pub fn per(self) -> &'static str {
        match self {
            Limit::Record => "per record or chunk",
            Limit::Episode => "per episode",
            Limit::File => "of decoded data held per file",
        }
    }
}

/// `<value> bytes, over the limit of <max> bytes per ... (raise it with VAR=<n>)`.
pub(crate) fn over(value: u64, limit: Limit, max: u64) -> String {
    format!(
        "{value} bytes, over the limit of {max} bytes {} (raise it with {}=<n>)",
        limit.per(),
        limit.env_var()
    )
}

/// A limit's environment variable holds something that is not a byte count
/// ([`ReadLimits::from_env`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{var}={value:?} {reason} (expected a positive whole number of bytes, optionally with a KiB, MiB or GiB suffix, e.g. 268435456 or 256MiB)")]
pub struct LimitEnvError {
    /// The variable, e.g. `PLAYSAFE_MAX_EPISODE_BYTES`.
    pub var: &'static str,
    /// Its value (lossily decoded if it is not UTF-8).
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

/// `123`, `64KiB`, `256 MiB`, `1GiB` → bytes; 0 and overflow are errors.
fn parse_bytes(text: &str) -> Result<u64, String> {
    let text = text.trim();
    let digits = text
        .find(|c: char| !c.is_ascii_digit())
        .unwrap_or(text.len());
    let (number, suffix) = text.split_at(digits);
    if number.is_empty() {
        return Err("is not a number".into());
    }
    let shift = match suffix.trim() {
        "" | "B" => 0,
        "KiB" => 10,
        "MiB" => 20,
        "GiB" => 30,
        s => return Err(format!("has an unknown unit {s:?}")),
    };
    let n: u64 = number
        .parse()
        .map_err(|_| "is too large for a 64-bit byte count".to_string())?;
    if n == 0 {
        return Err("is 0 (a limit must be at least 1 byte)".into());
    }
    n.checked_mul(1 << shift)
        .ok_or_else(|| "is too large for a 64-bit byte count".into())
}

/// What the records read so far hold against [`ReadLimits::max_file_bytes`]: the bookkeeping
/// and the episodes held, plus (for the collecting readers) the episodes already yielded.
#[derive(Debug, Clone)]
pub(crate) struct Usage {
    pub limits: ReadLimits,
    /// Decoded bytes counted against the file limit.
    pub total: u64,
}

impl Usage {
    pub fn new(limits: ReadLimits) -> Self {
        Usage { limits, total: 0 }
    }

    /// What is left of the file limit.
    pub fn file_left(&self) -> u64 {
        self.limits.max_file_bytes.saturating_sub(self.total)
    }

    /// Counts `bytes` more against the file limit; over it, nothing is counted and the error
    /// says what the data held, with `what` (e.g. "schema 3") if given, would take.
    pub fn add(&mut self, bytes: u64, what: Option<&dyn Fn() -> String>) -> Result<(), ErrorKind> {
        let total = self.total.saturating_add(bytes);
        if total > self.limits.max_file_bytes {
            let what = match what {
                Some(what) => format!("the decoded data held, with {}, would take", what()),
                None => "the decoded data held would take".into(),
            };
            return Err(ErrorKind::TooLarge {
                what,
                value: total,
                limit: Limit::File,
                max: self.limits.max_file_bytes,
            });
        }
        self.total = total;
        Ok(())
    }

    /// Stops counting `bytes` (an episode dropped or handed to a caller that keeps it itself).
    pub fn release(&mut self, bytes: u64) {
        self.total = self.total.saturating_sub(bytes);
    }
}

/// Bytes decoding one JSON value can allocate at most, besides the text's own bytes: a
/// `serde_json::Value` in an array (growing by doubling: 2 × 32), or an object's entry with its
/// share of a B-tree node (a node of 11 slots may hold a single entry), plus the decoded
/// model's share (a number in a `Vec<f64>`, growing by doubling). Measured with a counting
/// allocator in `tests/alloc_bound.rs`: the worst shape, `[{"a":0},…]` (three values and a
/// node per element), takes 228 bytes per value.
pub(crate) const JSON_VALUE_BOUND: u64 = 320;

/// Bytes decoding can allocate per byte of JSON text: the parser's scratch buffer for escaped
/// strings, the string in the `Value` tree, and the decoded model's copy.
pub(crate) const JSON_BYTE_BOUND: u64 = 3;

/// An upper bound of what decoding the JSON message `data` can allocate (transiently and in
/// the decoded result), computed before it is decoded: [`JSON_BYTE_BOUND`] per byte plus
/// [`JSON_VALUE_BOUND`] per JSON value or key. The values are counted only when the cheap
/// bound (every byte a value) is over `budget`, so ordinary messages are not scanned; the
/// count is exact for valid JSON (one per `[`, `{`, `,` or `:` outside strings, plus one) and
/// never below what the parser builds from an invalid text before it fails.
pub(crate) fn json_bound(data: &[u8], budget: u64) -> u64 {
    let len = data.len() as u64;
    let cheap = len
        .saturating_mul(JSON_BYTE_BOUND + JSON_VALUE_BOUND)
        .saturating_add(JSON_VALUE_BOUND);
    if cheap <= budget {
        return cheap;
    }
    len.saturating_mul(JSON_BYTE_BOUND)
        .saturating_add(json_values(data).saturating_mul(JSON_VALUE_BOUND))
}

/// The number of JSON values and object keys in `data`, if it is valid JSON (otherwise at
/// least as many as a parser builds before it fails): one plus one per `[`, `{`, `,` and `:`
/// outside strings.
fn json_values(data: &[u8]) -> u64 {
    let mut n = 1u64;
    let mut in_string = false;
    let mut escaped = false;
    let mut i = 0;
    while i < data.len() {
        let b = data[i];
        i += 1;
        if in_string {
            if escaped {
                escaped = false;
            } else if b == b'\\' {
                escaped = true;
            } else if b == b'"' {
                in_string = false;
            } else {
                i = skip_string_bytes(data, i);
            }
        } else {
            match b {
                b'"' => in_string = true,
                b'[' | b'{' | b',' | b':' => n += 1,
                _ => {}
            }
        }
    }
    n
}

/// From `i`, skips 8 bytes at a time while none of them is `"` or `\` (the bytes inside a
/// string that matter), so that long strings are scanned fast.
fn skip_string_bytes(data: &[u8], mut i: usize) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    let has = |w: u64, byte: u8| {
        let x = w ^ (ONES * u64::from(byte));
        x.wrapping_sub(ONES) & !x & HIGH != 0
    };
    while let Some(word) = data.get(i..i + 8) {
        let w = u64::from_le_bytes(word.try_into().expect("8 bytes"));
        if has(w, b'"') || has(w, b'\\') {
            break;
        }
        i += 8;
    }
    i
}

/// The bytes a B-tree node of a JSON object takes (11 keys of 24 bytes, 11 values of 32, the
/// child edges of an internal node, lengths and the parent link), rounded up.
const MAP_NODE_BYTES: u64 = 11 * (24 + 32) + 12 * 8 + 16;

/// The heap a decoded JSON value owns (its own inline size is counted by its container):
/// strings' capacities, arrays' slots, objects' B-tree nodes (at least one per 5 entries, the
/// minimum fill) and keys, recursively. serde_json's parser nests at most 128 levels deep.
pub(crate) fn value_heap(v: &Value) -> u64 {
    match v {
        Value::Null | Value::Bool(_) | Value::Number(_) => 0,
        Value::String(s) => s.capacity() as u64,
        Value::Array(a) => {
            (a.capacity() * size_of::<Value>()) as u64 + a.iter().map(value_heap).sum::<u64>()
        }
        Value::Object(m) if m.is_empty() => 0,
        Value::Object(m) => {
            let nodes = 1 + m.len() as u64 / 5;
            nodes * MAP_NODE_BYTES
                + m.iter()
                    .map(|(k, v)| k.capacity() as u64 + value_heap(v))
                    .sum::<u64>()
        }
    }
}

/// The bytes a `Vec<f64>` owns.
fn floats(v: &[f64], capacity: usize) -> u64 {
    debug_assert!(capacity >= v.len());
    (capacity * size_of::<f64>()) as u64
}

/// The decoded size of a start message as held in an episode: the struct (and the episode's
/// other inline parts, its end message and sample vector) plus its strings, `settings` and
/// vectors.
pub(crate) fn start_bytes(s: &EpisodeStart) -> u64 {
    PENDING_BYTES
        + s.scenario.capacity() as u64
        + s.source_name.capacity() as u64
        + value_heap(&s.settings)
        + floats(&s.x0, s.x0.capacity())
        + s.init_offset
            .as_ref()
            .map_or(0, |d| floats(d, d.capacity()))
}

/// The bytes an episode being read takes besides its messages' heap, counted with its start
/// message: the episode struct and its slot in the queue (which grows by doubling).
pub(crate) const PENDING_BYTES: u64 = 2 * size_of::<crate::records::Pending>() as u64;

/// The bytes one episode id takes in the set of ids seen (a hash map entry of two `u64`, at a
/// load factor down to 7/16 after growth), kept after the episode is yielded.
pub(crate) const ID_BYTES: u64 = 40;

/// The heap a decoded sample's vectors own; its slot in the episode's sample vector is
/// counted when that vector grows.
pub(crate) fn sample_bytes(s: &Sample) -> u64 {
    let opt = |v: &Option<Vec<f64>>| v.as_ref().map_or(0, |v| floats(v, v.capacity()));
    floats(&s.x, s.x.capacity())
        + floats(&s.q, s.q.capacity())
        + floats(&s.y, s.y.capacity())
        + opt(&s.u)
        + opt(&s.omega)
}

/// The bytes of one slot of an episode's sample vector.
pub(crate) const SAMPLE_SLOT_BYTES: u64 = size_of::<Sample>() as u64;

#[cfg(test)]
mod tests {
    use super::*;

    fn lookup<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<OsString> + 'a {
        move |name| {
            vars.iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| OsString::from(v))
        }
    }

    #[test]
    fn env_overrides_each_limit() {
        assert_eq!(
            ReadLimits::from_lookup(lookup(&[])).unwrap(),
            ReadLimits::DEFAULT
        );
        let l = ReadLimits::from_lookup(lookup(&[
            ("PLAYSAFE_MAX_RECORD_BYTES", "1KiB"),
            ("PLAYSAFE_MAX_EPISODE_BYTES", " 12345 "),
            ("PLAYSAFE_MAX_FILE_BYTES", "2 GiB"),
        ]))
        .unwrap();
        assert_eq!(
            l,
            ReadLimits {
                max_record_bytes: 1024,
                max_episode_bytes: 12345,
                max_file_bytes: 2 << 30,
            }
        );
        let l = ReadLimits::from_lookup(lookup(&[("PLAYSAFE_MAX_FILE_BYTES", "")])).unwrap();
        assert_eq!(l, ReadLimits::DEFAULT, "empty is unset");
    }

    #[test]
    fn env_errors_name_the_variable_and_value() {
        let e = |v: &str| {
            ReadLimits::from_lookup(lookup(&[("PLAYSAFE_MAX_EPISODE_BYTES", v)]))
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            e("12x"),
            "PLAYSAFE_MAX_EPISODE_BYTES=\"12x\" has an unknown unit \"x\" (expected a positive \
             whole number of bytes, optionally with a KiB, MiB or GiB suffix, e.g. 268435456 \
             or 256MiB)"
        );
        assert!(e("0").contains("is 0 (a limit must be at least 1 byte)"));
        assert!(e("-5").contains("is not a number"), "{}", e("-5"));
        assert!(e("1.5GiB").contains("unknown unit"));
        assert!(e("99999999999999999999").contains("too large"));
        assert!(e("17179869184GiB").contains("too large"));
        assert!(e("MiB").contains("is not a number"));
    }

    #[test]
    fn json_values_counts_outside_strings() {
        assert_eq!(json_values(b"1"), 1);
        assert_eq!(json_values(b"[0,0,0]"), 4);
        assert_eq!(json_values(br#"{"a":[1,{"b":2}]}"#), 7);
        assert_eq!(json_values(br#"["[,:{", "\"[,", 2]"#), 4);
        // A string with an escaped quote, long enough for the 8-byte skips, then values:
        // every `[` and `,` is outside the string, at every cut.
        let long = format!(
            r#"["{}\"{}",{}]"#,
            "x".repeat(37),
            "y".repeat(50),
            "1,".repeat(9)
        );
        assert_eq!(json_values(long.as_bytes()), 12, "{long}");
        for cut in 0..long.len() {
            let prefix = &long.as_bytes()[..cut];
            let outside = prefix.iter().filter(|&&b| b == b',' || b == b'[').count();
            assert_eq!(json_values(prefix), 1 + outside as u64, "{cut}");
        }
    }

    #[test]
    fn json_bound_scans_only_large_messages() {
        let text = br#"{"a":"xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx"}"#;
        let cheap = json_bound(text, u64::MAX);
        assert_eq!(cheap, text.len() as u64 * 323 + 320);
        assert_eq!(json_bound(text, 0), text.len() as u64 * 3 + 3 * 320);
    }

    #[test]
    fn value_heap_counts_strings_arrays_and_maps() {
        let v: Value = serde_json::from_str(r#"{"ab":"xyz","c":[1,2]}"#).unwrap();
        let Value::Object(m) = &v else { panic!() };
        let arr = m["c"].as_array().unwrap().capacity() as u64 * 32;
        assert_eq!(value_heap(&v), MAP_NODE_BYTES + 2 + 3 + 1 + arr);
        assert_eq!(value_heap(&Value::Null), 0);
    }
}
