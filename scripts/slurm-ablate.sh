#!/bin/bash
# A large servoflow Monte Carlo ablation as a Slurm job array: task i of n runs shard i/n of the
# (variant, seed, sweep point) grid; a dependent job merges the shards into the files one
# `servoflow ablate` would write (byte for byte). Submit from the repository root:
#
#   sbatch scripts/slurm-ablate.sh                       # 16 shards of r1 × 1024 seeds
#   PIPELINE=pipelines/paper.toml SEEDS=256 sbatch --array=1-32 scripts/slurm-ablate.sh
#
# Every task must pass the same FILE and options (they are fingerprinted; `merge` refuses shards
# of different pipelines, seeds or options and reports missing or duplicate shards).
#SBATCH --job-name=servoflow-ablate
#SBATCH --array=1-16
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=runs/slurm-%A_%a.out
set -euo pipefail

PIPELINE=${PIPELINE:-pipelines/r1.toml}
SEEDS=${SEEDS:-1024}
OUT=${OUT:-runs/$(basename "$PIPELINE" .toml)-mc}
N=${SLURM_ARRAY_TASK_COUNT:-16}
I=${SLURM_ARRAY_TASK_ID:?run this script with sbatch --array=1-N}
SERVOFLOW=${SERVOFLOW:-target/release/servoflow}
EXTRA=(--distributions pipelines/distributions/r1_uncertainty.toml)   # params sampled per seed; drop for none

"$SERVOFLOW" ablate "$PIPELINE" --seeds "$SEEDS" "${EXTRA[@]}" \
    --shard "$I/$N" --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet --out "$OUT/shard-$I"

# The last task to start submits the merge once every task of the array has finished.
if [ "$I" -eq "$N" ]; then
    sbatch --dependency="afterok:${SLURM_ARRAY_JOB_ID}" --job-name=servoflow-merge \
        --output="runs/slurm-%j-merge.out" \
        --wrap "$SERVOFLOW merge $(for k in $(seq 1 "$N"); do printf '%s ' "$OUT/shard-$k"; done) --out $OUT"
fi
