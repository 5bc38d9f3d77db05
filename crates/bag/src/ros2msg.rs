//! ROS 2 message definitions (`.msg` text, MCAP schema encoding `ros2msg`): the schema of a
//! channel holds the message's own definition followed by every type it uses, each after a
//! line of `=` and `MSG: pkg/Type`. [`Definitions::parse`] reads them into field lists;
//! [`crate::cdr`] decodes messages by them.

use std::collections::HashMap;

use crate::BagError;

/// The most fields one message type may declare, and the most types one schema may define
/// (caps before allocation: a schema is read from the file).
pub const MAX_FIELDS: usize = 256;
/// The most types one schema may define.
pub const MAX_TYPES: usize = 256;

/// A primitive ROS 2 type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primitive {
    /// `bool` (1 byte).
    Bool,
    /// `int8` (and `byte`: ROS 2's `byte` is an octet; read as unsigned, [`Primitive::Uint8`]).
    Int8,
    /// `uint8`, `byte`, `char`.
    Uint8,
    /// `int16`.
    Int16,
    /// `uint16`.
    Uint16,
    /// `int32`.
    Int32,
    /// `uint32`.
    Uint32,
    /// `int64`.
    Int64,
    /// `uint64`.
    Uint64,
    /// `float32`.
    Float32,
    /// `float64`.
    Float64,
    /// `string` (CDR: a `uint32` length counting the terminating NUL, then the bytes).
    String,
}

impl Primitive {
    fn of(name: &str) -> Option<Primitive> {
        Some(match name {
            "bool" => Primitive::Bool,
            "int8" => Primitive::Int8,
            "uint8" | "byte" | "char" => Primitive::Uint8,
            "int16" => Primitive::Int16,
            "uint16" => Primitive::Uint16,
            "int32" => Primitive::Int32,
            "uint32" => Primitive::Uint32,
            "int64" => Primitive::Int64,
            "uint64" => Primitive::Uint64,
            "float32" => Primitive::Float32,
            "float64" => Primitive::Float64,
            "string" => Primitive::String,
            _ => return None,
        })
    }

    /// Its size and CDR alignment in bytes (a string: its length field's).
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool | Primitive::Int8 | Primitive::Uint8 => 1,
            Primitive::Int16 | Primitive::Uint16 => 2,
            Primitive::Int32 | Primitive::Uint32 | Primitive::Float32 | Primitive::String => 4,
            Primitive::Int64 | Primitive::Uint64 | Primitive::Float64 => 8,
        }
    }
}

/// The element type of a field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A primitive.
    Primitive(Primitive),
    /// A message type, by its full name `pkg/msg/Type`.
    Message(String),
}

/// How many elements a field holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Count {
    /// One.
    One,
    /// A fixed array `T[N]` (no length on the wire).
    Fixed(usize),
    /// A sequence `T[]` or a bounded one `T[<=N]` (a `uint32` length on the wire).
    Sequence,
}

/// One field of a message type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its element type.
    pub kind: Kind,
    /// How many.
    pub count: Count,
}

/// The message types of one schema, by full name (`pkg/msg/Type`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Definitions {
    /// Each type's fields, in wire order.
    pub types: HashMap<String, Vec<Field>>,
    /// The schema's own type (the first definition).
    pub root: String,
    /// Each type's smallest size on the wire (bytes, at least 1), computed once: it caps a
    /// sequence's count by the bytes left.
    min_sizes: HashMap<String, usize>,
}

/// `pkg/Type` and `pkg/msg/Type` both as `pkg/msg/Type`; a bare `Type` in package `pkg`;
/// `Header` as `std_msgs/msg/Header`.
fn full_name(name: &str, package: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts[..] {
        [p, t] => format!("{p}/msg/{t}"),
        [p, "msg", t] => format!("{p}/msg/{t}"),
        ["Header"] => "std_msgs/msg/Header".into(),
        [t] => format!("{package}/msg/{t}"),
        _ => name.into(),
    }
}

fn package_of(full: &str) -> &str {
    full.split('/').next().unwrap_or("")
}

