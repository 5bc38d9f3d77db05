#!/usr/bin/env python3
"""Reads a scene written by `playsafe export-scene` with the readers made for MCAP, protobuf
and ROS 2 (`mcap`, `mcap-protobuf-support`, `mcap-ros2-support`), and prints what it found as
JSON, for crates/cli/tests/it/scene.rs to compare with the certificate:

    python read_scene.py scene.mcap > found.json

Every message is decoded by the schema its channel names (the protobuf descriptor set and the
ros2msg text in the file), so a field the writer got wrong fails here, not in a viewer.
"""
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders


def point(p):
    return [p.x, p.y, p.z]


def color(c):
    return [c.r, c.g, c.b, c.a]


def entity(e):
    return {
        "id": e.id,
        "frame_id": e.frame_id,
        "time": e.timestamp.seconds + 1e-9 * e.timestamp.nanos,
        "metadata": {kv.key: kv.value for kv in e.metadata},
        "lines": [
            {"type": l.type, "points": [point(p) for p in l.points], "color": color(l.color)}
            for l in e.lines
        ],
        "triangles": [
            {"points": [point(p) for p in t.points], "color": color(t.color)} for t in e.triangles
        ],
        "cylinders": [
            {"center": point(c.pose.position), "size": point(c.size)} for c in e.cylinders
        ],
        "spheres": [point(s.pose.position) for s in e.spheres],
        "texts": [t.text for t in e.texts],
    }


def main(path):
    out = {"schemas": {}, "scene": [], "paths": {}, "metadata": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoders(), Ros2Decoders()])
        header = reader.get_header()
        out["library"] = header.library
        for m in reader.iter_metadata():
            out["metadata"][m.name] = dict(m.metadata)
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out["schemas"][channel.topic] = [schema.name, schema.encoding, channel.message_encoding]
            if channel.topic == "/playsafe/scene":
                out["scene"].append(
                    {"log_time": message.log_time, "entities": [entity(e) for e in decoded.entities]}
                )
            else:
                out["paths"][channel.topic] = {
                    "frame_id": decoded.header.frame_id,
                    "poses": [
                        {
                            "position": point(p.pose.position),
                            "orientation": [
                                p.pose.orientation.x,
                                p.pose.orientation.y,
                                p.pose.orientation.z,
                                p.pose.orientation.w,
                            ],
                            "stamp": p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec,
                        }
                        for p in decoded.poses
                    ],
                }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
