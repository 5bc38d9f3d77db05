#!/usr/bin/env bash
# Side-by-side baseline of the tube SDP (DESIGN.md §2.1): playsafe's own assembly into Clarabel
# versus the same normalised SDP formulated in CVXPY with the Clarabel backend.
#
#   benches/cvxpy_baseline.sh [REPEATS]        (default 200; runnable from any directory)
#
# 1. creates benches/.venv (python3 -m venv) if missing and installs the pinned Python packages;
# 2. runs `cargo run --release -p playsafe-certify --example sdp_baseline`, which writes the exact
#    normalised SDPs that playsafe-lmi hands to Clarabel, its optimum and its timings to
#    target/sdp-baseline/problems.json;
# 3. runs benches/cvxpy_baseline.py on them: prints a Markdown table and writes
#    target/sdp-baseline/results.json; exits non-zero if an optimum differs by more than 1e-6.
#
# Threads: both sides run BLAS single-threaded (playsafe-lmi calls openblas_set_num_threads(1);
# OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 are set for both commands).
# OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE, which this machine may set for old OpenBLAS builds and
# which slow a current numpy, are unset for the Python benchmark command alone.
set -euo pipefail

repeats="${1:-200}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
venv="$here/.venv"
out="$repo/target/sdp-baseline"
mkdir -p "$out"

if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    "cvxpy==1.9.3" "clarabel==0.11.1" threadpoolctl

export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

(cd "$repo" && cargo run --quiet --release -p playsafe-certify --example sdp_baseline -- \
    "$out/problems.json" "$repeats")

env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
    "$venv/bin/python" "$here/cvxpy_baseline.py" \
    "$out/problems.json" "$out/results.json" "$repeats"
