"""The cross-base section: each base's unguided, guided and baseline cells, scene by scene, from its own folder."""

import json

import numpy as np

from lerobot_tag.experiment.bases import bases_section


def _cell(root, policy, prob, seed, setting, scale, mode, success, wrong=None):
    n = len(success)
    wrong = np.zeros(n, bool) if wrong is None else np.asarray(wrong, bool)
    run = f"prob{prob:g}_seed{seed}" if policy == "tag_pi0" else f"{policy}_prob{prob:g}_seed{seed}"
    name = "w1" if scale == 1 else f"w{scale:g}_{mode}"
    path = root / run / setting / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    episodes = [
        {
            "episode_seed": i,
            "instruction": "go to the red block",
            "steps": 20,
            "is_success": bool(s),
            "wrong_object": bool(w),
            "near_miss": False,
            "process_score": 1.0 if s else 0.5,
        }
        for i, (s, w) in enumerate(zip(success, wrong, strict=True))
    ]
    path.write_text(
        json.dumps(
            {
                "run": run,
                "policy_type": policy,
                "counterfactual_prob": prob,
                "train_seed": seed,
                "setting": {"name": setting},
                "guidance_scale": scale,
                "uncond_mode": mode,
                "n_episodes": n,
                "episodes": episodes,
            }
        )
    )


def _arange(n, k, first=0):
    return (np.arange(n) >= first) & (np.arange(n) < first + k)


def _base(root, policy, w1, w125, w2, base0):
    """Two seeds of 10 scenes each on d6; the numbers are successes per seed, the first scenes of each cell, and
    every other scene reaches a wrong object."""
    for seed in (1, 2):
        for prob, scale, mode, k in (
            (0.1, 1.0, None, w1),
            (0.1, 1.25, "background", w125),
            (0.1, 2.0, "background", w2),
            (0.0, 1.0, None, base0),
        ):
            success = _arange(10, k[seed - 1])
            _cell(root, policy, prob, seed, "d6", scale, mode, success, wrong=~success)


def test_one_row_per_base_with_per_seed_success_and_paired_tests(tmp_path):
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    _base(pi0, "tag_pi0", w1=(5, 3), w125=(6, 5), w2=(8, 4), base0=(2, 2))
    _base(pi05, "tag_pi05", w1=(8, 0), w125=(8, 0), w2=(4, 0), base0=(8, 0))
    image = tmp_path / "img" / "bases.png"
    text = "\n".join(
        bases_section(
            {"tag_pi0": pi0, "tag_pi05": pi05, "tag_smolvla": tmp_path / "none"},
            image,
            commands={"tag_smolvla": "lerobot-tag-experiment --config_path=x.yaml"},
        )
    )
    # tag_pi0: unguided 8/20 (seeds 50 / 30); best guided w = 2 at 12/20; wrong object 12/20 at w = 1;
    # w = 1.25 gains 1 + 2 scenes and loses none; wrong object: the 3 scenes gained were wrong at w = 1.
    # every failure reaches a wrong object, so none reaches no object
    assert (
        "| `d6` | tag_pi0 | 2 | 40 (50 / 30) | 60 (w = 2, background) | 60 | 0 (0 / 0) | +3 / -0 (p 0.25) "
        "| +0 / -3 (p 0.25) "
        "| 20 | +4 / -0 (p 0.12) |"
    ) in text
    # tag_pi05: seed 2 never succeeds, w = 2 loses 4 scenes of seed 1, so the best guided cell is w = 1.25's tie
    assert (
        "| `d6` | tag_pi05 | 2 | 40 (80 / 0) | 40 (w = 1.25, background) | 60 | 0 (0 / 0) | +0 / -0 (p 1) "
        "| +0 / -0 (p 1) "
        "| 40 | +0 / -0 (p 1) |"
    ) in text  # the swap changes nothing on this base either
    assert "- tag_smolvla: not evaluated yet: `lerobot-tag-experiment --config_path=x.yaml` trains" in text
    assert "trains and evaluates it.\n\nThe same 600 demonstrations" in text  # the list ends before the paragraph
    assert image.is_file()


def test_one_base_alone_is_not_compared(tmp_path):
    _base(tmp_path / "pi0", "tag_pi0", w1=(5, 3), w125=(6, 5), w2=(8, 4), base0=(2, 2))
    text = "\n".join(bases_section({"tag_pi0": tmp_path / "pi0", "tag_pi05": tmp_path / "pi05"}))
    assert "Not enough bases evaluated yet" in text and "- tag_pi05: not evaluated yet." in text
    assert "| `d6` |" not in text


