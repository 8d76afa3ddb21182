#!/usr/bin/env bash
# Fine-tune the real pi0 as tag_pi0 on your own LeRobotDataset (GPU, internet).
set -euo pipefail
DATASET=${DATASET:-me/my_dataset}           # a LeRobotDataset v3 on the hub or under $HF_LEROBOT_HOME
CAMERA=${CAMERA:-front}                     # the main camera (the wrist camera is never replaced)

# 1. Add observation.images.${CAMERA}_erased (and _background) with the synthesis pipeline, into the
#    dataset's frame store: the swap step reads only the frames it swaps in. (A sharded run keeps the
#    default --output.stream_storage=feature, merges, then runs lerobot-tag-sidecar: synthesize_sharded.sh.)
lerobot-tag-synthesize --dataset.repo_id="$DATASET" --output.root="data/${DATASET##*/}_tag_train" \
  --output.repo_id="${DATASET}_tag" --cameras="$CAMERA" --output.stream_storage=sidecar

# 2. pi0_base as a tag_pi0 checkpoint with tag_pi0's processors: lerobot-train uses the processors
#    saved beside the weights it starts from, and pi0's have no counterfactual swap step.
python -m lerobot_tag.policies.tag_pi0.convert --pretrained_path=lerobot/pi0_base --output_dir=checkpoints/tag_pi0_base

# 3. Fine-tune: pi0's weights load unchanged; 10% of samples see erased frames.
lerobot-train --policy.path=checkpoints/tag_pi0_base \
  --dataset.repo_id="${DATASET}_tag" --dataset.root="data/${DATASET##*/}_tag_train" \
  --policy.counterfactual_prob=0.1 --policy.guided_cameras="[\"$CAMERA\"]" \
  --policy.dtype=bfloat16 --policy.gradient_checkpointing=true \
  --batch_size=32 --steps=30000 --policy.repo_id="${DATASET}_tag_pi0" --policy.push_to_hub=true
