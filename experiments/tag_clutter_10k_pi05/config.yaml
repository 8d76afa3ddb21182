# Does TAG's effect depend on the base? The tag_clutter_10k recipe (experiments/tag_clutter_10k: the same 600
# demonstrations, 10000 steps, cosine schedule, batch 32, the same held-out scenes) trained on tiny tag_pi05,
# both arms (the swap at prob 0.1 and the baseline 0) x 3 training seeds. docs/results.md compares the bases
# (its "Does TAG's effect depend on the base?" section); this base's own page is docs/results_pi05.md.
#   lerobot-tag-experiment --config_path=experiments/tag_clutter_10k_pi05/config.yaml
# output_dir is tag_pi0's: the recording is the same (same record_seed), and this base's runs are named
# tag_pi05_prob*_seed*, so nothing collides. One run trains in about 2 h on 2 CPU cores, and two side by side
# (one torch thread each) took about the same on one machine: train one or two per session
# (--seeds='[1]' --counterfactual_probs='[0.1]'); each is kept under checkpoints_dir as it finishes.
output_dir: outputs/experiment10k
results_dir: experiments/tag_clutter_10k_pi05/results
checkpoints_dir: checkpoints/tag_clutter_10k_pi05
docs_path: docs/results_pi05.md
images_dir: docs/images/pi05
policy_types: [tag_pi05]
train_setting: nominal
image_size: 64
num_episodes: 600
noise_std: 0.3
stream_storage: sidecar
record_seed: 0
seeds: [1, 2, 3]
counterfactual_probs: [0.1, 0.0]
train:
  steps: 10000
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
# The issue's cells: the guidance grid where tag_pi0's baseline reached a wrong object most (d6) and the
# look-alike colours (near); w = 1 and the paper's 1.25 elsewhere.
eval:
  grid_settings: [d6, near]
  guidance_scales: [1.0, 1.25, 2.0, 3.0, 8.0]
  uncond_modes: [background, black, erase]
  suite_settings: [nominal, lookalike]
  suite_scales: [1.0, 1.25]
  suite_mode: background
  guide_baseline: false
