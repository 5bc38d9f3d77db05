//! The CDR encoding of ROS 2 messages (XCDR1 as ROS 2's default middleware writes it, MCAP
//! message encoding `cdr`): a 4-byte encapsulation header (`00 01` little endian, `00 00` big
//! endian, then two option bytes), then the fields in order, each primitive aligned to its
//! size (at most 8) from the end of the header; a string is a `uint32` length counting its NUL
//! and the bytes; a sequence a `uint32` count and the elements; a fixed array the elements.
//! [`decode`] reads a message into a [`Value`] by its [`Definitions`], refusing any count
//! that the remaining bytes cannot hold before allocating for it.

use crate::ros2msg::{Count, Definitions, Field, Kind, Primitive};

/// The most nested message levels [`decode`] follows (the schema check rules out cycles; this
/// bounds the stack whatever the schema).
pub const MAX_DEPTH: usize = 32;

/// A decoded value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A bool.
    Bool(bool),
    /// Any signed integer.
    Int(i64),
    /// Any unsigned integer.
    Uint(u64),
    /// `float32` or `float64`.
    Float(f64),
    /// A string (lossy UTF-8).
    Str(String),
    /// An array or a sequence.
    Array(Vec<Value>),
    /// A message: its fields in order.
    Message(Vec<(String, Value)>),
}

impl Value {
    /// The field `name` of a message.
    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Message(fields) => fields.iter().find(|(n, _)| n == name).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The value at a dotted path (`pose.pose.position.x`).
    pub fn path(&self, path: &str) -> Option<&Value> {
        path.split('.').try_fold(self, |v, name| v.field(name))
    }

    /// A number as f64 (integers too).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Float(x) => Some(x),
            Value::Int(i) => Some(i as f64),
            Value::Uint(u) => Some(u as f64),
            _ => None,
        }
    }
}

/// Why a message does not decode: what, and at which byte offset of the message.
#[derive(Clone, Debug, PartialEq)]
pub struct CdrError {
    /// The field (a dotted path from the message's root).
    pub field: String,
    /// The byte offset in the message (its encapsulation header included).
    pub offset: usize,
    /// What is wrong.
    pub why: String,
}

impl std::fmt::Display for CdrError {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "field {} at byte {}: {}",
            self.field, self.offset, self.why
        )
    }
}

impl std::error::Error for CdrError {}

/// Where in the message a value is: rendered as a dotted path (`pose.covariance[3]`) only
/// when an error needs it (building it for every field cost more than the decoding).
#[derive(Clone, Copy)]
enum At<'a> {
    /// The message's root.
    Root,
    /// Field `name` of the message at the parent.
    Field(&'a At<'a>, &'a str),
    /// Element `i` of the array at the parent.
    Index(&'a At<'a>, usize),
}

impl At<'_> {
    fn render(&self) -> String {
        match self {
            At::Root => String::new(),
            At::Field(parent, name) => match parent.render() {
                p if p.is_empty() => name.to_string(),
                p => format!("{p}.{name}"),
            },
            At::Index(parent, i) => format!("{}[{i}]", parent.render()),
        }
    }
}

struct Reader<'a> {
    data: &'a [u8],
    /// Position in `data`, which starts after the 4-byte header.
    pos: usize,
    little: bool,
}

