//! Foxglove's pose messages, `foxglove.PoseInFrame` (a timestamp, a frame and one pose) and
//! `foxglove.PosesInFrame` (the same with many poses, of which one is picked), in protobuf
//! (MCAP schema encoding `protobuf`) and in JSON (`jsonschema`/`json`).
//!
//! The protobuf message is read by the field numbers of Foxglove's published schema
//! (`PoseInFrame { Timestamp timestamp = 1; string frame_id = 2; Pose pose = 3; }`,
//! `PosesInFrame { Timestamp timestamp = 1; string frame_id = 2; repeated Pose poses = 3; }`,
//! `Pose { Vector3 position = 1; Quaternion orientation = 2; }`, `Vector3 { double x, y, z =
//! 1..3 }`, `Quaternion { double x, y, z, w = 1..4 }`, `Timestamp { int64 seconds = 1; int32
//! nanos = 2; }`) with a small wire reader: varints of at most 10 bytes, lengths checked
//! against the bytes left, unknown fields skipped; an absent orientation is the identity (its
//! proto3 default). The JSON message is the same structure (`timestamp.sec`/`nsec`, or
//! `seconds`/`nanos`).

use crate::pose::{yaw, Pose};
use crate::BagError;

/// The schema name of Foxglove's pose message.
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";

/// The schema name of Foxglove's message of many poses.
pub const POSES_IN_FRAME: &str = "foxglove.PosesInFrame";

fn err(why: impl Into<String>) -> BagError {
    BagError::Pose {
        schema: POSE_IN_FRAME.into(),
        why: why.into(),
    }
}

fn errs(why: impl Into<String>) -> BagError {
    BagError::Pose {
        schema: POSES_IN_FRAME.into(),
        why: why.into(),
    }
}

/// Pose `pick` of `count` poses (`None`: the only one), or why not.
fn picked(count: usize, pick: Option<usize>) -> Result<usize, BagError> {
    match (count, pick) {
        (0, _) => Err(errs("no poses (field 3 is empty)")),
        (1, None) => Ok(0),
        (n, None) => Err(errs(format!(
            "the message holds {n} poses: pick one with --pose-index 0..{}",
            n - 1
        ))),
        (n, Some(i)) if i >= n => Err(errs(format!(
            "--pose-index {i}, but the message holds {n} pose{}",
            if n == 1 { "" } else { "s" }
        ))),
        (_, Some(i)) => Ok(i),
    }
}

/// One protobuf field: its number and value.
enum Wire<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    /// A 32-bit field (no field read here has one: skipped).
    Fixed32,
}

/// The most fields one protobuf message may have (a `PosesInFrame` of a million poses is far
/// beyond any recorder; without a cap a 64 MiB record of 2-byte fields would cost a GiB here).
pub const MAX_FIELDS: usize = 1 << 20;

