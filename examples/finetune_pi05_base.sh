#!/usr/bin/env bash
# Fine-tune the real pi0.5 as tag_pi05 on your own LeRobotDataset (GPU, internet).
set -euo pipefail
DATASET=${DATASET:-me/my_dataset}           # a LeRobotDataset v3 on the hub or under $HF_LEROBOT_HOME
CAMERA=${CAMERA:-front}                     # the main camera (the wrist camera is never replaced)

# 1. Add observation.images.${CAMERA}_erased with the synthesis pipeline, into the dataset's frame
#    store (as for tag_pi0: the streams serve every TAG policy type).
lerobot-tag-synthesize --dataset.repo_id="$DATASET" --output.root="data/${DATASET##*/}_tag_train" \
  --output.repo_id="${DATASET}_tag" --cameras="$CAMERA" --output.stream_storage=sidecar

# 2. pi05_base as a tag_pi05 checkpoint with tag_pi05's processors (pi05's own pipeline plus the
#    counterfactual swap step; the state still goes into the prompt as 256 bins).
python -m lerobot_tag.policies.tag_pi05.convert --pretrained_path=lerobot/pi05_base --output_dir=checkpoints/tag_pi05_base

# 3. Fine-tune: pi05's weights load unchanged (strictly); 10% of samples see erased frames.
#    pi05 normalizes state and actions by quantiles: LeRobotDataset v3 stats carry them.
lerobot-train --policy.path=checkpoints/tag_pi05_base \
  --dataset.repo_id="${DATASET}_tag" --dataset.root="data/${DATASET##*/}_tag_train" \
  --policy.counterfactual_prob=0.1 --policy.guided_cameras="[\"$CAMERA\"]" \
  --policy.dtype=bfloat16 --policy.gradient_checkpointing=true \
  --batch_size=32 --steps=30000 --policy.repo_id="${DATASET}_tag_pi05" --policy.push_to_hub=true

# 4. Evaluate with and without guidance (w = 1 is plain pi05, bit for bit), e.g. on LIBERO:
#    lerobot-eval --policy.path=${DATASET}_tag_pi05 --env.type=libero --env.task=libero_10 \
#      --policy.guidance_scale=1.25 --policy.uncond_mode=black --eval.n_episodes=50
