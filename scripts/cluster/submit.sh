#!/bin/bash
# Certify a scenario on a Slurm cluster: N shards as a job array, then the merge as a job that
# starts when every shard has succeeded (README "Sharding").
#
#   scripts/cluster/submit.sh 16 rigid-object-wide datasets/rigid-object-wide
#
# PLAYSAFE names the binary if `playsafe` is not on the nodes' PATH, e.g.
# PLAYSAFE=$PWD/target/release/playsafe. The certificate goes to certificates/<scenario>.cert.json.
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 SHARDS SCENARIO [DATASET FILES OR FOLDERS…]" >&2
    exit 2
fi
n=$1
scenario=$2
shift 2
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
playsafe=${PLAYSAFE:-playsafe}
mkdir -p shards certificates
rm -f shards/"$scenario".shard-*-of-"$n".partial.json
array=$(sbatch --parsable --array=0-$((n - 1)) --export=ALL,PLAYSAFE="$playsafe" \
    "$here/certify-shards.sbatch" "$scenario" "$@")
# A failed shard cancels the merge (--kill-on-invalid-dep) instead of leaving it pending.
merge=$(sbatch --parsable --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
    --job-name=playsafe-merge --output=shards/%x-%j.out --cpus-per-task=2 --mem=1G \
    --wrap="$(printf '%q ' "$playsafe" merge --scenario "$scenario" --out "certificates/$scenario.cert.json") shards/$(printf '%q' "$scenario").shard-*-of-$n.partial.json")
echo "submitted shards as job array $array and the merge as job $merge"
echo "certificate: certificates/$scenario.cert.json (log: shards/playsafe-merge-$merge.out);"
echo "a failed shard cancels the merge: see shards/playsafe-shard-${array}_*.out"
