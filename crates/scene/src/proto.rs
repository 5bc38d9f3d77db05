//! The protobuf wire encoding of the part of Foxglove's scene schema a certificate needs
//! (`foxglove.SceneUpdate` and what it holds), by the field numbers of the published schema
//! `schemas/foxglove.SceneUpdate.fds` (the tests check each against it).
//!
//! Only what is drawn is written; every other field keeps its protobuf default (zero, empty).

/// The serialized `google.protobuf.FileDescriptorSet` of `foxglove.SceneUpdate` and every file
/// it imports, written by `schemas/make_descriptor.py` from Foxglove's own package: the schema
/// data of the scene channel (MCAP encoding `protobuf`).
pub const SCENE_UPDATE_DESCRIPTOR: &[u8] = include_bytes!("../schemas/foxglove.SceneUpdate.fds");

/// A protobuf message being written.
#[derive(Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    /// The encoded bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.buf.push((v as u8 & 0x7f) | 0x80);
            v >>= 7;
        }
        self.buf.push(v as u8);
    }

    fn key(&mut self, field: u32, wire: u8) {
        self.varint(u64::from(field) << 3 | u64::from(wire));
    }

    /// A `double` field (wire type 1).
    pub fn double(&mut self, field: u32, v: f64) -> &mut Self {
        self.key(field, 1);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// An `int64`, `int32`, `uint32`, `bool` or enum field (wire type 0; negative numbers as
    /// ten-byte two's complement, as protobuf writes `int32` and `int64`).
    pub fn int(&mut self, field: u32, v: i64) -> &mut Self {
        self.key(field, 0);
        self.varint(v as u64);
        self
    }

    /// A `string` field (wire type 2).
    pub fn string(&mut self, field: u32, s: &str) -> &mut Self {
        self.bytes(field, s.as_bytes())
    }

    fn bytes(&mut self, field: u32, b: &[u8]) -> &mut Self {
        self.key(field, 2);
        self.varint(b.len() as u64);
        self.buf.extend_from_slice(b);
        self
    }

    /// A message field (wire type 2), written by `f`.
    pub fn message(&mut self, field: u32, f: impl FnOnce(&mut Writer)) -> &mut Self {
        let mut inner = Writer::default();
        f(&mut inner);
        self.bytes(field, &inner.buf)
    }
}

/// An RGBA colour, each channel in `[0, 1]` (`foxglove.Color`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgba(pub f64, pub f64, pub f64, pub f64);

impl Rgba {
    /// The colour of 8-bit channels with opacity `a`.
    pub fn of((r, g, b): (u8, u8, u8), a: f64) -> Self {
        Self(
            f64::from(r) / 255.0,
            f64::from(g) / 255.0,
            f64::from(b) / 255.0,
            a,
        )
    }

    fn write(self, w: &mut Writer) {
        w.double(1, self.0)
            .double(2, self.1)
            .double(3, self.2)
            .double(4, self.3);
    }
}

/// A point of the scene (`foxglove.Point3`, also the fields of `foxglove.Vector3`).
pub type P3 = [f64; 3];

fn xyz(w: &mut Writer, p: P3) {
    w.double(1, p[0]).double(2, p[1]).double(3, p[2]);
}

/// `foxglove.Pose` at `p` turned by `yaw` about z (the identity orientation for 0).
fn pose(w: &mut Writer, p: P3, yaw: f64) {
    w.message(1, |v| xyz(v, p));
    let (s, c) = (0.5 * yaw).sin_cos();
    w.message(2, |q| {
        q.double(1, 0.0).double(2, 0.0).double(3, s).double(4, c);
    });
}

/// `foxglove.LinePrimitive.Type`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineType {
    /// Consecutive points joined.
    Strip = 0,
    /// A strip closed back to its first point.
    Loop = 1,
}