def test_no_object_is_given_per_seed(tmp_path):
    # 10 scenes of d6 per seed, 4 successes each; seed 1's 6 failures reach nothing, seed 2's a wrong object
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    for root, policy in ((pi0, "tag_pi0"), (pi05, "tag_pi05")):
        for seed, wrong in ((1, np.zeros(10, bool)), (2, ~_arange(10, 4))):
            _cell(root, policy, 0.1, seed, "d6", 1.0, None, _arange(10, 4), wrong=wrong)
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05}))
    assert "| `d6` | tag_pi05 | 2 | 40 (40 / 40) | - | 30 | 30 (60 / 0) |" in text


def _sensitivity(root, run, policy, prob, seed, ratio):
    (root / run).mkdir(parents=True, exist_ok=True)
    (root / run / "sensitivity.json").write_text(
        json.dumps(
            {
                "run": run,
                "policy_type": policy,
                "counterfactual_prob": prob,
                "train_seed": seed,
                "chunk_norm": 2.0,
                "instruction_change": 2.0 * ratio,
                "grounds": ratio >= 0.3,
            }
        )
    )


def test_agreement_says_where_the_bases_agree_differ_and_meet_the_paper(tmp_path):
    # 30 scenes of one seed on d6 and near. tag_pi0: w = 1.25 turns 8 failures per setting into successes (16 / 0,
    # p < 0.05) and the swap helps too; tag_smolvla: w = 1.25 changes nothing, and the swap loses 10 per setting.
    pi0, smol = tmp_path / "pi0", tmp_path / "smol"
    for setting in ("d6", "near"):
        for root, policy, gain, base0 in ((pi0, "tag_pi0", 8, 5), (smol, "tag_smolvla", 0, 20)):
            _cell(root, policy, 0.1, 1, setting, 1.0, None, _arange(30, 10))
            _cell(root, policy, 0.1, 1, setting, 1.25, "background", _arange(30, 10 + gain))
            _cell(root, policy, 0.0, 1, setting, 1.0, None, _arange(30, base0))
    _sensitivity(pi0, "prob0.1_seed1", "tag_pi0", 0.1, 1, 0.78)
    _sensitivity(smol, "tag_smolvla_prob0.1_seed1", "tag_smolvla", 0.1, 1, 0.12)
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_smolvla": smol}))
    # these cells' failures reach no object at all: 20 of 30 scenes at w = 1, none of them a wrong object
    assert "| `d6` | tag_pi0 | 1 | 33 (33) | 60 (w = 1.25, background) | 0 | 67 (67) | +8 / -0" in text
    assert (
        "- **Guidance at w = 1.25 (background) against w = 1** (scenes gained / lost over d6, near): "
        "tag_pi0 (seed 1) +16 / -0 (p 3.1e-05): more successes; tag_smolvla (seed 1; not reading its "
        "instruction: 1) +0 / -0 (p 1): no clear change. The bases' effects differ (Welch test of the difference "
        "of the effects, p 2e-05). Nominally (p < 0.05 per base, uncorrected; the primary claims are on the page's "
        "top), more successes on tag_pi0."
    ) in text
    # no scene reaches a wrong object in these cells: the bases agree, and neither shows the paper's claim
    assert (
        "tag_smolvla (seed 1; not reading its instruction: 1) +0 / -0 (p 1): no clear change. The bases "
        "agree: no clear change (difference of the effects p 1). No base here shows the paper's claim (fewer "
        "wrong-object executions) at p < 0.05."
    ) in text
    # the swap alone: tag_pi0 gains 5 + 5 scenes (p 0.002), tag_smolvla loses 10 + 10
    assert (
        "- **The swap alone (prob 0.1 against 0, both w = 1)** (scenes gained / lost over d6, near): tag_pi0 "
        "(seed 1) +10 / -0 (p 0.002): more successes; tag_smolvla (seed 1; not reading its instruction: 1 "
        "(prob 0.1)) +0 / -20 (p 1.9e-06): fewer successes. The bases' effects differ (Welch test of the "
        "difference of the effects, p 3.9e-09). The paper does not measure this alone."
    ) in text
    assert "background against erase" not in text  # no erase cell: the question is left out, not answered
    # each base's measured runs, then those with cells but no record (their baselines here)
    assert "- tag_pi0: prob0.1_seed1 yes (0.78); not measured: prob0_seed1\n" in text
    assert "- tag_smolvla: tag_smolvla_prob0.1_seed1 **no** (0.12); not measured: tag_smolvla_prob0_seed1\n" in text


