#!/usr/bin/env bash
# The whole loop on the built-in env, on a CPU (about 85 minutes of training per run for the tiny model
# on 2 cores; the recipe of experiments/tag_clutter_10k/config.yaml).
# lerobot-tag-experiment runs the same commands for every seed and cell, resumably.
set -euo pipefail
export MUJOCO_GL=egl HF_HUB_OFFLINE=1
ROOT=data/reach
# Only the stream training reads (the front camera's erased frames), into the dataset's frame store
# (the default --stream_storage=sidecar): the swap step decodes only the frames it swaps in.
# Evaluation renders the background itself (--env.background=true).
lerobot-tag-record --env.task=reach --env.image_size=64 --num_episodes=1000 --root=$ROOT --repo_id=local/reach \
  --counterfactual=false --env.erased=true --env.stream_cameras='[front]'
for PROB in 0.1 0.0; do   # tag_pi0 calibration, and plain pi0 training as the baseline
  lerobot-train --policy.type=tag_pi0 --policy.model_size=tiny --policy.device=cpu \
    --policy.counterfactual_prob=$PROB --policy.chunk_size=10 --policy.n_action_steps=5 \
    --policy.optimizer_lr=3e-4 --policy.scheduler_warmup_steps=200 --policy.scheduler_decay_steps=10000 \
    --dataset.repo_id=local/reach --dataset.root=$ROOT --batch_size=32 --steps=10000 --save_freq=1000 \
    --policy.push_to_hub=false --wandb.enable=false --output_dir=outputs/train/reach_p$PROB
done
for W in 1.0 1.25 1.5; do
  lerobot-eval --policy.path=outputs/train/reach_p0.1/checkpoints/last/pretrained_model \
    --env.type=tag_clutter --env.task=reach --env.image_size=64 --env.background=true --env.stream_cameras='[front]' \
    --policy.guidance_scale=$W --eval.n_episodes=100 --eval.batch_size=50 --eval.use_async_envs=false --seed=100000 \
    --output_dir=outputs/eval/reach_w$W
done