/// One primitive of a scene entity.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// `foxglove.LinePrimitive`: a polyline `thickness` pixels wide (scale-invariant).
    Line {
        /// Strip or loop.
        kind: LineType,
        /// The points.
        points: Vec<P3>,
        /// Width in pixels.
        thickness: f64,
        /// Its colour.
        color: Rgba,
    },
    /// `foxglove.TriangleListPrimitive`: each three points one filled triangle.
    Triangles {
        /// The corners, three per triangle.
        points: Vec<P3>,
        /// Their colour.
        color: Rgba,
    },
    /// `foxglove.CylinderPrimitive` standing on z: a disk of `diameter` and `height`.
    Disk {
        /// Its centre.
        center: P3,
        /// Its diameter.
        diameter: f64,
        /// Its height (along z).
        height: f64,
        /// Its colour.
        color: Rgba,
    },
    /// `foxglove.SpherePrimitive` of `diameter` at `center`.
    Sphere {
        /// Its centre.
        center: P3,
        /// Its diameter.
        diameter: f64,
        /// Its colour.
        color: Rgba,
    },
    /// `foxglove.TextPrimitive`, a billboard of `size` pixels.
    Text {
        /// Where.
        at: P3,
        /// What.
        text: String,
        /// Font size in pixels.
        size: f64,
        /// Its colour.
        color: Rgba,
    },
}

/// `foxglove.SceneEntity`: named primitives in one frame at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct Entity {
    /// Its id (an entity of the same id replaces it).
    pub id: String,
    /// Its time (ns since the epoch of the scene's clock).
    pub time_ns: u64,
    /// The coordinate frame its points are in.
    pub frame_id: String,
    /// `(key, value)` pairs shown beside it (`foxglove.KeyValuePair`).
    pub metadata: Vec<(String, String)>,
    /// What it draws.
    pub primitives: Vec<Primitive>,
}

fn timestamp(w: &mut Writer, field: u32, ns: u64) {
    w.message(field, |t| {
        t.int(1, (ns / 1_000_000_000) as i64)
            .int(2, (ns % 1_000_000_000) as i64);
    });
}

impl Entity {
    fn write(&self, w: &mut Writer) {
        timestamp(w, 1, self.time_ns);
        w.string(2, &self.frame_id).string(3, &self.id);
        // lifetime (4) left out: zero, shown until replaced; frame_locked (5) false.
        for (k, v) in &self.metadata {
            w.message(6, |kv| {
                kv.string(1, k).string(2, v);
            });
        }
        // Repeated fields may interleave on the wire (a decoder appends each to its list).
        for p in &self.primitives {
            match p {
                Primitive::Disk {
                    center,
                    diameter,
                    height,
                    color,
                } => {
                    w.message(10, |c| {
                        c.message(1, |q| pose(q, *center, 0.0));
                        c.message(2, |s| xyz(s, [*diameter, *diameter, *height]));
                        c.double(3, 1.0).double(4, 1.0);
                        c.message(5, |q| color.write(q));
                    });
                }
                Primitive::Sphere {
                    center,
                    diameter,
                    color,
                } => {
                    w.message(9, |s| {
                        s.message(1, |q| pose(q, *center, 0.0));
                        s.message(2, |v| xyz(v, [*diameter; 3]));
                        s.message(3, |q| color.write(q));
                    });
                }
                Primitive::Line {
                    kind,
                    points,
                    thickness,
                    color,
                } => {
                    w.message(11, |l| {
                        l.int(1, *kind as i64);
                        l.message(2, |q| pose(q, [0.0; 3], 0.0));
                        l.double(3, *thickness).int(4, 1);
                        for &p in points {
                            l.message(5, |q| xyz(q, p));
                        }
                        l.message(6, |q| color.write(q));
                    });
                }
                Primitive::Triangles { points, color } => {
                    w.message(12, |t| {
                        t.message(1, |q| pose(q, [0.0; 3], 0.0));
                        for &p in points {
                            t.message(2, |q| xyz(q, p));
                        }
                        t.message(3, |q| color.write(q));
                    });
                }
                Primitive::Text {
                    at,
                    text,
                    size,
                    color,
                } => {
                    w.message(13, |t| {
                        t.message(1, |q| pose(q, *at, 0.0));
                        t.int(2, 1).double(3, *size).int(4, 1);
                        t.message(5, |q| color.write(q));
                        t.string(6, text);
                    });
                }
            }
        }
    }
}

