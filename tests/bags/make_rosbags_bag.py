#!/usr/bin/env python3
"""Writes the rosbag2 fixture directory tests/bags/rosbags (metadata.yaml and rosbags.mcap)
with `rosbags`, a ROS-free Python library that writes rosbag2 bags as `ros2 bag record` does,
in MCAP storage, so that `playsafe import --bag DIR` is tested on a bag directory another tool
wrote (issue 24).

The same two rigid-object runs as make_ros2_bags.py, in the same `odom` frame, on

* /odom             nav_msgs/msg/Odometry at 50 Hz (types from rosbags' ROS 2 Humble store);
* /teleop/engaged   std_msgs/msg/Bool: true before each run, false after it.

    python3 -m venv /tmp/v && /tmp/v/bin/pip install rosbags
    /tmp/v/bin/python tests/bags/make_rosbags_bag.py tests/bags/rosbags   # the directory must not exist
"""

import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from make_ros2_bags import run, stamp, to_odom  # noqa: E402


def main(path):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Odometry, Bool = T["nav_msgs/msg/Odometry"], T["std_msgs/msg/Bool"]
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    PoseWC, Pose = T["geometry_msgs/msg/PoseWithCovariance"], T["geometry_msgs/msg/Pose"]
    TwistWC, Twist = T["geometry_msgs/msg/TwistWithCovariance"], T["geometry_msgs/msg/Twist"]
    Point, Quaternion, Vector3 = (
        T["geometry_msgs/msg/Point"],
        T["geometry_msgs/msg/Quaternion"],
        T["geometry_msgs/msg/Vector3"],
    )
    samples = list(run((0.0, 0.0))) + [(t + 16.0, x, y, h) for (t, x, y, h) in run((0.05, -0.05))]
    marks = [(-0.5, True), (6.5, False), (15.5, True), (22.5, False)]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        odom = w.add_connection("/odom", Odometry.__msgtype__, typestore=ts)
        engaged = w.add_connection("/teleop/engaged", Bool.__msgtype__, typestore=ts)

        def mark(on, ns):
            w.write(engaged, ns, ts.serialize_cdr(Bool(data=on), Bool.__msgtype__))

        for t, x, y, h in samples:
            while marks and marks[0][0] <= t:
                at, on = marks.pop(0)
                mark(on, stamp(at)[1])
            st, ns = stamp(t)
            px, py, yaw = to_odom(x, y, h)
            m = Odometry(
                header=Header(stamp=Time(sec=st["sec"], nanosec=st["nanosec"]), frame_id="odom"),
                child_frame_id="base_link",
                pose=PoseWC(
                    pose=Pose(
                        position=Point(x=px, y=py, z=0.0),
                        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
                    ),
                    covariance=np.zeros(36),
                ),
                twist=TwistWC(
                    twist=Twist(linear=Vector3(x=0.0, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36),
                ),
            )
            w.write(odom, ns, ts.serialize_cdr(m, Odometry.__msgtype__))
        for at, on in marks:
            mark(on, stamp(at)[1])


if __name__ == "__main__":
    main(sys.argv[1])
