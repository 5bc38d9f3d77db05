//! The planar pose a decoded message carries: where the robot was (`x`, `y` in the message's
//! frame), its heading `θ` (the yaw of the orientation quaternion) and when (the header stamp,
//! when the type has one).

use crate::cdr::Value;
use crate::BagError;

/// One pose sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// The header stamp (s), `None` for a type without one.
    pub stamp: Option<f64>,
    /// The parent frame (`header.frame_id`), if the type says.
    pub frame: Option<String>,
    /// Position `x`.
    pub x: f64,
    /// Position `y`.
    pub y: f64,
    /// Yaw (rad) of the orientation, in `(−π, π]`.
    pub yaw: f64,
}

/// The message types [`poses`] reads, with the paths of the stamp, the position and the
/// orientation.
pub const POSE_TYPES: &[(&str, &str, &str, &str)] = &[
    (
        "nav_msgs/msg/Odometry",
        "header",
        "pose.pose.position",
        "pose.pose.orientation",
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        "header",
        "pose.position",
        "pose.orientation",
    ),
    (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        "header",
        "pose.pose.position",
        "pose.pose.orientation",
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        "header",
        "transform.translation",
        "transform.rotation",
    ),
];

/// `pkg/Type` as `pkg/msg/Type`.
fn full(schema: &str) -> String {
    match schema.split('/').collect::<Vec<_>>()[..] {
        [p, t] => format!("{p}/msg/{t}"),
        _ => schema.into(),
    }
}

/// Whether [`poses`] reads messages of this type.
pub fn is_pose_type(schema: &str) -> bool {
    let s = full(schema);
    s == "tf2_msgs/msg/TFMessage" || POSE_TYPES.iter().any(|t| t.0 == s)
}

/// The yaw of a unit quaternion `(x, y, z, w)` (normalised first; the zero quaternion is an
/// error).
pub fn yaw(q: [f64; 4]) -> Option<f64> {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(n > 1e-9 && n.is_finite()) {
        return None;
    }
    let [x, y, z, w] = q.map(|v| v / n);
    Some((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)))
}

fn number(schema: &str, v: &Value, path: &str) -> Result<f64, BagError> {
    let x = v
        .path(path)
        .and_then(Value::as_f64)
        .ok_or_else(|| BagError::Pose {
            schema: schema.into(),
            why: format!("no number at {path}"),
        })?;
    if !x.is_finite() {
        return Err(BagError::Pose {
            schema: schema.into(),
            why: format!("{path} = {x} is not finite"),
        });
    }
    Ok(x)
}

fn one(
    schema: &str,
    v: &Value,
    (header, position, orientation): (&str, &str, &str),
) -> Result<Pose, BagError> {
    let (sec, nanosec) = (
        number(schema, v, &format!("{header}.stamp.sec"))?,
        number(schema, v, &format!("{header}.stamp.nanosec"))?,
    );
    let q = ["x", "y", "z", "w"]
        .iter()
        .map(|c| number(schema, v, &format!("{orientation}.{c}")))
        .collect::<Result<Vec<f64>, _>>()?;
    let yaw = yaw([q[0], q[1], q[2], q[3]]).ok_or_else(|| BagError::Pose {
        schema: schema.into(),
        why: format!("{orientation} = {q:?} is not a rotation (zero quaternion)"),
    })?;
    let frame = match v.path(&format!("{header}.frame_id")) {
        Some(Value::Str(s)) => Some(s.clone()),
        _ => None,
    };
    Ok(Pose {
        stamp: Some(sec + nanosec * 1e-9),
        frame,
        x: number(schema, v, &format!("{position}.x"))?,
        y: number(schema, v, &format!("{position}.y"))?,
        yaw,
    })
}

/// The poses of one decoded message of type `schema`: one for the stamped pose types, and for
/// a `tf2_msgs/msg/TFMessage` those of its transforms whose `child_frame_id` is
/// `child_frame` (required for it; ignored otherwise). An error names the type and the field.
pub fn poses(schema: &str, v: &Value, child_frame: Option<&str>) -> Result<Vec<Pose>, BagError> {
    let s = full(schema);
    if s == "tf2_msgs/msg/TFMessage" {
        let Some(child) = child_frame else {
            return Err(BagError::Pose {
                schema: s,
                why: "a TFMessage carries many frames: say which child frame is the robot".into(),
            });
        };
        let Some(Value::Array(ts)) = v.field("transforms") else {
            return Err(BagError::Pose {
                schema: s,
                why: "no transforms sequence".into(),
            });
        };
        let tf = ("header", "transform.translation", "transform.rotation");
        return ts
            .iter()
            .filter(|t| matches!(t.field("child_frame_id"), Some(Value::Str(c)) if c == child))
            .map(|t| one("geometry_msgs/msg/TransformStamped", t, tf))
            .collect();
    }
    let Some(&(_, h, p, o)) = POSE_TYPES.iter().find(|t| t.0 == s) else {
        return Err(BagError::Pose {
            schema: s,
            why: format!(
                "not a pose type: playsafe reads {} and tf2_msgs/msg/TFMessage",
                POSE_TYPES
                    .iter()
                    .map(|t| t.0)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    };
    Ok(vec![one(&s, v, (h, p, o))?])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::{decode, tests::odometry};
    use crate::ros2msg::Definitions;

    #[test]
    fn an_odometry_message_is_a_pose() {
        let d =
            Definitions::parse("nav_msgs/msg/Odometry", crate::ros2msg::tests::ODOMETRY).unwrap();
        // A quarter turn about z: (0, 0, sin π/4, cos π/4).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let v = decode(
            &d,
            &odometry(false, (3, 250_000_000), [1.0, -0.5, 0.0], [0.0, 0.0, h, h]),
        )
        .unwrap();
        let p = poses("nav_msgs/Odometry", &v, None).unwrap();
        assert_eq!(p.len(), 1);
        assert_eq!((p[0].x, p[0].y, p[0].stamp), (1.0, -0.5, Some(3.25)));
        assert!((p[0].yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(p[0].frame.as_deref(), Some("odom"));
        assert!(is_pose_type("nav_msgs/Odometry") && !is_pose_type("std_msgs/msg/String"));
        // The zero quaternion, a type that is not a pose, a TFMessage without a child frame.
        let v0 = decode(&d, &odometry(false, (3, 0), [1.0, 0.0, 0.0], [0.0; 4])).unwrap();
        let e = poses("nav_msgs/msg/Odometry", &v0, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("pose.pose.orientation") && e.contains("zero quaternion"),
            "{e}"
        );
        let e = poses("std_msgs/msg/String", &v, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a pose type"), "{e}");
        let e = poses("tf2_msgs/msg/TFMessage", &v, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("child frame"), "{e}");
    }

    proptest::proptest! {
        /// The yaw of the quaternion of a rotation by θ about z is θ, at any scale.
        #[test]
        fn yaw_inverts_the_z_rotation(theta in -3.1..3.1f64, s in 0.1..10.0f64) {
            let q = [0.0, 0.0, s * (theta / 2.0).sin(), s * (theta / 2.0).cos()];
            proptest::prop_assert!((yaw(q).unwrap() - theta).abs() < 1e-12);
        }
    }
}