/// One `foxglove.SceneUpdate` message: entities added or replaced, none deleted.
pub fn scene_update(entities: &[Entity]) -> Vec<u8> {
    let mut w = Writer::default();
    for e in entities {
        w.message(2, |m| e.write(m));
    }
    w.into_bytes()
}

#[cfg(test)]
mod tests {
    //! The descriptor is read with a small wire reader (the schema's own format), and every
    //! field number and wire type the encoder writes is looked up in it.

    use super::*;
    use std::collections::BTreeMap;

    /// Top-level fields of one protobuf message: number → (wire type, varint or bytes).
    fn fields(mut b: &[u8]) -> Vec<(u32, u8, Result<u64, Vec<u8>>)> {
        fn varint(b: &mut &[u8]) -> u64 {
            let mut v = 0u64;
            for i in 0..10 {
                let byte = b[0];
                *b = &b[1..];
                v |= u64::from(byte & 0x7f) << (7 * i);
                if byte < 0x80 {
                    break;
                }
            }
            v
        }
        let mut out = Vec::new();
        while !b.is_empty() {
            let key = varint(&mut b);
            let (field, wire) = ((key >> 3) as u32, (key & 7) as u8);
            let value = match wire {
                0 => Ok(varint(&mut b)),
                1 => {
                    let (v, rest) = b.split_at(8);
                    b = rest;
                    Ok(u64::from_le_bytes(v.try_into().unwrap()))
                }
                2 => {
                    let n = varint(&mut b) as usize;
                    let (v, rest) = b.split_at(n);
                    b = rest;
                    Err(v.to_vec())
                }
                w => panic!("wire type {w}"),
            };
            out.push((field, wire, value));
        }
        out
    }

    fn text(v: &Result<u64, Vec<u8>>) -> String {
        String::from_utf8(v.clone().unwrap_err()).unwrap()
    }

    /// Message name (`.foxglove.Pose`) → field number → (field name, type, type name).
    fn schema() -> BTreeMap<String, BTreeMap<u32, (String, u64, String)>> {
        let mut out = BTreeMap::new();
        for (f, _, file) in fields(SCENE_UPDATE_DESCRIPTOR) {
            assert_eq!(f, 1, "FileDescriptorSet.file");
            let file = fields(&file.unwrap_err());
            let package = file.iter().find(|x| x.0 == 2).map(|x| text(&x.2)).unwrap();
            for (_, _, m) in file.iter().filter(|x| x.0 == 4) {
                let m = fields(m.as_ref().unwrap_err());
                let name = m.iter().find(|x| x.0 == 1).map(|x| text(&x.2)).unwrap();
                let mut table = BTreeMap::new();
                for (_, _, fd) in m.iter().filter(|x| x.0 == 2) {
                    let fd = fields(fd.as_ref().unwrap_err());
                    let get = |n: u32| fd.iter().find(|x| x.0 == n).map(|x| x.2.clone());
                    let number = get(3).unwrap().unwrap() as u32;
                    let fname = text(&get(1).unwrap());
                    let ty = get(5).unwrap().unwrap();
                    let tn = get(6).map(|v| text(&v)).unwrap_or_default();
                    table.insert(number, (fname, ty, tn));
                }
                out.insert(format!(".{package}.{name}"), table);
            }
        }
        out
    }

