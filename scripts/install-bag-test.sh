#!/usr/bin/env bash
# Installs what the test of ROS 2 bags written afresh by another tool needs
# (crates/cli/tests/it/bag.rs, issue 24): a Python venv in tests/bags/venv with `mcap`,
# `mcap-ros2-support` (the writer made for ROS 2 bags), `rosbags` (rosbag2 directories without
# ROS), `mcap-protobuf-support` with `foxglove-schemas-protobuf` (Foxglove's) and `lz4` (lz4
# chunks); Debian's python3-venv if missing.
# Prints the venv's python on success; the test runs with PLAYSAFE_PYTHON set to it and is
# skipped without it. Does nothing already present.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="$PWD/tests/bags/venv"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import mcap_ros2.writer, mcap_protobuf.writer, foxglove_schemas_protobuf, rosbags.rosbag2, lz4.frame" 2>/dev/null; then
  if ! python3 -m venv --help >/dev/null 2>&1 || ! python3 -c "import ensurepip" 2>/dev/null; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
    echo "installing for the bag test: python3-venv" >&2
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get update -qq
    $sudo apt-get install -y -qq --no-install-recommends python3-venv >&2
  fi
  rm -rf "$venv"
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install --quiet --disable-pip-version-check "mcap>=1.2,<2" "mcap-ros2-support>=0.5,<1" \
    "mcap-protobuf-support>=0.5,<1" "foxglove-schemas-protobuf>=0.2,<1" "rosbags>=0.10,<1" "lz4>=4,<5" >&2
fi
echo "$venv/bin/python"