/// The fields of one protobuf message, in order; `what` names it in errors.
fn fields<'a>(mut b: &'a [u8], what: &str) -> Result<Vec<(u64, Wire<'a>)>, BagError> {
    fn varint(b: &mut &[u8], what: &str) -> Result<u64, BagError> {
        let mut v: u64 = 0;
        for i in 0..10 {
            let Some((&byte, rest)) = b.split_first() else {
                return Err(err(format!("{what}: the message ends inside a varint")));
            };
            *b = rest;
            v |= u64::from(byte & 0x7f) << (7 * i);
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(err(format!("{what}: a varint longer than 10 bytes")))
    }
    let mut out = Vec::new();
    while !b.is_empty() {
        if out.len() == MAX_FIELDS {
            return Err(err(format!(
                "{what}: more than {MAX_FIELDS} fields, the most one message may have"
            )));
        }
        let key = varint(&mut b, what)?;
        let (number, kind) = (key >> 3, key & 7);
        let take = |b: &mut &'a [u8], n: usize| -> Result<&'a [u8], BagError> {
            if b.len() < n {
                return Err(err(format!(
                    "{what}: field {number} needs {n} bytes, {} are left",
                    b.len()
                )));
            }
            let (head, rest) = b.split_at(n);
            *b = rest;
            Ok(head)
        };
        let value = match kind {
            0 => Wire::Varint(varint(&mut b, what)?),
            1 => Wire::Fixed64(u64::from_le_bytes(take(&mut b, 8)?.try_into().expect("8"))),
            2 => {
                let n = varint(&mut b, what)?;
                let n = usize::try_from(n).unwrap_or(usize::MAX);
                Wire::Bytes(take(&mut b, n)?)
            }
            5 => {
                take(&mut b, 4)?;
                Wire::Fixed32
            }
            k => {
                return Err(err(format!(
                    "{what}: field {number} has wire type {k}, which protobuf 3 does not write"
                )))
            }
        };
        out.push((number, value));
    }
    Ok(out)
}

/// The doubles of fields `1..=n` of a message (absent: 0, the proto3 default).
fn doubles(b: &[u8], n: u64, what: &str) -> Result<Vec<f64>, BagError> {
    let mut v = vec![0.0; n as usize];
    for (number, value) in fields(b, what)? {
        if (1..=n).contains(&number) {
            let Wire::Fixed64(bits) = value else {
                return Err(err(format!("{what}: field {number} is not a double")));
            };
            v[number as usize - 1] = f64::from_bits(bits);
        }
    }
    Ok(v)
}

/// The last occurrence of the length-delimited field `number` (protobuf's merge rule for a
/// singular message field).
fn message<'a>(
    fs: &[(u64, Wire<'a>)],
    number: u64,
    what: &str,
) -> Result<Option<&'a [u8]>, BagError> {
    let mut found = None;
    for (n, v) in fs {
        if *n == number {
            match v {
                Wire::Bytes(b) => found = Some(*b),
                _ => return Err(err(format!("{what}: field {number} is not a message"))),
            }
        }
    }
    Ok(found)
}

fn finite(v: f64, what: &str) -> Result<f64, BagError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(err(format!("{what} = {v} is not finite")))
    }
}

fn pose_of(
    position: [f64; 2],
    q: Option<[f64; 4]>,
    stamp: f64,
    frame: String,
) -> Result<Pose, BagError> {
    let yaw = match q {
        None => 0.0,
        Some(q) => yaw(q).ok_or_else(|| {
            err(format!(
                "pose.orientation = {q:?} is not a rotation (zero quaternion)"
            ))
        })?,
    };
    Ok(Pose {
        stamp: Some(stamp),
        frame: Some(frame),
        x: finite(position[0], "pose.position.x")?,
        y: finite(position[1], "pose.position.y")?,
        yaw,
    })
}