impl Reader<'_> {
    fn err(&self, field: &At<'_>, why: impl Into<String>) -> CdrError {
        CdrError {
            field: field.render(),
            offset: self.pos + 4,
            why: why.into(),
        }
    }

    fn take(&mut self, n: usize, align: usize, field: &At<'_>) -> Result<&[u8], CdrError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start.checked_add(n).filter(|&e| e <= self.data.len());
        let Some(end) = end else {
            return Err(self.err(
                field,
                format!(
                    "the message ends ({} bytes) before this {n}-byte value",
                    self.data.len() + 4
                ),
            ));
        };
        self.pos = end;
        Ok(&self.data[start..end])
    }

    fn uint(&mut self, n: usize, field: &At<'_>) -> Result<u64, CdrError> {
        let little = self.little;
        let b = self.take(n, n, field)?;
        let mut v = 0u64;
        for i in 0..n {
            let byte = if little { b[n - 1 - i] } else { b[i] };
            v = v << 8 | u64::from(byte);
        }
        Ok(v)
    }

    fn primitive(&mut self, p: Primitive, field: &At<'_>) -> Result<Value, CdrError> {
        let n = p.size();
        Ok(match p {
            Primitive::Bool => {
                let b = self.uint(1, field)?;
                if b > 1 {
                    return Err(self.err(field, format!("bool byte {b} is neither 0 nor 1")));
                }
                Value::Bool(b == 1)
            }
            Primitive::Uint8 | Primitive::Uint16 | Primitive::Uint32 | Primitive::Uint64 => {
                Value::Uint(self.uint(n, field)?)
            }
            Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64 => {
                let u = self.uint(n, field)?;
                let shift = 64 - 8 * n as u32;
                Value::Int(((u << shift) as i64) >> shift)
            }
            Primitive::Float32 => {
                Value::Float(f64::from(f32::from_bits(self.uint(4, field)? as u32)))
            }
            Primitive::Float64 => Value::Float(f64::from_bits(self.uint(8, field)?)),
            Primitive::String => {
                let len = self.uint(4, field)? as usize;
                let bytes = self.take(len, 1, field)?;
                let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
                Value::Str(String::from_utf8_lossy(text).into_owned())
            }
        })
    }

    /// The smallest wire size of one element (to cap a count by the bytes left).
    fn min_size(defs: &Definitions, kind: &Kind) -> usize {
        match kind {
            Kind::Primitive(p) => p.size(),
            Kind::Message(m) => defs.min_size(m),
        }
    }

    fn element(
        &mut self,
        defs: &Definitions,
        kind: &Kind,
        path: &At<'_>,
        depth: usize,
    ) -> Result<Value, CdrError> {
        match kind {
            Kind::Primitive(p) => self.primitive(*p, path),
            Kind::Message(m) => self.message(defs, m, path, depth + 1),
        }
    }

    fn field(
        &mut self,
        defs: &Definitions,
        f: &Field,
        path: &At<'_>,
        depth: usize,
    ) -> Result<Value, CdrError> {
        let n = match f.count {
            Count::One => return self.element(defs, &f.kind, path, depth),
            Count::Fixed(n) => n,
            Count::Sequence => self.uint(4, path)? as usize,
        };
        let least = Self::min_size(defs, &f.kind).max(1);
        let left = self.data.len().saturating_sub(self.pos);
        if n > left / least {
            return Err(self.err(
                path,
                format!("{n} elements of at least {least} bytes, but {left} bytes are left"),
            ));
        }
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            out.push(self.element(defs, &f.kind, &At::Index(path, i), depth)?);
        }
        Ok(Value::Array(out))
    }

    fn message(
        &mut self,
        defs: &Definitions,
        name: &str,
        path: &At<'_>,
        depth: usize,
    ) -> Result<Value, CdrError> {
        if depth > MAX_DEPTH {
            return Err(self.err(path, format!("nested deeper than {MAX_DEPTH} messages")));
        }
        let fields = &defs.types[name];
        if fields.is_empty() {
            // An empty message is one placeholder byte on the wire.
            self.uint(1, path)?;
            return Ok(Value::Message(Vec::new()));
        }
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let at = At::Field(path, &f.name);
            out.push((f.name.clone(), self.field(defs, f, &at, depth)?));
        }
        Ok(Value::Message(out))
    }
}

