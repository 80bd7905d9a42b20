#!/usr/bin/env bash
# A sharded `skycover run` as a Slurm job array: array task I of N runs shard I/N (the runs j with
# j mod N == I) into $SKYCOVER_OUT/shard-I. Combine the shards afterwards with
#   skycover merge $SKYCOVER_OUT/shard-* --out $SKYCOVER_OUT/merged
# (scripts/slurm-test.sh does both and checks the result against an unsharded run).
#
# Settings come from the environment (sbatch exports the submitting shell's environment):
#   SKYCOVER            the binary (default: skycover on PATH)
#   SKYCOVER_SCENARIOS  space-separated scenarios, bundled names or paths (default: paper-n15 paper-n20)
#   SKYCOVER_PLANNERS   comma-separated planners (default: ddpg,convex,lloyd,hover)
#   SKYCOVER_EPISODES   episodes per scenario and planner (default: 3)
#   SKYCOVER_SEED       batch seed (default: 1)
#   SKYCOVER_POLICIES   directory of DDPG policy files (default: policies)
#   SKYCOVER_OUT        output root, on storage every node sees (default: runs/slurm)
# Change the array size with `sbatch --array=0-7 ...`; arrays must start at 0 with step 1, since
# the shard is SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT.
#SBATCH --job-name=skycover-batch
#SBATCH --array=0-3
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=skycover-batch-%A_%a.out
set -euo pipefail

: "${SLURM_ARRAY_TASK_ID:?not running as a Slurm array task (submit with sbatch)}"
: "${SLURM_ARRAY_TASK_COUNT:?SLURM_ARRAY_TASK_COUNT is not set (Slurm >= 17.11 sets it)}"
SKYCOVER="${SKYCOVER:-skycover}"
SKYCOVER_SCENARIOS="${SKYCOVER_SCENARIOS:-paper-n15 paper-n20}"
SKYCOVER_PLANNERS="${SKYCOVER_PLANNERS:-ddpg,convex,lloyd,hover}"
SKYCOVER_EPISODES="${SKYCOVER_EPISODES:-3}"
SKYCOVER_SEED="${SKYCOVER_SEED:-1}"
SKYCOVER_POLICIES="${SKYCOVER_POLICIES:-policies}"
SKYCOVER_OUT="${SKYCOVER_OUT:-runs/slurm}"

shard="${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}"
echo "skycover batch: array job ${SLURM_ARRAY_JOB_ID:-?}, task ${SLURM_ARRAY_TASK_ID}: shard ${shard} on $(hostname)"
# shellcheck disable=SC2086 # the scenario list is meant to split on spaces
exec "$SKYCOVER" run $SKYCOVER_SCENARIOS \
  --planners "$SKYCOVER_PLANNERS" \
  --episodes "$SKYCOVER_EPISODES" \
  --seed "$SKYCOVER_SEED" \
  --policies "$SKYCOVER_POLICIES" \
  --shard "$shard" \
  --out "$SKYCOVER_OUT/shard-${SLURM_ARRAY_TASK_ID}"