/// The timestamp (s) and frame of a protobuf `PoseInFrame` or `PosesInFrame` (fields 1, 2).
fn stamp_and_frame(top: &[(u64, Wire<'_>)], what: &str) -> Result<(f64, String), BagError> {
    let stamp = match message(top, 1, what)? {
        None => 0.0,
        Some(b) => {
            let (mut s, mut ns) = (0i64, 0i64);
            for (n, v) in fields(b, "timestamp")? {
                match (n, v) {
                    (1, Wire::Varint(x)) => s = x as i64,
                    (2, Wire::Varint(x)) => ns = x as i64 as i32 as i64,
                    (1 | 2, _) => {
                        return Err(err(format!("timestamp: field {n} is not an integer")))
                    }
                    _ => {}
                }
            }
            s as f64 + ns as f64 * 1e-9
        }
    };
    let frame = match message(top, 2, what)? {
        Some(b) => String::from_utf8_lossy(b).into_owned(),
        None => String::new(),
    };
    Ok((stamp, frame))
}

/// The position and orientation of a protobuf `foxglove.Pose` (`what`: its field path).
fn pose_body(pose: &[u8], what: &str) -> Result<([f64; 2], Option<[f64; 4]>), BagError> {
    let pf = fields(pose, what)?;
    let position = match message(&pf, 1, what)? {
        Some(b) => doubles(b, 3, &format!("{what}.position"))?,
        None => vec![0.0; 3],
    };
    let q = message(&pf, 2, what)?
        .map(|b| doubles(b, 4, &format!("{what}.orientation")))
        .transpose()?
        .map(|q| [q[0], q[1], q[2], q[3]]);
    Ok(([position[0], position[1]], q))
}

/// The pose of a protobuf `foxglove.PoseInFrame`.
pub fn pose_protobuf(data: &[u8]) -> Result<Pose, BagError> {
    let top = fields(data, "PoseInFrame")?;
    let (stamp, frame) = stamp_and_frame(&top, "PoseInFrame")?;
    let Some(pose) = message(&top, 3, "PoseInFrame")? else {
        return Err(err("no pose (field 3)"));
    };
    let (position, q) = pose_body(pose, "pose")?;
    pose_of(position, q, stamp, frame)
}

/// Pose `pick` (`None`: the only one) of a protobuf `foxglove.PosesInFrame`, with the
/// message's stamp and frame. Only the picked pose is decoded beyond its length.
pub fn poses_protobuf(data: &[u8], pick: Option<usize>) -> Result<Pose, BagError> {
    let top = fields(data, "PosesInFrame").map_err(as_poses)?;
    let (stamp, frame) = stamp_and_frame(&top, "PosesInFrame").map_err(as_poses)?;
    let mut poses = Vec::new();
    for (n, v) in &top {
        if *n == 3 {
            match v {
                Wire::Bytes(b) => poses.push(*b),
                _ => return Err(errs("PosesInFrame: field 3 is not a message")),
            }
        }
    }
    let i = picked(poses.len(), pick)?;
    let what = format!("poses[{i}]");
    let (position, q) = pose_body(poses[i], &what).map_err(as_poses)?;
    pose_of(position, q, stamp, frame)
        .map_err(|e| as_poses(rename(e, "pose.", &format!("{what}."))))
}

/// An error of the `PoseInFrame` reader, said of a `PosesInFrame`.
fn as_poses(e: BagError) -> BagError {
    match e {
        BagError::Pose { why, .. } => errs(why),
        e => e,
    }
}

/// `e` with the field path `from` said as `to` (`pose.` → `poses[2].`).
fn rename(e: BagError, from: &str, to: &str) -> BagError {
    match e {
        BagError::Pose { schema, why } => BagError::Pose {
            schema,
            why: why.replacen(from, to, 1),
        },
        e => e,
    }
}

/// The pose of a JSON `foxglove.PoseInFrame` (`serde_json`'s recursion limit bounds the
/// nesting; the message's size is bounded by the record limit); a message with a `poses`
/// array (`foxglove.PosesInFrame`) gives its pose `pick` (`None`: the only one).
pub fn pose_json(data: &[u8], pick: Option<usize>) -> Result<Pose, BagError> {
    let mut v: serde_json::Value =
        serde_json::from_slice(data).map_err(|e| err(format!("not JSON: {e}")))?;
    if let Some(poses) = v.get_mut("poses") {
        let Some(list) = poses.as_array_mut() else {
            return Err(errs("poses is not an array"));
        };
        let i = picked(list.len(), pick)?;
        let one = list.swap_remove(i);
        v["pose"] = one;
        return json_pose(&v).map_err(|e| as_poses(rename(e, "pose.", &format!("poses[{i}]."))));
    }
    if let Some(i) = pick {
        return Err(err(format!(
            "--pose-index {i}, but the message has one pose (no poses array)"
        )));
    }
    json_pose(&v)
}

fn json_pose(v: &serde_json::Value) -> Result<Pose, BagError> {
    let num = |path: &str| -> Option<f64> {
        path.split('.')
            .try_fold(v, |v, k| v.get(k))
            .and_then(serde_json::Value::as_f64)
    };
    let need = |path: &str| num(path).ok_or_else(|| err(format!("no number at {path}")));
    let stamp = match (num("timestamp.sec"), num("timestamp.seconds")) {
        (Some(s), _) => s + num("timestamp.nsec").unwrap_or(0.0) * 1e-9,
        (None, Some(s)) => s + num("timestamp.nanos").unwrap_or(0.0) * 1e-9,
        (None, None) => return Err(err("no timestamp.sec (or timestamp.seconds)")),
    };
    let q = match v.get("pose").and_then(|p| p.get("orientation")) {
        None => None,
        Some(_) => Some([
            need("pose.orientation.x")?,
            need("pose.orientation.y")?,
            need("pose.orientation.z")?,
            need("pose.orientation.w")?,
        ]),
    };
    let frame = v
        .get("frame_id")
        .and_then(|f| f.as_str())
        .unwrap_or("")
        .to_string();
    pose_of(
        [need("pose.position.x")?, need("pose.position.y")?],
        q,
        finite(stamp, "timestamp")?,
        frame,
    )
}

/// The pose of a JSON message without a schema (any recorder's own): the position at
/// `pose.position`, `position` or the top level (`x`, `y`); the heading from the quaternion
/// beside it (`orientation`) or a number `yaw` or `theta` (rad), else 0; the time from
/// `timestamp` (`sec`/`nsec` or `seconds`/`nanos`), `header.stamp` (`sec`/`nanosec`) or a
/// number `stamp`, `timestamp`, `time` or `t` (s), else `None` (the caller uses the log time);
/// a message with a `poses` array is read as a `foxglove.PosesInFrame`.
pub fn pose_json_any(data: &[u8], pick: Option<usize>) -> Result<Pose, BagError> {
    let v: serde_json::Value =
        serde_json::from_slice(data).map_err(|e| any_err(format!("not JSON: {e}")))?;
    if v.get("poses").is_some() {
        return pose_json(data, pick);
    }
    if let Some(i) = pick {
        return Err(any_err(format!(
            "--pose-index {i}, but the message has one pose (no poses array)"
        )));
    }
    let get = |path: &str| path.split('.').try_fold(&v, |v, k| v.get(k));
    let num = |path: &str| get(path).and_then(serde_json::Value::as_f64);
    let (base, at) = [("pose.", "pose.position"), ("", "position"), ("", "")]
        .into_iter()
        .find(|(_, at)| {
            let p = if at.is_empty() { Some(&v) } else { get(at) };
            p.is_some_and(|p| p.get("x").is_some() && p.get("y").is_some())
        })
        .ok_or_else(|| {
            any_err("no position: expected pose.position.{x, y}, position.{x, y} or x, y")
        })?;
    let field = |name: &str| {
        if at.is_empty() {
            name.to_string()
        } else {
            format!("{at}.{name}")
        }
    };
    let coordinate = |name: &str| {
        num(&field(name)).ok_or_else(|| any_err(format!("{} is not a number", field(name))))
    };
    let (x, y) = (coordinate("x")?, coordinate("y")?);
    let orientation = format!("{base}orientation");
    let yaw_of = if get(&orientation).is_some() {
        let c = |k: &str| {
            num(&format!("{orientation}.{k}"))
                .ok_or_else(|| any_err(format!("{orientation}.{k} is not a number")))
        };
        let q = [c("x")?, c("y")?, c("z")?, c("w")?];
        yaw(q).ok_or_else(|| {
            any_err(format!(
                "{orientation} = {q:?} is not a rotation (zero quaternion)"
            ))
        })?
    } else {
        num("yaw").or_else(|| num("theta")).unwrap_or(0.0)
    };
    let stamp = if get("timestamp").is_some_and(serde_json::Value::is_object) {
        match (num("timestamp.sec"), num("timestamp.seconds")) {
            (Some(s), _) => Some(s + num("timestamp.nsec").unwrap_or(0.0) * 1e-9),
            (None, Some(s)) => Some(s + num("timestamp.nanos").unwrap_or(0.0) * 1e-9),
            (None, None) => return Err(any_err("timestamp has no sec (or seconds)")),
        }
    } else if let Some(s) = num("header.stamp.sec") {
        Some(s + num("header.stamp.nanosec").unwrap_or(0.0) * 1e-9)
    } else {
        ["stamp", "timestamp", "time", "t"]
            .into_iter()
            .find_map(num)
    };
    let frame = get("frame_id")
        .or_else(|| get("header.frame_id"))
        .and_then(serde_json::Value::as_str)
        .map(str::to_string);
    let check = |v: f64, what: &str| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(any_err(format!("{what} = {v} is not finite")))
        }
    };
    Ok(Pose {
        stamp: stamp.map(|s| check(s, "the time")).transpose()?,
        frame,
        x: check(x, &field("x"))?,
        y: check(y, &field("y"))?,
        yaw: check(yaw_of, "the heading")?,
    })
}

