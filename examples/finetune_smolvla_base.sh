#!/usr/bin/env bash
# Fine-tune the real SmolVLA as tag_smolvla on your own LeRobotDataset (GPU, internet).
set -euo pipefail
DATASET=${DATASET:-me/my_dataset}           # a LeRobotDataset v3 on the hub or under $HF_LEROBOT_HOME
CAMERA=${CAMERA:-front}                     # the main camera (the wrist camera is never replaced)

# 1. Add observation.images.${CAMERA}_erased with the synthesis pipeline, into the dataset's frame store.
lerobot-tag-synthesize --dataset.repo_id="$DATASET" --output.root="data/${DATASET##*/}_tag_train" \
  --output.repo_id="${DATASET}_tag" --cameras="$CAMERA" --output.stream_storage=sidecar

# 2. smolvla_base as a tag_smolvla checkpoint with tag_smolvla's processors (SmolVLA's pipeline plus
#    the counterfactual swap step; SmolVLM2's tokenizer from the hub).
python -m lerobot_tag.policies.tag_smolvla.convert --pretrained_path=lerobot/smolvla_base \
  --output_dir=checkpoints/tag_smolvla_base

# 3. Fine-tune as LeRobot fine-tunes SmolVLA (the full size keeps SmolVLA's defaults: the vision
#    encoder frozen, the expert trained); 10% of samples see erased frames.
lerobot-train --policy.path=checkpoints/tag_smolvla_base \
  --dataset.repo_id="${DATASET}_tag" --dataset.root="data/${DATASET##*/}_tag_train" \
  --policy.counterfactual_prob=0.1 --policy.guided_cameras="[\"$CAMERA\"]" \
  --batch_size=64 --steps=20000 --policy.repo_id="${DATASET}_tag_smolvla" --policy.push_to_hub=true

# 4. Evaluate with guidance on your robot's env, or in simulation, e.g.
#    lerobot-eval --policy.path=${DATASET}_tag_smolvla --env.type=... --policy.guidance_scale=1.25 \
#      --policy.uncond_mode=background --policy.background_images='{"front": "/path/to/background.png"}'
