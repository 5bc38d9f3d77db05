#!/usr/bin/env python3
"""Writes foxglove.SceneUpdate.fds: the serialized google.protobuf.FileDescriptorSet of
foxglove.SceneUpdate and every file it imports, as published by Foxglove's own package
`foxglove-schemas-protobuf` and collected by `mcap-protobuf-support` (the schema record a
protobuf MCAP channel carries). `playsafe export-scene` embeds the file as its schema data;
crates/scene/src/proto.rs's tests check every field number the encoder writes against it.

    tests/bags/venv/bin/python crates/scene/schemas/make_descriptor.py

(the venv of scripts/install-bag-test.sh has both packages).
"""
import pathlib

from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

out = pathlib.Path(__file__).with_name("foxglove.SceneUpdate.fds")
out.write_bytes(build_file_descriptor_set(SceneUpdate).SerializeToString())
print(f"wrote {out} ({out.stat().st_size} bytes)")
