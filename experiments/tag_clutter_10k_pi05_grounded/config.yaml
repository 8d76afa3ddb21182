# The tag_clutter_10k_pi05 recipe (experiments/tag_clutter_10k_pi05: tag_clutter_10k's 600 demonstrations, 10000
# steps, cosine schedule, batch 32, the same held-out scenes; its cells) on tiny tag_pi05, every run starting from a
# base whose VLM was pretrained to ground the instruction's words in the image (lerobot_tag/pretraining) instead of
# from random weights. Both arms x 3 training seeds; this recipe's page is docs/results_pi05_grounded.md.
#   lerobot-tag-experiment --config_path=experiments/tag_clutter_10k_pi05_grounded/config.yaml
# One run trains in about 2 h on 2 CPU cores (--seeds='[1]' --counterfactual_probs='[0.1]' for one). Not run yet.
# output_dir is tag_clutter_10k_grounded's: the recording and the pretraining scenes are shared, and this base's runs
# are named tag_pi05_prob*_seed*, so nothing collides.
output_dir: outputs/experiment10k_grounded
results_dir: experiments/tag_clutter_10k_pi05_grounded/results
checkpoints_dir: checkpoints/tag_clutter_10k_pi05_grounded
docs_path: docs/results_pi05_grounded.md
images_dir: docs/images/pi05_grounded
policy_types: [tag_pi05]
base_checkpoint: checkpoints/grounded_bases/tag_pi05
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
# 1200 steps, not tag_pi0's 1800: a pi05 step costs about 1.4x a pi0 one (its prompt is 32 tokens, the state bins
# in it, against 16), and each pretraining was to take about 15 minutes on the shared 2-core machine (this one took
# 20.5 under a load average of 6); its held-out top-patch hit was 0.97 / 0.90 (target / distractor named) by step 750.
pretrain:
  steps: 1200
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
  # The guider sweep (docs/policy.md, "Guidance variants"; eval only, beyond the paper): on the kept checkpoint of tag_pi05 prob 0.1 seed 3, run it with
  # --stages='[eval,report]' --seeds='[3]' --counterfactual_probs='[0.1]'; TAG's rule at the same w comes from the cells above
  # where they exist. Each guider at its paper's recommended setting, APG also at a stronger momentum.
  guider_settings: [d6, near, lookalike]
  guider_scales: [1.25, 3.0, 8.0]
  guider_mode: background
  guiders:
    apg: [--policy.guider.type=apg, --policy.guider.eta=0.0, --policy.guider.momentum=-0.5]
    apg_strong: [--policy.guider.type=apg, --policy.guider.eta=0.0, --policy.guider.momentum=-0.75]
    cfg_zero_star: [--policy.guider.type=cfg_zero_star, --policy.guider.zero_init_steps=1]
    cfg_rescale: [--policy.guider.type=cfg, --policy.guider.guidance_rescale=0.7]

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
  - {name: static_beats_realtime, kind: uncond, static: background, realtime: erase, settings: ['d6', 'near'], direction: up,
     text: "A static uncond image beats a real-time one (background vs erase at w = 1.25; d6, near)"}
  - {name: falls_off, kind: scale, low: 1.25, high: 8.0, settings: ['d6', 'near'], direction: down,
     text: "Success falls off at large w (w = 8 vs 1.25, background; d6, near)"}