fn any_err(why: impl Into<String>) -> BagError {
    BagError::Pose {
        schema: "a JSON message without a schema".into(),
        why: why.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(n: u64, kind: u64) -> u8 {
        (n << 3 | kind) as u8
    }

    fn len_field(n: u64, body: &[u8]) -> Vec<u8> {
        let mut v = vec![key(n, 2), body.len() as u8];
        v.extend(body);
        v
    }

    fn doubles_msg(xs: &[f64]) -> Vec<u8> {
        let mut v = Vec::new();
        for (i, x) in xs.iter().enumerate() {
            v.push(key(i as u64 + 1, 1));
            v.extend(x.to_le_bytes());
        }
        v
    }

    /// A PoseInFrame as protobuf writes it (by hand).
    fn pose_in_frame(sec: u8, nanos: u8, p: [f64; 3], q: Option<[f64; 4]>) -> Vec<u8> {
        let stamp = vec![key(1, 0), sec, key(2, 0), nanos];
        let mut pose = len_field(1, &doubles_msg(&p));
        if let Some(q) = q {
            pose.extend(len_field(2, &doubles_msg(&q)));
        }
        let mut m = len_field(1, &stamp);
        m.extend(len_field(2, b"map"));
        m.extend(len_field(3, &pose));
        m
    }

    #[test]
    fn protobuf_and_json_poses_decode() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let p = pose_protobuf(&pose_in_frame(
            7,
            50,
            [1.5, -2.0, 0.0],
            Some([0.0, 0.0, h, h]),
        ))
        .unwrap();
        assert_eq!((p.x, p.y, p.frame.as_deref()), (1.5, -2.0, Some("map")));
        assert!((p.stamp.unwrap() - 7.00000005).abs() < 1e-12);
        assert!((p.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // No orientation: the identity.
        assert_eq!(
            pose_protobuf(&pose_in_frame(1, 0, [0.5, 0.5, 0.0], None))
                .unwrap()
                .yaw,
            0.0
        );
        let j = br#"{"timestamp":{"sec":3,"nsec":500000000},"frame_id":"odom","pose":{"position":{"x":1,"y":2,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}"#;
        let p = pose_json(j, None).unwrap();
        assert_eq!((p.x, p.y, p.stamp, p.yaw), (1.0, 2.0, Some(3.5), 0.0));
    }

    /// A PosesInFrame holding `poses` (positions, no orientation).
    fn poses_in_frame(poses: &[[f64; 3]]) -> Vec<u8> {
        let mut m = len_field(1, &[key(1, 0), 9]);
        m.extend(len_field(2, b"odom"));
        for p in poses {
            m.extend(len_field(3, &len_field(1, &doubles_msg(p))));
        }
        m
    }

    #[test]
    fn one_pose_of_many_is_picked() {
        let two = poses_in_frame(&[[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]]);
        let p = poses_protobuf(&two, Some(1)).unwrap();
        assert_eq!(
            (p.x, p.y, p.stamp, p.frame.as_deref()),
            (3.0, 4.0, Some(9.0), Some("odom"))
        );
        assert_eq!(poses_protobuf(&two, Some(0)).unwrap().x, 1.0);
        let e = poses_protobuf(&two, None).unwrap_err().to_string();
        assert!(
            e.contains("foxglove.PosesInFrame")
                && e.contains("2 poses")
                && e.contains("--pose-index 0..1"),
            "{e}"
        );
        let e = poses_protobuf(&two, Some(2)).unwrap_err().to_string();
        assert!(
            e.contains("--pose-index 2") && e.contains("holds 2 poses"),
            "{e}"
        );
        assert_eq!(
            poses_protobuf(&poses_in_frame(&[[5.0, 6.0, 0.0]]), None)
                .unwrap()
                .y,
            6.0
        );
        assert!(poses_protobuf(&poses_in_frame(&[]), None)
            .unwrap_err()
            .to_string()
            .contains("no poses"));
        let nan = poses_in_frame(&[[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0]]);
        let e = poses_protobuf(&nan, Some(1)).unwrap_err().to_string();
        assert!(e.contains("poses[1].position.x = NaN"), "{e}");

        let j = br#"{"timestamp":{"sec":2,"nsec":0},"frame_id":"odom","poses":[{"position":{"x":1,"y":2,"z":0}},{"position":{"x":3,"y":4,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}]}"#;
        let p = pose_json(j, Some(1)).unwrap();
        assert_eq!((p.x, p.y, p.stamp), (3.0, 4.0, Some(2.0)));
        assert!(pose_json(j, None)
            .unwrap_err()
            .to_string()
            .contains("2 poses"));
        let e = pose_json(
            br#"{"timestamp":{"sec":2},"poses":[{"position":{"x":1}}]}"#,
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("poses[0].position.y"), "{e}");
        // A single pose cannot be indexed.
        let one = br#"{"timestamp":{"sec":3},"pose":{"position":{"x":1,"y":2}}}"#;
        assert!(pose_json(one, Some(0))
            .unwrap_err()
            .to_string()
            .contains("one pose"));
    }

    #[test]
    fn json_without_a_schema_is_read_by_its_position_fields() {
        let flat = pose_json_any(br#"{"x": 1.5, "y": -2, "yaw": 0.25}"#, None).unwrap();
        assert_eq!(
            (flat.x, flat.y, flat.yaw, flat.stamp),
            (1.5, -2.0, 0.25, None)
        );
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let nested = format!(
            r#"{{"header": {{"stamp": {{"sec": 4, "nanosec": 500000000}}, "frame_id": "map"}}, "position": {{"x": 1, "y": 2, "z": 0}}, "orientation": {{"x": 0, "y": 0, "z": {h}, "w": {h}}}}}"#
        );
        let p = pose_json_any(nested.as_bytes(), None).unwrap();
        assert_eq!(
            (p.x, p.y, p.stamp, p.frame.as_deref()),
            (1.0, 2.0, Some(4.5), Some("map"))
        );
        assert!((p.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let timed = pose_json_any(
            br#"{"t": 7.25, "pose": {"position": {"x": 3, "y": 4}}}"#,
            None,
        )
        .unwrap();
        assert_eq!((timed.x, timed.stamp), (3.0, Some(7.25)));
        for (j, words) in [
            (&br#"{"a": 1}"#[..], "no position"),
            (br#"{"x": 1, "y": "two"}"#, "y is not a number"),
            (br#"{"position": {"x": 1, "y": 1e999}}"#, "not JSON"),
            (br#"{"x": 1, "y": 2, "t": null, "time": "noon"}"#, ""),
            (
                br#"{"position": {"x": 1, "y": 2}, "orientation": {"x": 0}}"#,
                "orientation.y is not a number",
            ),
            (
                br#"{"x": 1, "y": 2, "timestamp": {"nanos": 3}}"#,
                "timestamp has no sec",
            ),
        ] {
            match pose_json_any(j, None) {
                Ok(p) => assert!(words.is_empty(), "{p:?}"),
                Err(e) => {
                    let e = e.to_string();
                    assert!(!words.is_empty() && e.contains(words), "{e}");
                    assert!(
                        e.contains("without a schema") || e.contains("PosesInFrame"),
                        "{e}"
                    );
                }
            }
        }
        assert!(pose_json_any(br#"{"x": 1, "y": 2}"#, Some(0)).is_err());
    }

    #[test]
    fn a_message_of_too_many_fields_is_refused() {
        let many = [key(4, 0), 0].repeat(MAX_FIELDS + 1);
        let e = pose_protobuf(&many).unwrap_err().to_string();
        assert!(e.contains("more than"), "{e}");
    }

    #[test]
    fn damaged_protobuf_and_json_are_refused_with_the_field() {
        let good = pose_in_frame(7, 50, [1.5, -2.0, 0.0], Some([0.0, 0.0, 0.0, 1.0]));
        for n in 0..good.len() {
            // Cut anywhere: a clear error or (cut between fields) a pose, never a panic.
            let _ = pose_protobuf(&good[..n]);
        }
        let e = pose_protobuf(&good[..good.len() - 3])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("foxglove.PoseInFrame") && e.contains("bytes"),
            "{e}"
        );
        let e = pose_protobuf(&[0x0f]).unwrap_err().to_string();
        assert!(e.contains("wire type 7"), "{e}");
        let e = pose_protobuf(&[0x88; 12]).unwrap_err().to_string();
        assert!(e.contains("varint"), "{e}");
        let nan = pose_in_frame(1, 0, [f64::NAN, 0.0, 0.0], None);
        assert!(pose_protobuf(&nan)
            .unwrap_err()
            .to_string()
            .contains("pose.position.x = NaN"));
        for (j, words) in [
            (&b"{"[..], "not JSON"),
            (br#"{"pose":{"position":{"x":1,"y":2}}}"#, "timestamp"),
            (br#"{"timestamp":{"sec":1},"pose":{"position":{"x":1}}}"#, "pose.position.y"),
            (br#"{"timestamp":{"sec":1},"pose":{"position":{"x":1,"y":2},"orientation":{"x":0,"y":0,"z":0,"w":0}}}"#, "zero quaternion"),
        ] {
            let e = pose_json(j, None).unwrap_err().to_string();
            assert!(e.contains(words), "{e}");
        }
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(data in proptest::collection::vec(0u8..=255, 0..300)) {
            let _ = pose_protobuf(&data);
            let _ = pose_json(&data, None);
            let _ = pose_json(&data, Some(1));
            let _ = pose_json_any(&data, None);
            let _ = poses_protobuf(&data, None);
            let _ = poses_protobuf(&data, Some(2));
        }
    }
}
