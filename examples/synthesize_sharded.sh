#!/usr/bin/env bash
# Counterfactual synthesis of a large dataset in shards (one per machine or GPU), then one merge.
# Each shard is resumable: rerun the same command after a crash and it continues.
set -euo pipefail
DATASET=${DATASET:-me/my_dataset}   # hub id (or any name with --dataset.root)
ROOT=${ROOT:-}                      # local dataset directory; empty: fetch $DATASET from the hub
SHARDS=${SHARDS:-4}
CAMERA=${CAMERA:-front}
NAME=${DATASET##*/}
root_arg=()
[ -n "$ROOT" ] && root_arg=(--dataset.root="$ROOT")

# 1. One command per shard; run them on different machines, or in sequence as here.
for i in $(seq 0 $((SHARDS - 1))); do
  lerobot-tag-synthesize --dataset.repo_id="$DATASET" "${root_arg[@]}" --cameras="$CAMERA" \
    --num_shards="$SHARDS" --shard_index="$i" \
    --output.root="data/${NAME}_tag_shard$i" --output.repo_id="local/${NAME}_tag_shard$i"
done

# 2. Merge with LeRobot's own aggregation (shard order keeps the source episode order).
repo_ids=$(for i in $(seq 0 $((SHARDS - 1))); do printf "'local/%s_tag_shard%d'," "$NAME" "$i"; done)
roots=$(for i in $(seq 0 $((SHARDS - 1))); do printf "'data/%s_tag_shard%d'," "$NAME" "$i"; done)
lerobot-edit-dataset --new_repo_id="${DATASET}_tag" --new_root="data/${NAME}_tag" \
  --operation.type=merge --operation.repo_ids="[${repo_ids%,}]" --operation.roots="[${roots%,}]"

# 3. For training: the streams into the frame store, read only for swapped samples (docs/policy.md).
lerobot-tag-sidecar --repo_id="${DATASET}_tag" --root="data/${NAME}_tag" --output_root="data/${NAME}_tag_train"

# 4. One report for the merged dataset (episode indices shifted like the merge).
python - "$SHARDS" "$NAME" <<'PY'
import json, sys
from lerobot_tag.synthesis.report import merge_run_reports
n, name = int(sys.argv[1]), sys.argv[2]
reports = [json.load(open(f"data/{name}_tag_shard{i}/synthesis_report.json")) for i in range(n)]
json.dump(merge_run_reports(reports), open(f"data/{name}_tag/synthesis_report.json", "w"), indent=2)
print(json.dumps(merge_run_reports(reports)["summary"], indent=2))
PY
