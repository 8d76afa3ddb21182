#!/usr/bin/env bash
# Counterfactual synthesis of a large dataset in shards, as a datatrove pipeline (docs/synthesis.md,
# "On a cluster"): one task per shard, then one merge into the output dataset. Rerun the same command
# after a crash or a preempted job: finished shards are skipped, the others resume from their last
# finished episode.
#   EXECUTOR=local (default): WORKERS shard processes at a time on this machine.
#   EXECUTOR=slurm: a job array on PARTITION plus a merge job after it; DRY_RUN=true only writes the
#   sbatch scripts (under $LOGS) and prints the commands that would submit them.
set -euo pipefail
DATASET=${DATASET:-me/my_dataset}   # hub id (or any name with --dataset.root)
ROOT=${ROOT:-}                      # local dataset directory; empty: fetch $DATASET from the hub
SHARDS=${SHARDS:-4}
CAMERA=${CAMERA:-front}
EXECUTOR=${EXECUTOR:-local}
WORKERS=${WORKERS:-2}
PARTITION=${PARTITION:-gpu}
DRY_RUN=${DRY_RUN:-false}
NAME=${DATASET##*/}
OUT=${OUT:-data/${NAME}_tag}
LOGS=${LOGS:-logs/${NAME}_tag}
root_arg=()
[ -n "$ROOT" ] && root_arg=(--dataset.root="$ROOT")

executor_args=(--executor.type="$EXECUTOR" --executor.workers="$WORKERS" --executor.logs_dir="$LOGS")
if [ "$EXECUTOR" = slurm ]; then
  executor_args+=(--executor.partition="$PARTITION" --executor.gpus_per_task=1 --executor.cpus_per_task=8
                  --executor.time=12:00:00 --executor.dry_run="$DRY_RUN")
fi

# The streams go straight to the frame store that training reads (the merge renumbers it); use
# --output.stream_storage=feature to keep them as dataset features instead.
lerobot-tag-synthesize --dataset.repo_id="$DATASET" "${root_arg[@]}" --cameras="$CAMERA" \
  --output.root="$OUT" --output.repo_id="${DATASET}_tag" --output.stream_storage=sidecar \
  --num_shards="$SHARDS" "${executor_args[@]}"

# Local: the merged dataset and its report (every shard's episodes, in source order) are ready.
if [ "$EXECUTOR" = local ]; then
  python -c "import json, sys; print(json.dumps(json.load(open(sys.argv[1]))['summary'], indent=2))" \
    "$OUT/synthesis_report.json"
fi
