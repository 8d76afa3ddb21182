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
