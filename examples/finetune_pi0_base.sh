#!/usr/bin/env bash
# Fine-tune the real pi0 as tag_pi0 on your own LeRobotDataset (GPU, internet).
set -euo pipefail
DATASET=${DATASET:-me/my_dataset}           # a LeRobotDataset v3 on the hub or under $HF_LEROBOT_HOME
CAMERA=${CAMERA:-front}                     # the main camera (the wrist camera is never replaced)

# 1. Add observation.images.${CAMERA}_erased (and _background) with the synthesis pipeline.
lerobot-tag-synthesize --dataset.repo_id="$DATASET" --output.root="data/${DATASET##*/}_tag" \
  --output.repo_id="${DATASET}_tag" --cameras="$CAMERA"

# 2. Fine-tune pi0_base as tag_pi0: pi0's weights load unchanged; 10% of samples see erased frames.
lerobot-train --policy.type=tag_pi0 --policy.pretrained_path=lerobot/pi0_base \
  --dataset.repo_id="${DATASET}_tag" --dataset.root="data/${DATASET##*/}_tag" \
  --policy.counterfactual_prob=0.1 --policy.guided_cameras="[$CAMERA]" \
  --policy.dtype=bfloat16 --policy.gradient_checkpointing=true \
  --batch_size=32 --steps=30000 --policy.repo_id="${DATASET}_tag_pi0" --policy.push_to_hub=true
