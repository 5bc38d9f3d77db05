#!/usr/bin/env python3
"""Writes the Foxglove fixture bag tests/bags/foxglove.mcap with the writers Foxglove ships
(`mcap-protobuf-support` with `foxglove-schemas-protobuf`, and `mcap` for JSON), so that
playsafe's reader of `foxglove.PoseInFrame` is tested on files another tool wrote (issue 24).

The same two rigid-object runs as make_ros2_bags.py, in the same `odom` frame, on

* /pose       foxglove.PoseInFrame in protobuf (schema: its FileDescriptorSet);
* /pose_json  foxglove.PoseInFrame in JSON (schema encoding jsonschema);
* /poses      foxglove.PosesInFrame in protobuf: two poses a message, a marker 1 m ahead of
              the robot along odom's x (index 0) and the robot (index 1);
* /poses_json the same in JSON.

`--pose-index 1` picks the robot from /poses and /poses_json.

    python3 -m venv /tmp/v && /tmp/v/bin/pip install mcap mcap-protobuf-support foxglove-schemas-protobuf
    /tmp/v/bin/python tests/bags/make_foxglove_bags.py tests/bags/foxglove.mcap
"""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame  # noqa: E402
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame  # noqa: E402
from mcap_protobuf.writer import Writer  # noqa: E402

from make_ros2_bags import quaternion, run, stamp, to_odom  # noqa: E402

POSES_SCHEMA = json.dumps(
    {
        "title": "foxglove.PosesInFrame",
        "type": "object",
        "properties": {
            "timestamp": {"type": "object"},
            "frame_id": {"type": "string"},
            "poses": {"type": "array"},
        },
    }
).encode()

JSON_SCHEMA = json.dumps(
    {
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {
            "timestamp": {"type": "object"},
            "frame_id": {"type": "string"},
            "pose": {"type": "object"},
        },
    }
).encode()


def main(path):
    samples = list(run((0.0, 0.0))) + [(t + 16.0, x, y, h) for (t, x, y, h) in run((0.05, -0.05))]
    with open(path, "wb") as f:
        w = Writer(f)
        raw = w._writer  # the underlying mcap writer, for the JSON channel
        schema = raw.register_schema(name="foxglove.PoseInFrame", encoding="jsonschema", data=JSON_SCHEMA)
        channel = raw.register_channel(topic="/pose_json", message_encoding="json", schema_id=schema)
        many = raw.register_schema(name="foxglove.PosesInFrame", encoding="jsonschema", data=POSES_SCHEMA)
        many_json = raw.register_channel(topic="/poses_json", message_encoding="json", schema_id=many)
        for i, (t, x, y, h) in enumerate(samples):
            st, ns = stamp(t)
            px, py, yaw = to_odom(x, y, h)
            q = quaternion(yaw)
            m = PoseInFrame()
            m.timestamp.seconds = st["sec"]
            m.timestamp.nanos = st["nanosec"]
            m.frame_id = "odom"
            m.pose.position.x, m.pose.position.y = px, py
            m.pose.orientation.x, m.pose.orientation.y = q["x"], q["y"]
            m.pose.orientation.z, m.pose.orientation.w = q["z"], q["w"]
            w.write_message(topic="/pose", message=m, log_time=ns, publish_time=ns, sequence=i)
            j = {
                "timestamp": {"sec": st["sec"], "nsec": st["nanosec"]},
                "frame_id": "odom",
                "pose": {"position": {"x": px, "y": py, "z": 0.0}, "orientation": q},
            }
            raw.add_message(channel_id=channel, log_time=ns, publish_time=ns, sequence=i, data=json.dumps(j).encode())
            ms = PosesInFrame()
            ms.timestamp.seconds = st["sec"]
            ms.timestamp.nanos = st["nanosec"]
            ms.frame_id = "odom"
            for dx in (1.0, 0.0):
                p = ms.poses.add()
                p.position.x, p.position.y = px + dx, py
                p.orientation.x, p.orientation.y = q["x"], q["y"]
                p.orientation.z, p.orientation.w = q["z"], q["w"]
            w.write_message(topic="/poses", message=ms, log_time=ns, publish_time=ns, sequence=i)
            jm = {
                "timestamp": j["timestamp"],
                "frame_id": "odom",
                "poses": [
                    {"position": {"x": px + dx, "y": py, "z": 0.0}, "orientation": q} for dx in (1.0, 0.0)
                ],
            }
            raw.add_message(channel_id=many_json, log_time=ns, publish_time=ns, sequence=i, data=json.dumps(jm).encode())
        w.finish()


if __name__ == "__main__":
    main(sys.argv[1])
