# The TAG experiment on tag_clutter: lerobot-tag-experiment --config_path=experiments/tag_clutter/config.yaml
# Checkpoints, datasets and logs go to output_dir (not committed); one JSON per evaluated cell goes
# to results_dir (committed), from which docs/results_5k.md is generated. The second recipe,
# experiments/tag_clutter_10k/config.yaml, trains twice as long; its page is docs/results.md.
output_dir: outputs/experiment
results_dir: experiments/tag_clutter/results
docs_path: docs/results_5k.md
images_dir: docs/images/5k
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
# The full (scale x mode) grid goes to the two settings where the baseline (prob 0, w = 1) reached a
# wrong object most often in its sweep over every setting (seed 1, 100 episodes each; the report
# prints the ranking): lookalike 33%, then d6 and texture at 26% each, the tie going to d6, the
# clutter setting. Every other setting gets w = 1 and w = 1.25 with the background only.
eval:
  grid_settings: [d6, lookalike]
  suite_settings: [nominal, camera, lighting, texture, noise, layout]
  guidance_scales: [1.0, 1.25, 1.5, 2.0, 3.0, 8.0]
  uncond_modes: [background, black, erase, gray_mask]
  suite_scales: [1.0, 1.25]
  suite_mode: background
  guide_baseline: false
# The page's primary claims (the paper's, as the results issue lists them), each a fixed comparison of cells and a
# direction, written here before their verdicts were computed; the cells themselves were evaluated earlier, and each
# comparison is the paper's own setting (w = 1.25, the background), not one picked from the tables. The rule
# (lerobot_tag/reporting/verdict.py): Holm over this list at alpha 0.05; scenes of these checkpoints or training seeds
# as each kind says (lerobot_tag/experiment/verdicts.py). Everything else on the page is exploratory.
primary_claims:
  - {name: guidance_success, kind: guidance, direction: up,
     text: "Guidance raises success (w = 1.25 background vs unguided, every setting)"}
  - {name: guidance_wrong_object, kind: guidance, metric: wrong_object, direction: down,
     text: "Guidance lowers wrong-object executions (the same cells)"}
  - {name: swap_success, kind: swap, direction: up,
     text: "Training with the swap raises success (prob 0.1 vs 0, unguided, every setting)"}
  - {name: static_beats_realtime, kind: uncond, static: background, realtime: erase, settings: ['d6', 'lookalike'], direction: up,
     text: "A static uncond image beats a real-time one (background vs erase at w = 1.25; d6, lookalike)"}
  - {name: falls_off, kind: scale, low: 1.25, high: 8.0, settings: ['d6', 'lookalike'], direction: down,
     text: "Success falls off at large w (w = 8 vs 1.25, background; d6, lookalike)"}
