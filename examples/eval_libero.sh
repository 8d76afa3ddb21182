#!/usr/bin/env bash
# Evaluate a tag_pi0 checkpoint on LeRobot's LIBERO env (pip install 'lerobot[libero]'), GPU.
set -euo pipefail
POLICY=${POLICY:-me/my_tag_pi0}
# LIBERO names its cameras image (agentview) and image2 (wrist): guide only the agentview camera.
# LIBERO observations carry no background stream: use black, or give a background image file with
#   --policy.uncond_mode=background --policy.background_images='{"image": "/path/to/libero_bg.png"}'
for W in 1.0 1.25 1.5; do
  lerobot-eval --policy.path="$POLICY" --env.type=libero --env.task=libero_spatial \
    --policy.guided_cameras="[image]" --policy.uncond_mode=black --policy.guidance_scale=$W \
    --eval.n_episodes=50 --eval.batch_size=10 --output_dir="outputs/eval/libero_w$W"
done