/// Decodes one CDR message of the schema's root type.
pub fn decode(defs: &Definitions, data: &[u8]) -> Result<Value, CdrError> {
    let header = |why: String| CdrError {
        field: "(encapsulation header)".into(),
        offset: 0,
        why,
    };
    let Some((head, body)) = data.split_first_chunk::<4>() else {
        return Err(header(format!("{} bytes: no 4-byte header", data.len())));
    };
    let little = match head[..2] {
        [0, 1] => true,
        [0, 0] => false,
        [a, b] => {
            return Err(header(format!(
                "representation {a:02x} {b:02x} is not plain CDR (00 00 or 00 01)"
            )))
        }
        _ => unreachable!("two bytes"),
    };
    let mut r = Reader {
        data: body,
        pos: 0,
        little,
    };
    r.message(defs, &defs.root, &At::Root, 0)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::ros2msg::Definitions;

    /// A little-endian CDR writer for the tests (the encoder the decoder must invert).
    pub(crate) struct Writer {
        pub buf: Vec<u8>,
        big: bool,
    }

    impl Writer {
        pub fn new(big: bool) -> Self {
            Writer {
                buf: vec![0, u8::from(!big), 0, 0],
                big,
            }
        }
        fn align(&mut self, n: usize) {
            while !(self.buf.len() - 4).is_multiple_of(n) {
                self.buf.push(0);
            }
        }
        fn bytes(&mut self, le: &[u8]) {
            self.align(le.len());
            if self.big {
                self.buf.extend(le.iter().rev());
            } else {
                self.buf.extend(le);
            }
        }
        pub fn f64(&mut self, x: f64) -> &mut Self {
            self.bytes(&x.to_le_bytes());
            self
        }
        pub fn i32(&mut self, x: i32) -> &mut Self {
            self.bytes(&x.to_le_bytes());
            self
        }
        pub fn u32(&mut self, x: u32) -> &mut Self {
            self.bytes(&x.to_le_bytes());
            self
        }
        pub fn string(&mut self, s: &str) -> &mut Self {
            self.u32(s.len() as u32 + 1);
            self.buf.extend(s.as_bytes());
            self.buf.push(0);
            self
        }
    }

    /// An Odometry message: stamp, frames, pose (position, orientation), covariances, twist.
    pub(crate) fn odometry(big: bool, stamp: (i32, u32), xyz: [f64; 3], q: [f64; 4]) -> Vec<u8> {
        let mut w = Writer::new(big);
        w.i32(stamp.0)
            .u32(stamp.1)
            .string("odom")
            .string("base_link");
        for v in xyz.into_iter().chain(q) {
            w.f64(v);
        }
        for _ in 0..36 {
            w.f64(0.0);
        }
        for _ in 0..6 + 36 {
            w.f64(0.5);
        }
        w.buf
    }

    fn defs() -> Definitions {
        Definitions::parse("nav_msgs/msg/Odometry", crate::ros2msg::tests::ODOMETRY).unwrap()
    }

    #[test]
    fn an_odometry_message_decodes_in_both_byte_orders() {
        for big in [false, true] {
            let data = odometry(
                big,
                (12, 500_000_000),
                [1.5, -2.0, 0.0],
                [0.0, 0.0, 0.6, 0.8],
            );
            let v = decode(&defs(), &data).unwrap();
            assert_eq!(v.path("header.stamp.sec"), Some(&Value::Int(12)));
            assert_eq!(
                v.path("header.stamp.nanosec"),
                Some(&Value::Uint(500_000_000))
            );
            assert_eq!(v.path("header.frame_id"), Some(&Value::Str("odom".into())));
            assert_eq!(
                v.path("child_frame_id"),
                Some(&Value::Str("base_link".into()))
            );
            assert_eq!(
                v.path("pose.pose.position.x").and_then(Value::as_f64),
                Some(1.5)
            );
            assert_eq!(
                v.path("pose.pose.position.y").and_then(Value::as_f64),
                Some(-2.0)
            );
            assert_eq!(
                v.path("pose.pose.orientation.w").and_then(Value::as_f64),
                Some(0.8)
            );
            let Some(Value::Array(cov)) = v.path("twist.covariance") else {
                panic!("covariance")
            };
            assert_eq!(cov.len(), 36);
        }
    }

    #[test]
    fn damaged_messages_name_the_field_and_the_byte() {
        let good = odometry(false, (1, 2), [1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]);
        // Cut anywhere: an error, never a panic, naming a field.
        for n in 0..good.len() {
            let e = decode(&defs(), &good[..n]).unwrap_err();
            assert!(!e.field.is_empty() && e.offset <= n.max(4), "{n}: {e}");
        }
        // A string length past the end.
        let mut bad = good.clone();
        bad[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = decode(&defs(), &bad).unwrap_err().to_string();
        assert!(
            e.contains("header.frame_id") && e.contains("byte 16"),
            "{e}"
        );
        // Not plain CDR.
        let mut bad = good.clone();
        bad[1] = 7;
        assert!(decode(&defs(), &bad)
            .unwrap_err()
            .to_string()
            .contains("not plain CDR"));
        // A sequence count the bytes cannot hold is refused before allocating.
        let d = Definitions::parse("p/msg/T", "float64[] v\n").unwrap();
        let mut w = Writer::new(false);
        w.u32(u32::MAX);
        let e = decode(&d, &w.buf).unwrap_err().to_string();
        assert!(
            e.contains("4294967295 elements") && e.contains("0 bytes are left"),
            "{e}"
        );
    }

    proptest::proptest! {
        /// Whatever the bytes, decoding returns (a value or an error), never panics.
        #[test]
        fn arbitrary_bytes_never_panic(data in proptest::collection::vec(0u8..=255, 0..600)) {
            let _ = decode(&defs(), &data);
        }

        /// Written values are read back exactly.
        #[test]
        fn poses_round_trip(x in -1e6..1e6f64, y in -1e6..1e6f64, sec in 0..i32::MAX, ns in 0..1_000_000_000u32, big: bool) {
            let data = odometry(big, (sec, ns), [x, y, 0.25], [0.0, 0.0, 0.0, 1.0]);
            let v = decode(&defs(), &data).unwrap();
            proptest::prop_assert_eq!(v.path("pose.pose.position.x").and_then(Value::as_f64), Some(x));
            proptest::prop_assert_eq!(v.path("pose.pose.position.y").and_then(Value::as_f64), Some(y));
            proptest::prop_assert_eq!(v.path("header.stamp.sec"), Some(&Value::Int(i64::from(sec))));
            proptest::prop_assert_eq!(v.path("header.stamp.nanosec"), Some(&Value::Uint(u64::from(ns))));
        }
    }
}
