# The TAG experiment on tag_clutter, second training recipe: 10000 steps with the cosine schedule over
# all of them (the first recipe, experiments/tag_clutter/config.yaml, stopped at 5000 steps, where two
# of its three runs had barely learnt to read the instruction). Everything else is the same, the
# demonstrations too (same record_seed; the frame store holds the same frames as image features).
#   lerobot-tag-experiment --config_path=experiments/tag_clutter_10k/config.yaml
# Checkpoints, datasets and logs go to output_dir (not committed); one JSON per evaluated cell goes
# to results_dir (committed), from which docs/results.md is generated (the first recipe's page is
# docs/results_5k.md).
output_dir: outputs/experiment10k
results_dir: experiments/tag_clutter_10k/results
# Each run's final checkpoint is kept (committed) here once trained, and training and evaluation look here
# first: outputs/ does not outlive a session (checkpoints/README.md).
checkpoints_dir: checkpoints/tag_clutter_10k
docs_path: docs/results.md
# The README's what-holds block is this page's verdicts, rewritten with the page.
readme: README.md
images_dir: docs/images
# Training data: 600 scripted-expert demonstrations of reach among 4 distinct colours.
train_setting: nominal
image_size: 64
num_episodes: 600
noise_std: 0.3
stream_storage: sidecar
record_seed: 0
# tag_pi0 seed 2 was trained three times: the first two checkpoints were lost (outputs/ is not kept), the
# third is kept (checkpoints/tag_clutter_10k/prob0.1_seed2, retrained beside prob 0 seed 2, kept too), and every
# cell of both seed-2 runs is evaluated from its kept checkpoint (the eval stage evaluates a run's cells from another
# checkpoint again). A retrain does not reproduce a run bit for bit (a LeRobot resume is not bit-exact either);
# all three prob 0.1 trainings read the instruction weakly (instruction change 0.44, 0.19 and 0.40, vs 2.3-3.3 for
# seeds 1 and 3). The d6 and near cells of prob 0.1 seed 2 were evaluated on an Intel Xeon with mujoco 4.1.0, its
# other settings on an AMD EPYC with mujoco 4.2.0; the d6 w = 1 cell evaluated again there kept all 100 outcomes.
seeds: [1, 2, 3]
counterfactual_probs: [0.1, 0.0]
# The same recipe with Telea-inpainted counterfactuals (erased frames and background), compared on this page.
arms:
  Telea: experiments/tag_clutter_10k_telea/results
# The same recipe on the other bases (policy type -> results_dir), compared on this page (experiment/bases.py).
bases:
  tag_pi05: experiments/tag_clutter_10k_pi05/results
  tag_smolvla: experiments/tag_clutter_10k_smolvla/results
# Where each run's action tokens look (lerobot-tag-attention, docs/attention.md): the attention stage measures
# every run with a checkpoint on the first 100 evaluation scenes of d6 and near. prob0_seed1_retrain is an
# earlier retrain of the baseline's seed 1 whose checkpoint was not kept (measured by hand before this stage).
attention_dir: experiments/tag_clutter_10k/attention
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
# The settings are the first recipe's, picked from its baseline sweep:
# The full (scale x mode) grid goes to the two settings where the baseline (prob 0, w = 1) reached a
# wrong object most often in its sweep over every setting (seed 1, 100 episodes each; the report
# prints the ranking): lookalike 33%, then d6 and texture at 26% each, the tie going to d6, the
# clutter setting. Every other setting gets w = 1 and w = 1.25 with the background only.
# This recipe's own baseline sweep (seed 1) ranks the same two first: d6 31%, lookalike 31%, then
# texture 15%, lighting 14%, the rest 4-6%.
# Over its three seeds (300 episodes each) the order of the first three holds: lookalike 36%, d6 26%,
# near 20%, then texture 15%.
# near (look-alike colours around a target named in the training words; added after the sweep because
# lookalike's instructions name sizes and colours no training demonstration used) came third for
# this baseline, 23% (seed 1), so it gets the suite cells.
eval:
  grid_settings: [d6, lookalike]
  suite_settings: [nominal, near, camera, lighting, texture, noise, layout]
  guidance_scales: [1.0, 1.25, 1.5, 2.0, 3.0, 8.0]
  uncond_modes: [background, black, erase, gray_mask]
  suite_scales: [1.0, 1.25]
  suite_mode: background
  guide_baseline: false
  # Guidance schedules (beyond the paper): guide the first half, the second half or the middle of the
  # denoising steps instead of every step, at w = 1.25, 2 and 3 with the background, in the clutter
  # (d6) and look-alike-colour (near) settings, on the prob 0.1 runs whose checkpoint is kept (checkpoints/):
  # seeds 1 and 2 (--seeds='[1,2]' --counterfactual_probs='[0.1]' --stages='[eval,report]'); seed 3's was lost.
  interval_settings: [d6, near]
  interval_scales: [1.25, 2.0, 3.0]
  intervals: [first_half, second_half, middle]
  interval_mode: background
  # The guider sweep (docs/policy.md, "Guidance variants"; eval only, beyond the paper): on the kept checkpoint of prob 0.1 seed 1 (e11220f4...), run it with
  # --stages='[eval,report]' --seeds='[1]' --counterfactual_probs='[0.1]'; TAG's rule at the same w comes from the cells above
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
  - {name: static_beats_realtime, kind: uncond, static: background, realtime: erase, settings: ['d6', 'lookalike'], direction: up,
     text: "A static uncond image beats a real-time one (background vs erase at w = 1.25; d6, lookalike)"}
  - {name: falls_off, kind: scale, low: 1.25, high: 8.0, settings: ['d6', 'lookalike'], direction: down,
     text: "Success falls off at large w (w = 8 vs 1.25, background; d6, lookalike)"}
  - {name: same_across_bases, kind: bases, settings: [d6, near, nominal, lookalike], direction: same, margin: 5,
     text: "The guidance effect on success is the same across bases (within 5 points; d6, near, nominal, lookalike)"}
  - {name: inpainted_keeps_gain, kind: arm, arm: Telea, direction: not_below, margin: 5,
     text: "Telea-inpainted counterfactuals keep the gain (their w = 1.25 success not more than 5 points below exact's)"}