    /// Walks an encoded message of type `ty` and checks each field against the schema.
    fn conforms(
        schema: &BTreeMap<String, BTreeMap<u32, (String, u64, String)>>,
        ty: &str,
        b: &[u8],
        seen: &mut BTreeMap<String, usize>,
    ) {
        let table = schema
            .get(ty)
            .unwrap_or_else(|| panic!("{ty} not in the schema"));
        for (f, wire, v) in fields(b) {
            let (name, t, tn) = table
                .get(&f)
                .unwrap_or_else(|| panic!("{ty} has no field {f}"));
            *seen.entry(format!("{ty}.{name}")).or_default() += 1;
            // FieldDescriptorProto.Type: 1 double, 3 int64, 5 int32, 8 bool, 9 string,
            // 11 message, 14 enum.
            let expected = match t {
                1 => 1,
                3 | 5 | 8 | 14 => 0,
                9 | 11 => 2,
                t => panic!("{ty}.{name}: type {t} not written"),
            };
            assert_eq!(wire, expected, "{ty}.{name}");
            if *t == 11 {
                conforms(schema, tn, v.as_ref().unwrap_err(), seen);
            }
        }
    }

    fn every_primitive() -> Entity {
        let c = Rgba(0.1, 0.2, 0.3, 0.4);
        Entity {
            id: "e".into(),
            time_ns: 1_500_000_000,
            frame_id: "playsafe".into(),
            metadata: vec![("k".into(), "v".into())],
            primitives: vec![
                Primitive::Line {
                    kind: LineType::Loop,
                    points: vec![[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
                    thickness: 2.0,
                    color: c,
                },
                Primitive::Triangles {
                    points: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                    color: c,
                },
                Primitive::Disk {
                    center: [1.0, 2.0, 0.0],
                    diameter: 0.5,
                    height: 0.01,
                    color: c,
                },
                Primitive::Sphere {
                    center: [1.0, 2.0, 0.0],
                    diameter: 0.1,
                    color: c,
                },
                Primitive::Text {
                    at: [0.0; 3],
                    text: "valid".into(),
                    size: 14.0,
                    color: c,
                },
            ],
        }
    }

    #[test]
    fn every_field_written_is_in_the_published_schema() {
        let schema = schema();
        let bytes = scene_update(&[every_primitive(), every_primitive()]);
        let mut seen = BTreeMap::new();
        conforms(&schema, ".foxglove.SceneUpdate", &bytes, &mut seen);
        for f in [
            ".foxglove.SceneUpdate.entities",
            ".foxglove.SceneEntity.timestamp",
            ".foxglove.SceneEntity.frame_id",
            ".foxglove.SceneEntity.id",
            ".foxglove.SceneEntity.metadata",
            ".foxglove.SceneEntity.lines",
            ".foxglove.SceneEntity.triangles",
            ".foxglove.SceneEntity.cylinders",
            ".foxglove.SceneEntity.spheres",
            ".foxglove.SceneEntity.texts",
            ".foxglove.LinePrimitive.points",
            ".foxglove.TriangleListPrimitive.points",
            ".foxglove.CylinderPrimitive.size",
            ".foxglove.TextPrimitive.text",
            ".foxglove.Color.a",
            ".foxglove.Quaternion.w",
            ".google.protobuf.Timestamp.nanos",
        ] {
            assert!(seen.contains_key(f), "{f} not written: {seen:?}");
        }
        assert_eq!(seen[".foxglove.SceneUpdate.entities"], 2);
    }

    #[test]
    fn varints_and_doubles_are_protobufs() {
        let mut w = Writer::default();
        w.int(1, 150).int(2, -1).double(3, 1.5).string(4, "hi");
        let b = w.into_bytes();
        // The protobuf documentation's 150 = 0x96 0x01, and −1 as ten bytes.
        assert_eq!(&b[..3], &[0x08, 0x96, 0x01]);
        assert_eq!(b[3], 0x10);
        assert_eq!(
            &b[4..14],
            &[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01]
        );
        assert_eq!(b[14], 0x19);
        assert_eq!(&b[15..23], &1.5f64.to_le_bytes());
        assert_eq!(&b[23..], &[0x22, 2, b'h', b'i']);
        let f = fields(&b);
        assert_eq!(f[0].2, Ok(150));
        assert_eq!(f[1].2, Ok(u64::MAX));
    }
}
