#!/usr/bin/env python3
"""Writes the ROS 2 fixture bag tests/bags/teleop.mcap with the
Python writer made for ROS 2 bags (`mcap-ros2-support`), so that playsafe's own bag reader is
tested on a file another tool wrote (issue 24).

A teleoperation-style recording in the robot's `odom` frame, whose origin is not the
scenario's: two runs of the rigid object from Init (moving at its Init velocity, 1 m/s along
Y) to the goal, 10 s apart with nothing recorded in between (the operator paused the
recording), on

* /odom     nav_msgs/msg/Odometry at 50 Hz (header stamps from 1,700,000,000 s);
* /tf       tf2_msgs/msg/TFMessage at 50 Hz: odom -> base_link (the robot) and
            odom -> camera (another frame);
* /chatter  std_msgs/msg/String at 1 Hz (not a pose, nor a marker);
* /teleop/engaged  std_msgs/msg/Bool, the operator's dead-man switch: true half a second
            before each run, false half a second after the first, and for the second at 20 s,
            when the robot has been at rest in the goal for half a second (with a bounce,
            a second true, just after its start).

The scenario's origin lies at (3, 4) in `odom`, its X axis along `odom`'s heading 0.5 rad:
`playsafe import --bag ... --topic /odom --origin 3,4,0.5 --split-gap 1` recovers both runs, and
so does `--episodes-from /teleop/engaged` (the second cut at 20 s).

    python3 -m venv /tmp/v && /tmp/v/bin/pip install mcap mcap-ros2-support
    /tmp/v/bin/python tests/bags/make_ros2_bags.py tests/bags/teleop.mcap

A second argument `lz4` or `none` writes the same bag with lz4 (the frame format; needs the
`lz4` package) or uncompressed chunks instead of zstd, as other recorders do.
"""

import math
import sys

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

HEADER = """
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

GEOMETRY = """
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
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""

ODOMETRY = (
    """std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
================================================================================
MSG: geometry_msgs/PoseWithCovariance
Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/TwistWithCovariance
Twist twist
float64[36] covariance
================================================================================
MSG: geometry_msgs/Twist
Vector3  linear
Vector3  angular"""
    + HEADER
    + GEOMETRY
)

TF = (
    """geometry_msgs/TransformStamped[] transforms
================================================================================
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
Transform transform
================================================================================
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation"""
    + HEADER
    + GEOMETRY
)

ORIGIN = (3.0, 4.0, 0.5)  # the scenario's origin and X direction in odom
T0 = 1_700_000_000
RATE = 50.0


def quintic(p0, v0, p1, tau):
    """The quintic on [0, 1] from p0 with slope v0 (and no curvature) to p1 at rest."""
    d = p1 - p0
    c3 = 10 * d - 6 * v0
    c4 = -15 * d + 8 * v0
    c5 = 6 * d - 3 * v0
    return p0 + v0 * tau + c3 * tau**3 + c4 * tau**4 + c5 * tau**5


def run(start, duration=6.0, move=3.5):
    """Scenario-frame samples (t, x, y, heading) of one run: from `start`, moving at the
    scenario's Init velocity (0, 1) m/s, a smooth move over `move` seconds (up, then right and
    down past the obstacle) to rest at the goal (2, 0), then at rest."""
    (x0, y0) = start
    out = []
    for i in range(int(duration * RATE) + 1):
        t = i / RATE
        tau = min(t / move, 1.0)
        x = quintic(x0, 0.0, 2.0, tau)
        y = quintic(y0, 1.0 * move, 0.0, tau)
        out.append((t, x, y, 0.0))
    return out


def to_odom(x, y, heading):
    ox, oy, th = ORIGIN
    c, s = math.cos(th), math.sin(th)
    return (ox + c * x - s * y, oy + s * x + c * y, heading + th)


def stamp(t):
    ns = round((T0 + t) * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, ns


def quaternion(yaw):
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def main(path, compression="zstd"):
    samples = [(t, x, y, h) for (t, x, y, h) in run((0.0, 0.0))]
    samples += [(t + 16.0, x, y, h) for (t, x, y, h) in run((0.05, -0.05))]
    with open(path, "wb") as f:
        # Chunks of 16 KiB, as a recorder flushing often writes them: a copy cut short keeps
        # its first chunks (the tests read one with --recover).
        w = Writer(f, chunk_size=16 << 10, compression=CompressionType[compression.upper()])
        odom = w.register_msgdef("nav_msgs/msg/Odometry", ODOMETRY)
        tf = w.register_msgdef("tf2_msgs/msg/TFMessage", TF)
        chatter = w.register_msgdef("std_msgs/msg/String", "string data")
        engaged = w.register_msgdef("std_msgs/msg/Bool", "bool data")
        marks = [(-0.5, True), (6.5, False), (15.5, True), (15.52, True), (20.0, False)]
        next_chat = 0.0
        for i, (t, x, y, h) in enumerate(samples):
            while marks and marks[0][0] <= t:
                at, on = marks.pop(0)
                _, mns = stamp(at)
                w.write_message(
                    topic="/teleop/engaged",
                    schema=engaged,
                    message={"data": on},
                    log_time=mns,
                    publish_time=mns,
                )
            st, ns = stamp(t)
            px, py, yaw = to_odom(x, y, h)
            header = {"stamp": st, "frame_id": "odom"}
            pose = {"position": {"x": px, "y": py, "z": 0.0}, "orientation": quaternion(yaw)}
            twist = {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}
            w.write_message(
                topic="/odom",
                schema=odom,
                message={
                    "header": header,
                    "child_frame_id": "base_link",
                    "pose": {"pose": pose, "covariance": [0.0] * 36},
                    "twist": {"twist": twist, "covariance": [0.0] * 36},
                },
                log_time=ns,
                publish_time=ns,
                sequence=i,
            )
            transform = lambda child, dx: {
                "header": header,
                "child_frame_id": child,
                "transform": {
                    "translation": {"x": px + dx, "y": py, "z": 0.0},
                    "rotation": quaternion(yaw),
                },
            }
            w.write_message(
                topic="/tf",
                schema=tf,
                message={"transforms": [transform("camera", 0.1), transform("base_link", 0.0)]},
                log_time=ns,
                publish_time=ns,
                sequence=i,
            )
            if t >= next_chat:
                w.write_message(
                    topic="/chatter",
                    schema=chatter,
                    message={"data": f"t = {t:.0f} s"},
                    log_time=ns,
                    publish_time=ns,
                )
                next_chat = t + 1.0
        w.finish()


if __name__ == "__main__":
    main(*sys.argv[1:3])
