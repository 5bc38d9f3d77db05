#!/usr/bin/env bash
# Throughput of certification at scale (BENCHMARKS.md "Throughput"):
#
#   1. generates a planner sweep of N trajectories on rigid-object-wide (default 10,000;
#      `playsafe plan --sweep`, cached in target/throughput/ between runs);
#   2. certifies it with 1, 2, …, nproc rayon threads: wall time, trajectories/s, peak memory;
#   3. checks the certificate with the independent checker, with 1 … nproc threads;
#   4. certifies it inside a 128 MiB memory cgroup (when allowed): a dataset larger than the
#      memory available, streamed;
#   5. certifies it in shards (`--shard I/S`, run with GNU parallel when installed) and
#      merges them, and compares the merged certificate with the unsharded one byte for byte.
#
# Usage: bash benches/throughput.sh [N] [SHARDS]     (results: target/throughput/results.md)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
n=${1:-10000}
shards=${2:-4}
out=target/throughput
mkdir -p "$out"
cargo build --release -q -p playsafe-cli
bin=target/release/playsafe
cores=$(nproc)

# Runs a command and prints "<wall seconds> <peak RSS MiB>" of it on fd 3 (getrusage of the
# child: the real peak resident memory, not an estimate).
measure() {
    python3 - "$@" 3>&1 1>&2 <<'EOF'
import os, resource, subprocess, sys, time
t = time.perf_counter()
rc = subprocess.run(sys.argv[1:]).returncode
wall = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
os.write(3, f"{wall:.2f} {rss:.0f} {rc}\n".encode())
EOF
}

# At the planner's old fixed arrival (12 s = 0.8 T_max): the data the recorded numbers were
# measured on (845 MiB). The default near-shortest arrivals (3–4.6 s) make a 3.3× smaller file
# that certifies faster (1,000 starts: 263 against 218 episodes/s; BENCHMARKS.md, planner).
data="$out/rigid-object-wide-sweep-$n-arrival12.mcap"
if [ ! -f "$data" ]; then
    echo "== generating the sweep: $n trajectories (cached in $data)"
    read -r gen_s gen_mb _ < <(measure "$bin" plan --scenario rigid-object-wide --sweep "$n" \
        --seed 10 --arrival 12 --out "$data.tmp" --force)
    mv "$data.tmp" "$data"
    echo "generated in $gen_s s (peak $gen_mb MiB)" | tee "$out/generation.txt"
fi
size_mb=$(( $(stat -c %s "$data") / 1048576 ))
episodes=$("$bin" dataset info "$data" | awk '/^episodes/ {print $2; exit}')

results="$out/results.md"
{
    echo "Sweep: $episodes trajectories of rigid-object-wide, $size_mb MiB ($data)."
    [ -f "$out/generation.txt" ] && echo "Generation: $(cat "$out/generation.txt")."
    echo "Machine: $cores cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')."
    echo
    echo "| step | threads | wall (s) | trajectories/s | peak memory (MiB) |"
    echo "|---|---|---|---|---|"
} > "$results"

for t in $(seq 1 "$cores"); do
    echo "== certify, $t thread(s)"
    read -r s mb rc < <(RAYON_NUM_THREADS=$t measure "$bin" certify --scenario rigid-object-wide \
        "$data" --out "$out/cert-$t.json")
    [ "$rc" = 0 ] || { echo "certify failed ($rc)"; exit 1; }
    rate=$(python3 -c "print(f'{$episodes/$s:.0f}')")
    echo "| certify | $t | $s | $rate | $mb |" >> "$results"
done
cmp "$out/cert-1.json" "$out/cert-$cores.json" || { echo "thread count changed the certificate"; exit 1; }
cert="$out/cert-$cores.json"

for t in $(seq 1 "$cores"); do
    echo "== check, $t thread(s)"
    read -r s mb rc < <(RAYON_NUM_THREADS=$t measure "$bin" check "$cert" --data-root .)
    [ "$rc" = 0 ] || { echo "check failed ($rc)"; exit 1; }
    echo "| check (with dataset SHA-256) | $t | $s | – | $mb |" >> "$results"
done

# Larger than memory: the same certification in a memory cgroup far smaller than the file (root
# and a writable cgroup v1 memory controller or cgroup v2 needed; skipped otherwise).
limit_mb=128
cg=""
if [ -w /sys/fs/cgroup/memory ]; then
    cg=/sys/fs/cgroup/memory/playsafe-throughput
    mkdir -p "$cg" && echo $((limit_mb << 20)) > "$cg/memory.limit_in_bytes" \
        && echo 0 > "$cg/memory.swappiness" 2>/dev/null || true
elif [ -w /sys/fs/cgroup/cgroup.subtree_control ]; then
    cg=/sys/fs/cgroup/playsafe-throughput
    mkdir -p "$cg" && echo $((limit_mb << 20)) > "$cg/memory.max" && echo 0 > "$cg/memory.swap.max" || cg=""
fi
if [ -n "$cg" ] && [ -w "$cg/cgroup.procs" ]; then
    echo "== certify inside a $limit_mb MiB memory cgroup ($size_mb MiB dataset)"
    read -r s mb rc < <(measure bash -c "echo \$\$ > $cg/cgroup.procs && exec $bin certify \
        --scenario rigid-object-wide $data --out $out/cert-cgroup.json")
    [ "$rc" = 0 ] || { echo "certify in the cgroup failed ($rc)"; exit 1; }
    cmp "$out/cert-cgroup.json" "$cert" || { echo "the cgroup run changed the certificate"; exit 1; }
    echo "| certify in a $limit_mb MiB memory cgroup | $cores | $s | $(python3 -c "print(f'{$episodes/$s:.0f}')") | $mb |" >> "$results"
    rmdir "$cg" 2>/dev/null || true
fi

echo "== $shards shards, then merge"
rm -f "$out"/part-*.json
shard_cmd() { RAYON_NUM_THREADS=1 "$bin" certify --scenario rigid-object-wide "$data" \
    --shard "$1/$shards" --out "$out/part-$1.json" > "$out/part-$1.log"; }
export -f shard_cmd
export bin data shards out
started=$(date +%s.%N)
if command -v parallel > /dev/null && parallel --version 2>/dev/null | grep -q GNU; then
    runner="GNU parallel -j $cores"
    seq 0 $((shards - 1)) | parallel -j "$cores" shard_cmd
else
    runner="xargs -P $cores (GNU parallel not installed)"
    seq 0 $((shards - 1)) | xargs -P "$cores" -I{} bash -c 'shard_cmd {}'
fi
shard_s=$(python3 -c "import time; print(f'{time.time() - $started:.2f}')")
read -r merge_s merge_mb rc < <(measure "$bin" merge --scenario rigid-object-wide \
    "$out"/part-*.json --out "$out/merged.json")
[ "$rc" = 0 ] || { echo "merge failed ($rc)"; exit 1; }
echo "| $shards shards × 1 thread ($runner) | $cores | $shard_s | $(python3 -c "print(f'{$episodes/$shard_s:.0f}')") | – |" >> "$results"
echo "| merge (cover proof redone, chosen tubes re-derived) | $cores | $merge_s | – | $merge_mb |" >> "$results"
if cmp -s "$cert" "$out/merged.json"; then
    echo >> "$results"; echo "Sharded-then-merged certificate: byte-identical to the unsharded one." >> "$results"
else
    echo "the merged certificate differs from the unsharded one"; exit 1
fi
echo
cat "$results"
