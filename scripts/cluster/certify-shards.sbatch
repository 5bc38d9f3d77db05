#!/bin/bash
# One shard of a playsafe certification per Slurm array task (README "Sharding").
#
# Submit all shards and the merge with scripts/cluster/submit.sh, or by hand:
#
#   mkdir -p shards
#   sbatch --array=0-15 scripts/cluster/certify-shards.sbatch rigid-object-wide datasets/rigid-object-wide
#
# (shards/ must exist before sbatch: Slurm opens the --output log below before the script runs,
# and a task whose log cannot be opened fails without running or writing anything.)
#
# Every task reads the same dataset files (a shared filesystem; paths relative to the folder
# sbatch was called from, where Slurm starts the tasks) and writes its partial certificate to
# shards/<scenario>.shard-<I>-of-<N>.partial.json. The shard of a task is its index within
# the array, so any --array=A-B range of N consecutive indices works.
#SBATCH --job-name=playsafe-shard
#SBATCH --cpus-per-task=2
#SBATCH --mem=1G
#SBATCH --time=01:00:00
#SBATCH --output=shards/%x-%A_%a.out
set -euo pipefail
if [ $# -lt 1 ] || [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
    echo "usage: sbatch --array=0-(N-1) $0 SCENARIO [DATASET FILES OR FOLDERS…]" >&2
    exit 2
fi
scenario=$1
shift
playsafe=${PLAYSAFE:-playsafe}
index=$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN))
count=$SLURM_ARRAY_TASK_COUNT
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
mkdir -p shards
exec "$playsafe" certify --scenario "$scenario" "$@" --shard "$index/$count" \
    --out "shards/$scenario.shard-$index-of-$count.partial.json"
