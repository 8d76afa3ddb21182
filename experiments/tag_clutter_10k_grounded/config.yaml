# The tag_clutter_10k recipe (experiments/tag_clutter_10k: the same 600 demonstrations, 10000 steps, cosine
# schedule, batch 32, the same held-out scenes and cells) on tiny tag_pi0, every run starting from a base whose VLM
# was pretrained to ground the instruction's words in the image (lerobot_tag/pretraining) instead of from random
# weights: do the grounded runs read their instruction, and what does guidance do then? Both arms (the swap at
# prob 0.1 and the baseline 0) x 3 training seeds; this recipe's page is docs/results_grounded.md.
#   lerobot-tag-experiment --config_path=experiments/tag_clutter_10k_grounded/config.yaml
# One run trains in about 2 h on 2 CPU cores: train one or two per session (--seeds='[1]'
# --counterfactual_probs='[0.1]'); each is kept under checkpoints_dir as it finishes. Not run yet.
# output_dir is its own (the scratch runs' train folders in outputs/experiment10k have the same names); the record
# stage records the same 600 demonstrations again there (same record_seed), and the pi05 and smolvla grounded
# recipes share it.
output_dir: outputs/experiment10k_grounded
results_dir: experiments/tag_clutter_10k_grounded/results
checkpoints_dir: checkpoints/tag_clutter_10k_grounded
docs_path: docs/results_grounded.md
images_dir: docs/images/grounded
policy_types: [tag_pi0]
base_checkpoint: checkpoints/grounded_bases/tag_pi0
train_setting: nominal
image_size: 64
num_episodes: 600
noise_std: 0.3
stream_storage: sidecar
record_seed: 0
seeds: [1, 2, 3]
counterfactual_probs: [0.1, 0.0]
# The grounding pretraining of the tiny VLM (docs/pretraining.md): the pretrain stage writes the base to
# base_checkpoint (kept, committed: checkpoints/grounded_bases/README.md) and every run trains from it with
# lerobot-train --policy.path=<base>, its tiny sizes from the base's config; the base's sha256 goes into each run's
# kept checkpoint (base_checkpoint.json) and so into the provenance of its cells and sensitivity. Its scenes are
# reset seeds 50,000,000.. (training) and 51,000,000.. (held out), disjoint from the recording (0..) and the
# evaluation (100000..); the config refuses an overlap. The scenes are rendered once under
# output_dir/pretrain/scenes for all three grounded recipes.
pretrain:
  steps: 1800
  batch_size: 32
  lr: 0.0003
  warmup_steps: 100
  weight_decay: 0.01
  scenes: 2000
  held_out_scenes: 200
  settings: [nominal, d6, near, lookalike]
  seed: 50000000
  held_out_seed: 51000000
  save_freq: 250
  init_seed: 0
  torch_threads: 1
attention_dir: experiments/tag_clutter_10k_grounded/attention
attention_settings: [d6, near]
attention_scenes: 100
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
# tag_clutter_10k's cells (its guidance-schedule and guider sweeps, evaluated beyond the recipe, are left out).
eval:
  grid_settings: [d6, lookalike]
  suite_settings: [nominal, near, camera, lighting, texture, noise, layout]
  guidance_scales: [1.0, 1.25, 1.5, 2.0, 3.0, 8.0]
  uncond_modes: [background, black, erase, gray_mask]
  suite_scales: [1.0, 1.25]
  suite_mode: background
  guide_baseline: false
# tag_clutter_10k's primary claims that this recipe's own cells decide (its comparisons with the other bases and the
# Telea arm need theirs), fixed before any cell is evaluated.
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