impl Definitions {
    /// Parses a `ros2msg` schema named `name` (`nav_msgs/msg/Odometry`). Errors name the
    /// schema and the line.
    pub fn parse(name: &str, text: &str) -> Result<Definitions, BagError> {
        let err = |line: usize, why: String| BagError::Schema {
            schema: name.into(),
            why: format!("line {}: {why}", line + 1),
        };
        let root = full_name(name, "");
        let mut types: HashMap<String, Vec<Field>> = HashMap::new();
        let mut current = root.clone();
        let mut fields: Vec<Field> = Vec::new();
        let mut separator = false;
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            if !line.is_empty() && line.chars().all(|c| c == '=') {
                separator = true;
                continue;
            }
            if let Some(t) = line.strip_prefix("MSG:") {
                if !separator {
                    return Err(err(n, "a MSG: line must follow a line of '='".into()));
                }
                separator = false;
                if types.len() >= MAX_TYPES {
                    return Err(err(n, format!("more than {MAX_TYPES} types")));
                }
                types.insert(current, std::mem::take(&mut fields));
                current = full_name(t.trim(), "");
                if types.contains_key(&current) {
                    return Err(err(n, format!("{current} is defined twice")));
                }
                continue;
            }
            let mut words = line.split_whitespace();
            let (Some(ty), Some(field)) = (words.next(), words.next()) else {
                return Err(err(n, format!("\"{line}\" is not \"TYPE NAME\"")));
            };
            if field.contains('=') || words.clone().next().is_some_and(|w| w.starts_with('=')) {
                continue; // a constant
            }
            if fields.len() >= MAX_FIELDS {
                return Err(err(
                    n,
                    format!("more than {MAX_FIELDS} fields in {current}"),
                ));
            }
            let (base, count) = match ty.split_once('[') {
                None => (ty, Count::One),
                Some((base, rest)) => {
                    let inner = rest.strip_suffix(']').ok_or_else(|| {
                        err(n, format!("array type \"{ty}\" lacks its closing ']'"))
                    })?;
                    let count = if inner.is_empty() || inner.starts_with("<=") {
                        Count::Sequence
                    } else {
                        Count::Fixed(inner.parse().map_err(|_| {
                            err(n, format!("array length \"{inner}\" is not a number"))
                        })?)
                    };
                    (base, count)
                }
            };
            // Bounded strings `string<=N` are strings.
            let base = base.split("<=").next().unwrap_or(base);
            let kind = match Primitive::of(base) {
                Some(p) => Kind::Primitive(p),
                None if base == "wstring" => {
                    return Err(err(n, "wstring fields are not supported".into()))
                }
                None => Kind::Message(full_name(base, package_of(&current))),
            };
            fields.push(Field {
                name: field.into(),
                kind,
                count,
            });
        }
        types.insert(current, fields);
        // builtin_interfaces/Time and Duration are often left out of the schema text.
        for t in [
            "builtin_interfaces/msg/Time",
            "builtin_interfaces/msg/Duration",
        ] {
            types.entry(t.into()).or_insert_with(|| {
                vec![
                    Field {
                        name: "sec".into(),
                        kind: Kind::Primitive(Primitive::Int32),
                        count: Count::One,
                    },
                    Field {
                        name: "nanosec".into(),
                        kind: Kind::Primitive(Primitive::Uint32),
                        count: Count::One,
                    },
                ]
            });
        }
        let mut defs = Definitions {
            types,
            root,
            min_sizes: HashMap::new(),
        };
        defs.check(name)?;
        // Memoised (the types form a DAG, checked above): linear in the fields.
        let names: Vec<String> = defs.types.keys().cloned().collect();
        for t in names {
            defs.size_of(&t);
        }
        Ok(defs)
    }

    /// The smallest wire size of a message of type `t` (at least 1: an empty message is one
    /// placeholder byte), saturating.
    pub fn min_size(&self, t: &str) -> usize {
        self.min_sizes.get(t).copied().unwrap_or(1)
    }

    fn size_of(&mut self, t: &str) -> usize {
        if let Some(&n) = self.min_sizes.get(t) {
            return n;
        }
        let fields = self.types.get(t).cloned().unwrap_or_default();
        let mut n: usize = 0;
        for f in &fields {
            let one = match &f.kind {
                Kind::Primitive(p) => p.size(),
                Kind::Message(m) => self.size_of(m),
            };
            n = n.saturating_add(match f.count {
                Count::One => one,
                Count::Fixed(k) => k.saturating_mul(one),
                Count::Sequence => 4,
            });
        }
        let n = n.max(1);
        self.min_sizes.insert(t.to_string(), n);
        n
    }

    /// Every referenced type is defined, and no type contains itself.
    fn check(&self, name: &str) -> Result<(), BagError> {
        for (t, fields) in &self.types {
            for f in fields {
                if let Kind::Message(m) = &f.kind {
                    if !self.types.contains_key(m) {
                        return Err(BagError::Schema {
                            schema: name.into(),
                            why: format!(
                                "{t}.{} has type {m}, which the schema does not define",
                                f.name
                            ),
                        });
                    }
                }
            }
        }
        // A type that contains itself would never end: a depth-first walk with the types
        // finished marked (linear in the fields, whatever the nesting).
        fn walk<'a>(
            d: &'a Definitions,
            t: &'a str,
            path: &mut Vec<&'a str>,
            done: &mut std::collections::HashSet<&'a str>,
        ) -> Result<(), String> {
            if done.contains(t) {
                return Ok(());
            }
            if path.contains(&t) {
                return Err(format!("type {t} contains itself"));
            }
            path.push(t);
            for f in &d.types[t] {
                if let Kind::Message(m) = &f.kind {
                    walk(d, m, path, done)?;
                }
            }
            path.pop();
            done.insert(t);
            Ok(())
        }
        // From every type, not only the root: a cycle among types the root does not use
        // would still send the size computation round it.
        let mut done = std::collections::HashSet::new();
        let mut names: Vec<&String> = self.types.keys().collect();
        names.sort();
        for t in names {
            walk(self, t, &mut Vec::new(), &mut done).map_err(|why| BagError::Schema {
                schema: name.into(),
                why,
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const ODOMETRY: &str = include_str!("../tests/schemas/Odometry.msg");

    #[test]
    fn an_odometry_schema_parses_with_its_dependencies() {
        let d = Definitions::parse("nav_msgs/msg/Odometry", ODOMETRY).unwrap();
        assert_eq!(d.root, "nav_msgs/msg/Odometry");
        let names: Vec<&str> = d.types[&d.root].iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "child_frame_id", "pose", "twist"]);
        let cov = &d.types["geometry_msgs/msg/PoseWithCovariance"][1];
        assert_eq!(
            (cov.name.as_str(), &cov.kind, cov.count),
            (
                "covariance",
                &Kind::Primitive(Primitive::Float64),
                Count::Fixed(36)
            )
        );
        assert_eq!(
            d.types["std_msgs/msg/Header"][0].kind,
            Kind::Message("builtin_interfaces/msg/Time".into())
        );
    }

    /// A schema whose types nest wide and deep (200 fields of the next type, 10 levels: 200^10
    /// leaves) is parsed and sized in time linear in its fields, and a message of it decodes
    /// only as far as its bytes go.
    #[test]
    fn wide_deep_schemas_cost_what_their_text_costs() {
        let mut text = String::from("p/T0[] seq\n");
        for level in 0..10 {
            text += &format!("===\nMSG: p/T{level}\n");
            for i in 0..200 {
                text += &format!("p/T{} f{i}\n", level + 1);
            }
        }
        text += "===\nMSG: p/T10\nfloat64 x\n";
        let d = Definitions::parse("p/msg/Root", &text).unwrap();
        assert_eq!(d.min_size("p/msg/T9"), 200 * 8);
        assert_eq!(d.min_size("p/msg/T0"), usize::MAX, "saturates");
        // One element claimed, 8 bytes given: refused at once by the size bound.
        let msg = [0u8, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        let e = crate::cdr::decode(&d, &msg).unwrap_err().to_string();
        assert!(
            e.contains("1 elements") && e.contains("bytes are left"),
            "{e}"
        );
    }

    proptest::proptest! {
        /// Schemas made of random lines of the grammar's pieces parse or are refused, and
        /// random messages of those that parse decode or are refused: never a panic or a hang.
        #[test]
        fn random_schemas_and_messages_never_panic(
            lines in proptest::collection::vec(0usize..14, 0..40),
            data in proptest::collection::vec(0u8..=255, 0..200),
        ) {
            const PIECES: [&str; 14] = [
                "float64 x", "string s", "p/B b", "B[] bs", "B[3] three", "int32[<=4] v",
                "===", "MSG: p/B", "MSG: p/A", "A a", "uint8 K=3", "bool f", "Header h",
                "float32[1000000000] big",
            ];
            let text: String = lines.iter().map(|&i| format!("{}\n", PIECES[i])).collect();
            if let Ok(d) = Definitions::parse("p/msg/A", &text) {
                let mut msg = vec![0u8, 1, 0, 0];
                msg.extend(&data);
                let _ = crate::cdr::decode(&d, &msg);
            }
        }
    }

    #[test]
    fn bad_schemas_name_the_line() {
        for (text, words) in [
            ("float64 x\nfoo\n", "line 2"),
            (
                "geometry_msgs/Point p\n",
                "which the schema does not define",
            ),
            ("float64[x] a\n", "is not a number"),
            ("float64[3 a\n", "closing"),
            ("wstring w\n", "wstring"),
            ("MSG: a/B\nfloat64 x\n", "must follow"),
            (
                "A a\n===\nMSG: p/A\nB b\n===\nMSG: p/B\nA a\n",
                "contains itself",
            ),
            // A cycle the root does not reach (found by the proptest below).
            ("float64 x\n===\nMSG: p/B\nB[] bs\n", "contains itself"),
        ] {
            let e = Definitions::parse("p/msg/T", text).unwrap_err().to_string();
            assert!(e.contains(words) && e.contains("p/msg/T"), "{e}");
        }
        // Constants, comments, defaults and bounded strings are fine.
        let d = Definitions::parse(
            "p/msg/T",
            "# a comment\nuint8 MODE_A=1\nint32 x 5 # default\nstring<=8 s\nfloat64[<=3] v\n",
        )
        .unwrap();
        assert_eq!(d.types["p/msg/T"].len(), 3);
        assert_eq!(d.types["p/msg/T"][2].count, Count::Sequence);
    }
}
