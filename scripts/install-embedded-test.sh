#!/usr/bin/env bash
# Installs what the bare-metal test of the Rust export needs (crates/export/tests/it/bare_metal.rs):
# the thumbv7em-none-eabihf standard library (rustup) and Debian's qemu-system-arm (QEMU's
# mps2-an386 board, a Cortex-M4F). Does nothing already present, and never fails: where a
# download is refused it warns, and the test prints SKIPPED.
set -uo pipefail
cd "$(dirname "$0")/.."
target=thumbv7em-none-eabihf
if command -v rustup >/dev/null 2>&1; then
  if ! rustup target list --installed 2>/dev/null | grep -qx "$target"; then
    echo "installing for the bare-metal test: the $target target" >&2
    rustup target add "$target" ||
      echo "WARNING: rustup target add $target failed; the bare-metal test will be skipped" >&2
  fi
else
  echo "WARNING: no rustup; the bare-metal test needs the $target target (skipped without it)" >&2
fi
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  echo "installing for the bare-metal test: qemu-system-arm" >&2
  export DEBIAN_FRONTEND=noninteractive
  { $sudo apt-get update -qq && $sudo apt-get install -y -qq --no-install-recommends qemu-system-arm; } ||
    echo "WARNING: installing qemu-system-arm failed; the bare-metal test will be skipped" >&2
fi
exit 0
