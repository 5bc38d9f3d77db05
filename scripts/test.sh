#!/usr/bin/env bash
# Runs every test of the workspace and ends with one summary line over all test binaries,
# `summary: N passed, N failed`. Extra arguments go to `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
"${CARGO:-cargo}" test --workspace --locked "$@" 2>&1 | tee "$log" || status=$?
awk '/^test result:/ {
       for (i = 2; i <= NF; i++) {
         if ($i ~ /^passed;?$/) p += $(i - 1)
         if ($i ~ /^failed;?$/) f += $(i - 1)
       }
     }
     END { printf "summary: %d passed, %d failed\n", p, f }' "$log"
exit "$status"