def test_agreement_pools_only_the_settings_every_base_has(tmp_path):
    # tag_pi0 has d6 and near, tag_pi05 only near: the comparison pools near alone, on both bases, where w = 1.25
    # gains 10 scenes on each (p 0.002), while tag_pi0's d6 (which would add 2) is left out
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    for root, policy, settings in ((pi0, "tag_pi0", ("d6", "near")), (pi05, "tag_pi05", ("near",))):
        for setting in settings:
            _cell(root, policy, 0.1, 1, setting, 1.0, None, _arange(30, 10))
            _cell(root, policy, 0.1, 1, setting, 1.25, "background", _arange(30, 12 if setting == "d6" else 20))
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05}))
    assert (
        "(scenes gained / lost over near): tag_pi0 (seed 1) +10 / -0 (p 0.002): more successes; tag_pi05 "
        "(seed 1) +10 / -0 (p 0.002): more successes. The bases agree: more successes (difference of the effects "
        "p 1). Nominally (p < 0.05 per base, uncorrected; the primary claims are on the page's top), more "
        "successes on tag_pi0 and tag_pi05."
    ) in text
    assert "- tag_pi05: not measured: tag_pi05_prob0.1_seed1" in text  # it has cells but no sensitivity record


def test_swap_question_names_shared_seeds_and_non_readers_of_both_arms(tmp_path):
    # tag_pi05: prob 0.1 on seeds 1 and 2, the baseline on seed 1 only, so the swap pairs seed 1 alone; its prob 0.1
    # run and its baseline both fail the sensitivity check, and seed 2 (not paired) is left out of the label
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    for root, policy, seeds0 in ((pi0, "tag_pi0", (1, 2)), (pi05, "tag_pi05", (1,))):
        for seed in (1, 2):
            _cell(root, policy, 0.1, seed, "d6", 1.0, None, _arange(20, 10))
        for seed in seeds0:
            _cell(root, policy, 0.0, seed, "d6", 1.0, None, _arange(20, 5))
    _sensitivity(pi05, "tag_pi05_prob0.1_seed1", "tag_pi05", 0.1, 1, 0.27)
    _sensitivity(pi05, "tag_pi05_prob0.1_seed2", "tag_pi05", 0.1, 2, 0.5)
    _sensitivity(pi05, "tag_pi05_prob0_seed1", "tag_pi05", 0.0, 1, 0.1)
    _sensitivity(pi0, "prob0_seed2", "tag_pi0", 0.0, 2, 0.1)
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05}))
    assert (
        "- **The swap alone (prob 0.1 against 0, both w = 1)** (scenes gained / lost over d6): tag_pi0 "
        "(seeds 1, 2; not reading its instruction: 2 (prob 0)) +10 / -0 (p 0.002): more successes; tag_pi05 "
        "(seed 1; not reading its instruction: 1 (prob 0.1); 1 (prob 0)) +5 / -0 (p 0.062): no clear change."
    ) in text


def test_readers_only_pairs_the_seeds_whose_runs_read(tmp_path):
    # tag_pi0: w = 1.25 gains 5 scenes on seed 1 (which reads) and 3 on seed 2 (which does not); tag_pi05 gains 4
    # on its one seed, which has no sensitivity record. Over every seed tag_pi0 gains 8; over readers only, 5,
    # and tag_pi05 is named as having no seed measured to read, not counted as one that does.
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    for root, policy, gains in ((pi0, "tag_pi0", {1: 5, 2: 3}), (pi05, "tag_pi05", {1: 4})):
        for seed, gain in gains.items():
            _cell(root, policy, 0.1, seed, "d6", 1.0, None, _arange(20, 5))
            _cell(root, policy, 0.1, seed, "d6", 1.25, "background", _arange(20, 5 + gain))
    _sensitivity(pi0, "prob0.1_seed1", "tag_pi0", 0.1, 1, 0.78)
    _sensitivity(pi0, "prob0.1_seed2", "tag_pi0", 0.1, 2, 0.1)
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05}))
    every, readers = text.split("The same questions over only the training seeds whose runs read")
    assert (
        "tag_pi0 (seeds 1, 2; not reading its instruction: 2) +8 / -0 (p 0.0078): more successes; tag_pi05 "
        "(seed 1) +4 / -0 (p 0.12): no clear change. Their verdicts differ, but their effects do not differ "
        "significantly (a test of the difference of the effects, Welch, p 1)."
    ) in every
    assert (
        "- **Guidance at w = 1.25 (background) against w = 1** (scenes gained / lost over d6): tag_pi0 (seed 1) "
        "+5 / -0 (p 0.062): no clear change. Only one base has a reading seed here. No base here shows the paper's "
        "claim (more successes) at p < 0.05. Without a seed whose runs are measured to read: tag_pi05."
    ) in readers
    # the wrong-object question has the same cells, and nothing else is asked of these cells
    assert readers.count("- **") == 2
