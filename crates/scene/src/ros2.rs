//! The nominals as ROS 2 messages: `nav_msgs/msg/Path` in CDR (XCDR1, little endian), with the
//! `ros2msg` definition a ROS 2 bag's schema record carries (as `ros2 bag record` writes it:
//! the type, then each type it uses after a line of `=` and `MSG: <type>`).

/// The `ros2msg` schema text of `nav_msgs/msg/Path` and every type it uses.
pub const PATH_DEFINITION: &str = "\
# An array of poses that represents a Path for a robot to follow.
std_msgs/Header header
geometry_msgs/PoseStamped[] poses
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/PoseStamped
std_msgs/Header header
geometry_msgs/Pose pose
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

/// A CDR message being written: alignment is counted from the end of the four-byte
/// encapsulation header (`00 01 00 00`: CDR, little endian).
struct Cdr {
    buf: Vec<u8>,
}

impl Cdr {
    fn new() -> Self {
        Self {
            buf: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn string(&mut self, s: &str) {
        // The length counts the terminating NUL.
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// `std_msgs/Header` at `ns` (`sec` as `int32`: times up to 2038, checked by the caller).
    fn header(&mut self, ns: u64, frame_id: &str) {
        self.u32((ns / 1_000_000_000) as u32);
        self.u32((ns % 1_000_000_000) as u32);
        self.string(frame_id);
    }
}

/// One pose of a path: where (x, y, z), the heading about z, when (ns).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPose {
    /// Position.
    pub position: [f64; 3],
    /// Rotation about z (radians).
    pub yaw: f64,
    /// Its stamp (ns).
    pub time_ns: u64,
}

/// The largest stamp a `builtin_interfaces/Time` (`int32 sec`) holds, in ns.
pub const MAX_STAMP_NS: u64 = (i32::MAX as u64 + 1) * 1_000_000_000 - 1;

/// `nav_msgs/msg/Path` stamped `ns` in `frame_id`, one `PoseStamped` per pose.
pub fn path(ns: u64, frame_id: &str, poses: &[PathPose]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(ns, frame_id);
    c.u32(poses.len() as u32);
    for p in poses {
        c.header(p.time_ns, frame_id);
        for v in p.position {
            c.f64(v);
        }
        let (s, w) = (0.5 * p.yaw).sin_cos();
        for v in [0.0, 0.0, s, w] {
            c.f64(v);
        }
    }
    c.buf
}

#[cfg(test)]
mod tests {
    //! The path is read back by playsafe's bag reader, driven by the definition above (the
    //! Python test, `crates/cli/tests/it/scene.rs`, reads it with ROS 2's own decoder).

    use super::*;
    use playsafe_bag::cdr::{decode, Value};
    use playsafe_bag::ros2msg::Definitions;

    #[test]
    fn a_path_decodes_by_its_definition() {
        let poses: Vec<PathPose> = (0..3)
            .map(|k| PathPose {
                position: [k as f64 * 0.5, -1.25, 0.0],
                yaw: 0.3 * k as f64,
                time_ns: k * 1_050_000_000,
            })
            .collect();
        let bytes = path(7, "playsafe", &poses);
        let defs = Definitions::parse("nav_msgs/msg/Path", PATH_DEFINITION).unwrap();
        let v = decode(&defs, &bytes).unwrap();
        assert_eq!(
            v.path("header.frame_id"),
            Some(&Value::Str("playsafe".into()))
        );
        assert_eq!(
            v.path("header.stamp.nanosec").and_then(Value::as_f64),
            Some(7.0)
        );
        let Some(Value::Array(got)) = v.field("poses") else {
            panic!("poses: {v:?}")
        };
        assert_eq!(got.len(), 3);
        for (p, g) in poses.iter().zip(got) {
            let num = |f: &str| g.path(f).and_then(Value::as_f64).unwrap();
            assert_eq!(num("pose.position.x"), p.position[0]);
            assert_eq!(num("pose.position.y"), p.position[1]);
            assert_eq!(
                num("header.stamp.sec") * 1e9 + num("header.stamp.nanosec"),
                p.time_ns as f64
            );
            let yaw = 2.0 * num("pose.orientation.z").atan2(num("pose.orientation.w"));
            assert!((yaw - p.yaw).abs() < 1e-15);
        }
        // Nothing left over: the decoder read every byte (a shorter message fails).
        assert!(decode(&defs, &bytes[..bytes.len() - 1]).is_err());
    }
}
