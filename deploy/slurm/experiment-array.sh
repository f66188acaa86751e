#!/bin/bash
# One experiment split over a Slurm array: task I of N runs shard I/N into results/shard-I,
# then, once every task is done, one job merges the folders:
#
#   jobid=$(sbatch --parsable deploy/slurm/experiment-array.sh)
#   sbatch --dependency=afterok:$jobid --wrap \
#     'target/release/tgrasp merge --out results/merged results/shard-*'
#
# Every task must run the same build on the same database and model (`tgrasp merge` refuses
# folders whose run.json differs): build once on a shared file system before submitting
#   cargo build --release --workspace && target/release/tgrasp-db build
# and submit from the checkout. Change --array's upper bound to split into another N.
#SBATCH --job-name=tgrasp-experiment
#SBATCH --array=1-4
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=results/slurm-%A_%a.log
set -euo pipefail
shard="${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}"
# Each task its own pipeline prefix: tasks that share a node share its /dev/shm.
prefix="tgrasp_${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
sed "s/^prefix = .*/prefix = \"${prefix}\"/" configs/pipeline.toml > "results/pipeline-${SLURM_ARRAY_TASK_ID}.toml"
exec target/release/tgrasp experiment \
  --pipeline "results/pipeline-${SLURM_ARRAY_TASK_ID}.toml" \
  --trials-per-object 100 \
  --shard "${shard}" \
  --out "results/shard-${SLURM_ARRAY_TASK_ID}"
