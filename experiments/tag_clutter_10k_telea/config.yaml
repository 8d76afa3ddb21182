# Does cheap inpainting keep TAG's gains? The tag_clutter_10k recipe (same 600 demonstrations, same training),
# with the swap's erased frames made as a real robot's would be: the recorded target masks, dilated 5x5 and
# inpainted by OpenCV's Telea (lerobot-tag-synthesize --masks=dataset, into a byte-identical copy of the
# recording whose frame store holds the inpainted frames), and evaluated with the background a real robot has
# (the first frame with every movable object and the robot inpainted: --env.background_source=telea).
#   lerobot-tag-experiment --config_path=experiments/tag_clutter_10k_telea/config.yaml
# Only counterfactual_prob 0.1 is trained: the baseline (0) never reads an erased frame, so it is the exact
# arm's. The exact-render arm to compare with is experiments/tag_clutter_10k (same seeds and held-out scenes).
output_dir: outputs/experiment10k_telea
results_dir: experiments/tag_clutter_10k_telea/results
# Each run's final checkpoint is kept (committed) here once trained, and training and evaluation look here
# first: outputs/ does not outlive a session (checkpoints/README.md).
checkpoints_dir: checkpoints/tag_clutter_10k_telea
docs_path: docs/results_telea.md
images_dir: docs/images/telea
counterfactual_source: telea
train_setting: nominal
image_size: 64
num_episodes: 600
noise_std: 0.3
stream_storage: sidecar
record_seed: 0
seeds: [1, 2, 3]
counterfactual_probs: [0.1]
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
eval:
  grid_settings: []
  suite_settings: [d6, near, nominal]
  suite_scales: [1.0, 1.25, 2.0]
  suite_mode: background
  # The guider sweep (docs/policy.md, "Guidance variants"; eval only, beyond the paper): on the kept checkpoint of seed 3 (2d96cee5...), run it with
  # --stages='[eval,report]' --seeds='[3]'; TAG's rule at the same w comes from the cells above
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
  - {name: falls_off, kind: scale, low: 1.25, high: 8.0, settings: ['d6', 'near', 'nominal'], direction: down,
     text: "Success falls off at large w (w = 8 vs 1.25, background; d6, near, nominal)"}
