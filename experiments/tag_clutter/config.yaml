# The TAG experiment on tag_clutter: lerobot-tag-experiment --config_path=experiments/tag_clutter/config.yaml
# Checkpoints, datasets and logs go to output_dir (not committed); one JSON per evaluated cell goes
# to results_dir (committed), from which docs/results.md is generated.
output_dir: outputs/experiment
results_dir: experiments/tag_clutter/results
# Training data: 600 scripted-expert demonstrations of reach among 4 distinct colours.
train_setting: nominal
image_size: 64
num_episodes: 600
noise_std: 0.3
stream_storage: image
record_seed: 0
seeds: [1, 2, 3]
counterfactual_probs: [0.1, 0.0]
train:
  steps: 5000
  batch_size: 32
  save_freq: 1000
  chunk_size: 10
  n_action_steps: 5
  lr: 0.0003
  warmup_steps: 200
  num_workers: 1
eval_episodes: 100
eval_batch_size: 50
eval_seed: 100000
# Provisional until the baseline sweep (w = 1 on every setting, 3 seeds) is in: the full grid then
# goes to the settings where the baseline still reaches wrong objects most often.
eval:
  grid_settings: [nominal]
  suite_settings: [d6, lookalike, camera, lighting, texture, noise, layout]
  guidance_scales: [1.0, 1.25, 1.5, 2.0, 3.0, 8.0]
  uncond_modes: [background, black, erase, gray_mask]
  suite_scales: [1.0, 1.25]
  suite_mode: background
  guide_baseline: false
